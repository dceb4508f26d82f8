"""Stability of steady glides: the linearization about a glide, its modes, and its checks (issue 11).

The mass is held by u = u_glide - K (r - r_p) - D r-dot about the glide's r_p (K, D (3,) [N/m],
[N s/m]; zero: the glide's constant force, a constant MuJoCo ctrl); the engine holds its volume.

* :func:`glide_stability`: the reference Jacobian (:func:`movingmass.analysis.glide.glide_jacobian`)
  with its two structural zeros removed exactly and split by the glide's mirror symmetry into the
  8 vertical-plane (longitudinal) and 6 lateral modes; stable or not, the least stable mode, and
  the phugoid-like mode (the slowest longitudinal pair).
* :func:`mujoco_linearization`: MuJoCo's own linearization of the same glide
  (``mujoco.mjd_transitionFD`` of the model with the plugin and the same law in mjcb_control).
* :func:`simulate_glide`, :func:`mode_start`, :func:`fit_modes`: runs from the glide plus a
  perturbation (reference DOP853 or MuJoCo RK4) and the decay rates and frequencies measured from
  them (linear prediction, Prony's method), to compare with the eigenvalues.

``python -m movingmass.analysis.glide_stability`` prints the numbers of docs/glider.md's
"Stability of glides".
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

import numpy as np
from scipy.linalg import expm, null_space
from scipy.optimize import linear_sum_assignment

from movingmass._linalg import quat_mul, quat_to_mat
from movingmass._progress import bar, meter
from movingmass.analysis.glide import (
    JACOBIAN_SLICE,
    SteadyGlide,
    depth_jacobian,
    glide_jacobian,
    jacobian_coordinates,
    steady_glide,
)
from movingmass.mujoco.mechanism import with_model_surfaces  # noqa: F401 (re-exported: the driver uses it too)
from movingmass.params import VehicleParams
from movingmass.reference.equations import case2_to_state, state_to_case2
from movingmass.state import State, gravity_direction, pitch_from_gravity

__all__ = ["GlideStability", "MujocoLinearization", "glide_stability", "mujoco_linearization",
           "glide_control", "simulate_glide", "mode_start", "fit_modes", "fit_mode", "match_eigenvalues",
           "glide_deviation", "nearby_start", "linear_bound", "depth_coupled", "fit_depth_mode",
           "quasi_static_depth_rate", "neutral_float", "float_heave_eigenvalues", "fit_float_heave",
           "depth_mode_shape", "with_model_surfaces"]

# Jacobian coordinates (q, Pi, P, r, P_mbar) that the mirror y -> -y (world and body) keeps
# (even: the vertical plane) or flips (odd: lateral). The attitude of pitch theta is
# q0 = (0, cos, 0, sin); the mirror maps q to (-w, x, -y, z) (the rotation's axis is a
# pseudovector; the sign keeps q0), Pi (pseudovector) to (-, +, -), P, r, P_mbar to (+, -, +).
_EVEN = np.array([1, 3, 5, 7, 9, 10, 12, 13, 15])
_ODD = np.array([0, 2, 4, 6, 8, 11, 14])
# Coupling of the two blocks, relative to the Jacobian's size, above which the glide is treated
# as not mirror-symmetric: central differences leave ~1e-9 relative; a real coupling is O(1).
_COUPLING_RTOL = 1e-6
ZERO_GAINS = (0.0, 0.0, 0.0)


def _gains(name: str, k) -> np.ndarray:
    arr = np.asarray(k, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be three finite gains, got {k!r}")
    return arr


def _check(params, glide) -> None:
    if not isinstance(params, VehicleParams):
        raise ValueError(f"params must be a VehicleParams, got {type(params).__name__}")
    if not isinstance(glide, SteadyGlide):
        raise ValueError(f"glide must be a SteadyGlide, got {type(glide).__name__}")


def match_eigenvalues(a, b) -> np.ndarray:
    """The permutation p with b[p] closest to a (minimum total |a - b[p]|); a, b (n,) complex."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        raise ValueError(f"cannot match {a.size} eigenvalues with {b.size}")
    rows, cols = linear_sum_assignment(np.abs(a[:, None] - b[None, :]))
    return cols[np.argsort(rows)]


# ----- the reference linearization ------------------------------------------------------------------
def _structural_bases(glide: SteadyGlide, depth: bool = False):
    """Orthonormal (16, 8) and (16, 6) bases of the longitudinal and lateral coordinates without
    the two structural zeros: the quaternion's norm w (a left null vector: |q| is conserved, so
    J maps into w-perp) and the heading h (a right null vector: turning the glide about the
    vertical changes no force). In the basis (h, C, w) the Jacobian is [[0, *, *], [0, C^T J C,
    *], [0, 0, 0]], so C^T J C has exactly the other 14 eigenvalues. With ``depth`` the
    coordinates are glide_jacobian's 17 (b_z first, vertical-plane: the mirror keeps it) and the
    bases (17, 9) and (17, 6)."""
    off = 1 if depth else 0
    n = JACOBIAN_SLICE.stop - JACOBIAN_SLICE.start + off
    q0 = np.asarray(glide.quaternion)
    w, h = np.zeros(n), np.zeros(n)
    w[off:off + 4] = q0
    h[off:off + 4] = 0.5 * quat_mul(np.array([0.0, 0.0, 0.0, 1.0]), q0)   # d/dpsi of exp(psi k / 2) q0
    eye = np.eye(n)
    even = eye[:, np.r_[0, _EVEN + 1]] if depth else eye[:, _EVEN]
    odd = eye[:, _ODD + off]
    return even @ null_space((even.T @ w)[None, :]), odd @ null_space((odd.T @ h)[None, :])


def _sorted(ev: np.ndarray) -> np.ndarray:
    """Decreasing real part; of a conjugate pair the positive imaginary part first."""
    return ev[np.lexsort((-ev.imag, -ev.real))]


def depth_coupled(params: VehicleParams, glide: SteadyGlide, K=(0.0, 0.0, 0.0), D=(0.0, 0.0, 0.0),
                  step: float = 1e-7) -> bool:
    """Whether the glide's linearization keeps the depth as a state: a water column
    (``params.has_ocean``) whose buoyancy changes with the depth there, i.e. a column of the
    17-coordinate Jacobian along b_z that is not exactly zero (a constant-density table with an
    incompressible hull, or its held end beyond the table, leaves it exactly zero: the depth is
    then a structural zero like the heading, and the 14 modes are today's, bit for bit):
    :func:`movingmass.analysis.glide.depth_jacobian` is not None."""
    return depth_jacobian(params, glide, _gains("K", K), _gains("D", D), step) is not None


def _modes(params, glide, K, D, step, depth=False, jac=None):
    """(eigenvalues, longitudinal, lateral) of the glide's Jacobian (``jac`` when the caller has
    it, else glide_jacobian's at ``step``) without its structural zeros."""
    if jac is None:
        jac = glide_jacobian(params, glide, K, D, step, depth=depth)
    c_long, c_lat = _structural_bases(glide, depth)
    c = np.hstack([c_long, c_lat])
    m = c.T @ jac @ c
    k = c_long.shape[1]
    coupling = max(np.abs(m[:k, k:]).max(), np.abs(m[k:, :k]).max()) / np.abs(m).max()
    if coupling > _COUPLING_RTOL:
        return np.linalg.eigvals(m), None, None
    lon, lat = np.linalg.eigvals(m[:k, :k]), np.linalg.eigvals(m[k:, k:])
    return np.concatenate([lon, lat]), lon, lat


