"""The MJCF files and the MjSpec builder: numbers from VehicleParams, the load-time check."""

import re
import warnings

import mujoco
import numpy as np
import pytest

from movingmass.mujoco import callback
from movingmass.mujoco.hydro import HydroDescription
from movingmass.mujoco import model as mjcf
from movingmass.mujoco.layout import VehicleLayout
from movingmass.mujoco.simulate import simulate_mujoco
from movingmass.params import VehicleParams
from movingmass.scenario import DEFAULT_GAMMA, DEFAULT_SPEED, default_scenario


def test_static_file_matches_default_parameters():
    m = mjcf.load_model()   # raises on any mismatch
    assert (m.nq, m.nv, m.nu) == (10, 9, 3)
    built = mjcf.build_model(hydro="plugin")
    for field in ("body_mass", "body_ipos", "body_inertia", "geom_size", "geom_pos", "jnt_range",
                  "actuator_gear", "key_qpos", "key_qvel", "key_ctrl", "opt.gravity"):
        obj_a, obj_b = (m.opt, built.opt) if field.startswith("opt.") else (m, built)
        name = field.split(".")[-1]
        np.testing.assert_array_equal(getattr(obj_a, name), getattr(obj_b, name), err_msg=field)
    # The plugin's config: the same numbers (the file breaks the 21 numbers over lines).
    hull = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hull")
    assert HydroDescription.from_model(m, hull).config() == HydroDescription.from_model(built, hull).config()


@pytest.mark.parametrize("change, field", [
    (dict(moving_mass=9.0), "body_mass[hull]"),
    (dict(semi_axes=(0.15, 0.15, 0.8)), "body_mass[hull]"),
    (dict(hull_cg=(0.0, 0.0, 0.01)), "body_ipos[hull]"),
    (dict(hull_centre=(0.0, 0.0, 0.01)), "geom_pos[hull]"),
    (dict(gravity=9.8), "opt.gravity"),
    (dict(added_inertia=np.diag([6.0, 6.0, 0.0, 65.0, 65.0, 4.3])), "hydrodynamics of 'hull' (plugin) added_inertia"),
])
def test_mismatch_is_a_clear_error_naming_the_field(change, field):
    with pytest.raises(ValueError, match=f"model/params mismatch: {re.escape(field)}"):
        mjcf.load_model(params=VehicleParams(**change))


def test_hand_edited_static_file_is_rejected(tmp_path):
    text = mjcf.MODEL_XML.read_text().replace('mass="10"', 'mass="10.5"')
    bad = tmp_path / "movingmass.xml"
    bad.write_text(text)
    with pytest.raises(ValueError, match=r"body_mass\[mass\] \(moving_mass\) is 10.5"):
        mjcf.load_model(bad)
    with pytest.raises(FileNotFoundError):
        mjcf.load_model(tmp_path / "missing.xml")


def test_bad_builder_arguments():
    with pytest.raises(ValueError, match="hydro must be one of"):
        mjcf.build_spec(hydro="magic")
    with pytest.raises(ValueError, match="integrator must be one of"):
        mjcf.build_model(integrator="leapfrog")
    with pytest.raises(ValueError, match="ctrl_limit must be a positive force"):
        mjcf.build_model(ctrl_limit=-1.0)
    with pytest.raises(ValueError, match="timestep must be a positive"):
        mjcf.build_model(timestep=0.0)
    with pytest.raises(ValueError, match="params must be a VehicleParams"):
        mjcf.build_spec({"moving_mass": 3})


def test_builder_follows_any_parameters():
    p = VehicleParams(semi_axes=(0.2, 0.12, 0.6), moving_mass=4.0, hull_cg=(0.01, 0.0, -0.02),
                      hull_centre=(0.0, 0.005, 0.03), gravity=9.7)
    m = mjcf.build_model(p, "callback", ctrl_limit=50.0)
    mjcf.check_model(m, p)
    np.testing.assert_allclose(m.actuator_ctrlrange, [[-50.0, 50.0]] * 3)
    assert m.actuator_ctrllimited.all()
    # Total mass is the displaced mass (neutral buoyancy), total rotational inertia the paper's.
    assert np.isclose(m.body_mass.sum(), p.displaced_mass, rtol=1e-14)


def test_slider_box_lies_inside_the_hull():
    for p in (VehicleParams(), VehicleParams(semi_axes=(0.3, 0.1, 0.5), hull_centre=(0.01, 0.0, -0.1))):
        lo, hi = mjcf.slider_ranges(p).T
        corners = np.array(np.meshgrid(*zip(lo, hi))).reshape(3, -1).T
        inside = np.sum(((corners - p.hull_centre) / p.semi_axes) ** 2, axis=1)
        assert np.all(inside <= 1.0 + 1e-12)   # the box's corners touch the ellipsoid exactly
        assert np.isclose(inside.max(), 1.0)


