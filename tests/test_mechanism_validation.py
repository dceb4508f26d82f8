"""MuJoCo against the multi-mass reference equations (movingmass.reference.masses), like with like.

* Two point masses (tests/fixtures/two_mass.xml): 6 kg and 4 kg on three slides each, force-driven
  by the same state-feedback law in both models (springs about two different points), the hull
  released tumbling and moving.
* A rotating eccentric battery (tests/fixtures/eccentric_battery.xml): 8 kg, 5 cm off the long
  axis, an isotropic rigid inertia of 2e-3 kg m^2 in both models (the reference's spinning
  inertia s_i), plus a 2 kg fixed ballast (a constant path in the reference). The reference moves
  it along the prescribed path x(t), theta(t); MuJoCo drives its two position servos along the
  same path as a computed-torque servo (below).

The servo: at every integrator stage (mjcb_control, after the velocity stage, where d.M already
holds the plugin's added inertia and d.qfrc_passive its forces) the joint accelerations
a = q_ref-ddot + K_d (q_ref-dot - q-dot) + K_p (q_ref - q) are imposed by solving M qacc = f + tau
for the hull's qacc and the servos' tau, and each position servo's ctrl is set so that its force
kp (ctrl - q) - kv q-dot is tau. With q = q_ref at the start the servo tracks the path to the
integrator's error: measured 2.2e-13 (m and rad, at the samples) over 20 s; the test's bound,
1e-10, keeps the servo's error 100 times below the comparison's 1e-8 m (the margin).

Bounds: the issue's 1e-8 m (and 1e-8 rad) on the hull's position and orientation and on the
masses' positions. RK4 at 1 ms against DOP853 gave ~1e-9 m over 20 s on the one-mass vehicle
(docs/validation.md); measured here over 20 s (slow tier, `pytest -m slow -s
tests/test_mechanism_validation.py`): two masses 4.2e-12 m, 2.7e-11 rad, masses 2.9e-9 m (their
10 rad/s oscillation, RK4's (omega dt)^4); the battery 1.2e-11 m, 1.1e-10 rad, battery 4.5e-13 m.
"""

import mujoco
import numpy as np
import pytest

from movingmass._linalg import quat_angle
from movingmass.mujoco.mechanism import read_mechanism
from movingmass.mujoco.model import plugin_available, read_template
from movingmass.mujoco.slots import GlobalCallback
from movingmass.params import VehicleParams
from movingmass.reference import masses as mm
from movingmass.state import gravity_direction

from test_mechanism import FIXTURES

pytestmark = pytest.mark.skipif(not plugin_available(), reason="needs the native hydrodynamics plugin")

_STAGE_FNS = {}


def _dispatch(previous, m, d):
    fn = _STAGE_FNS.get(id(d))
    if fn is not None:
        fn(m, d)
    elif previous is not None:
        previous(m, d)


_SLOT = GlobalCallback("control", _dispatch)


def _run(m, d, stage_fn, t, sample):
    """Step d to each time of t (whole ms), calling stage_fn(m, d) at every RK4 stage; returns
    [sample(d) at each t]."""
    out = []
    _STAGE_FNS[id(d)] = stage_fn
    _SLOT.install()
    try:
        mujoco.mj_forward(m, d)
        out.append(sample(d))
        for k in range(1, t.size):
            n = int(round((t[k] - t[k - 1]) / m.opt.timestep))
            for _ in range(n):
                mujoco.mj_step(m, d)
            out.append(sample(d))
    finally:
        _SLOT.uninstall()
        _STAGE_FNS.pop(id(d))
    assert not d.warning.number.any()
    return out


def _load(name):
    m = read_template(FIXTURES / f"{name}.xml").compile()
    return m, read_mechanism(m)


def _hull_params(m, mech, lumped=0.0):
    """The reference's vehicle from the model: the hull's inertia (r_g = 0 here) plus the inertia
    of the bodies that only translate (lumped, per axis), moving_mass = the internal total."""
    J = np.diag(m.body_inertia[mech.hull] + lumped)
    params = VehicleParams(moving_mass=mech.total_mass, hull_inertia=J)
    assert params.hull_mass == pytest.approx(m.body_mass[mech.hull], rel=1e-15)
    return params


def _initial():
    q = np.array([0.9, 0.2, -0.3, 0.1])
    return (np.array([0.0, 0.0, -1.0]), q / np.linalg.norm(q), np.array([0.05, -0.08, 0.1]),
            np.array([0.05, 0.02, 0.4]))


def _set_hull(m, mech, d, b, q, omega, v):
    from movingmass._linalg import quat_to_mat
    d.qpos[mech.qpos_free] = np.concatenate([b, q])
    d.qvel[mech.dof_free] = np.concatenate([quat_to_mat(q) @ v, omega])


def _hull_of(mech):
    return lambda d: (d.qpos[mech.qpos_free[:3]].copy(), d.qpos[mech.qpos_free[3:]].copy())