@dataclasses.dataclass(frozen=True)
class GlideStability:
    """The modes of a glide under u = u_glide - K (r - r_p) - D r-dot. Eigenvalues [1/s].

    eigenvalues (14,) complex, decreasing real part (the two structural zeros removed); (15,)
    when depth_state (a water column whose buoyancy changes with depth: the depth is a state,
    docs/stability.md "Glides in a water column"); depth_mode (None without depth_state): the
    eigenvalues in which the depth's participation factor exceeds 1/4 (a glide: one, real; a
    neutral float: its heave pair);
    longitudinal (8,) ((9,) with depth_state), lateral (6,): the vertical-plane and out-of-plane modes (None if the
    vehicle is not mirror-symmetric about its e1-e3 plane); tolerance: the real parts' estimated
    error (central differences at step and 10 step); stable: every real part below -tolerance;
    least_stable: eigenvalues[0], least_stable_kind "longitudinal", "lateral" (or None);
    phugoid: the slowest longitudinal pair (the two longitudinal eigenvalues of smallest modulus
    beyond the tolerance of zero, the depth mode aside: a conjugate pair, or two real ones when overdamped), with its
    period 2 pi / |Im| [s] (None when overdamped) and damping ratio -Re/|lambda| (overdamped:
    -(l1 + l2) / (2 sqrt(l1 l2)) > 1; None when the two real ones differ in sign); all three None
    when the slowest is real and the next complex (no such pair).
    """

    eigenvalues: np.ndarray
    longitudinal: np.ndarray | None
    lateral: np.ndarray | None
    tolerance: float
    stable: bool
    least_stable: complex
    least_stable_kind: str | None
    phugoid: np.ndarray | None
    phugoid_period_s: float | None
    phugoid_damping_ratio: float | None
    K: np.ndarray
    D: np.ndarray
    depth_state: bool = False
    depth_mode: np.ndarray | None = None

    def kind_of(self, mode: complex) -> str | None:
        """"longitudinal" or "lateral": the family of the eigenvalue nearest ``mode`` (None if
        the modes are not split)."""
        if self.longitudinal is None:
            return None
        lateral = np.abs(self.lateral - mode).min() < np.abs(self.longitudinal - mode).min()
        return "lateral" if lateral else "longitudinal"

    def to_dict(self) -> dict:
        """JSON-ready: eigenvalues as [re, im] pairs (the glide command's --stability keys)."""
        pairs = lambda ev: None if ev is None else [[float(z.real), float(z.imag)] for z in ev]
        return {"eigenvalues": pairs(self.eigenvalues), "stable": bool(self.stable),
                "phugoid_period_s": self.phugoid_period_s, "phugoid_damping_ratio": self.phugoid_damping_ratio,
                "phugoid_eigenvalues": pairs(self.phugoid),
                "least_stable_mode": self.least_stable_kind, "eigenvalue_tolerance": float(self.tolerance),
                "stability_gains": {"K": self.K.tolist(), "D": self.D.tolist()},
                "depth_state": bool(self.depth_state), "depth_mode_eigenvalues": pairs(self.depth_mode)}


def _phugoid(lon: np.ndarray, tol: float):
    """(pair, period, damping ratio) of the slowest longitudinal pair, or Nones."""
    ev = lon[np.abs(lon) > tol]
    ev = ev[np.argsort(np.abs(ev), kind="stable")]
    if ev.size < 2:
        return None, None, None
    first = ev[0]
    if abs(first.imag) > tol:
        pair = np.array([first.real + 1j * abs(first.imag), first.real - 1j * abs(first.imag)])
        return pair, float(2 * np.pi / abs(first.imag)), float(-first.real / abs(first))
    second = ev[1]
    if abs(second.imag) > tol:
        # The slowest is real, the next one of a complex pair (the Slocum's hold law at -26 deg):
        # the two slowest are no pair; their real parts would be numbers that are no eigenvalue.
        return None, None, None
    pair = np.array([first.real, second.real], dtype=complex)
    if first.real * second.real <= 0:
        return pair, None, None
    l1, l2 = first.real, second.real
    return pair, None, float(-(l1 + l2) / (2 * np.sqrt(l1 * l2)))


def glide_stability(params: VehicleParams, glide: SteadyGlide, K=(0.0, 0.0, 0.0), D=(0.0, 0.0, 0.0),
                    step: float = 1e-7) -> GlideStability:
    """The modes of ``glide`` (a SteadyGlide of ``params``) with the mass held by u = u_glide -
    K (r - r_p) - D r-dot; see :class:`GlideStability`. ``step``: of the central differences.

    ValueError for params or glide of the wrong type, or gains that are not three finite numbers.
    """
    _check(params, glide)
    K, D = _gains("K", K), _gains("D", D)
    if not np.isfinite(step) or step <= 0:
        raise ValueError(f"step must be a positive number, got {step!r}")
    column = depth_jacobian(params, glide, K, D, step)   # the Jacobian with the depth, or None
    depth = column is not None
    ev, lon, lat = _modes(params, glide, K, D, step, depth, column)
    coarse, _, _ = _modes(params, glide, K, D, 10 * step, depth)
    # Error estimate: twice the change from step to 10 step. Round-off (~1/step) makes the change
    # 0.9-1.1 times the error at step; a Jordan block (a neutral mass under K = 0) splits by the
    # square root of the round-off, and the change is (1 - 10^-1/2) = 0.68 of the split: twice
    # the change covers both. (Truncation, ~step^2, is then overestimated, which is safe.)
    tol = 2.0 * float(np.abs(ev - coarse[match_eigenvalues(ev, coarse)]).max())
    mode = _depth_mode(glide, column) if depth else None
    order = np.lexsort((-ev.imag, -ev.real))
    ev = ev[order]
    kind = None
    if lon is not None:
        kind = "longitudinal" if order[0] < lon.size else "lateral"
        pair, period, zeta = _phugoid(lon if mode is None else _without(lon, mode), tol)
        lon, lat = _sorted(lon), _sorted(lat)
    else:
        pair = period = zeta = None
    return GlideStability(ev, lon, lat, tol, bool(ev[0].real < -tol), complex(ev[0]), kind, pair, period,
                          zeta, K, D, depth, mode)


# A mode is the depth's when the depth's participation factor in it exceeds this: the factors sum
# to 1 over the modes, a glide's depth mode holds ~1, a float's heave pair 1/2 each.
_DEPTH_PARTICIPATION = 0.25


def _depth_mode(glide, jac: np.ndarray) -> np.ndarray:
    """The depth mode: the eigenvalues (decreasing real part) of C^T J C (J = ``jac``,
    glide_jacobian with the depth, C the bases of :func:`_structural_bases`) whose depth participation factor
    |(e_d . v_k)(w_k . e_d)| (right and left eigenvectors in the 17 coordinates, w_k . v_k = 1;
    unit-free) exceeds _DEPTH_PARTICIPATION (or is the largest): one real mode for a glide, a
    pair for a float."""
    from scipy.linalg import eig
    c = np.hstack(_structural_bases(glide, True))
    ev, left, right = eig(c.T @ jac @ c, left=True, right=True)
    v, w = c @ right, c @ left.conj()                      # columns: v_k, w_k (w_k^T J = lambda_k w_k^T)
    share = np.abs(v[0] * w[0] / np.sum(w * v, axis=0))
    keep = (share > _DEPTH_PARTICIPATION) | (share == share.max())   # never none
    return _sorted(ev[keep])


def _without(ev: np.ndarray, modes: np.ndarray) -> np.ndarray:
    """ev without the eigenvalue nearest each of ``modes``."""
    keep = np.ones(ev.size, dtype=bool)
    for z in modes:
        dist = np.where(keep, np.abs(ev - z), np.inf)
        keep[np.argmin(dist)] = False
    return ev[keep]


# ----- MuJoCo's linearization ------------------------------------------------------------------------
def glide_control(glide: SteadyGlide, K=(0.0, 0.0, 0.0), D=(0.0, 0.0, 0.0)):
    """u(t, State) = u_glide - K (r - r_p) - D r-dot [N] (body axes): the law of this module,
    :func:`movingmass.control.laws.hold_mass` about the glide."""
    from movingmass.control.laws import hold_mass
    return hold_mass(glide.mass_position, glide.control, _gains("K", K), _gains("D", D))


