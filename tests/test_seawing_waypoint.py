"""The Seawing (models/seawing) flying glider/waypoint with its baseline pilot (docs/tasks.md,
"Roll against rudder"): pump-first inflections with the eccentric battery's slide flying the
glides, the heading by the battery's rotation, on its own route. Slow: one MuJoCo flight of its
whole route (3412 s, ~130 s), shared by the tests (its first 600 s is the sawtooth comparison's
600 s episode: the same seed, route and pilot, the episode's limit changing nothing before it)."""

from __future__ import annotations

import numpy as np
import pytest

from movingmass import tasks

from test_waypoint_task import sawtooth_of


@pytest.fixture(scope="module")
def route():
    """The Seawing's own route (tasks.glider.WAYPOINT_ROUTES: 150 m legs, 3600 s), seed 0, the
    baseline pilot: (env, policy, t, states, observations)."""
    from movingmass.tasks import baselines
    env = tasks.load("glider/waypoint", task_kwargs={"vehicle": "seawing", "random": 0})
    policy = baselines.make_policy("pilot", env)
    t, states, _, _, obs = baselines.record_episode(env, policy)
    return env, policy, t, states, obs


@pytest.mark.slow
@pytest.mark.timeout(900)   # the shared flight: ~130 s alone, 250 s on a loaded machine
def test_the_seawing_flies_the_band_pump_first_on_its_battery(route):
    """600 s on its own route, seed 0 (the sawtooth comparison's row). Bounds from the mission:

    * a cycle takes at least the two glides across the 3 m band at the glide's vertical speed
      0.3 sin(35 deg) = 0.172 m/s (34.9 s) and at most that plus the two inflections' full
      pumping at 1e-5 m^3/s (2 x 23.1 s for the 2.31e-4 m^3 between the glides): 34.9-81.1 s
      (measured 65.0 s);
    * the learned lead converges: every miss after the first bottom and top is smaller than the
      first ones (those of the quasi-steady lead, 1.11 m, which leaves out the servo's ~10 s
      pitch-over: measured 0.69 / 0.70 m, later at most 0.30 / 0.40 m), and the last four are
      within the 5 cm by which the pilot tells a turn-around is over (before the turn-arounds were
      flown out, the leads grew past the band and the misses to 5 m in 600 s);
    * never slower than half the glide's 0.3 m/s (measured 0.162 m/s; the issue's at-once switch
      falls to 0.04 m/s, near stall)."""
    env, _, t, states, obs = route
    task = env.task
    m = sawtooth_of(task, t, states, obs, seconds=600.0)
    vertical = 0.3 * np.sin(np.radians(35.0))
    glides = 2 * (task.depth_bottom - task.depth_top) / vertical
    pumping = abs(task.climb.engine_volume - task.dive.engine_volume) / task.params.buoyancy_engine.max_rate
    assert glides < m["cycle_s"] < glides + 2 * pumping
    first = min(abs(x) for x in m["first_overshoot_m"])
    assert m["overshoot_bottom_m"] < first and m["overshoot_top_m"] < first
    assert np.max(np.abs(m["misses_m"][-4:])) < 0.05
    assert m["speed_min_m_s"] > 0.5 * task.dive.speed


@pytest.mark.slow
@pytest.mark.timeout(900)   # the shared flight, if this test runs alone
def test_the_seawing_flies_its_own_route(route):
    """Its own route (tasks.glider.WAYPOINT_ROUTES: 150 m legs, 3600 s), seed 0, the baseline pilot
    (battery-roll autopilot on the steady-turn curves, pursuit about the course over the ground).
    R = U / r_max, U the glide's 0.246 m/s over the water, r_max the climb's steady turn at
    75 deg (0.0058 rad/s): 42 m. All three waypoints reached within the episode (measured at
    851.5, 2156.5 and 3412.1 s); the legs 2.5-4 R; the first leg's error within what turning
    onto the bearing from the start's 30 deg off costs, R (1 - cos 30 deg) = 5.7 m (measured
    3.3 m); the 90 deg corner's within R of the second leg (an arc of radius R from the corner
    reaches R: 30.2 m); the 135 deg corner's within the 50 m track window, as the episode
    demands (46.2 m); the depth within the band's 1 m reward margin (1.30-5.70 m)."""
    from movingmass.cli.waypoint import route_summary
    from movingmass.tasks.glider import WAYPOINT_ROUTES
    env, policy, t, states, obs = route
    task = env.task
    radius = task.dive.speed * np.cos(task.dive.glide_angle) / policy.pilot.max_rate
    leg, limit = WAYPOINT_ROUTES["seawing"]
    assert 2.5 * radius < leg < 4.0 * radius
    m = route_summary(task, t, states, obs)
    assert task.done and m["reached"] == 3 and t[-1] < limit
    legs = m["legs"]
    assert legs[0]["track_max_m"] < radius * (1 - np.cos(np.radians(30.0)))
    assert legs[1]["track_max_m"] < radius
    assert legs[2]["track_max_m"] < 50.0
    lo, hi = m["depth_m"]
    assert task.depth_top - 1.0 < lo and hi < task.depth_bottom + 1.0


def test_a_random_policy_flies_more_than_one_step():
    """gymnasium's check_env on Waypoint-v0 with vehicle="seawing", and `action_space.sample()`
    (uniform in the drives' ctrlrange, models/seawing: 2 m g on the slide, 2 m g R on the hinge)
    flies more than one 50 ms step on seeds 0-4. Why it must: from rest, the first step moves
    the battery at most 0.5 a dt^2. On the slide a <= (2 m g + m g) / m x (1 + m / M) = 35.2
    m/s^2 (its weight along e1 at worst, the hull's recoil with M = 54.28 + 1.48 kg): 4.4 cm of
    the 12.8 cm from the start (0.422 m) to the 0.55 m stop; on the hinge alpha <= (2 + 1) m g R
    / J x 1.02 (J = 0.0222 kg m^2, the hull's roll inertia ~1.1 kg m^2 recoiling) = 208 rad/s^2:
    0.26 rad, where the start is at most atan(2 mm / 12 mm) = 0.17 rad from gamma = 0 and the stops at +-pi/2. The
    former +-200 N m spun it into its stop within the first step (an episode of 1 step);
    measured now 5, 3, 11, 5, 3 steps, the slide's forward stop ending most."""
    import warnings

    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env

    import movingmass.envs  # noqa: F401  (registers the ids)
    env = gym.make("movingmass/Waypoint-v0", vehicle="seawing")
    with warnings.catch_warnings():
        # the action is in the drives' units (N, N m, m^3/s), not [-1, 1] (docs/tasks.md)
        warnings.filterwarnings("ignore", message=".*symmetric and normalized space.*")
        check_env(env.unwrapped)
    lengths = []
    for seed in range(5):
        env.reset(seed=seed)
        env.action_space.seed(seed)
        for n in range(1, 2001):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                break
        lengths.append(n)
    env.close()
    assert min(lengths) > 1, lengths
