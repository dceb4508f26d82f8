"""LQR glide control of a glider on its moving-mass force and its pump rate (Leonard & Graver 2001).

Leonard & Graver stabilize a steady glide of ROGUE by linear-quadratic regulation of the model
linearized about it, on the moving mass's force and the ballast (here: the engine volume's) rate,
and switch between glides (a dive to a climb) by switching the regulator's set point and gain.
This module does that on the full 3-D reference vector field:

* :func:`linearize_glide` (from :mod:`movingmass.analysis.glide`): A (15, 15), B (15, 4) about a
  :class:`~movingmass.analysis.glide.SteadyGlide` in the heading-free coordinates z = (Omega,
  v - v0, zeta, r - r_p, r-dot, dV - dV0) with inputs w = (u_int - u0, pump rate);
* :class:`GlideLQR`: w = -K z with K from the continuous algebraic Riccati equation
  (``scipy.linalg.solve_continuous_are``); the force on the mass bounded per axis, the pump rate
  limited as the engine limits it (+-max_rate, zero at an end of the stroke when it pushes out);
* :class:`SawtoothPilot`: a dive LQR and a climb LQR, switched below ``depth_bottom`` (to the
  climb) and above ``depth_top`` (to the dive): the sawtooth of an ocean glider.

Both controllers answer ``command(state) -> (u_int (3,) [N], pump_rate [m^3/s])`` and give
``control(t, state)`` / ``pump(t, state)`` callables for
:func:`movingmass.mujoco.simulate.simulate_mujoco` and the reference integrators.

**The weights** (Bryson's rule: each term divided by the square of its largest acceptable size;
Leonard & Graver (2001) do not print their weights): rates 0.2 rad/s,
velocity 0.1 m/s, attitude 0.2 rad, the mass 1 mm off its glide position and 0.02 m/s, the engine
1e-4 m^3 (0.1 kg of net buoyancy) off; force 0.5 N, pump rate max_rate. The mass is held tight
and the attitude loose, as on an ocean glider: the buoyancy change turns the glider over. Tried
on the -30 -> +30 deg switch: a looser mass (2 mm) with a cheaper force (0.2 N) drives the mass
into its end stops; 2 mm with 1 N switches, but its mass servo (-54..-67 1/s) is too fast for a
50 ms hold. With these weights the mass servo's poles are |lambda| <= 18 1/s (the hull's fastest
mode, -23.5 1/s at 0.2 m/s and -49 1/s at 0.3 m/s, the gain hardly moves), and the loop sampled
with the glider task's 50 ms hold has spectral radius 0.987 (the slowest mode's exp(-0.26 x
0.05)); it is stable up to a 65 ms hold.
docs/glider.md lists the resulting gains and closed-loop eigenvalues.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_continuous_are

from movingmass.analysis.glide import (LINEAR_INPUT, LINEAR_STATE, GlideLinearization, SteadyGlide,
                                       linearize_glide)
from movingmass.control.laws import actuator_force_limit
from movingmass.params import VehicleParams
from movingmass.reference.equations import pump_rate
from movingmass.state import State

__all__ = ["GlideLQR", "SawtoothPilot", "linearize_glide", "GlideLinearization", "LINEAR_STATE",
           "LINEAR_INPUT", "bryson_weights", "BRYSON_STATE_SCALES", "BRYSON_FORCE_SCALE", "PHASES",
           "depth_of"]

# Largest acceptable size of each term of z (LINEAR_STATE order): Omega [rad/s], v [m/s], zeta
# [rad], r [m], r-dot [m/s], dV [m^3]; and of the force input [N] (the pump's is max_rate).
BRYSON_STATE_SCALES = np.array([0.2] * 3 + [0.1] * 3 + [0.2] * 2 + [0.001] * 3 + [0.02] * 3 + [1e-4])
BRYSON_FORCE_SCALE = 0.5
PHASES = ("dive", "climb")


def bryson_weights(params: VehicleParams) -> tuple[np.ndarray, np.ndarray]:
    """(Q (15, 15), R (4, 4)): Bryson's rule with :data:`BRYSON_STATE_SCALES`, a force scale of
    :data:`BRYSON_FORCE_SCALE` and the engine's max_rate. ValueError without an engine."""
    engine = params.buoyancy_engine
    if engine is None:
        raise ValueError("vehicle.buoyancy_engine is required for glide control (the pump is an input)")
    q = np.diag(1.0 / BRYSON_STATE_SCALES ** 2)
    r = np.diag(1.0 / np.array([BRYSON_FORCE_SCALE] * 3 + [engine.max_rate]) ** 2)
    return q, r