@dataclasses.dataclass(frozen=True)
class MujocoLinearization:
    """MuJoCo's linearization at a glide (semi-implicit Euler at dt; tangent coordinates
    (dqpos (nv), qvel (nv), act (na)) of ``mjd_transitionFD``).

    transition (n, n): the one-step map A_d; jacobian (n, n): the continuous-time Jacobian it
    contains (rows of qvel: (A_d - I)/dt, exact for semi-implicit Euler, v' = v + dt a(x); rows
    of qpos: the kinematics dq' = dq + dt v', read back from A_d); eigenvalues (2 nv + na - 5,)
    of jacobian and transition_eigenvalues (same) log(mu)/dt of A_d (first order in dt), both
    without the five structural modes (hull position, heading, engine volume; four in a water
    column that keeps the depth as a state, :func:`depth_coupled`); euler_defect: max |A_d[qpos] -
    I - dt A_d[qvel]|, the check that the step is semi-implicit Euler.

    The count is the template's: models/glider (nv 9, na 1) 14, 15 with the depth, as
    :func:`glide_stability`; models/slocum has its rudder hinge as well (nv 10): those and the
    rudder servo's own pair, the roots of I s^2 + kv s + kp (I the hinge's armature), 16 and 17
    with the depth (its own compressibility keeps the depth even in uniform water).
    docs/stability.md, "MuJoCo's linearization per model".
    """

    transition: np.ndarray
    jacobian: np.ndarray
    eigenvalues: np.ndarray
    transition_eigenvalues: np.ndarray
    euler_defect: float
    dt: float


def _mujoco_structural(lay, glide: SteadyGlide, nv: int, n: int, depth: bool = False):
    """Orthonormal (n, n - 5) basis without the right null vectors (hull position: 3; heading: the
    rotation about the world vertical, which turns the attitude by R^T k in body axes and the
    world velocity by k x v) and the left null vector (the engine's volume, held); (n, n - 4)
    with ``depth``, where the height is a state (a water column: :func:`depth_coupled`)."""
    k = np.array([0.0, 0.0, 1.0])
    right = [np.eye(n)[lay.dof_free[i]] for i in range(2 if depth else 3)]
    h = np.zeros(n)
    h[lay.dof_free[3:]] = quat_to_mat(np.asarray(glide.quaternion)).T @ k
    h[nv + lay.dof_free[:3]] = np.cross(k, glide.world_velocity)
    right.append(h)
    left = np.eye(n)[2 * nv + lay.engine_act]
    return null_space(np.array(right + [left]))


def mujoco_linearization(params: VehicleParams, glide: SteadyGlide, K=(0.0, 0.0, 0.0), D=(0.0, 0.0, 0.0),
                         dt: float = 1e-3, eps: float = 1e-6, template: str = "glider",
                         hydro: str = "plugin") -> MujocoLinearization:
    """``mujoco.mjd_transitionFD`` (centred, eps) of the MuJoCo model of ``params`` (folder
    ``template``, backend ``hydro``) at ``glide`` with the same law as :func:`glide_stability`
    in mjcb_control (so in the step's one stage). MuJoCo refuses RK4 there: the step is its
    semi-implicit Euler at dt [s]. See :class:`MujocoLinearization`.

    ValueError for bad arguments, a model without a buoyancy engine, or one whose moving mass is
    not on three slides (models/seawing, read by its mechanism).
    """
    import mujoco

    from movingmass.mujoco.layout import VehicleLayout, has_fixed_layout
    from movingmass.mujoco.model import build_model
    from movingmass.mujoco.simulate import check_warnings, control_installed

    _check(params, glide)
    if not np.isfinite(dt) or dt <= 0 or not np.isfinite(eps) or eps <= 0:
        raise ValueError(f"dt and eps must be positive numbers, got {dt!r}, {eps!r}")
    m = build_model(params, hydro, timestep=dt, integrator="Euler", model=template)
    if not has_fixed_layout(m):
        raise ValueError(f"mujoco_linearization needs a model whose moving mass is on three slides driven by "
                         f"three forces (the hold law's u); {template!r} is read by its mechanism (models/seawing: "
                         f"a battery on a slide and a hinge)")
    d = mujoco.MjData(m)
    lay = VehicleLayout(m)
    if lay.engine_act < 0:
        raise ValueError("mujoco_linearization needs a vehicle with a buoyancy engine (the glide's dV)")
    lay.set_state(d, glide.state())
    nv = m.nv
    n = 2 * nv + m.na
    a_d = np.zeros((n, n))
    with control_installed(m, d, glide_control(glide, K, D), lay):
        mujoco.mj_forward(m, d)
        mujoco.mjd_transitionFD(m, d, eps, True, a_d, None, None, None)
    check_warnings(d, " (mjd_transitionFD)")
    eye = np.eye(n)
    jac = (a_d - eye) / dt
    pos, vel = slice(0, nv), slice(nv, 2 * nv)
    # Semi-implicit Euler: q' = q + dt v', so A_d[q] = I + dt A_d[v]; the rows of q of the
    # continuous Jacobian are then A_d[v] - dt J[v] (= [0, I, 0] to round-off).
    defect = float(np.abs(a_d[pos] - eye[pos] - dt * a_d[vel]).max())
    jac[pos] = a_d[vel] - dt * jac[vel]
    c = _mujoco_structural(lay, glide, nv, n, depth_coupled(params, glide, K, D))
    ev = np.linalg.eigvals(c.T @ jac @ c)
    ev_d = np.log(np.linalg.eigvals(c.T @ a_d @ c).astype(complex)) / dt
    return MujocoLinearization(a_d, jac, _sorted(ev), _sorted(ev_d), defect, float(dt))


# ----- runs from a perturbed glide ------------------------------------------------------------------
def simulate_glide(params: VehicleParams, glide: SteadyGlide, initial: State, t, K=(0.0, 0.0, 0.0),
                   D=(0.0, 0.0, 0.0), model: str = "reference", dt: float = 1e-3, progress=None) -> State:
    """States (T, ...) at times t [s] from ``initial`` under the law about ``glide``: model
    "reference" (DOP853 at rtol 1e-12 on the Case 1 equations, not the Case 2 field of the
    Jacobian) or "mujoco" (the glider model with the plugin, RK4 at dt, the law at every stage).
    ValueError for a bad model; the models' own errors otherwise."""
    _check(params, glide)
    control = glide_control(glide, K, D)
    if model == "reference":
        from movingmass.reference.equations import case1_rhs, case1_to_state, state_to_case1
        from movingmass.reference.integrate import reference
        arrays = params.arrays()
        return case1_to_state(reference(case1_rhs, state_to_case1(initial, arrays), t, arrays, control,
                                        progress=progress), arrays)
    if model == "mujoco":
        from movingmass.mujoco.simulate import simulate_mujoco
        return simulate_mujoco(params, initial, t, control, template="glider", dt=dt, hydro="plugin",
                               progress=progress)
    raise ValueError(f"model must be 'reference' or 'mujoco', got {model!r}")


def glide_deviation(glide: SteadyGlide, states: State) -> dict:
    """Deviations (T,) of states (T, ...) from ``glide``: "speed" [m/s], "alpha", "pitch" [rad]
    (vertical plane), "sideslip" beta [rad], "omega" (T, 3) [rad/s] and "gamma" (T, 3) (Gamma -
    Gamma_glide, heading-free attitude). Pitch is asin(-Gamma_1), nose up positive."""
    v = np.asarray(states.velocity)
    speed = np.linalg.norm(v, axis=-1)
    gam = gravity_direction(np.asarray(states.quaternion))
    gam0 = np.array([-np.sin(glide.pitch), 0.0, np.cos(glide.pitch)])
    return {"speed": speed - glide.speed, "alpha": np.arctan2(v[..., 2], v[..., 0]) - glide.alpha,
            "pitch": pitch_from_gravity(gam) - glide.pitch,
            "sideslip": np.arcsin(np.clip(v[..., 1] / speed, -1, 1)), "omega": np.asarray(states.angular_velocity),
            "gamma": gam - gam0}


