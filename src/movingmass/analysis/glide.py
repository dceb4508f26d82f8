"""Steady glides in the vertical plane (docs/glider.md; Leonard & Graver 2001) and steady
spirals (Zhang, Yu, Zhang & Zhang, Ocean Engineering 60, 2013).

Conventions (docs/glider.md, Conventions): body axes e1 forward, e2 starboard, e3 down; the hull's
velocity relative to the water v = (v1, 0, v3), speed V = |v|, angle of attack
alpha = atan2(v3, v1); pitch theta (nose up positive) and glide-path angle xi (climbing positive,
a dive is negative) with theta = xi + alpha. In MuJoCo's z-up world the attitude of pitch theta
is the quaternion (0, cos(theta/2), 0, sin(theta/2)) (body to world; theta = 0 is e3 down), so
Gamma = R^T k = (-sin theta, 0, cos theta).

Two ways to a glide, which agree to round-off (tests/test_glide.py):

* :func:`closed_form_glide`: Leonard & Graver's closed forms (alpha, m0, theta, r_p1 from
  xi, V and a chosen r_p3), valid for a hull with r_g = 0, the centre of buoyancy and the engine
  at the body origin, no damping and zero rate coefficients (what the closed forms assume);
* :func:`steady_glide` / :func:`glide_from_pitch`: a root solve of the full reference vector
  field (:func:`movingmass.reference.equations.case2_rhs` with the lift/drag and damping
  wrench): every derivative of the state is zero except the position's.

The moving mass is held at r_p by u_int = -mbar g Gamma (the force that keeps it at rest in the
hull when Omega = 0; :attr:`SteadyGlide.control`). A glide is at a depth d [m] (the hull origin's,
world z = -d; default 0, the surface): in a water column (``params.density_profile``, a
compressible hull) the net buoyancy is m0 = m_b + mbar - rho(d_B) V0 (1 - eps p(d_B)) -
rho(d_e) dV, at the depths d_B, d_e of the centre of buoyancy and of the engine at the glide's
attitude, the same terms the vector field's buoyancy has (docs/glider.md, "At a depth"); the
engine volume is dV = (m0(dV=0) - m0) / rho(d_e). Without one it is m0 = m_b + mbar - rho (V + dV)
with ``params.fluid_density``, at any depth.

:func:`steady_spiral` solves the steady motion from the controls (r_p (3,) with a lateral offset
r_p2, and dV): v and Omega constant in body axes with Omega = omega3 Gamma (a turn about the
vertical), every body-frame momentum derivative of the same vector field zero, and the mass held
by :func:`holding_force` (the glide's -mbar g Gamma plus the centripetal force of the turn).
:func:`battery_spiral` is the same for a vehicle whose moving mass is an :class:`EccentricBattery`
(Seaglider, Seawing), steered by the battery's slide along e1 and its rotation about it
(docs/glider.md, "Seawing").
"""

from __future__ import annotations

import dataclasses

import numpy as np

from movingmass._linalg import quat_mul
from movingmass.battery import EccentricBattery
from movingmass.params import VehicleParams
from movingmass.reference.equations import State, case2_rhs, state_to_case2
from movingmass.state import pitch_from_gravity

__all__ = [
    "EccentricBattery",
    "NoSteadyGlide",
    "battery_controls",
    "battery_spiral",
    "buoyancy_at",
    "check_depth",
    "check_mass_in_hull",
    "MAX_SPEED",
    "SteadyGlide",
    "SteadySpiral",
    "closed_form_glide",
    "glide_eigenvalues",
    "glide_from_pitch",
    "glide_jacobian",
    "depth_jacobian",
    "jacobian_coordinates",
    "glide_quaternion",
    "holding_force",
    "shallowest_glide_angles",
    "spiral_eigenvalues",
    "spiral_quaternion",
    "steady_glide",
    "steady_spiral",
]

# Residual bound of the root solve, relative to the buoyancy rho V g [N] (moments in N m alike):
# the solve reaches ~1e-15 of it; 1e-9 is far above round-off and far below any real imbalance.
RESIDUAL_RTOL = 1e-9


class NoSteadyGlide(ValueError):
    """No steady glide exists for the requested inputs (the message says why)."""


@dataclasses.dataclass(frozen=True)
class SteadyGlide:
    """A steady glide in the vertical plane. Angles [rad]; docs/glider.md's signs (a dive: xi, theta < 0)."""

    glide_angle: float          # xi
    speed: float                # V [m/s]
    alpha: float                # angle of attack
    pitch: float                # theta = xi + alpha
    net_buoyancy: float         # m0 [kg] (positive heavy)
    engine_volume: float        # dV [m^3] giving m0
    mass_position: np.ndarray   # r_p (3,) [m], body axes
    velocity: np.ndarray        # v (3,) [m/s], body axes, relative to the water
    control: np.ndarray         # u_int (3,) [N] holding the mass at r_p
    depth: float = 0.0          # d [m] of the hull origin (world z = -d) where m0 and dV hold

    @property
    def quaternion(self) -> np.ndarray:
        return glide_quaternion(self.pitch)

    @property
    def world_velocity(self) -> np.ndarray:
        """The hull's velocity [m/s] in MuJoCo's z-up world (heading along +x)."""
        return _rot(self.pitch) @ np.asarray(self.velocity)

    def state(self, position=None) -> State:
        """The reference State of this glide (Omega = 0, the mass at rest at r_p), at
        ``position`` (3,) [m] (default (0, 0, -depth): its depth)."""
        position = (0.0, 0.0, -self.depth) if position is None else position
        return State(np.asarray(position, dtype=float), self.quaternion, np.zeros(3),
                     np.array(self.velocity), np.array(self.mass_position), np.zeros(3),
                     np.float64(self.engine_volume))

    def to_dict(self) -> dict:
        """JSON-ready numbers, angles in degrees (the glide command's output)."""
        return {"glide_angle_deg": float(np.degrees(self.glide_angle)), "speed": float(self.speed),
                "alpha_deg": float(np.degrees(self.alpha)), "pitch_deg": float(np.degrees(self.pitch)),
                "net_buoyancy_kg": float(self.net_buoyancy), "engine_volume": float(self.engine_volume),
                "mass_position": np.asarray(self.mass_position, dtype=float).tolist(),
                "velocity": np.asarray(self.velocity, dtype=float).tolist(),
                "control": np.asarray(self.control, dtype=float).tolist(), "depth": float(self.depth)}


