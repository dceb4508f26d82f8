"""The mechanism reader (movingmass.mujoco.mechanism) on today's models and the test vehicles of
tests/fixtures/: bodies, joints and actuators found by the model's structure, not by name, and
the bodies' positions and velocities against kinematics written out by hand."""

from pathlib import Path

import mujoco
import numpy as np
import pytest

from movingmass._linalg import quat_to_mat
from movingmass.mujoco.layout import VehicleLayout
from movingmass.mujoco.mechanism import read_mechanism
from movingmass.mujoco.model import build_multi_spec, read_template, template_path
from movingmass.params import VehicleParams

FIXTURES = Path(__file__).parent / "fixtures"


def load(name: str) -> mujoco.MjModel:
    return read_template(FIXTURES / f"{name}.xml").compile()


@pytest.mark.parametrize("model", ["movingmass", "glider", "slocum"])
def test_todays_vehicles_are_one_mass_on_three_slides(model):
    m = read_template(template_path(model)).compile()
    mech = read_mechanism(m)
    lay = VehicleLayout(m)
    assert mech.names == ("mass",)
    (body,) = mech.bodies
    assert body.kind == "three_slides"
    np.testing.assert_array_equal(body.qpos, lay.qpos_slide)
    np.testing.assert_array_equal(body.dofs, lay.dof_slide)
    assert [a.id for a in body.actuators] == list(lay.actuators)
    assert {a.kind for a in body.actuators} == {"motor"}
    np.testing.assert_array_equal(mech.qpos_free, lay.qpos_free)
    np.testing.assert_array_equal([j.range for j in body.joints], lay.ranges)


def test_two_mass_vehicle():
    m = load("two_mass")
    mech = read_mechanism(m)
    assert mech.names == ("fore", "aft")
    assert [b.kind for b in mech.bodies] == ["three_slides", "three_slides"]
    assert [b.mass for b in mech.bodies] == [6.0, 4.0]
    assert mech.total_mass == 10.0
    assert [a.name for a in mech["aft"].actuators] == ["aft_fx", "aft_fy", "aft_fz"]
    with pytest.raises(KeyError, match="no internal body 'mass'"):
        mech["mass"]


def test_eccentric_battery_vehicle():
    m = load("eccentric_battery")
    mech = read_mechanism(m)
    assert mech.names == ("ballast", "battery")
    ballast, battery = mech.bodies
    assert ballast.kind == "fixed" and not ballast.joints and not ballast.actuators
    assert battery.kind == "slide_hinge"
    assert [j.kind for j in battery.joints] == ["slide", "hinge"]
    servo = {a.joint: a for a in battery.actuators}
    assert servo["pitch_drive"].kind == "position"
    assert (servo["pitch_drive"].kp, servo["pitch_drive"].kv) == (2000.0, 200.0)
    assert (servo["roll_drive"].kp, servo["roll_drive"].kv) == (50.0, 5.0)
    np.testing.assert_array_equal(battery.ipos, [0.05, 0.0, 0.0])


def test_positions_and_velocities_match_the_kinematics_by_hand():
    """The battery at slide x, roll theta is at r = (d cos theta, d sin theta, x) in hull axes, with
    r-dot = (-d sin theta, d cos theta, 0) theta-dot + (0, 0, x-dot) and spin theta-dot e3, whatever
    the hull's pose and velocity (hull velocities drawn at random)."""
    m = load("eccentric_battery")
    mech = read_mechanism(m)
    battery = mech["battery"]
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.normal(size=4)
        d.qpos[mech.qpos_free] = np.concatenate([rng.normal(size=3), q / np.linalg.norm(q)])
        d.qvel[mech.dof_free] = rng.normal(size=6)
        x, th, xd, thd = rng.uniform(-0.2, 0.2), rng.uniform(-3, 3), rng.normal(), rng.normal()
        d.qpos[battery.qpos] = (x, th)
        d.qvel[battery.dofs] = (xd, thd)
        mujoco.mj_forward(m, d)
        r = mech.positions(d)
        np.testing.assert_allclose(r[0], [0, 0, -0.2], atol=1e-15)
        np.testing.assert_allclose(r[1], [0.05 * np.cos(th), 0.05 * np.sin(th), x], atol=1e-15)
        v = mech.velocities(m, d)
        np.testing.assert_allclose(v[0], 0.0, atol=1e-14)
        np.testing.assert_allclose(v[1], [-0.05 * np.sin(th) * thd, 0.05 * np.cos(th) * thd, xd], atol=1e-14)
        w = mech.angular_velocities(m, d)
        np.testing.assert_allclose(w[1], [0, 0, thd], atol=1e-14)
        np.testing.assert_allclose(w[0], 0.0, atol=1e-14)
        R = quat_to_mat(d.qpos[mech.qpos_free[3:]])
        np.testing.assert_allclose(d.xipos[battery.id], d.qpos[mech.qpos_free[:3]] + R @ r[1], atol=1e-14)


