"""Recorded schedules in a scenario (issue 16 item 6b's fields, docs/model.md "Schedules"): the
hold servo's set-point and the engine's volume, the same in the reference and in MuJoCo."""

from __future__ import annotations

import json

import numpy as np
import pytest

import movingmass
from movingmass.control import PUMP_TIME_CONSTANT
from movingmass.scenario import parse_scenario
from movingmass._paths import data_dir


def _slocum(**controller):
    d = json.loads((data_dir("scenarios") / "slocum_g2.json").read_text())
    d["controller"].update(controller)
    d["t_final"], d["output_interval"] = 6.0, 0.1
    return d


@pytest.mark.slow   # ~50 s on 2 loaded cores: DOP853 at 1e-12 on the stiff servo (K = 2e4 N/m)
def test_reference_and_mujoco_follow_the_same_schedules():
    sc = parse_scenario(_slocum(setpoint_schedule=[[0, 0, 0, 0.03], [3, 0.01, 0, 0.03]],
                                engine_volume_schedule=[[0, 0.0], [3, -1e-4]]))
    ref = movingmass.simulate(sc)
    mj = movingmass.simulate(sc, model="mujoco")
    # The same control and pump callables in both (evaluated at every stage): the usual
    # MuJoCo-vs-reference agreement of docs/validation.md (<= 1e-9 m over 20 s).
    assert np.abs(ref.states.position - mj.states.position).max() <= 1e-9
    assert np.abs(ref.states.engine_volume - mj.states.engine_volume).max() <= 1e-12
    # The volume follows its ramp with the servo's first-order lag (tau x slope = 3.3e-5 m^3),
    # then settles: 3 s after the ramp, within e^-3 of that lag.
    lag = PUMP_TIME_CONSTANT * 1e-4 / 3
    assert abs(ref.states.engine_volume[-1] + 1e-4) <= np.exp(-3.0) * lag * 1.01
    # The servo holds the battery near its set-point: the residual is gravity's pull along the
    # slide over K, mbar g sin(pitch) / K <= 9 x 9.81 / 2e4 = 4.4 mm (the glider pitches nose
    # down by ~30 deg here: 3.1 mm).
    assert abs(ref.states.mass_position[-1, 0] - 0.01) <= 9.0 * 9.81 / 2e4


@pytest.mark.parametrize("change, match", [
    ({"type": "none", "setpoint_schedule": [[0, 0, 0, 0.03]]}, "type 'hold' only"),
    ({"setpoint_schedule": [[0, 0, 0, 0.03], [0, 0, 0, 0.03]]}, "strictly increasing"),
    ({"setpoint_schedule": [[0, 0.5, 0, 0.03]]}, r"setpoint_schedule\[0\]"),
    ({"engine_volume_schedule": [[0, 1e-3]]}, "outside the engine's volume_range"),
    ({"engine_volume_schedule": [[0, 0.0]], "pump_rate": [[0, 1e-6]]}, "give one"),
    ({"engine_volume_schedule": [[0, 0.0, 1.0]]}, "engine_volume_schedule"),
])
def test_bad_schedules_are_refused(change, match):
    with pytest.raises(ValueError, match=match):
        parse_scenario(_slocum(**change))


def test_scenarios_without_schedules_keep_their_json():
    d = parse_scenario(_slocum()).to_dict()["controller"]
    assert "setpoint_schedule" not in d and "engine_volume_schedule" not in d
    sc = parse_scenario(_slocum(engine_volume_schedule=[[0, 0.0], [3, -1e-4]]))
    assert parse_scenario(sc.to_dict()).controller.engine_volume_schedule == ((0.0, 0.0), (3.0, -1e-4))
