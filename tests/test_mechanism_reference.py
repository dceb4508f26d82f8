"""``--model reference`` on a scenario read by its mechanism (movingmass.mechanism_reference;
docs/model.md, "The reference of a mechanism scenario"): the several-mass reference of the MJCF
against MuJoCo on the made-up tandem vehicle (tests/fixtures/tandem) and on free point masses
(tests/fixtures/two_mass.xml, also in a current with a pumped engine), and its refusals.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from movingmass.cli import main
from movingmass.driver import simulate
from movingmass.mujoco import plugin
from movingmass.scenario import load_scenario

pytestmark = pytest.mark.skipif(not plugin.load(), reason=f"native plugin not available: {plugin.REASON}")

TANDEM = Path(__file__).parent / "fixtures" / "tandem"
SCENARIO = TANDEM / "tandem.json"


def _held(tmp_path, stiffness: float, setpoints=None) -> Path:
    """The tandem vehicle with both masses' servos stiffened (omega 200 sqrt(stiffness) rad/s,
    critically damped) and a 1 s scenario that starts the masses at rest at their set-points
    (the rudder at 0, where MuJoCo starts it)."""
    kt, kr = 2.4e5 * stiffness, 616.0 * stiffness       # 6 kg slide; 0.0154 kg m^2 about the hinge
    text = (TANDEM / "tandem.xml").read_text()
    for old, new in (('kp="2000" kv="200"', f'kp="{kt!r}" kv="{float(2 * np.sqrt(kt * 6.0))!r}"'),
                     ('kp="50" kv="1"', f'kp="{kr!r}" kv="{float(2 * np.sqrt(kr * 0.0154))!r}"')):
        assert old in text
        text = text.replace(old, new)
    folder = tmp_path / f"k{stiffness}"
    folder.mkdir()
    (folder / "tandem.xml").write_text(text)
    data = json.loads(SCENARIO.read_text())
    data.update(model=str(folder / "tandem.xml"), t_final=1.0)
    data["initial"]["masses"] = {"trim_battery": {"joints": [0.1]}, "roll_weight": {"joints": [0.3]}}
    data["controller"]["setpoints"] = setpoints or {"trim_servo": 0.1, "roll_servo": 0.3}
    (folder / "s.json").write_text(json.dumps(data))
    return folder / "s.json"


def test_reference_holds_the_servos_ideal_and_mujoco_converges_to_it(tmp_path):
    # The reference holds each servo's body at its set-point (an ideal servo); MuJoCo's servo
    # sags from it by load / kp, so the two part by O(1/kp). Bounds from the static sag: the
    # trim battery's load is at most its weight, 6 kg g = 59 N, so its sag at kp = 2.4e5 N/m is
    # at most 2.5e-4 m (the roll weight's smaller); the masses' centre of mass moves by less,
    # and the hull by at most 10 kg / 72.45 kg of it, 3.4e-5 m. Measured at 1 s: 1.5e-4 m and
    # 1.9e-5 m. Doubling kp halves both (first order in 1/kp: measured ratios 2.00), which a
    # difference in the mass model (a wrong inertia, path or force) would not.
    err = []
    for k in (1.0, 2.0):
        sc = load_scenario(_held(tmp_path, k))
        a, b = simulate(sc, "mujoco"), simulate(sc, "reference")
        assert b.model == "reference" and set(b.internal) >= {"internal/trim_battery/position",
                                                              "internal/roll_weight/position"}
        err.append([np.abs(a.states.mass_position - b.states.mass_position).max(),
                    np.abs(a.states.position - b.states.position).max(),
                    np.abs(a.states.quaternion - b.states.quaternion).max()])
    err = np.array(err)
    assert err[0, 0] < 59.0 / 2.4e5 and err[0, 1] < 10.0 / 72.45 * 59.0 / 2.4e5, err
    ratio = err[0] / err[1]
    assert np.all((1.8 < ratio) & (ratio < 2.2)), ratio


def test_shipped_tandem_scenario_is_refused_in_one_line(tmp_path, capsys):
    # tandem.json starts the trim battery at 0 with its servo at 0.1 m: not an ideal servo's.
    out = tmp_path / "t.npz"
    rc = main(["simulate", "--scenario", str(SCENARIO), "--model", "reference", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "initial.masses.trim_battery" in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


@pytest.mark.parametrize("setpoints, field", [
    ({"trim_servo": [[0.0, 0.1], [1.0, 0.2]], "roll_servo": 0.3}, "controller.setpoints"),
    ({"trim_servo": 0.1, "roll_servo": 0.3, "rudder_servo": 0.2}, "controller.setpoints.rudder_servo"),
])
def test_what_the_reference_cannot_hold_is_refused_naming_the_field(tmp_path, capsys, setpoints, field):
    path = _held(tmp_path, 1.0, setpoints)
    out = tmp_path / "t.npz"
    rc = main(["simulate", "--scenario", str(path), "--model", "reference", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and field in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def _twin(sc, keys=("position", "mass_position"), bound=1e-10):
    """(MuJoCo's run, the reference's) of a scenario on the two free masses (fore, aft), after
    asserting that they agree within ``bound`` [m, m/s] in ``keys`` and the masses' positions."""
    a, b = simulate(sc, "mujoco"), simulate(sc, "reference")
    for key in keys:
        assert np.abs(getattr(a.states, key) - getattr(b.states, key)).max() < bound, key
    for name in ("fore", "aft"):
        key = f"internal/{name}/position"
        assert np.abs(a.internal[key] - b.internal[key]).max() < bound, key
    return a, b


