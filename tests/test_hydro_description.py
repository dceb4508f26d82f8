"""HydroDescription: one set of rules, two carriers (plugin config, callback text), read back."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from movingmass.mujoco import model as mj
from movingmass.mujoco.hydro import ATTRIBUTES, COEFFICIENTS, HydroDescription
from movingmass.params import VehicleParams

ROOT = Path(__file__).resolve().parents[1]


def test_attribute_order_is_the_plugins():
    # MuJoCo stores an instance's values in the order the plugin registered its names; the
    # Python reader relies on the same order (mjplugin/hydrodynamics.c, kAttributes).
    c = (ROOT / "mjplugin" / "hydrodynamics.c").read_text()
    h = (ROOT / "mjplugin" / "hydrodynamics.h").read_text()
    names = dict(re.findall(r'#define (MMH_ATTR_\w+) "([^"]+)"', h))
    block = re.search(r"kAttributes\[MMH_NATTRIBUTE\] = \{(.*?)\};", c, re.S).group(1)
    assert tuple(names[k] for k in re.findall(r"MMH_ATTR_\w+", block)) == ATTRIBUTES


def _full():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(6, 6))
    f = np.array([0.0, 0.6, 0.8])
    n = np.array([1.0, 0.0, 0.0])
    return HydroDescription(density=1025.0, volume=0.07, centre=[0.01, -0.02, 0.03],
                            added_inertia=a @ a.T, damping_linear=rng.uniform(0, 5, 6),
                            damping_quadratic=rng.uniform(0, 5, 6), forward_axis=f, down_axis=n,
                            coefficients=rng.normal(size=len(COEFFICIENTS)), engine="pump",
                            alpha_range=(0.2, 0.5), beta_range=(0.1, 0.9))


def test_config_and_text_round_trip_exactly():
    h = _full()
    for back in (HydroDescription.from_config(h.config()), HydroDescription.from_text(h.text())):
        for field in ("density", "volume", "centre", "added_inertia", "damping_linear",
                      "damping_quadratic", "forward_axis", "down_axis", "coefficients",
                      "alpha_range", "beta_range"):
            np.testing.assert_array_equal(getattr(back, field), getattr(h, field), err_msg=field)
        assert back.engine == "pump"


def test_axes_round_trip_without_lift_coefficients():
    """Issue 18 item 17: axes that are not the defaults survive the round trip also when every
    lift/drag coefficient is zero (a config() that wrote them only with coefficients passed the
    test above, which sets coefficients). Axes as in the paper's vehicle: forward = e3, down = e1."""
    h = HydroDescription(density=1025.0, volume=0.07, centre=[0.0, 0.0, 0.0], added_inertia=np.eye(6),
                         forward_axis=[0.0, 0.0, 1.0], down_axis=[1.0, 0.0, 0.0])
    assert not h.has_lift_drag
    for back in (HydroDescription.from_config(h.config()), HydroDescription.from_text(h.text())):
        np.testing.assert_array_equal(back.forward_axis, [0.0, 0.0, 1.0])
        np.testing.assert_array_equal(back.down_axis, [1.0, 0.0, 0.0])
        np.testing.assert_array_equal(back.coefficients, np.zeros(len(COEFFICIENTS)))