def _weight(name: str, value, n: int) -> np.ndarray:
    w = np.asarray(value, dtype=float)
    if w.shape == (n,):
        w = np.diag(w)
    if w.shape != (n, n) or not np.all(np.isfinite(w)) or not np.allclose(w, w.T, rtol=0, atol=0):
        raise ValueError(f"{name} must be a finite symmetric ({n}, {n}) matrix or ({n},) diagonal, "
                         f"got shape {np.shape(value)}")
    return w


def _unit_scale(w: np.ndarray) -> np.ndarray:
    """Per-coordinate scale s with s_i^2 w_ii = 1 (1 where w_ii = 0)."""
    d = np.diag(w)
    return np.where(d > 0, 1.0 / np.sqrt(np.where(d > 0, d, 1.0)), 1.0)


def depth_of(state: State) -> np.ndarray:
    """Depth [m] (positive down) of the hull's origin: -z of MuJoCo's z-up world."""
    return -np.asarray(state.position, dtype=float)[..., 2]


class GlideLQR:
    """The LQR regulator of ``glide`` (a SteadyGlide of ``params``).

    Q (15, 15) or its diagonal (15,), R (4, 4) or (4,): weights on z and w (None:
    :func:`bryson_weights`); force_limit [N]: per-axis bound on u_int (None:
    :func:`movingmass.control.laws.actuator_force_limit`, 2 mbar g); step: the linearization's central
    difference step. Attributes: linearization, Q, R, riccati (the CARE solution P (15, 15)),
    gain K (4, 15) = R^-1 B^T P, force_limit.

    ValueError for a vehicle without an engine, bad weights, or a (A, B) that the CARE cannot
    stabilize (LinAlgError from scipy, re-raised as ValueError).
    """

    def __init__(self, params: VehicleParams, glide: SteadyGlide, Q=None, R=None,
                 force_limit: float | None = None, step: float = 1e-7):
        if not isinstance(glide, SteadyGlide):
            raise ValueError(f"glide must be a SteadyGlide, got {type(glide).__name__}")
        q0, r0 = bryson_weights(params)
        self.Q = q0 if Q is None else _weight("Q", Q, 15)
        self.R = r0 if R is None else _weight("R", R, 4)
        limit = actuator_force_limit(params) if force_limit is None else float(force_limit)
        if not np.isfinite(limit) or limit <= 0:
            raise ValueError(f"force_limit must be a positive force [N], got {force_limit!r}")
        if np.any(np.abs(glide.control) > limit):
            raise ValueError(f"force_limit {limit:g} N cannot hold the glide's mass (u0 = "
                             f"{np.asarray(glide.control).tolist()} N)")
        self.force_limit = limit
        self.params = params
        self._arrays = params.arrays()
        self.linearization = linearize_glide(params, glide, step)
        a, b = self.linearization.A, self.linearization.B
        # z spans 1e-4 m^3 to 0.2 rad, w 0.5 N to 1e-5 m^3/s: solved in units where the weights'
        # diagonals are 1 (z = S z~, w = S_w w~), the CARE is well scaled (its Schur vectors
        # lose ~1e4 x more digits unscaled: residual 4000 eps of its terms against ~eps scaled).
        sz, sw = _unit_scale(self.Q), _unit_scale(self.R)
        try:
            p_scaled = solve_continuous_are(a * sz / sz[:, None], b * sw / sz[:, None],
                                            self.Q * sz * sz[:, None], self.R * sw * sw[:, None])
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ValueError(f"no stabilizing LQR gain for this glide and these weights: {exc}") from None
        self.riccati = p_scaled / sz / sz[:, None]
        self.gain = np.linalg.solve(self.R, b.T @ self.riccati)
        self._last = (None, None)   # (State, command): control() and pump() of one stage share it

    @property
    def glide(self) -> SteadyGlide:
        return self.linearization.glide

    def care_residual(self) -> float:
        """max |A^T P + P A - P B R^-1 B^T P + Q| (same units as Q)."""
        a, b, p = self.linearization.A, self.linearization.B, self.riccati
        res = a.T @ p + p @ a - p @ b @ np.linalg.solve(self.R, b.T @ p) + self.Q
        return float(np.abs(res).max())

    def closed_loop_eigenvalues(self) -> np.ndarray:
        """Eigenvalues (15,) [1/s] of A - B K, sorted by decreasing real part."""
        ev = np.linalg.eigvals(self.linearization.A - self.linearization.B @ self.gain)
        return ev[np.argsort(-ev.real, kind="stable")]

    def command(self, state: State) -> tuple[np.ndarray, float]:
        """(u_int (3,) [N], pump rate [m^3/s]) at a State: w = -K z, the force clipped to
        +-force_limit, the rate to +-max_rate and to 0 at a stroke end when it pushes outward."""
        return self._law(self.linearization.coordinates(state), state.engine_volume)

    def command_from(self, gravity, angular_velocity, velocity, mass_position, mass_velocity,
                     engine_volume) -> tuple[np.ndarray, float]:
        """:meth:`command` from the heading-free quantities an observation holds: Gamma (3,),
        Omega, v, r, r-dot (3,) in body axes and dV (scalar or (1,)) [m^3]."""
        z = self.linearization.deviation(gravity, angular_velocity, velocity, mass_position,
                                         mass_velocity, engine_volume)
        return self._law(z, float(np.asarray(engine_volume).reshape(-1)[0]))

    def _law(self, z: np.ndarray, engine_volume) -> tuple[np.ndarray, float]:
        w = -self.gain @ z
        u = np.clip(self.glide.control + w[:3], -self.force_limit, self.force_limit)
        return u, float(pump_rate(w[3], engine_volume, self._arrays))

    def _cached(self, state: State):
        # MuJoCo's stage callback and the reference's right-hand side hand control() and pump()
        # the same State object: compute the command once for both.
        if self._last[0] is not state:
            self._last = (state, self.command(state))
        return self._last[1]

    def control(self, t, state: State) -> np.ndarray:
        """u_int(t, State) (3,) [N]: the force part of :meth:`command`."""
        return self._cached(state)[0].copy()

    def pump(self, t, state: State) -> float:
        """pump(t, State) [m^3/s]: the rate part of :meth:`command`."""
        return self._cached(state)[1]


