"""The callback's physics at single states: qacc, the augmented M, idempotence, derivatives.

Ground truth is the reference vector field of equations (2) (tests/mujoco_helpers.py), never
MuJoCo itself.
"""

import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from strategies import HYPOTHESIS_DEADLINE

from movingmass.mujoco import callback
from movingmass.mujoco import model as mjcf
from movingmass.mujoco.layout import VehicleLayout
from movingmass.params import VehicleParams
from movingmass.scenario import default_scenario

from mujoco_helpers import mj_to_state, reference_flow, reference_qacc
from strategies import vehicles


def _random_state(params, rng):
    from movingmass.state import State
    q = rng.normal(size=4)
    a = params.semi_axes
    return State(rng.normal(size=3), q / np.linalg.norm(q), rng.normal(size=3) * 0.5,
                 rng.normal(size=3) * 0.5, rng.uniform(-0.4, 0.4, 3) * a, rng.normal(size=3) * 0.2)


def _forward(m, s, u):
    d = mujoco.MjData(m)
    VehicleLayout(m).set_state(d, s)
    d.ctrl[:] = u
    with callback.installed():
        mujoco.mj_forward(m, d)
    return d


@settings(max_examples=15, deadline=HYPOTHESIS_DEADLINE, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(vehicles(full_theta=True), st.integers(0, 2**32 - 1))
def test_qacc_matches_equations_2_for_random_vehicles(params, seed):
    # Random triaxial hulls with a full 6x6 Theta, r_g != 0 and the centre of buoyancy off the
    # origin: every term of the callback (M + J^T Theta J, Kirchhoff/Munk, Jdot, buoyancy moment)
    # and every sign is exercised. Slider limits off: the random mass may sit outside the box.
    # MuJoCo accepts only physical inertias (principal moments obey A + B >= C); the strategy
    # draws any SPD matrix.
    moments = np.sort(np.linalg.eigvalsh(params.hull_inertia_cg - mjcf.EPS_INERTIA * np.eye(3)))
    assume(moments[0] + moments[1] >= moments[2])
    rng = np.random.default_rng(seed)
    s = _random_state(params, rng)
    u = rng.normal(size=3) * params.moving_mass * params.gravity
    m = mjcf.build_model(params, "callback", slider_limits=False)
    d = _forward(m, s, u)
    want = reference_qacc(params, s, u)
    # Both sides are a few dozen flops and one 9x9 solve: the solve's relative error is at most
    # ~cond(M) eps, the flops before it add a few dozen eps. The bound is derived from this
    # example's own M: 10 cond(M) eps |qacc| (cond ~1e3 here: ~2e-12 relative; measured errors
    # <= 0.3 cond(M) eps over 28 random vehicles), not a fixed 1e-9, which was 1e4 looser than
    # the ~1e-13 round-off it stated. Any wrong term (a missing Munk moment, a sign) is O(1).
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    scale = np.abs(want).max()
    bound = 10 * np.linalg.cond(M) * np.finfo(float).eps * scale
    np.testing.assert_allclose(d.qacc, want, rtol=0, atol=bound)


def test_augmented_mass_matrix_is_rigid_plus_jt_theta_j():
    params = VehicleParams(hull_centre=(0.01, -0.02, 0.05), hull_cg=(0.003, 0.0, -0.01))
    rng = np.random.default_rng(3)
    s = _random_state(params, rng)
    m_hydro = mjcf.build_model(params, "callback", slider_limits=False)
    hydro = _forward(m_hydro, s, np.zeros(3))
    m_plain = mjcf.build_model(params, hydro="none", slider_limits=False)
    plain = mujoco.MjData(m_plain)
    VehicleLayout(m_plain).set_state(plain, s)
    mujoco.mj_forward(m_plain, plain)
    full, rigid = np.zeros((9, 9)), np.zeros((9, 9))
    mujoco.mj_fullM(m_hydro, hydro, full)
    mujoco.mj_fullM(m_plain, plain, rigid)
    R = hydro.xmat[1].reshape(3, 3)
    J = np.zeros((6, 6))
    J[0:3, 3:6] = np.eye(3)   # Omega = qvel[3:6]
    J[3:6, 0:3] = R.T         # v = R^T qvel[0:3]
    want = rigid.copy()
    want[:6, :6] += J.T @ params.theta @ J
    np.testing.assert_allclose(full, want, rtol=0, atol=1e-12 * np.abs(want).max())
    # The rigid part is MuJoCo's own and the paper's: m_b + mbar on the translational diagonal.
    assert np.isclose(rigid[0, 0], params.hull_mass + params.moving_mass, rtol=1e-12)


def test_passive_stage_is_idempotent():
    # mj_forwardSkip(mjSTAGE_POS) re-runs the passive stage without rebuilding M (finite
    # differences do this): the callback must rebuild M before adding A, so repeated calls give
    # the very same numbers, not M + 2A.
    sc = default_scenario()
    m = mjcf.build_model(sc.vehicle, "callback")
    d = _forward(m, sc.initial, np.array([1.0, -2.0, 3.0]))
    qacc, M = d.qacc.copy(), d.M.copy()
    with callback.installed():
        for _ in range(3):
            mujoco.mj_forwardSkip(m, d, mujoco.mjtStage.mjSTAGE_POS, 0)
    np.testing.assert_array_equal(d.M, M)
    np.testing.assert_array_equal(d.qacc, qacc)


def _euler_step_from_reference(params, m, qpos, qvel, u, dt):
    """MuJoCo's semi-implicit Euler step built from the reference's accelerations:
    v' = v + dt a(q, v, u), q' = q (+) dt v'."""
    s = mj_to_state(qpos, qvel)
    a = reference_qacc(params, s, u)
    v1 = qvel + dt * a
    q1 = np.array(qpos, dtype=float)
    for i in range(q1.shape[0]):
        mujoco.mj_integratePos(m, q1[i], v1[i], dt)
    return q1, v1


def _fd_jacobian(step, m, qpos, qvel, u, eps):
    """Central differences of step(qpos (N,10), qvel (N,9), u (N,3)) in MuJoCo's tangent space."""
    nv, nu = m.nv, m.nu
    n = 2 * nv + nu
    qs, vs, us = [], [], []
    for sign in (1.0, -1.0):
        for j in range(n):
            dx = np.zeros(n)
            dx[j] = sign * eps
            q = qpos.copy()
            mujoco.mj_integratePos(m, q, dx[:nv], 1.0)
            qs.append(q)
            vs.append(qvel + dx[nv:2 * nv])
            us.append(u + dx[2 * nv:])
    q1, v1 = step(np.array(qs), np.array(vs), np.array(us))
    jac = np.zeros((2 * nv, n))
    for j in range(n):
        dq = np.zeros(nv)
        mujoco.mj_differentiatePos(m, dq, 1.0, q1[n + j], q1[j])
        jac[:nv, j] = dq / (2 * eps)
        jac[nv:, j] = (v1[j] - v1[n + j]) / (2 * eps)
    return jac[:, :2 * nv], jac[:, 2 * nv:]


@pytest.fixture(scope="module")
def transition():
    sc = default_scenario()
    params = sc.vehicle.with_(hull_centre=(0.004, -0.003, -0.05), hull_cg=(0.002, 0.001, 0.01))
    m = mjcf.build_model(params, "callback", integrator="Euler")
    d = mujoco.MjData(m)
    VehicleLayout(m).set_state(d, sc.initial)
    u = -np.asarray(sc.controller.K) * sc.initial.mass_position + np.array([1.0, -2.0, 3.0])
    d.ctrl[:] = u
    eps = 1e-6
    A = np.zeros((2 * m.nv, 2 * m.nv))
    B = np.zeros((2 * m.nv, m.nu))
    with callback.installed():
        mujoco.mjd_transitionFD(m, d, eps, True, A, B, None, None)
    return params, m, d.qpos.copy(), d.qvel.copy(), u, eps, A, B


def test_transition_fd_matches_reference_derivatives(transition):
    # mjd_transitionFD does not support RK4, so MuJoCo's step here is semi-implicit Euler; the
    # reference side is the same Euler formula on the accelerations of equations (2). Both sides
    # are central differences with eps = 1e-6: truncation eps^2 |f'''| ~ 1e-12 and round-off
    # ~1e-16 |x| / eps ~ 1e-10; 1e-7 absolute (entries of A are O(1), of B O(dt/mbar) ~ 1e-4)
    # is far above both and far below any modelling error (dt x a wrong term ~ 1e-3).
    params, m, qpos, qvel, u, eps, A, B = transition
    dt = m.opt.timestep
    A_ref, B_ref = _fd_jacobian(lambda q, v, uu: _euler_step_from_reference(params, m, q, v, uu, dt),
                                m, qpos, qvel, u, eps)
    np.testing.assert_allclose(A, A_ref, rtol=0, atol=1e-7)
    np.testing.assert_allclose(B, B_ref, rtol=1e-6, atol=1e-10)
    # Not trivial: the hydrodynamic terms change the derivatives by much more than the tolerance.
    m_none = mjcf.build_model(params, hydro="none", integrator="Euler")
    d_none = mujoco.MjData(m_none)
    d_none.qpos[:], d_none.qvel[:], d_none.ctrl[:] = qpos, qvel, u
    A_none = np.zeros_like(A)
    mujoco.mjd_transitionFD(m_none, d_none, eps, True, A_none, None, None, None)
    assert np.abs(A_none - A_ref).max() > 1e-4


def test_euler_transition_approximates_the_exact_flow(transition):
    # Sanity of the coordinates: the Jacobian of the exact one-step flow (fine RK4) differs
    # from MuJoCo's Euler Jacobian by O(dt^2) per entry (dt^2 = 1e-6 times squared rates of
    # the state's dynamics; measured 1.25e-5 at dt = 1 ms). The bound 1e-4 keeps 8x margin and
    # stays below what a wrong or missing term would cost (dt x O(1) = 1e-3, the old bound,
    # which could not have told them apart).
    params, m, qpos, qvel, u, eps, A, _ = transition
    dt = m.opt.timestep
    A_flow, _ = _fd_jacobian(lambda q, v, uu: reference_flow(params, q, v, uu, dt), m, qpos, qvel, u, eps)
    err = np.abs(A - A_flow).max()
    assert err < 1e-4, err
    assert np.abs(A - np.eye(2 * m.nv)).max() > 1e-3   # the step does move the state


def test_state_round_trip_and_free_joint_convention():
    # qvel[0:3] is the WORLD velocity of the body origin, qvel[3:6] the BODY angular velocity:
    # one MuJoCo step of pure kinematics (no forces: hydro off, gravity off) moves b by R v dt.
    params = VehicleParams()
    m = mjcf.build_model(params, hydro="none", slider_limits=False)
    m.opt.gravity[:] = 0
    rng = np.random.default_rng(7)
    s = _random_state(params, rng)
    s = s._replace(mass_velocity=np.zeros(3))
    d = mujoco.MjData(m)
    VehicleLayout(m).set_state(d, s)
    back = VehicleLayout(m).get_state(d)
    for a, b in zip(s, back):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-15 * max(1.0, np.abs(a).max()))
    mujoco.mj_forward(m, d)
    R = d.xmat[1].reshape(3, 3)
    np.testing.assert_allclose(d.qvel[0:3], R @ s.velocity, atol=1e-15)
    np.testing.assert_allclose(d.cvel[1][0:3], R @ s.angular_velocity, atol=1e-14)  # cvel: world axes


