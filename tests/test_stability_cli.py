"""``movingmass stability`` and ``stability-map``: the JSON contract, the files, bad inputs."""

import csv
import json

import numpy as np
import pytest

from movingmass.analysis.stability.map import CSV_COLUMNS
from movingmass.cli import main
from movingmass.control import theorem51
from movingmass.scenario import default_scenario

KEYS = {"gamma_crit", "k_crit", "theorem_stable", "spectral_stable", "max_real_eig", "gamma",
        "gamma_crit_sharp", "k_crit_sharp", "sharp_stable", "certificate", "leaf_eigenvalues",
        "structural_zeros", "jacobian_vs_complex_step"}


def _run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_stability_json_contract_matches_the_library(capsys):
    rc, out, _ = _run(capsys, "stability", "--json")
    assert rc == 0
    data = json.loads(out)
    assert KEYS <= set(data)
    sc = default_scenario()
    th = theorem51(sc.vehicle, sc.controller.K, sc.initial.velocity[2])
    assert data["gamma_crit"] == th.gamma_crit and data["k_crit"] == list(th.k_crit)
    assert len(data["k_crit"]) == 2 and all(isinstance(k, float) for k in data["k_crit"])
    assert data["theorem_stable"] is True and data["spectral_stable"] is True
    assert isinstance(data["max_real_eig"], float) and "nonlinear" not in data


def test_overrides_and_an_unstable_case(capsys):
    # gamma = 0.1 m is below the paper's gamma_crit (0.154 m): no gain satisfies the theorem
    # (null bounds), but above the sharp one (0.086 m), so with stiff lateral gains it is stable.
    rc, out, _ = _run(capsys, "stability", "--gamma", "0.1", "--k", "20000", "20000", "--json")
    data = json.loads(out)
    assert rc == 0 and data["k_crit"] == [None, None] and data["theorem_stable"] is False
    assert data["sharp_stable"] is True and data["spectral_stable"] is True
    rc, out, _ = _run(capsys, "stability", "--k", "300", "300", "--speed", "0.7", "--json")
    data = json.loads(out)
    assert data["speed"] == 0.7 and data["K"][:2] == [300.0, 300.0]
    assert data["spectral_stable"] is False and data["max_real_eig"] > 0.1


def test_simulate_adds_the_nonlinear_verdict(capsys):
    rc, out, _ = _run(capsys, "stability", "--simulate", "--horizon", "15", "--json")
    data = json.loads(out)
    assert rc == 0 and data["nonlinear"]["verdict"] == "bounded"
    assert data["nonlinear"]["horizon"] == 15.0 and "criterion" in data["nonlinear"]


@pytest.mark.parametrize("argv,msg", [
    (["--gamma", "-0.2"], "--gamma must be positive"),
    (["--gamma", "0"], "--gamma must be positive"),
    (["--gamma", "0.9"], "inside the hull"),
    (["--k", "-5", "100"], "--k gains must be positive"),
    (["--speed", "nan"], "--speed"),
    (["--simulate", "--horizon", "-1"], "--horizon"),
    (["--model", "mujoco"], "add --simulate"),   # was silently ignored
    (["--horizon", "50"], "add --simulate"),
])
def test_bad_inputs_are_clear_errors(capsys, argv, msg):
    rc, out, err = _run(capsys, "stability", *argv)
    assert rc == 2 and msg in err and "Traceback" not in err and out == ""


def test_scenario_file_is_used_and_checked(tmp_path, capsys):
    scen = tmp_path / "s.json"
    scen.write_text(json.dumps({"initial": {"velocity": [0.0, 0.0, 0.3]}}))
    rc, out, _ = _run(capsys, "stability", "--scenario", str(scen), "--json")
    assert rc == 0 and json.loads(out)["speed"] == 0.3
    scen.write_text(json.dumps({"controller": {"type": "damped_potential_shaping", "D": [1, 1, 1]}}))
    rc, _, err = _run(capsys, "stability", "--scenario", str(scen))
    assert rc == 2 and "potential_shaping" in err


@pytest.mark.slow
def test_map_writes_csv_and_png(tmp_path, capsys):
    png, csv_path = tmp_path / "m.png", tmp_path / "m.csv"
    rc, out, _ = _run(capsys, "stability-map", "--n-gamma", "3", "--n-k", "3", "--horizon", "13",
                      "--png", str(png), "--csv", str(csv_path), "--json")
    assert rc == 0
    summary = json.loads(out)
    assert summary["points"] == 9
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.DictReader(open(csv_path)))
    assert tuple(rows[0]) == CSV_COLUMNS and len(rows) == 9
    assert {r["nonlinear"] for r in rows} <= {"bounded", "departed", "inconclusive"}
    # Every verdict in a row is consistent with the others (no boundary point on this grid).
    for r in rows:
        assert r["sharp_stable"] == r["spectral_stable"]
        assert not (r["theorem_stable"] == "1" and r["spectral_stable"] == "0")
        if r["nonlinear"] == "departed":
            assert r["spectral_stable"] == "0"
    assert summary["sharp_and_spectral_agree"] == 9
    assert np.isclose(float(rows[0]["gamma_over_crit"]), 0.3)


@pytest.mark.parametrize("argv,msg", [
    (["--png", "PLACEHOLDER/m.txt"], "must end in .png"),
    (["--csv", "PLACEHOLDER/nope/m.csv"], "does not exist"),
    (["--n-gamma", "1"], "n_gamma"),
    (["--gamma-range", "2", "1"], "gamma range"),
    (["--gamma-range", "0.5", "10"], "outside the hull"),
    (["--speed", "0"], "gamma_crit > 0"),
])
def test_map_bad_inputs_write_nothing(tmp_path, capsys, argv, msg):
    argv = [a.replace("PLACEHOLDER", str(tmp_path)) for a in argv]
    base = ["--png", str(tmp_path / "m.png"), "--csv", str(tmp_path / "m.csv")]
    rc, _, err = _run(capsys, "stability-map", "--no-simulate", "--n-gamma", "3", "--n-k", "3", *base, *argv)
    assert rc == 2 and msg in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_map_checks_both_outputs_before_writing_either(tmp_path, capsys):
    # The PNG path is a folder: the CSV must not be written either (it used to be, before the
    # PNG failed), and no partial file may remain.
    (tmp_path / "m.png").mkdir()
    rc, _, err = _run(capsys, "stability-map", "--no-simulate", "--n-gamma", "3", "--n-k", "3",
                      "--png", str(tmp_path / "m.png"), "--csv", str(tmp_path / "m.csv"))
    assert rc == 2 and "is a directory" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.png"]