class SawtoothPilot:
    """Dive to ``depth_bottom``, climb to ``depth_top``, repeat: two GlideLQRs, switched on depth.

    dive, climb: SteadyGlides of ``params`` (a dive: glide angle < 0; a climb: > 0); depth_top <
    depth_bottom [m] (depth positive down). In phase "dive" the dive's LQR flies; once the depth
    exceeds depth_bottom the phase becomes "climb" (the climb's LQR), and back to "dive" once the
    depth is less than depth_top (hysteresis: the glider is between the two when it switches).
    Q, R, force_limit: as :class:`GlideLQR`, for both. phase: the phase to start in (default
    "dive"). ValueError on bad glides or depths.

    :meth:`command` and :meth:`control` switch when the state calls for it (``decide=False``, or
    :attr:`regulator` directly, holds the phase: to switch at chosen instants only, e.g. between
    the segments of an integration, call :meth:`decide` there).
    """

    def __init__(self, params: VehicleParams, dive: SteadyGlide, climb: SteadyGlide, depth_top: float,
                 depth_bottom: float, Q=None, R=None, force_limit: float | None = None, phase: str = "dive"):
        for name, g, sign in (("dive", dive, -1.0), ("climb", climb, 1.0)):
            if not isinstance(g, SteadyGlide) or np.sign(g.glide_angle) != sign:
                raise ValueError(f"{name} must be a SteadyGlide with a {'negative' if sign < 0 else 'positive'} "
                                 f"glide angle, got {g!r}")
        top, bottom = float(depth_top), float(depth_bottom)
        if not (np.isfinite(top) and np.isfinite(bottom) and top < bottom):
            raise ValueError(f"need finite depth_top < depth_bottom [m], got {depth_top!r}, {depth_bottom!r}")
        if phase not in PHASES:
            raise ValueError(f"phase must be one of {PHASES}, got {phase!r}")
        self.depth_top, self.depth_bottom = top, bottom
        self.regulators = {"dive": GlideLQR(params, dive, Q, R, force_limit),
                           "climb": GlideLQR(params, climb, Q, R, force_limit)}
        self._phase = phase
        self.switches: list[tuple[str, float]] = []   # (new phase, depth [m]) of each switch

    @property
    def phase(self) -> str:
        """"dive" or "climb": which regulator flies."""
        return self._phase

    @property
    def regulator(self) -> GlideLQR:
        """The GlideLQR of the current phase."""
        return self.regulators[self._phase]

    def decide(self, state: State) -> str:
        """Switch the phase if the depth calls for it; returns the phase."""
        depth = float(depth_of(state))
        if self._phase == "dive" and depth > self.depth_bottom:
            self._phase = "climb"
            self.switches.append(("climb", depth))
        elif self._phase == "climb" and depth < self.depth_top:
            self._phase = "dive"
            self.switches.append(("dive", depth))
        return self._phase

    def command(self, state: State, decide: bool = True) -> tuple[np.ndarray, float]:
        """(u_int (3,) [N], pump rate [m^3/s]) of the current phase's LQR (after :meth:`decide`)."""
        if decide:
            self.decide(state)
        return self.regulator.command(state)

    def control(self, t, state: State) -> np.ndarray:
        """u_int(t, State) of the current phase (it may switch the phase: see the class doc)."""
        self.decide(state)
        return self.regulator.control(t, state)

    def pump(self, t, state: State) -> float:
        """pump(t, State) of the current phase (no decision: control() of the same stage made it)."""
        return self.regulator.pump(t, state)
