"""Nonlinear evidence for the stability of equilibrium (9): batch RK4 from small tilts.

Criterion (stated once, used everywhere): a run *departs* if, within the horizon T,
  (a) its tilt grows: the largest tilt of the long axis from the vertical (the angle between
      Gamma and e3) over [T/2, T] exceeds ``growth_factor`` (2) times the largest over [0, T/2]; or
  (b) the long axis passes ``tilt_limit`` (pi/2: horizontal, no longer a descent); or
  (c) the point mass leaves the hull ellipsoid (sum ((r - c)_i / a_i)^2 > 1, c the hull
      centre); or the state stops being finite.
Otherwise it is *bounded* -- unless the horizon holds fewer than MIN_PERIODS (2) periods of the
slowest linear mode (2 pi / min |lambda| from the spectrum), when it is *inconclusive*: near the
boundary that mode becomes arbitrarily slow and T cannot tell a long swing from a departure. (a) is what tells growth from a large but bounded oscillation: near the
stability boundary the slow tilt mode is soft and a linearly stable run can swing to 30-80 times
its initial tilt (measured: docs/stability.md), so a fixed multiple of tilt0 is not a criterion.
A linear mode growing like exp(sigma t) trips (a) once exp(sigma T / 2) > growth_factor:
:func:`detectable_growth` gives that resolution.

The initial tilt is ``tilt0`` about a body axis at 30 degrees from e1 in the (e1, e2) plane, so
both lateral directions (gains k1 and k2) are excited; the body velocities and the mass
(relative to the hull) start at their equilibrium values, so the perturbation changes the
Casimirs too (a generic, off-leaf perturbation).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from movingmass._linalg import normalize, quat_mul
from movingmass._progress import meter
from movingmass.control.laws import equilibrium, potential_shaping
from movingmass.errors import BudgetExceeded
from movingmass.reference.equations import case1_rhs, hamiltonian1, reduced_of, state_to_case1
from movingmass.reference.integrate import check_rk4_work, rk4_batch
from movingmass.state import State
from movingmass.state import gravity_direction as gamma_of
from movingmass.params import VehicleParams

__all__ = ["SimulationVerdict", "simulate_tilts", "simulate_tilt_mujoco", "detectable_growth", "verdict_label",
           "TILT_AXIS_ANGLE", "MIN_PERIODS"]

TILT_AXIS_ANGLE = np.deg2rad(30.0)  # tilt axis in the body (e1, e2) plane, from e1
MIN_PERIODS = 2.0  # slowest-mode periods the horizon must hold for "bounded" to mean anything


def verdict_label(departed: bool, horizon: float, slowest_frequency: float) -> str:
    """'departed', 'bounded' or 'inconclusive' (horizon < MIN_PERIODS periods of the slowest mode).

    slowest_frequency: min |lambda| [rad/s] over the nonzero linear spectrum at (9).
    """
    if departed:
        return "departed"
    periods = horizon * slowest_frequency / (2 * np.pi)
    return "bounded" if periods >= MIN_PERIODS else "inconclusive"


@dataclasses.dataclass(frozen=True)
class SimulationVerdict:
    """Per-run outcome, arrays of shape (N,).

    departed: bool; max_tilt [rad] over the horizon (samples every ``sample`` s);
    growth: max tilt over [T/2, T] / max tilt over [0, T/2];
    max_mass_radius: max of sqrt(sum ((r - c)_i/a_i)^2) (>1: outside the hull);
    energy_drift: |H(T) - H(0)| / (H(0) - H(x_e)), the closed-loop energy error of the integrator
    relative to the perturbation energy (nan once a run departed: the criterion no longer needs it);
    horizon [s], dt [s], tilt0, tilt_limit [rad], growth_factor as used.
    """

    departed: np.ndarray
    max_tilt: np.ndarray
    growth: np.ndarray
    max_mass_radius: np.ndarray
    energy_drift: np.ndarray
    horizon: float
    dt: float
    tilt0: float
    tilt_limit: float
    growth_factor: float


def detectable_growth(horizon: float, growth_factor: float = 2.0) -> float:
    """Growth rate sigma [1/s] above which criterion (a) fires: exp(sigma T / 2) = growth_factor."""
    return float(2.0 * np.log(growth_factor) / horizon)


def _initial_state(params: VehicleParams, k: np.ndarray, speed: float, tilt0: float) -> State:
    """Equilibrium (9) for gains k (3,), the hull tilted by tilt0 about the fixed body axis."""
    axis = np.array([np.cos(TILT_AXIS_ANGLE), np.sin(TILT_AXIS_ANGLE), 0.0])
    dq = np.r_[np.cos(tilt0 / 2), np.sin(tilt0 / 2) * axis]
    eq = equilibrium(params, k, speed)
    # Right-multiplying rotates about a body axis: the hull tilts by tilt0 off the vertical.
    return eq._replace(quaternion=normalize(quat_mul(eq.quaternion, dq)))


def _initial_states(params: VehicleParams, K: np.ndarray, speed: float, tilt0: float) -> np.ndarray:
    arrays = params.arrays()
    return np.array([state_to_case1(_initial_state(params, k, speed, tilt0), arrays) for k in K])


def mass_radius(params: VehicleParams, r: np.ndarray) -> np.ndarray:
    """sqrt(sum(((r - c)/a)^2)) of mass positions r (..., 3): > 1 is outside the hull ellipsoid
    (centre c = hull_centre, semi-axes a)."""
    return np.sqrt(np.sum(((r - params.hull_centre) / params.semi_axes) ** 2, -1))


def _closed_loop_energy(y: np.ndarray, arrays, K: np.ndarray) -> np.ndarray:
    x = reduced_of(y)
    r = x[..., 9:12]
    return hamiltonian1(x, arrays) + 0.5 * np.sum(K * r * r, -1)


def _check_criterion(tilt0, tilt_limit, growth_factor, horizon, sample) -> None:
    for name, val in (("tilt0", tilt0), ("tilt_limit", tilt_limit), ("horizon", horizon),
                      ("sample", sample), ("growth_factor", growth_factor)):
        if not np.isfinite(val) or val <= 0:
            raise ValueError(f"{name} must be positive and finite, got {val!r}")
    if not tilt0 < tilt_limit <= np.pi:
        raise ValueError(f"need tilt0 < tilt_limit <= pi, got tilt0={tilt0!r}, tilt_limit={tilt_limit!r}")
    if growth_factor <= 1:
        raise ValueError(f"growth_factor must exceed 1, got {growth_factor!r}")


def _classify(tilt: np.ndarray, rad: np.ndarray, tilt0: float, tilt_limit: float, growth_factor: float):
    """The criterion of the module docstring on sampled tilt and mass radius, both (T, N).

    Non-finite samples count as a departure (tilt pi, radius inf). Returns (departed, max_tilt,
    growth, max_radius), each (N,).
    """
    tilt = np.where(np.isfinite(tilt), tilt, np.pi)
    rad = np.where(np.isfinite(rad), rad, np.inf)
    n = tilt.shape[0]
    late = 2 * (np.arange(n) + 1) > n  # samples (at t = sample, 2 sample, ...) in [T/2, T]
    first = np.maximum(tilt[~late].max(0) if (~late).any() else 0.0, tilt0)
    growth = tilt[late].max(0) / first
    max_tilt, max_rad = tilt.max(0), rad.max(0)
    departed = (growth > growth_factor) | (max_tilt > tilt_limit) | (max_rad > 1.0)
    return departed, max_tilt, growth, max_rad


def simulate_tilts(params: VehicleParams, K, speed: float, *, tilt0: float = 0.005,
                   tilt_limit: float = np.pi / 2, growth_factor: float = 2.0, horizon: float = 200.0,
                   dt: float | None = None, omega_max: float | None = None, sample: float = 0.05,
                   progress=None) -> SimulationVerdict:
    """Integrate N closed loops (gains K (N, 3) [N/m]) from a tilt of tilt0 [rad] off (9), RK4.

    dt: RK4 step [s]; default 0.2 / omega_max (omega_max [rad/s]: the fastest linear frequency
    in the batch, e.g. max |lambda| from movingmass.analysis.stability.linear.spectrum; required if dt is None).
    RK4's amplitude error on an oscillation of frequency w is (w dt)^6 / 144 per step, so
    w dt <= 0.2 keeps the numerical damping below 1e-6 per step on the fastest mode and far
    below on the slow tilt modes that decide stability. progress: a tqdm-compatible meter, in samples.
    """
    K = np.atleast_2d(np.asarray(K, dtype=float))
    if K.ndim != 2 or K.shape[1] != 3 or not np.all(np.isfinite(K)) or np.any(K <= 0):
        raise ValueError(f"controller.K must be positive finite gains of shape (N, 3), got shape {K.shape}")
    _check_criterion(tilt0, tilt_limit, growth_factor, horizon, sample)
    if dt is None:
        if omega_max is None or not np.isfinite(omega_max) or omega_max <= 0:
            raise ValueError("simulate_tilts needs dt or a positive omega_max")
        dt = 0.2 / omega_max
    if not np.isfinite(dt) or dt <= 0:
        raise ValueError(f"dt must be positive and finite, got {dt!r}")
    arrays = params.arrays()
    y = _initial_states(params, K, speed, tilt0)
    x_e = np.array([state_to_case1(equilibrium(params, k, speed), arrays) for k in K])
    e0 = _closed_loop_energy(y, arrays, K)
    pert = e0 - _closed_loop_energy(x_e, arrays, K)
    substeps = sample / dt   # may be inf for an enormous gain: check before converting
    n_samples = max(1, int(np.ceil(horizon / sample))) if horizon / sample < 1e15 else np.inf
    # The whole run's work, checked before the first step (an enormous horizon or gain fails now).
    if not np.isfinite(substeps * n_samples):
        check_rk4_work(np.inf, len(K))
    substeps = max(1, int(np.ceil(substeps)))
    check_rk4_work(n_samples * substeps, len(K))
    control = potential_shaping(K)
    bar = meter(progress)
    bar.reset(total=n_samples)
    tilts, rads = [], []
    broken = np.zeros(len(K), dtype=bool)
    chunk, done, t0 = 50, 0, 0.0  # chunks keep memory at (50, N, 19) whatever the horizon
    with np.errstate(all="ignore"):  # a departed run may overflow; the criterion catches it
        while done < n_samples:
            m = min(chunk, n_samples - done)
            t = t0 + sample * np.arange(m + 1)
            traj = rk4_batch(case1_rhs, y, t, arrays, control, substeps=substeps)[1:]
            x = reduced_of(traj)
            tilt = np.arccos(np.clip(x[..., 8], -1.0, 1.0))
            tilt[:, broken] = np.nan  # a run that overflowed stays departed
            tilts.append(tilt)
            rads.append(mass_radius(params, x[..., 9:12]))
            y = traj[-1].copy()
            bad = ~np.all(np.isfinite(y), -1)
            broken |= bad
            y[bad] = x_e[bad]  # rk4_batch needs finite states; the run is already lost
            t0, done = t[-1], done + m
            bar.update(m)
    departed, max_tilt, growth, max_rad = _classify(np.concatenate(tilts), np.concatenate(rads),
                                                    tilt0, tilt_limit, growth_factor)
    departed |= broken
    drift = np.abs(_closed_loop_energy(y, arrays, K) - e0) / pert
    drift = np.where(departed, np.nan, drift)
    return SimulationVerdict(departed=departed, max_tilt=max_tilt, growth=growth, max_mass_radius=max_rad,
                             energy_drift=drift, horizon=float(n_samples * sample), dt=float(sample / substeps),
                             tilt0=float(tilt0), tilt_limit=float(tilt_limit),
                             growth_factor=float(growth_factor))


def simulate_tilt_mujoco(params: VehicleParams, k, speed: float, *, tilt0: float = 0.005,
                         tilt_limit: float = np.pi / 2, growth_factor: float = 2.0,
                         horizon: float = 200.0, dt: float = 0.005, sample: float = 0.05,
                         progress=None) -> SimulationVerdict:
    """The same tilt test for one gain vector k (3,) in the project's MuJoCo model (RK4 at dt,
    controller at every stage), an independent implementation of the same mechanics."""
    from movingmass.mujoco.simulate import simulate_mujoco
    from movingmass.scenario import MAX_STEPS

    k = np.asarray(k, dtype=float)
    if k.shape != (3,) or not np.all(np.isfinite(k)) or np.any(k <= 0):
        raise ValueError(f"controller.K must be three positive finite gains, got {k!r}")
    _check_criterion(tilt0, tilt_limit, growth_factor, horizon, sample)
    per = int(round(sample / dt))
    if per < 1 or abs(per * dt - sample) > 1e-9 * sample:
        raise ValueError(f"sample ({sample}) must be a whole number of steps dt ({dt})")
    steps = horizon / dt
    if not steps <= MAX_STEPS:   # the same bound as a scenario's t_final / dt
        raise BudgetExceeded(f"the MuJoCo tilt test would take {steps:.3g} steps of dt = {dt:.3g} s, "
                             f"more than {MAX_STEPS:.0e} (MAX_STEPS): shorten the horizon or lower the gains")
    n_samples = max(1, int(np.ceil(horizon / sample)))
    t = sample * np.arange(n_samples + 1)
    init = _initial_state(params, k, speed, tilt0)
    states = simulate_mujoco(params, init, t, potential_shaping(k), dt=dt, slider_limits=False,
                             progress=progress)
    tilt = np.arccos(np.clip(gamma_of(states.quaternion)[1:, 2], -1.0, 1.0))[:, None]
    rad = mass_radius(params, states.mass_position[1:])[:, None]
    departed, max_tilt, growth, max_rad = _classify(tilt, rad, tilt0, tilt_limit, growth_factor)
    arrays = params.arrays()
    y0 = state_to_case1(init, arrays)
    y_end = state_to_case1(State(*(f[-1] for f in states)), arrays)
    x_e = state_to_case1(equilibrium(params, k, speed), arrays)
    e0 = _closed_loop_energy(y0, arrays, k)
    drift = abs(_closed_loop_energy(y_end, arrays, k) - e0) / (e0 - _closed_loop_energy(x_e, arrays, k))
    return SimulationVerdict(departed=departed, max_tilt=max_tilt, growth=growth, max_mass_radius=max_rad,
                             energy_drift=np.where(departed, np.nan, drift), horizon=float(t[-1]),
                             dt=float(dt), tilt0=float(tilt0), tilt_limit=float(tilt_limit),
                             growth_factor=float(growth_factor))