def mode_start(params: VehicleParams, glide: SteadyGlide, mode: complex, amplitude: float, K=(0.0, 0.0, 0.0),
               D=(0.0, 0.0, 0.0), step: float = 1e-7) -> State:
    """The glide's State plus ``amplitude`` times the real part of the eigenvector of the
    eigenvalue nearest ``mode`` [1/s] (of :func:`glide_stability`'s Jacobian, with the depth
    where :func:`depth_coupled`), scaled so that the largest of |Delta Gamma| (rad, to first
    order) and |Delta v| / V is ``amplitude``; for the depth mode (the eigenvalue nearest
    ``mode`` is :attr:`GlideStability.depth_mode`), so that the depth moves by ``amplitude``
    [m] (down). A run from it follows e^(mode t) to first order; the rest is O(amplitude^2)."""
    _check(params, glide)
    amplitude = float(amplitude)
    if not np.isfinite(amplitude) or amplitude <= 0:
        raise ValueError(f"amplitude must be a positive number, got {amplitude!r}")
    K, D = _gains("K", K), _gains("D", D)
    column = depth_jacobian(params, glide, K, D, step)   # the Jacobian with the depth, or None
    depth = column is not None
    jac = column if depth else glide_jacobian(params, glide, K, D, step)
    w, vecs = np.linalg.eig(jac)
    k = np.argmin(np.abs(w - mode))
    vec = vecs[:, k].real
    arrays = params.arrays()
    y0 = state_to_case2(glide.state(), arrays)
    coords = jacobian_coordinates(depth)

    def start(scale):
        y = y0.copy()
        y[coords] += scale * vec
        return case2_to_state(y, arrays)

    if depth and k in {int(np.argmin(np.abs(w - z))) for z in _depth_mode(glide, jac)}:   # glide_stability's depth_mode
        return start(-amplitude / vec[0])   # b_z is the first coordinate; the depth is -b_z
    dev = glide_deviation(glide, start(1e-6))   # the size per unit of vec, to first order
    size = max(np.abs(dev["gamma"]).max(), np.linalg.norm(start(1e-6).velocity - glide.velocity) / glide.speed)
    return start(amplitude * 1e-6 / size)