@pytest.mark.parametrize("change, message", [
    (dict(density=-1.0), "density must lie in"),
    (dict(density=1e308), "density must lie in"),
    (dict(volume=1e-160), "volume must lie in"),
    (dict(centre=[0, 0, 1e300]), "centre must lie within"),
    (dict(added_inertia=np.diag([1e160, -1e160, 1, 1, 1, 1])), "positive semi-definite"),
    (dict(added_inertia=np.triu(np.ones((6, 6)))), "symmetric"),
    (dict(damping_linear=[0, 0, 0, -1, 0, 0]), "damping_linear must lie in \\[0"),
    (dict(coefficients=[1e13] + [0] * 11), "K_D0 must be at most"),
    (dict(density=1e-100, volume=1e-100), "below 1e-150"),
    (dict(forward_axis=[1, 1, 0]), "forward_axis must be a unit vector"),
    (dict(forward_axis=[0, 0, 1], down_axis=[0, 0.6, 0.8]), "must be orthogonal"),
    (dict(coefficients=[np.nan] + [0] * 11), "must be finite"),
    (dict(engine="a pump"), "engine must be an actuator name"),
    (dict(alpha_range=(0.5, 0.3)), r"alpha_range must be \[start, end\] \[rad\] with 0 <= start < end <= pi,"),
    (dict(alpha_range=(0.1, 3.2)), "alpha_range must be"),
    (dict(beta_range=(-0.1, 0.3)), r"beta_range must be .* <= pi/2"),
    (dict(beta_range=(0.3, 1.6)), "beta_range must be"),
    (dict(beta_range=(0.3,)), "beta_range"),
    (dict(centre=[True, 0, 0]), None),
])
def test_every_bad_value_is_refused_naming_the_attribute(change, message):
    base = dict(density=1025.0, volume=0.07, centre=[0, 0, 0], added_inertia=np.eye(6))
    if message is None:   # booleans are not numbers
        with pytest.raises(ValueError, match="centre"):
            HydroDescription(**{**base, "centre": [True, 0, 0]})
        return
    with pytest.raises(ValueError, match=message):
        HydroDescription(**{**base, **change})


def test_auto_values_follow_the_ellipsoid_geom():
    p = VehicleParams(semi_axes=(0.2, 0.1, 0.5), hull_centre=(0.0, 0.01, -0.02))
    h = HydroDescription.from_config({"density": "1025"}, (p.semi_axes, p.hull_centre, [1, 0, 0, 0]))
    want = HydroDescription.from_params(p)
    assert np.isclose(h.volume, want.volume, rtol=1e-15)
    np.testing.assert_allclose(h.added_inertia, want.added_inertia, rtol=0, atol=1e-13 * np.abs(want.added_inertia).max())
    np.testing.assert_array_equal(h.centre, want.centre)


@pytest.mark.parametrize("hydro", ["plugin", "callback"])
def test_model_carries_exactly_the_params(hydro):
    p = VehicleParams(semi_axes=(0.2, 0.12, 0.6), hull_centre=(0.0, 0.005, 0.03))
    m = mj.build_model(p, hydro)
    hull = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hull")
    got = HydroDescription.from_model(m, hull)
    want = HydroDescription.from_params(p)
    np.testing.assert_array_equal(got.added_inertia, want.added_inertia)
    assert (got.density, got.volume) == (want.density, want.volume)
    assert mj.hydro_backend(m) == hydro


def test_callback_backend_builds_from_the_plugin_template_without_the_plugin(tmp_path):
    # With the plugin's library not loaded MuJoCo refuses to parse the shipped XML; the builder
    # takes the plugin instance out first, so the callback backend still works (no compiler).
    code = ("import movingmass, mujoco; from movingmass.mujoco import model as mj, callback;"
            "assert not movingmass.PLUGIN_AVAILABLE;"
            "m = mj.build_model(hydro='callback', scene=True); d = mujoco.MjData(m);"
            "mujoco.mj_resetDataKeyframe(m, d, 0);"
            "exec('with callback.installed():\\n for _ in range(1000): mujoco.mj_step(m, d)');"
            "print(repr(float(d.qpos[2])), repr(float(d.qvel[2])))")
    env = dict(os.environ, MOVINGMASS_NO_PLUGIN="1")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    z, vz = map(float, out.stdout.split())
    # 1 s of steady descent at 0.5 m/s from home: z = -0.5 m, vz = -0.5 m/s to round-off.
    assert abs(z + 0.5) < 1e-12 and abs(vz + 0.5) < 1e-12


