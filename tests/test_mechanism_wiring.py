"""A vehicle read by its mechanism through VehicleLayout, check_model, simulate_mujoco and the
scenario (issue 17 item 1; docs/model.md "Internal mechanisms in MJCF")."""

import mujoco
import numpy as np
import pytest

from movingmass._paths import model_names
from movingmass.mujoco.layout import VehicleLayout, has_fixed_layout
from movingmass.mujoco.mechanism import read_mechanism, vehicle_params
from movingmass.mujoco.model import build_model, check_model, compile_spec, plugin_available, read_template
from movingmass.mujoco.simulate import simulate_mujoco_run
from movingmass.params import VehicleParams
from movingmass.scenario import default_scenario, parse_scenario

pytestmark = pytest.mark.skipif(not plugin_available(), reason="the fixtures carry the plugin instance")

from test_mechanism import FIXTURES  # noqa: E402

BATTERY = str(FIXTURES / "eccentric_battery.xml")


def _model(name="eccentric_battery"):
    return compile_spec(read_template(FIXTURES / f"{name}.xml"))


def test_todays_vehicles_keep_the_fixed_name_path():
    for name in model_names():
        m = build_model(None, "plugin", model=name) if name == "movingmass" else None
        if m is not None:
            assert has_fixed_layout(m) and VehicleLayout(m).mechanism is None
    assert not has_fixed_layout(_model()) and VehicleLayout(_model()).mechanism is not None


