"""Control surfaces (issue 17 item 2): the native plugin movingmass.surface (mjplugin/surface.c)
against the readable Python wrench (movingmass.mujoco.wrench.surface_qfrc, run by the callback
backend), limits with known answers, and the refusals.

- C against Python: two models that differ only in the surfaces' carrier (plugin instances, or
  custom texts that the callback backend applies), same hull plugin: qfrc_passive and qacc
  within 1e-12 of the surfaces' largest generalized force (qacc: of the largest acceleration)
  at random states, currents and deflections. The two do the
  same products in another order (a few ulp of the largest number: 1e-12 leaves ~100x margin).
- A surface at the hull origin aligned with the flow gives only its drag K_D0 V^2 against the
  flow, and no moment; a mirrored pair of wings cancels every moment and doubles the lift.
- Flow from behind (alpha through +-pi): the force is continuous (the hull's every-angle model).
- Every bad configuration is refused at compile time with a message naming it.
"""

from __future__ import annotations

import math

import movingmass  # noqa: F401  (loads the plugin library)
import mujoco
import numpy as np
import pytest

from movingmass.mujoco import callback
from movingmass.mujoco.hydro import COEFFICIENTS
from movingmass.mujoco.surface import SurfaceDescription, model_surfaces
from movingmass.mujoco.wrench import surface_qfrc

ROUND_OFF = 1e-12

RUDDER = {"forward_axis": "1 0 0", "down_axis": "0 1 0", "K_D0": "0.5", "K_D": "3", "K_L": "20",
          "K_beta": "-2"}
WING = {"K_D0": "0.2", "K_L0": "0.1", "K_L": "30", "K_D": "4"}


def _config(config: dict) -> str:
    return "".join(f'<config key="{k}" value="{v}"/>' for k, v in config.items())


def vehicle_xml(surfaces, carrier: str = "plugin", hull_plugin: bool = True) -> str:
    """A hull (ellipsoid, added inertia "auto", one slide mass) with surfaces
    [(name, pos, euler, hinge, config)]: on the plugin, or as callback texts."""
    instances = "".join(f'<instance name="{n}">{_config(c)}</instance>' for n, _, _, _, c in surfaces)
    ext = '<plugin plugin="movingmass.hydrodynamics"><instance name="h">' \
          '<config key="density" value="1025"/></instance></plugin>' if hull_plugin else ""
    if carrier == "plugin" and surfaces:
        ext += f'<plugin plugin="movingmass.surface">{instances}</plugin>'
    bodies = ""
    for name, pos, euler, hinge, config in surfaces:
        joint = (f'<joint name="{name}" type="hinge" axis="0 0 1"/>'
                 '<inertial pos="0 0 0" mass="0.01" diaginertia="1e-5 1e-5 1e-5"/>') if hinge else ""
        plug = f'<plugin instance="{name}"/>' if carrier == "plugin" else ""
        bodies += f'<body name="{name}" pos="{pos}" euler="{euler}">{joint}{plug}</body>'
    texts = "".join(
        f'<text name="movingmass_surface:{n}" data="{SurfaceDescription.from_config(c).text()}"/>'
        for n, _, _, _, c in surfaces) if carrier == "callback" else ""
    return f"""<mujoco><option gravity="0 0 -9.81"/>
<extension>{ext}</extension><custom>{texts}<numeric name="pad" data="0"/></custom>
<worldbody><body name="hull"><freejoint/>{'<plugin instance="h"/>' if hull_plugin else ''}
<geom type="ellipsoid" size="0.75 0.15 0.15" contype="0" conaffinity="0" mass="60"/>
<body name="mass"><inertial pos="0 0 0" mass="10" diaginertia="1e-6 1e-6 1e-6"/>
<joint type="slide" axis="1 0 0"/></body>{bodies}
</body></worldbody></mujoco>"""


SURFACES = [("rudder", "-0.7 0 0.05", "0 0 5", True, RUDDER),
            ("wing", "0.1 0.02 -0.03", "3 0 0", False, WING)]


def _random_state(m, d, rng):
    q = rng.normal(size=4)
    d.qpos[:7] = np.r_[rng.normal(size=3), q / np.linalg.norm(q)]
    d.qpos[7:] = 0.3 * rng.normal(size=m.nq - 7)
    d.qvel[:] = rng.normal(size=m.nv)
    return rng.normal(size=3)


