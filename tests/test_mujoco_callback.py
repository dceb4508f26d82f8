"""The process-global passive callback: scoping, chaining, install/uninstall, several vehicles."""

import mujoco
import numpy as np
import pytest

from movingmass.mujoco import callback
from movingmass.mujoco import model as mjcf
from movingmass.state import State
from movingmass.mujoco.layout import VehicleLayout
from movingmass.mujoco.simulate import simulate_mujoco
from movingmass.scenario import default_scenario

PENDULUM = """<mujoco><option timestep="0.002"/><worldbody><body pos="0 0 1">
  <joint name="hinge" type="hinge" axis="0 1 0" damping="0.1"/>
  <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/></body></worldbody></mujoco>"""


def _roll(m, d, n):
    for _ in range(n):
        mujoco.mj_step(m, d)
    return np.concatenate([d.qpos, d.qvel, d.M])


@pytest.fixture(autouse=True)
def _clean_slot():
    # Every test starts and must end with no passive callback installed by anyone.
    assert mujoco.get_mjcb_passive() is None
    yield
    assert not callback.is_installed()
    mujoco.set_mjcb_passive(None)


def _plain():
    m = mujoco.MjModel.from_xml_string(PENDULUM)
    d = mujoco.MjData(m)
    d.qpos[0] = 0.7
    return m, d


def test_plain_model_is_untouched_by_the_installed_callback():
    m, d = _plain()
    free = _roll(m, d, 300)
    m2, d2 = _plain()
    with callback.installed():
        # Interleave a hydro model so the callback is really active in the same process.
        mv = mjcf.build_model(hydro="callback")
        dv = mujoco.MjData(mv)
        mujoco.mj_resetDataKeyframe(mv, dv, 0)
        for _ in range(300):
            mujoco.mj_step(m2, d2)
            mujoco.mj_step(mv, dv)
        assert callback.hydro_vehicles(m2) == ()
        assert len(callback.hydro_vehicles(mv)) == 1
    np.testing.assert_array_equal(np.concatenate([d2.qpos, d2.qvel, d2.M]), free)


def test_vehicle_without_hydro_text_is_untouched():
    m = mjcf.build_model(hydro="none")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    free = _roll(m, d, 50)
    d2 = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d2, 0)
    with callback.installed():
        np.testing.assert_array_equal(_roll(m, d2, 50), free)


def test_previous_callback_keeps_working_and_is_restored():
    calls = []

    def other(m, d):
        calls.append(m.nv)
        d.qfrc_passive[0] += 1.0   # someone else's force on every model

    # Compile first: MuJoCo's Python bindings cannot compile while a Python callback is set.
    m, d = _plain()
    mv = mjcf.build_model(hydro="callback")
    dv = mujoco.MjData(mv)
    mujoco.set_mjcb_passive(other)
    try:
        mujoco.mj_forward(m, d)
        with_other = d.qacc.copy()
        with callback.installed():
            assert mujoco.get_mjcb_passive() is not other
            d2 = mujoco.MjData(m)
            d2.qpos[0] = 0.7
            mujoco.mj_forward(m, d2)
            np.testing.assert_array_equal(d2.qacc, with_other)   # still sees the other force
            n_before = len(calls)
            mujoco.mj_forward(mv, dv)
            assert len(calls) == n_before + 1   # chained for our models too
        assert mujoco.get_mjcb_passive() is other
    finally:
        mujoco.set_mjcb_passive(None)


def test_models_compile_through_mjcf_while_installed():
    with callback.installed():
        m = mjcf.build_model(hydro="callback")          # compile_spec suspends our callback
        assert callback.is_installed()
        with pytest.raises(ValueError, match="Python exception raised"):
            mujoco.MjModel.from_xml_string(PENDULUM)   # the bindings' limitation, documented
    assert mujoco.get_mjcb_passive() is None
    assert m.nu == 3


def test_install_nests_and_uninstall_balances():
    assert not callback.is_installed()
    callback.install()
    callback.install()
    assert callback.is_installed()
    callback.uninstall()
    assert callback.is_installed()
    callback.uninstall()
    assert not callback.is_installed() and mujoco.get_mjcb_passive() is None
    with pytest.raises(RuntimeError, match="without a matching install"):
        callback.uninstall()
    with pytest.raises(ZeroDivisionError):
        with callback.installed():
            1 / 0
    assert mujoco.get_mjcb_passive() is None   # restored on error too


