"""The native engine plugin movingmass.hydrodynamics (mjplugin/) against independent computations.

- a numpy implementation of docs/hydrodynamics.md written here (mass matrix and passive forces at
  random states), and the Python callback backend (movingmass.mujoco.callback): a twin model each;
- conservation of energy, linear and angular momentum of the free vehicle (no gravity), and the
  paper's equations (2) integrated by DOP853 (movingmass.reference.equations / integrate);
- "auto" configuration against movingmass.added_inertia's numbers; two vehicles in one model;
- idempotent passive stage; mj_copyData; mujoco.rollout and mujoco.batch with several threads,
  bit-identical to serial stepping; every bad configuration fails the compile with its message.

Tolerances: the plugin and its twins do the same arithmetic in different orders, so they agree to
round-off: a few ulp of the largest term that enters a number. 1e-12 relative to that scale leaves
a margin of ~100x over 30 operations at 2.2e-16 each.
"""

from __future__ import annotations

import copy
import os

import mujoco
import numpy as np
import pytest

from movingmass.mujoco import plugin as _plugin
from movingmass.added_inertia import ellipsoid_added_inertia, shift_added_inertia
from movingmass.params import VehicleParams
from test_plugin_models import explicit_config, model_xml, numbers, upper21, vehicle

ROUND_OFF = 1e-12  # relative agreement of two orderings of the same arithmetic (module docstring)


@pytest.fixture(scope="module", autouse=True)
def plugin_loaded():
    if os.environ.get(_plugin.DISABLE_ENV, "").strip() not in ("", "0"):
        pytest.skip(f"{_plugin.DISABLE_ENV} is set")
    if not _plugin.load():
        pytest.fail(f"the native plugin did not load: {_plugin.REASON}")


def compile_xml(xml: str) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(xml)


# Cases: the paper's vehicle; a hull off the body origin (Theta_12 coupling, buoyancy moment) with
# an off-centre CG; a triaxial hull with a full random positive definite added inertia.
def _random_theta(seed=3):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(6, 6))
    return a @ a.T * 5.0 + np.diag([1.0, 2.0, 3.0, 20.0, 30.0, 40.0])


CASES = {
    "paper": VehicleParams(),
    "offset": VehicleParams(hull_centre=(0.02, -0.01, 0.05), hull_cg=(0.01, 0.005, 0.03)),
    "full_theta": VehicleParams(semi_axes=(0.1, 0.2, 0.6), hull_cg=(0.0, 0.01, -0.02),
                                added_inertia=_random_theta()),
}


def random_state(m: mujoco.MjModel, d: mujoco.MjData, rng, dof: int = 0, qadr: int = 0) -> None:
    """A random hull pose and velocity, mass position and velocity (SI, O(1))."""
    d.qpos[:] = 0
    d.qvel[:] = 0
    for b in range(1, m.nbody):
        jnt = m.body_jntadr[b]
        if m.body_jntnum[b] == 1 and m.jnt_type[jnt] == mujoco.mjtJoint.mjJNT_FREE:
            a, v = m.jnt_qposadr[jnt], m.jnt_dofadr[jnt]
            q = rng.normal(size=4)
            d.qpos[a:a + 7] = np.concatenate([rng.normal(size=3), q / np.linalg.norm(q)])
            d.qvel[v:v + 6] = rng.normal(size=6) * np.array([0.5, 0.5, 0.5, 0.3, 0.3, 0.3])
    for j in range(m.njnt):
        if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE:
            d.qpos[m.jnt_qposadr[j]] = rng.uniform(-0.1, 0.1)
            d.qvel[m.jnt_dofadr[j]] = rng.normal() * 0.1


def full_m(m, d) -> np.ndarray:
    out = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, out)
    return out


def body_rotation(d, body) -> np.ndarray:
    return d.xmat[body].reshape(3, 3).copy()


# ----- numpy implementation of docs/hydrodynamics.md ------------------------------------------

def spec_added_mass(theta, R):
    """A = J^T Theta J (6x6 on the free joint's (lin, ang) dofs), J = [[0, I], [R^T, 0]]."""
    J = np.zeros((6, 6))
    J[0:3, 3:6] = np.eye(3)
    J[3:6, 0:3] = R.T
    return J.T @ theta @ J