def test_plugin_matches_the_python_wrench_at_random_states():
    mp = mujoco.MjModel.from_xml_string(vehicle_xml(SURFACES, "plugin"))
    mc = mujoco.MjModel.from_xml_string(vehicle_xml(SURFACES, "callback"))
    assert [(s.name, s.kind) for s in model_surfaces(mp)] == [("rudder", "plugin"), ("wing", "plugin")]
    assert [(s.name, s.kind) for s in model_surfaces(mc)] == [("rudder", "callback"),
                                                              ("wing", "callback")]
    bare = mujoco.MjModel.from_xml_string(vehicle_xml(
        [(n, p, e, h, {}) for n, p, e, h, _ in SURFACES], "plugin"))
    dp, dc, db = mujoco.MjData(mp), mujoco.MjData(mc), mujoco.MjData(bare)
    rng = np.random.default_rng(17)
    worst = {"qfrc_passive": 0.0, "qacc": 0.0}
    with callback.installed():
        for _ in range(50):
            wind = _random_state(mp, dp, rng)
            for m, d in ((mc, dc), (bare, db)):
                d.qpos[:], d.qvel[:] = dp.qpos, dp.qvel
            for m, d in ((mp, dp), (mc, dc), (bare, db)):
                m.opt.wind[:] = wind
                mujoco.mj_forward(m, d)
            # the errors relative to the surfaces' own part (qfrc) and to the accelerations
            surface = np.abs(dp.qfrc_passive - db.qfrc_passive).max()
            assert surface > 1e-2
            worst["qfrc_passive"] = max(worst["qfrc_passive"],
                                        np.abs(dp.qfrc_passive - dc.qfrc_passive).max() / surface)
            worst["qacc"] = max(worst["qacc"], np.abs(dp.qacc - dc.qacc).max() / np.abs(dc.qacc).max())
    assert max(worst.values()) < ROUND_OFF, worst


def _single(config, pos="0 0 0", euler="0 0 0"):
    m = mujoco.MjModel.from_xml_string(vehicle_xml([("s", pos, euler, False, config)]))
    bare = mujoco.MjModel.from_xml_string(vehicle_xml([("s", pos, euler, False, {})]))
    return m, bare


def _surface_force(m, bare, qvel, wind=(0, 0, 0), quat=(1, 0, 0, 0)):
    out = []
    for model in (m, bare):
        d = mujoco.MjData(model)
        d.qpos[3:7] = quat
        d.qvel[:6] = qvel
        model.opt.wind[:] = wind
        mujoco.mj_forward(model, d)
        out.append(d.qfrc_passive[:6].copy())
    return out[0] - out[1]


def test_surface_at_the_origin_aligned_with_the_flow_gives_only_drag():
    # alpha = beta = 0 and K_L0 = 0: lift and side force vanish; drag K_D0 V^2 acts against the
    # velocity through the hull origin, so no moment. Exact up to round-off of the products.
    m, bare = _single({"K_D0": "0.7", "K_D": "5", "K_L": "40", "K_beta": "-3"})
    q = np.array([math.cos(0.3), 0.0, 0.0, math.sin(0.3)])   # yawed: the world and body axes differ
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, q)
    v_body = np.array([1.3, 0.0, 0.0])
    wind = np.array([0.2, -0.1, 0.05])
    v_world = R.reshape(3, 3) @ v_body + wind          # the hull moves along x relative to water
    f = _surface_force(m, bare, np.r_[v_world, 0, 0, 0], wind, q)
    expect = -0.7 * 1.3 ** 2 * R.reshape(3, 3) @ np.array([1.0, 0.0, 0.0])
    np.testing.assert_allclose(f[:3], expect, rtol=0, atol=1e-13)
    np.testing.assert_allclose(f[3:], 0.0, atol=1e-13)


