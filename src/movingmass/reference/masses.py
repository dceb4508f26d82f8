"""Case 2 equations of motion with any number of internal masses, force-driven or prescribed.

Woolsey & Leonard (2002) write the vehicle with one internal point mass; Leonard & Graver (2001)
and Zhang et al. (2013) treat the battery's motion as given. This module generalizes the paper's
Case 2 form, eq. (6), to n internal bodies i = 1..n in the hull (docs/model.md, "Internal
masses"), each of mass m_i at body point r_i (body axes):

* a *free* mass is a point mass on three slides driven by an internal force u_i (from the hull,
  body axes): its r_i and momentum P_i = m_i (v + Omega x r_i + r_i-dot) are state variables;
* a *prescribed* mass moves along a given path r_i(t) (with r_i-dot, r_i-ddot), whatever force
  that takes; it may carry an isotropic rotational inertia s_i about its centre that spins with
  a given angular velocity omega_i(t) relative to the hull (a battery rolled about the long
  axis). A fixed mass is a prescribed one with a constant path;
* a *joint* mass (:class:`JointMass`) is a rigid body on a slide along a unit axis a and a hinge
  about it (the eccentric battery), force-driven on its joints: its joint coordinates
  q = (x, theta) and their conjugate momenta p = dT/dq-dot are state variables, with
  r = o + x a + R(a, theta) c, velocity w = v + Omega x r + J q-dot (J = dr/dq) and angular
  velocity omega_b = Omega + a theta-dot, and Lagrange's equations in the joints

      q-dot = (from the velocity solve),   p-dot = dT/dq + m g J^T Gamma + tau

  (dT/dq at fixed Omega, v, q-dot; tau the drive's force along the slide and torque about the
  hinge); its momentum m w and r x m w + I omega_b are part of P and Pi.

With Pi and P the system's total angular momentum about the body origin and total linear
momentum (body axes), the equations are, with Gamma = R^T k,

    Pi-dot  = Pi x Omega + P x v + g (m_b r_g + sum_i m_i r_i - rho V r_cb - rho dV r_e) x Gamma + T_ext
    P-dot   = P x Omega + g (m_b + sum_i m_i - rho V - rho dV) Gamma + F_ext
    r_j-dot = P_j / m_j - v - Omega x r_j                                   (free j)
    P_j-dot = P_j x Omega + m_j g Gamma + u_j                               (free j)

Internal forces, the prescribed masses' included, cancel in Pi and P (the paper's remark on (6)),
so the two total-momentum equations hold whatever drives the masses. The velocities follow from
the momenta by one 6x6 solve:

    A (Omega, v) = (Pi - sum_free r_j x P_j - sum_pres (m_i r_i x r_i-dot + s_i omega_i),
                    P  - sum_free P_j       - sum_pres m_i r_i-dot)
    A = M_hull + sum_pres [[s_i I - m_i r_i^ r_i^, m_i r_i^], [-m_i r_i^, m_i I]]

with M_hull the hull/fluid block of the paper's M_1 (J_b + Theta_11, m_b r_g^ + Theta_12; ...);
with joint masses the solve is (6 + 2 n_joint) square in (Omega, v, q-dot), each joint mass adding
its m B^T B + C^T I C (B eta = w, C eta = omega_b) and its p to the right-hand side.

The state y (14 + 6 n_free + 4 n_joint,) is (b, q, Pi, P, r_1, P_1, ..., r_k, P_k, q_1, p_1, ...,
dV) over the free masses, then the joint masses, in order: with one free mass it is :mod:`movingmass.reference.equations`' Case 2 state, entry for
entry. Unbatched (one vehicle); the hull's terms (the buoyancy engine's volume dV at r_e, damping,
lift/drag) are those of :mod:`movingmass.reference.equations`, evaluated by the same functions,
and so is the engine's rate: dV-dot = :func:`movingmass.reference.equations.pump_rate` of a pump
pump(t, MassesState) -> [m^3/s] (clipped to +-max_rate, stopped at the volume range's ends).

A uniform current c (world frame, constant) is a change of frame, as in
:mod:`movingmass.reference.water`: :func:`trajectory` integrates in the frame of the water,
b' = b - c t, v' = v - R^T c (Omega, q, the masses' r_i, r_i-dot and dV unchanged: they are
relative to the hull), where every fluid term sees the velocity relative to the water, and maps
the states back; the control and the pump are handed the ground-frame state.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, NamedTuple, Sequence

import numpy as np
from scipy.integrate import solve_ivp

from movingmass._linalg import cross, hat, matvec, normalize, quat_rate, quat_to_mat
from movingmass.errors import SimulationDiverged
from movingmass.params import DynamicsArrays
from movingmass.reference.equations import _add_external, _extra_terms, pump_rate
from movingmass.reference.integrate import REFERENCE_ATOL, REFERENCE_RTOL
from movingmass.state import gravity_direction

__all__ = ["FreeMass", "PrescribedMass", "JointMass", "MassSystem", "MassesState", "Path", "Spin",
           "fixed_path", "state_size", "to_y", "to_state", "rhs", "energy", "casimirs", "zero_control",
           "prescribed_loads", "actuator_power", "integrate", "trajectory", "Pump"]

Path = Callable[[float], tuple]   # t -> (r (3,), r-dot (3,), r-ddot (3,)) [m, m/s, m/s^2]
Spin = Callable[[float], tuple]   # t -> (omega (3,), omega-dot (3,)) relative to the hull [rad/s]


@dataclass(frozen=True)
class FreeMass:
    """A point mass m [kg] on three slides, driven by the force the model's control gives it."""

    name: str
    mass: float


