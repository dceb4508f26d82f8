"""LQR glide control (movingmass.control.glide): the Riccati solution, convergence to a glide in
MuJoCo and in the reference, the dive -> climb switch, the engine's limits, MuJoCo = reference.

ROGUE (renders/scenarios/rogue_glide.json) on Leonard & Graver's -30 / +30 deg glides at 0.3 m/s.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest

from movingmass._paths import data_dir
from movingmass.analysis.glide import glide_eigenvalues, glide_quaternion, linearize_glide, steady_glide
from movingmass.control.glide import GlideLQR, SawtoothPilot, depth_of
from movingmass.mujoco.layout import VehicleLayout
from movingmass.mujoco.model import build_model
from movingmass.mujoco.simulate import simulate_mujoco
from movingmass.params import case2_inertia
from movingmass.reference.equations import case2_rhs, case2_to_state, state_to_case2
from movingmass.reference.integrate import reference
from movingmass.scenario import load_scenario
from movingmass.state import stack_states

ROGUE = load_scenario(data_dir("scenarios") / "rogue_glide.json").vehicle
DIVE = steady_glide(ROGUE, np.radians(-30.0), 0.30, 0.04)
CLIMB = steady_glide(ROGUE, np.radians(30.0), 0.30, 0.04)
EPS = np.finfo(float).eps


@functools.lru_cache(maxsize=None)
def _lqr(which: str) -> GlideLQR:
    return GlideLQR(ROGUE, DIVE if which == "dive" else CLIMB)


@pytest.mark.parametrize("which", ["dive", "climb"])
def test_riccati_solution_and_closed_loop(which):
    lqr = _lqr(which)
    a, b, p = lqr.linearization.A, lqr.linearization.B, lqr.riccati
    # The CARE residual is round-off: forming it costs ~n eps of the sum of its terms' sizes (n = 15
    # terms in each inner product), and the Schur solver, backward stable on the scaled problem it
    # solves, adds a few times that: 3 n eps of the terms (measured: 12 and 6 eps).
    scale = (2 * np.linalg.norm(a.T @ p, 2) + np.linalg.norm(p @ b @ np.linalg.solve(lqr.R, b.T @ p), 2)
             + np.linalg.norm(lqr.Q, 2))
    assert lqr.care_residual() <= 3 * 15 * EPS * scale, (lqr.care_residual(), scale)
    ev = lqr.closed_loop_eigenvalues()
    assert ev.shape == (15,) and np.all(ev.real < 0), ev
    np.testing.assert_allclose(p, p.T, rtol=0, atol=1e-12 * np.abs(p).max())
    assert np.all(np.linalg.eigvalsh((p + p.T) / 2) > 0)   # the stabilizing solution is positive definite


def test_linearization_inputs_are_the_inverse_mass_matrix():
    """The force enters only P_mbar-dot (Case 2), so in (Omega, v, r-dot) B's force columns are
    the last three columns of M_2(r_p)^-1, and the pump's column is dV-dot = rate: both linear,
    so central differences give them to round-off (eps |f| / step ~ 2e-16 x 20 N / 1e-7 ~ 5e-8)."""
    lin = _lqr("dive").linearization
    m_inv = np.linalg.inv(case2_inertia(ROGUE.arrays(), DIVE.mass_position))[:, 6:]
    rows = np.r_[0:6, 11:14]
    np.testing.assert_allclose(lin.B[rows, :3], m_inv, rtol=0, atol=1e-7)
    np.testing.assert_allclose(lin.B[np.r_[6:11, 14], :3], 0.0, atol=1e-7)
    np.testing.assert_allclose(lin.B[:, 3], np.eye(15)[14], atol=1e-7)


def test_linearization_matches_a_quaternion_linearization():
    """linearize_glide (heading-free z, velocities) against the independent linearization of
    glide_eigenvalues (glide_jacobian: central differences of the Case 2 field on (q, Pi, P, r,
    P_mbar), the quaternion and the momenta, its two structural zeros dropped), both under the
    scenario's servo u = u0 - K (r - r_p) - D r-dot: the same 14 eigenvalues. Both are central
    differences of step 1e-7 (error ~ eps |f| / step ~ 1e-8 relative), different coordinates."""
    c = load_scenario(data_dir("scenarios") / "rogue_glide.json").controller
    lin = linearize_glide(ROGUE, DIVE)
    servo = np.zeros((3, 15))
    servo[:, 8:11] = np.diag(c.K)    # r - r_p (LINEAR_STATE)
    servo[:, 11:14] = np.diag(c.D)   # r-dot
    closed = (lin.A - lin.B[:, :3] @ servo)[:14, :14]   # the engine holds its volume: dV left out
    ev = np.sort_complex(np.linalg.eigvals(closed))
    np.testing.assert_allclose(ev, np.sort_complex(glide_eigenvalues(ROGUE, DIVE, c.K, c.D)), rtol=0, atol=1e-6)


def _perturbed(glide):
    """The glide's state 5 deg more nose-up, rolled 3 deg, 20 % slower, the mass 3 mm forward and
    the engine 1e-4 m^3 off (the LQR's first pump command, 0.26 1/s x 1e-4, is 2.6x max_rate:
    the pump saturates)."""
    s = glide.state()
    pitch = glide_quaternion(glide.pitch + np.radians(5.0))
    roll = np.array([np.cos(np.radians(1.5)), np.sin(np.radians(1.5)), 0.0, 0.0])
    from movingmass._linalg import quat_mul
    return s._replace(quaternion=quat_mul(pitch, roll), velocity=0.8 * s.velocity,
                      mass_position=s.mass_position + [0.003, 0.0, 0.0],
                      engine_volume=np.float64(glide.engine_volume + 1e-4))


def _weighted(lqr, z):
    """|z| in the LQR's own scale: sqrt(z^T Q z) (Q from Bryson's rule: 1 = every term at its scale)."""
    return np.sqrt(np.einsum("...i,ij,...j->...", z, lqr.Q, z))


def test_lqr_returns_to_its_glide_in_mujoco_and_in_the_reference():
    lqr = _lqr("dive")
    start = _perturbed(DIVE)
    t = np.arange(0.0, 8.0 + 1e-9, 1.0)
    sim = simulate_mujoco(ROGUE, start, t, lqr.control, pump=lqr.pump, template="glider", dt=0.005)
    p = ROGUE.arrays()
    y = reference(functools.partial(case2_rhs, pump=lqr.pump), state_to_case2(start, p), t, p, lqr.control,
                  rtol=1e-8, atol=1e-12)
    ref = case2_to_state(y, p)
    assert abs(lqr.command(start)[1]) == ROGUE.buoyancy_engine.max_rate   # the saturation is active
    slowest = np.exp(lqr.closed_loop_eigenvalues()[0].real)   # its decay per second, 0.774
    for run in (sim, ref):
        z = _weighted(lqr, lqr.linearization.coordinates(run))
        assert np.all(np.diff(z) < 0) and z[-1] < 0.2 * z[0], z / z[0]   # measured 0.15
        # By 6 s the slowest closed-loop mode dominates: the nonlinear run decays as the linear
        # analysis says (per second: measured 0.771 against exp(-0.2565) = 0.774).
        assert abs(z[-1] / z[-2] - slowest) < 0.02 * slowest, (z[-1] / z[-2], slowest)


def _fly(model, pilot, state, seconds, control_dt=0.02):
    """MuJoCo with the pilot sampled every control_dt (a zero-order hold, as the glider task)."""
    d = mujoco.MjData(model)
    lay = VehicleLayout(model)
    lay.set_state(d, state)
    mujoco.mj_forward(model, d)
    n = int(round(control_dt / model.opt.timestep))
    states, rates, forces = [], [], []
    for _ in range(int(round(seconds / control_dt))):
        s = lay.get_state(d)
        u, rate = pilot.command(s)
        d.ctrl[lay.actuators], d.ctrl[lay.engine] = u, rate
        states.append(s), rates.append(rate), forces.append(u)
        for _ in range(n):
            mujoco.mj_step(model, d)
    return stack_states(states), np.array(rates), np.array(forces)


def test_dive_to_climb_switch_converges_within_the_engine_limits():
    """Below depth_bottom the pilot switches to the climb's LQR; the pump runs at its limit for
    ~70 s (0.708e-3 m^3 at 1e-5 m^3/s) and the glider settles on the +30 deg climb."""
    model = build_model(ROGUE, "plugin", model="glider", timestep=0.005, integrator="RK4")
    pilot = SawtoothPilot(ROGUE, DIVE, CLIMB, depth_top=-100.0, depth_bottom=10.0)
    start = DIVE.state(position=(0.0, 0.0, -9.9))
    run, rates, forces = _fly(model, pilot, start, 160.0)
    assert pilot.phase == "climb" and [p for p, _ in pilot.switches] == ["climb"]
    climb = pilot.regulators["climb"]
    z = climb.linearization.coordinates(run.at(-1))
    assert _weighted(climb, z) < 1e-3, z   # on the climb glide (1e-3 of every scale)
    engine = ROGUE.buoyancy_engine
    lo, hi = engine.volume_range
    assert np.all((run.engine_volume >= lo) & (run.engine_volume <= hi))
    assert np.all(np.abs(rates) <= engine.max_rate)
    assert np.sum(np.abs(rates) == engine.max_rate) * 0.02 > 60.0   # saturated for > 60 s
    assert np.all(np.abs(forces) <= climb.force_limit)
    lay = VehicleLayout(model)
    assert np.all(np.abs(run.mass_position) < lay.ranges[:, 1])   # never at an end stop
    assert float(depth_of(run.at(-1))) < 10.0 - 5.0   # climbing


def test_switch_run_agrees_with_the_reference():
    """Dive for 1 s, switch to the climb's LQR (the pilot decides between two integration
    segments, so both models switch at the same instant), fly 3 s more (the pitch swings through 20 deg, the force saturates): MuJoCo (RK4, controls at
    every stage) against DOP853 at 1e-11. The bound is derived from MuJoCo itself: for an
    integrator of order p >= 1, err(dt) = |x(dt) - x(dt/2)| 2^p / (2^p - 1) <= 2 |x(dt) - x(dt/2)|
    (asymptotically), plus the reference's own tolerance."""
    pilot = SawtoothPilot(ROGUE, DIVE, CLIMB, depth_top=-100.0, depth_bottom=0.1)
    start = DIVE.state(position=(0.0, 0.0, -0.0))
    t1, t2 = np.arange(0.0, 1.0 + 1e-9, 0.05), np.arange(1.0, 4.0 + 1e-9, 0.05)
    p = ROGUE.arrays()

    def segments(run):
        pilot._phase = "dive"
        a = run(start, t1, pilot.regulator)
        assert pilot.decide(a.at(-1)) == "climb"   # 0.15 m/s down for 1 s: past 0.1 m
        b = run(a.at(-1), t2, pilot.regulator)
        return stack_states([a.at(k) for k in range(t1.size)] + [b.at(k) for k in range(1, t2.size)])

    def mj(dt):
        return lambda s, t, c: simulate_mujoco(ROGUE, s, t, c.control, pump=c.pump, template="glider", dt=dt)

    def ref(s, t, c):
        y = reference(functools.partial(case2_rhs, pump=c.pump), state_to_case2(s, p), t, p, c.control,
                      rtol=1e-11, atol=1e-13)
        return case2_to_state(y, p)

    coarse, fine, exact = segments(mj(0.005)), segments(mj(0.0025)), segments(ref)
    for field in ("position", "velocity", "mass_position", "mass_velocity", "engine_volume"):
        a, b, c = (np.asarray(getattr(x, field)) for x in (coarse, fine, exact))
        scale = np.abs(c).max()
        bound = 2 * np.abs(a - b).max() + 1e-9 * scale   # the reference: rtol 1e-11, x100 over 4 s
        err = np.abs(a - c).max()
        assert err <= bound, (field, err, bound)