def test_a_mirrored_pair_of_wings_cancels_every_moment():
    # wings at y = +-0.4 m, each rolled +-10 deg (a dihedral), flow along the body's forward axis
    # at an angle of attack: the pair's moments about the origin cancel by symmetry (x-z plane),
    # its side forces cancel, its lift adds.
    wing = {"K_D0": "0.3", "K_L": "25", "K_D": "2", "K_beta": "4"}
    pair = [("port", "0.1 -0.4 0", "-10 0 0", False, wing), ("stbd", "0.1 0.4 0", "10 0 0", False, wing)]
    m = mujoco.MjModel.from_xml_string(vehicle_xml(pair))
    bare = mujoco.MjModel.from_xml_string(vehicle_xml([(n, p, e, h, {}) for n, p, e, h, _ in pair]))
    one = mujoco.MjModel.from_xml_string(vehicle_xml(pair[1:]))
    one_bare = mujoco.MjModel.from_xml_string(vehicle_xml([(n, p, e, h, {}) for n, p, e, h, _ in pair[1:]]))
    qvel = np.r_[1.0, 0.0, 0.15, 0.0, 0.0, 0.0]        # alpha = atan(0.15)
    f = _surface_force(m, bare, qvel)
    f1 = _surface_force(one, one_bare, qvel)
    assert abs(f1[3]) > 0.1 and abs(f1[5]) > 1e-3      # one wing alone rolls and yaws the hull
    np.testing.assert_allclose(f[[1, 3, 5]], 0.0, atol=1e-13)
    np.testing.assert_allclose(f[[0, 2, 4]], 2 * f1[[0, 2, 4]], rtol=1e-13)


def test_the_force_is_continuous_with_the_flow_from_behind():
    # v_f < 0, v_n through 0: alpha passes +-pi, where Leonard & Graver's K_L alpha would jump
    m, bare = _single({"K_D0": "0.5", "K_L": "30", "K_D": "3"}, pos="-0.5 0 0")
    eps = 1e-9
    a = _surface_force(m, bare, np.r_[-1.0, 0.0, eps, 0, 0, 0])
    b = _surface_force(m, bare, np.r_[-1.0, 0.0, -eps, 0, 0, 0])
    assert np.abs(a).max() > 0.1
    np.testing.assert_allclose(a, b, atol=1e-6)     # the force's slope is O(K_L): ~30 eps


def test_deflection_turns_the_lift():
    # a rudder deflected by the hinge: the side force changes sign with the deflection
    m = mujoco.MjModel.from_xml_string(vehicle_xml([SURFACES[0][:2] + ("0 0 0", True, RUDDER)]))
    d = mujoco.MjData(m)
    forces = []
    for angle in (0.1, -0.1):
        d.qpos[:] = 0
        d.qpos[3] = 1
        d.qpos[8] = angle
        d.qvel[:] = 0
        d.qvel[0] = 1.0
        mujoco.mj_forward(m, d)
        forces.append(d.qfrc_passive[1])
    assert forces[0] * forces[1] < 0 and abs(forces[0] + forces[1]) < 1e-12 * abs(forces[0])


BAD = [
    ({"forward_axis": "1 0 0", "down_axis": "1 0 0"}, {}, "must be orthonormal"),
    ({"K_L": "nan"}, {}, "K_L must be 1 finite number"),
    ({"K_L": "2e12"}, {}, r"K_L must be 1 finite number in \[-1e\+12, 1e\+12\]"),
    ({"alpha_range": "0.5 0.4"}, {}, "alpha_range .*the start must be below the end"),
    ({"K_M": "1"}, {}, "unrecognized attribute"),
    ({}, {"hinge_pos": "0.1 0 0"}, "the deflection joint must be a hinge through the body origin"),
    ({}, {"slide": True}, "the deflection joint must be a hinge"),
    ({}, {"nested": True}, "the surface body's parent must be the hull"),
]


@pytest.mark.parametrize("config, change, message", BAD)
def test_bad_configurations_are_refused(config, change, message):
    joint = ""
    if "hinge_pos" in change:
        joint = f'<joint type="hinge" axis="0 0 1" pos="{change["hinge_pos"]}"/>'
    if "slide" in change:
        joint = '<joint type="slide" axis="0 0 1"/>'
    inertial = '<inertial pos="0 0 0" mass="0.01" diaginertia="1e-5 1e-5 1e-5"/>' if joint else ""
    body = f'<body name="s" pos="-0.5 0 0">{joint}{inertial}<plugin instance="s"/></body>'
    if "nested" in change:
        body = f'<body name="arm" pos="-0.5 0 0">{body}</body>'
    xml = f"""<mujoco><extension><plugin plugin="movingmass.surface"><instance name="s">
{_config(config)}</instance></plugin></extension>
<worldbody><body name="hull"><freejoint/><geom size="0.1"/>{body}</body></worldbody></mujoco>"""
    with pytest.raises(ValueError, match=message):
        mujoco.MjModel.from_xml_string(xml)


def test_the_description_refuses_moment_coefficients_and_unknown_names():
    with pytest.raises(ValueError, match="forces only"):
        SurfaceDescription(coefficients=[0, 0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0])
    with pytest.raises(ValueError, match="unknown surface coefficient"):
        SurfaceDescription.from_coefficients({"K_M": 1.0})