@dataclass(frozen=True)
class PrescribedMass:
    """A mass m [kg] moved along ``path``; optionally an isotropic rotational inertia ``inertia``
    s [kg m^2] about its centre, spinning at ``spin(t)`` relative to the hull (None: no spin)."""

    name: str
    mass: float
    path: Path
    inertia: float = 0.0
    spin: Spin | None = None


@dataclass(frozen=True)
class JointMass:
    """A rigid body on a slide along the unit ``axis`` a and a hinge about the same axis through
    ``anchor`` o (hull axes, at slide 0): the eccentric battery of a Seaglider or Seawing,
    force-driven. Its joint coordinates (x [m], theta [rad]) put its centre of mass at
    r = o + x a + R(a, theta) c, with ``offset`` c [m] the centre of mass from the anchor at
    theta = 0, and turn its ``inertia`` I_0 (3, 3) [kg m^2] (about the centre of mass, hull axes,
    at theta = 0) to R I_0 R^T. Driven by a force along the slide and a torque about the hinge
    (the ``drive`` of :func:`rhs`)."""

    name: str
    mass: float
    axis: tuple
    anchor: tuple
    offset: tuple
    inertia: tuple


def _turn(a: np.ndarray, theta: float) -> np.ndarray:
    """R(a, theta) (3, 3): the rotation by theta about the unit axis a."""
    half = 0.5 * float(theta)
    return quat_to_mat(np.concatenate([[np.cos(half)], np.sin(half) * a]))


def _joint_kinematics(jm: JointMass, x: float, theta: float):
    """(r (3,), J (3, 2) = dr/d(x, theta), w_c = R c (3,), I (3, 3) = R I_0 R^T) of a JointMass."""
    a = np.asarray(jm.axis, dtype=float)
    turn = _turn(a, theta)
    wc = turn @ np.asarray(jm.offset, dtype=float)
    r = np.asarray(jm.anchor, dtype=float) + x * a + wc
    return r, np.column_stack([a, np.cross(a, wc)]), wc, turn @ np.asarray(jm.inertia, dtype=float) @ turn.T


def fixed_path(r) -> Path:
    """The path of a mass fixed at body point r (3,) [m]."""
    r = np.array(r, dtype=float)
    zero = np.zeros(3)
    return lambda t: (r, zero, zero)


class MassesState(NamedTuple):
    """Physical state with n internal masses (all of them, free and prescribed, in the system's
    order): position b (3,) [m], quaternion q (4,), angular_velocity Omega (3,) [rad/s], velocity v
    (3,) [m/s] (body axes), mass_positions r (n, 3) [m], mass_velocities r-dot (n, 3) [m/s]
    (relative to the hull, body axes), engine_volume dV [m^3]."""

    position: np.ndarray
    quaternion: np.ndarray
    angular_velocity: np.ndarray
    velocity: np.ndarray
    mass_positions: np.ndarray
    mass_velocities: np.ndarray
    engine_volume: float = 0.0
    # the JointMasses' (x, theta) (n_joint, 2) [m, rad] and their rates [m/s, rad/s], in the
    # system's order of them (None: no JointMass)
    joint_positions: np.ndarray | None = None
    joint_velocities: np.ndarray | None = None


