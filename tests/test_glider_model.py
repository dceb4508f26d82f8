"""models/glider (ROGUE, Leonard & Graver 2001): the MJCF against its scenario, and the glide in MuJoCo.

* build_model(scenario.vehicle, "plugin", model="glider") reproduces glider.xml's numbers (every
  physical number, the plugin's configuration included), and load_model checks the file against
  the same VehicleParams;
* the keyframe ``glide`` is the steady glide that movingmass.analysis.glide predicts;
* MuJoCo started on that glide under the scenario's controller stays on it, and from a nearby
  start converges to it.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from movingmass._paths import data_dir
from movingmass.analysis.glide import glide_quaternion, steady_glide
from movingmass.mujoco import plugin
from movingmass.mujoco.hydro import HydroDescription
from movingmass.mujoco.model import MODELS_DIR, build_model, load_model
from movingmass.scenario import load_scenario

pytestmark = pytest.mark.skipif(not plugin.load(), reason=f"native plugin not available: {plugin.REASON}")

GLIDER_XML = MODELS_DIR / "glider" / "glider.xml"
SCENARIO = data_dir("scenarios") / "rogue_glide.json"


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(SCENARIO)


def _hydro(m):
    return HydroDescription.from_model(m, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hull"))


def test_build_model_reproduces_glider_xml(scenario):
    built = build_model(scenario.vehicle, "plugin", model="glider")
    shipped = load_model(GLIDER_XML, scenario.vehicle, hydro="plugin")   # check_model: a mismatch raises
    for field in ("body_mass", "body_ipos", "body_inertia", "body_iquat", "jnt_type", "jnt_axis", "jnt_range",
                  "geom_size", "geom_type", "site_pos", "actuator_trntype", "actuator_dyntype",
                  "actuator_gaintype", "actuator_gainprm", "actuator_biastype", "actuator_gear",
                  "actuator_ctrlrange", "actuator_actrange", "actuator_ctrllimited", "actuator_actlimited",
                  "opt.gravity", "opt.timestep", "opt.density", "opt.viscosity"):
        obj_b, obj_s = built, shipped
        for part in field.split("."):
            obj_b, obj_s = getattr(obj_b, part), getattr(obj_s, part)
        np.testing.assert_allclose(obj_b, obj_s, rtol=1e-12, atol=0, err_msg=field)
    hb, hs = _hydro(built), _hydro(shipped)
    for f in dataclasses.fields(HydroDescription):
        a, b = getattr(hb, f.name), getattr(hs, f.name)
        assert (a == b) if isinstance(a, str) else np.array_equal(a, b), f.name
    # The numbers Leonard & Graver publish, as the plugin reads them.
    assert hs.density == 1000.0 and hs.volume == 11.22e-3 and hs.engine == "pump"
    np.testing.assert_array_equal(np.diag(hs.added_inertia)[3:], [2.0, 8.27, 14.0])
    k = dict(zip(("K_D0", "K_D", "K_beta", "K_L0", "K_L", "K_MR", "K_p", "K_M0", "K_M", "K_q", "K_MY", "K_r"),
                 hs.coefficients))
    assert (k["K_D0"], k["K_D"], k["K_L0"], k["K_L"], k["K_M0"], k["K_M"]) == (18, 109, 0, 306, 0, -36.5)
    hull = mujoco.mj_name2id(shipped, mujoco.mjtObj.mjOBJ_BODY, "hull")
    pitch_inertia = shipped.body_inertia[hull][1] + 1e-6 + hs.added_inertia[1, 1]
    assert abs(pitch_inertia - 0.1) < 1e-15 and shipped.body_mass[hull] == 8.22


def test_build_model_keeps_the_glider_home_keyframe(scenario):
    # build_spec writes the paper's equilibrium (9) into the movingmass template's home only.
    built = build_model(scenario.vehicle, "plugin", model="glider")
    shipped = load_model(GLIDER_XML, scenario.vehicle, hydro="plugin")
    np.testing.assert_allclose(built.key_qpos[0], shipped.key_qpos[0], atol=1e-15)


def test_glide_keyframe_is_the_predicted_glide(scenario):
    m = load_model(GLIDER_XML, scenario.vehicle, hydro="plugin")
    k = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "glide")
    g = steady_glide(scenario.vehicle, np.radians(-30.0), 0.30, 0.04)
    np.testing.assert_allclose(m.key_qpos[k][3:7], glide_quaternion(g.pitch), atol=1e-15)
    np.testing.assert_allclose(m.key_qpos[k][7:], g.mass_position, atol=1e-15)
    np.testing.assert_allclose(m.key_qvel[k][:3], g.world_velocity, atol=1e-15)
    np.testing.assert_allclose(m.key_act[k], [g.engine_volume], atol=1e-18)
    np.testing.assert_allclose(m.key_ctrl[k][:3], g.control, atol=1e-13)
    # The scenario starts on the same glide, and its controller holds the mass there (u = -K r_p).
    s = scenario.initial
    np.testing.assert_allclose(s.quaternion, glide_quaternion(g.pitch), atol=1e-15)
    np.testing.assert_allclose(s.velocity, g.velocity, atol=1e-15)
    np.testing.assert_allclose(-np.array(scenario.controller.K) * g.mass_position, g.control, atol=1e-12)


def _run(scenario, **initial):
    from movingmass.driver import simulate
    init = {**scenario.to_dict()["initial"], **initial}
    return simulate(scenario.with_(initial=init, t_final=40.0, output_interval=10.0), "mujoco", hydro="plugin")


def test_mujoco_stays_on_the_glide_and_returns_to_it(scenario):
    s = scenario.initial
    run = _run(scenario)
    st = run.states
    # On the glide: measured 2.5e-15 m/s, 5e-15 (quaternion), 1e-16 m over 20 s (round-off).
    assert np.abs(st.velocity - s.velocity).max() < 1e-12
    assert np.abs(st.quaternion - s.quaternion).max() < 1e-12
    assert np.abs(st.mass_position - s.mass_position).max() < 1e-12
    world = st.position[-1] / run.t[-1]   # the glide path: 0.30 m/s at -30 deg
    np.testing.assert_allclose(world, 0.30 * np.array([np.cos(np.radians(30)), 0, -np.sin(np.radians(30))]),
                               atol=1e-12)
    # From 5 deg more pitch, 20% slower and the mass 5 mm forward: back on the glide (measured
    # 6e-2 m/s off at 0 s, 2.8e-7 at 10 s, 3.6e-12 at 20 s, round-off by 40 s).
    near = _run(scenario, quaternion=glide_quaternion(np.radians(-23.74 + 5.0)).tolist(),
                velocity=(0.8 * s.velocity).tolist(), mass_position=(s.mass_position + [0.005, 0, 0]).tolist())
    err = np.abs(near.states.velocity - s.velocity).max(axis=1)
    assert err[0] > 0.05 and err[1] < 1e-5 and err[-1] < 1e-12
    assert np.abs(near.states.quaternion[-1] - s.quaternion).max() < 1e-12
    assert np.abs(near.states.mass_position[-1] - s.mass_position).max() < 1e-12