def test_surface_qfrc_is_zero_at_rest_relative_to_the_water():
    s = SurfaceDescription.from_coefficients({"K_D0": 1.0, "K_L": 10.0})
    wind = np.array([0.3, 0.1, 0.0])
    out = surface_qfrc(s, np.eye(3), np.r_[wind, 0, 0, 0], wind, np.array([-1.0, 0, 0]), np.eye(3))
    assert np.all(out == 0.0)


# ----- MuJoCo against the reference equations (in momenta, movingmass.reference) -------------
# The paper's vehicle (it flies along e3) with a tail fin deflected 0.15 rad, a mirrored pair of
# wings deflected +-0.1 rad and a cross-current: RK4 at 1 ms against DOP853 at 1e-12 on equations
# (2) with the surfaces' (r x F, F) as the external wrench. Measured with the plugin: position /
# mass position errors 2.9e-12 / 4.1e-11 m over 1 s, 1.6e-11 / 2.3e-10 m over 5 s, 16x smaller at
# 0.5 ms (RK4's order 4: the gap is MuJoCo's discretization, not the model); the bound 1e-8 m
# (the issue's) leaves a >= 40x margin. The surfaces move the trajectory by 0.030 m over 1 s and
# 0.73 m over 5 s (>= 1e6 x the bound). 1 s is the fast tier's run (the reference costs ~2 s of
# CPU per simulated second here), 5 s the slow tier's.
RUN_BOUND = 1e-8
SCENARIO_SURFACES = [
    {"name": "fin", "position": [0.0, 0.0, -0.7], "forward_axis": [0, 0, 1], "down_axis": [0, 1, 0],
     "K_D0": 0.4, "K_D": 3.0, "K_L": 25.0, "K_beta": -1.0,
     "deflection": {"axis": [1, 0, 0], "angle": 0.15}},
    {"name": "wing_port", "position": [0.0, -0.35, 0.1], "forward_axis": [0, 0, 1],
     "down_axis": [-1, 0, 0], "K_D0": 0.3, "K_D": 2.0, "K_L": 30.0, "K_L0": 0.2,
     "deflection": {"axis": [0, 0, 1], "angle": -0.1}},
    {"name": "wing_stbd", "position": [0.0, 0.35, 0.1], "forward_axis": [0, 0, 1],
     "down_axis": [-1, 0, 0], "K_D0": 0.3, "K_D": 2.0, "K_L": 30.0, "K_L0": 0.2,
     "deflection": {"axis": [0, 0, 1], "angle": 0.1}},
]


@pytest.mark.parametrize("t_final", [1.0, pytest.param(5.0, marks=pytest.mark.slow)])
def test_mujoco_matches_the_reference_with_surfaces(t_final):
    import dataclasses

    from movingmass.analysis import validation as V
    from movingmass.mujoco import plugin
    from movingmass.scenario import default_scenario

    sc = default_scenario()
    case = V.Case("surfaces", "a deflected tail fin and a pair of wings in a cross-current",
                  sc.vehicle.with_(surfaces=SCENARIO_SURFACES), sc.initial, sc.controller.build(),
                  t_final=t_final, current=(0.2, -0.1, 0.0))
    ref = V.run_reference(case)
    moved = V.max_errors(V.run_reference(dataclasses.replace(case, params=sc.vehicle)), ref)
    assert max(moved["position"], moved["mass_position"]) >= 1e6 * RUN_BOUND, moved
    err = V.max_errors(ref, V.run_case(case, hydro="plugin" if plugin.load() else "callback"))
    assert max(err["position"], err["mass_position"]) <= RUN_BOUND, err
    assert err["orientation"] <= RUN_BOUND, err


def test_the_scenario_refuses_bad_surfaces_with_one_line():
    from movingmass.scenario import parse_scenario

    bad = [({"position": [0, 0, 0]}, r"vehicle.surfaces\[0\].name must be an identifier"),
           ({"name": "fin"}, r"vehicle.surfaces\[0\].position is required"),
           ({"name": "fin", "position": [0, 0, 0], "K_M": 1.0}, r"vehicle.surfaces\[0\]"),
           ({"name": "fin", "position": [0, 0, 0], "down_axis": [1, 0, 0]},
            r"vehicle.surfaces\[0\].down_axis must be orthogonal"),
           ({"name": "fin", "position": [0, 0, 0], "deflection": {"axis": [0, 0, 2], "angle": 0}},
            r"vehicle.surfaces\[0\].deflection.axis must be a unit vector")]
    for entry, message in bad:
        with pytest.raises(ValueError, match=message) as info:
            parse_scenario({"vehicle": {"surfaces": [entry]}})
        assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match=r"vehicle.surfaces\[1\].name 'fin' is used twice"):
        parse_scenario({"vehicle": {"surfaces": [{"name": "fin", "position": [0, 0, 0]}] * 2}})


