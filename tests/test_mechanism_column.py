"""A scenario read by its mechanism (no ``vehicle``: models/seawing's MJCF carries the vehicle)
in a water column, ``environment.density_profile``: the water's, so MuJoCo flies it with the
column written into the hull, which is the same physics as the column written in the MJCF; the
several-mass reference, which has no column, refuses it in one line naming the field."""

from __future__ import annotations

import json

import numpy as np
import pytest

from movingmass.cli import main
from movingmass.driver import simulate
from movingmass.mujoco import plugin
from movingmass.mujoco.model import MODELS_DIR
from movingmass.scenario import load_scenario, parse_scenario

pytestmark = pytest.mark.skipif(not plugin.load(), reason=f"native plugin not available: {plugin.REASON}")

XML = MODELS_DIR / "seawing" / "seawing.xml"
COLUMN = [[0.0, 1024.0], [100.0, 1026.0]]   # 1 kg/m^3 lighter at the surface than the MJCF's 1025


def _scenario(model="seawing", column=COLUMN) -> dict:
    d = {"name": "column", "model": model,
         "initial": {"quaternion": [0.0, 1.0, 0.0, 0.0], "velocity": [0.3, 0.0, 0.0],
                     "masses": {"battery": {"joints": [0.2, 0.0]}}},
         "controller": {"setpoints": {"battery": [0.0, 0.0]}},
         "t_final": 1.0, "dt": 0.001}
    if column is not None:
        d["environment"] = {"density_profile": column}
    return d


def test_the_scenario_s_column_is_the_mjcf_s_column(tmp_path):
    sc = parse_scenario(_scenario())
    assert sc.mechanism and sc.to_dict()["environment"]["density_profile"] == COLUMN
    assert parse_scenario(sc.to_dict()).to_dict() == sc.to_dict()
    # The same column written in the MJCF's plugin instance instead (plain MJCF: the interface),
    # the scenario without the field: the same model, so the same run, bit for bit.
    text = XML.read_text()
    anchor = '<config key="engine" value="pump"/>'
    assert text.count(anchor) == 1
    xml = tmp_path / "seawing.xml"
    xml.write_text(text.replace(anchor, anchor + '\n<config key="density_profile" value="0 1024 100 1026"/>'))
    in_mjcf = parse_scenario(_scenario(str(xml), column=None))
    np.testing.assert_array_equal(in_mjcf.vehicle.density_profile, COLUMN)   # the summary reads it
    a, b = simulate(sc, "mujoco", hydro="plugin"), simulate(in_mjcf, "mujoco", hydro="plugin")
    for x, y in zip(a.states, b.states):
        np.testing.assert_array_equal(x, y)
    # and the column acts: the vehicle is 0.064 kg less buoyant at the surface than in the
    # MJCF's 1025 kg/m^3 (measured 1.8e-3 m apart after 1 s; round-off would be ~1e-15 m).
    still = simulate(parse_scenario(_scenario(column=None)), "mujoco", hydro="plugin")
    assert np.abs(still.states.position - a.states.position).max() > 1e-5


def test_the_reference_and_a_bad_column_are_refused_in_one_line(tmp_path, capsys):
    path, out = tmp_path / "column.json", tmp_path / "out.npz"
    path.write_text(json.dumps(_scenario()))
    load_scenario(path)
    assert main(["simulate", "--scenario", str(path), "--model", "reference", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "scenario.environment.density_profile" in err and "\n" not in err and not out.exists()
    path.write_text(json.dumps(_scenario(column=[[0.0, 1024.0]])))
    assert main(["simulate", "--scenario", str(path), "--model", "mujoco", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "scenario.environment.density_profile" in err and "\n" not in err and not out.exists()
