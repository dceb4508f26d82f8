"""``movingmass simulate``: the .npz contract, the JSON summary and error handling."""

import json
import subprocess
import sys

import numpy as np

from movingmass.cli import main
from movingmass.scenario import default_scenario, parse_scenario


def test_reference_run_writes_the_contract(tmp_path, capsys):
    out = tmp_path / "run.npz"
    scen = tmp_path / "s.json"
    scen.write_text(json.dumps({"t_final": 1.0, "dt": 0.01, "controller": {"type": "none"}}))
    assert main(["simulate", "--model", "reference", "--scenario", str(scen), "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    data = np.load(out)
    assert data["t"].shape == (101,)
    for name, width in [("position", 3), ("quaternion", 4), ("velocity", 3), ("angular_velocity", 3),
                        ("mass_position", 3), ("mass_velocity", 3)]:
        assert data[name].shape == (101, width)
    used = parse_scenario(json.loads(str(data["scenario"])))
    assert used.to_dict()["controller"]["type"] == "none" and used.t_final == 1.0
    assert used.to_dict()["vehicle"] == default_scenario().to_dict()["vehicle"]  # defaults filled in
    np.testing.assert_allclose(data["position"][-1], summary["final_position"])
    # u = 0 conserves H1: the summary's drift is the integrator's, near round-off.
    assert summary["energy_drift"] < 1e-9 * summary["energy_scale"]
    # ... but nothing holds the mass, and the reference has no hull walls: it falls relative to
    # the hull at g + mbar g / (m_b + Theta_22,3) = 11.3 m/s^2 from r3 = 0.3 m, 6 deg off the
    # axis, and crosses the ellipsoid at 0.270-0.274 s by hand (hull rotation neglected): the
    # summary must say so (first 10-ms sample outside: 0.28 s).
    assert 0.27 < summary["mass_left_hull_at"] <= 0.29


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