# ----- the Slocum's rudder (models/slocum) --------------------------------------------------
def _slocum(without_rudder: bool = False):
    import re

    from movingmass.mujoco.model import template_path

    path = template_path("slocum")
    xml = path.read_text()
    if without_rudder:
        xml = re.sub(r'<plugin plugin="movingmass.surface">.*?</plugin>', "", xml, flags=re.S)
        xml = xml.replace('<plugin instance="rudder"/>', "")
    spec = mujoco.MjSpec.from_string(xml)
    spec.modelfiledir = str(path.parent)
    return spec.compile()


def _slocum_flight(m, deflection, qvel_body):
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "rudder")]] = deflection
    R = np.empty(9)
    mujoco.mju_quat2Mat(R, d.qpos[3:7])
    d.qvel[:3] = R.reshape(3, 3) @ qvel_body[:3]
    d.qvel[3:6] = qvel_body[3:]
    mujoco.mj_forward(m, d)
    return d


def test_the_slocum_rudder_straight_leaves_every_vertical_plane_glide_unchanged():
    # in the vertical plane (v_2 = Omega_1 = Omega_3 = 0) the flow at a straight fin has no
    # sideways part: alpha = 0 and K_D0 = K_L0 = 0, so its force is exactly 0 (bit for bit)
    with_rudder, without = _slocum(), _slocum(without_rudder=True)
    for qvel in ([0.3, 0.0, 0.06, 0.0, 0.02, 0.0], [-0.1, 0.0, 0.3, 0.0, -0.05, 0.0]):
        a = _slocum_flight(with_rudder, 0.0, np.array(qvel))
        b = _slocum_flight(without, 0.0, np.array(qvel))
        np.testing.assert_array_equal(a.qfrc_passive[:6], b.qfrc_passive[:6])


def test_the_slocum_rudder_turns_the_nose_to_port_for_a_positive_deflection():
    # Forward flight at V = 0.3 m/s, the fin deflected by delta: its alpha is -delta exactly, so
    # its lift L = -K_L delta V^2 and drag D = K_D delta^2 V^2; resolved in the hull's axes the
    # drag's and the lift's sideways parts combine to F_2 = -L exactly (the D terms cancel), and
    # the fin, 0.72 m aft, yaws the hull by -0.72 F_2 = -0.72 K_L delta V^2 about e3 (down: +
    # turns to starboard). Round-off of the products only: 1e-12 relative.
    m, bare = _slocum(), _slocum(without_rudder=True)
    qvel = np.array([0.3, 0.0, 0.0, 0.0, 0.0, 0.0])
    for delta in (0.1, -0.2):
        f = (_slocum_flight(m, delta, qvel).qfrc_passive[:6]
             - _slocum_flight(bare, delta, qvel).qfrc_passive[:6])
        # K_L = 40.715639 kg/(m rad): the MJCF's, 1/2 rho0 S_r a_r on the effective area that
        # comet's turns calibrate (models/slocum/README.md, "The rudder")
        np.testing.assert_allclose(f[5], -0.72 * 40.715639 * delta * 0.09, rtol=1e-12)
        assert np.sign(f[5]) == -np.sign(delta)


def test_the_slocum_rudder_servo_follows_its_command():
    m = _slocum()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    rudder = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "rudder")
    d.ctrl[rudder] = 0.3
    for _ in range(1000):
        mujoco.mj_step(m, d)
    q = d.qpos[m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "rudder")]]
    assert abs(q - 0.3) < 1e-3