def test_bad_inputs_are_clear_errors():
    with pytest.raises(ValueError, match="buoyancy_engine"):
        GlideLQR(ROGUE.with_(buoyancy_engine=None), DIVE)
    with pytest.raises(ValueError, match="Q must be"):
        GlideLQR(ROGUE, DIVE, Q=np.ones(3))
    with pytest.raises(ValueError, match="force_limit"):
        GlideLQR(ROGUE, DIVE, force_limit=5.0)   # cannot even hold the mass (u0 = 18 N)
    with pytest.raises(ValueError, match="depth_top < depth_bottom"):
        SawtoothPilot(ROGUE, DIVE, CLIMB, 10.0, 2.0)
    with pytest.raises(ValueError, match="dive must be"):
        SawtoothPilot(ROGUE, CLIMB, CLIMB, 2.0, 10.0)


def test_pilot_switches_only_past_its_own_depth_in_each_phase():
    """Issue 18 item 15: top 2 m, bottom 5 m. Diving at 3 m (below the top, above the bottom)
    there is no switch; at 5.1 m it climbs; climbing at 3 m it stays; at 1.9 m it dives again.
    Catches a dive test against depth_top (``depth > depth_top``): that pilot climbs at 3 m."""
    pilot = SawtoothPilot(ROGUE, DIVE, CLIMB, depth_top=2.0, depth_bottom=5.0)
    at = lambda depth: DIVE.state(position=(0.0, 0.0, -depth))   # noqa: E731 (z up: depth = -z)
    for depth, phase in ((3.0, "dive"), (4.9, "dive"), (5.1, "climb"), (3.0, "climb"), (2.1, "climb"),
                         (1.9, "dive"), (3.0, "dive")):
        assert pilot.decide(at(depth)) == phase, (depth, pilot.switches)
    assert pilot.switches == [("climb", 5.1), ("dive", 1.9)]
