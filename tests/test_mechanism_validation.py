"""MuJoCo against the multi-mass reference equations (movingmass.reference.masses), like with like.

* Two point masses (tests/fixtures/two_mass.xml): 6 kg and 4 kg on three slides each, force-driven
  by the same state-feedback law in both models (springs about two different points), the hull
  released tumbling and moving.
* A rotating eccentric battery (tests/fixtures/eccentric_battery.xml): 8 kg, 5 cm off the long
  axis, an isotropic rigid inertia of 2e-3 kg m^2 in both models (the reference's spinning
  inertia s_i), plus a 2 kg fixed ballast (a constant path in the reference). The reference moves
  it along the prescribed path x(t), theta(t); MuJoCo drives its two position servos along the
  same path as a computed-torque servo (below).
* The Seawing (models/seawing, its battery's inertia made isotropic) in a uniform current and with
  its pump running, the battery slid and rolled by the same servo; and, MuJoCo alone on the
  shipped Seawing, the current as a change of frame (the run in a current c is the still-water run
  started with the same velocity relative to the water, shifted by c t), to round-off.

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
    t = np.linspace(0.0, t_end, int(round(t_end / 0.5)) + 1)
    return _servo_runs(m, mech, system, _joint_path, _initial(), t)


def _servo_runs(m, mech, system, joint_path, initial, t, current=None, pump=None):
    """(reference MassesStates, MuJoCo samples (b, q, masses' positions, dV), servo tracking
    error) of the vehicle m with its one slide-and-hinge body "battery" moved along
    joint_path(t) -> (q, q-dot, q-ddot) (2,) (the reference's PrescribedMass path is the same
    motion, written by hand), from ``initial`` = (b, q, Omega, v) (ground frame), in a uniform
    current (3,) [m/s] (MuJoCo's opt.wind) and with a pump rate(t) [m^3/s] on the actuator
    "pump" (None: none)."""
    b, q, omega, v = initial
    n = len(system.masses)
    ref = mm.trajectory(system, mm.MassesState(b, q, omega, v, np.zeros((n, 3)), np.zeros((n, 3))), t,
                        pump=None if pump is None else (lambda t_, s: pump(t_)), current=current)
    hull = _hull_of(mech)
    got, track = _servo_mujoco(m, mech, joint_path, initial, t, current, pump,
                               lambda d_, dv: (*hull(d_), mech.positions(d_), dv))
    return ref, got, track


def _servo_mujoco(m, mech, joint_path, initial, t, current, pump, sample):
    """MuJoCo's run of :func:`_servo_runs`: ([sample(d, dV) at each t], tracking error)."""
    battery = mech["battery"]
    b, q, omega, v = initial
    m.opt.wind = np.zeros(3) if current is None else current
    d = mujoco.MjData(m)
    _set_hull(m, mech, d, b, q, omega, v)
    q0, qd0, _ = joint_path(0.0)
    d.qpos[battery.qpos], d.qvel[battery.dofs] = q0, qd0
    engine = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "pump")
    assert pump is None or engine >= 0
    S, F = battery.dofs, mech.dof_free
    servos = [next(a for a in battery.actuators if a.joint == j.name) for j in battery.joints]
    assert all(a.kind in ("position", "motor") for a in servos)
    full = np.zeros((m.nv, m.nv))
    track = [0.0]

    def stage(m_, d_):
        q_ref, qd_ref, qdd_ref = joint_path(d_.time)
        qs, qds = d_.qpos[battery.qpos], d_.qvel[S]
        a = qdd_ref + SERVO_KD * (qd_ref - qds) + SERVO_KP * (q_ref - qs)
        mujoco.mj_fullM(m_, d_, full)   # d.M: the plugin already added the added inertia
        f = d_.qfrc_passive - d_.qfrc_bias + d_.qfrc_applied
        qacc_f = np.linalg.solve(full[np.ix_(F, F)], f[F] - full[np.ix_(F, S)] @ a)
        tau = full[np.ix_(S, F)] @ qacc_f + full[np.ix_(S, S)] @ a - f[S]
        for k, act in enumerate(servos):   # a motor's force is gear ctrl; a servo's kp (ctrl - q) - kv q-dot
            d_.ctrl[act.id] = (tau[k] / act.gear if act.kind == "motor" else
                               (tau[k] / act.gear + act.kp * qs[k] + act.kv * qds[k]) / act.kp)
        if pump is not None:
            d_.ctrl[engine] = pump(d_.time)

    def at_sample(d_):
        # the tracking error at the samples (an RK4 stage's q is not the solution at its time)
        track[0] = max(track[0], float(np.abs(joint_path(d_.time)[0] - d_.qpos[battery.qpos]).max()))
        dv = float(d_.act[m.actuator_actadr[engine]]) if engine >= 0 and m.actuator_dyntype[engine] else 0.0
        return sample(d_, dv)

    return _run(m, d, stage, t, at_sample), track[0]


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


# ----- the Seawing in a current and with its pump running -----------------------------------------
# models/seawing with its battery's inertia made isotropic, 0.02 kg m^2 (Zhang's about the roll
# axis, so the spin's angular momentum is the real battery's): the reference's spinning inertia
# s_i, like with like. Everything else is the shipped MJCF: lift/drag of Table 3, the added
# inertia with its couplings, the engine at the centre of buoyancy, the motors (the computed
# torque is their ctrl). The battery slides about Zhang's r_rx = 0.4216 m and rolls about 0.3 rad.
SEAWING_R = 0.014                  # the battery's centre of mass off the long axis [m]
SW_X0, SW_XA, SW_XW = 0.4216, 0.02, 0.3     # slide r_rx(t) = SW_X0 + SW_XA sin(SW_XW t) [m]
SW_G0, SW_GA, SW_GW = 0.3, 0.4, 0.5          # roll gamma(t) = SW_G0 + SW_GA sin(SW_GW t) [rad]
SW_CURRENT = np.array([0.2, -0.1, 0.03])     # m/s, world: across, against and up the glide
SW_PUMP = lambda t: 1e-5 * np.cos(0.4 * t)   # noqa: E731  m^3/s, within the engine's +-1e-5


def _seawing_joint_path(t):
    s, c = np.sin(SW_XW * t), np.cos(SW_XW * t)
    sg, cg = np.sin(SW_GW * t), np.cos(SW_GW * t)
    return (np.array([SW_X0 + SW_XA * s, SW_G0 + SW_GA * sg]),
            np.array([SW_XA * SW_XW * c, SW_GA * SW_GW * cg]),
            np.array([-SW_XA * SW_XW ** 2 * s, -SW_GA * SW_GW ** 2 * sg]))


def _seawing_path(t):
    """r = (r_rx, -R sin gamma, R cos gamma) (models/seawing/README.md, "The battery")."""
    (x, g), (xd, gd), (xdd, gdd) = _seawing_joint_path(t)
    c, s = np.cos(g), np.sin(g)
    R = SEAWING_R
    return (np.array([x, -R * s, R * c]),
            np.array([xd, -R * c * gd, -R * s * gd]),
            np.array([xdd, R * s * gd ** 2 - R * c * gdd, -R * c * gd ** 2 - R * s * gdd]))


def _seawing_spin(t):
    _, (_, gd), (_, gdd) = _seawing_joint_path(t)
    return np.array([gd, 0.0, 0.0]), np.array([gdd, 0.0, 0.0])


def _seawing():
    from movingmass.mujoco.mechanism import reference_system
    from movingmass.mujoco.model import MODELS_DIR
    text = (MODELS_DIR / "seawing" / "seawing.xml").read_text()
    assert 'diaginertia="0.02 0.17 0.17"' in text
    m = mujoco.MjModel.from_xml_string(text.replace('diaginertia="0.02 0.17 0.17"',
                                                    'diaginertia="0.02 0.02 0.02"'))
    mech = read_mechanism(m)
    np.testing.assert_array_equal(mech["battery"].ipos, [0.0, 0.0, SEAWING_R])
    _, system = reference_system(m, paths={"battery": (_seawing_path, _seawing_spin)})
    return m, mech, system


def _seawing_initial():
    """Gliding down at 0.45 m/s, pitched 30 deg nose down (the hull's level attitude is
    quaternion (0, 1, 0, 0)), slightly rolled and turning."""
    from movingmass._linalg import quat_mul
    half = np.radians(-30.0) / 2
    q = quat_mul(np.array([0.0, 1.0, 0.0, 0.0]), np.array([np.cos(half), 0.02, np.sin(half), 0.01]))
    return (np.array([0.0, 0.0, -5.0]), q / np.linalg.norm(q), np.array([0.01, -0.005, 0.02]),
            np.array([0.45, 0.01, 0.03]))


def _seawing_runs(t_end, current=None, pump=None):
    m, mech, system = _seawing()
    t = np.linspace(0.0, t_end, int(round(t_end / 0.5)) + 1)
    return _servo_runs(m, mech, system, _seawing_joint_path, _seawing_initial(), t, current, pump)


def _compare_all(ref, got):
    """(hull position [m], orientation [rad], battery position [m], engine volume [m^3])."""
    dv = max(abs(r.engine_volume - g[3]) for r, g in zip(ref, got))
    return (*_compare(ref, got), dv)


# Bounds: the 1e-8 m (and rad) on the hull and the battery, as for the fixtures above;
# the engine volume 1e-11 m^3, DOP853's atol 1e-12 on dV (its rtol is 1e-12 of ~2.5e-5 m^3) with
# a margin of 10 (RK4 integrates MuJoCo's act = dV from the pump rate at every stage: its error
# (omega dt)^4 of 1e-5 m^3/s is ~1e-19). Measured over 20 s (slow tier, printed): hull 9e-14 m
# (current), 1.8e-13 m (pump), orientation 1.8e-12 - 1.2e-11 rad, battery 6e-14 m, dV 2.1e-17
# m^3, servo tracking 1.1e-13: RK4 at 1 ms is far more accurate on the slow Seawing (periods of
# tens of seconds) than on the fixtures' 10 rad/s oscillations, so the margins are ~1e5.
SEAWING_CASES = {"current": {"current": SW_CURRENT}, "pump": {"pump": SW_PUMP},
                 "current_and_pump": {"current": SW_CURRENT, "pump": SW_PUMP}}


def _check_seawing(ref, got, track):
    pos, ang, mass, dv = _compare_all(ref, got)
    assert track < 1e-10, track
    assert max(pos, mass) < 1e-8 and ang < 1e-8 and dv < 1e-11, (pos, ang, mass, dv)
    return pos, ang, mass, dv


@pytest.mark.parametrize("case", sorted(SEAWING_CASES))
def test_seawing_in_a_current_with_its_pump_matches_the_reference_for_half_a_second(case):
    kw = SEAWING_CASES[case]
    ref, got, track = _seawing_runs(0.5, **kw)
    _check_seawing(ref, got, track)
    # Not vacuous: the current and the pump each move the reference's run, far beyond the bound
    # (0.5 s: the current by ~1e-2 m against the same ground-frame start in still water, the
    # pump's 5e-6 m^3 (5 g) by ~1e-5 m), so a reference that dropped either would fail above.
    m, mech, system = _seawing()
    t = np.linspace(0.0, 0.5, 2)
    b, q, omega, v = _seawing_initial()
    zero = np.zeros((1, 3))
    for key, threshold in (("current", 1e-3), ("pump", 1e-6)):
        if key in kw:
            other = {k: x for k, x in kw.items() if k != key}
            plain = mm.trajectory(system, mm.MassesState(b, q, omega, v, zero, zero), t,
                                  pump=(lambda t_, s: other["pump"](t_)) if "pump" in other else None,
                                  current=other.get("current"))
            assert np.abs(plain[-1].position - ref[-1].position).max() > threshold, key
    if "pump" in kw:
        assert ref[-1].engine_volume > 4.9e-6   # 1e-5 sin(0.2) / 0.4 m^3 pumped


@pytest.mark.slow  # ~10 s each: 20 s of the reference in Python and of MuJoCo with a Python servo
@pytest.mark.parametrize("case", sorted(SEAWING_CASES))
def test_seawing_in_a_current_with_its_pump_matches_the_reference_for_20s(case):
    pos, ang, mass, dv = _check_seawing(*_seawing_runs(20.0, **SEAWING_CASES[case]))
    print(f"seawing {case}, 20 s: hull {pos:.3e} m, {ang:.3e} rad, battery {mass:.3e} m, "
          f"dV {dv:.3e} m^3")


# ----- a uniform current is a change of frame (MuJoCo alone, the shipped Seawing) ----------------
def _frame_change(t_end):
    """The shipped models/seawing (its anisotropic battery, every fluid term, the pump running,
    the battery slid and rolled by the servo) in SW_CURRENT from the ground velocity v + R^T c,
    and in still water from v. Returns (differences after undoing the shift b - c t, v_world - c:
    hull position [m], orientation [rad], hull world velocity [m/s], every other qpos, every
    other qvel, dV), the number of steps and the largest |b| [m]; and the position difference
    when the first run's water is still instead (as if the plugin ignored opt.wind)."""
    from movingmass.mujoco.model import MODELS_DIR
    m = mujoco.MjModel.from_xml_path(str(MODELS_DIR / "seawing" / "seawing.xml"))
    mech = read_mechanism(m)
    b, q, omega, v = _seawing_initial()
    c = SW_CURRENT
    t = np.linspace(0.0, t_end, int(round(t_end / 0.5)) + 1)
    sample = lambda d_, dv: (d_.time, d_.qpos.copy(), d_.qvel.copy(), dv)   # noqa: E731
    from movingmass._linalg import quat_to_mat
    runs = [_servo_mujoco(m, mech, _seawing_joint_path, (b, q, omega, v0), t, cur, SW_PUMP, sample)[0]
            for v0, cur in ((v + quat_to_mat(q).T @ c, c), (v, None), (v + quat_to_mat(q).T @ c, None))]
    F, D = mech.qpos_free, mech.dof_free
    pairs = list(zip(runs[0], runs[1]))
    diff = (max(np.abs(a[1][F[:3]] - c * a[0] - s[1][F[:3]]).max() for a, s in pairs),
            max(float(quat_angle(a[1][F[3:]], s[1][F[3:]])) for a, s in pairs),
            max(np.abs(a[2][D[:3]] - c - s[2][D[:3]]).max() for a, s in pairs),
            max(np.abs(np.delete(a[1], F) - np.delete(s[1], F)).max() for a, s in pairs),
            max(np.abs(np.delete(a[2], D[:3]) - np.delete(s[2], D[:3])).max() for a, s in pairs),
            max(abs(a[3] - s[3]) for a, s in pairs))
    no_wind = max(np.abs(a[1][F[:3]] - c * a[0] - s[1][F[:3]]).max() for a, s in zip(runs[2], runs[1]))
    steps = int(round(t_end / m.opt.timestep))
    return diff, steps, max(np.abs(a[1][F[:3]]).max() for a in runs[0]), no_wind


def _check_frame_change(t_end):
    # Bound: the two runs are the same arithmetic but for c, so they part by round-off alone.
    # Each RK4 step rounds every updated quantity once, at most eps |x| (eps = 2.2e-16); added
    # coherently over N steps that is N eps |x|max, the bound on each (|x|max: the largest |b|
    # for the position, 1 for the rest: velocities <= 0.6 m/s, angles and dV within 1). The
    # glide is stable (no growth of a perturbation over 20 s), so the dynamics add no factor.
    # Measured: 1 s (N = 1000, |b| <= 5.2 m): position 8.0e-15 m, orientation 2.9e-16 rad,
    # velocities 4.2e-16, joints 0, dV 0 (bounds 1.2e-12 m, 2.2e-13); 20 s (N = 2e4, |b| <= 9 m):
    # 6.3e-13 m, 3.2e-15 rad, 2.0e-15 (bounds 4e-11 m, 4.4e-12).
    diff, steps, b_max, no_wind = _frame_change(t_end)
    eps = np.finfo(float).eps
    bounds = (steps * eps * b_max,) + (steps * eps,) * 5
    assert all(d <= bd for d, bd in zip(diff, bounds)), (diff, bounds)
    # Not vacuous: had the plugin ignored opt.wind, the first run would be a still-water run
    # 0.2 m/s faster through the water, 5.8e-2 m from the shifted one after 1 s.
    assert no_wind > 1e-3, no_wind
    return diff


def test_current_is_a_change_of_frame_on_the_seawing_for_1s():
    _check_frame_change(1.0)


@pytest.mark.slow  # ~15 s: three 20 s MuJoCo runs with a Python servo
def test_current_is_a_change_of_frame_on_the_seawing_for_20s():
    diff = _check_frame_change(20.0)
    print("seawing frame change, 20 s: position %.3e m, orientation %.3e rad, hull velocity %.3e m/s, "
          "joints %.3e, joint and angular velocities %.3e, dV %.3e" % diff)


# ----- the shipped Seawing's battery as a rigid body on its joints, under its motors --------------
# Like with like with the battery's full rigid inertia: the reference's JointMass (its slide and
# hinge coordinates, Lagrange's equations in them) against MuJoCo's body on the same joints, both
# driven by the same PD law on the joints (the motors' ctrl in MuJoCo, the JointMass's drive in
# the reference), along the path above.
SW_GAINS = np.array([2000.0, 20.0]), np.array([200.0, 2.0])   # (N/m, N m/rad), (N s/m, N m s/rad)


def _seawing_drive(t, q, qd):
    """(force along the slide [N], torque about the hinge [N m]) pulling the joints to the path."""
    q_ref, qd_ref, _ = _seawing_joint_path(t)
    return -SW_GAINS[0] * (q - q_ref) - SW_GAINS[1] * (qd - qd_ref)


def _seawing_motor_runs(t_end, current=None, pump=None):
    from movingmass.mujoco.mechanism import reference_system
    from movingmass.mujoco.model import MODELS_DIR
    m = mujoco.MjModel.from_xml_path(str(MODELS_DIR / "seawing" / "seawing.xml"))
    mech = read_mechanism(m)
    battery = mech["battery"]
    assert [j.kind for j in battery.joints] == ["slide", "hinge"]   # qpos order = the JointMass's (x, theta)
    _, system = reference_system(m, joints=("battery",))
    b, q, omega, v = _seawing_initial()
    q0, qd0, _ = _seawing_joint_path(0.0)
    t = np.linspace(0.0, t_end, int(round(t_end / 0.5)) + 1)
    ref = mm.trajectory(system, mm.MassesState(b, q, omega, v, np.zeros((1, 3)), np.zeros((1, 3)), 0.0,
                                               q0[None], qd0[None]), t,
                        pump=None if pump is None else (lambda t_, s: pump(t_)), current=current,
                        drive=lambda t_, s: _seawing_drive(t_, s.joint_positions[0], s.joint_velocities[0])[None])

    m.opt.wind = np.zeros(3) if current is None else current
    d = mujoco.MjData(m)
    _set_hull(m, mech, d, b, q, omega, v)
    d.qpos[battery.qpos], d.qvel[battery.dofs] = q0, qd0
    motors = [next(a for a in battery.actuators if a.joint == j.name) for j in battery.joints]
    assert all(a.kind == "motor" for a in motors)
    engine = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "pump")
    largest = [0.0]

    def stage(m_, d_):
        u = _seawing_drive(d_.time, d_.qpos[battery.qpos], d_.qvel[battery.dofs])
        largest[0] = max(largest[0], float(np.abs(u).max()))
        for k, act in enumerate(motors):
            d_.ctrl[act.id] = u[k] / act.gear
        if pump is not None:
            d_.ctrl[engine] = pump(d_.time)

    hull = _hull_of(mech)
    got = _run(m, d, stage, t, lambda d_: (*hull(d_), mech.positions(d_), float(d_.act[m.actuator_actadr[engine]])))
    assert largest[0] < 200.0   # inside the motors' ctrlrange: MuJoCo clamps beyond it
    return ref, got