@pytest.mark.parametrize("name", ["eccentric_battery", "two_mass"])
def test_layout_internal_is_mechanism_arrays(name):
    """VehicleLayout.internal (a scratch MjData with the hull at the origin) against
    Mechanism.arrays (the hull where the state puts it, moving and turning): two computations of
    the same relative kinematics; round-off of positions ~1 m and velocities ~1 m/s: 1e-13."""
    m = _model(name)
    lay, mech = VehicleLayout(m), read_mechanism(m)
    rng = np.random.default_rng(3)
    d = mujoco.MjData(m)
    qpos, qvel, want = [], [], []
    for _ in range(5):
        d.qpos[:] = rng.uniform(-0.05, 0.05, m.nq)
        d.qpos[mech.qpos_free] = np.concatenate([rng.normal(size=3), rng.normal(size=4)])
        d.qpos[mech.qpos_free[3:]] /= np.linalg.norm(d.qpos[mech.qpos_free[3:]])
        d.qvel[:] = rng.normal(size=m.nv)
        mujoco.mj_forward(m, d)
        qpos.append(d.qpos.copy()), qvel.append(d.qvel.copy()), want.append(mech.arrays(m, d))
    got = lay.internal(np.array(qpos), np.array(qvel))
    assert set(got) == set(want[0])
    for key in got:
        np.testing.assert_allclose(got[key], np.array([w[key] for w in want]), rtol=0, atol=1e-13, err_msg=key)
    masses = np.array([b.mass for b in mech.moving])
    centre = sum(mm * got[f"internal/{b.name}/position"] for mm, b in zip(masses, mech.moving)) / masses.sum()
    np.testing.assert_allclose(lay.state(np.array(qpos), np.array(qvel)).mass_position, centre, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(lay.mass_of(np.array(qpos), np.array(qvel))[0],
                                  lay.state(np.array(qpos), np.array(qvel)).mass_position)
    # the hull leaves nothing: every moving body inside the ellipsoid, no joint at its end stop
    assert lay.hull_fill_of(np.array(qpos)).shape == (5,) and not lay.leaving_hull_of(np.array(qpos)).any()


def test_check_model_names_the_mismatched_summary_field():
    m = _model()
    params = vehicle_params(m)
    check_model(m, params, hydro="plugin")
    bad = VehicleParams(**{**params.to_dict(), "hull_mass": params.hull_mass + 1e-3})
    with pytest.raises(ValueError, match="hull_mass"):
        check_model(m, bad, hydro="plugin")
    with pytest.raises(ValueError, match="hydro='callback' but body 'hull' carries a plugin instance"):
        check_model(m, params, hydro="callback")


def test_check_model_holds_any_mechanism_to_its_engine_and_water_column():
    # One check for every vehicle read by its mechanism (the Seawing's single battery and this
    # fixture's battery + ballast alike): besides the summary's masses, every number of the
    # hull's hydrodynamics, the engine and the water column included. A model carrying a column
    # is summarised with it, and a column or an engine the model lacks is named.
    m = _model()
    params = vehicle_params(m)
    assert params.buoyancy_engine is None and params.density_profile is None
    column = [[0.0, 1024.0], [100.0, 1026.0]]
    with pytest.raises(ValueError, match="density_profile is absent, VehicleParams give one"):
        check_model(m, params.with_(density_profile=column), hydro="plugin")
    with pytest.raises(ValueError, match="compressibility"):
        check_model(m, params.with_(compressibility=1e-9), hydro="plugin")
    engine = {"position": [0.0, 0.0, 0.0], "volume_range": [-1e-4, 1e-4], "max_rate": 1e-6}
    with pytest.raises(ValueError, match="VehicleParams have a buoyancy engine"):
        check_model(m, params.with_(buoyancy_engine=engine), hydro="plugin")
    patched = build_model(params.with_(density_profile=column), "plugin", model=BATTERY)
    summary = vehicle_params(patched)
    np.testing.assert_array_equal(summary.density_profile, column)
    check_model(patched, summary, hydro="plugin")
    with pytest.raises(ValueError, match="density_profile is given, VehicleParams give none"):
        check_model(patched, params, hydro="plugin")


def test_check_model_refuses_surfaces_the_mechanism_s_mjcf_lacks():
    # build_model writes no params into a model read by its mechanism, so a surface that the
    # one-mass vehicle gives (the reference would fly it) but the MJCF lacks is refused, not
    # left out of the MuJoCo run.
    from movingmass.analysis.seawing import SCENARIO
    from movingmass.mujoco.model import MODELS_DIR
    from movingmass.scenario import load_scenario
    vehicle = load_scenario(SCENARIO).vehicle
    m = mujoco.MjModel.from_xml_path(str(MODELS_DIR / "seawing" / "seawing.xml"))
    check_model(m, vehicle, hydro="plugin")
    fin = vehicle.with_(surfaces=[{"name": "fin", "position": [-0.8, 0.0, 0.0], "K_L": 10.0}])
    with pytest.raises(ValueError, match=r"vehicle.surfaces\[0\] \('fin'\) is not a surface body"):
        check_model(m, fin, hydro="plugin")


def test_setpoint_table_merges_schedules_exactly_and_refuses_names():
    mech = read_mechanism(_model())
    ids, times, values = mech.setpoint_table({"pitch_servo": [[0.0, 0.0], [1.0, 0.1], [3.0, -0.1]],
                                              "roll_servo": [[0.5, 1.0], [2.5, -1.0]]})
    assert times.tolist() == [0.0, 0.5, 1.0, 2.5, 3.0]
    t = np.linspace(-1, 4, 101)
    merged = np.array([np.interp(t, times, values[:, k]) for k in range(2)])
    own = [np.interp(t, [0, 1, 3], [0, 0.1, -0.1]), np.interp(t, [0.5, 2.5], [1.0, -1.0])]
    np.testing.assert_allclose(merged, own, rtol=0, atol=1e-15)   # linear on linear: round-off
    with pytest.raises(ValueError, match=r"^sp\.battery: actuator 'pitch_servo' is already set"):
        mech.setpoint_table({"pitch_servo": 0.1, "battery": [0.1, 0.2]}, "sp")
    with pytest.raises(ValueError, match=r"^sp\.ballast: body 'ballast' has no actuators"):
        mech.setpoint_table({"ballast": 1.0}, "sp")
    with pytest.raises(ValueError, match=r"^sp\.battery must be 2 numbers"):
        mech.setpoint_table({"battery": 0.1}, "sp")


def test_schedule_acts_at_every_stage():
    """A schedule of equal rows is the constant set-point (the same ctrl at every stage: the
    trajectories agree exactly); a ramp differs from its zero-order hold ("hold" mode) by O(dt)."""
    m = _model()
    s0 = default_scenario().initial
    t = np.arange(0, 0.2001, 0.01)
    masses = {"battery": {"joints": [0.0, 0.0]}}
    run = lambda sp, mode="stage": simulate_mujoco_run(  # noqa: E731
        vehicle_params(m), s0, t, model=m, hydro="plugin", masses=masses, setpoints=sp, control_mode=mode)
    const = run({"pitch_servo": 0.05})
    rows = run({"pitch_servo": [[0.0, 0.05], [0.1, 0.05]]})
    np.testing.assert_array_equal(const.qpos, rows.qpos)
    ramp = {"pitch_servo": [[0.0, 0.0], [0.2, 0.1]]}
    stage, hold = run(ramp), run(ramp, "hold")
    gap = np.abs(stage.qpos - hold.qpos).max()
    assert 0 < gap < 1e-3   # the hold lags the ramp by ~dt/2: 0.5 m/s x 0.5 ms x the servo's gain < 1e-3 m


def test_simulate_without_params_checks_the_mechanism_against_its_own_summary():
    """params None: a mechanism template (or model) is checked against its MJCF's summary, not
    against VehicleParams() (today's vehicle), which would be a mismatch; the same run either way."""
    s0 = default_scenario().initial
    t = np.arange(0, 0.0101, 0.005)
    a = simulate_mujoco_run(None, s0, t, template=BATTERY, hydro="plugin").qpos
    b = simulate_mujoco_run(None, s0, t, model=_model(), hydro="plugin").qpos
    np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="model/params mismatch"):
        simulate_mujoco_run(VehicleParams(), s0, t, model=_model(), hydro="plugin")