def spec_force(theta, rho, volume, centre, gravity, R, qvel6):
    """Passive generalized force (6,) on (lin, ang): Kirchhoff/Munk, -Theta Jdot qdot, buoyancy."""
    omega, v = qvel6[3:6], R.T @ qvel6[0:3]
    mom = theta @ np.concatenate([omega, v])
    jdot = theta @ np.concatenate([np.zeros(3), np.cross(omega, v)])
    tau = np.cross(mom[:3], omega) + np.cross(mom[3:], v) + jdot[:3]
    f = np.cross(mom[3:], omega) + jdot[3:]
    fb = -rho * volume * np.asarray(gravity)
    return np.concatenate([R @ f + fb, tau + np.cross(centre, R.T @ fb)])


@pytest.mark.parametrize("case", sorted(CASES))
def test_plugin_matches_numpy_spec_at_random_states(case):
    p = CASES[case]
    mp = compile_xml(model_xml([vehicle(p)]))
    mb = compile_xml(model_xml([vehicle(p, hydro="none")]))
    dp, db = mujoco.MjData(mp), mujoco.MjData(mb)
    rng = np.random.default_rng(11)
    for _ in range(5):
        random_state(mp, dp, rng)
        db.qpos[:], db.qvel[:] = dp.qpos, dp.qvel
        dp.ctrl[:] = db.ctrl[:] = rng.normal(size=3)
        mujoco.mj_forward(mp, dp)
        mujoco.mj_forward(mb, db)
        R = body_rotation(dp, 1)
        want_m = full_m(mb, db)
        want_m[0:6, 0:6] += spec_added_mass(p.theta, R)
        scale_m = np.abs(want_m).max()
        np.testing.assert_allclose(full_m(mp, dp), want_m, rtol=0, atol=ROUND_OFF * scale_m)
        want_f = db.qfrc_passive.copy()
        want_f[0:6] += spec_force(p.theta, p.fluid_density, p.volume, p.hull_centre,
                                  mp.opt.gravity, R, dp.qvel[0:6])
        np.testing.assert_allclose(dp.qfrc_passive, want_f, rtol=0,
                                   atol=ROUND_OFF * np.abs(want_f).max())
        # and the dynamics: qacc = (M + A)^-1 (passive + actuator - bias); the solve amplifies the
        # round-off by cond(M + A) < 1e3 here (asserted), hence 1e3 x ROUND_OFF
        rhs = want_f + db.qfrc_actuator - db.qfrc_bias
        assert np.linalg.cond(want_m) < 1e3
        want_a = np.linalg.solve(want_m, rhs)
        np.testing.assert_allclose(dp.qacc, want_a, rtol=0,
                                   atol=1e3 * ROUND_OFF * np.abs(want_a).max())


@pytest.mark.parametrize("case", sorted(CASES))
def test_plugin_matches_python_callback_twin(case):
    callback = pytest.importorskip("movingmass.mujoco.callback")
    p = CASES[case]
    mp = compile_xml(model_xml([vehicle(p)]))
    mc = compile_xml(model_xml([vehicle(p, hydro="callback")]))
    dp, dc = mujoco.MjData(mp), mujoco.MjData(mc)
    rng = np.random.default_rng(5)
    with callback.installed():
        for _ in range(5):
            random_state(mp, dp, rng)
            dc.qpos[:], dc.qvel[:] = dp.qpos, dp.qvel
            dp.ctrl[:] = dc.ctrl[:] = rng.normal(size=3)
            mujoco.mj_forward(mp, dp)
            mujoco.mj_forward(mc, dc)
            for name, a, b in (("M", full_m(mp, dp), full_m(mc, dc)),
                               ("qfrc_passive", dp.qfrc_passive, dc.qfrc_passive),
                               ("qacc", dp.qacc, dc.qacc)):
                # qacc: the solve amplifies the round-off by cond(M + A) < 1e3 (see above)
                tol = (1e3 if name == "qacc" else 1.0) * ROUND_OFF * np.abs(b).max()
                np.testing.assert_allclose(a, b, rtol=0, atol=tol, err_msg=name)