def test_velocity_terms_equal_mujocos_ellipsoid_fluid_model():
    # MuJoCo's ellipsoid fluid model (drag/lift off) applies exactly the Kirchhoff velocity terms
    # (Pi x Omega + P x v, P x Omega) of the geom-centred added mass, and no acceleration term.
    # Ours = those + Theta (0, Omega x v) (the Jdot term, which belongs with the acceleration
    # term MuJoCo leaves out) + buoyancy. With Theta taken from MuJoCo's own virtual mass and
    # inertia (its kappa quadrature differs from Lamb's closed form by ~1e-6), the rest must agree
    # to round-off, also with the centre of buoyancy off the origin.
    from movingmass.added_inertia import shift_added_inertia

    base = VehicleParams(hull_centre=(0.01, -0.02, 0.05), hull_cg=(0.0, 0.003, -0.01))
    m_fluid = mjcf.build_model(base, hydro="mujoco_fluid", slider_limits=False)
    fluid = m_fluid.geom_fluid[mujoco.mj_name2id(m_fluid, mujoco.mjtObj.mjOBJ_GEOM, "hull")]
    rho = base.fluid_density
    theta = shift_added_inertia(np.diag(rho * np.concatenate([fluid[9:12], fluid[6:9]])), base.hull_centre)
    p = base.with_(added_inertia=theta)
    rng = np.random.default_rng(11)
    for _ in range(3):
        s = _random_state(p, rng)
        df = mujoco.MjData(m_fluid)
        VehicleLayout(m_fluid).set_state(df, s)
        mujoco.mj_forward(m_fluid, df)           # callback NOT installed: MuJoCo's fluid only
        m_ours = mjcf.build_model(p, "callback", slider_limits=False)
        d = _forward(m_ours, s, np.zeros(3))
        R = d.xmat[1].reshape(3, 3)
        F = rho * p.volume * p.gravity * np.array([0.0, 0.0, 1.0])
        buoyancy = np.concatenate([F, np.cross(p.hull_centre, R.T @ F)])
        jd = p.theta[:, 3:] @ np.cross(s.angular_velocity, s.velocity)
        jdot = np.concatenate([R @ jd[3:], jd[:3]])
        ours = d.qfrc_passive[:6] - buoyancy - jdot
        scale = np.abs(df.qfrc_passive[:6]).max()
        np.testing.assert_allclose(ours, df.qfrc_passive[:6], rtol=0, atol=1e-12 * max(scale, 1.0))
        assert np.abs(jdot).max() > 1e-3 * scale   # the Jdot term is not negligible here