Control = Callable[[float, MassesState], np.ndarray]   # -> u (n_free, 3) [N], body axes
Pump = Callable[[float, MassesState], float]            # -> commanded dV-dot [m^3/s]
Drive = Callable[[float, MassesState], np.ndarray]      # -> (n_joint, 2) [N, N m] on the JointMasses


@dataclass(frozen=True)
class MassSystem:
    """A hull with internal masses. ``params``: the vehicle's DynamicsArrays (unbatched), whose
    ``moving_mass`` must be the total internal mass sum_i m_i (so that its net buoyancy and M_1
    describe this vehicle); ``masses``: FreeMass / PrescribedMass in order.

    Raises ValueError on a mass <= 0, a negative inertia, duplicate names or a total mass that
    differs from params.moving_mass.
    """

    params: DynamicsArrays
    masses: tuple

    def __post_init__(self):
        object.__setattr__(self, "masses", tuple(self.masses))
        names = [m.name for m in self.masses]
        if len(set(names)) != len(names):
            raise ValueError(f"internal masses need distinct names, got {names}")
        for m in self.masses:
            if not (np.isfinite(m.mass) and m.mass > 0):
                raise ValueError(f"mass {m.name!r}: mass must be > 0 kg, got {m.mass!r}")
            if isinstance(m, PrescribedMass) and not (np.isfinite(m.inertia) and m.inertia >= 0):
                raise ValueError(f"mass {m.name!r}: inertia must be >= 0 kg m^2, got {m.inertia!r}")
            if isinstance(m, JointMass):
                a, inertia = np.asarray(m.axis, float), np.asarray(m.inertia, float)
                if a.shape != (3,) or abs(np.linalg.norm(a) - 1.0) > 1e-12:
                    raise ValueError(f"mass {m.name!r}: axis must be a unit vector (3,), got {m.axis!r}")
                if (inertia.shape != (3, 3) or not np.allclose(inertia, inertia.T, rtol=0, atol=1e-15)
                        or np.linalg.eigvalsh(inertia).min() < 0):
                    raise ValueError(f"mass {m.name!r}: inertia must be a symmetric positive "
                                     f"semi-definite (3, 3) [kg m^2], got {m.inertia!r}")
        total = float(sum(m.mass for m in self.masses))
        mbar = float(self.params.moving_mass)
        if abs(total - mbar) > 1e-12 * max(mbar, 1.0):
            raise ValueError(f"the internal masses sum to {total!r} kg but params.moving_mass is "
                             f"{mbar!r} kg (the vehicle's net buoyancy and M_1 count them)")

    @property
    def free(self) -> tuple:
        return tuple(i for i, m in enumerate(self.masses) if isinstance(m, FreeMass))

    @property
    def prescribed(self) -> tuple:
        return tuple(i for i, m in enumerate(self.masses) if isinstance(m, PrescribedMass))

    @property
    def joint(self) -> tuple:
        return tuple(i for i, m in enumerate(self.masses) if isinstance(m, JointMass))


def state_size(system: MassSystem) -> int:
    """Length of y: 14 + 6 n_free + 4 n_joint."""
    return 14 + 6 * len(system.free) + 4 * len(system.joint)


# ----- the layout of y -------------------------------------------------------------------------
def _parts(y: np.ndarray, k: int):
    """(b, q, Pi, P, r (k, 3), P_m (k, 3), dV) of y."""
    pairs = y[13:13 + 6 * k].reshape(k, 2, 3)
    return y[0:3], y[3:7], y[7:10], y[10:13], pairs[:, 0], pairs[:, 1], y[-1]


def _joint_parts(y: np.ndarray, k: int, n: int):
    """((x, theta) (n, 2), (p_x, p_theta) (n, 2)) of the n JointMasses in y (after k free)."""
    block = y[13 + 6 * k:13 + 6 * k + 4 * n].reshape(n, 2, 2)
    return block[:, 0], block[:, 1]


def _pack(b, q, pi, pp, r, pm, dv, jq=None, jp=None) -> np.ndarray:
    pairs = np.stack([r, pm], axis=1).reshape(-1)
    joints = [] if jq is None else np.stack([jq, jp], axis=1).reshape(-1)
    return np.concatenate([b, q, pi, pp, pairs, joints, [dv]])