def test_free_masses_under_constant_motor_forces_match_mujoco(tmp_path):
    # tests/fixtures/two_mass.xml: 6 kg and 4 kg on three slides each with motors, the z forces
    # holding their weight, for 1 s (inside the slides' ranges: the reference has no walls).
    # Point masses in both models, so like with like: RK4 at 1 ms (O(dt^4)) against DOP853 at
    # 1e-12, as the one-mass runs of docs/reliability.md (1e-13..1e-10 m). Measured: 1e-13 m
    # (hull), 1.2e-12 m (the masses' centre); bound 1e-10 m. A force on the wrong axis or with
    # the wrong sign moves them by ~1e-2 m.
    data = {"name": "two", "model": str(Path(__file__).parent / "fixtures" / "two_mass.xml"),
            "initial": {"quaternion": [0.0, 0.9986295347545738, 0.05233595624294383, 0.0],
                        "velocity": [0.3, 0.0, 0.05], "angular_velocity": [0.002, -0.001, 0.003],
                        "masses": {"fore": {"joints": [0.0, 0.0, 0.1], "joint_velocities": [0.0, 0.001, 0.0]},
                                   "aft": {"joints": [0.0, 0.01, -0.1]}}},
            "controller": {"setpoints": {"fore": [0.0, 0.0, -6 * 9.81], "aft": [0.0, 0.0, -4 * 9.81]}},
            "t_final": 1.0, "dt": 0.001}
    path = tmp_path / "two.json"
    path.write_text(json.dumps(data))
    a, b = _twin(load_scenario(path))


def _two_mass_pumped(tmp_path) -> Path:
    """tests/fixtures/two_mass.xml with Fossen damping on the hull (so the current matters beyond
    a drift) and a buoyancy engine off the centre of buoyancy (so its buoyancy also pitches the
    hull): site "engine" at (0.02, 0, -0.1) m, actuator "pump" at +-1e-5 m^3/s within +-5e-4 m^3
    (models/seawing's)."""
    text = (Path(__file__).parent / "fixtures" / "two_mass.xml").read_text()
    edits = (('<config key="centre" value="0.0 0.0 0.0"/>',
              '<config key="centre" value="0.0 0.0 0.0"/>\n'
              '        <config key="engine" value="pump"/>\n'
              '        <config key="damping_linear" value="4 4 1 30 30 5"/>\n'
              '        <config key="damping_quadratic" value="2 2 0.5 40 40 8"/>'),
             ('<body name="fore" pos="0 0 0">',
              '<site name="engine" pos="0.02 0 -0.1"/>\n      <body name="fore" pos="0 0 0">'),
             ('<actuator>',
              '<actuator>\n    <general name="pump" site="engine" dyntype="integrator" gaintype="fixed" '
              'gainprm="0" biastype="none" ctrllimited="true" ctrlrange="-1e-05 1e-05" '
              'actlimited="true" actrange="-0.0005 0.0005"/>'))
    for old, new in edits:
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    (tmp_path / "pumped.xml").write_text(text)
    return tmp_path / "pumped.xml"


