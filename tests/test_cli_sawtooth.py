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


@pytest.mark.parametrize("args, message", [
    (["--camera", "nonexistent"], "--camera 'nonexistent' is not a camera of the scene; its cameras: overview, follow, chase"),
    (["--seconds", "1e-9"], "--seconds must be a whole number of the task's control steps (0.05 s), got 1e-09"),
    (["--seconds", "1.01"], "--seconds must be a whole number of the task's control steps"),
    (["--seed", "-1"], "--seed must be an integer in [0, 2**32), got -1"),
    (["--seed", str(2 ** 32)], "--seed must be an integer in [0, 2**32)"),
])
def test_options_are_checked_before_the_flight_and_nothing_is_left(args, message, tmp_path, capsys, monkeypatch):
    """Issue 18 item 11: --camera nonexistent flew the whole mission, then failed naming nothing
    and left the plot; --seconds 1e-9 silently flew 0.05 s; --seed -1 named no option."""
    from movingmass.tasks import baselines

    def no_flight(*a, **k):
        raise AssertionError("the mission was flown before the options were checked")
    monkeypatch.setattr(baselines, "record_episode", no_flight)
    rc = main(["render-sawtooth", "--seconds", "1", "-o", str(tmp_path / "v.mp4"), "--plot", str(tmp_path / "p.png"),
               *args])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.startswith("movingmass render-sawtooth: error: ") and message in err, err
    assert "\n" not in err, err
    assert list(tmp_path.iterdir()) == []