def _paths(system: MassSystem, t: float):
    """Prescribed masses' (index, m, r, r-dot, r-ddot, s, omega, omega-dot)."""
    out = []
    for i in system.prescribed:
        m = system.masses[i]
        r, rd, rdd = (np.asarray(x, dtype=float) for x in m.path(t))
        om, omd = (np.zeros(3), np.zeros(3)) if m.spin is None else (np.asarray(x, dtype=float) for x in m.spin(t))
        out.append((i, m.mass, r, rd, rdd, m.inertia, om, omd))
    return out


def _hull_block(p: DynamicsArrays) -> np.ndarray:
    """M_hull (6, 6): the hull and fluid block of M_1 (the internal masses apart)."""
    return p.M1[:6, :6]


def _point_block(m: float, r: np.ndarray, s: float = 0.0) -> np.ndarray:
    """The 6x6 inertia, about the body origin in (Omega, v) order, of a mass m at r rigidly
    carried by the hull, plus an isotropic rotational inertia s."""
    rh = hat(r)
    out = np.zeros((6, 6))
    out[:3, :3] = s * np.eye(3) - m * rh @ rh
    out[:3, 3:] = m * rh
    out[3:, :3] = -m * rh
    out[3:, 3:] = m * np.eye(3)
    return out


def _joint_block(system: MassSystem, jq) -> np.ndarray:
    """The JointMasses' inertia (6 + 2 n, 6 + 2 n) in (Omega, v, (x, theta)-dot ...): each body's
    m B^T B + C^T I C with its velocity B eta = v - r^ Omega + J q-dot and its angular velocity
    C eta = Omega + a theta-dot (the kinetic energy eta . M eta / 2)."""
    n = len(system.joint)
    out = np.zeros((6 + 2 * n, 6 + 2 * n))
    for j, i in enumerate(system.joint):
        jm = system.masses[i]
        r, J, _, inertia = _joint_kinematics(jm, *jq[j])
        B = np.zeros((3, 6 + 2 * n))
        B[:, :3], B[:, 3:6], B[:, 6 + 2 * j:8 + 2 * j] = -hat(r), np.eye(3), J
        C = np.zeros((3, 6 + 2 * n))
        C[:, :3], C[:, 7 + 2 * j] = np.eye(3), np.asarray(jm.axis, dtype=float)
        out += jm.mass * B.T @ B + C.T @ inertia @ C
    return out


def _solve_velocities(system: MassSystem, pi, pp, r, pm, paths, jq=None, jp=None):
    """(Omega, v, A, q-dot (n_joint, 2)) from the momenta: A (Omega, v) = rhs (see the module
    docstring); with JointMasses the solve is (6 + 2 n_joint) square, their momenta p appended."""
    a = _hull_block(system.params).copy()
    b_pi = pi - np.sum(cross(r, pm), axis=0)
    b_p = pp - np.sum(pm, axis=0)
    for _, m, ri, rdi, _, s, om, _ in paths:
        a += _point_block(m, ri, s)
        b_pi = b_pi - m * cross(ri, rdi) - s * om
        b_p = b_p - m * rdi
    if not system.joint:
        eta = np.linalg.solve(a, np.concatenate([b_pi, b_p]))
        return eta[:3], eta[3:], a, np.zeros((0, 2))
    big = _joint_block(system, jq)
    big[:6, :6] += a
    eta = np.linalg.solve(big, np.concatenate([b_pi, b_p, np.asarray(jp, dtype=float).reshape(-1)]))
    return eta[:3], eta[3:6], a, eta[6:].reshape(-1, 2)


def _free_masses(system: MassSystem) -> np.ndarray:
    return np.array([system.masses[i].mass for i in system.free]).reshape(-1, 1)


def to_state(system: MassSystem, t: float, y: np.ndarray) -> MassesState:
    """The physical state at time t of y (every mass, in the system's order)."""
    k = len(system.free)
    y = np.asarray(y, dtype=float)
    b, q, pi, pp, r, pm, dv = _parts(y, k)
    jq, jp = _joint_parts(y, k, len(system.joint))
    paths = _paths(system, t)
    omega, v, _, jqd = _solve_velocities(system, pi, pp, r, pm, paths, jq, jp)
    n = len(system.masses)
    rs, rds = np.zeros((n, 3)), np.zeros((n, 3))
    if k:
        rs[list(system.free)] = r
        rds[list(system.free)] = pm / _free_masses(system) - v - cross(omega, r)
    for i, _, ri, rdi, *_ in paths:
        rs[i], rds[i] = ri, rdi
    for j, i in enumerate(system.joint):
        ri, J, _, _ = _joint_kinematics(system.masses[i], *jq[j])
        rs[i], rds[i] = ri, J @ jqd[j]
    joints = (None, None) if not system.joint else (jq.copy(), jqd)
    return MassesState(b.copy(), normalize(q), omega, v, rs, rds, float(dv), *joints)