def test_plugin_matches_callback_over_a_trajectory():
    """20 RK4 steps of the paper's vehicle under a control: plugin and callback stay within
    round-off (a few steps of a smooth flow amplify differences by ~1, not exponentially)."""
    callback = pytest.importorskip("movingmass.mujoco.callback")
    p = CASES["offset"]
    mp = compile_xml(model_xml([vehicle(p)]))
    mc = compile_xml(model_xml([vehicle(p, hydro="callback")]))
    dp, dc = mujoco.MjData(mp), mujoco.MjData(mc)
    random_state(mp, dp, np.random.default_rng(2))
    dc.qpos[:], dc.qvel[:] = dp.qpos, dp.qvel
    dp.ctrl[:] = dc.ctrl[:] = (1.0, -2.0, 3.0)
    with callback.installed():
        for _ in range(20):
            mujoco.mj_step(mp, dp)
            mujoco.mj_step(mc, dc)
    np.testing.assert_allclose(dp.qpos, dc.qpos, rtol=0, atol=1e-12)
    np.testing.assert_allclose(dp.qvel, dc.qvel, rtol=0, atol=1e-12)


# ----- physics: conservation laws and the paper's equations ----------------------------------

def test_free_vehicle_conserves_energy_and_momenta():
    """No gravity, no control: the vehicle + fluid conserve kinetic energy qdot.(M+A).qdot/2,
    world linear momentum p = [(M+A) qdot]_lin and world angular momentum about the world origin
    b x p + R [(M+A) qdot]_ang (Kirchhoff). Wrong J-dot or Munk terms break them at O(1).
    RK4 at dt = 1 ms over 1 s: global error ~ (omega dt)^4 omega T with omega < 3 rad/s, i.e.
    < 3e-10 relative; bound 1e-8."""
    p = CASES["offset"]
    m = compile_xml(model_xml([vehicle(p)], gravity=0.0, integrator="RK4", timestep=1e-3))
    d = mujoco.MjData(m)
    random_state(m, d, np.random.default_rng(8))

    def invariants():
        mujoco.mj_forward(m, d)
        gm = full_m(m, d) @ d.qvel
        R = body_rotation(d, 1)
        lin = gm[0:3]
        ang = np.cross(d.qpos[0:3], lin) + R @ gm[3:6]
        return 0.5 * d.qvel @ gm, lin, ang

    e0, p0, h0 = invariants()
    for _ in range(1000):
        mujoco.mj_step(m, d)
    e1, p1, h1 = invariants()
    assert abs(e1 - e0) <= 1e-8 * e0
    np.testing.assert_allclose(p1, p0, rtol=0, atol=1e-8 * np.linalg.norm(p0))
    np.testing.assert_allclose(h1, h0, rtol=0, atol=1e-8 * np.linalg.norm(h0))


def _paper_gap(dt: float, t_final: float = 2.0) -> tuple[float, float]:
    """(max |error| of hull position, quaternion and mass position at t_final [m or 1], max |r|)
    of the plugin model stepped by RK4 at dt against equations (2) by DOP853 (rtol=atol=1e-12)."""
    from movingmass.reference.equations import case1_rhs, case1_to_state, state_to_case1
    from movingmass.state import State
    from movingmass.reference.integrate import reference

    p = CASES["offset"]
    m = compile_xml(model_xml([vehicle(p)], integrator="RK4", timestep=dt))
    d = mujoco.MjData(m)
    random_state(m, d, np.random.default_rng(4))
    d.qpos[0:3] = 0
    mujoco.mj_forward(m, d)
    R = body_rotation(d, 1)
    s0 = State(position=d.qpos[0:3].copy(), quaternion=d.qpos[3:7].copy(),
               angular_velocity=d.qvel[3:6].copy(), velocity=R.T @ d.qvel[0:3],
               mass_position=d.qpos[7:10].copy(), mass_velocity=d.qvel[6:9].copy())
    arrays = p.arrays()
    y = reference(case1_rhs, state_to_case1(s0, arrays), np.array([0.0, t_final]), arrays)
    ref = case1_to_state(y[-1], arrays)
    for _ in range(int(round(t_final / dt))):
        mujoco.mj_step(m, d)
    q = d.qpos[3:7] * np.sign(d.qpos[3:7] @ ref.quaternion)  # q and -q are the same rotation
    err = max(np.abs(d.qpos[0:3] - ref.position).max(), np.abs(q - ref.quaternion).max(),
              np.abs(d.qpos[7:10] - ref.mass_position).max())
    return err, max(1.0, np.abs(d.qpos[7:10]).max(), np.abs(d.qpos[0:3]).max())


