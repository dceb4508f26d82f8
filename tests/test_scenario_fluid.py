"""The scenario fields of the terms beyond the ideal fluid: a contract other tools read."""

from __future__ import annotations

import json

import numpy as np
import pytest

import movingmass
from movingmass.analysis.validation import DAMPING, ENGINE, LIFT_DRAG, max_errors
from movingmass.scenario import load_scenario, parse_scenario

FULL = {"t_final": 2.0, "output_interval": 0.01, "environment": {"current": [0.3, 0.0, 0.0]},
        "vehicle": {"damping": DAMPING, "lift_drag": LIFT_DRAG, "buoyancy_engine": ENGINE,
                    "hull_mass": 62.9, "displaced_volume": 0.0707},
        "controller": {"pump_rate": [[0.0, 0.0], [1.0, 5e-5], [1.5, -5e-5]]},
        "initial": {"engine_volume": 1e-4}}


def test_fields_round_trip_through_json(tmp_path):
    sc = parse_scenario(FULL)
    path = tmp_path / "s.json"
    path.write_text(sc.to_json())
    d = json.loads(path.read_text())
    assert d["environment"]["current"] == [0.3, 0.0, 0.0]
    assert d["vehicle"]["damping"] == DAMPING and d["vehicle"]["buoyancy_engine"]["max_rate"] == 1e-4
    assert d["vehicle"]["lift_drag"]["K_L"] == 60.0 and d["vehicle"]["hull_mass"] == 62.9
    assert d["controller"]["pump_rate"] == [[0.0, 0.0], [1.0, 5e-5], [1.5, -5e-5]]
    assert d["initial"]["engine_volume"] == 1e-4
    assert load_scenario(path).to_dict() == sc.to_dict()
    # Defaults: still water, no engine, neutral, the ellipsoid's volume, every term off.
    d0 = movingmass.default_scenario().to_dict()
    assert d0["environment"] == {"current": [0.0, 0.0, 0.0], "density_profile": None} and d0["controller"]["pump_rate"] == []
    assert all(d0["vehicle"][k] is None for k in ("damping", "lift_drag", "buoyancy_engine", "hull_mass",
                                                  "displaced_volume"))


def test_both_models_agree_on_a_scenario_with_every_term():
    """Reference (water frame, DOP853) and MuJoCo (plugin or callback, RK4 at 1 ms): 2 s with a
    kinked pump schedule (RK4 and DOP853 both lose order at a kink, once): within the validation
    bound 1e-8 (measured 5.5e-11 m over 5 s)."""
    sc = parse_scenario(FULL)
    ref, sim = movingmass.simulate(sc), movingmass.simulate(sc, "mujoco")
    err = max_errors(ref.states, sim.states)
    assert err["position"] < 1e-8 and err["mass_position"] < 1e-8 and err["orientation"] < 1e-8
    # dV integrates the piecewise-linear schedule: exact for RK4 and DOP853 except in the steps
    # holding a kink, where RK4 errs by up to |jump in slope| dt^2 (MuJoCo's accumulated time puts
    # the kinks at 1 s and 1.5 s inside a step, not on its edge): (2.5e-4 + 2e-4) m^3/s^2 x 1e-6 s^2
    # = 4.5e-10 m^3 (measured 5.6e-11).
    np.testing.assert_allclose(sim.states.engine_volume, ref.states.engine_volume, rtol=0, atol=4.5e-10)
    assert np.abs(sim.states.engine_volume - 1e-4).max() > 2e-5   # it pumped (+2.5e-5 m^3 at 1 s)


@pytest.mark.parametrize("change, message", [
    ({"initial": {"engine_volume": 1e-4}}, "has no buoyancy_engine"),
    ({"vehicle": {"buoyancy_engine": ENGINE}, "initial": {"engine_volume": 0.1}}, "outside the engine's volume_range"),
    ({"vehicle": {"buoyancy_engine": ENGINE}, "controller": {"pump_rate": [[0, 1.0]]}}, "within the engine's max_rate"),
    ({"vehicle": {"buoyancy_engine": ENGINE}, "controller": {"pump_rate": [[1, 0], [0, 0]]}}, "increasing"),
    ({"controller": {"pump_rate": [[0, 1e-5]]}}, "needs a vehicle.buoyancy_engine"),
    ({"environment": {"current": [1e3, 0, 0]}}, "at most 100 m/s"),
    ({"environment": {"current": [0, "x", 0]}}, r"environment.current\[1\]"),
    ({"environment": {"wind": [0, 0, 0]}}, "unknown field"),
    ({"vehicle": {"damping": {"linear": [-1, 0, 0, 0, 0, 0]}}}, "vehicle.damping.linear"),
    ({"vehicle": {"lift_drag": {"forward_axis": [1, 1, 0]}}}, "vehicle.lift_drag.forward_axis"),
    ({"vehicle": {"lift_drag": {"forward_axis": [0, 0, 1], "down_axis": [0, 0.6, 0.8]}}}, "orthogonal"),
    ({"vehicle": {"lift_drag": {"alpha_range": [0.4, 0.2]}}}, r"vehicle.lift_drag.alpha_range must be \[start, end\]"),
    ({"vehicle": {"lift_drag": {"alpha_range": [0.4, 4.0]}}}, "vehicle.lift_drag.alpha_range"),
    ({"vehicle": {"lift_drag": {"beta_range": [0.2, 2.0]}}}, r"vehicle.lift_drag.beta_range .* <= pi/2"),
    ({"vehicle": {"lift_drag": {"beta_range": [0.2]}}}, "vehicle.lift_drag.beta_range"),
    ({"vehicle": {"buoyancy_engine": {**ENGINE, "volume_range": [1e-3, -1e-3]}}}, "volume_range"),
    ({"vehicle": {"hull_mass": float("nan")}}, "vehicle.hull_mass"),
])
def test_bad_values_name_the_field(change, message):
    with pytest.raises(ValueError, match=message):
        parse_scenario(change)


def test_a_scenario_names_its_mjcf_model():
    """scenario.model picks the folder of models/ the MuJoCo side builds from: the ROGUE scenario
    runs on the glider's MJCF (its wings among the geoms), the default on the paper's vehicle."""
    from movingmass.mujoco.model import build_model
    glide = load_scenario("renders/scenarios/rogue_glide.json")
    assert glide.model == "glider" and movingmass.default_scenario().model == "movingmass"
    m = build_model(glide.vehicle, "plugin", scene=True, model=glide.model)
    import mujoco
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(m.ngeom)}
    assert any(n and "wing" in n for n in names), names
    with pytest.raises(ValueError, match="scenario.model must be one of the models/ folders"):
        parse_scenario({"model": "nope"})


@pytest.mark.parametrize("value", ["5", True, float("inf")])
def test_lift_drag_coefficients_are_json_numbers(value):
    # The rule of every numeric field (docs/reliability.md): a numeric string or a boolean is
    # not a number; "5" was read as 5.0 here.
    with pytest.raises(ValueError, match="vehicle.lift_drag.K_D0"):
        parse_scenario({"vehicle": {"lift_drag": {"K_D0": value}}})