def _joint_momenta(jm: JointMass, omega, v, x, theta, xd, thd):
    """(m w (3,), r x m w + I omega_b (3,), p (2,)): a JointMass's linear and angular momentum
    about the body origin and its joints' conjugate momenta p = J^T m w + (0, a . I omega_b),
    with w = v + Omega x r + J q-dot, omega_b = Omega + a theta-dot."""
    r, J, _, inertia = _joint_kinematics(jm, x, theta)
    a = np.asarray(jm.axis, dtype=float)
    mw = jm.mass * (v + np.cross(omega, r) + J @ np.array([xd, thd]))
    h = inertia @ (omega + a * thd)
    return mw, np.cross(r, mw) + h, J.T @ mw + np.array([0.0, a @ h])


def to_y(system: MassSystem, t: float, s: MassesState) -> np.ndarray:
    """y from a physical state at time t. The prescribed masses' rows of s are ignored (their
    paths at t are used)."""
    free = list(system.free)
    omega, v = np.asarray(s.angular_velocity, float), np.asarray(s.velocity, float)
    nu = _hull_block(system.params) @ np.concatenate([omega, v])
    pi, pp = nu[:3].copy(), nu[3:].copy()
    r = np.asarray(s.mass_positions, float).reshape(-1, 3)[free]
    rd = np.asarray(s.mass_velocities, float).reshape(-1, 3)[free]
    pm = _free_masses(system) * (v + cross(omega, r) + rd)
    bodies = [(m, ri, rdi, 0.0, np.zeros(3)) for m, ri, rdi in zip(_free_masses(system)[:, 0], r, rd)]
    bodies += [(m, ri, rdi, si, om) for _, m, ri, rdi, _, si, om, _ in _paths(system, t)]
    for m, ri, rdi, si, om in bodies:
        pm_i = m * (v + cross(omega, ri) + rdi)
        pi += cross(ri, pm_i) + si * (omega + om)
        pp += pm_i
    jq = jp = None
    if system.joint:
        if s.joint_positions is None or s.joint_velocities is None:
            raise ValueError(f"the system has JointMasses {[system.masses[i].name for i in system.joint]}: "
                             f"the state needs their joint_positions and joint_velocities (n_joint, 2)")
        jq = np.asarray(s.joint_positions, float).reshape(-1, 2)
        jqd = np.asarray(s.joint_velocities, float).reshape(-1, 2)
        jp = np.zeros_like(jq)
        for j, i in enumerate(system.joint):
            mw, h, jp[j] = _joint_momenta(system.masses[i], omega, v, *jq[j], *jqd[j])
            pi, pp = pi + h, pp + mw
    return _pack(np.asarray(s.position, float), normalize(np.asarray(s.quaternion, float)), pi, pp,
                 r, pm, float(s.engine_volume), jq, jp)


def _moment(system: MassSystem, t, r_free, paths, r_joint=()) -> np.ndarray:
    """g sum_i m_i r_i (3,): the internal masses' weight moment about the body origin."""
    g = float(system.params.gravity)
    out = g * np.sum(_free_masses(system) * r_free, axis=0)
    for _, m, ri, *_ in paths:
        out = out + g * m * ri
    for i, ri in zip(system.joint, r_joint):
        out = out + g * system.masses[i].mass * ri
    return out


def zero_control(t, s: MassesState) -> np.ndarray:
    return np.zeros((0, 3))