def test_plugin_follows_the_papers_equations():
    """The MuJoCo model with the plugin against equations (2) (Case 1, movingmass.reference.equations)
    integrated by DOP853 from the same state over 2 s, zero control (the mass slides freely and
    falls ~20 m through the hull: a large, fast motion). The gap must be RK4's discretization
    error: it shrinks by 2^4 = 16 when dt halves (asserted > 10), and at dt = 1 ms it is below
    1e-10 of the motion's scale (measured 5.7e-11: the SPEC's prototype met 1e-10 m over 20 s
    at its smaller scale). A wrong term would leave a gap that does not shrink with dt."""
    coarse, _ = _paper_gap(2e-3)
    fine, scale = _paper_gap(1e-3)
    assert coarse / fine > 10.0
    assert fine <= 1e-10 * scale


# ----- configuration: "auto" and explicit numbers ------------------------------------------

def _quat_to_mat(q):
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, np.asarray(q, dtype=float) / np.linalg.norm(q))
    return out.reshape(3, 3)


AUTO_SHAPES = [
    # semi-axes [m], geom pos [m], geom quat (w x y z)
    ((0.15, 0.15, 0.75), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)),    # the paper's prolate spheroid
    ((0.2, 0.2, 0.2), (0.01, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)),      # sphere: Theta_11 = 0
    ((0.4, 0.4, 0.1), (0.0, 0.02, -0.03), (1.0, 0.0, 0.0, 0.0)),    # oblate spheroid
    ((0.1, 0.2, 0.5), (0.03, -0.02, 0.05), (0.9, 0.1, -0.3, 0.2)),  # triaxial, moved and turned
    ((0.01, 0.02, 1.0), (0.0, 0.0, 0.1), (0.7, 0.0, 0.7, 0.0)),     # slender (1:100)
]


@pytest.mark.parametrize("axes,pos,quat", AUTO_SHAPES)
def test_auto_config_equals_movingmass_hydro(axes, pos, quat):
    """density only: V, c and Theta from the ellipsoid geom equal movingmass.added_inertia's (Carlson R_D
    and the pair integral in C against scipy's elliprd and quad at epsrel 1e-13: 1e-12)."""
    p = VehicleParams(semi_axes=axes, hull_centre=pos, moving_mass=0.05)  # slender: m = 0.86 kg
    rot = _quat_to_mat(quat)
    geom = (f'<geom type="ellipsoid" size="{numbers(axes)}" pos="{numbers(pos)}" '
            f'quat="{numbers(quat)}" contype="0" conaffinity="0"/>')
    cfg = {"density": repr(p.fluid_density)}
    ma = compile_xml(model_xml([vehicle(p, config=cfg, geoms=geom)], gravity=9.81))
    mb = compile_xml(model_xml([vehicle(p, hydro="none", geoms=geom)], gravity=9.81))
    da, db = mujoco.MjData(ma), mujoco.MjData(mb)
    da.qpos[3:7] = db.qpos[3:7] = (1, 0, 0, 0)  # R = I: the added block is Theta itself
    mujoco.mj_forward(ma, da)
    mujoco.mj_forward(mb, db)
    block = (full_m(ma, da) - full_m(mb, db))[0:6, 0:6]
    perm = [3, 4, 5, 0, 1, 2]  # (lin, ang) dofs -> (Omega, v)
    got = block[np.ix_(perm, perm)]
    want = shift_added_inertia(ellipsoid_added_inertia(axes, p.fluid_density), pos, rot)
    # entry by entry to 1e-12 relative; absolute slack: the shift's products mix entries (a few
    # ulp of max|Theta|, 1e-14) and the subtraction of M_bare costs an ulp of max|M_bare| (1e-15)
    slack = 1e-14 * np.abs(want).max() + 1e-15 * np.abs(full_m(mb, db)).max()
    np.testing.assert_allclose(got, want, rtol=ROUND_OFF, atol=slack)
    # buoyancy rho V g at the geom centre (at rest: the only passive force)
    fb = p.fluid_density * p.volume * 9.81
    np.testing.assert_allclose(da.qfrc_passive[0:3], [0, 0, fb], rtol=0, atol=ROUND_OFF * fb)
    np.testing.assert_allclose(da.qfrc_passive[3:6], np.cross(pos, [0, 0, fb]), rtol=0,
                               atol=ROUND_OFF * fb)