def fit_modes(t, signals, order: int) -> np.ndarray:
    """Eigenvalues [1/s] (order,) of the linear recurrence that best predicts the samples:
    Prony's method on signals (T,) or (T, k) at uniform times t (T,) [s]. A sum of ``order``
    exponentials e^(lambda t) (a conjugate pair counts two) is reproduced exactly; each channel
    shares the coefficients (the modes), not the amplitudes. ValueError for uneven t or too few
    samples."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(signals, dtype=float)
    y = y[:, None] if y.ndim == 1 else y
    if order < 1 or y.shape[0] != t.size or t.size < 2 * order + 2:
        raise ValueError(f"fit_modes needs order >= 1 and at least 2 order + 2 samples, got order {order} "
                         f"and {t.size} samples for {y.shape[0]} rows")
    h = np.diff(t)
    if not np.allclose(h, h[0], rtol=1e-9, atol=0):
        raise ValueError("fit_modes needs uniformly spaced sample times")
    rows = [np.column_stack([y[k:y.shape[0] - order + k, j] for k in range(order)]) for j in range(y.shape[1])]
    lhs = np.vstack(rows)
    rhs = np.concatenate([y[order:, j] for j in range(y.shape[1])])
    coef = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
    roots = np.roots(np.concatenate([[1.0], -coef[::-1]]))
    return _sorted(np.log(roots.astype(complex)) / h[0])


_LONGITUDINAL_CHANNELS = ("speed", "pitch", "alpha")
_LATERAL_CHANNELS = ("sideslip", "omega1", "omega3", "gamma2")


def _channels(glide: SteadyGlide, states: State, names) -> np.ndarray:
    dev = glide_deviation(glide, states)
    dev = dict(dev, speed=dev["speed"] / glide.speed, omega1=dev["omega"][:, 0], omega3=dev["omega"][:, 2],
               gamma2=dev["gamma"][:, 1])
    return np.column_stack([dev[n] for n in names])


def fit_mode(params: VehicleParams, glide: SteadyGlide, mode: complex, amplitude: float, horizon: float,
             K=(0.0, 0.0, 0.0), D=(0.0, 0.0, 0.0), model: str = "reference", interval: float = 0.05,
             progress=None) -> np.ndarray:
    """The eigenvalue(s) [1/s] measured from a run: from :func:`mode_start` (the mode nearest
    ``mode``, size ``amplitude``) over ``horizon`` [s] with ``model``, :func:`fit_modes` of the
    deviations sampled every ``interval`` [s]: speed/V, pitch and alpha for a vertical-plane mode,
    sideslip, roll and yaw rate and Gamma_2 for a lateral one (the other family is excited only
    at second order); order 2 (the pair) for a complex mode, 1 for a real one."""
    kind = glide_stability(params, glide, K, D).kind_of(mode)
    if kind is None:
        raise ValueError("fit_mode needs a mirror-symmetric glide (longitudinal and lateral modes apart)")
    t = np.arange(0.0, float(horizon) + 0.5 * interval, interval)
    states = simulate_glide(params, glide, mode_start(params, glide, mode, amplitude, K, D), t, K, D,
                            model=model, progress=progress)
    names = _LATERAL_CHANNELS if kind == "lateral" else _LONGITUDINAL_CHANNELS
    return fit_modes(t, _channels(glide, states, names), 2 if abs(complex(mode).imag) > 0 else 1)


# ----- the depth mode in a water column (docs/stability.md, "Glides in a water column") ---------
def fit_depth_mode(params: VehicleParams, glide: SteadyGlide, horizon: float, amplitude: float = 1.0,
                   K=(0.0, 0.0, 0.0), D=(0.0, 0.0, 0.0), model: str = "mujoco", dt: float = 1e-3) -> dict:
    """The depth mode's rate [1/s] measured from two runs from the glide plus and minus
    ``amplitude`` [m] of depth along its eigenvector (:func:`mode_start`): d+(t), d-(t) the
    hull origin's depths, delta(t) = (d+ - d-) / 2 (odd in the amplitude: its error is
    O(amplitude^2)), and rate(T) = ln(delta(T) / delta(0)) / T at T = horizon / 2 and horizon.

    A glide in a column is not an equilibrium (it sinks or rises through the column, so its
    linearization drifts along its path), so rate(T) = lambda + lambda-dot T / 2 + O(T^2): the
    Richardson step 2 rate(T/2) - rate(T) ("extrapolated") removes the drift. Returns {"rate_half",
    "rate", "extrapolated", "eigenvalue"}. ValueError without a depth mode."""
    stab = glide_stability(params, glide, K, D)
    if stab.depth_mode is None or stab.depth_mode.size != 1:
        raise ValueError("fit_depth_mode needs a real depth mode (a glide in a water column whose buoyancy "
                         "changes with the depth)")
    lam = complex(stab.depth_mode[0]).real
    arrays = params.arrays()
    y0 = state_to_case2(glide.state(), arrays)
    dy = state_to_case2(mode_start(params, glide, lam, amplitude, K, D), arrays) - y0
    t = np.array([0.0, 0.5 * float(horizon), float(horizon)])
    depths = [-simulate_glide(params, glide, case2_to_state(y0 + sign * dy, arrays), t, K, D, model=model,
                              dt=dt).position[:, 2] for sign in (1.0, -1.0)]
    delta = 0.5 * (depths[0] - depths[1])
    half, full = (float(np.log(delta[i] / delta[0]) / t[i]) for i in (1, 2))
    return {"rate_half": half, "rate": full, "extrapolated": 2.0 * half - full, "eigenvalue": lam}


_SHAPE_QUANTITIES = ("speed", "pitch", "alpha")


def depth_mode_shape(params: VehicleParams, glide: SteadyGlide, horizon: float = 20.0, amplitude: float = 1.0,
                     K=(0.0, 0.0, 0.0), D=(0.0, 0.0, 0.0), model: str = "mujoco", dt: float = 1e-3) -> dict:
    """The depth mode's shape, (speed [m/s], pitch, alpha [rad]) per metre of depth: "eigenvector",
    of the eigenvector (:func:`mode_start`, to first order); "run", of the half-difference of two
    runs from the glide with only its depth moved by +- ``amplitude`` [m] (everything else at the
    glide's values), at ``horizon`` [s]: the faster modes have died out by then, and what is left
    is the slow mode, so the run finds the eigenvector's shape by itself (up to the drift of the
    mode along the glide's path, relative O(|lambda| horizon)). ValueError without a depth mode."""
    stab = glide_stability(params, glide, K, D)
    if stab.depth_mode is None or stab.depth_mode.size != 1:
        raise ValueError("depth_mode_shape needs a real depth mode (a glide in a water column whose buoyancy "
                         "changes with the depth)")
    lam = complex(stab.depth_mode[0]).real

    def shape(plus: State, minus: State) -> np.ndarray:
        dp, dm = glide_deviation(glide, plus), glide_deviation(glide, minus)
        depth = 0.5 * (-np.asarray(plus.position)[..., 2] + np.asarray(minus.position)[..., 2])
        return np.array([0.5 * (dp[k] - dm[k]) / depth for k in _SHAPE_QUANTITIES])

    arrays = params.arrays()
    y0 = state_to_case2(glide.state(), arrays)
    dy = 1e-6 * (state_to_case2(mode_start(params, glide, lam, 1.0, K, D), arrays) - y0)   # first order
    vec = shape(case2_to_state(y0 + dy, arrays), case2_to_state(y0 - dy, arrays))
    t = np.array([0.0, float(horizon)])
    runs = [simulate_glide(params, glide, glide.state(position=(0.0, 0.0, -glide.depth - sign * amplitude)), t, K, D,
                           model=model, dt=dt) for sign in (1.0, -1.0)]
    last = [s._replace(**{f: np.asarray(getattr(s, f))[-1:] for f in s._fields}) for s in runs]
    return {"quantities": list(_SHAPE_QUANTITIES), "eigenvector": vec, "run": shape(*last)[:, 0], "eigenvalue": lam}


def fit_float_heave(params: VehicleParams, float_: SteadyGlide, amplitude: float, near: complex, K=(0.0, 0.0, 0.0),
                    D=(0.0, 0.0, 0.0), horizon: float = 400.0, settle: float = 20.0, dt: float = 5e-3,
                    model: str = "mujoco") -> complex:
    """The heave eigenvalue [1/s] measured from a run of :func:`neutral_float` started
    ``amplitude`` [m] higher, everything else at rest: Prony's method (order 2) on its depth sampled
    every 1 s over [settle, horizon] [s] (after the mass spring's transient), the root nearest
    ``near``. ``model``, ``dt``: of :func:`simulate_glide`."""
    t = np.arange(0.0, float(horizon), 1.0)
    start = float_.state()
    start = start._replace(position=start.position + np.array([0.0, 0.0, float(amplitude)]))
    run = simulate_glide(params, float_, start, t, K, D, model=model, dt=dt)
    keep = t >= settle
    f = fit_modes(t[keep], run.position[keep, 2] + float_.depth, 2)
    return complex(f[np.argmin(np.abs(f - near))])


def quasi_static_depth_rate(params: VehicleParams, glide: SteadyGlide, K, delta: float = 1.0) -> float:
    """dW/dz [1/s] along the steady glides of the glide's controls at depths d +- ``delta`` [m]:
    W the vertical velocity (up, world), the engine at the glide's volume, the mass at rest where
    the law u_glide - K (r - r_p) holds it. Each is a root solve (scipy.optimize.root from the
    glide) of the reference field's five vertical-plane balances (pitch moment, the hull's and the
    mass's momenta along e1 and e3) for (v1, v3, pitch, r1, r3): no Jacobian, no eigenvalues. The
    depth mode's eigenvalue is this rate up to the singular-perturbation correction, relative
    O(|lambda| / |the other longitudinal modes|) (docs/stability.md). ValueError if a solve fails."""
    from scipy.optimize import root

    from movingmass.analysis.glide import glide_quaternion
    from movingmass.reference.equations import case2_rhs
    _check(params, glide)
    arrays = params.arrays()
    control = glide_control(glide, K)
    x0 = np.array([glide.velocity[0], glide.velocity[2], glide.pitch, glide.mass_position[0], glide.mass_position[2]])
    rows = [8, 10, 12, 16, 18]   # Pi_2, P_1, P_3, P_mbar,1, P_mbar,3 of the full Case 2 state

    def state(x, depth):
        return State(np.array([0.0, 0.0, -depth]), glide_quaternion(x[2]), np.zeros(3), np.array([x[0], 0.0, x[1]]),
                     np.array([x[3], 0.0, x[4]]), np.zeros(3), glide.engine_volume)

    def rise(depth):
        fun = lambda x: case2_rhs(0.0, state_to_case2(state(x, depth), arrays), arrays, control)[rows]  # noqa: E731
        sol = root(fun, x0, method="hybr", options={"xtol": 1e-14})
        if np.abs(fun(sol.x)).max() > 1e-10:   # N, N m: round-off of ~100 N terms is 1e-14
            raise ValueError(f"quasi_static_depth_rate: no steady glide of these controls at {depth:g} m "
                             f"({sol.message})")
        s = state(sol.x, depth)
        return float((quat_to_mat(s.quaternion) @ s.velocity)[2])

    return float(-(rise(glide.depth + delta) - rise(glide.depth - delta)) / (2.0 * delta))


def neutral_float(params: VehicleParams, depth: float, mass_z: float) -> SteadyGlide:
    """The vehicle at rest, level (pitch 0), the mass at (0, 0, mass_z) [m] held by u = -mbar g
    Gamma, the engine at the volume that makes it neutral (m0 = 0) at ``depth`` [m]: an exact
    equilibrium of the column (a SteadyGlide of speed 0). ValueError if that volume is outside
    the engine's stroke (or there is no engine)."""
    from movingmass.analysis.glide import buoyancy_at, check_depth
    depth = check_depth(depth)
    base, rho_e = buoyancy_at(params, depth)
    dv = base / rho_e
    engine = params.buoyancy_engine
    lo, hi = engine.volume_range if engine is not None else (0.0, 0.0)
    if not lo <= dv <= hi:
        raise ValueError(f"neutral buoyancy at {depth:g} m needs the engine at {dv:.6g} m^3, outside its stroke "
                         f"[{lo:.6g}, {hi:.6g}] m^3")
    gamma = np.array([0.0, 0.0, 1.0])
    return SteadyGlide(0.0, 0.0, 0.0, 0.0, 0.0, float(dv), np.array([0.0, 0.0, float(mass_z)]), np.zeros(3),
                       -params.moving_mass * params.gravity * gamma, float(depth))


def float_heave_eigenvalues(params: VehicleParams, float_: SteadyGlide, K3: float, D3: float) -> np.ndarray:
    """The closed form (4,) [1/s] of the heave of :func:`neutral_float` (docs/stability.md): the hull
    (m_h = m_b + Theta_33, linear damping c = D_lin,v3) and the mass mbar joined by the law's
    spring K3 and damper D3 along e3 (vertical), the hull's buoyancy stiffness k_b = g dB/dd,

        (m_h s^2 + (c + D3) s + K3 + k_b)(mbar s^2 + D3 s + K3) - (D3 s + K3)^2 = 0,

    B(d) = rho(d_B) V0 (1 - eps p(d_B)) + rho(d_e) dV; rho and d rho/dd from the profile's table
    (np.interp and the segment's slope), p = g integral_0^d rho by quadrature: none of
    movingmass.reference.ocean. Stiff mass (K3 -> inf): s^2 = -k_b / (m_h + mbar). ValueError
    for a vehicle with lift/drag (singular at rest) or off the e3 axis (heave then couples)."""
    from scipy.integrate import quad
    if params.lift_drag is not None:
        raise ValueError("float_heave_eigenvalues: a vehicle without lift_drag (its linearization at rest is singular)")
    engine = params.buoyancy_engine
    r_e = np.zeros(3) if engine is None else np.asarray(engine.position, dtype=float)
    off = [np.asarray(params.hull_centre)[:2], r_e[:2], np.asarray(params.hull_cg)[:2], float_.mass_position[:2],
           params.theta[5, :5], params.theta[:5, 5]]
    if any(np.any(x) for x in off) or float_.speed != 0 or float_.pitch != 0:
        raise ValueError("float_heave_eigenvalues needs a level float at rest with the centre of buoyancy, the engine, "
                         "the CG and the mass on e3 and no added-mass coupling of heave")
    g = params.gravity
    table = None if params.density_profile is None else np.asarray(params.density_profile, dtype=float)

    def rho(d):
        return params.fluid_density if table is None else float(np.interp(d, table[:, 0], table[:, 1]))

    def slope(d):
        if table is None or d <= table[0, 0] or d >= table[-1, 0]:
            return 0.0
        k = int(np.searchsorted(table[:, 0], d)) - 1
        return float((table[k + 1, 1] - table[k, 1]) / (table[k + 1, 0] - table[k, 0]))

    def pressure(d):
        pts = None if table is None else [x for x in table[:, 0] if min(0, d) < x < max(0, d)] or None
        return g * quad(rho, 0.0, d, points=pts, epsabs=1e-12, epsrel=1e-13)[0]

    eps, v0, dv = params.compressibility, params.displaced_volume, float_.engine_volume
    d_b = float_.depth + float(params.hull_centre[2])
    d_e = float_.depth + float(r_e[2])
    dbdd = (v0 * (slope(d_b) * (1 - eps * pressure(d_b)) - rho(d_b) * eps * g * rho(d_b)) + slope(d_e) * dv)
    kb = g * dbdd
    mh, mbar = params.hull_mass + params.theta[5, 5], params.moving_mass
    c = 0.0 if params.damping is None else float(np.asarray(params.damping.linear)[5])
    P = np.polynomial.polynomial
    poly = P.polysub(P.polymul([K3 + kb, c + D3, mh], [K3, D3, mbar]), P.polymul([K3, D3], [K3, D3]))
    return _sorted(P.polyroots(poly).astype(complex))


def nearby_start(glide: SteadyGlide, pitch: float = 0.0, speed_ratio: float = 1.0, mass_offset=(0.0, 0.0, 0.0),
                 angular_velocity=(0.0, 0.0, 0.0)) -> State:
    """The glide's State with the pitch raised by ``pitch`` [rad], the velocity (body axes) times
    ``speed_ratio``, the mass moved by ``mass_offset`` (3,) [m] and the given angular velocity
    (3,) [rad/s], body axes."""
    from movingmass.analysis.glide import glide_quaternion
    s = glide.state()
    return s._replace(quaternion=glide_quaternion(glide.pitch + float(pitch)), velocity=float(speed_ratio) * s.velocity,
                      mass_position=s.mass_position + np.asarray(mass_offset, dtype=float),
                      angular_velocity=np.asarray(angular_velocity, dtype=float))


_BOUND_QUANTITIES = ("speed", "pitch", "alpha", "sideslip")


def linear_bound(params: VehicleParams, glide: SteadyGlide, initial: State, horizon: float, K=(0.0, 0.0, 0.0),
                 D=(0.0, 0.0, 0.0), step: float = 1e-7) -> dict:
    """What the linearization predicts at ``horizon`` [s] from ``initial``, as (speed [m/s],
    pitch, alpha, sideslip [rad]) deviations from the glide (:data:`_BOUND_QUANTITIES`):
    "predicted", those of exp(J horizon) dx0; "envelope", sum over the modes k of |c_k| |(those)
    of v_k| e^(Re lambda_k horizon) with dx0 = sum c_k v_k (a bound on the linear system's
    deviations at any phase; a nonlinear run differs by O(|dx0|) relative, and the lateral modes
    move speed, pitch and alpha at second order, by O(lateral amplitude^2)); "floor", the offset of the field's true
    equilibrium from the solved glide, -C (C^T J C)^-1 C^T f(glide) (Newton's step on the 14
    non-structural coordinates C of :func:`glide_stability`): where a converging run ends."""
    arrays = params.arrays()
    K, D = _gains("K", K), _gains("D", D)
    jac = glide_jacobian(params, glide, K, D, step)
    y0 = state_to_case2(glide.state(), arrays)
    dx0 = state_to_case2(initial, arrays)[JACOBIAN_SLICE] - y0[JACOBIAN_SLICE]
    eps = 1e-6

    def quantities(dx):   # d(speed, pitch, alpha, sideslip)/d(dx), central: no O(eps) bias
        out = []
        for sign in (1.0, -1.0):
            y = y0.copy()
            y[JACOBIAN_SLICE] += sign * eps * dx
            d = glide_deviation(glide, case2_to_state(y, arrays))
            out.append(np.array([d[k] for k in _BOUND_QUANTITIES]))
        return (out[0] - out[1]) / (2 * eps)

    q = np.column_stack([quantities(e) for e in np.eye(dx0.size)])   # their linear map (4, 16)
    w, vecs = np.linalg.eig(jac)
    coef = np.linalg.solve(vecs, dx0)
    env = np.sum(np.abs(q @ vecs) * np.abs(coef) * np.exp(w.real * horizon), axis=1)
    from movingmass.reference.equations import case2_rhs
    f0 = case2_rhs(0.0, y0, arrays, glide_control(glide, K, D))[JACOBIAN_SLICE]
    c = np.hstack(_structural_bases(glide))
    floor = -c @ np.linalg.solve(c.T @ jac @ c, c.T @ f0)
    return {"predicted": q @ (expm(jac * horizon) @ dx0), "envelope": env, "floor": q @ floor}


# ----- the numbers of docs/glider.md ("Stability of glides") ----------------------------------------
DOC_ANGLES_DEG = (-20.0, -25.0, -30.0, -35.0, -45.0, -60.0, 20.0, 25.0, 30.0, 35.0, 45.0, 60.0)
DOC_SPEED, DOC_MASS_Z = 0.30, 0.04


def _fmt(z: complex) -> str:
    z = complex(z)
    return f"{z.real:+.4f}" if z.imag == 0 else f"{z.real:+.4f} +- {abs(z.imag):.4f}i"


def doc_table(params: VehicleParams, K, D) -> list[dict]:
    """One row per glide of DOC_ANGLES_DEG at DOC_SPEED, r_p3 = DOC_MASS_Z (engine stroke not
    enforced; in_stroke says whether the engine can give m0): the modes under (K, D) and under
    the constant force."""
    rows = []
    for xi in DOC_ANGLES_DEG:
        g = steady_glide(params, np.radians(xi), DOC_SPEED, DOC_MASS_Z, check_engine=False)
        lo, hi = params.buoyancy_engine.volume_range if params.buoyancy_engine is not None else (-np.inf, np.inf)
        held, free = glide_stability(params, g, K, D), glide_stability(params, g)
        rows.append({"glide": g, "in_stroke": bool(lo <= g.engine_volume <= hi), "held": held, "free": free})
    return rows


def _markdown_table(rows) -> str:
    out = ["| xi [deg] | m0 [kg] | pitch [deg] | stable | least stable [1/s] | max Re longitudinal | "
           "phugoid [1/s] | period [s] | damping ratio | constant u_int: max Re |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        g, h, f = r["glide"], r["held"], r["free"]
        m0 = f"{g.net_buoyancy:.3f}" + ("" if r["in_stroke"] else " (beyond the stroke)")
        ph = "-" if h.phugoid is None else "; ".join(_fmt(z) for z in h.phugoid[:1 if h.phugoid_period_s else 2])
        period = "-" if h.phugoid_period_s is None else f"{h.phugoid_period_s:.2f}"
        zeta = "-" if h.phugoid_damping_ratio is None else f"{h.phugoid_damping_ratio:.3f}"
        out.append(f"| {np.degrees(g.glide_angle):+.0f} | {m0} | {np.degrees(g.pitch):+.2f} | "
                   f"{'yes' if h.stable else 'no'} | {_fmt(h.least_stable)} ({h.least_stable_kind}) | "
                   f"{h.longitudinal[0].real:+.4f} | {ph} | {period} | {zeta} | {f.eigenvalues[0].real:+.3f} |")
    return "\n".join(out)


_DOC_FITS = ((-30.0, "phugoid"), (-45.0, "phugoid"), (30.0, "phugoid"), (-30.0, "least stable"))
_DOC_AMPLITUDES = (1e-3, 5e-4)
_DOC_CONVERGENCE = (-30.0, 30.0)


def _doc_mujoco(params, rows, K, D, bar_) -> dict:
    """Reference vs MuJoCo eigenvalues over the table (in the engine's stroke), both laws."""
    worst, defect = 0.0, 0.0
    for r in rows:
        if r["in_stroke"]:
            for stab, k, d in ((r["held"], K, D), (r["free"], ZERO_GAINS, ZERO_GAINS)):
                lin = mujoco_linearization(params, r["glide"], k, d)
                ev = stab.eigenvalues
                err = np.abs(lin.eigenvalues[match_eigenvalues(ev, lin.eigenvalues)] - ev)
                # the neutral mass of the constant force is a Jordan block: its split is noise
                worst = max(worst, float(err[np.abs(ev) > stab.tolerance].max()))
                defect = max(defect, lin.euler_defect)
        bar_.update()
    out = {"max_eigenvalue_error": worst, "euler_defect": defect}
    r30 = rows[DOC_ANGLES_DEG.index(-30.0)]
    ev = r30["held"].eigenvalues
    for dt in (1e-3, 5e-4):
        lin = mujoco_linearization(params, r30["glide"], K, D, dt=dt)
        err = np.abs(lin.transition_eigenvalues[match_eigenvalues(ev, lin.transition_eigenvalues)] - ev)
        out[f"transition_error_dt_{dt:g}"] = {"max": float(err.max()), "max_slow": float(err[np.abs(ev) < 5].max())}
    return out


def _doc_modes(rows) -> list:
    """(row, "phugoid" or "least stable", eigenvalue) of the fits (an overdamped phugoid: both)."""
    out = []
    for xi, which in _DOC_FITS:
        row = rows[DOC_ANGLES_DEG.index(xi)]
        stab = row["held"]
        modes = [stab.least_stable] if which == "least stable" else \
            list(stab.phugoid[:1 if stab.phugoid_period_s else 2])
        out.extend((row, which, mode) for mode in modes)
    return out


def _doc_fits(params, modes, K, D, bar_) -> list:
    """Eigenvalues fitted to runs of both models at two amplitudes."""
    fits = []
    for row, which, mode in modes:
        horizon = min(30.0, 4.0 / abs(mode.real))   # to ~e^-4 of the start: the signal's usable span
        lateral = row["held"].kind_of(mode) == "lateral"
        entry = {"glide_angle_deg": float(np.degrees(row["glide"].glide_angle)), "mode": which,
                 "lateral": lateral, "eigenvalue": [mode.real, mode.imag], "horizon_s": horizon}
        for model in ("reference", "mujoco"):
            for amp in _DOC_AMPLITUDES:
                fit = fit_mode(params, row["glide"], mode, amp, horizon, K, D, model=model,
                               interval=0.05 if horizon < 10 else 0.1)
                z = fit[np.argmin(np.abs(fit - mode))]
                entry[f"{model}_{amp:g}"] = [z.real, z.imag]
                entry[f"{model}_{amp:g}_error"] = float(abs(z - mode))
                bar_.update()
            # Richardson to a = 0: the error is O(a) for a vertical-plane mode, O(a^2) for a
            # lateral one (the mirror symmetry leaves no quadratic term in its response)
            f1, f2 = (complex(*entry[f"{model}_{amp:g}"]) for amp in _DOC_AMPLITUDES)
            w = 4.0 if lateral else 2.0
            entry[f"{model}_extrapolated_error"] = float(abs((w * f2 - f1) / (w - 1.0) - mode))
        fits.append(entry)
    return fits


_DOC_SCALES = (0.5, 0.25)   # the nearby start shrunk: how the run's departure from the linear prediction scales


def _doc_start(glide, scale=1.0) -> State:
    return nearby_start(glide, np.radians(2.0) * scale, 1.0 - 0.05 * scale, (0.002 * scale, 0.0, 0.0),
                        (0.0, 0.0, 0.02 * scale))


def _doc_convergence(params, rows, K, D, bar_) -> list:
    """Runs of both models from a nearby start over five slowest time constants (and reference
    runs from the start shrunk by _DOC_SCALES)."""
    out = []
    for xi in _DOC_CONVERGENCE:
        row = rows[DOC_ANGLES_DEG.index(xi)]
        g = row["glide"]
        horizon = float(np.ceil(5.0 / abs(row["held"].least_stable.real)))   # whole multiples of dt
        t = np.array([0.0, horizon])
        bound = linear_bound(params, g, _doc_start(g), horizon, K, D)
        entry = {"glide_angle_deg": xi, "horizon_s": horizon, "quantities": list(_BOUND_QUANTITIES),
                 **{k: v.tolist() for k, v in bound.items()}}
        for model in ("reference", "mujoco"):
            dev = glide_deviation(g, simulate_glide(params, g, _doc_start(g), t, K, D, model=model))
            entry[model] = [float(dev[k][-1]) for k in _BOUND_QUANTITIES]
            entry[f"{model}_initial"] = [float(dev[k][0]) for k in _BOUND_QUANTITIES]
            bar_.update()
        for scale in _DOC_SCALES:
            dev = glide_deviation(g, simulate_glide(params, g, _doc_start(g, scale), t, K, D))
            entry[f"reference_scale_{scale:g}"] = [float(dev[k][-1]) for k in _BOUND_QUANTITIES]
            entry[f"predicted_scale_{scale:g}"] = linear_bound(params, g, _doc_start(g, scale), horizon, K,
                                                               D)["predicted"].tolist()
            bar_.update()
        out.append(entry)
    return out


def doc_numbers(params: VehicleParams, K, D, progress=None) -> dict:
    """Everything docs/glider.md's "Stability of glides" states, measured now: the table (markdown),
    the MuJoCo agreement, the fits and the convergence runs. progress: counted in glides and runs."""
    bar_ = meter(progress)
    rows = doc_table(params, K, D)
    modes = _doc_modes(rows)
    bar_.reset(total=len(rows) + 2 * len(_DOC_AMPLITUDES) * len(modes) + (2 + len(_DOC_SCALES)) * len(_DOC_CONVERGENCE))
    return {"table": _markdown_table(rows), "mujoco": _doc_mujoco(params, rows, K, D, bar_),
            "fits": _doc_fits(params, modes, K, D, bar_), "convergence": _doc_convergence(params, rows, K, D, bar_)}


# ----- the numbers of docs/stability.md ("Glides in a water column") --------------------------------
# The example column: stably stratified, 0.1 kg/m^3 per m (N = 0.031 rad/s), and a glider-like
# hull compressibility (sea water's own is 4.4e-10 1/Pa); the glides and the float at 20 m.
DOC_COLUMN_PROFILE = ((0.0, 1000.0), (100.0, 1010.0))
DOC_COLUMN_EPS = 3e-9
DOC_COLUMN_DEPTH = 20.0
_DOC_COLUMN_ANGLES = (-30.0, -45.0, 30.0)
DOC_FLOAT_LATERAL_GAIN = 1000.0   # N/m: above mbar g / r_p3 = 490 N/m, so that the float's roll is stable
DOC_FLOAT_AMPLITUDES = (0.5, 0.25)   # m
_DOC_COLUMN_VARIANTS = (("stratified, compressible", DOC_COLUMN_PROFILE, DOC_COLUMN_EPS),
                        ("stratified, incompressible", DOC_COLUMN_PROFILE, 0.0),
                        ("uniform, compressible", None, DOC_COLUMN_EPS),
                        ("weakly stratified, compressible", ((0.0, 1000.0), (100.0, 1001.0)), DOC_COLUMN_EPS))


def doc_column_numbers(params: VehicleParams, K, D, progress=None) -> dict:
    """Everything docs/stability.md's "Glides in a water column" states, measured now: per column
    and glide, the depth mode against the quasi-static rate, MuJoCo's linearization and runs;
    the neutral float against its closed form."""
    bar_ = meter(progress)
    bar_.reset(total=len(_DOC_COLUMN_VARIANTS) * len(_DOC_COLUMN_ANGLES) + 4)
    glides = []
    for name, profile, eps in _DOC_COLUMN_VARIANTS:
        p = params.with_(density_profile=None if profile is None else [list(r) for r in profile], compressibility=eps)
        for xi in _DOC_COLUMN_ANGLES:
            g = steady_glide(p, np.radians(xi), DOC_SPEED, DOC_MASS_Z, depth=DOC_COLUMN_DEPTH)
            s = glide_stability(p, g, K, D)
            lam = complex(s.depth_mode[0]).real
            others = np.abs(s.longitudinal[np.abs(s.longitudinal - lam) > 1e-12]).min()
            lin = mujoco_linearization(p, g, K, D)
            fit = fit_depth_mode(p, g, 20.0, 1.0, K, D) if name.startswith("stratified, c") else None
            if fit is not None:
                shape = depth_mode_shape(p, g, 20.0, 1.0, K, D)
                fit["shape"] = {k: shape[k].tolist() for k in ("eigenvector", "run")}
            glides.append({"column": name, "glide_angle_deg": xi, "depth_mode": lam, "stable": s.stable,
                           "tolerance": s.tolerance, "quasi_static": quasi_static_depth_rate(p, g, K),
                           "correction_bound": 2 * lam ** 2 / others, "phugoid_period_s": s.phugoid_period_s,
                           "mujoco": float(lin.eigenvalues[np.argmin(np.abs(lin.eigenvalues - lam))].real),
                           "mujoco_max_error": float(np.abs(lin.eigenvalues[match_eigenvalues(s.eigenvalues,
                                                            lin.eigenvalues)] - s.eigenvalues).max()),
                           "runs": fit})
            bar_.update()
    floats = []
    f = params.with_(density_profile=[list(r) for r in DOC_COLUMN_PROFILE], compressibility=DOC_COLUMN_EPS,
                     lift_drag=None)
    for name, p in (("stratified", f), ("stratified, damped 0.2 N s/m in heave",
                                          f.with_(damping={"linear": [0, 0, 0, 0, 0, 0.2], "quadratic": [0] * 6})),
                    ("uniform, compressible", f.with_(density_profile=None))):
        fl = neutral_float(p, DOC_COLUMN_DEPTH, DOC_MASS_Z)
        s = glide_stability(p, fl, K, D)
        closed = float_heave_eigenvalues(p, fl, K[2], D[2])
        heave = closed[np.argsort(np.abs(closed))[:2]]
        floats.append({"column": name, "depth_mode": [[z.real, z.imag] for z in s.depth_mode],
                       "closed_form_heave": [[z.real, z.imag] for z in heave], "tolerance": s.tolerance,
                       "max_error": float(max(np.abs(s.longitudinal - z).min() for z in closed))})
        bar_.update()
    # MuJoCo runs of the stratified float, the lateral gains raised above mbar g / r_p3 (a stable roll)
    gains = (K[0], DOC_FLOAT_LATERAL_GAIN, DOC_FLOAT_LATERAL_GAIN)
    fl = neutral_float(f, DOC_COLUMN_DEPTH, DOC_MASS_Z)
    closed = float_heave_eigenvalues(f, fl, gains[2], D[2])
    slow = closed[np.argsort(np.abs(closed))[:2]]   # the heave pair (the mass spring is fast)
    heave = complex(slow[np.argmax(slow.imag)])
    runs = {"closed_form": [heave.real, heave.imag]}
    for amp in DOC_FLOAT_AMPLITUDES:
        z = fit_float_heave(f, fl, amp, heave, gains, D)
        runs[f"mujoco_{amp:g}"] = [z.real, z.imag]
        runs[f"mujoco_{amp:g}_error"] = abs(z - heave)
    f1, f2 = (complex(*runs[f"mujoco_{a:g}"]) for a in DOC_FLOAT_AMPLITUDES)
    runs["extrapolated_error"] = abs(2 * f2 - f1 - heave)
    bar_.update()
    return {"glides": glides, "floats": floats, "float_runs": runs, "slocum": _doc_slocum()}


def _doc_slocum() -> dict:
    """The Slocum (renders/scenarios/slocum_g2.json: its own compressibility, its hold law) in the
    docs' profile at DOC_COLUMN_DEPTH, pitch -26 deg, m0 0.23 kg."""
    from movingmass._paths import data_dir
    from movingmass.analysis.glide import glide_from_pitch
    from movingmass.scenario import load_scenario
    sc = load_scenario(data_dir("scenarios") / "slocum_g2.json")
    p = sc.vehicle.with_(density_profile=[list(r) for r in DOC_COLUMN_PROFILE])
    K, D = sc.controller.K, sc.controller.D
    g = glide_from_pitch(p, np.radians(-26.0), 0.23, float(sc.initial.mass_position[2]), depth=DOC_COLUMN_DEPTH)
    s = glide_stability(p, g, K, D)
    lam = complex(s.depth_mode[0]).real
    others = np.abs(s.longitudinal[np.abs(s.longitudinal - lam) > 1e-12])
    return {"compressibility": p.compressibility, "speed": g.speed, "glide_angle_deg": float(np.degrees(g.glide_angle)),
            "depth_mode": lam, "least_stable_is_depth_mode": bool(s.least_stable == s.depth_mode[0]),
            "next_longitudinal": float(others.min()), "quasi_static": quasi_static_depth_rate(p, g, K),
            "correction_bound": 2 * lam ** 2 / float(others.min()), "tolerance": s.tolerance}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m movingmass.analysis.glide_stability",
                                     description="Numbers of docs/glider.md, 'Stability of glides' (and with "
                                                 "--water-column, of docs/stability.md, 'Glides in a water column')")
    parser.add_argument("--scenario", default="renders/scenarios/rogue_glide.json",
                        help="scenario whose vehicle and controller gains (K, D) are used")
    parser.add_argument("--water-column", action="store_true",
                        help="the numbers of docs/stability.md, 'Glides in a water column'")
    args = parser.parse_args(argv)
    from movingmass.scenario import load_scenario
    sc = load_scenario(args.scenario)
    if args.water_column:
        with bar("glides in a water column") as meter_:
            out = doc_column_numbers(sc.vehicle, sc.controller.K, sc.controller.D, progress=meter_)
        print(json.dumps(out, indent=2, default=float))
        return 0
    with bar("glide stability") as meter_:
        out = doc_numbers(sc.vehicle, sc.controller.K, sc.controller.D, progress=meter_)
    print(out.pop("table"))
    print(json.dumps(out, indent=2, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
