"""The Case 2 equations with several internal masses (movingmass.reference.masses).

Each claim is checked against an independent computation: today's one-mass Case 1 and Case 2
vector fields (movingmass.reference.equations), a fixed mass merged into the hull's rigid body
(a different vehicle of today's kind), the conservation of energy and of the Casimirs, and the
work balance dE/dt = actuator power for masses moved along prescribed paths.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from movingmass._linalg import hat
from movingmass.params import VehicleParams
from movingmass.reference import masses as mm
from movingmass.reference.equations import (case1_rhs, case1_to_state, case2_rhs, state_to_case1,
                                            state_to_case2)
from movingmass.reference.integrate import reference
from movingmass.scenario import default_scenario
from movingmass.state import State


def _random_state(rng, n, scale=1.0):
    q = rng.normal(size=4)
    return mm.MassesState(rng.normal(size=3), q / np.linalg.norm(q), 0.3 * scale * rng.normal(size=3),
                          scale * rng.normal(size=3), 0.05 * rng.normal(size=(n, 3)),
                          0.1 * scale * rng.normal(size=(n, 3)), 0.0)


def _as_state(s: mm.MassesState) -> State:
    return State(s.position, s.quaternion, s.angular_velocity, s.velocity, s.mass_positions[0],
                 s.mass_velocities[0], s.engine_volume)


def _as_masses_state(s: State) -> mm.MassesState:
    return mm.MassesState(s.position, s.quaternion, s.angular_velocity, s.velocity,
                          np.reshape(s.mass_position, (1, 3)), np.reshape(s.mass_velocity, (1, 3)),
                          float(s.engine_volume))


VEHICLES = [VehicleParams(),
            VehicleParams(semi_axes=(0.2, 0.15, 0.6), hull_cg=(0.01, -0.02, 0.03), moving_mass=8.0,
                          hull_centre=(0.0, 0.01, -0.02), hull_mass=80.0,
                          damping={"linear": [1, 2, 3, 4, 5, 6], "quadratic": [1, 1, 2, 2, 3, 3]})]


@pytest.mark.parametrize("params", VEHICLES)
def test_one_free_mass_is_todays_case2_field(params):
    """With one free mass y is today's Case 2 state entry for entry, and dy/dt agrees to round-off.

    Tolerance: both solve a linear system in the momenta (today 9x9 M_2(r), here 6x6 after
    subtracting the mass's momentum); with condition numbers ~1e3 and momenta ~100 the rates
    agree to ~1e-13 relative; 1e-11 of the largest rate leaves a margin of 100.
    """
    p = params.arrays()
    system = mm.MassSystem(p, [mm.FreeMass("mass", params.moving_mass)])
    rng = np.random.default_rng(1)
    u = rng.normal(size=3) * 10
    for _ in range(20):
        s = _random_state(rng, 1)
        y_old = state_to_case2(_as_state(s), p)
        y_new = mm.to_y(system, 0.0, s)
        np.testing.assert_allclose(y_new, y_old, rtol=0, atol=1e-12 * np.abs(y_old).max())
        f_old = case2_rhs(0.0, y_old, p, lambda t, st: u)
        f_new = mm.rhs(0.0, y_old, system, lambda t, st: u[None])
        np.testing.assert_allclose(f_new, f_old, rtol=0, atol=1e-11 * np.abs(f_old).max())
        back = mm.to_state(system, 0.0, y_new)
        for a, b in zip(back, s):
            if a is not None or b is not None:   # (no JointMass: no joints, None in both)
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


@pytest.mark.slow  # 3.6 s of CPU on a loaded machine (25 s over the former 20 s): DOP853 twice, one in Python
def test_reproduces_todays_section5_case1_run():
    """The default scenario (Section 5, potential shaping), its first 5 s, run by DOP853 on
    today's Case 1 equations and on this module agree to the integrators' tolerance.

    Both runs use DOP853 at rtol = atol = 1e-12; their step sequences differ, so each carries its
    own global error of the order of the tolerance. Measured over 5 s: 5.4e-14 m (hull), 8.4e-13 m
    (mass), 3.1e-13 m/s (over the full 20 s: 7.0e-14 m, 1.3e-12 m, 6.3e-13 m/s); the bound 1e-11
    leaves a margin of ~8 over the largest of either, while the hull moves 2.5 m and the mass
    2.3 cm in the 5 s (issue 19 item 8: the shorter run, same bound).
    """
    sc = default_scenario()
    p = sc.vehicle.arrays()
    t = sc.times[sc.times <= 5.0 + 1e-9]
    law = sc.controller.build()
    y1 = reference(case1_rhs, state_to_case1(sc.initial, p), t, p, law)
    old = case1_to_state(y1, p)
    system = mm.MassSystem(p, [mm.FreeMass("mass", sc.vehicle.moving_mass)])
    y2 = mm.integrate(system, mm.to_y(system, 0.0, _as_masses_state(sc.initial)), t,
                      lambda s, st: np.asarray(law(s, _as_state(st)))[None])
    new = [mm.to_state(system, s, y) for s, y in zip(t, y2)]
    pos = np.array([s.position for s in new])
    r = np.array([s.mass_positions[0] for s in new])
    v = np.array([s.velocity for s in new])
    errors = [np.abs(a - b).max() for a, b in ((pos, old.position), (r, old.mass_position),
                                               (v, old.velocity))]
    print("section 5, 5 s, masses vs case1_rhs: position %.3e m, mass %.3e m, velocity %.3e m/s" % tuple(errors))
    assert max(errors) < 1e-11, errors


def _two_mass_vehicle(prescribed=None):
    """VehicleParams of a hull carrying 6 kg + 4 kg, and its MassSystem (the second mass free,
    or prescribed along ``prescribed``)."""
    params = VehicleParams(moving_mass=10.0, hull_cg=(0.0, 0.0, 0.02))
    second = (mm.FreeMass("aft", 4.0) if prescribed is None
              else mm.PrescribedMass("aft", 4.0, *prescribed))
    return params, mm.MassSystem(params.arrays(), [mm.FreeMass("fore", 6.0), second])


def test_fixed_mass_is_a_heavier_hull():
    """A mass fixed at r_f is part of the hull: today's one-mass vehicle whose hull has mass
    m_b + m_f, CG (m_b r_g + m_f r_f) / (m_b + m_f) and inertia J_b - m_f r_f^ r_f^ about the
    origin has the same rates (to round-off, as above)."""
    base = VehicleParams(moving_mass=10.0, hull_cg=(0.01, 0.0, 0.02))
    r_f, m_f = np.array([0.02, -0.03, -0.2]), 3.0
    system = mm.MassSystem(base.arrays(), [mm.FreeMass("mass", 7.0),
                                           mm.PrescribedMass("ballast", m_f, mm.fixed_path(r_f))])
    m_b = base.hull_mass
    merged = VehicleParams(moving_mass=7.0, hull_cg=(m_b * base.hull_cg + m_f * r_f) / (m_b + m_f),
                           hull_inertia=base.J_b - m_f * hat(r_f) @ hat(r_f))
    assert merged.hull_mass == pytest.approx(m_b + m_f, rel=1e-14)
    pm = merged.arrays()
    rng = np.random.default_rng(2)
    u = rng.normal(size=3) * 10
    for _ in range(10):
        s = _random_state(rng, 2)
        y = mm.to_y(system, 0.0, s)
        y_old = state_to_case2(_as_state(s), pm)
        np.testing.assert_allclose(y, y_old, rtol=0, atol=1e-12 * np.abs(y_old).max())
        f_old = case2_rhs(0.0, y_old, pm, lambda t, st: u)
        f_new = mm.rhs(0.0, y, system, lambda t, st: u[None])
        np.testing.assert_allclose(f_new, f_old, rtol=0, atol=1e-11 * np.abs(f_old).max())


def _springs(k, centres):
    """u_j = -k (r_j - c_j) on the free masses: a potential force, so E + V_spring is conserved."""
    def law(t, s):
        return -k * (s.mass_positions[:len(centres)] - centres)
    return law


def test_two_free_masses_conserve_energy_and_casimirs():
    """Two free masses on springs about different points, the hull tumbling: the Hamiltonian plus
    the springs' potential and the three Casimirs are conserved.

    Tolerance: DOP853 at 1e-12 over 4 s drifts ~1e-12 relative (measured: 1.2e-12 on the
    Casimirs over 10 s); 1e-9 of the energy scale (the initial total plus |hull and mass
    energy|) and 1e-11 of the largest Casimir."""
    params, system = _two_mass_vehicle()
    centres = np.array([[0.0, 0.0, 0.1], [0.02, 0.0, -0.15]])
    k = 200.0
    law = _springs(k, centres)
    s0 = mm.MassesState(np.zeros(3), np.array([0.9, 0.3, 0.2, 0.1]) / np.linalg.norm([0.9, 0.3, 0.2, 0.1]),
                        np.array([0.1, -0.2, 0.05]), np.array([0.1, 0.0, 0.4]),
                        np.array([[0.01, 0.0, 0.05], [0.0, 0.02, -0.1]]), np.zeros((2, 3)))
    t = np.linspace(0.0, 4.0, 21)
    y = mm.integrate(system, mm.to_y(system, 0.0, s0), t, law)

    def total(ti, yi):
        s = mm.to_state(system, ti, yi)
        return mm.energy(system, ti, yi) + 0.5 * k * np.sum((s.mass_positions - centres) ** 2)

    e = np.array([total(ti, yi) for ti, yi in zip(t, y)])
    scale = abs(e[0]) + abs(mm.energy(system, 0.0, y[0]))
    assert np.abs(e - e[0]).max() < 1e-9 * scale
    c = np.array([mm.casimirs(yi) for yi in y])
    assert np.abs(c - c[0]).max() < 1e-11 * np.abs(c[0]).max()
    # the masses did move apart from the hull (the test is not vacuous)
    s_end = mm.to_state(system, t[-1], y[-1])
    assert np.abs(s_end.mass_positions - s0.mass_positions).max() > 1e-3


def _eccentric_path(d=0.05, rate=0.4, x_amp=0.1, x_rate=0.3):
    """A battery on the long axis (body 3), eccentric by d: rolled at theta(t) = rate t^2 / 2 (a
    spin-up), slid along the axis by x_amp sin(x_rate t)."""
    def path(t):
        th, thd, thdd = 0.5 * rate * t * t, rate * t, rate
        c, s = np.cos(th), np.sin(th)
        r = np.array([d * c, d * s, x_amp * np.sin(x_rate * t)])
        rd = np.array([-d * s * thd, d * c * thd, x_amp * x_rate * np.cos(x_rate * t)])
        rdd = np.array([-d * c * thd ** 2 - d * s * thdd, -d * s * thd ** 2 + d * c * thdd,
                        -x_amp * x_rate ** 2 * np.sin(x_rate * t)])
        return r, rd, rdd

    def spin(t):
        return np.array([0.0, 0.0, rate * t]), np.array([0.0, 0.0, rate])
    return path, spin


@pytest.mark.parametrize("inertia", [0.0, 0.02])
def test_prescribed_mass_does_the_work_the_energy_gains(inertia):
    """A rotating eccentric battery (prescribed, with or without a spinning inertia) and a free
    mass on a spring: E(t) + V_spring(t) - E(0) - V_spring(0) equals the prescribed actuators'
    work, integrated beside the state (dW/dt = u . r-dot + tau . omega from prescribed_loads).

    The work is ~1 J over 2 s; DOP853 at rtol = atol = 1e-11 carries ~1e-11 of it; bound 1e-8 J.
    The test fails if prescribed_loads misses any term (dropping the spin torque alone changes W
    by inertia * omega^2 / 2 = 6.4e-3 J at 2 s)."""
    path, spin = _eccentric_path()
    params = VehicleParams(moving_mass=10.0, hull_cg=(0.0, 0.0, 0.02))
    system = mm.MassSystem(params.arrays(), [
        mm.FreeMass("fore", 6.0),
        mm.PrescribedMass("battery", 4.0, path, inertia=inertia, spin=spin if inertia else None)])
    centres = np.array([[0.0, 0.0, 0.1]])
    k = 200.0
    law = _springs(k, centres)
    s0 = mm.MassesState(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3),
                        np.array([0.0, 0.0, 0.3]), np.array([[0.0, 0.01, 0.1], [0, 0, 0]]), np.zeros((2, 3)))
    y0 = mm.to_y(system, 0.0, s0)
    n = y0.size

    def f(t, z):
        free = np.asarray(law(t, mm.to_state(system, t, z[:n])), float)
        return np.concatenate([mm.rhs(t, z[:n], system, law),
                               [mm.actuator_power(system, t, z[:n], law)
                                - float(np.sum(free * mm.to_state(system, t, z[:n]).mass_velocities[:1]))]])

    t_end = 2.0
    sol = solve_ivp(f, (0.0, t_end), np.concatenate([y0, [0.0]]), method="DOP853", rtol=1e-11, atol=1e-11)
    z = sol.y[:, -1]

    def total(ti, yi):
        s = mm.to_state(system, ti, yi)
        return mm.energy(system, ti, yi) + 0.5 * k * np.sum((s.mass_positions[:1] - centres) ** 2)

    gained = total(t_end, z[:n]) - total(0.0, y0)
    assert abs(gained) > 0.1            # the battery did work (not vacuous)
    assert abs(gained - z[n]) < 1e-8
    c0, c1 = mm.casimirs(y0), mm.casimirs(z[:n])
    assert np.abs(c1 - c0).max() < 1e-10


def test_prescribed_force_is_newtons_law_in_the_world():
    """u_i from prescribed_loads equals m_i b_i-ddot - m_i g k (world, then body axes) with the
    mass's world position b_i = b + R r_i differentiated numerically along the trajectory.

    Central differences of step h = 1e-3 s on a DOP853 run at 1e-12: truncation ~h^2 |b''''| / 12
    ~1e-7 m/s^2 and round-off ~1e-12 / h^2 = 1e-6 m/s^2; times m_i = 4 kg, bound 1e-4 N on forces
    of order 10-40 N."""
    from movingmass._linalg import quat_to_mat
    path, spin = _eccentric_path()
    params, system = _two_mass_vehicle(prescribed=(path,))
    law = _springs(200.0, np.array([[0.0, 0.0, 0.1]]))
    s0 = mm.MassesState(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.0, 0.1, 0.0]),
                        np.array([0.0, 0.0, 0.3]), np.array([[0.0, 0.01, 0.1], [0, 0, 0]]), np.zeros((2, 3)))
    h, tc = 1e-3, 3.0
    t = np.array([0.0, tc - h, tc, tc + h])
    y = mm.integrate(system, mm.to_y(system, 0.0, s0), t, law)
    world = []
    for ti, yi in zip(t[1:], y[1:]):
        s = mm.to_state(system, ti, yi)
        world.append(s.position + quat_to_mat(s.quaternion) @ s.mass_positions[1])
    acc = (world[0] - 2 * world[1] + world[2]) / h ** 2
    s = mm.to_state(system, tc, y[2])
    R = quat_to_mat(s.quaternion)
    g = params.gravity
    expected = R.T @ (4.0 * acc - 4.0 * g * np.array([0.0, 0.0, -1.0]))
    (i, u, tau), = mm.prescribed_loads(system, tc, y[2], law)
    assert i == 1
    np.testing.assert_allclose(u, expected, rtol=0, atol=1e-4)
    assert np.abs(u).max() > 10.0


def test_bad_systems_are_refused():
    params = VehicleParams(moving_mass=10.0).arrays()
    with pytest.raises(ValueError, match="sum to"):
        mm.MassSystem(params, [mm.FreeMass("a", 6.0)])
    with pytest.raises(ValueError, match="distinct"):
        mm.MassSystem(params, [mm.FreeMass("a", 6.0), mm.FreeMass("a", 4.0)])
    with pytest.raises(ValueError, match="mass must be > 0"):
        mm.MassSystem(params, [mm.FreeMass("a", 10.0), mm.FreeMass("b", 0.0)])


# ----- the buoyancy engine's pump and a uniform current: today's one-mass reference's terms -----
ENGINE = {"position": [0.02, -0.01, -0.1], "volume_range": [-5e-4, 5e-4], "max_rate": 1e-5}
# Linear damping only: the quadratic |nu| nu is C1 where a velocity relative to the water
# crosses 0, and two DOP853 runs whose steps differ meet those kinks differently (measured 1e-10
# m/s apart over 2 s with it, 3e-15 without); the comparison below is of the equations.
PUMPED = VehicleParams(semi_axes=(0.2, 0.15, 0.6), hull_cg=(0.01, -0.02, 0.03), moving_mass=8.0,
                       hull_mass=80.0, buoyancy_engine=ENGINE, damping={"linear": [1, 2, 3, 4, 5, 6]})


def _servo_pump(t, s):
    """A commanded rate that reads the state (the engine volume and the depth) and saturates:
    beyond +-max_rate near the start and the ends of the range, so that pump_rate clips it."""
    return 4e-5 * np.sin(0.7 * t) - 0.02 * (s.engine_volume - 2e-4) + 1e-6 * s.position[2]


def test_one_free_mass_with_the_pump_is_todays_case2_field():
    """dV-dot is equations.pump_rate of the commanded rate, and the engine's volume enters the
    hull's buoyancy force and moment, as in today's case2_rhs: random states with dV across the
    range and at both ends (where the rate stops pushing outward), tolerance as above."""
    p = PUMPED.arrays()
    system = mm.MassSystem(p, [mm.FreeMass("mass", PUMPED.moving_mass)])
    rng = np.random.default_rng(3)
    u = rng.normal(size=3) * 10
    volumes = np.concatenate([rng.uniform(-5e-4, 5e-4, 16), [-5e-4, 5e-4, -5e-4, 5e-4]])
    rates = []
    for k, dv in enumerate(volumes):
        s = _random_state(rng, 1)._replace(engine_volume=float(dv))
        t = float(k)
        y_old = state_to_case2(_as_state(s), p)
        f_old = case2_rhs(t, y_old, p, lambda t_, st: u, pump=_servo_pump)
        f_new = mm.rhs(t, mm.to_y(system, t, s), system, lambda t_, st: u[None], pump=_servo_pump)
        np.testing.assert_allclose(f_new, f_old, rtol=0, atol=1e-11 * np.abs(f_old).max())
        assert f_new[-1] == f_old[-1]   # the same pump_rate, bit for bit
        rates.append(f_new[-1])
    # not vacuous: the rate moved dV (clipped to max_rate at some states, stopped at some ends)
    rates = np.abs(rates)
    assert rates.max() == 1e-5 and np.any((rates > 0) & (rates < 1e-5)) and np.any(rates == 0)


def test_one_free_mass_in_a_current_with_the_pump_is_todays_water_frame_run():
    """trajectory() in a current with the pump running against today's reference_in_current
    (Case 2, the same DOP853 tolerances), from the same ground-frame start, with a control law
    and a pump that read the ground-frame state (the velocity and the depth, which differ in
    the water's frame by R^T c and c_z t): both hand the callables the same states.

    Both integrate the same field by DOP853 at rtol = atol = 1e-12 (the state vectors are the
    same, entry for entry); each carries a global error of the order of the tolerance, so bound
    1e-10 m (m/s), 1e-16 m^3 (dV ~1e-4 m^3 at rtol 1e-12); over 1 s measured 2e-15 m/s, dV 4e-20 m^3
    (the two fields agree to round-off, so DOP853 takes the same steps). The pump stays inside
    +-max_rate: a clipped rate has kinks that DOP853 steps through to its atol on dV, 1e-12 m^3
    (measured 2.1e-12 m^3, and so 2e-10 m in 2 s from rho g dV on ~90 kg), which would test
    the step sequences, not the equations (the clipping itself is checked above, bit for bit).
    Not vacuous: the run handed water-frame states instead parts by 5.8e-4 m (bound 1e-4)."""
    from movingmass.reference.water import from_water_frame, reference_in_current, to_water_frame
    p = PUMPED.arrays()
    system = mm.MassSystem(p, [mm.FreeMass("mass", PUMPED.moving_mass)])
    c = np.array([0.2, -0.1, 0.05])

    def law(t, s):   # a damped spring on the mass plus a drag-like force on the ground velocity
        return -300.0 * (s.mass_position - [0.0, 0.0, 0.05]) - 20.0 * s.mass_velocity - 5.0 * s.velocity

    s0 = _random_state(np.random.default_rng(4), 1, scale=0.3)._replace(engine_volume=1e-4)
    t = np.linspace(0.0, 1.0, 3)

    def pump(t, s):   # smooth, and |rate| <= 8e-6 + 2e-7 + 2e-7 < max_rate over the run (|b_z| < 2 m)
        return 8e-6 * np.sin(0.7 * t) - 0.002 * (s.engine_volume - 2e-4) + 1e-7 * s.position[2]

    old = reference_in_current(p, _as_state(s0), t, c, law, pump, case=2)
    new = mm.trajectory(system, s0, t, lambda t_, st: law(t_, _as_state(st))[None], pump, c)
    for key, got in (("position", [s.position for s in new]), ("velocity", [s.velocity for s in new]),
                     ("mass_position", [s.mass_positions[0] for s in new])):
        assert np.abs(np.array(got) - getattr(old, key)).max() < 1e-10, key
    assert np.abs(np.array([s.engine_volume for s in new]) - old.engine_volume).max() < 1e-16
    assert np.abs(old.engine_volume[-1] - old.engine_volume[0]) > 1e-6   # it pumped
    assert np.abs(old.position[:, 2]).max() < 2.0
    y = mm.integrate(system, mm.to_y(system, 0.0, to_water_frame(s0, 0.0, c)), t,   # unwrapped callables
                     lambda t_, st: law(t_, _as_state(st))[None], pump)
    wrong = [from_water_frame(mm.to_state(system, ti, yi), ti, c) for ti, yi in zip(t, y)]
    assert np.abs(np.array([s.position for s in wrong]) - old.position).max() > 1e-4


def test_joint_mass_conserves_energy_and_casimirs():
    """A rigid body on a slide and a hinge about the same axis (a JointMass: an anisotropic
    inertia, its centre of mass off the axis and off the anchor) on joint springs, and a free mass
    on a spring, the hull tumbling: the energy plus the springs' potentials and the Casimirs are
    conserved. This checks Lagrange's equations in the joints (dT/dq at fixed velocities) and
    the (6 + 2)-square velocity solve: dropping the slide's term m w . (Omega x a) loses 1.4 J of
    20 J in 4 s, the hinge's a . (I omega_b x omega_b) 3.2e-2 J.

    Tolerance as for the two free masses: DOP853 at 1e-12 drifts ~1e-12 relative (over
    1 s); 1e-9 of the energy scale, 1e-11 of the largest Casimir."""
    params = VehicleParams(moving_mass=10.0, hull_cg=(0.0, 0.0, 0.02))
    inertia = ((0.02, 0.003, 0.0), (0.003, 0.05, 0.001), (0.0, 0.001, 0.04))
    battery = mm.JointMass("battery", 4.0, (0.0, 0.0, 1.0), (0.0, 0.01, 0.05), (0.05, 0.0, 0.02), inertia)
    system = mm.MassSystem(params.arrays(), [mm.FreeMass("fore", 6.0), battery])
    k, q0 = np.array([300.0, 5.0]), np.array([0.02, 0.3])
    kf, cf = 200.0, np.array([[0.0, 0.0, 0.1]])
    q = np.array([0.9, 0.3, 0.2, 0.1]) / np.linalg.norm([0.9, 0.3, 0.2, 0.1])
    s0 = mm.MassesState(np.zeros(3), q, np.array([0.1, -0.2, 0.05]), np.array([0.1, 0.0, 0.4]),
                        np.array([[0.01, 0.0, 0.05], [0, 0, 0]]), np.array([[0.0, 0.02, 0.0], [0, 0, 0]]),
                        0.0, np.array([[0.0, 0.0]]), np.array([[0.05, 1.0]]))
    t = np.linspace(0.0, 1.0, 6)
    y = mm.integrate(system, mm.to_y(system, 0.0, s0), t, lambda t_, s: -kf * (s.mass_positions[:1] - cf),
                     drive=lambda t_, s: -k * (s.joint_positions - q0))

    def total(ti, yi):
        s = mm.to_state(system, ti, yi)
        return (mm.energy(system, ti, yi) + 0.5 * kf * np.sum((s.mass_positions[:1] - cf) ** 2)
                + 0.5 * np.sum(k * (s.joint_positions - q0) ** 2))

    e = np.array([total(ti, yi) for ti, yi in zip(t, y)])
    assert np.abs(e - e[0]).max() < 1e-9 * (abs(e[0]) + abs(mm.energy(system, 0.0, y[0])))
    c = np.array([mm.casimirs(yi) for yi in y])
    assert np.abs(c - c[0]).max() < 1e-11 * np.abs(c[0]).max()
    # the state round-trips, and the battery did move on both joints (not vacuous)
    s = mm.to_state(system, 1.0, y[-1])
    np.testing.assert_allclose(mm.to_y(system, 1.0, s), y[-1], rtol=0, atol=1e-13)
    assert np.abs(s.joint_positions - s0.joint_positions).min() > 1e-2