def test_36_numbers_equal_21_numbers():
    p = CASES["full_theta"]
    cfg21 = explicit_config(p)
    cfg36 = dict(cfg21, added_inertia=numbers(p.theta))
    d = []
    for cfg in (cfg21, cfg36):
        m = compile_xml(model_xml([vehicle(p, config=cfg)]))
        dd = mujoco.MjData(m)
        random_state(m, dd, np.random.default_rng(1))
        mujoco.mj_forward(m, dd)
        d.append((full_m(m, dd), dd.qfrc_passive.copy()))
    np.testing.assert_array_equal(d[0][0], d[1][0])
    np.testing.assert_array_equal(d[0][1], d[1][1])


def test_buoyancy_follows_the_gravity_flag():
    """Buoyancy rho V g is the fluid's reaction to gravity: with <flag gravity="disable"/> MuJoCo
    drops the weights, and the plugin drops buoyancy (at rest nothing else acts)."""
    p = CASES["offset"]
    xml = model_xml([vehicle(p)])
    for flag, want in (("enable", p.displaced_mass * p.gravity), ("disable", 0.0)):
        m = compile_xml(xml.replace("<extension>", f'<option><flag gravity="{flag}"/></option>'
                                                    "<extension>", 1))
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(d.qfrc_passive[2], want, rtol=ROUND_OFF, atol=0)


def test_callback_twin_follows_the_gravity_flag_and_live_gravity():
    """The callback reads gravity each step like the plugin: both drop buoyancy with gravity
    disabled and follow a changed opt.gravity without recompiling."""
    callback = pytest.importorskip("movingmass.mujoco.callback")
    p = CASES["offset"]
    off = '<option><flag gravity="disable"/></option><extension>'
    for xml_p, xml_c in ((model_xml([vehicle(p)]), model_xml([vehicle(p, hydro="callback")])),):
        for variant in ("enable", "disable", "changed"):
            src_p, src_c = xml_p, xml_c
            if variant == "disable":
                src_p = src_p.replace("<extension>", off, 1)
                src_c = src_c.replace("<extension>", off, 1) if "<extension>" in src_c else \
                    src_c.replace("<worldbody>", '<option><flag gravity="disable"/></option><worldbody>', 1)
            mp, mc = compile_xml(src_p), compile_xml(src_c)
            if variant == "changed":
                mp.opt.gravity[:] = mc.opt.gravity[:] = (0.5, 0.0, -3.0)
            dp, dc = mujoco.MjData(mp), mujoco.MjData(mc)
            random_state(mp, dp, np.random.default_rng(2))
            dc.qpos[:], dc.qvel[:] = dp.qpos, dp.qvel
            with callback.installed():
                mujoco.mj_forward(mp, dp)
                mujoco.mj_forward(mc, dc)
            np.testing.assert_allclose(dp.qfrc_passive, dc.qfrc_passive, rtol=0,
                                       atol=ROUND_OFF * np.abs(dc.qfrc_passive).max(), err_msg=variant)


# ----- several vehicles, idempotency, copies, threads ---------------------------------------

