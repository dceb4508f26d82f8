"""``movingmass simulate``: the .npz contract, the JSON summary and error handling."""

import json
import subprocess
import sys

import numpy as np

from movingmass.cli import main
from movingmass.scenario import default_scenario, parse_scenario


def test_an_uncontrolled_mass_stops_the_run_at_the_hulls_wall(tmp_path, capsys):
    # Nothing holds the mass, and the reference has no hull walls: it falls relative to the hull
    # at g + mbar g / (m_b + Theta_22,3) = 11.3 m/s^2 from r3 = 0.3 m and reaches MuJoCo's slide
    # box (r3 = 0.75 / sqrt(3) = 0.433 m) at sqrt(2 x 0.133 / 11.3) = 0.153 s by hand (hull
    # rotation neglected), where the two models part: exit 3 at the first 10-ms sample past it.
    scen = tmp_path / "s.json"
    scen.write_text(json.dumps({"t_final": 1.0, "dt": 0.01, "controller": {"type": "none"}}))
    assert main(["simulate", "--model", "reference", "--scenario", str(scen), "--out",
                 str(tmp_path / "run.npz")]) == 3
    err = capsys.readouterr().err
    assert "the moving mass reached the hull's wall" in err
    assert 0.15 < float(err.split("at t = ")[1].split(" s")[0]) <= 0.17
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]
    # The run itself (at_wall="ignore"): the summary says when the mass left the ellipsoid,
    # 0.270-0.274 s by hand, the first 10-ms sample outside: 0.28 s.
    import movingmass
    from movingmass.analysis.summary import summarize
    sc = parse_scenario(json.loads(scen.read_text()))
    run = movingmass.simulate(sc, at_wall="ignore")
    assert 0.27 < summarize(sc, run.t, run.states)["mass_left_hull_at"] <= 0.29


def test_reference_run_writes_the_contract(tmp_path, capsys):
    out = tmp_path / "run.npz"
    scen = tmp_path / "s.json"
    # u = 0 for 0.1 s: the mass falls from r3 = 0.3 m by 0.06 m, inside the hull.
    scen.write_text(json.dumps({"t_final": 0.1, "dt": 0.01, "controller": {"type": "none"}}))
    assert main(["simulate", "--model", "reference", "--scenario", str(scen), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    data = np.load(out)
    assert data["t"].shape == (11,)
    for name, width in [("position", 3), ("quaternion", 4), ("velocity", 3), ("angular_velocity", 3),
                        ("mass_position", 3), ("mass_velocity", 3)]:
        assert data[name].shape == (11, width)
    used = parse_scenario(json.loads(str(data["scenario"])))
    assert used.to_dict()["controller"]["type"] == "none" and used.t_final == 0.1
    assert used.to_dict()["vehicle"] == default_scenario().to_dict()["vehicle"]  # defaults filled in
    np.testing.assert_allclose(data["position"][-1], summary["final_position"])
    # u = 0 conserves H1: the summary's drift is the integrator's, near round-off.
    assert summary["energy_drift"] < 1e-9 * summary["energy_scale"]
    assert summary["mass_left_hull_at"] is None


def test_t_final_override_and_bad_output(tmp_path, capsys):
    out = tmp_path / "run.npz"
    assert main(["simulate", "--t-final", "0.5", "--out", str(out), "--json"]) == 0
    assert np.load(out)["t"][-1] == 0.5
    capsys.readouterr()
    assert main(["simulate", "--t-final", "0.5", "--out", str(tmp_path / "nope" / "x.npz")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["simulate", "--t-final", "0.5", "--out", str(tmp_path / "x.txt")]) == 2
    assert main(["simulate", "--t-final", "-1", "--out", str(out)]) == 2
    assert "t_final" in capsys.readouterr().err
    folder = tmp_path / "folder.npz"
    folder.mkdir()
    assert main(["simulate", "--t-final", "0.5", "--out", str(folder)]) == 2
    assert "is a directory" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.npz", "run.npz"]  # no partials


def test_malformed_scenario_is_a_clear_error_and_writes_nothing(tmp_path):
    scen = tmp_path / "s.json"
    scen.write_text(json.dumps({"vehicle": {"fluid_density": -3}}))
    out = tmp_path / "run.npz"
    proc = subprocess.run([sys.executable, "-m", "movingmass.cli", "simulate", "--scenario", str(scen),
                           "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "scenario.vehicle.fluid_density" in proc.stderr and "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == [scen]


def test_unknown_gl_backend_keeps_the_reference_usable_and_fails_mujoco_cleanly(tmp_path):
    env = dict(__import__("os").environ, MUJOCO_GL="no-such-backend")
    run = lambda *a: subprocess.run([sys.executable, "-m", "movingmass.cli", *a], env=env,  # noqa: E731
                                    capture_output=True, text=True, timeout=300)
    ok = run("simulate", "--t-final", "0.1", "--out", str(tmp_path / "r.npz"), "--json")
    assert ok.returncode == 0, ok.stderr
    bad = run("simulate", "--model", "mujoco", "--t-final", "0.1", "--out", str(tmp_path / "m.npz"))
    assert bad.returncode == 2 and "MUJOCO_GL" in bad.stderr and "Traceback" not in bad.stderr
    assert not (tmp_path / "m.npz").exists()