def _rot(theta: float) -> np.ndarray:
    """Body-to-world rotation at pitch theta: columns e1 = (c, 0, s), e2 = (0, -1, 0), e3 = (s, 0, -c)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, 0.0, s], [0.0, -1.0, 0.0], [s, 0.0, -c]])


def glide_quaternion(theta: float) -> np.ndarray:
    """(w, x, y, z) body to world of pitch theta: (0, cos(theta/2), 0, sin(theta/2))."""
    return np.array([0.0, np.cos(theta / 2.0), 0.0, np.sin(theta / 2.0)])


# ----- coefficients ------------------------------------------------------------------------------
def _coefficients(params: VehicleParams) -> dict:
    if not isinstance(params, VehicleParams):
        raise ValueError(f"params must be a VehicleParams, got {type(params).__name__}")
    ld = params.lift_drag
    if ld is None:
        raise ValueError("vehicle.lift_drag is required for a steady glide (no lift or drag: it would "
                         "sink or rise vertically)")
    k = ld.coefficients
    # K_L0 may have either sign (a cambered wing, or one set at a negative incidence, as the
    # Seawing's): the closed forms hold for both, and the root solves start from them. These
    # three are what a glide needs at all: lift that grows with alpha, drag that grows with it,
    # and no thrust at alpha = 0.
    if not (k["K_L"] > 0 and k["K_D"] > 0 and k["K_D0"] >= 0):
        raise ValueError(f"steady glides need K_L > 0, K_D > 0, K_D0 >= 0 (docs/glider.md), "
                         f"got K_L {k['K_L']}, K_D {k['K_D']}, K_D0 {k['K_D0']}")
    return k


def _check_plane_axes(params: VehicleParams) -> None:
    ld = params.lift_drag
    if not (np.allclose(ld.forward_axis, (1, 0, 0), atol=1e-12) and np.allclose(ld.down_axis, (0, 0, 1), atol=1e-12)):
        raise ValueError(f"steady glides are solved for lift_drag.forward_axis (1, 0, 0) and down_axis "
                         f"(0, 0, 1) (docs/glider.md's e1, e3), got {ld.forward_axis.tolist()} and "
                         f"{ld.down_axis.tolist()}")


def shallowest_glide_angles(params: VehicleParams) -> tuple[float, float]:
    """(xi_dive_max, xi_climb_min) [rad]: the shallowest dive (negative) and climb (positive).

    The square root of Leonard & Graver's alpha(xi) is real only where tan(xi) lies outside
    2 (K_D/K_L) (K_L0/K_L -+ sqrt((K_L0/K_L)^2 + K_D0/K_D)); for K_L0 = 0 the bound is
    |xi| = atan(2 (K_D/K_L) sqrt(K_D0/K_D)) either way.
    """
    k = _coefficients(params)
    r0 = k["K_L0"] / k["K_L"]
    root = np.sqrt(r0 * r0 + k["K_D0"] / k["K_D"])
    scale = 2.0 * k["K_D"] / k["K_L"]
    return float(np.arctan(scale * (r0 - root))), float(np.arctan(scale * (r0 + root)))


def _check_angle(params: VehicleParams, xi: float) -> None:
    xi = float(xi)
    if not np.isfinite(xi) or not -np.pi / 2 < xi < np.pi / 2 or xi == 0.0:
        raise NoSteadyGlide(f"glide angle must be in (-90, 0) deg (a dive) or (0, 90) deg (a climb), "
                            f"got {np.degrees(xi):.6g} deg")
    dive, climb = shallowest_glide_angles(params)
    if dive < xi < climb:
        bound = dive if xi < 0 else climb
        raise NoSteadyGlide(f"no steady glide at {np.degrees(xi):.6g} deg: too shallow; the shallowest "
                            f"possible {'dive' if xi < 0 else 'climb'} is {np.degrees(bound):.4f} deg")


# Ten times the fastest torpedo: beyond it lift and drag K V^2 leave the solver's range (at
# 1e6 m/s its Jacobian was singular to round-off, "Singular matrix"; 1e308 overflowed, "(34,
# 'Numerical result out of range')").
MAX_SPEED = 1e3


def _check_speed(speed: float) -> float:
    speed = float(speed)
    if not np.isfinite(speed) or not 0 < speed <= MAX_SPEED:
        raise ValueError(f"speed must be in (0, {MAX_SPEED:g}] m/s, got {speed!r}")
    return speed


def check_mass_in_hull(params: VehicleParams, r, what: str) -> None:
    """ValueError (NoSteadyGlide) unless r (3,) [m] lies strictly inside the hull ellipsoid,
    sum(((r - c)/a)^2) < 1: the rule of every mode (glide, glide from pitch, spiral), and of the
    scenario's initial mass (the point mass cannot sit in or beyond the hull's skin)."""
    c, a = params.hull_centre, params.semi_axes
    r = np.asarray(r, dtype=float)
    radius2 = float(np.sum(((r - c) / a) ** 2))
    if not radius2 < 1.0:
        raise NoSteadyGlide(f"{what}: the mass at {np.round(r, 9).tolist()} m is not inside the hull "
                            f"ellipsoid (centre {c.tolist()}, semi-axes {a.tolist()}): "
                            f"sum(((r - c)/a)^2) = {radius2:.6g}, must be < 1")


def _alpha_of(k: dict, xi: float) -> float:
    """Leonard & Graver's alpha(xi) (the '-1 + sqrt' branch, small |alpha|); nan if too shallow.

    The root of K_D alpha^2 + K_L tan(xi) alpha + K_D0 + K_L0 tan(xi) = 0 (drag and lift balance
    across the path), for either sign of K_L0."""
    cot = 1.0 / np.tan(xi)
    disc = 1.0 - 4.0 * k["K_D"] / k["K_L"] ** 2 * cot * (k["K_D0"] * cot + k["K_L0"])
    if disc < 0:   # shallower than the bound: no glide (nan, so no root is found there)
        return float("nan")
    return float(k["K_L"] / (2.0 * k["K_D"]) * np.tan(xi) * (-1.0 + np.sqrt(disc)))


def check_depth(depth, what: str = "depth") -> float:
    """The glide's depth d [m] as a float; ValueError naming ``what`` unless finite and within
    +-MAX_DEPTH (a profile holds its end values beyond its table, so any finite depth has a
    density)."""
    from movingmass.params import MAX_DEPTH

    try:
        d = float(depth)
    except (TypeError, ValueError):
        d = float("nan")
    if not np.isfinite(d) or abs(d) > MAX_DEPTH:
        raise ValueError(f"{what} must be a finite depth [m] within +-{MAX_DEPTH:g} (world z = -depth), "
                         f"got {depth!r}")
    return d


def buoyancy_at(params: VehicleParams, depth: float, gamma=(0.0, 0.0, 1.0)) -> tuple[float, float]:
    """(m0 at dV = 0 [kg], rho at the engine [kg/m^3]) with the hull origin at ``depth`` d [m]
    and gravity along ``gamma`` (3,) in body axes (Gamma = R^T k; level: (0, 0, 1)).

    The vector field's own buoyancy (movingmass.reference.ocean): m_b + mbar - rho(d_B) V0
    (1 - eps p(d_B)), d_B = d + Gamma . c the centre of buoyancy's depth, and rho(d_e) at the
    engine's, d_e = d + Gamma . r_e; so m0 = m0(dV = 0) - rho(d_e) dV. Without a water column
    (no profile, eps = 0): (params.net_buoyancy, params.fluid_density) exactly, at any depth.
    """
    arrays = params.arrays()
    if not arrays.has_ocean:
        return params.net_buoyancy, params.fluid_density
    from movingmass.reference.ocean import column, hull_buoyancy_mass

    gam = np.asarray(gamma, dtype=float)
    hull = float(hull_buoyancy_mass(depth + gam @ np.asarray(params.hull_centre, float), arrays))
    engine = params.buoyancy_engine
    r_e = np.zeros(3) if engine is None else np.asarray(engine.position, dtype=float)
    rho_e = float(column(depth + gam @ r_e, arrays)[0])
    return params.net_buoyancy + (params.displaced_mass - hull), rho_e


def _engine_volume(params: VehicleParams, m0: float, depth: float = 0.0, theta: float = 0.0) -> float:
    base, rho_e = buoyancy_at(params, depth, (-np.sin(theta), 0.0, np.cos(theta)))
    return (base - m0) / rho_e


def _check_engine(params: VehicleParams, dv: float, m0: float, depth: float = 0.0, theta: float = 0.0) -> None:
    engine = params.buoyancy_engine
    if engine is not None:
        lo, hi = engine.volume_range
        if not lo <= dv <= hi:
            base, rho_e = buoyancy_at(params, depth, (-np.sin(theta), 0.0, np.cos(theta)))
            m_lo, m_hi = (base - rho_e * x for x in (hi, lo))
            raise NoSteadyGlide(f"the glide needs net buoyancy m0 = {m0:.6g} kg (engine volume {dv:.6g} m^3), "
                                f"outside the engine's stroke {[float(lo), float(hi)]} m^3 "
                                f"(m0 in [{m_lo:.6g}, {m_hi:.6g}] kg)")


def _mass_z(params: VehicleParams, mass_z: float) -> float:
    r3 = float(mass_z)
    c3, a3 = float(params.hull_centre[2]), float(params.semi_axes[2])
    if not np.isfinite(r3) or not abs(r3 - c3) < a3:
        raise ValueError(f"mass_z (r_p3) must be a finite number [m] inside the hull, |r_p3 - c_3| < "
                         f"a_3 = {a3:g} m about c_3 = {c3:g} m, got {mass_z!r}")
    return r3


def _glide(params, xi, speed, alpha, m0, r_p, check_engine=True, depth=0.0) -> SteadyGlide:
    theta = xi + alpha
    dv = _engine_volume(params, m0, depth, theta)
    if check_engine:
        _check_engine(params, dv, m0, depth, theta)
    gamma = np.array([-np.sin(theta), 0.0, np.cos(theta)])
    return SteadyGlide(float(xi), float(speed), float(alpha), float(theta), float(m0), float(dv),
                       np.asarray(r_p, dtype=float), speed * np.array([np.cos(alpha), 0.0, np.sin(alpha)]),
                       -params.moving_mass * params.gravity * gamma + 0.0, float(depth))   # + 0.0: no -0.0


# ----- (a) the closed forms -----------------------------------------------------------------------
def closed_form_glide(params: VehicleParams, glide_angle: float, speed: float, mass_z: float = 0.0,
                      check_engine: bool = True, depth: float = 0.0) -> SteadyGlide:
    """Leonard & Graver's closed forms: the glide of angle xi [rad] at speed V [m/s] with r_p3 = mass_z [m].

    Assumes what the closed forms assume (r_g = 0, CB and engine at the origin, no damping, no
    rate coefficients, diagonal added inertia): use :func:`steady_glide` for anything else.
    m0 does not depend on ``depth`` [m]; the engine volume dV that gives it does (in a water column).
    NoSteadyGlide (a ValueError) if the angle is shallower than :func:`shallowest_glide_angles`
    allows, or (check_engine) the engine cannot give the net buoyancy.
    """
    k = _coefficients(params)
    _check_plane_axes(params)
    speed = _check_speed(speed)
    r3 = _mass_z(params, mass_z)
    _check_angle(params, glide_angle)
    depth = check_depth(depth)
    xi = float(glide_angle)
    g, mbar = params.gravity, params.moving_mass
    alpha = _alpha_of(k, xi)
    m0 = speed ** 2 / g * (-np.sin(xi) * (k["K_D0"] + k["K_D"] * alpha ** 2)
                           + np.cos(xi) * (k["K_L0"] + k["K_L"] * alpha))
    theta = xi + alpha
    v1, v3 = speed * np.cos(alpha), speed * np.sin(alpha)
    m_f1, m_f3 = params.theta[3, 3], params.theta[5, 5]
    r1 = -r3 * np.tan(theta) + ((m_f3 - m_f1) * v1 * v3 + (k["K_M0"] + k["K_M"] * alpha) * speed ** 2) \
        / (mbar * g * np.cos(theta))
    out = _glide(params, xi, speed, alpha, float(m0), (r1, 0.0, r3), check_engine, depth)
    if check_engine:
        check_mass_in_hull(params, out.mass_position, f"the closed-form glide at {np.degrees(xi):.6g} deg")
    return out


# ----- (b) root solves of the full vector field ---------------------------------------------------
def _residual(params: VehicleParams, arrays, v1, v3, theta, dv, r1, r3, depth=0.0) -> np.ndarray:
    """d/dt of (Pi, P, P_mbar) and q (Case 2, full vector field) at the glide's state, the hull
    origin at ``depth`` [m] (the water column's density and pressure there)."""
    gamma = np.array([-np.sin(theta), 0.0, np.cos(theta)])
    u = -params.moving_mass * params.gravity * gamma
    s = State(np.array([0.0, 0.0, -depth]), glide_quaternion(theta), np.zeros(3), np.array([v1, 0.0, v3]),
              np.array([r1, 0.0, r3]), np.zeros(3), np.float64(dv))
    y = state_to_case2(s, arrays)
    dy = case2_rhs(0.0, y, arrays, lambda t, st: u)
    return np.concatenate([dy[3:13], dy[16:20]])   # q, Pi, P, P_mbar, dV (r-dot is 0 by construction)


def _scale(params: VehicleParams) -> float:
    """The force scale rho V g [N] of the residuals."""
    return params.gravity * params.displaced_mass


def _solve(fun, x0, what: str, scale: float):
    from scipy.optimize import least_squares   # here: importing the tasks must not load scipy.optimize

    try:
        with np.errstate(over="ignore", invalid="ignore"):
            sol = least_squares(fun, x0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
            worst = float(np.abs(fun(sol.x)).max())
    except (OverflowError, np.linalg.LinAlgError, FloatingPointError) as exc:
        raise NoSteadyGlide(f"no steady glide found for {what}: the root solve left double precision "
                            f"({exc}); the inputs are beyond the vehicle's range") from None
    if not np.all(np.isfinite(sol.x)) or worst > RESIDUAL_RTOL * scale:
        raise NoSteadyGlide(f"no steady glide found for {what} (the root solve stopped with a residual of "
                            f"{worst:.3g}, bound {RESIDUAL_RTOL * scale:.3g})")
    return sol.x


def steady_glide(params: VehicleParams, glide_angle: float, speed: float, mass_z: float = 0.0,
                 check_engine: bool = True, depth: float = 0.0) -> SteadyGlide:
    """The steady glide of angle xi [rad], speed V [m/s], r_p3 = mass_z [m] of the full model,
    the hull origin at ``depth`` d [m] (world z = -d; it matters in a water column).

    Unknowns (v1, v3, theta, dV, r_p1) with the state's derivatives zero and the constraints
    |v| = V, theta - atan2(v3, v1) = xi; started from the closed forms. Returns a SteadyGlide
    whose m0 is the one the engine volume dV gives at that depth (:func:`buoyancy_at`).
    NoSteadyGlide (a ValueError) if none exists; ValueError for a depth that is not finite.
    """
    _coefficients(params)
    speed = _check_speed(speed)
    r3 = _mass_z(params, mass_z)
    _check_angle(params, glide_angle)
    depth = check_depth(depth)
    xi = float(glide_angle)
    start = closed_form_glide(params, xi, speed, r3, check_engine=False, depth=depth)   # the initial guess
    arrays = params.arrays()
    rho = params.fluid_density
    scale = _scale(params)

    def fun(x):
        v1, v3, theta, dvs, r1 = x
        res = _residual(params, arrays, v1, v3, theta, dvs / rho, r1, r3, depth)
        return np.concatenate([res, [scale * (np.hypot(v1, v3) - speed) / speed,
                                     scale * (theta - np.arctan2(v3, v1) - xi)]])

    x0 = [start.velocity[0], start.velocity[2], start.pitch, start.engine_volume * rho,
          start.mass_position[0]]
    v1, v3, theta, dvs, r1 = _solve(fun, x0, f"glide angle {np.degrees(xi):.6g} deg, speed {speed:.6g} m/s",
                                     scale)
    dv = dvs / rho
    base, rho_e = buoyancy_at(params, depth, (-np.sin(theta), 0.0, np.cos(theta)))
    m0 = base - rho_e * dv
    alpha = float(np.arctan2(v3, v1))
    out = _glide(params, theta - alpha, float(np.hypot(v1, v3)), alpha, m0, (r1, 0.0, r3), check_engine, depth)
    check_mass_in_hull(params, out.mass_position, f"the glide at {np.degrees(xi):.6g} deg, {speed:.6g} m/s")
    return dataclasses.replace(out, velocity=np.array([v1, 0.0, v3]))


def _alpha_from_pitch(k: dict, theta: float, m0: float) -> float:
    """The smallest-|alpha| root of alpha = alpha_closed(theta - alpha).

    Searched on both sides of alpha = 0: with K_L0 != 0 the small-|alpha| branch crosses zero (a
    steep climb of a wing with K_L0 < 0 flies at alpha > 0: its lift K_L0 + K_L alpha must be
    negative there, which alpha in (0, -K_L0 / K_L) gives), so the sign of -m0 does not fix it.
    """
    sign = 1.0 if m0 > 0 else -1.0
    h = lambda a: _alpha_of(k, theta - a) - a
    from scipy.optimize import brentq   # here, as in _solve

    # xi = theta - alpha must stay a dive (m0 > 0) or a climb and steeper than the bound; the
    # grid runs outwards from alpha = 0 on each side, so the first bracket is the smallest |alpha|.
    best = None
    for side in (1.0, -1.0):
        grid = side * np.linspace(0.0, np.pi / 2 - 1e-9, 20001)
        xs = theta - grid
        ok = (np.abs(xs) < np.pi / 2) & (np.sign(xs) == -sign)
        vals = np.array([h(a) if o else np.nan for a, o in zip(grid, ok)])
        for i in range(len(grid) - 1):
            if np.isfinite(vals[i]) and np.isfinite(vals[i + 1]) and vals[i] * vals[i + 1] <= 0:
                root = float(brentq(h, min(grid[i], grid[i + 1]), max(grid[i], grid[i + 1]),
                                    xtol=1e-15, rtol=1e-15))
                if best is None or abs(root) < abs(best):
                    best = root
                break
    if best is None:
        raise NoSteadyGlide("no angle of attack balances lift and drag at this pitch")
    return best


def glide_from_pitch(params: VehicleParams, pitch: float, net_buoyancy: float, mass_z: float = 0.0,
                     check_engine: bool = True, depth: float = 0.0) -> SteadyGlide:
    """The steady glide at pitch theta [rad] with net buoyancy m0 [kg] (r_p3 = mass_z [m]), the
    hull origin at ``depth`` d [m]: m0 is the net buoyancy there, in the water column's density
    and pressure (:func:`buoyancy_at`); the speed does not depend on d, the engine volume does.

    The inverse of :func:`steady_glide`: unknowns (v1, v3, r_p1) with the state's derivatives
    zero at the engine volume dV that gives m0. A heavy glider (m0 > 0) dives, a light one climbs.
    Near the shallowest glide angle two glides share a pitch; this returns the one of smaller
    |alpha| (Leonard & Graver's branch, the one :func:`steady_glide` continues). NoSteadyGlide (a
    ValueError) when no glide has this pitch (too shallow for any glide angle the vehicle can fly).
    """
    k = _coefficients(params)
    theta, m0 = float(pitch), float(net_buoyancy)
    if not np.isfinite(theta) or not -np.pi / 2 < theta < np.pi / 2:
        raise ValueError(f"pitch must be in (-90, 90) deg, got {np.degrees(theta):.6g} deg")
    if not np.isfinite(m0) or m0 == 0.0:
        raise NoSteadyGlide(f"net buoyancy must be nonzero (positive: a dive, negative: a climb), got {m0!r}")
    r3 = _mass_z(params, mass_z)
    depth = check_depth(depth)
    dive, climb = shallowest_glide_angles(params)
    try:
        alpha = _alpha_from_pitch(k, theta, m0)
    except NoSteadyGlide:
        bound = dive if m0 > 0 else climb
        xs = np.linspace(bound, np.copysign(np.pi / 2 - 1e-6, bound), 20001)
        pitches = xs + np.array([_alpha_of(k, x) for x in xs])
        limit = np.nanmax(pitches) if m0 > 0 else np.nanmin(pitches)
        kind = "heavy glider (m0 > 0) dives" if m0 > 0 else "light glider (m0 < 0) climbs"
        side = "below" if m0 > 0 else "above"
        raise NoSteadyGlide(f"no steady glide at pitch {np.degrees(theta):.6g} deg with m0 = {m0:.6g} kg: a "
                            f"{kind}, at pitches {side} {np.degrees(limit):+.4f} deg (glide angles steeper "
                            f"than {np.degrees(bound):+.4f} deg)") from None
    xi = theta - alpha
    per_v2 = (-np.sin(xi) * (k["K_D0"] + k["K_D"] * alpha ** 2) + np.cos(xi) * (k["K_L0"] + k["K_L"] * alpha)) \
        / params.gravity
    if per_v2 * m0 <= 0:
        raise NoSteadyGlide(f"no steady glide at pitch {np.degrees(theta):.6g} deg with m0 = {m0:.6g} kg")
    speed = float(np.sqrt(m0 / per_v2))
    start = closed_form_glide(params, xi, speed, r3, check_engine=False)   # the initial guess
    dv = _engine_volume(params, m0, depth, theta)
    if check_engine:
        _check_engine(params, dv, m0, depth, theta)
    arrays = params.arrays()
    scale = _scale(params)

    def fun(x):
        v1, v3, r1 = x
        return _residual(params, arrays, v1, v3, theta, dv, r1, r3, depth)

    v1, v3, r1 = _solve(fun, [start.velocity[0], start.velocity[2], start.mass_position[0]],
                        f"pitch {np.degrees(theta):.6g} deg, m0 {m0:.6g} kg", scale)
    alpha = float(np.arctan2(v3, v1))
    out = _glide(params, theta - alpha, float(np.hypot(v1, v3)), alpha, m0, (r1, 0.0, r3), False, depth)
    check_mass_in_hull(params, out.mass_position, f"the glide at pitch {np.degrees(theta):.6g} deg, "
                                                  f"m0 {m0:.6g} kg")
    return dataclasses.replace(out, velocity=np.array([v1, 0.0, v3]), pitch=theta)


# ----- linearization ------------------------------------------------------------------------------
# The coordinates of the linearization: a glide is steady in every state but the position and the
# heading, and no force depends on either, so they are left out; the attitude enters only through
# Gamma = R^T k (heading-free), two components in the plane tangent to |Gamma| = 1.
LINEAR_STATE = ("Omega_1", "Omega_2", "Omega_3", "v_1", "v_2", "v_3", "zeta_1", "zeta_2",
                "r_1", "r_2", "r_3", "rdot_1", "rdot_2", "rdot_3", "dV")
LINEAR_INPUT = ("u_1", "u_2", "u_3", "pump_rate")


@dataclasses.dataclass(frozen=True, eq=False)
class GlideLinearization:
    """The full reference vector field linearized at a steady glide: z-dot = A z + B w.

    z (15,) = (Omega, v - v0, zeta, r - r_p, r-dot, dV - dV0) [rad/s, m/s, -, m, m/s, m^3]
    (:data:`LINEAR_STATE`), with zeta = T^T Gamma the attitude in the plane tangent to Gamma0:
    zeta_1 = -cos(theta0) Gamma_1 - sin(theta0) Gamma_3 ~ the pitch change [rad], zeta_2 =
    Gamma_2 ~ cos(theta0) x the roll [rad]. w (4,) = (u_int - u0 [N], pump rate [m^3/s])
    (:data:`LINEAR_INPUT`). A (15, 15) [1/s], B (15, 4); tangent T (3, 2).
    """

    glide: SteadyGlide
    A: np.ndarray
    B: np.ndarray
    tangent: np.ndarray

    def coordinates(self, state: State) -> np.ndarray:
        """z (..., 15) of a State (any leading dims): the deviation from the glide (heading-free)."""
        q = np.asarray(state.quaternion, dtype=float)
        w, x, y, z = q.tolist() if q.ndim == 1 else np.moveaxis(q, -1, 0)   # floats: a controller's hot path
        n2 = w * w + x * x + y * y + z * z   # Gamma = R^T (0, 0, -1): minus R's third row, q/|q|
        gam = np.stack([2 * (w * y - x * z), -2 * (y * z + w * x), 2 * (x * x + y * y) - n2], axis=-1) / np.expand_dims(n2, -1)
        return self.deviation(gam, state.angular_velocity, state.velocity, state.mass_position,
                              state.mass_velocity, state.engine_volume)

    def deviation(self, gravity, angular_velocity, velocity, mass_position, mass_velocity,
                  engine_volume) -> np.ndarray:
        """z (..., 15) from Gamma (..., 3) (gravity in body axes, unit), Omega, v, r, r-dot
        (..., 3) and dV (...) or (..., 1): what an observation without the heading gives."""
        g = self.glide
        dv = np.asarray(engine_volume, dtype=float)
        dv = (dv if dv.shape[-1:] == (1,) and dv.ndim == np.ndim(gravity) else dv[..., None]) - g.engine_volume
        return np.concatenate([angular_velocity, np.asarray(velocity) - g.velocity,
                               np.asarray(gravity) @ self.tangent, np.asarray(mass_position) - g.mass_position,
                               mass_velocity, dv], axis=-1)


def _tangent(theta: float) -> np.ndarray:
    """(3, 2): -dGamma/dtheta and e2 at Gamma0 = (-sin theta, 0, cos theta) (orthonormal, normal to it)."""
    return np.array([[-np.cos(theta), 0.0], [0.0, 1.0], [-np.sin(theta), 0.0]])


def _central_jacobian(fun, x0: np.ndarray, step: float) -> np.ndarray:
    """d fun / d x at x0 by central differences of step ``step`` (columns one per component)."""
    cols = []
    for i in range(x0.size):
        e = np.zeros_like(x0)
        e[i] = step
        cols.append((fun(x0 + e) - fun(x0 - e)) / (2 * step))
    return np.stack(cols, axis=-1)


def linearize_glide(params: VehicleParams, glide: SteadyGlide, step: float = 1e-7) -> GlideLinearization:
    """A, B of the full reference vector field (Case 2: equations (1), (6), the lift/drag and
    damping wrench, the buoyancy engine) at ``glide``, by central differences of step ``step``.

    The field is evaluated in the momenta x = (Pi, P, zeta, r, P_mbar, dV) (Case 2's own
    variables, with Gamma = (Gamma0 + T zeta)/|...|) at the state psi(z) and brought to z by the
    inverse of d psi / dz at the glide (exact at an equilibrium, where the field vanishes). The
    pump rate is the engine's (:func:`movingmass.reference.equations.pump_rate`). ValueError if the
    glide's engine volume lies at an end of the stroke (the pump cannot move both ways there).
    """
    from movingmass.params import case2_inertia
    from movingmass.reference.equations import case2_reduced_rhs, pump_rate

    arrays = params.arrays()
    lo, hi = arrays.engine_range
    if arrays.engine_max_rate > 0 and not lo < glide.engine_volume < hi:
        raise ValueError(f"glide.engine_volume {glide.engine_volume!r} must lie inside the engine's stroke "
                         f"({float(lo)}, {float(hi)}) m^3 to linearize the pump")
    tangent = _tangent(glide.pitch)
    gamma0 = np.array([-np.sin(glide.pitch), 0.0, np.cos(glide.pitch)])
    u0 = np.asarray(glide.control, dtype=float)
    z0 = np.zeros(15)

    def split(z):
        v = glide.velocity + z[3:6]
        gam = gamma0 + tangent @ z[6:8]
        return z[0:3], v, gam / np.linalg.norm(gam), glide.mass_position + z[8:11], z[11:14], glide.engine_volume + z[14]

    def psi(z):   # z -> the momentum coordinates x
        omega, v, gam, r, rdot, dv = split(z)
        nu = case2_inertia(arrays, r) @ np.concatenate([omega, v, rdot])
        return np.concatenate([nu[:6], z[6:8], r, nu[6:], [dv]])

    def rate(zw):   # (z, w) -> x-dot
        z, w = zw[:15], zw[15:]
        omega, v, gam, r, rdot, dv = split(z)
        nu = case2_inertia(arrays, r) @ np.concatenate([omega, v, rdot])
        x2 = np.concatenate([nu[:6], gam, r, nu[6:]])
        dx, _, _ = case2_reduced_rhs(x2, arrays, u0 + w[:3], dv)
        return np.concatenate([dx[:6], tangent.T @ dx[6:9], dx[9:], [pump_rate(w[3], dv, arrays)]])

    dpsi = _central_jacobian(psi, z0, step)
    jac = _central_jacobian(rate, np.zeros(19), step)
    a = np.linalg.solve(dpsi, jac)
    return GlideLinearization(glide, a[:, :15], a[:, 15:], tangent)


# Two linearizations on purpose. linearize_glide (above) works in heading-free coordinates with
# the inputs (B), what the LQR needs; glide_jacobian (below) differentiates the Case 2 state
# itself, quaternion included, with no change of coordinates, what glide_stability splits by the
# mirror symmetry. Each checks the other (tests/test_glide_control.py: the same 14 eigenvalues).
# The coordinates of glide_jacobian: (q, Pi, P, r, P_mbar) of the full Case 2 state, i.e. its
# components 3:19 (no position b, which no force depends on, and no engine volume, which the
# engine holds). In a water column the buoyancy depends on the height b_z: glide_jacobian(...,
# depth=True) then adds it in front, components (2, 3:19) (JACOBIAN_DEPTH_COORDINATES).
JACOBIAN_SLICE = slice(3, 19)
JACOBIAN_DEPTH_COORDINATES = np.r_[2, 3:19]


def jacobian_coordinates(depth: bool = False):
    """The components of the full Case 2 state that :func:`glide_jacobian` differentiates:
    :data:`JACOBIAN_SLICE` (16), or with ``depth`` (b_z, q, Pi, P, r, P_mbar) (17)."""
    return JACOBIAN_DEPTH_COORDINATES if depth else JACOBIAN_SLICE


def glide_jacobian(params: VehicleParams, glide: SteadyGlide, K=(0.0, 0.0, 0.0), D=(0.0, 0.0, 0.0),
                   step: float = 1e-7, depth: bool = False) -> np.ndarray:
    """(16, 16) Jacobian [1/s] of the full reference vector field at ``glide``; (17, 17) with
    ``depth``.

    Coordinates: (q, Pi, P, r, P_mbar) of the Case 2 state (:data:`JACOBIAN_SLICE`); with
    ``depth``, the hull origin's height b_z [m] first (world z, up: the depth is -b_z), whose
    row is b_z-dot = (R v)_z and whose column is the water column's buoyancy gradient (zero
    without a column). The mass is driven by u = u_glide - K (r - r_p) - D r-dot (K, D (3,)
    [N/m], [N s/m]; zero: the constant force of the glide, as a constant MuJoCo ctrl), the engine
    holds its volume. Central differences of step ``step`` (b_z in m).
    """
    K, D = np.diag(np.asarray(K, dtype=float)), np.diag(np.asarray(D, dtype=float))
    arrays = params.arrays()
    y0 = state_to_case2(glide.state(), arrays)
    u0, r0 = np.asarray(glide.control), np.asarray(glide.mass_position)
    coords = jacobian_coordinates(depth)

    def control(t, s):
        return u0 - K @ (s.mass_position - r0) - D @ s.mass_velocity

    def rate(x):
        y = y0.copy()
        y[coords] = x
        return case2_rhs(0.0, y, arrays, control)[coords]

    return _central_jacobian(rate, y0[coords], step)


def depth_jacobian(params: VehicleParams, glide: SteadyGlide, K=(0.0, 0.0, 0.0), D=(0.0, 0.0, 0.0),
                   step: float = 1e-7) -> np.ndarray | None:
    """:func:`glide_jacobian` with ``depth=True`` (17, 17) where the glide's linearization keeps the
    depth as a state: a water column (``params.has_ocean``) whose buoyancy changes with the depth
    there, i.e. the b_z column not exactly zero. None otherwise (no column; a constant-density
    table with an incompressible hull, or the table's held end: the depth is then a structural
    zero like the heading, and the 16-coordinate Jacobian, whose entries are this one's without
    b_z bit for bit (the same field evaluations, column by column), is the glide's)."""
    if not params.arrays().has_ocean:
        return None
    jac = glide_jacobian(params, glide, K, D, step, depth=True)
    return jac if np.any(jac[:, 0]) else None


def glide_eigenvalues(params: VehicleParams, glide: SteadyGlide, K=(0.0, 0.0, 0.0), D=(0.0, 0.0, 0.0),
                      step: float = 1e-7) -> np.ndarray:
    """Eigenvalues [1/s] of the full reference vector field linearized at ``glide``.

    The eigenvalues of :func:`glide_jacobian` (same arguments) without the two structural zeros
    (the quaternion's norm and the heading, which no force depends on). Sorted by decreasing
    real part: the first is the least stable mode. (The exact removal of those two zeros, and the
    split into vertical-plane and lateral modes: :func:`movingmass.analysis.glide_stability.glide_stability`.)
    In a water column whose buoyancy changes with depth the depth is a state too (the Jacobian
    with ``depth=True``, docs/stability.md "Glides in a water column"): 15 eigenvalues.
    """
    jac = depth_jacobian(params, glide, K, D, step)
    if jac is None:   # no column, or its buoyancy does not change with depth here
        jac = glide_jacobian(params, glide, K, D, step)
    ev = np.linalg.eigvals(jac)
    ev = np.delete(ev, np.argsort(np.abs(ev))[:2])
    return ev[np.argsort(-ev.real, kind="stable")]


# ----- steady spirals (Zhang, Yu, Zhang & Zhang 2013) ---------------------------------------------
# The planar glide's initial guess scans glide angles this finely (radians, over the steep side).
_GUESS_ANGLES = 721
# The continuation in r_p2 refuses a step that turns the attitude's vertical by more than this.
_MAX_TURN = np.radians(10.0)


@dataclasses.dataclass(frozen=True)
class SteadySpiral:
    """A steady spiral (a steady glide when it does not turn). Angles [rad], docs/glider.md's signs.

    speed V [m/s]; alpha = atan2(v3, v1), beta = asin(v2 / V); pitch theta (nose up positive) and
    roll phi (starboard wing down positive), the ZYX Euler angles of the attitude (heading 0 at
    the instant described); turn_rate omega3 [rad/s] about the downward vertical: positive turns
    to starboard (clockwise seen from above), negative to port; turn_radius [m] of the horizontal
    circle the hull's origin traces (inf when omega3 = 0); glide_angle of the helix (the angle of
    the velocity to the horizontal, a dive negative); velocity v (3,) [m/s] body axes relative to
    the water; angular_velocity Omega = omega3 Gamma (3,) [rad/s] body axes; control u_int (3,)
    [N] holding the mass at rest in the hull; net_buoyancy m0 [kg] at engine_volume dV [m^3].
    """

    speed: float
    alpha: float
    beta: float
    pitch: float
    roll: float
    turn_rate: float
    turn_radius: float
    glide_angle: float
    net_buoyancy: float
    engine_volume: float
    mass_position: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    control: np.ndarray
    depth: float = 0.0          # d [m] of the hull origin where m0 holds (world z = -d)

    @property
    def quaternion(self) -> np.ndarray:
        return spiral_quaternion(self.pitch, self.roll)

    def state(self, position=None) -> State:
        """The reference State of this spiral at heading 0 (the mass at rest at r_p), at
        ``position`` (3,) [m] (default (0, 0, -depth))."""
        position = (0.0, 0.0, -self.depth) if position is None else position
        return State(np.asarray(position, dtype=float), self.quaternion, np.array(self.angular_velocity),
                     np.array(self.velocity), np.array(self.mass_position), np.zeros(3),
                     np.float64(self.engine_volume))

    def to_dict(self) -> dict:
        """JSON-ready numbers, angles in degrees (the spiral direction of the glide command).
        turn_radius is null when the glider does not turn (JSON has no infinity)."""
        vec = lambda x: np.asarray(x, dtype=float).tolist()   # noqa: E731
        return {"speed": float(self.speed), "alpha_deg": float(np.degrees(self.alpha)),
                "beta_deg": float(np.degrees(self.beta)), "pitch_deg": float(np.degrees(self.pitch)),
                "roll_deg": float(np.degrees(self.roll)), "turn_rate": float(self.turn_rate),
                "turn_radius": float(self.turn_radius) if np.isfinite(self.turn_radius) else None,
                "glide_angle_deg": float(np.degrees(self.glide_angle)),
                "velocity": vec(self.velocity), "angular_velocity": vec(self.angular_velocity),
                "control": vec(self.control), "mass_position": vec(self.mass_position),
                "engine_volume": float(self.engine_volume), "net_buoyancy_kg": float(self.net_buoyancy),
                "depth": float(self.depth)}


def spiral_quaternion(pitch: float, roll: float) -> np.ndarray:
    """(w, x, y, z) body to world (MuJoCo's z-up) of pitch theta and roll phi at heading 0.

    The NED attitude q_ned = R_y(theta) R_x(phi) seen from the z-up world, whose turn by pi about
    x maps NED to it: (0, 1, 0, 0) * q_ned; at phi = 0 this is :func:`glide_quaternion`.
    """
    t, f = pitch / 2.0, roll / 2.0
    q_ned = np.array([np.cos(t) * np.cos(f), np.cos(t) * np.sin(f), np.sin(t) * np.cos(f),
                      -np.sin(t) * np.sin(f)])
    return quat_mul(np.array([0.0, 1.0, 0.0, 0.0]), q_ned)


def _gamma(theta: float, phi: float) -> np.ndarray:
    """Gamma = R^T k at pitch theta and roll phi: (-sin theta, sin phi cos theta, cos phi cos theta)."""
    return np.array([-np.sin(theta), np.sin(phi) * np.cos(theta), np.cos(phi) * np.cos(theta)])


def holding_force(params: VehicleParams, angular_velocity, velocity, mass_position, gamma) -> np.ndarray:
    """u_int (3,) [N] that keeps the mass at rest in the hull (r-dot = 0) in a steady motion.

    From Case 2's P_mbar-dot = P_mbar x Omega + mbar g Gamma + u with P_mbar = mbar (v + Omega x r)
    constant in body axes: u = mbar Omega x (v + Omega x r) - mbar g Gamma, the force giving the
    mass its centripetal acceleration Omega x v_mbar less its weight (-mbar g Gamma at Omega = 0).
    """
    om, r = np.asarray(angular_velocity, float), np.asarray(mass_position, float)
    v_mass = np.asarray(velocity, float) + np.cross(om, r)
    return params.moving_mass * (np.cross(om, v_mass) - params.gravity * np.asarray(gamma, float))


def _spiral_residual(params: VehicleParams, arrays, x, r_p, dv, depth=0.0) -> np.ndarray:
    """d/dt of (Pi, P, P_mbar) (Case 2, full vector field) at the spiral x = (v, omega3, theta, phi).

    r-dot is 0 and Gamma-dot = Gamma x Omega is 0 by construction (Omega = omega3 Gamma)."""
    v, w, theta, phi = x[:3], x[3], x[4], x[5]
    gam = _gamma(theta, phi)
    om = w * gam
    u = holding_force(params, om, v, r_p, gam)
    s = State(np.array([0.0, 0.0, -depth]), spiral_quaternion(theta, phi), om, np.asarray(v, float), np.asarray(r_p, float),
              np.zeros(3), np.float64(dv))
    dy = case2_rhs(0.0, state_to_case2(s, arrays), arrays, lambda t, st: u)
    return np.concatenate([dy[7:13], dy[16:19]])   # Pi, P, P_mbar


def _check_spiral_inputs(params: VehicleParams, mass_position, engine_volume) -> tuple[np.ndarray, float]:
    try:
        r = np.array(mass_position, dtype=float)
    except (TypeError, ValueError):
        r = None
    if r is None or r.shape != (3,) or not np.all(np.isfinite(r)):
        raise ValueError(f"mass_position must be three finite numbers [m] (body axes), got {mass_position!r}")
    check_mass_in_hull(params, r, "mass_position")
    try:
        dv = float(engine_volume)
    except (TypeError, ValueError):
        dv = float("nan")
    if not np.isfinite(dv):
        raise ValueError(f"engine_volume must be a finite number [m^3], got {engine_volume!r}")
    engine = params.buoyancy_engine
    if engine is None and dv != 0.0:
        raise ValueError(f"engine_volume is {dv!r} m^3 but the vehicle has no buoyancy_engine (it must be 0)")
    if engine is not None and not engine.volume_range[0] <= dv <= engine.volume_range[1]:
        raise ValueError(f"engine_volume {dv!r} m^3 is outside the engine's stroke "
                         f"{[float(x) for x in engine.volume_range]} m^3")
    return r, dv


def _planar_guess(params: VehicleParams, k: dict, m0: float, r1: float, r3: float) -> np.ndarray:
    """x = (v1, 0, v3, 0, theta, 0) of the closed-form glide whose r_p1 is r1.

    Glide angles from the shallowest to 89 deg on the side m0 gives (heavy: a dive), on the
    small-|alpha| branch of Leonard & Graver; the crossing of r_p1(xi) nearest to the shallowest
    glide. A guess only: the root solve of the full model corrects it. NoSteadyGlide when no
    glide of that branch has this r_p1 (the message gives the range it spans).
    """
    dive, climb = shallowest_glide_angles(params)
    bound = dive if m0 > 0 else climb
    xs = np.linspace(bound, np.copysign(np.radians(89.0), bound), _GUESS_ANGLES)[1:]
    guesses, r1s = [], []
    for xi in xs:
        alpha = _alpha_of(k, xi)
        per_v2 = (-np.sin(xi) * (k["K_D0"] + k["K_D"] * alpha ** 2)
                  + np.cos(xi) * (k["K_L0"] + k["K_L"] * alpha)) / params.gravity
        if not np.isfinite(alpha) or per_v2 * m0 <= 0:
            continue
        g = closed_form_glide(params, xi, float(np.sqrt(m0 / per_v2)), r3, check_engine=False)
        guesses.append(g)
        r1s.append(g.mass_position[0] - r1)
    if not guesses:
        raise NoSteadyGlide(f"no steady glide with net buoyancy m0 = {m0:.6g} kg")
    r1s = np.array(r1s)
    cross_at = np.flatnonzero(np.sign(r1s[:-1]) != np.sign(r1s[1:]))
    if not cross_at.size:
        lo, hi = r1 + r1s.min(), r1 + r1s.max()
        raise NoSteadyGlide(f"no steady glide with net buoyancy m0 = {m0:.6g} kg and r_p3 = {r3:.6g} m has "
                            f"r_p1 = {r1:.6g} m: its glides between {np.degrees(xs[0]):+.4f} and +-89 deg "
                            f"hold the mass at r_p1 in [{lo:.6g}, {hi:.6g}] m")
    g = guesses[int(cross_at[0])]
    return np.array([g.velocity[0], 0.0, g.velocity[2], 0.0, g.pitch, 0.0])


def steady_spiral(params: VehicleParams, mass_position, engine_volume: float, depth: float = 0.0) -> SteadySpiral:
    """The steady spiral (Zhang et al. 2013) of the full model with the mass held at r_p.

    mass_position r_p (3,) [m], body axes, strictly inside the hull; engine_volume dV [m^3] within
    the engine's stroke. Unknowns (v (3), omega3, theta, phi): every body-frame momentum
    derivative of the Case 2 vector field (Pi, P, P_mbar) zero with Omega = omega3 Gamma (so
    Gamma-dot = 0), r-dot = 0 and the mass held by :func:`holding_force`. Started from the
    closed-form glide of the same r_p1, r_p3 and m0, solved at r_p2 = 0, then continued in r_p2
    (halving the step where a solve fails). With r_p2 = 0 on a laterally symmetric vehicle this is
    the planar glide (omega3 = 0). ValueError on bad input; NoSteadyGlide (a ValueError) where no
    steady motion is found (m0 = 0, no glide of that trim, or the continuation fails). In a
    water column the motion is the one at ``depth`` [m] (the hull origin's); its m0 is the net
    buoyancy there at the spiral's attitude (:func:`buoyancy_at`).
    """
    k = _coefficients(params)
    _check_plane_axes(params)
    r_p, dv = _check_spiral_inputs(params, mass_position, engine_volume)
    depth = check_depth(depth)
    base, rho_e = buoyancy_at(params, depth)   # level: the guess's m0 (its sign picks dive or climb)
    m0 = base - rho_e * dv
    if abs(m0) <= 1e-12 * params.displaced_mass:
        raise NoSteadyGlide(f"net buoyancy m0 = {m0:.3g} kg at engine volume {dv!r} m^3: a neutral glider "
                            f"does not glide (no steady motion but rest)")
    arrays = params.arrays()
    scale = _scale(params)
    what = f"mass position {r_p.tolist()} m, engine volume {dv:.6g} m^3"

    def solve(x0, r):
        fun = lambda z: _spiral_residual(params, arrays, z, r, dv, depth)   # noqa: E731
        return _solve(fun, x0, what, scale)

    try:
        x = _planar_guess(params, k, m0, r_p[0], r_p[2])
    except NoSteadyGlide as first:
        # The closed forms have the hull's centre of mass at the origin; in the glide's moment
        # balance a hull mass m_b at r_b weighs as the moving mass would at r_p + (m_b / mbar) r_b,
        # so the guess is tried again at that position (the Seawing's m_b r_b1 / mbar = -0.40 m:
        # no climb of its travel is found without it, docs/tasks.md "Roll against rudder"). Tried
        # second only: where the first guess works, it is kept. The solve is the full model's.
        r_eq = np.asarray(r_p, dtype=float) + params.hull_mass * np.asarray(params.hull_cg, dtype=float) / params.moving_mass
        if np.array_equal(r_eq, r_p):
            raise
        try:
            x = _planar_guess(params, k, m0, r_eq[0], r_eq[2])
        except NoSteadyGlide:
            raise first from None   # the message names the mass position asked for
    r_plane = np.array([r_p[0], 0.0, r_p[2]])
    try:   # the glide in the vertical plane, its lateral unknowns exactly 0 (a symmetric vehicle)
        planar = lambda z: np.array([z[0], 0.0, z[1], 0.0, z[2], 0.0])   # noqa: E731
        x = planar(_solve(lambda z: _spiral_residual(params, arrays, planar(z), r_plane, dv, depth),
                          x[[0, 2, 4]], what, scale))
    except NoSteadyGlide:   # no planar glide (a laterally asymmetric vehicle): spiral at r_p2 = 0
        x = solve(x, r_plane)
    return _spiral(params, _continue_in_r2(params, solve, x, r_p), r_p, dv, depth)


def _continue_in_r2(params: VehicleParams, solve, x, r_p) -> np.ndarray:
    """Follow the root x from r_p2 = 0 to r_p[1] in steps of at most a2/20, halving a step whose
    solve fails or jumps (Gamma turning by more than _MAX_TURN, the speed changing by 20 %)."""
    if r_p[1] == 0.0:
        return x
    largest = min(1.0, params.semi_axes[1] / 20.0 / abs(r_p[1]))
    done, step = 0.0, largest
    while done < 1.0:
        step = min(step, 1.0 - done)
        try:
            new = solve(x, np.array([r_p[0], (done + step) * r_p[1], r_p[2]]))
            turn = np.arccos(np.clip(_gamma(x[4], x[5]) @ _gamma(new[4], new[5]), -1.0, 1.0))
            if turn > _MAX_TURN or abs(np.linalg.norm(new[:3]) / np.linalg.norm(x[:3]) - 1.0) > 0.2:
                raise NoSteadyGlide("the spiral jumped")
        except NoSteadyGlide:
            step /= 2.0
            if step < largest / 256:
                raise NoSteadyGlide(f"no steady spiral found for r_p = {r_p.tolist()} m: following it from "
                                    f"r_p2 = 0 stopped at r_p2 = {done * r_p[1]:.6g} m") from None
            continue
        x, done, step = new, done + step, min(2.0 * step, largest)
    return x


def _spiral(params: VehicleParams, x, r_p, dv, depth) -> SteadySpiral:
    v, w = np.array(x[:3]), float(x[3])
    # The solve's (theta, phi) may leave (-90, 90) x (-180, 180] deg: read them back from Gamma.
    g0 = _gamma(x[4], x[5])
    base, rho_e = buoyancy_at(params, depth, g0)   # at the spiral's attitude (the engine's depth)
    m0 = base - rho_e * dv
    theta, phi = float(pitch_from_gravity(g0)), float(np.arctan2(g0[1], g0[2]))
    gam = _gamma(theta, phi)
    speed = float(np.linalg.norm(v))
    down = float(gam @ v)                        # the velocity's component along gravity
    horizontal = float(np.sqrt(max(speed ** 2 - down ** 2, 0.0)))
    radius = horizontal / abs(w) if w != 0.0 else float("inf")
    om = w * gam
    return SteadySpiral(speed, float(np.arctan2(v[2], v[0])), float(np.arcsin(v[1] / speed)), theta, phi, w,
                        float(radius), float(np.arctan2(-down, horizontal)), float(m0), float(dv),
                        r_p.copy(), v, om + 0.0, holding_force(params, om, v, r_p, gam) + 0.0, float(depth))


def spiral_eigenvalues(params: VehicleParams, spiral: SteadySpiral, K=(0.0, 0.0, 0.0), D=(0.0, 0.0, 0.0),
                       step: float = 1e-7) -> np.ndarray:
    """Eigenvalues [1/s] of the reduced Case 2 vector field linearized at the steady ``spiral``.

    The spiral is an equilibrium of the reduced state x2 = (Pi, P, Gamma, r, P_mbar) (15,): the
    heading and position it drops are cyclic. The mass is driven by the servo of
    :func:`movingmass.control.laws.hold_mass`, u = u_spiral - K (r - r_p) - D r-dot (K, D (3,) [N/m],
    [N s/m]); the engine holds its volume. Central differences of step ``step``; the structural
    zero of |Gamma| (a Casimir) is dropped. Sorted by decreasing real part (the first is the
    least stable mode). In a water column whose buoyancy changes with depth the height b_z
    is a state too (b_z-dot = -Gamma . v), adding the depth mode (docs/stability.md, "Glides in a
    water column"): 15 eigenvalues instead of 14; a column whose buoyancy does not change there
    (the height's column exactly zero) gives the 14 of no column, bit for bit.
    """
    from movingmass.params import case2_inertia
    from movingmass.reference.equations import case2_reduced_rhs, reduced_of

    K, D = np.asarray(K, dtype=float), np.asarray(D, dtype=float)
    arrays = params.arrays()
    x0 = reduced_of(state_to_case2(spiral.state(), arrays))
    u0, r0 = np.asarray(spiral.control), np.asarray(spiral.mass_position)
    height = np.float64(-spiral.depth) if arrays.has_ocean else None

    def f(x):
        r = x[9:12]
        rdot = np.linalg.solve(case2_inertia(arrays, r), np.concatenate([x[:6], x[12:15]]))[6:]
        u = u0 - K * (r - r0) - D * rdot
        if x.size == 15:
            return case2_reduced_rhs(x, arrays, u, np.float64(spiral.engine_volume), height)[0]
        dx, _, v = case2_reduced_rhs(x[:15], arrays, u, np.float64(spiral.engine_volume), x[15])
        return np.concatenate([dx, [-(x[6:9] @ v)]])   # b_z-dot = (R v)_z = -Gamma . v

    def jacobian(x):
        jac = np.empty((x.size, x.size))
        for j in range(x.size):
            e = np.zeros(x.size)
            e[j] = step
            jac[:, j] = (f(x + e) - f(x - e)) / (2 * step)
        return jac

    jac = jacobian(x0) if height is None else jacobian(np.concatenate([x0, [height]]))
    if jac.shape[0] == 16 and not np.any(jac[:15, 15]):   # the buoyancy does not change with depth here
        jac = jac[:15, :15]
    ev = np.linalg.eigvals(jac)
    ev = np.delete(ev, np.argmin(np.abs(ev)))
    return ev[np.argsort(-ev.real, kind="stable")]


# ----- the eccentric battery (Seaglider, Seawing): a slide along e1 and a hinge about it ---------
def _with_battery(params: VehicleParams, battery: EccentricBattery, roll: float) -> VehicleParams:
    """params with the battery's own rotational inertia at ``roll`` added to the hull's: exact for
    any motion in which the battery is at rest in the hull (it then turns with it)."""
    if abs(battery.mass - params.moving_mass) > 1e-12 * params.moving_mass:
        raise ValueError(f"the battery's mass {battery.mass!r} kg is not the vehicle's moving_mass "
                         f"{params.moving_mass!r} kg")
    return params.with_(hull_inertia=np.asarray(params.hull_inertia if params.hull_inertia is not None
                                                else params.J_b) + battery.inertia_at(roll))


def battery_spiral(params: VehicleParams, battery: EccentricBattery, slide: float, roll: float,
                   engine_volume: float, depth: float = 0.0) -> SteadySpiral:
    """The steady spiral with the eccentric battery held at ``slide`` [m] and ``roll`` [rad].

    :func:`steady_spiral` with the mass at battery.position(slide, roll) and the battery's own
    inertia (rotated by roll) added to the hull's (it turns with the hull). params.moving_mass must
    be the battery's mass. ValueError naming ``slide``/``roll`` outside the travel or not finite;
    NoSteadyGlide as steady_spiral.
    """
    slide, roll = battery.check(slide, roll)
    return steady_spiral(_with_battery(params, battery, roll), battery.position(slide, roll), engine_volume,
                         depth)


def battery_controls(spiral: SteadySpiral, battery: EccentricBattery, roll: float) -> np.ndarray:
    """(slide force [N], hinge torque [N m]) holding the battery at rest in the hull in ``spiral``.

    The hull's force on the battery is the point mass's u_int (:func:`holding_force`); the drives
    give its part along e1 and the moment about e1 of it (at r) plus the torque that turns the
    battery's own inertia with the hull, Omega x (I Omega): e1 . (r x u + Omega x I(roll) Omega).
    The joints' constraints carry the rest.
    """
    r, u, om = spiral.mass_position, spiral.control, spiral.angular_velocity
    torque = np.cross(r, u) + np.cross(om, battery.inertia_at(roll) @ om)
    return np.array([u[0], torque[0]])