def test_the_slocum_rudder_rides_every_backend_and_both_carriers():
    # build_model: the template's plugin instance for "plugin", the callback's text for
    # "callback" (the readable Python then computes it), nothing for "none"; and the MJCF read
    # without the library (xml_surfaces_to_texts) carries the same attributes as a text
    from movingmass._paths import data_dir
    from movingmass.mujoco.model import build_model, template_path
    from movingmass.mujoco.surface import xml_surfaces_to_texts
    from movingmass.scenario import load_scenario

    vehicle = load_scenario(data_dir("scenarios") / "slocum_g2.json").vehicle
    kinds = {}
    for hydro in ("plugin", "callback", "none"):
        m = build_model(vehicle, hydro, model="slocum")
        kinds[hydro] = [(s.name, s.kind) for s in model_surfaces(m)]
    assert kinds == {"plugin": [("rudder", "plugin")], "callback": [("rudder", "callback")],
                     "none": []}
    xml = xml_surfaces_to_texts(template_path("slocum").read_text())
    assert 'plugin="movingmass.surface"' not in xml and '<plugin instance="rudder"/>' not in xml
    assert 'name="movingmass_surface:rudder"' in xml
    plugin_model = build_model(vehicle, "plugin", model="slocum")
    text_model = build_model(vehicle, "callback", model="slocum")
    assert (model_surfaces(plugin_model)[0].description.config()
            == model_surfaces(text_model)[0].description.config())


def test_a_scenario_s_rudder_is_written_into_the_template_s_hinged_fin():
    # slocum_g2.json's vehicle names the template's surface "rudder": build_model writes the
    # params' numbers into that body (its hinge and servo kept, no second fin), for every
    # backend's carrier; a fixed deflection on it is refused (the hinge is its deflection).
    from movingmass._paths import data_dir
    from movingmass.mujoco.model import build_model
    from movingmass.scenario import load_scenario

    vehicle = load_scenario(data_dir("scenarios") / "slocum_g2.json").vehicle
    rudder = vehicle.surfaces[0].to_dict()
    changed = vehicle.with_(surfaces=[{**rudder, "K_L": 30.0, "position": [-0.7, 0.0, -0.15]}])
    for hydro in ("plugin", "callback"):
        m = build_model(changed, hydro, model="slocum")
        (sf,) = model_surfaces(m)
        assert sf.name == "rudder" and sf.hinge == mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "rudder")
        assert sf.description.coefficients[COEFFICIENTS.index("K_L")] == 30.0
        np.testing.assert_array_equal(m.body_pos[sf.body], [-0.7, 0.0, -0.15])
    turned = vehicle.with_(surfaces=[{**rudder, "deflection": {"axis": [0, 0, 1], "angle": 0.1}}])
    with pytest.raises(ValueError, match=r"vehicle.surfaces\[0\] \('rudder'\) turns on the model's hinge 'rudder'"):
        build_model(turned, "plugin", model="slocum")


# The Slocum scenario against itself off the vertical plane: the same twin as
# test_mujoco_matches_the_reference_with_surfaces (RK4 at 1 ms against DOP853 at 1e-12, the bound
# RUN_BOUND), started turning: a yaw rate of 0.02 rad/s, or 0.01 m/s of sideslip. The rudder is
# the scenario's (held straight by its servo in MuJoCo, fixed straight in the reference); the
# hinge's servo couples to the hull only through its 1e-12 kg body. Measured over 2 s:
# position / mass position errors 1.5e-13 / 1.1e-12 m (yaw rate), 1.7e-13 / 4.2e-13 m
# (sideslip): the reference's own 1e-12 tolerance, >= 1e4 below the bound; the fin's own effect
# (a finless reference, as the scenario was before it listed the rudder) is 7.3e-5 m (yaw rate)
# and 3.5e-5 m (sideslip): >= 1e3 x the bound. 2 s: ~1 s of CPU per case.
@pytest.mark.parametrize("start", [{"angular_velocity": [0.0, 0.0, 0.02]}, {"velocity": [0.0, 0.01, 0.0]}],
                         ids=["yaw rate", "sideslip"])
def test_slocum_scenario_mujoco_matches_the_reference_off_the_vertical_plane(start):
    from movingmass._paths import data_dir
    from movingmass.analysis import validation as V
    from movingmass.driver import simulate
    from movingmass.reference.run import simulate_reference
    from movingmass.scenario import load_scenario

    sc = load_scenario(data_dir("scenarios") / "slocum_g2.json")
    sc = sc.with_(initial={**sc.to_dict()["initial"], **start}, t_final=2.0)
    assert [s.name for s in sc.vehicle.surfaces] == ["rudder"]
    ref = simulate(sc, "reference").states
    finless = sc.with_(vehicle={**sc.to_dict()["vehicle"], "surfaces": []})
    # the equations without the fin (simulate's reference would give the finless scenario the
    # model's rudder back: test_a_scenario_without_the_rudder_flies_the_model_s_rudder_in_both)
    moved = V.max_errors(simulate_reference(finless), ref)
    assert moved["position"] >= 1e3 * RUN_BOUND, moved
    err = V.max_errors(ref, simulate(sc, "mujoco").states)
    assert max(err["position"], err["mass_position"], err["orientation"]) <= RUN_BOUND, err


