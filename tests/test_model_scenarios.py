"""Each folder of models/ against its own scenarios (issue 18, item 27).

A new folder copied from another one still passed the model test with the old vehicle's numbers
in its XML: nothing compared the file with the parameters that the folder's scenario
(renders/scenarios/*.json, field "model") gives. Here every scenario's vehicle is checked against
the MJCF of the folder it names (``check_model``: masses, CG, inertia, hull geometry, slides,
actuators, engine, every number of the plugin instance, and every control surface both ways:
``every_surface``), and every folder must have one.
"""

from __future__ import annotations

import json

import pytest

from movingmass.mujoco import plugin
from movingmass.mujoco.model import MODELS_DIR, check_model, model_names, slider_ranges
from movingmass._paths import data_dir
from movingmass.scenario import load_scenario

SCENARIOS = sorted(data_dir("scenarios").glob("*.json"))


def _folder(path) -> str:
    return json.loads(path.read_text()).get("model", "movingmass")


def test_every_model_folder_has_a_scenario():
    named = {_folder(p) for p in SCENARIOS}
    for name in model_names():
        assert name in named, f"models/{name} has no scenario in renders/scenarios/ naming it"


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_folder_mjcf_matches_its_scenario(path):
    if not plugin.load():
        pytest.skip(f"native plugin not available: {plugin.REASON}")
    import mujoco
    name = _folder(path)
    params = load_scenario(path).vehicle
    m = mujoco.MjModel.from_xml_path(str(MODELS_DIR / name / f"{name}.xml"))
    # Slide ranges: a folder may give its mechanism less travel than the hull allows (Slocum's
    # battery moves +-2.2 cm), never more; everything else must equal the scenario's numbers.
    check_model(m, params, hydro="plugin", slider_limits=False, every_surface=True)
    hull = slider_ranges(params)
    if mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "mass") < 0:
        # An eccentric battery (models/seawing): its slide along e1 stays inside the hull box.
        from movingmass.mujoco.battery import eccentric_battery
        lo, hi = eccentric_battery(m).slide_range
        assert hull[0][0] - 1e-12 <= lo < hi <= hull[0][1] + 1e-12, (lo, hi, hull[0])
        return
    for k, joint in enumerate(("mass_x", "mass_y", "mass_z")):
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)
        assert m.jnt_limited[j], joint
        lo, hi = m.jnt_range[j]
        assert hull[k][0] - 1e-12 <= lo < hi <= hull[k][1] + 1e-12, (joint, m.jnt_range[j], hull[k])


def test_a_folder_with_another_vehicles_numbers_fails():
    # The check must be able to fail: the glider's scenario against the paper vehicle's MJCF.
    if not plugin.load():
        pytest.skip(f"native plugin not available: {plugin.REASON}")
    import mujoco
    m = mujoco.MjModel.from_xml_path(str(MODELS_DIR / "movingmass" / "movingmass.xml"))
    with pytest.raises(ValueError, match="mismatch"):
        check_model(m, load_scenario(data_dir("scenarios") / "rogue_glide.json").vehicle,
                    hydro="plugin", slider_limits=False)


def test_a_scenario_without_its_folder_s_surface_fails():
    # slocum_g2.json's vehicle once listed no surfaces while models/slocum carries the rudder: the
    # reference flew a finless Slocum (1.5 mm from MuJoCo in 5 s from a 0.02 rad/s yaw rate) and
    # the check passed, a model being allowed surfaces of its own. Against its own folder it is
    # refused; a changed coefficient or point is refused too.
    if not plugin.load():
        pytest.skip(f"native plugin not available: {plugin.REASON}")
    import mujoco
    m = mujoco.MjModel.from_xml_path(str(MODELS_DIR / "slocum" / "slocum.xml"))
    vehicle = load_scenario(data_dir("scenarios") / "slocum_g2.json").vehicle
    check_model(m, vehicle, hydro="plugin", slider_limits=False, every_surface=True)
    finless = vehicle.with_(surfaces=[])
    check_model(m, finless, hydro="plugin", slider_limits=False)   # build_model's rule: may carry more
    with pytest.raises(ValueError, match=r"surface body 'rudder' of 'hull' is in no entry of vehicle.surfaces"):
        check_model(m, finless, hydro="plugin", slider_limits=False, every_surface=True)
    rudder = vehicle.surfaces[0].to_dict()
    for key, value in (("K_L", 40.0), ("position", [-0.7, 0.0, -0.16])):
        changed = vehicle.with_(surfaces=[{**rudder, key: value}])
        with pytest.raises(ValueError, match=r"vehicle.surfaces\[0\] \('rudder'\)"):
            check_model(m, changed, hydro="plugin", slider_limits=False, every_surface=True)


def test_slocum_battery_travel_is_its_mjcf_slide():
    """models/slocum's battery slides +-0.02159 m (slocum.xml's mass_x range, the README's
    m_battpos travel): the scenario's slide ranges, build_model's, and the scenario's refusal of a
    set-point past it all read that one number, not the hull box (+-0.433 m)."""
    import mujoco
    import numpy as np
    from movingmass.mujoco.model import build_model
    from movingmass.scenario import parse_scenario

    path = data_dir("scenarios") / "slocum_g2.json"
    sc = load_scenario(path)
    m = mujoco.MjModel.from_xml_path(str(MODELS_DIR / "slocum" / "slocum.xml"))
    own = m.jnt_range[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "mass_x")]
    assert own.tolist() == [-0.02159, 0.02159]
    np.testing.assert_array_equal(sc.slide_box[0], own)
    # mass_y, mass_z: the hull box as the XML prints it (16 digits: 4e-17 m narrower at most)
    np.testing.assert_allclose(sc.slide_box[1:], sc.vehicle.slider_box[1:], rtol=0, atol=1e-16)
    built = build_model(sc.vehicle, "none", model="slocum")
    np.testing.assert_array_equal(built.jnt_range[mujoco.mj_name2id(built, mujoco.mjtObj.mjOBJ_JOINT, "mass_x")], own)
    d = json.loads(path.read_text())
    d["controller"]["setpoint"] = [0.031, 0.0, 0.03]
    with pytest.raises(ValueError, match=r"scenario.controller.setpoint .* slide ranges"):
        parse_scenario(d)