def _pumped_scenario(tmp_path, current, pump_rate, name) -> Path:
    """The free-mass scenario below on :func:`_two_mass_pumped`, 1 s, with ``current`` [m/s] and
    controller.pump_rate ``pump_rate``, 0.5 s."""
    data = {"name": name, "model": str(_two_mass_pumped(tmp_path)),
            "initial": {"quaternion": [0.0, 0.9986295347545738, 0.05233595624294383, 0.0],
                        "velocity": [0.3, 0.0, 0.05], "angular_velocity": [0.002, -0.001, 0.003],
                        "engine_volume": 1e-4,
                        "masses": {"fore": {"joints": [0.0, 0.0, 0.1], "joint_velocities": [0.0, 0.001, 0.0]},
                                   "aft": {"joints": [0.0, 0.01, -0.1]}}},
            "controller": {"setpoints": {"fore": [0.0, 0.0, -6 * 9.81], "aft": [0.0, 0.0, -4 * 9.81]},
                           "pump_rate": pump_rate},
            "environment": {"current": current},
            "t_final": 0.5, "dt": 0.001}
    path = tmp_path / f"{name}.json"
    path.write_text(json.dumps(data))
    return path


def test_free_masses_in_a_current_with_the_pump_match_mujoco(tmp_path):
    # The free-mass vehicle above with damping and an engine, in a current (0.2, -0.1, 0.05) m/s
    # (a vertical part too) while the pump runs a triangle up to 1e-5 m^3/s and back in 0.5 s, started
    # 1e-4 m^3 into its range: `simulate --model reference` against `--model mujoco`, the same
    # equations (point masses in both), RK4 at 1 ms against DOP853 at 1e-12 in the water's
    # frame. Bounds as above, 1e-10 m; the engine volume 1e-11 m^3 (DOP853's atol 1e-12, times
    # 10; RK4 integrates the piecewise-linear rate exactly). Measured (0.5 s): hull 1.7e-12 m,
    # its velocity 1.3e-11 m/s, the masses 1.7e-12 m, dV 3.4e-13 m^3. Not vacuous: without the
    # current, or without the pump, the reference's run is 8.4e-3 m, or 1.4e-5 m, away.
    current, rate = [0.2, -0.1, 0.05], [[0.0, 0.0], [0.25, 1e-5], [0.5, 0.0]]
    a, b = _twin(load_scenario(_pumped_scenario(tmp_path, current, rate, "both")),
                 ("position", "mass_position", "velocity"))
    assert np.abs(a.states.engine_volume - b.states.engine_volume).max() < 1e-11
    assert b.states.engine_volume[-1] - b.states.engine_volume[0] == pytest.approx(2.5e-6, rel=1e-9)
    for other, gap in (({"current": [0.0, 0.0, 0.0], "pump_rate": rate}, 1e-3),   # measured 8.4e-3 m
                       ({"current": current, "pump_rate": []}, 5e-6)):            # measured 1.4e-5 m
        run = simulate(load_scenario(_pumped_scenario(tmp_path, name="other", **other)), "reference")
        assert np.abs(run.states.position - b.states.position).max() > gap, other