def test_two_vehicles_in_one_model():
    """Each vehicle's block gets its own augmentation (neither wipes the other's) and no cross
    coupling; each moves as if alone."""
    pa, pb = CASES["offset"], CASES["full_theta"]
    two = compile_xml(model_xml([vehicle(pa, "a", pos=(0, 0, 0)),
                                 vehicle(pb, "b", pos=(3, 0, 0))]))
    assert two.nplugin == 2
    alone = [compile_xml(model_xml([vehicle(pa, "a")])), compile_xml(model_xml([vehicle(pb, "b")]))]
    bare = compile_xml(model_xml([vehicle(pa, "a", hydro="none"), vehicle(pb, "b", hydro="none")]))
    d2, dbare = mujoco.MjData(two), mujoco.MjData(bare)
    rng = np.random.default_rng(9)
    random_state(two, d2, rng)
    dbare.qpos[:], dbare.qvel[:] = d2.qpos, d2.qvel
    mujoco.mj_forward(two, d2)
    mujoco.mj_forward(bare, dbare)
    want = full_m(bare, dbare)
    for params, body in ((pa, 1), (pb, 3)):
        dof = two.jnt_dofadr[two.body_jntadr[body]]
        want[dof:dof + 6, dof:dof + 6] += spec_added_mass(params.theta, body_rotation(d2, body))
    np.testing.assert_allclose(full_m(two, d2), want, rtol=0, atol=ROUND_OFF * np.abs(want).max())
    for k, m1 in enumerate(alone):
        d1 = mujoco.MjData(m1)
        d1.qpos[:] = d2.qpos[7 * k + 3 * k: 7 * k + 3 * k + 10]
        d1.qvel[:] = d2.qvel[9 * k: 9 * k + 9]
        mujoco.mj_forward(m1, d1)
        np.testing.assert_allclose(d2.qacc[9 * k: 9 * k + 9], d1.qacc, rtol=0,
                                   atol=1e3 * ROUND_OFF * np.abs(d1.qacc).max())


def test_passive_stage_is_idempotent():
    """Re-running the passive stage without the position stage (mj_forwardSkip(mjSTAGE_POS), as
    finite differences do) gives bit-identical M and qacc: M is rebuilt, never added twice (the
    first pass added the block to the rigid M of mj_fwdPosition without rebuilding it)."""
    m = compile_xml(model_xml([vehicle(CASES["offset"])]))
    d = mujoco.MjData(m)
    random_state(m, d, np.random.default_rng(6))
    mujoco.mj_forward(m, d)
    m0, a0 = full_m(m, d), d.qacc.copy()
    for _ in range(3):
        mujoco.mj_forwardSkip(m, d, mujoco.mjtStage.mjSTAGE_POS, 0)
        np.testing.assert_array_equal(full_m(m, d), m0)
        np.testing.assert_array_equal(d.qacc, a0)


@pytest.mark.parametrize("integrator", ["RK4", "implicitfast"])
def test_rigid_and_augmented_entry_agree_bit_for_bit_with_active_limits(integrator):
    """In mj_forward the plugin finds M still rigid (mj_fwdPosition built it) and adds the block
    to it; in mj_forwardSkip(mjSTAGE_POS) it finds M augmented, by the trace of the free joint's
    linear block, and rebuilds it first. Both give the same M, factor, constraint forces and qacc
    bit for bit, here with the mass pushed past its slider limits (active limit rows)."""
    from movingmass.mujoco.model import build_model

    m = build_model(CASES["offset"], "plugin", integrator=integrator)
    d = mujoco.MjData(m)
    random_state(m, d, np.random.default_rng(21))
    d.qpos[7:10] = (0.2, -0.2, 0.5)  # beyond every slider's range (|r_i| <= a_i / sqrt(3))
    mujoco.mj_forward(m, d)
    assert d.nefc >= 3
    want = [d.M.copy(), d.qLD.copy(), d.efc_force.copy(), d.qacc.copy()]
    for _ in range(2):
        mujoco.mj_forwardSkip(m, d, mujoco.mjtStage.mjSTAGE_POS, 0)
        for a, b in zip([d.M, d.qLD, d.efc_force, d.qacc], want):
            np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("t22", [0.0, 1e-12])
def test_hull_without_translational_added_mass_rebuilds_every_time(t22):
    """With tr(Theta22) too small to tell a rigid M from an augmented one (0, or 1e-12 kg against
    the allowance of 1e-9 of the trace, ~2e-7 kg) the plugin always rebuilds M: re-running the
    passive stage must not add the rotational block T11 a second time."""
    theta = np.diag([1.0, 2.0, 3.0, t22, t22, t22])
    p = CASES["paper"]
    mp = compile_xml(model_xml([vehicle(p, config=dict(explicit_config(p),
                                                       added_inertia=numbers(upper21(theta))))]))
    mb = compile_xml(model_xml([vehicle(p, hydro="none")]))
    dp, db = mujoco.MjData(mp), mujoco.MjData(mb)
    random_state(mp, dp, np.random.default_rng(8))
    db.qpos[:], db.qvel[:] = dp.qpos, dp.qvel
    mujoco.mj_forward(mb, db)
    want = full_m(mb, db)
    for k in range(3):
        if k == 0:
            mujoco.mj_forward(mp, dp)
            want[0:6, 0:6] += spec_added_mass(theta, body_rotation(dp, 1))
        else:
            mujoco.mj_forwardSkip(mp, dp, mujoco.mjtStage.mjSTAGE_POS, 0)
        np.testing.assert_allclose(full_m(mp, dp), want, rtol=0,
                                   atol=ROUND_OFF * np.abs(want).max())