def test_a_prefixed_vehicle_of_a_multi_vehicle_model():
    spec = build_multi_spec([("v1/", VehicleParams(), (0, 0, 0)), ("v2/", VehicleParams(), (3, 0, 0))], "none")
    m = spec.compile()
    mech = read_mechanism(m, "v2/")
    assert mech.hull_name == "v2/hull" and mech.names == ("v2/mass",)
    assert mech.bodies[0].joints[0].qpos == VehicleLayout(m, "v2/").qpos_slide[0]
    with pytest.raises(ValueError, match="cannot tell which is the hull"):
        read_mechanism(_two_free_bodies())


def _two_free_bodies() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body name="a"><freejoint/><geom size="0.1"/></body>'
        '<body name="b"><freejoint/><geom size="0.1"/></body></worldbody></mujoco>')


def test_kinds_and_refusals():
    xml = ('<mujoco><worldbody><body name="boat"><freejoint/><geom size="0.1"/>'
           '<body name="s"><joint name="j1" type="slide" axis="0 0 1"/><geom size="0.01"/></body>'
           '<body name="h"><joint name="j2" type="hinge" axis="1 0 0"/><geom size="0.01" pos="0.1 0 0"/></body>'
           '<body name="o"><joint name="j3" type="hinge" axis="1 0 0"/><joint name="j4" type="slide" axis="0 1 0"/>'
           '<geom size="0.01"/></body>%s</body></worldbody>'
           '<actuator><velocity joint="j1" kv="3"/></actuator></mujoco>')
    mech = read_mechanism(mujoco.MjModel.from_xml_string(xml % ""))
    assert mech.hull_name == "boat"
    assert [b.kind for b in mech.bodies] == ["slide", "hinge", "other"]
    assert mech["s"].actuators[0].kind == "other"
    ball = '<body name="b"><joint name="jb" type="ball"/><geom size="0.01"/></body>'
    with pytest.raises(ValueError, match="'jb' of internal body 'b' is a ball joint"):
        read_mechanism(mujoco.MjModel.from_xml_string(xml % ball))
    ref = '<body name="r"><joint name="jr" type="slide" ref="0.1"/><geom size="0.01"/></body>'
    with pytest.raises(ValueError, match="'jr' of internal body 'r' has ref"):
        read_mechanism(mujoco.MjModel.from_xml_string(xml % ref))


def test_arrays_by_body_name():
    """One entry per internal body, named without the vehicle's prefix; for today's vehicle the
    body 'mass' gives today's mass_position and mass_velocity (VehicleLayout's, to round-off of
    MuJoCo's kinematics: 1e-15 m)."""
    spec = build_multi_spec([("v1/", VehicleParams(), (0, 0, 0))], "none")
    m = spec.compile()
    d = mujoco.MjData(m)
    lay = VehicleLayout(m, "v1/")
    rng = np.random.default_rng(4)
    q = rng.normal(size=4)
    d.qpos[lay.qpos_free] = np.concatenate([rng.normal(size=3), q / np.linalg.norm(q)])
    d.qvel[:] = rng.normal(size=m.nv)
    d.qpos[lay.qpos_slide] = (0.01, -0.02, 0.2)
    mujoco.mj_forward(m, d)
    arrays = read_mechanism(m, "v1/").arrays(m, d)
    assert sorted(arrays) == ["internal/mass/joint_velocities", "internal/mass/joints",
                              "internal/mass/position", "internal/mass/velocity"]
    s = lay.get_state(d)
    np.testing.assert_allclose(arrays["internal/mass/position"], s.mass_position, rtol=0, atol=1e-15)
    np.testing.assert_allclose(arrays["internal/mass/velocity"], s.mass_velocity, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(arrays["internal/mass/joints"], s.mass_position)

    m = load("eccentric_battery")
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    arrays = read_mechanism(m).arrays(m, d)
    assert "internal/ballast/position" in arrays and "internal/ballast/joints" not in arrays
    assert arrays["internal/battery/joints"].shape == (2,)