# ----- two point masses -------------------------------------------------------------------------
CENTRES = np.array([[0.02, 0.0, 0.15], [-0.01, 0.02, -0.2]])
K_SPRING = np.array([600.0, 400.0])   # N/m: 10 rad/s on 6 kg and on 4 kg
DAMPING = 20.0                         # N s/m: damping ratios 0.16 and 0.25


def _two_mass_run(t_end):
    m, mech = _load("two_mass")
    params = _hull_params(m, mech, lumped=sum(b.inertia for b in mech.bodies))
    system = mm.MassSystem(params.arrays(), [mm.FreeMass(b.name, b.mass) for b in mech.bodies])
    b, q, omega, v = _initial()
    r0 = np.array([[0.0, 0.03, 0.05], [0.02, 0.0, -0.1]])
    rd0 = np.array([[0.0, 0.0, 0.05], [0.01, 0.0, 0.0]])
    t = np.linspace(0.0, t_end, int(round(t_end / 0.5)) + 1)

    masses = np.array([[body.mass] for body in mech.bodies])

    def law(quat, r, rd):
        """Damped springs about CENTRES plus each mass's weight held (-m g Gamma): the masses
        oscillate about the centres, well inside their slides' ranges."""
        return (-K_SPRING[:, None] * (r - CENTRES) - DAMPING * rd
                - masses * params.gravity * gravity_direction(quat))

    y = mm.integrate(system, mm.to_y(system, 0.0, mm.MassesState(b, q, omega, v, r0, rd0)), t,
                     lambda s, st: law(st.quaternion, st.mass_positions, st.mass_velocities))
    ref = [mm.to_state(system, ti, yi) for ti, yi in zip(t, y)]
    ranges = np.array([[j.range for j in body.joints] for body in mech.bodies])
    r_all = np.array([s.mass_positions for s in ref])
    assert np.all(r_all > ranges[..., 0] + 0.01) and np.all(r_all < ranges[..., 1] - 0.01)

    d = mujoco.MjData(m)
    _set_hull(m, mech, d, b, q, omega, v)
    for body, r, rd in zip(mech.bodies, r0, rd0):
        d.qpos[body.qpos], d.qvel[body.dofs] = r, rd       # three slides along the hull's axes
    acts = np.array([[a.id for a in body.actuators] for body in mech.bodies])

    def stage(m_, d_):
        d_.ctrl[acts] = law(d_.qpos[mech.qpos_free[3:]], mech.positions(d_), mech.velocities(m_, d_))

    hull = _hull_of(mech)
    got = _run(m, d, stage, t, lambda d_: (*hull(d_), mech.positions(d_)))
    return ref, got


def _compare(ref, got):
    pos = max(np.abs(r.position - g[0]).max() for r, g in zip(ref, got))
    ang = max(float(quat_angle(r.quaternion, g[1])) for r, g in zip(ref, got))
    mass = max(np.abs(r.mass_positions - g[2]).max() for r, g in zip(ref, got))
    return pos, ang, mass


def test_two_point_masses_match_the_reference_for_half_a_second():
    ref, got = _two_mass_run(0.5)
    pos, ang, mass = _compare(ref, got)
    assert max(pos, mass) < 1e-8 and ang < 1e-8, (pos, ang, mass)
    # the masses moved (the comparison is not vacuous)
    assert np.abs(ref[-1].mass_positions - ref[0].mass_positions).max() > 1e-2


@pytest.mark.slow  # ~1-3 min: 20 s of the reference in Python and of MuJoCo with a Python law
@pytest.mark.timeout(900)
def test_two_point_masses_match_the_reference_for_20s():
    pos, ang, mass = _compare(*_two_mass_run(20.0))
    print(f"two masses, 20 s: hull {pos:.3e} m, {ang:.3e} rad, masses {mass:.3e} m")
    assert max(pos, mass) < 1e-8 and ang < 1e-8, (pos, ang, mass)


# ----- the rotating eccentric battery -----------------------------------------------------------
ECC = 0.05                     # the battery's offset from the long axis [m] (its <inertial pos>)
X_AMP, X_RATE = 0.1, 0.3       # slide x(t) = X_AMP sin(X_RATE t) [m]
TH_AMP, TH_RATE = 0.8, 0.5     # roll theta(t) = TH_AMP sin(TH_RATE t) [rad]
SERVO_KP, SERVO_KD = 100.0, 20.0   # the computed-torque servo's correction (10 rad/s, critical)


def _joint_path(t):
    """(q, q-dot, q-ddot) (2,) of the battery's (slide, hinge) at t."""
    sx, cx = np.sin(X_RATE * t), np.cos(X_RATE * t)
    st, ct = np.sin(TH_RATE * t), np.cos(TH_RATE * t)
    return (np.array([X_AMP * sx, TH_AMP * st]),
            np.array([X_AMP * X_RATE * cx, TH_AMP * TH_RATE * ct]),
            np.array([-X_AMP * X_RATE ** 2 * sx, -TH_AMP * TH_RATE ** 2 * st]))