# Bounds as for the servo-driven runs: 1e-8 m and rad, dV 1e-11 m^3. Measured over 20 s (slow
# tier, printed): still water hull 2.7e-12 m, 1.2e-12 rad, battery 1.6e-11 m; in the current
# with the pump 1.0e-11 m, 1.2e-11 rad, battery 1.6e-11 m, dV 2.1e-17 m^3 (the PD law's 13.5
# rad/s on the 11 kg slide is the fastest motion: RK4's (omega dt)^4). The margins are ~1e3.
@pytest.mark.parametrize("case", ["still", "current_and_pump"])
def test_seawing_battery_on_its_motors_matches_the_joint_mass_for_half_a_second(case):
    kw = {} if case == "still" else SEAWING_CASES[case]
    ref, got = _seawing_motor_runs(0.5, **kw)
    pos, ang, mass, dv = _compare_all(ref, got)
    assert max(pos, mass) < 1e-8 and ang < 1e-8 and dv < 1e-11, (pos, ang, mass, dv)
    # Not vacuous: the battery moved on both joints (measured: slid 3.0e-2 m, rolled 7.6e-2 rad).
    assert np.abs(ref[-1].joint_positions - ref[0].joint_positions).min() > 1e-2


@pytest.mark.slow  # ~1 min each: 20 s of DOP853 on the 13.5 rad/s law in Python, and of MuJoCo
@pytest.mark.timeout(900)
@pytest.mark.parametrize("case", ["still", "current_and_pump"])
def test_seawing_battery_on_its_motors_matches_the_joint_mass_for_20s(case):
    kw = {} if case == "still" else SEAWING_CASES[case]
    pos, ang, mass, dv = _compare_all(*_seawing_motor_runs(20.0, **kw))
    print(f"seawing on motors, {case}, 20 s: hull {pos:.3e} m, {ang:.3e} rad, battery {mass:.3e} m, "
          f"dV {dv:.3e} m^3")
    assert max(pos, mass) < 1e-8 and ang < 1e-8 and dv < 1e-11, (pos, ang, mass, dv)