def _with_everything(hydro: str, h: HydroDescription):
    """The default vehicle with every term of ``h`` on, a current, and a buoyancy engine."""
    spec = mj.build_spec(VehicleParams(), hydro)
    hull = spec.body("hull")
    hull.add_site(name="engine", pos=[0.02, -0.01, -0.3])
    spec.add_actuator(name="pump", dyntype=mujoco.mjtDyn.mjDYN_INTEGRATOR,
                      gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[0.0] * 10,
                      biastype=mujoco.mjtBias.mjBIAS_NONE, trntype=mujoco.mjtTrn.mjTRN_SITE,
                      target="engine", ctrlrange=[-1e-4, 1e-4], ctrllimited=True,
                      actlimited=True, actrange=[-1e-3, 1e-3])
    spec.option.wind = [0.3, -0.2, 0.05]
    if hydro == "plugin":
        spec.plugin("hull_hydro").config = h.config()
    else:
        spec.text("movingmass_hydro:hull").data = h.text()
    return mj.compile_spec(spec)


def test_plugin_equals_the_readable_wrench_with_every_term_on():
    """The C plugin and movingmass.mujoco.wrench (through the callback) at random states, with
    damping, lift/drag on tilted axes, an engine volume and a current: the same M, forces and
    accelerations to round-off (1e-12 of the largest entry; cond(M + A) < 1e3 for qacc)."""
    from movingmass.mujoco import callback, plugin
    if not plugin.load():
        pytest.skip("needs the native plugin")
    h = dataclasses_replace(_full(), engine="pump",
                            added_inertia=HydroDescription.from_params(VehicleParams()).added_inertia)
    mp, mc = _with_everything("plugin", h), _with_everything("callback", h)
    dp, dc = mujoco.MjData(mp), mujoco.MjData(mc)
    rng = np.random.default_rng(11)
    with callback.installed():
        for _ in range(20):
            q = rng.normal(size=4)
            dp.qpos[:] = np.r_[rng.normal(size=3), q / np.linalg.norm(q), rng.uniform(-0.05, 0.05, 3)]
            dp.qvel[:] = rng.normal(size=9)
            dp.act[:] = rng.uniform(-1e-3, 1e-3, 1)
            dc.qpos[:], dc.qvel[:], dc.act[:] = dp.qpos, dp.qvel, dp.act
            mujoco.mj_forward(mp, dp)
            mujoco.mj_forward(mc, dc)
            Mp, Mc = np.zeros((9, 9)), np.zeros((9, 9))
            mujoco.mj_fullM(mp, dp, Mp)
            mujoco.mj_fullM(mc, dc, Mc)
            for name, a, b, amp in (("M", Mp, Mc, 1.0), ("qfrc_passive", dp.qfrc_passive, dc.qfrc_passive, 1.0),
                                    ("qacc", dp.qacc, dc.qacc, 1e3)):
                np.testing.assert_allclose(a, b, rtol=0, atol=amp * 1e-12 * np.abs(b).max(), err_msg=name)
            assert np.abs(dp.qfrc_passive[:6]).max() > 1.0   # the terms are really on


def dataclasses_replace(obj, **changes):
    import dataclasses
    return dataclasses.replace(obj, **changes)


@pytest.mark.parametrize("word", ["0x10", "1_000", "inf", "nan", "1e5x"])
def test_both_readers_take_only_decimal_numbers(word):
    """C's strtod reads "0x10" as 16 and Python's float reads "1_000": neither is accepted by
    either reader, so a config means the same to the plugin and to the callback."""
    with pytest.raises(ValueError, match="density must be decimal numbers"):
        HydroDescription.from_config({"density": word, "volume": "0.07", "centre": "0 0 0",
                                      "added_inertia": " ".join(["1"] + ["0"] * 20)})
    from movingmass.mujoco import plugin
    if not plugin.load():
        return
    spec = mj.build_spec(VehicleParams(), "plugin")
    spec.plugin("hull_hydro").config = {**HydroDescription.from_params(VehicleParams()).config(), "density": word}
    with pytest.raises(ValueError, match="density"):
        mj.compile_spec(spec)