# A user's Slocum scenario without the rudder: MuJoCo flies the MJCF's rudder (its servo at ctrl 0
# holds it straight; the fin's force acts on the hinge's axis, so no moment sags it), and the
# reference of simulate takes the template's surfaces the vehicle lacks, held straight
# (with_model_surfaces), so both fly the same vehicle. The twin and bound of the test above; before
# the reference took the rudder the two parted by the fin's effect, 7.3e-5 m over 2 s (>= 1e3 x
# the bound). Measured over 2 s: 1.5e-13 / 1.1e-12 m (position / mass position), as the listed rudder's.
def test_a_scenario_without_the_rudder_flies_the_model_s_rudder_in_both():
    from movingmass._paths import data_dir
    from movingmass.analysis import validation as V
    from movingmass.driver import simulate
    from movingmass.scenario import load_scenario

    sc = load_scenario(data_dir("scenarios") / "slocum_g2.json")
    sc = sc.with_(initial={**sc.to_dict()["initial"], "angular_velocity": [0.0, 0.0, 0.02]}, t_final=2.0,
                  vehicle={**sc.to_dict()["vehicle"], "surfaces": []})
    mujoco_run = simulate(sc, "mujoco")
    err = V.max_errors(simulate(sc, "reference").states, mujoco_run.states)
    assert max(err["position"], err["mass_position"], err["orientation"]) <= RUN_BOUND, err


def test_reference_system_reads_the_surfaces_of_a_model():
    # the model the scenario builds carries the surfaces; reading them back from the MJCF gives
    # the same points, axes (deflections folded in) and coefficients, to round-off
    from movingmass.mujoco.mechanism import reference_system
    from movingmass.mujoco.model import build_model
    from movingmass.params import VehicleParams

    vehicle = VehicleParams(surfaces=SCENARIO_SURFACES)
    params, _ = reference_system(build_model(vehicle, "plugin"))
    want, got = vehicle.arrays(), params.arrays()
    np.testing.assert_allclose(got.surface_points, want.surface_points, atol=1e-15)
    np.testing.assert_allclose(got.surface_axes, want.surface_axes, atol=1e-15)
    np.testing.assert_array_equal(got.surface_coeffs, want.surface_coeffs)
    np.testing.assert_array_equal(got.surface_ranges, want.surface_ranges)
    # a hinged surface needs its deflection; with it, it is the fin turned about its hinge
    from movingmass.mujoco.model import build_spec, compile_spec

    straight = dict(SCENARIO_SURFACES[0], deflection=None)
    spec = build_spec(VehicleParams(surfaces=[straight]), "plugin")
    fin = spec.body("fin")
    fin.add_joint(name="fin", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[1.0, 0.0, 0.0])
    fin.mass, fin.inertia = 1e-12, [1e-12] * 3
    m = compile_spec(spec)
    with pytest.raises(ValueError, match=r"surface 'fin' turns on hinge 'fin': give its"):
        reference_system(m)
    params, _ = reference_system(m, deflections={"fin": 0.15})
    np.testing.assert_allclose(params.arrays().surface_axes[0],
                               VehicleParams(surfaces=SCENARIO_SURFACES[:1]).arrays().surface_axes[0],
                               atol=1e-15)


def test_the_plugin_stores_the_attributes_in_the_order_python_reads_them():
    # MuJoCo keeps an instance's values in the order the plugin registered its attribute names
    # (mjplugin/surface.c, kAttributes); movingmass.mujoco.surface.ATTRIBUTES must be that order
    from movingmass.mujoco.surface import ATTRIBUTES

    config = {"forward_axis": "0 0 1", "down_axis": "0 1 0", "K_D0": "1.5", "K_D": "2.5",
              "K_beta": "-3.5", "K_L0": "0.25", "K_L": "40", "alpha_range": "0.2 0.7",
              "beta_range": "0.3 0.9"}
    assert sorted(config) == sorted(ATTRIBUTES)
    m = mujoco.MjModel.from_xml_string(vehicle_xml([("s", "-0.5 0 0", "0 0 0", False, config)]))
    (s,) = model_surfaces(m)
    assert s.description.config() == SurfaceDescription.from_config(config).config()


