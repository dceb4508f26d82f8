"""A one-mass control law flown on a mechanism's moving body (mujoco.simulate.point_mass_drive;
docs/model.md, "A one-mass controller on a mechanism"): the shipped Seawing spiral scenario flies
through ``movingmass simulate --model mujoco`` and stays on its spiral; the drive's ctrl is
battery_controls' hold; vehicles it cannot drive are refused in one line naming the field.
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from movingmass._linalg import quat_to_mat
from movingmass.analysis.glide import battery_controls
from movingmass.analysis.seawing import CONTROLS, SCENARIO, seawing, spiral
from movingmass.cli import main
from movingmass.mujoco import plugin
from movingmass.mujoco.battery import eccentric_battery
from movingmass.mujoco.layout import VehicleLayout
from movingmass.mujoco.model import MODELS_DIR
from movingmass.mujoco.simulate import place_point_mass, point_mass_drive
from movingmass.scenario import load_scenario

pytestmark = pytest.mark.skipif(not plugin.load(), reason=f"native plugin not available: {plugin.REASON}")

XML = MODELS_DIR / "seawing" / "seawing.xml"
FIXTURES = MODELS_DIR.parent / "tests" / "fixtures"
ROLL = np.radians(CONTROLS["roll_deg"])


@pytest.fixture(scope="module")
def solved():
    return spiral(*seawing())


def _on_spiral(s, xml_text=None):
    """models/seawing's MjModel (or ``xml_text``'s) and MjData on spiral s, the battery placed by
    place_point_mass."""
    m = (mujoco.MjModel.from_xml_path(str(XML)) if xml_text is None
         else mujoco.MjModel.from_xml_string(xml_text))
    d = mujoco.MjData(m)
    lay = VehicleLayout(m)
    lay.set_state(d, s.state())
    place_point_mass(m, d, lay, lay.mechanism.moving[0].id, s.mass_position, np.zeros(3))
    mujoco.mj_forward(m, d)
    return m, d, lay


def test_placed_battery_is_the_one_mass_position(solved):
    # Gauss-Newton on MuJoCo's kinematics finds Zhang's joints (r_rx, gamma) = (0.4216 m, 45 deg)
    # from the point mass's position: round-off of the kinematics, 1e-15.
    m, d, lay = _on_spiral(solved)
    np.testing.assert_allclose(d.qpos[7:9], [CONTROLS["slide"], ROLL], rtol=0, atol=1e-14)
    with pytest.raises(ValueError, match="initial.mass_position"):   # off the battery's circle
        place_point_mass(m, d, lay, lay.mechanism.moving[0].id, [0.4216, 0.0, 0.05], np.zeros(3))


# Seawing's battery (diag 0.02, 0.17, 0.17 kg m^2: symmetric about e1, so Omega x I Omega has
# no e1 part) and one of diag 0.1, 0.17, 0.25 kg m^2 (e1 part (I3 - I2) Omega2 Omega3 ~ 2e-7 N m).
@pytest.mark.parametrize("inertia", ["0.02 0.17 0.17", "0.1 0.17 0.25"])
def test_hold_law_on_the_battery_is_battery_controls(solved, inertia):
    # On the spiral, with the hold controller of the scenario (its set-point the spiral's mass
    # position, its feed-forward the point mass's holding force), the drive's (slide force,
    # hinge torque) is the independent battery_controls of analysis/glide.py: e1 . u and
    # e1 . (r x u + Omega x I Omega), I the model's battery inertia. Round-off: the PD's K =
    # 2e4 N/m times the placed position's ~1e-16 m (a JSON round trip, the Gauss-Newton solve)
    # plus that of ~60 N forces; 1e-11 N (measured 1.1e-12). The asymmetric battery's gyroscopic
    # torque is 1e4 times that, so leaving it out would fail there.
    text = XML.read_text().replace('diaginertia="0.02 0.17 0.17"', f'diaginertia="{inertia}"')
    assert f'diaginertia="{inertia}"' in text
    text = text.replace('file="', f'file="{XML.parent}/')
    m, d, lay = _on_spiral(solved, text)
    sc = load_scenario(SCENARIO)
    ctrl = point_mass_drive(m, lay, sc.controller.build())(d)
    battery = eccentric_battery(m)
    np.testing.assert_allclose(ctrl, battery_controls(solved, battery, ROLL), rtol=0, atol=1e-11)
    om = solved.angular_velocity
    gyro = np.cross(om, battery.inertia_at(ROLL) @ om)[0]
    assert abs(gyro) < 1e-20 if inertia.endswith("0.17") else abs(gyro) > 1e4 * 1e-11


def test_linear_law_shortcut_is_the_state_path(solved):
    # A linear law (control.linear) is evaluated from d's kinematics without building the State;
    # off the spiral (joints and their rates moved) it gives the State path's ctrl: round-off of
    # ~1e2 N forces, 1e-11 N.
    m, d, lay = _on_spiral(solved)
    d.qpos[7:9] += [0.01, -0.2]
    d.qvel[6:8] = [0.03, 0.4]
    d.qvel[3:6] += [0.1, -0.05, 0.2]
    mujoco.mj_forward(m, d)
    law = load_scenario(SCENARIO).controller.build()
    fast = point_mass_drive(m, lay, law)(d)
    slow = point_mass_drive(m, lay, lambda t, s: law(t, s))(d)
    np.testing.assert_allclose(fast, slow, rtol=0, atol=1e-11)
    assert np.abs(fast - point_mass_drive(m, lay, law)(_on_spiral(solved)[1])).max() > 1.0   # it moved


def test_scenario_flies_in_mujoco_and_stays_on_its_spiral(tmp_path, capsys):
    # `movingmass simulate --model mujoco` on the shipped scenario (1 s: 1000 RK4 steps). The
    # spiral is a relative equilibrium: speed, angular velocity (body axes) and the battery's
    # joints stay constant up to RK4's O(dt^4) shift and the root solve's residual (test_seawing:
    # 4e-14 at worst over 20 s); 1e-12 is above both.
    out = tmp_path / "sw.npz"
    rc = main(["simulate", "--scenario", str(SCENARIO), "--model", "mujoco", "--t-final", "1",
               "--out", str(out), "--json"])
    assert rc == 0, capsys.readouterr().err
    z = np.load(out)
    for key in ("velocity", "angular_velocity", "mass_position", "internal/battery/joints"):
        assert np.abs(z[key] - z[key][0]).max() < 1e-12, key
    np.testing.assert_allclose(z["internal/battery/joints"][0], [CONTROLS["slide"], ROLL], rtol=0, atol=1e-14)
    assert np.abs(z["internal/battery/joint_velocities"]).max() < 1e-12
    # And with --model reference (the one-mass vehicle): the paths part by the battery's own
    # inertia, which moves the spiral's pitch by 3e-7 rad (test_seawing): over 1 s at 0.49 m/s
    # at most 1.5e-7 m. Measured 1.3e-9 m.
    ref = tmp_path / "sw_ref.npz"
    assert main(["simulate", "--scenario", str(SCENARIO), "--model", "reference", "--t-final", "1",
                 "--out", str(ref), "--json"]) == 0
    assert np.abs(np.load(ref)["position"] - z["position"]).max() < 1.5e-7


@pytest.mark.parametrize("xml, message", [
    (FIXTURES / "tandem" / "tandem.xml", "controller.type: a one-mass control law drives one moving body"),
    (FIXTURES / "eccentric_battery.xml", "controller.type: a one-mass control law needs one motor"),
])
def test_vehicles_the_law_cannot_drive_are_refused(xml, message):
    m = mujoco.MjModel.from_xml_path(str(xml))
    with pytest.raises(ValueError, match=message):
        point_mass_drive(m, VehicleLayout(m), lambda t, s: np.zeros(3))


def test_unreachable_initial_mass_is_one_line_and_exit_2(tmp_path, capsys):
    data = json.loads(SCENARIO.read_text())
    data["model"] = str(XML)
    data["initial"]["mass_position"] = [0.4216, 0.0, 0.05]   # 5 cm below the axis: R is 14 mm
    data["controller"]["setpoint"] = [0.4216, 0.0, 0.05]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    out = tmp_path / "bad.npz"
    rc = main(["simulate", "--scenario", str(path), "--model", "mujoco", "--t-final", "0.1", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "initial.mass_position" in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_pump_flies_on_the_mechanism_and_matches_the_reference(tmp_path):
    # The seawing scenario with its engine pumping (the rate a triangle up to 1e-5 m^3/s at 0.5 s
    # and back to 0 at 1 s): MuJoCo's pump (the act of actuator "pump", ctrl set at every stage)
    # against the reference's dV-dot. The volume is piecewise quadratic with its kink on a step,
    # which RK4 integrates exactly (round-off of ~3e-4 m^3: 1e-15 m^3, against the closed form);
    # DOP853 to its tolerances (atol 1e-12 on the state, the kink unresolved: measured 1e-12 m^3),
    # bound 1e-11.
    from movingmass.driver import simulate
    data = json.loads(SCENARIO.read_text())
    data["controller"]["pump_rate"] = [[0.0, 0.0], [0.5, 1e-5], [1.0, 0.0]]
    data["t_final"] = 1.0
    path = tmp_path / "pump.json"
    path.write_text(json.dumps(data))
    sc = load_scenario(path)
    a, b = simulate(sc, "mujoco"), simulate(sc, "reference")
    t, v0 = sc.times, sc.initial.engine_volume
    exact = v0 + np.where(t <= 0.5, 1e-5 * t**2, 2.5e-6 + 1e-5 * (t - 0.5) - 1e-5 * (t - 0.5) ** 2)
    np.testing.assert_allclose(a.states.engine_volume, exact, rtol=0, atol=1e-15)
    np.testing.assert_allclose(b.states.engine_volume, exact, rtol=0, atol=1e-11)
    assert a.states.engine_volume[-1] - a.states.engine_volume[0] > 4.9e-6   # it did pump (5e-6 m^3)
    # The paths part by the battery's own inertia, which moves the spiral's pitch by 3e-7 rad
    # (test_seawing): over 1 s at 0.49 m/s at most 1.5e-7 m. Measured 8.7e-9 m (1.3e-9 unpumped).
    assert np.abs(a.states.position - b.states.position).max() < 1.5e-7


def _column(tmp_path, K=2e4, inertia=None) -> Path:
    """The seawing scenario for 1 s in a column 1 kg/m^3 lighter at the surface than Seawing's
    1025 kg/m^3 (it loses buoyancy and leaves the spiral); the hold's gains K [N/m] critically
    damped on the 11 kg battery; ``inertia`` the battery's diaginertia (None: the MJCF's)."""
    data = json.loads(SCENARIO.read_text())
    data["environment"]["density_profile"] = [[0.0, 1024.0], [100.0, 1026.0]]
    data["t_final"] = 1.0
    data["controller"]["K"], data["controller"]["D"] = [K] * 3, [float(2 * np.sqrt(K * 11.0))] * 3
    folder = tmp_path / f"K{K:g}"
    folder.mkdir()
    if inertia is not None:
        text = XML.read_text()
        assert 'diaginertia="0.02 0.17 0.17"' in text
        (folder / "seawing.xml").write_text(text.replace('diaginertia="0.02 0.17 0.17"', f'diaginertia="{inertia}"'))
        data["model"] = str(folder / "seawing.xml")
    (folder / "s.json").write_text(json.dumps(data))
    return folder / "s.json"


def test_density_profile_reaches_the_mechanism_hull(tmp_path):
    # environment.density_profile is the water's, not the vehicle's: build_model writes it into
    # the MJCF's hull, in the plugin's config or the callback's text. The two backends agree
    # (twins: round-off of the column's integrals, 1e-10 m bound) and the column moves the path
    # (the vehicle loses 0.064 kg of buoyancy at the surface: ~1e-4 m in 1 s).
    from movingmass.driver import simulate
    sc = load_scenario(_column(tmp_path))
    a, c = simulate(sc, "mujoco", hydro="plugin"), simulate(sc, "mujoco", hydro="callback")
    assert np.abs(a.states.position - c.states.position).max() < 1e-10
    still = simulate(load_scenario(SCENARIO).with_(t_final=1.0), "mujoco", hydro="plugin")
    assert np.abs(still.states.position - a.states.position).max() > 1e-5


def test_in_a_column_mujoco_and_the_reference_part_by_the_hold_s_compliance(tmp_path):
    # Off the spiral the one-mass reference's battery moves on three slides held by the hold's
    # K (soft across the battery's joints, its radius and its lateral line), where MuJoCo's
    # joints hold it rigidly: the models part by O(1/K). With the battery's own inertia made
    # negligible (1e-6 kg m^2, what the one-mass vehicle leaves out), quadrupling K quarters the
    # gap (measured 2.8e-7 -> 7.3e-8 m in 1 s, ratio 3.8); a difference in the physics (the
    # column in one model only, a wrong drive) would not shrink with K.
    from movingmass.driver import simulate
    gaps = []
    for K in (2e4, 8e4):
        sc = load_scenario(_column(tmp_path, K, "1e-6 1e-6 1e-6"))
        a, b = simulate(sc, "mujoco"), simulate(sc, "reference")
        gaps.append(np.abs(a.states.position - b.states.position).max())
    assert gaps[0] < 1e-6 and 3.2 < gaps[0] / gaps[1] < 4.8, gaps


def test_a_mechanism_scenario_pumps_in_mujoco_and_the_reference_stops_at_the_joint_limit(tmp_path, capsys):
    # models/seawing read by its mechanism (no "vehicle"): its engine (actuator "pump" on the
    # hull's site) is read into the summary, so controller.pump_rate applies. The triangular rate
    # gives the closed-form volume (RK4 exact on the quadratic pieces: round-off, 1e-15 m^3).
    # The several-mass reference pumps too (tests/test_mechanism_reference.py), but here the
    # battery, started 0.2 m aft of its balance with no force on it, slides to the end of its
    # slide (-0.1 m) within 1 s, where MuJoCo's limit stops it and the reference has none: it
    # stops in one line naming the joint (exit 3), not flown wrong.
    data = {"name": "pumping", "model": "seawing",
            "initial": {"quaternion": [0.0, 1.0, 0.0, 0.0], "velocity": [0.3, 0.0, 0.0],
                        "masses": {"battery": {"joints": [0.2, 0.0]}}},
            "controller": {"setpoints": {"battery": [0.0, 0.0]},
                           "pump_rate": [[0.0, 0.0], [0.5, 1e-5], [1.0, 0.0]]},
            "t_final": 1.0, "dt": 0.001}
    path = tmp_path / "pumping.json"
    path.write_text(json.dumps(data))
    out = tmp_path / "p.npz"
    assert main(["simulate", "--scenario", str(path), "--model", "mujoco", "--out", str(out), "--json"]) == 0
    z = np.load(out)
    t = z["t"]
    exact = np.where(t <= 0.5, 1e-5 * t**2, 2.5e-6 + 1e-5 * (t - 0.5) - 1e-5 * (t - 0.5) ** 2)
    np.testing.assert_allclose(z["engine_volume"], exact, rtol=0, atol=1e-15)
    capsys.readouterr()
    rc = main(["simulate", "--scenario", str(path), "--model", "reference", "--out", str(tmp_path / "r.npz")])
    err = capsys.readouterr().err
    assert rc == 3 and "joint 'battery_slide'" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "r.npz").exists()