def test_scene_has_lights_fog_cameras_and_a_translucent_hull():
    m = mjcf.build_model(hydro="callback", scene=True)
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(m.ncam)}
    assert {"chase", "overview", "follow"} <= names
    tracking = [i for i in range(m.ncam) if m.cam_mode[i] != mujoco.mjtCamLight.mjCAMLIGHT_FIXED]
    assert len(tracking) >= 1
    assert m.nlight >= 1
    assert m.vis.map.fogend > m.vis.map.fogstart > 0
    hull = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "hull")
    assert 0 < m.geom_rgba[hull, 3] < 1
    assert m.nkey == 1


def test_home_keyframe_is_steady_descent():
    # The home keyframe (equilibrium (9) of the default example, ctrl = -mbar g e3) stays put:
    # 2 s of RK4 keep the body 3-axis down and the mass at gamma to round-off.
    p = VehicleParams()
    m = mjcf.build_model(p, "callback")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home"))
    s0 = VehicleLayout(m).get_state(d)
    np.testing.assert_allclose(s0.velocity, [0.0, 0.0, DEFAULT_SPEED], atol=1e-15)
    np.testing.assert_allclose(s0.mass_position, [0.0, 0.0, DEFAULT_GAMMA], atol=1e-15)
    with callback.installed():
        for _ in range(2000):
            mujoco.mj_step(m, d)
    s = VehicleLayout(m).get_state(d)
    np.testing.assert_allclose(s.position, [0.0, 0.0, -2.0 * DEFAULT_SPEED], atol=1e-9)
    np.testing.assert_allclose(s.mass_position, s0.mass_position, atol=1e-12)
    np.testing.assert_allclose(np.abs(s.quaternion), [0.0, 1.0, 0.0, 0.0], atol=1e-12)


def test_plugin_backend_agrees_with_callback():
    from movingmass.mujoco import plugin as _plugin
    if not _plugin.load():
        pytest.skip(f"native plugin unavailable: {_plugin.REASON}")
    sc = default_scenario()
    p = sc.vehicle.with_(hull_centre=(0.004, -0.003, -0.05))
    t = np.linspace(0.0, 1.0, 11)
    a = simulate_mujoco(p, sc.initial, t, sc.controller.build(), hydro="callback")
    b = simulate_mujoco(p, sc.initial, t, sc.controller.build(), hydro="plugin")
    # Same equations, C vs numpy arithmetic: round-off only (~1e-15 per step, 1000 steps).
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-11)


def test_mujoco_fluid_backend_has_buoyancy_but_no_added_mass_in_m():
    m = mjcf.build_model(hydro="mujoco_fluid")
    assert mjcf.hydro_backend(m) == "mujoco_fluid"
    assert m.opt.density == VehicleParams().fluid_density
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    with callback.installed():
        mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    assert np.isclose(M[0, 0], VehicleParams().displaced_mass, rtol=1e-14)   # rigid only
    # Buoyancy balances the weight: at rest (no velocity) the hull does not accelerate.
    d.qvel[:] = 0
    with callback.installed():
        mujoco.mj_forward(m, d)
    assert np.abs(d.qacc[:3]).max() < 1e-9


def test_public_build_model_default_carries_its_physics():
    """Issue 18 item 22: movingmass.build_model()'s default was the callback backend, whose forces
    act only while the callback is installed: under plain mj_step the hull fell 5.5 m in 1 s from
    home. The default is now the plugin when it is loaded, and home is a steady descent."""
    import movingmass
    from movingmass.mujoco import plugin
    if not plugin.load():
        pytest.skip("needs the native plugin")
    m = movingmass.build_model()
    assert mjcf.hydro_backend(m) == "plugin"
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home"))
    for _ in range(1000):   # 1 s of RK4 at 1 ms
        mujoco.mj_step(m, d)
    # Equilibrium (9) is a fixed point of both models: only round-off moves it (measured < 1e-13;
    # the bound is 1e-9 of the 0.5 m travelled, where falling would be 5 m off).
    np.testing.assert_allclose(d.qpos[:3], [0.0, 0.0, -DEFAULT_SPEED], rtol=0, atol=1e-9)
    np.testing.assert_allclose(d.qvel[:3], [0.0, 0.0, -DEFAULT_SPEED], rtol=0, atol=1e-9)


def test_default_backend_without_the_plugin_says_the_callback_is_not_installed(monkeypatch):
    monkeypatch.setattr(mjcf, "plugin_available", lambda: False)
    with pytest.warns(RuntimeWarning, match=r"callback.installed\(\)"):
        m = mjcf.build_model()
    assert mjcf.hydro_backend(m) == "callback" and not callback.is_installed()
    with warnings.catch_warnings():
        warnings.simplefilter("error")    # an explicit choice is the caller's: no warning
        mjcf.build_model(hydro="callback")