def test_scenario_round_trip_and_refusals():
    data = {"model": BATTERY, "t_final": 1.0,
            "initial": {"masses": {"battery": {"joints": [0.1, 0.3], "joint_velocities": [0.0, 0.1]}}},
            "controller": {"setpoints": {"pitch_servo": [[0.0, 0.1], [1.0, 0.2]], "roll_servo": 0.3}}}
    sc = parse_scenario(data)
    assert sc.mechanism and sc.controller.type == "none"
    assert "vehicle" not in sc.to_dict() and "mass_position" not in sc.to_dict()["initial"]
    again = parse_scenario(sc.to_dict())
    assert again.to_dict() == sc.to_dict()
    assert again.vehicle.moving_mass == 8.0          # the battery (the ballast is fixed)
    # mass_position is the battery's centre of mass: 5 cm off the axis turned by 0.3 rad, 0.1 m along it
    np.testing.assert_allclose(sc.initial.mass_position, [0.05 * np.cos(0.3), 0.05 * np.sin(0.3), 0.1], atol=1e-15)
    with pytest.raises(ValueError, match=r"^scenario\.initial\.masses\.battery\.joints: 0\.5 is outside"):
        parse_scenario({**data, "initial": {"masses": {"battery": {"joints": [0.5, 0.0]}}}})
    with pytest.raises(ValueError, match=r"^scenario\.controller\.setpoints names the internal bodies"):
        parse_scenario({"controller": {"setpoints": {"u_x": 1.0}}})
    assert not default_scenario().mechanism and "setpoints" not in default_scenario().to_dict()["controller"]


def test_check_model_holds_the_seawing_engine_to_its_actuator_and_site():
    # The engine check is today's vehicles' one (_check_engine), on the actuator the Seawing's
    # hydrodynamics name ("pump") and its site: each number named.
    from movingmass.analysis.seawing import SCENARIO
    from movingmass.mujoco.model import MODELS_DIR
    from movingmass.scenario import load_scenario
    vehicle = load_scenario(SCENARIO).vehicle
    m = mujoco.MjModel.from_xml_path(str(MODELS_DIR / "seawing" / "seawing.xml"))
    engine = vehicle.buoyancy_engine
    for change, field in ((dict(position=[0.0, 0.0, 0.01]), r"site_pos\[engine\]"),
                          (dict(volume_range=[-4e-4, 5e-4]), r"actuator_actrange\[pump\]"),
                          (dict(max_rate=2e-5), r"actuator_ctrlrange\[pump\]")):
        bad = {"position": engine.position.tolist(), "volume_range": engine.volume_range.tolist(),
               "max_rate": engine.max_rate, **change}
        with pytest.raises(ValueError, match=field):
            check_model(m, vehicle.with_(buoyancy_engine=bad), hydro="plugin")
    with pytest.raises(ValueError, match="the model has a buoyancy engine 'pump', VehicleParams none"):
        check_model(m, vehicle.with_(buoyancy_engine=None), hydro="plugin")