def _joint_rates(system: MassSystem, omega, v, gam, jq, jqd, tau) -> tuple:
    """(r (n, 3), p-dot (n, 2)) of the JointMasses: Lagrange's equations in their joints,
    p-dot = dT/dq (at fixed Omega, v, q-dot) + m g J^T Gamma + tau, with
    dT/dx = m w . (Omega x a) and dT/dtheta = m w . (Omega x (a x w_c) + theta-dot a x (a x w_c))
    + a . ((I omega_b) x omega_b) (dR/dtheta = a^ R), w and omega_b as in _joint_momenta."""
    g = float(system.params.gravity)
    rs, pdot = np.zeros((len(system.joint), 3)), np.zeros((len(system.joint), 2))
    for j, i in enumerate(system.joint):
        jm = system.masses[i]
        (x, th), (xd, thd) = jq[j], jqd[j]
        r, J, wc, inertia = _joint_kinematics(jm, x, th)
        a = np.asarray(jm.axis, dtype=float)
        w = v + np.cross(omega, r) + J @ jqd[j]
        wb = omega + a * thd
        axc = np.cross(a, wc)
        d_x = jm.mass * w @ np.cross(omega, a)
        d_th = (jm.mass * w @ (np.cross(omega, axc) + thd * np.cross(a, axc))
                + a @ np.cross(inertia @ wb, wb))
        rs[j] = r
        pdot[j] = np.array([d_x, d_th]) + jm.mass * g * (J.T @ gam) + tau[j]
    return rs, pdot


def rhs(t: float, y: np.ndarray, system: MassSystem, control: Control | None = None,
        pump: Pump | None = None, drive: Drive | None = None) -> np.ndarray:
    """dy/dt (state_size,) of the equations in the module docstring. control(t, MassesState) ->
    u (n_free, 3) [N] on the free masses (None: u = 0); pump(t, MassesState) -> the commanded
    dV-dot [m^3/s], limited by :func:`movingmass.reference.equations.pump_rate` (None: dV-dot = 0,
    the engine holds its volume; a vehicle without an engine has max_rate 0, so dV-dot = 0);
    drive(t, MassesState) -> (n_joint, 2) [N, N m], the force along each JointMass's slide and
    the torque about its hinge (None: 0)."""
    p = system.params
    k = len(system.free)
    y = np.asarray(y, dtype=float)
    b, q, pi, pp, r, pm, dv = _parts(y, k)
    nj = len(system.joint)
    jq, jp = _joint_parts(y, k, nj)
    paths = _paths(system, t)
    omega, v, _, jqd = _solve_velocities(system, pi, pp, r, pm, paths, jq, jp)
    need = (control is not None and k) or pump is not None or (drive is not None and nj)
    state = to_state(system, t, y) if need else None
    if control is None or k == 0:
        u = np.zeros((k, 3))
    else:
        u = np.asarray(control(t, state), dtype=float).reshape(k, 3)
    tau = (np.zeros((nj, 2)) if drive is None or nj == 0
           else np.asarray(drive(t, state), dtype=float).reshape(nj, 2))
    dvdot = 0.0 if pump is None else float(pump_rate(pump(t, state), dv, p))
    gam = gravity_direction(q)
    g = float(p.gravity)
    r_joint, jpdot = _joint_rates(system, omega, v, gam, jq, jqd, tau)
    extra, net, t_ext, f_ext = _extra_terms(omega, v, p, dv)
    moment = p.gravity_moment + _moment(system, t, r, paths, r_joint)
    if extra is not None:
        moment = moment + extra
    dpi = cross(pi, omega) + cross(pp, v) + cross(moment, gam)
    dp = cross(pp, omega)
    dpi, dp = _add_external(dpi, dp, gam, net, t_ext, f_ext)
    rdot = pm / _free_masses(system) - v - cross(omega, r) if k else np.zeros((0, 3))
    dpm = cross(pm, omega) + _free_masses(system) * g * gam + u if k else np.zeros((0, 3))
    return _pack(matvec(quat_to_mat(q), v), quat_rate(q, omega), dpi, dp, rdot, dpm, dvdot,
                 jqd if nj else None, jpdot if nj else None)