def _battery_path(t):
    """The reference's r(t), r-dot, r-ddot: r = (d cos theta, d sin theta, x) in hull axes."""
    (x, th), (xd, thd), (xdd, thdd) = _joint_path(t)
    c, s = np.cos(th), np.sin(th)
    return (np.array([ECC * c, ECC * s, x]),
            np.array([-ECC * s * thd, ECC * c * thd, xd]),
            np.array([-ECC * c * thd ** 2 - ECC * s * thdd, -ECC * s * thd ** 2 + ECC * c * thdd, xdd]))


def _battery_spin(t):
    _, (_, thd), (_, thdd) = _joint_path(t)
    return np.array([0.0, 0.0, thd]), np.array([0.0, 0.0, thdd])


def _battery_run(t_end):
    m, mech = _load("eccentric_battery")
    ballast, battery = mech["ballast"], mech["battery"]
    assert battery.kind == "slide_hinge" and np.allclose(battery.inertia, battery.inertia[0])
    np.testing.assert_array_equal(battery.ipos, [ECC, 0.0, 0.0])
    params = _hull_params(m, mech)
    system = mm.MassSystem(params.arrays(), [
        mm.PrescribedMass("ballast", ballast.mass, mm.fixed_path(m.body_pos[ballast.id] + ballast.ipos),
                          inertia=float(ballast.inertia[0])),
        mm.PrescribedMass("battery", battery.mass, _battery_path, inertia=float(battery.inertia[0]),
                          spin=_battery_spin)])
    b, q, omega, v = _initial()
    t = np.linspace(0.0, t_end, int(round(t_end / 0.5)) + 1)
    y = mm.integrate(system, mm.to_y(system, 0.0, mm.MassesState(b, q, omega, v, np.zeros((2, 3)),
                                                                 np.zeros((2, 3)))), t)
    ref = [mm.to_state(system, ti, yi) for ti, yi in zip(t, y)]

    d = mujoco.MjData(m)
    _set_hull(m, mech, d, b, q, omega, v)
    q0, qd0, _ = _joint_path(0.0)
    d.qpos[battery.qpos], d.qvel[battery.dofs] = q0, qd0
    S, F = battery.dofs, mech.dof_free
    servos = [next(a for a in battery.actuators if a.joint == j.name) for j in battery.joints]
    assert all(a.kind == "position" for a in servos)
    full = np.zeros((m.nv, m.nv))
    track = [0.0]

    def stage(m_, d_):
        q_ref, qd_ref, qdd_ref = _joint_path(d_.time)
        qs, qds = d_.qpos[battery.qpos], d_.qvel[S]
        a = qdd_ref + SERVO_KD * (qd_ref - qds) + SERVO_KP * (q_ref - qs)
        mujoco.mj_fullM(m_, d_, full)   # d.M: the plugin already added the added inertia
        f = d_.qfrc_passive - d_.qfrc_bias + d_.qfrc_applied
        qacc_f = np.linalg.solve(full[np.ix_(F, F)], f[F] - full[np.ix_(F, S)] @ a)
        tau = full[np.ix_(S, F)] @ qacc_f + full[np.ix_(S, S)] @ a - f[S]
        for k, act in enumerate(servos):
            d_.ctrl[act.id] = (tau[k] / act.gear + act.kp * qs[k] + act.kv * qds[k]) / act.kp

    def sample(d_):
        # the tracking error at the samples (an RK4 stage's q is not the solution at its time)
        track[0] = max(track[0], float(np.abs(_joint_path(d_.time)[0] - d_.qpos[battery.qpos]).max()))
        return (*hull(d_), mech.positions(d_))

    hull = _hull_of(mech)
    got = _run(m, d, stage, t, sample)
    return ref, got, track[0]


def test_rotating_eccentric_battery_matches_the_reference_for_half_a_second():
    ref, got, track = _battery_run(0.5)
    pos, ang, mass = _compare(ref, got)
    assert track < 1e-10, track
    assert max(pos, mass) < 1e-8 and ang < 1e-8, (pos, ang, mass)
    # the battery did move (the comparison is not vacuous)
    assert np.abs(ref[-1].mass_positions[1] - ref[0].mass_positions[1]).max() > 5e-3


@pytest.mark.slow  # ~1-3 min: 20 s of the reference in Python and of MuJoCo with a Python servo
@pytest.mark.timeout(900)
def test_rotating_eccentric_battery_matches_the_reference_for_20s():
    ref, got, track = _battery_run(20.0)
    pos, ang, mass = _compare(ref, got)
    print(f"eccentric battery, 20 s: hull {pos:.3e} m, {ang:.3e} rad, battery {mass:.3e} m, "
          f"servo tracking {track:.3e}")
    assert track < 1e-10, track
    assert max(pos, mass) < 1e-8 and ang < 1e-8, (pos, ang, mass)
