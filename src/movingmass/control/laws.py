"""The vehicle's control laws u_int(t, state) [N] and the paper's Section 5 example: equilibrium (9),
Theorem 5.1.

These are the laws a scenario names (:mod:`movingmass.control.registry` builds them from a
scenario's ``controller``); they need only the State and the parameters, so they sit below
scenario.py (docs/architecture.md).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from movingmass.state import State
from movingmass.params import VehicleParams

__all__ = ["zero_control", "potential_shaping", "damped_potential_shaping", "hold_mass", "hold_mass_schedule",
           "volume_servo", "PUMP_TIME_CONSTANT", "equilibrium", "Theorem51",
           "theorem51", "DOWN_QUATERNION", "actuator_force_limit"]

# Hull orientation with the body 3-axis along gravity (Gamma = e3): a half turn about x.
DOWN_QUATERNION = np.array([0.0, 1.0, 0.0, 0.0])


def actuator_force_limit(params: VehicleParams) -> float:
    """Per-axis bound on u_int [N]: twice the moving mass's weight, 2 mbar g (196 N by default).

    Holding the mass against its own weight at any attitude needs mbar g; the factor 2 leaves as
    much again to accelerate it. A small lead-screw drive gives this: F = 2 pi eta T / lead =
    2 pi 0.3 0.3 N m / 2 mm ~ 280 N for a 0.3 N m motor and a 30 %-efficient 2 mm-lead screw.
    """
    return 2.0 * params.moving_mass * params.gravity


def _gains(name, k) -> np.ndarray:
    arr = np.asarray(k, dtype=float)
    if arr.shape[-1:] != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be three finite numbers, got {k!r}")
    return arr


def zero_control(t, state: State) -> np.ndarray:
    """u_int = 0 (the mass drifts freely inside the hull)."""
    return np.zeros_like(state.mass_position)


def _linear(control, u_ff, r_set, k, d):
    """Mark ``control`` as the law u = u_ff - K (r_mbar - r_set) - D r_mbar-dot, its gains
    (each (3,) or (N, 3)) in ``control.linear``: simulate_mujoco can then run it in MuJoCo's C
    (an affine actuator bias) instead of calling back into Python at every integrator stage."""
    control.linear = (u_ff, r_set, k, d)
    return control


# The linear law with every gain 0 (which lets MuJoCo's simulate apply it without a callback).
zero_control.linear = (np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))


def potential_shaping(K):
    """u_int = -K r_mbar with K = diag(k1, k2, k3) [N/m], shape (3,) or (N, 3) for a batch."""
    k = _gains("controller.K", K)

    def control(t, s: State) -> np.ndarray:
        return -k * s.mass_position

    return _linear(control, np.zeros_like(k), np.zeros_like(k), k, np.zeros_like(k))


def damped_potential_shaping(K, D):
    """u_int = -K r_mbar - D r_mbar-dot [N]; D = diag(d1, d2, d3) [N s/m] injects damping."""
    k, d = _gains("controller.K", K), _gains("controller.D", D)

    def control(t, s: State) -> np.ndarray:
        return -k * s.mass_position - d * s.mass_velocity

    return _linear(control, np.zeros_like(k), np.zeros_like(k), k, d)


def hold_mass(setpoint, feedforward, K, D):
    """u_int = u_ff - K (r_mbar - r_set) - D r_mbar-dot [N]: a servo holding the mass at r_set [m].

    u_ff (3,) [N] is the force that holds it there in the steady motion being flown (a glide's
    -mbar g Gamma, a spiral's :func:`movingmass.analysis.glide.holding_force`), so that the steady
    motion is an exact equilibrium whatever the gains; K [N/m] and D [N s/m] make it stiff.
    """
    r_set, u_ff = _gains("controller.setpoint", setpoint), _gains("controller.feedforward", feedforward)
    k, d = _gains("controller.K", K), _gains("controller.D", D)

    def control(t, s: State) -> np.ndarray:
        return u_ff - k * (s.mass_position - r_set) - d * s.mass_velocity

    return _linear(control, u_ff, r_set, k, d)


def hold_mass_schedule(schedule, feedforward, K, D):
    """:func:`hold_mass` with a recorded set-point: ``schedule`` rows (t, x, y, z) [s, m],
    linear between rows, held outside them (a replay's battery position)."""
    rows = np.asarray(schedule, dtype=float)
    times, points = rows[:, 0], rows[:, 1:]
    u_ff = _gains("controller.feedforward", feedforward)
    k, d = _gains("controller.K", K), _gains("controller.D", D)

    def control(t, s: State) -> np.ndarray:
        r_set = np.array([np.interp(t, times, points[:, i]) for i in range(3)])
        return u_ff - k * (s.mass_position - r_set) - d * s.mass_velocity

    return control


# The pump's servo to a recorded volume: a first-order follower with this time constant [s]
# (a Slocum's pump fills 230 cc in ~5 s at full rate, 55 cc/s; 1 s follows the record within the
# rate bound and adds no stiffness the step could not carry).
PUMP_TIME_CONSTANT = 1.0


def volume_servo(schedule, max_rate: float):
    """The pump rate [m^3/s] that follows a recorded engine volume: ``schedule`` rows (t, dV)
    [s, m^3], linear between rows; rate = (dV_rec(t) - dV) / PUMP_TIME_CONSTANT within
    +-max_rate (what MuJoCo's pump actuator clamps to: the reference sees the same bound)."""
    rows = np.asarray(schedule, dtype=float)
    times, volumes = rows[:, 0], rows[:, 1]
    bound = float(max_rate)

    def pump(t, state) -> float:
        rate = (np.interp(t, times, volumes) - state.engine_volume) / PUMP_TIME_CONSTANT
        return float(np.clip(rate, -bound, bound))

    return pump


def equilibrium(params: VehicleParams, K, speed: float, position=(0.0, 0.0, 0.0)) -> State:
    """Equilibrium (9): steady long-axis descent at ``speed`` v3^0 [m/s], mass at gamma e3.

    gamma = mbar g / k3 [m]; the body 3-axis points down (Gamma = e3).
    """
    k = _gains("controller.K", K)
    if k[2] <= 0:
        raise ValueError(f"controller.K[2] must be positive for equilibrium (9), got {k[2]!r}")
    gamma = params.moving_mass * params.gravity / k[2]
    e3 = np.array([0.0, 0.0, 1.0])
    return State(position=np.asarray(position, dtype=float), quaternion=DOWN_QUATERNION.copy(),
                 angular_velocity=np.zeros(3), velocity=speed * e3,
                 mass_position=gamma * e3, mass_velocity=np.zeros(3))


@dataclasses.dataclass(frozen=True)
class Theorem51:
    """Theorem 5.1's sufficient conditions for stability of (9), evaluated.

    gamma: mbar g / k3 [m]; gamma_crit: (m1 - m3) v^2 / (mbar g) [m]; k_crit: (2,) bounds on k1,
    k2 [N/m] (inf where gamma <= gamma_crit_i); stable: all inequalities hold strictly.
    """

    gamma: float
    gamma_crit: float
    k_crit: tuple
    stable: bool


def theorem51(params: VehicleParams, K, speed: float) -> Theorem51:
    """Evaluate Theorem 5.1 with m_i = m_b + Theta_22,i (the Case 1 body/fluid masses: the point
    mass is separate; docs/model.md).

    Requires the paper's Section 5 setting: M_1 diagonal (r_g = 0, no Theta_12) and a body of
    revolution about axis 3 (m1 = m2); a ValueError says which assumption fails.
    """
    k = _gains("controller.K", K)
    m1 = params.M1
    off = m1[:6, :6] - np.diag(np.diag(m1[:6, :6]))
    if np.abs(off).max() > 1e-12 * np.abs(m1).max():
        raise ValueError("Theorem 5.1 assumes a diagonal M_1 (r_g = 0, Theta diagonal); these parameters couple it")
    m = np.diag(m1)[3:6]
    if not np.isclose(m[0], m[1], rtol=1e-12):
        raise ValueError(f"Theorem 5.1 assumes m1 = m2 (axisymmetric hull), got m = {m.tolist()}")
    if k[2] <= 0:
        raise ValueError(f"controller.K[2] must be positive, got {k[2]!r}")
    mg = params.moving_mass * params.gravity
    gamma = mg / k[2]
    dm = m[:2] - m[2]
    gamma_crit = float(dm[0] * speed ** 2 / mg)
    denom = mg * gamma - dm * speed ** 2
    k_crit = tuple(float(mg ** 2 / d) if d > 0 else float("inf") for d in denom)
    stable = bool(gamma > gamma_crit and all(k[i] > k_crit[i] for i in range(2)))
    return Theorem51(gamma=float(gamma), gamma_crit=gamma_crit, k_crit=k_crit, stable=stable)