# ----- energy, Casimirs and the work of the prescribed motion ----------------------------------
def _energy(system: MassSystem, s: MassesState, t) -> float:
    p = system.params
    omega, v = np.asarray(s.angular_velocity, float), np.asarray(s.velocity, float)
    eta = np.concatenate([omega, v])
    kinetic = 0.5 * eta @ _hull_block(p) @ eta
    joint = {i: j for j, i in enumerate(system.joint)}
    for i, (m, r, rd) in enumerate(zip(system.masses, s.mass_positions, s.mass_velocities)):
        vm = v + np.cross(omega, r) + rd
        kinetic += 0.5 * m.mass * vm @ vm
        if isinstance(m, PrescribedMass) and m.inertia:
            om = np.zeros(3) if (m.spin is None or t is None) else np.asarray(m.spin(t)[0], float)
            w = omega + om
            kinetic += 0.5 * m.inertia * w @ w
        if isinstance(m, JointMass):
            (x, th), thd = s.joint_positions[joint[i]], s.joint_velocities[joint[i]][1]
            inertia = _joint_kinematics(m, x, th)[3]
            w = omega + np.asarray(m.axis, float) * thd
            kinetic += 0.5 * w @ inertia @ w
    gam = gravity_direction(np.asarray(s.quaternion, float))
    g = float(p.gravity)
    rho_dv = float(p.fluid_density) * float(s.engine_volume)
    mom = (float(p.hull_mass) * p.hull_cg - float(p.displaced_mass) * p.hull_centre
           - rho_dv * p.engine_position
           + sum(m.mass * np.asarray(r, float) for m, r in zip(system.masses, s.mass_positions)))
    potential = g * (float(p.net_buoyancy) - rho_dv) * s.position[2] - g * gam @ mom
    return float(kinetic + potential)


def energy(system: MassSystem, t: float, y: np.ndarray) -> float:
    """Total mechanical energy [J] at time t of y: the kinetic energy of hull, fluid, masses and
    spins (velocities relative to the water) plus the potential of gravity and buoyancy (that of
    :func:`movingmass.reference.equations.total_energy`, with sum_i m_i r_i for mbar r)."""
    return _energy(system, to_state(system, t, y), t)


def casimirs(y: np.ndarray) -> np.ndarray:
    """(|P|^2 / 2, Gamma . P, |Gamma|^2 / 2) (3,) of y: conserved, whatever drives the masses,
    when no external force acts on the system (neutral, no damping or lift/drag)."""
    y = np.asarray(y, dtype=float)
    pp, gam = y[10:13], gravity_direction(y[3:7])
    return np.array([0.5 * pp @ pp, gam @ pp, 0.5 * gam @ gam])


def prescribed_loads(system: MassSystem, t: float, y: np.ndarray, control: Control | None = None):
    """The force u_i (3,) [N] and torque tau_i (3,) [N m] that the hull exerts on each prescribed
    mass to keep it on its path: a list of (index, u_i, tau_i), body axes.

    From Newton's law for the mass in the rotating frame, u_i = P_i-dot - P_i x Omega - m_i g Gamma
    with P_i = m_i (v + Omega x r_i + r_i-dot), and for its spin tau_i = s_i (Omega-dot + omega_i-dot)
    + Omega x s_i omega_i. (Omega-dot, v-dot) come from differentiating A (Omega, v) = rhs:
    A eta-dot = rhs-dot - A-dot eta.
    """
    if system.joint:
        raise ValueError("prescribed_loads: not with JointMasses (their joints' accelerations "
                         "couple into A)")
    k = len(system.free)
    y = np.asarray(y, dtype=float)
    b, q, pi, pp, r, pm, dv = _parts(y, k)
    paths = _paths(system, t)
    omega, v, a, _ = _solve_velocities(system, pi, pp, r, pm, paths)
    ydot = rhs(t, y, system, control)
    _, _, dpi, dp, rdot, dpm, _ = _parts(ydot, k)
    db_pi = dpi - np.sum(cross(rdot, pm) + cross(r, dpm), axis=0)
    db_p = dp - np.sum(dpm, axis=0)
    adot_eta = np.zeros(6)
    for _, m, ri, rdi, rddi, s, om, omd in paths:
        db_pi = db_pi - m * np.cross(ri, rddi) - s * omd
        db_p = db_p - m * rddi
        w = v + np.cross(omega, ri)
        adot_eta[:3] += m * (np.cross(rdi, w) + np.cross(ri, np.cross(omega, rdi)))
        adot_eta[3:] += m * np.cross(omega, rdi)
    eta_dot = np.linalg.solve(a, np.concatenate([db_pi, db_p]) - adot_eta)
    omd_hull, vd = eta_dot[:3], eta_dot[3:]
    gam = gravity_direction(q)
    g = float(system.params.gravity)
    out = []
    for i, m, ri, rdi, rddi, s, om, omd in paths:
        pm_i = m * (v + np.cross(omega, ri) + rdi)
        dpm_i = m * (vd + np.cross(omd_hull, ri) + np.cross(omega, rdi) + rddi)
        u = dpm_i - np.cross(pm_i, omega) - m * g * gam
        tau = s * (omd_hull + omd) + np.cross(omega, s * om)
        out.append((i, u, tau))
    return out


