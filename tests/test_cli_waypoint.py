"""``movingmass render-waypoint``: the route's numbers, a tiny video, its refusals."""

from __future__ import annotations

import json

import pytest

from movingmass.cli import main


@pytest.mark.slow   # ~7 s: the pilot's spirals and LQRs, 200 steps, a renderer
def test_short_flight_numbers_and_tiny_video(tmp_path, capsys):
    """10 s of the route: nothing reached yet (exit 1), the first leg's track error reported,
    and a video of the scene from above."""
    mp4 = tmp_path / "wp.mp4"
    rc = main(["render-waypoint", "--seconds", "10", "--speedup", "10", "--size", "96x96", "-o", str(mp4), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 1 and out["reached"] == 0 and out["of"] == 3 and out["legs"][0]["time_s"] is None
    assert out["legs"][0]["track_max_m"] is not None and out["legs"][1]["track_rms_m"] is None
    assert out["seconds"] == pytest.approx(10.0) and mp4.stat().st_size > 1000 and out["wrote"] == [str(mp4)]


@pytest.mark.parametrize("args, message", [
    (["--speedup", "-1"], "--speedup must be a positive number"),
    (["--seconds", "1.01"], "--seconds must be a whole number of the task's control steps"),
    (["--seed", "-1"], "--seed must be an integer in [0, 2**32), got -1"),
    (["-o", "x.avi"], "--out must end in .mp4 or .gif"),
    (["--speedup", "0.5"], "slower than the task's control step"),
])
def test_bad_options_exit_2_with_one_line_before_the_flight(args, message, capsys, monkeypatch):
    from movingmass.tasks import baselines

    def no_flight(*a, **k):
        raise AssertionError("flown before the options were checked")
    monkeypatch.setattr(baselines, "record_episode", no_flight)
    rc = main(["render-waypoint", "--seconds", "1", *args])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and message in err and "\n" not in err, err


@pytest.mark.parametrize("vehicle", ["rogue", "slocum", "seawing"])
def test_the_vehicle_flies_its_own_route_for_its_own_episode(vehicle, monkeypatch, capsys):
    """Without --seconds, --vehicle flies that vehicle's route (tasks.glider.WAYPOINT_ROUTES: its
    legs and episode), the episode handed to the task that the pilot flies."""
    from movingmass.tasks import baselines, glider
    flown = {}

    def record(env, policy, progress=None):
        flown["env"] = env
        raise KeyboardInterrupt   # stop before the flight: the route is what is tested
    monkeypatch.setattr(baselines, "make_policy", lambda name, env: None)
    monkeypatch.setattr(baselines, "record_episode", record)
    main(["render-waypoint", "--vehicle", vehicle, "--no-video"])
    leg, limit = glider.WAYPOINT_ROUTES[vehicle]
    env = flown["env"]
    assert env.task.waypoints.tolist() == [list(p) for p in glider.route_waypoints(leg)]
    assert env._step_limit == pytest.approx(limit / glider.CONTROL_TIMESTEP)
