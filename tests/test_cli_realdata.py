"""movingmass calibrate and flight on the shipped comet fixture (issue 16 items 4, 5, 8): the
options, the --json keys and CSV columns the issue names, the fitted scenario that glide and
simulate read, and one-line refusals (exit 2) that write nothing."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from movingmass.cli import main
from movingmass.cli.flight import FLIGHT_COLUMNS
from movingmass._paths import data_dir

FIXTURE = Path(__file__).parent / "data" / "comet-2016-174"
SEGMENT = [str(FIXTURE / "comet-2016-174-05-001.dbd"), str(FIXTURE / "comet-2016-174-05-001.ebd")]
DVL = str(FIXTURE / "U_kalman_datasetIII_001.npy")
SCENARIO = str(data_dir("scenarios") / "slocum_g2.json")
COMET = ["--window", "10", "35", "--pitch-correction", "0.86", "-0.004"]


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    out = tmp_path_factory.mktemp("cal")
    proc = subprocess.run([sys.executable, "-m", "movingmass", "calibrate", *SEGMENT, "--scenario", SCENARIO,
                           *COMET, "--speed", DVL, "--fit", "K_D0,hull_mass", "-o", str(out / "fitted.json"),
                           "--json"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout), out / "fitted.json"


def test_calibrate_json_keys(calibrated):
    report, _ = calibrated
    assert list(report) == ["coefficients", "train", "holdout", "alpha_median_deg", "pitch", "profiles",
                            "unidentifiable"]
    assert set(report["coefficients"]) == {"K_D0", "hull_mass"}
    for side in ("train", "holdout"):
        assert list(report[side]) == ["n", "w_rms", "w_r2", "w_rms_smoothed", "speed_rms"]
    # Segment 001 holds 8 profiles in the window: the default hold-out is the second half.
    assert report["profiles"] == {"train": [0, 1, 2, 3], "holdout": [4, 5, 6, 7]}
    h = report["holdout"]
    # The fit is a fit: 1 - SS_res/SS_tot well above 0 (the dives' w is +-0.15 m/s, the residual
    # the depth rate's 1 Hz noise, ~0.04 m/s); smoothing removes most of that noise.
    assert h["w_r2"] > 0.8 and h["w_rms_smoothed"] < 0.5 * h["w_rms"]
    assert h["speed_rms"] is not None and h["speed_rms"] < 0.1
    assert 1.0 < report["alpha_median_deg"] < 6.0
    # The static pitch relation from m_battpos and the pump (item 6a): the segment's pitch spans
    # +-26 deg between dives and climbs; predicted from the battery and the pump within a degree.
    assert list(report["pitch"]) == ["train_rms_deg", "holdout_rms_deg"]
    assert 0 < report["pitch"]["holdout_rms_deg"] < 1.0


def test_fitted_scenario_is_read_by_glide_and_simulate(calibrated, tmp_path, capsys):
    report, fitted = calibrated
    d = json.loads(fitted.read_text())
    assert d["vehicle"]["lift_drag"]["K_D0"] == pytest.approx(report["coefficients"]["K_D0"], rel=1e-15)
    assert d["vehicle"]["hull_mass"] == pytest.approx(report["coefficients"]["hull_mass"], rel=1e-15)
    assert main(["glide", "--scenario", str(fitted), "--pitch", "-25", "--net-buoyancy", "0.2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert 0.1 < out["speed"] < 0.6
    assert main(["simulate", "--scenario", str(fitted), "--t-final", "0.01", "--output-interval", "0.01",
                 "--out", str(tmp_path / "r.npz")]) == 0


def test_flight_csv_columns_and_plot(calibrated, tmp_path):
    _, fitted = calibrated
    csv, png = tmp_path / "flight.csv", tmp_path / "flight.png"
    assert main(["flight", *SEGMENT, "--scenario", str(fitted), *COMET, "-o", str(csv),
                 "--plot", str(png), "--json"]) == 0
    header = csv.read_text().splitlines()[0].split(",")
    assert header == list(FLIGHT_COLUMNS)
    table = np.loadtxt(csv, delimiter=",", skiprows=1)
    cols = dict(zip(header, table.T))
    inside = cols["profile"] >= 0
    # water_w is measured minus modelled, sample by sample (to the CSV's 6 decimals).
    assert np.abs(cols["water_w"] - (cols["w_measured"] - cols["w_model"])).max() <= 2e-6
    assert np.all(cols["speed"][inside] > 0.1)
    assert png.stat().st_size > 10000


def _refused(argv, capsys, where: Path, match: str):
    before = sorted(p.name for p in where.iterdir())
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and match in err, err
    assert sorted(p.name for p in where.iterdir()) == before   # nothing written


def test_refusals_write_nothing(tmp_path, capsys):
    o = str(tmp_path / "fitted.json")
    base = ["calibrate", *SEGMENT, "--scenario", SCENARIO, "-o", o]
    _refused(base + ["--window", "50", "60"], capsys, tmp_path, "no dive or climb in the window")
    _refused(base + ["--fit", "K_D0,drag"], capsys, tmp_path, "--fit: unknown")
    _refused(base + ["--holdout-profiles", "3,99"], capsys, tmp_path, "no profile(s) [99]")
    _refused(base + ["--pitch-correction", "0.86"], capsys, tmp_path, "--pitch-correction takes two")
    _refused(["calibrate", SEGMENT[1], "--scenario", SCENARIO, "--cache-dir", str(FIXTURE), "-o", o],
             capsys, tmp_path, "m_pitch")
    empty = tmp_path / "empty.dbd"
    empty.write_bytes(b"")
    _refused(["calibrate", str(empty), "--scenario", SCENARIO, "-o", o], capsys, tmp_path, "empty")
    nocache = tmp_path / "nocache"
    nocache.mkdir()
    for f in SEGMENT:
        shutil.copy(f, nocache)
    _refused(["calibrate", *(str(nocache / Path(f).name) for f in SEGMENT), "--scenario", SCENARIO,
              "-o", o], capsys, tmp_path, "11d38bfd.cac")
    bad = tmp_path / "bad.csv"
    bad.write_text("time,pressure,pitch,buoyancy_drive,density\n1,20,-0.4,-200,1005\n1,21,-0.4,-200,1005\n")
    _refused(["flight", str(bad), "--scenario", SCENARIO, "-o", str(tmp_path / "f.csv")], capsys, tmp_path,
             "duplicated timestamps")


def test_a_table_and_a_speed_csv_give_the_binary_files_results(calibrated, tmp_path, capsys):
    """The same record as a CSV table (the issue's column names and units) and the DVL as a
    CSV of time, speed: the same report as from the Slocum files."""
    from movingmass.analysis.realdata.readers import read_data, read_speed

    report, _ = calibrated
    d = read_data([Path(p) for p in SEGMENT])
    cols = {"time": d.time, "pressure": d.pressure, "pitch": d.pitch, "buoyancy_drive": d.buoyancy_drive,
            "density": d.density, "battery_position": d.battery_position}
    table = tmp_path / "comet.csv"
    table.write_text(",".join(cols) + "\n" + "\n".join(
        ",".join(repr(float(v[k])) for v in cols.values()) for k in range(len(d))) + "\n")
    t, u = read_speed(DVL)
    speed = tmp_path / "dvl.csv"
    speed.write_text("time,speed\n" + "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in zip(t, u)) + "\n")
    assert main(["calibrate", str(table), "--scenario", SCENARIO, *COMET, "--speed", str(speed),
                 "--fit", "K_D0,hull_mass", "--holdout", "second-half", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert got["profiles"] == report["profiles"]
    # The same numbers (repr round-trips every float): the same fit to its tolerance.
    for side in ("train", "holdout"):
        for key in ("w_rms", "speed_rms"):
            assert got[side][key] == pytest.approx(report[side][key], rel=1e-9)


@pytest.mark.slow   # ~11 s on loaded cores (20 s of MuJoCo with Python servos at every stage)
def test_replay_scenario_starts_on_the_record(calibrated):
    """The replay (analysis/realdata/replay.py) of 20 s of the fixture: its scenario carries the
    record's battery and pump as schedules and starts at the record's depth and pitch."""
    from movingmass.analysis.realdata.readers import read_data
    from movingmass.analysis.realdata.replay import EVERY, compare_replay, replay_scenario
    from movingmass.driver import simulate
    from movingmass.scenario import parse_scenario

    _, fitted = calibrated
    d = read_data([Path(p) for p in SEGMENT])
    pitch = d.corrected_pitch(0.86, -0.004)
    first = int(np.argmax(d.pressure > 15.0))            # a dive, 15 dbar down
    last = first + 20
    sc = replay_scenario(json.loads(fitted.read_text()), d, pitch, 0.22, first, last)
    assert len(sc["controller"]["engine_volume_schedule"]) == len(range(0, last - first + 1, EVERY))
    # The pump's record (-230.5 cc here) within the model's stroke (+-230 cc).
    assert sc["controller"]["engine_volume_schedule"][0][1] == pytest.approx(
        float(np.clip(d.buoyancy_drive[first] * 1e-6, -2.3e-4, 2.3e-4)), rel=1e-15)
    run = simulate(parse_scenario(sc), model="mujoco")
    res = compare_replay(run, d, pitch, first, last)
    # At t = 0 the run is the record (depth to the density's conversion, pitch exactly); 20 s
    # later a steady dive of ~0.15 m/s cannot be more than a few metres off.
    s = res["_series"]
    assert abs(s["depth_model"][0] - s["depth_record"][0]) < 1e-9
    assert abs(s["pitch_model"][0] - s["pitch_record"][0]) < 1e-9
    assert res["depth_rms_m"] < 3.0
