"""``movingmass render-sawtooth``: the mission's numbers, its plot and video, its refusals."""

from __future__ import annotations

import json

import pytest

from movingmass.cli import main


@pytest.mark.slow
def test_short_mission_numbers_and_plot(tmp_path, capsys):
    png = tmp_path / "saw.png"
    rc = main(["render-sawtooth", "--no-video", "--seconds", "32", "--plot", str(png), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and png.stat().st_size > 10_000
    # 32 s: the dive reaches 5 m at ~30 s (3 m at 0.1 m/s), one switch, no full cycle yet
    assert out["switches"] == 1 and out["cycles"] == 0 and 29.0 < out["switch_times_s"][0] < 32.0
    assert out["in_band"] and not out["terminated"] and out["seconds"] == pytest.approx(32.0)
    assert out["wrote"] == [str(png)]


@pytest.mark.slow
def test_tiny_video(tmp_path, capsys):
    mp4, png = tmp_path / "saw.mp4", tmp_path / "saw.png"
    rc = main(["render-sawtooth", "--seconds", "2", "--speedup", "2", "--size", "160x90", "-o", str(mp4),
               "--plot", str(png), "--json"])
    assert rc == 0 and mp4.stat().st_size > 1000 and json.loads(capsys.readouterr().out)["wrote"] == [str(png), str(mp4)]


@pytest.mark.parametrize("args, message", [
    (["--speedup", "-1"], "--speedup must be a positive number"),
    (["--seconds", "nan"], "--seconds must be a positive number"),
    (["--seconds", "1e9"], "--seconds must be at most 3600"),
    (["--plot", "x.jpg"], "--plot must end in .png"),
    (["-o", "x.avi"], "--out must end in .mp4 or .gif"),
    (["--speedup", "0.5"], "slower than the task's control step"),
])
def test_bad_options_exit_2_with_one_line(args, message, tmp_path, capsys):
    rc = main(["render-sawtooth", "--seconds", "1", "--plot", str(tmp_path / "p.png"), *args])   # later options win
    err = capsys.readouterr().err.strip()
    assert rc == 2 and message in err and "\n" not in err, err