def test_copied_data_steps_identically():
    m = compile_xml(model_xml([vehicle(CASES["offset"])]))
    d = mujoco.MjData(m)
    random_state(m, d, np.random.default_rng(7))
    d2 = copy.copy(d)
    for _ in range(10):
        mujoco.mj_step(m, d)
        mujoco.mj_step(m, d2)
    np.testing.assert_array_equal(d.qpos, d2.qpos)
    del d2  # frees the copy's plugin data; the original must stay valid
    mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos))


def _initial_states(m, n, seed=12):
    d = mujoco.MjData(m)
    rng = np.random.default_rng(seed)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    out = np.zeros((n, mujoco.mj_stateSize(m, spec)))
    for i in range(n):
        random_state(m, d, rng)
        mujoco.mj_getState(m, d, out[i], spec)
    return out


def _serial(m, states, nstep, ctrl):
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    d = mujoco.MjData(m)
    out = np.zeros((len(states), nstep, states.shape[1]))
    for i, s in enumerate(states):
        mujoco.mj_setState(m, d, s, spec)
        d.ctrl[:] = ctrl[i]
        for k in range(nstep):
            mujoco.mj_step(m, d)
            mujoco.mj_getState(m, d, out[i, k], spec)
    return out


@pytest.mark.parametrize("integrator", ["RK4", "implicitfast"])
def test_rollout_threads_bit_identical_to_serial(integrator):
    from mujoco import rollout

    m = compile_xml(model_xml([vehicle(CASES["offset"])], integrator=integrator))
    n, nstep = 8, 50
    states = _initial_states(m, n)
    ctrl = np.random.default_rng(3).normal(size=(n, m.nu))
    want = _serial(m, states, nstep, ctrl)
    for nthread in (1, 4):
        with rollout.Rollout(nthread=nthread) as r:
            datas = [mujoco.MjData(m) for _ in range(max(nthread, 1))]
            got, _ = r.rollout(m, datas, states, np.repeat(ctrl[:, None, :], nstep, axis=1))
        np.testing.assert_array_equal(got, want, err_msg=f"nthread={nthread}")


def test_batch_threads_bit_identical_to_serial():
    batch_mod = pytest.importorskip("mujoco.batch")
    m = compile_xml(model_xml([vehicle(CASES["offset"])]))
    n, nstep = 8, 50
    states = _initial_states(m, n)
    ctrl = np.random.default_rng(4).normal(size=(n, m.nu))
    want = _serial(m, states, nstep, ctrl)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    for nthread in (1, 4):
        b = batch_mod.Batch(m, nsim=n, nthread=nthread)
        d = mujoco.MjData(m)
        for i in range(n):  # load each simulation's state through its bound fields
            mujoco.mj_setState(m, d, states[i], spec)
            b.qpos[i], b.qvel[i], b.time[i] = d.qpos, d.qvel, d.time
        b.ctrl[:] = ctrl
        got = b.rollout(nstep, record=(spec,))[spec]
        np.testing.assert_array_equal(got, want, err_msg=f"nthread={nthread}")


# ----- bad configurations: each is a compile error naming the problem -------------------------

P = CASES["paper"]
_BOX = '<geom type="box" size="0.1 0.1 0.5" contype="0" conaffinity="0"/>'
_ELL = '<geom type="ellipsoid" size="0.1 0.1 0.5" contype="0" conaffinity="0"/>'


def _cfg(**changes):
    out = explicit_config(P)
    out.update(changes)
    return out