def actuator_power(system: MassSystem, t: float, y: np.ndarray, control: Control | None = None,
                   drive: Drive | None = None) -> float:
    """Power [W] the internal actuators put in: sum_free u_j . r_j-dot + sum_pres (u_i . r_i-dot +
    tau_i . omega_i) + sum_joint tau_j . q_j-dot. Without external forces dE/dt equals it (see
    tests/test_reference_masses.py)."""
    s = to_state(system, t, y)
    power = 0.0
    if drive is not None and system.joint:
        power += float(np.sum(np.asarray(drive(t, s), dtype=float).reshape(-1, 2) * s.joint_velocities))
    if control is not None and system.free:
        u = np.asarray(control(t, s), dtype=float).reshape(-1, 3)
        power += float(np.sum(u * s.mass_velocities[list(system.free)]))
    for i, u, tau in (prescribed_loads(system, t, y, control) if system.prescribed else ()):
        m = system.masses[i]
        om = np.zeros(3) if m.spin is None else np.asarray(m.spin(t)[0], float)
        power += float(u @ s.mass_velocities[i] + tau @ om)
    return power


def integrate(system: MassSystem, y0, t, control: Control | None = None, pump: Pump | None = None,
              rtol: float = REFERENCE_RTOL, atol: float = REFERENCE_ATOL,
              drive: Drive | None = None) -> np.ndarray:
    """y at the sample times t (T,), shape (T, state_size), by DOP853 (the reference integrator's
    method and tolerances, :mod:`movingmass.reference.integrate`); control, pump and drive as in
    :func:`rhs`. SimulationDiverged on failure."""
    t = np.asarray(t, dtype=float)
    y0 = np.asarray(y0, dtype=float)
    if y0.shape != (state_size(system),):
        raise ValueError(f"y0 must have shape ({state_size(system)},), got {y0.shape}")
    sol = solve_ivp(lambda s, y: rhs(s, y, system, control, pump, drive), (t[0], t[-1]), y0, method="DOP853",
                    t_eval=t, rtol=rtol, atol=atol)
    if not sol.success or not np.all(np.isfinite(sol.y)):
        raise SimulationDiverged(f"the multi-mass reference integration failed: {sol.message}")
    out = sol.y.T.copy()
    out[:, 3:7] = normalize(out[:, 3:7])
    return out


def trajectory(system: MassSystem, initial: MassesState, t, control: Control | None = None,
               pump: Pump | None = None, current=None, drive: Drive | None = None) -> list:
    """The ground-frame MassesState at each sample time t (T,) [s], from ``initial`` (ground
    frame) at t[0], by :func:`integrate`.

    current: c (3,) [m/s], a uniform world-frame current (None or zeros: still water). With one,
    the run is integrated in the frame of the water (module docstring;
    :func:`movingmass.reference.water.to_water_frame`, whose shift reads only the state's
    position, quaternion and velocity) and mapped back; control, pump and drive are written for the
    ground frame and see ground-frame states (:func:`movingmass.reference.water.ground_frame_callable`).
    Raises ValueError on a current that is not a finite (3,) vector; SimulationDiverged as
    :func:`integrate`.
    """
    from movingmass.reference.water import from_water_frame, ground_frame_callable, to_water_frame

    t = np.asarray(t, dtype=float)
    c = np.zeros(3) if current is None else np.asarray(current, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"current must be a finite world-frame vector of shape (3,), got {current!r}")
    if not np.any(c):   # still water: the ground frame is the water's
        y = integrate(system, to_y(system, float(t[0]), initial), t, control, pump, drive=drive)
        return [to_state(system, float(ti), yi) for ti, yi in zip(t, y)]
    wrap = lambda f: None if f is None else ground_frame_callable(f, c)   # noqa: E731
    y0 = to_y(system, float(t[0]), to_water_frame(initial, float(t[0]), c))
    y = integrate(system, y0, t, wrap(control), wrap(pump), drive=wrap(drive))
    return [from_water_frame(to_state(system, float(ti), yi), float(ti), c) for ti, yi in zip(t, y)]