def test_check_model_holds_the_model_to_the_scenario_surfaces():
    from movingmass.mujoco.model import build_model, check_model
    from movingmass.params import VehicleParams

    vehicle = VehicleParams(surfaces=SCENARIO_SURFACES)
    for hydro in ("plugin", "callback"):
        check_model(build_model(vehicle, hydro), vehicle)
    other = VehicleParams(surfaces=[dict(SCENARIO_SURFACES[0], K_L=26.0), *SCENARIO_SURFACES[1:]])
    with pytest.raises(ValueError, match=r"vehicle.surfaces\[0\] \('fin'\) coefficients"):
        check_model(build_model(vehicle, "plugin"), other)
    turned = VehicleParams(surfaces=[dict(SCENARIO_SURFACES[0], deflection={"axis": [1, 0, 0],
                                                                             "angle": 0.2})])
    with pytest.raises(ValueError, match=r"vehicle.surfaces\[0\] \('fin'\) forward_axis"):
        check_model(build_model(VehicleParams(surfaces=SCENARIO_SURFACES[:1]), "plugin"), turned)
    with pytest.raises(ValueError, match=r"vehicle.surfaces\[0\] \('fin'\) is not a surface body"):
        check_model(build_model(VehicleParams(), "plugin"), turned)


def test_a_surface_given_by_its_area_is_its_coefficients():
    # K = rho A C / 2 at the vehicle's fluid density: the same Surface as the K_ form
    from movingmass.params import VehicleParams
    from movingmass.scenario import parse_scenario

    rho, area = 1025.0, 0.03
    by_area = {"name": "fin", "position": [0, 0, -0.7], "area": area, "lift_slope": 2.5,
               "lift_zero": 0.1, "drag_zero": 0.02, "drag_slope": 0.4, "side_slope": -0.3}
    by_k = {"name": "fin", "position": [0, 0, -0.7], "K_L": rho * area * 2.5 / 2,
            "K_L0": rho * area * 0.1 / 2, "K_D0": rho * area * 0.02 / 2,
            "K_D": rho * area * 0.4 / 2, "K_beta": rho * area * -0.3 / 2}
    a = VehicleParams(fluid_density=rho, surfaces=[by_area]).arrays()
    b = VehicleParams(fluid_density=rho, surfaces=[by_k]).arrays()
    np.testing.assert_array_equal(a.surface_coeffs, b.surface_coeffs)
    with pytest.raises(ValueError, match=r"vehicle.surfaces\[0\] gives both an area form and \['K_L'\]"):
        parse_scenario({"vehicle": {"surfaces": [dict(by_area, K_L=1.0)]}})
    with pytest.raises(ValueError, match=r"vehicle.surfaces\[0\].area is required"):
        parse_scenario({"vehicle": {"surfaces": [{"name": "fin", "position": [0, 0, 0],
                                                   "lift_slope": 2.0}]}})


def test_reference_refuses_a_model_s_unlisted_surface_that_mujoco_does_not_hold_straight(tmp_path, capsys):
    # The Slocum's rudder on a bare motor instead of its position servo: at ctrl 0 nothing holds
    # the hinge, so the fin swings with the flow in MuJoCo; the reference cannot fly that, so
    # simulate --model reference refuses in one line naming the surface and the options, exit 2,
    # nothing written (the scenario lacks the rudder: with_model_surfaces would add it).
    import json

    from movingmass._paths import data_dir
    from movingmass.cli import main
    from movingmass.mujoco.model import template_path

    servo = '<position name="rudder" joint="rudder" kp="0.5" kv="0.05" ctrllimited="true"\n              ctrlrange="-0.425 0.425"/>'
    xml = template_path("slocum").read_text()
    assert servo in xml
    (tmp_path / "slocum_motor.xml").write_text(xml.replace(servo, '<motor name="rudder" joint="rudder"/>'))
    sc = json.loads((data_dir("scenarios") / "slocum_g2.json").read_text())
    sc["model"] = str(tmp_path / "slocum_motor.xml")
    sc["vehicle"]["surfaces"] = []
    sc["t_final"] = 0.1
    (tmp_path / "sc.json").write_text(json.dumps(sc))
    out = tmp_path / "run.npz"
    assert main(["simulate", "--scenario", str(tmp_path / "sc.json"), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "'rudder'" in err and "vehicle.surfaces" in err and "--model mujoco" in err, err
    assert not out.exists()