BAD = {
    "missing density": (dict(config=_cfg(density=None)), "density is required"),
    "unknown key": (dict(config=_cfg(colour="red")), "unrecognized attribute 'plugin:colour'"),
    "density not a number": (dict(config=_cfg(density="water")),
                             'density must be one positive number .* got "water"'),
    "density zero": (dict(config=_cfg(density="0")), "density must be one positive number"),
    "density negative": (dict(config=_cfg(density="-1025")), "density must be one positive"),
    "density two numbers": (dict(config=_cfg(density="1025 1")), "density must be one positive"),
    "density nan": (dict(config=_cfg(density="nan")), "density must be one positive"),
    "volume zero": (dict(config=_cfg(volume="0")), "volume must be one positive number"),
    "volume negative": (dict(config=_cfg(volume="-0.1")), "volume must be one positive number"),
    "volume not a number": (dict(config=_cfg(volume="big")), 'volume must be .* got "big"'),
    "centre wrong count": (dict(config=_cfg(centre="0 0")), "centre must be 3 numbers"),
    "centre not numbers": (dict(config=_cfg(centre="a b c")), "centre must be 3 numbers"),
    "added inertia wrong count": (dict(config=_cfg(added_inertia=numbers(np.ones(20)))),
                                  "added_inertia must have 21 numbers .* got 20"),
    "added inertia not numbers": (dict(config=_cfg(added_inertia="1 2 x")),
                                  "added_inertia must be numbers"),
    "added inertia not symmetric": (
        dict(config=_cfg(added_inertia=numbers(P.theta + np.triu(np.ones((6, 6)), 1))),),
        r"added_inertia must be symmetric, but entry \(0, 1\)"),
    "added inertia indefinite": (
        dict(config=_cfg(added_inertia=numbers(upper21(np.diag([1, 1, 1, 1, 1, -1.0]))))),
        "added_inertia must be positive semi-definite, but its smallest eigenvalue is -1"),
    "auto without ellipsoid": (dict(config={"density": "1025"}, geoms=_BOX),
                               'volume="auto" needs exactly one ellipsoid geom .* found 0'),
    "auto with two ellipsoids": (dict(config={"density": "1025"}, geoms=_ELL + _ELL),
                                 'volume="auto" needs exactly one ellipsoid geom .* found 2'),
    "auto added inertia without ellipsoid": (
        dict(config=_cfg(added_inertia="auto"), geoms=_BOX),
        'added_inertia="auto" needs exactly one ellipsoid geom'),
    "hinge joint": (dict(joint="hinge"), "must be a child of the world with a free joint"),
    "no joint": (dict(joint="none"), "must be a child of the world with a free joint"),
    "not on a body": (dict(attach=False), "must be instanced on a body"),
    "simple body": (dict(with_mass=False), "stores this body's mass matrix as diagonal"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_config_is_a_compile_error_with_its_message(case):
    kwargs, message = BAD[case]
    xml = model_xml([vehicle(P, **kwargs)])
    with pytest.raises(ValueError, match=message):
        compile_xml(xml)


def test_nested_body_is_refused():
    """The free joint's linear dofs must be world velocities: the hull's parent is the world."""
    xml = model_xml([vehicle(P)], wrap=lambda b: f'<body name="carrier" pos="0 0 1">{b}</body>')
    with pytest.raises(ValueError, match="free joint can only be used on top level"):  # MuJoCo's
        compile_xml(xml)


# ----- the project's cross-validation cases, through the project's model builder -------------

def test_plugin_matches_callback_on_the_cross_validation_cases():
    """movingmass.mujoco.model.build_model(hydro="plugin") against hydro="callback" on every case of
    movingmass.analysis.validation, 1 s of RK4 at 1 ms under each case's control (the first 1000 steps
    of the 20 s validation runs, enough to exercise every term: the attitude, rate and mass
    perturbations all act from t = 0). Both backends do the same arithmetic in different
    orders: per-step round-off ~1e-15 of O(1) states, accumulated over 1000 steps of a
    non-chaotic flow, stays below 1e-12 (bound)."""
    validation = pytest.importorskip("movingmass.analysis.validation")
    import dataclasses

    for case in validation.cases():
        short = dataclasses.replace(case, t_final=1.0)
        plug = validation.run_case(short, hydro="plugin")
        call = validation.run_case(short, hydro="callback")
        errors = validation.max_errors(call, plug)
        assert max(errors.values()) <= 1e-12, (case.name, errors)