def test_replaced_callback_is_left_in_place_with_a_warning():
    def theirs(m, d):
        pass

    callback.install()
    mujoco.set_mjcb_passive(theirs)
    with pytest.warns(RuntimeWarning, match="replaced by other code"):
        callback.uninstall()
    assert mujoco.get_mjcb_passive() is theirs
    mujoco.set_mjcb_passive(None)


def test_malformed_hydro_text_is_a_clear_error():
    spec = mjcf.build_spec(hydro="callback")
    spec.text("movingmass_hydro:hull").data = "density=1025;added_inertia=1 2 3"
    m = spec.compile()
    d = mujoco.MjData(m)
    with callback.installed():
        with pytest.raises(ValueError, match="added_inertia must have"):
            mujoco.mj_forward(m, d)
    spec = mjcf.build_spec(hydro="callback")
    spec.text("movingmass_hydro:hull").name = "movingmass_hydro:nobody"
    m = spec.compile()
    with callback.installed():
        with pytest.raises(ValueError, match="names body 'nobody'"):
            mujoco.mj_forward(m, mujoco.MjData(m))


def test_two_vehicles_in_one_model_each_match_their_own_single_model():
    sc = default_scenario()
    pa = sc.vehicle
    pb = sc.vehicle.with_(moving_mass=6.0, hull_centre=(0.0, 0.01, -0.03))
    spec = mjcf.build_multi_spec([("a/", pa, (0.0, 0.0, 0.0)), ("b/", pb, (3.0, 0.0, 0.0))])
    m = spec.compile()
    mjcf.check_model(m, pa, prefix="a/")
    mjcf.check_model(m, pb, prefix="b/")
    assert [v.name for v in callback.hydro_vehicles(m)] == ["a/hull", "b/hull"]
    d = mujoco.MjData(m)
    la, lb = VehicleLayout(m, "a/"), VehicleLayout(m, "b/")
    sa = sc.initial
    sb = sc.initial._replace(position=np.array([3.0, 0.0, 0.0]), angular_velocity=np.array([0.05, 0.0, -0.02]))
    la.set_state(d, sa)
    lb.set_state(d, sb)
    ka, kb = np.asarray(sc.controller.K), np.asarray(sc.controller.K) * 0.8
    n = 500
    with callback.installed():
        for _ in range(n):
            # Zero-order hold in both runs: identical control timing, so the runs are comparable.
            d.ctrl[la.actuators] = -ka * la.get_state(d).mass_position
            d.ctrl[lb.actuators] = -kb * lb.get_state(d).mass_position
            mujoco.mj_step(m, d)
    t = np.array([0.0, n * 1e-3])
    for params, s0, k, lay in ((pa, sa, ka, la), (pb, sb, kb, lb)):
        single = simulate_mujoco(params, s0, t, lambda tt, s, k=k: -k * s.mass_position, control_mode="hold")
        got = lay.get_state(d)
        # Block-diagonal M: the same arithmetic up to the order of the sparse operations
        # (round-off ~1e-16 per step, 500 steps).
        for a, b in zip(got, State(*(f[-1] for f in single))):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)


def test_threads_stepping_their_own_data_get_the_sequential_numbers():
    # mj_step releases the GIL; the callback then runs in several threads at once. Its scratch
    # arrays are per MjData, so each thread's run is bit-identical to a sequential one.
    import sys
    import threading

    m = mjcf.build_model(hydro="callback")
    starts = []
    for k in range(3):
        d = mujoco.MjData(m)
        VehicleLayout(m).set_state(d, default_scenario().initial._replace(angular_velocity=np.array([0.02 * k, 0.01, -0.03])))
        starts.append(d)

    def run(d, out, i):
        for _ in range(400):
            mujoco.mj_step(m, d)
        out[i] = np.concatenate([d.qpos, d.qvel])

    with callback.installed():
        seq = [None] * 3
        for i, d in enumerate(starts):
            run(_copy(m, d), seq, i)
        par = [None] * 3
        threads = [threading.Thread(target=run, args=(_copy(m, d), par, i)) for i, d in enumerate(starts)]
        interval = sys.getswitchinterval()
        sys.setswitchinterval(1e-6)   # switch threads as often as possible: interleave callbacks
        try:
            for th in threads:
                th.start()
            for th in threads:
                th.join()
        finally:
            sys.setswitchinterval(interval)
    for a, b in zip(seq, par):
        np.testing.assert_array_equal(a, b)


def _copy(m, d):
    out = mujoco.MjData(m)
    out.qpos[:], out.qvel[:] = d.qpos, d.qvel
    return out