def test_a_pump_on_a_mechanism_without_an_engine_is_refused(tmp_path, capsys):
    # two_mass.xml has no engine: the scenario's pump_rate is refused in one line (exit 2), not
    # silently ignored by either model.
    data = json.loads(_pumped_scenario(tmp_path, [0.0, 0.0, 0.0], [[0.0, 1e-6]], "x").read_text())
    data["model"] = str(Path(__file__).parent / "fixtures" / "two_mass.xml")
    data["initial"]["engine_volume"] = 0.0
    path = tmp_path / "noengine.json"
    path.write_text(json.dumps(data))
    out = tmp_path / "t.npz"
    rc = main(["simulate", "--scenario", str(path), "--model", "reference", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "pump_rate" in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()


def test_seawing_read_by_its_mechanism_flies_the_reference_in_a_current_with_its_pump(tmp_path):
    # models/seawing with no "vehicle": its battery, a rigid body on a slide and a hinge under two
    # motors (ctrl 0 here: it swings freely, a pendulum about the long axis from 0.3 rad), is the
    # reference's JointMass with its full inertia, so the two models are the same equations, like
    # with like: RK4 at 1 ms against DOP853 at 1e-12 in the frame of the water, 0.05 m/s toward
    # -y, the pump a triangle up to 1e-5 m^3/s and back in 0.5 s. Bounds as above, 1e-10 m (rad,
    # m/s) and 1e-11 m^3; measured 8.0e-13 m (hull), 5.4e-14 (quaternion), 6.3e-13 m (battery),
    # 5.9e-12 m/s, 4.3e-13 m^3. Not vacuous: the battery moves 7.5e-3 m, its hinge 0.65 rad.
    data = {"name": "seawing", "model": "seawing",
            "initial": {"quaternion": [0.0, 1.0, 0.0, 0.0], "velocity": [0.3, 0.0, 0.0],
                        "masses": {"battery": {"joints": [0.401672, 0.3]}}},
            "controller": {"setpoints": {"battery": [0.0, 0.0]},
                           "pump_rate": [[0.0, 0.0], [0.25, 1e-5], [0.5, 0.0]]},
            "environment": {"current": [0.0, -0.05, 0.0]},
            "t_final": 0.5, "dt": 0.001}
    path = tmp_path / "seawing.json"
    path.write_text(json.dumps(data))
    sc = load_scenario(path)
    a, b = simulate(sc, "mujoco"), simulate(sc, "reference")
    for key in ("position", "quaternion", "mass_position", "velocity"):
        assert np.abs(getattr(a.states, key) - getattr(b.states, key)).max() < 1e-10, key
    key = "internal/battery/position"
    assert np.abs(a.internal[key] - b.internal[key]).max() < 1e-10
    assert np.abs(a.states.engine_volume - b.states.engine_volume).max() < 1e-11
    assert np.abs(b.internal[key][-1] - b.internal[key][0]).max() > 5e-3
    assert np.ptp(a.internal["internal/battery/joints"][:, 1]) > 0.5


def test_a_free_mass_pushed_past_its_slide_stops_the_reference_naming_the_joint(tmp_path, capsys):
    # two_mass.xml's fore mass pushed along its x slide (range +-0.08 m) by 60 N, 10 m/s^2 on
    # 6 kg: it reaches the end within ~0.13 s, where MuJoCo's limit stops it and the reference
    # has none. The run stops in one line naming the joint (exit 3), nothing written; the same
    # scenario for 0.1 s (inside the range) runs.
    data = json.loads(_pumped_scenario(tmp_path, [0.0, 0.0, 0.0], [], "x").read_text())
    data["model"] = str(Path(__file__).parent / "fixtures" / "two_mass.xml")
    data["initial"]["engine_volume"] = 0.0
    data["controller"] = {"setpoints": {"fore": [60.0, 0.0, -6 * 9.81], "aft": [0.0, 0.0, -4 * 9.81]}}
    path = tmp_path / "push.json"
    path.write_text(json.dumps(data))
    out = tmp_path / "t.npz"
    rc = main(["simulate", "--scenario", str(path), "--model", "reference", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 3 and "joint 'fore_x'" in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()
    assert main(["simulate", "--scenario", str(path), "--model", "reference", "--t-final", "0.1",
                 "--out", str(out)]) == 0


def test_scheduled_motor_forces_match_mujoco(tmp_path):
    # The free-mass vehicle with its fore mass pushed along its x slide by a schedule in
    # controller.setpoints (a force ramp 0 -> 5 N -> -5 N, linear between rows at whole ms, held
    # after; the mass ends 3.8 cm along, inside its +-8 cm) and its z force held: the reference's
    # force is the same linear interpolation as MuJoCo's ctrl, set at every RK4 stage. Like with
    # like (point masses), RK4 at 1 ms against DOP853, whose error at the rows' kinks it controls
    # to its tolerance: bounds as above, 1e-10 m; measured 1.1e-13 m (hull), 2.1e-12 m (masses).
    # Not vacuous: the held-force run is > 1e-3 m away.
    data = json.loads(_pumped_scenario(tmp_path, [0.0, 0.0, 0.0], [], "x").read_text())
    data["model"] = str(Path(__file__).parent / "fixtures" / "two_mass.xml")
    data["initial"]["engine_volume"] = 0.0
    fz = -6 * 9.81
    data["controller"] = {"setpoints": {"fore": [[0.0, 0.0, 0.0, fz], [0.2, 5.0, 0.0, fz],
                                                 [0.4, -5.0, 0.0, fz]],
                                        "aft": [0.0, 0.0, -4 * 9.81]}}
    path = tmp_path / "ramp.json"
    path.write_text(json.dumps(data))
    a, b = _twin(load_scenario(path))
    data["controller"] = {"setpoints": {"fore": [0.0, 0.0, fz], "aft": [0.0, 0.0, -4 * 9.81]}}
    path.write_text(json.dumps(data))
    held = simulate(load_scenario(path), "reference")
    assert np.abs(held.internal["internal/fore/position"] - b.internal["internal/fore/position"]).max() > 1e-3
