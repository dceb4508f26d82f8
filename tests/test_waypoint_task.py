"""The glider domain's waypoint task and its guidance: dm_env conformance, flat specs, the current
(MuJoCo's opt.wind) in the observation, the route's geometry (cross-track error, arrivals,
progress reward), refusals, the crab angle, and the baseline flying the route (slow)."""

from __future__ import annotations

import unittest

import numpy as np
import pytest
from dm_env import test_utils

from movingmass import tasks
from movingmass.control.waypoint import compass_angle, compass_vector, course_to_leg, crab_heading, right_normal
from movingmass.reference.water import from_water_frame
from movingmass.tasks import baselines, glider

SHORT = 0.49   # 10 control steps (see test_glider_task.py)


class TestConformance_waypoint(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return tasks.load("glider/waypoint", task_kwargs={"random": 0, "time_limit": SHORT})


class TestConformance_waypoint_slocum(test_utils.EnvironmentTestMixin, unittest.TestCase):
    def make_object_under_test(self):
        return tasks.load("glider/waypoint", task_kwargs={"random": 0, "time_limit": SHORT, "vehicle": "slocum"})


def test_the_slocum_variant_steers_with_its_rudder():
    """vehicle="slocum": models/slocum/ (its rudder hinge and servo), the Slocum's mission glides
    (26 deg, 0.3 m/s), and a fifth action, the rudder angle within the servo's ctrlrange, written
    to the servo's ctrl."""
    env = tasks.load("waypoint", task_kwargs={"random": 0, "time_limit": SHORT, "vehicle": "slocum"})
    task, ph = env.task, env.physics
    rudder = ph.model.name2id("rudder", "actuator")
    spec = env.action_spec()
    assert spec.shape == (5,) and spec.maximum[4] == task.rudder_limit == ph.model.actuator_ctrlrange[rudder, 1]
    assert task.dive.glide_angle == pytest.approx(-np.radians(26.0)) and task.dive.speed == pytest.approx(0.3)
    env.reset()
    env.step(np.array([0.0, 0.0, 0.0, 0.0, 0.3]))
    assert ph.data.ctrl[rudder] == 0.3
    env.step(np.array([0.0, 0.0, 0.0, 0.0, 9.0]))   # clipped to the servo's bound
    assert ph.data.ctrl[rudder] == task.rudder_limit
    assert tasks.load("waypoint", task_kwargs={"time_limit": SHORT}).task.rudder_limit is None   # ROGUE rolls


@pytest.mark.parametrize("vehicle", tuple(glider.VEHICLES))
def test_each_vehicle_flies_its_own_route_unless_told_otherwise(vehicle):
    """The factory's route is the vehicle's (tasks.glider.WAYPOINT_ROUTES): the same shape, L north,
    L west, home, the same current and arrival radius, its own leg L and episode; ROGUE's is the
    30 m legs in 1000 s that docs/tasks.md's ROGUE numbers were flown on; the target's bound
    follows the route (+-2 (L + TRACK_WINDOW), L the largest |coordinate|); an explicit
    waypoints= and time_limit= win; gymnasium's Waypoint-v0 passes vehicle= through, and its
    episode is truncated at the vehicle's limit (dm_control's; no gymnasium TimeLimit)."""
    import gymnasium

    import movingmass.envs  # noqa: F401  (registers the ids)
    leg, limit = glider.WAYPOINT_ROUTES[vehicle]
    if vehicle == "rogue":
        assert (leg, limit) == (30.0, 1000.0)
    route = [[leg, 0.0], [leg, leg], [0.0, 0.0]]
    env = tasks.load("glider/waypoint", task_kwargs={"vehicle": vehicle})
    task = env.task
    assert task.waypoints.tolist() == route and env._step_limit == pytest.approx(limit / glider.CONTROL_TIMESTEP)
    assert task.current[:2].tolist() == [0.0, -0.05] and task.arrival_radius == 3.0
    low, high = task.observation_bounds()["target"]
    assert high.tolist() == [2 * (leg + glider.TRACK_WINDOW)] * 2 and low.tolist() == (-high).tolist()
    own = tasks.load("glider/waypoint", task_kwargs={"vehicle": vehicle, "waypoints": [[10.0, 5.0]], "time_limit": 5.0})
    assert own.task.waypoints.tolist() == [[10.0, 5.0]] and own._step_limit == pytest.approx(100)
    assert own.task.observation_bounds()["target"][1].tolist() == [2 * (10.0 + glider.TRACK_WINDOW)] * 2
    gym = gymnasium.make("movingmass/Waypoint-v0", vehicle=vehicle)
    dm = gym.unwrapped.dm_env
    assert gym.spec.max_episode_steps is None and dm._step_limit == pytest.approx(limit / glider.CONTROL_TIMESTEP)
    assert dm.task.waypoints.tolist() == route and gym.observation_space.high[19:21].tolist() == high.tolist()
    gym.close()


def _env(**kwargs):
    env = tasks.load("waypoint", task_kwargs={"random": 0, **kwargs})
    env.reset()
    return env, env.task, env.physics


def test_flat_specs_and_the_current_in_the_physics():
    env, task, ph = _env(time_limit=SHORT)
    n = sum(b[0] for b in glider.WAYPOINT_OBSERVATION_BOUNDS.values())
    flat = task.flat_observation_spec()
    assert n == 26 and flat.shape == (26,) and np.all(np.isfinite(flat.minimum)) and np.all(flat.minimum < flat.maximum)
    assert list(env.observation_spec()) == list(glider.WAYPOINT_OBSERVATION_BOUNDS)
    np.testing.assert_array_equal(ph.model.opt.wind, [0.0, -0.05, 0.0])
    ts = env.reset()
    np.testing.assert_array_equal(ts.observation["current"], [0.0, -0.05])
    rng = np.random.default_rng(0)
    act = env.action_spec()
    while not ts.last():
        flat.validate(task.flat_observation(ts.observation))
        ts = env.step(rng.uniform(act.minimum, act.maximum))


def test_the_start_is_on_the_glide_relative_to_the_water():
    """body_velocity is relative to the water: v - R^T c. The start (heading within 30 deg of
    the first waypoint) moves over the ground at the glide's velocity plus the current."""
    env, task, ph = _env()
    g = task.dive
    psi = 0.7
    yaw = np.array([np.cos(-psi / 2), 0.0, 0.0, np.sin(-psi / 2)])
    q = np.zeros(4)
    import mujoco
    mujoco.mju_mulQuat(q, yaw, g.state().quaternion)
    water = g.state(position=(0.0, 0.0, -3.0))._replace(quaternion=q)
    ph.set_vehicle_state(from_water_frame(water, 0.0, task.current))
    np.testing.assert_allclose(task.get_observation(ph)["body_velocity"], g.velocity, atol=1e-15)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, q)
    np.testing.assert_allclose(ph.vehicle.world_velocity(ph.data.ptr), R.reshape(3, 3) @ g.velocity + task.current,
                               atol=1e-15)
    hd = task.get_observation(ph)["heading"]
    assert np.arctan2(hd[1], hd[0]) == pytest.approx(psi, abs=1e-12)
    # the perturbed starts: headings within 30 deg of the bearing to the first waypoint (0 here)
    for seed in range(5):
        s = tasks.load("waypoint", task_kwargs={"random": seed}).task.initial_state()
        from movingmass.control.heading import heading
        assert abs(float(heading(s.quaternion))) <= np.radians(30.0) + 1e-12


def test_cross_track_arrivals_and_progress_reward():
    env, task, ph = _env(waypoints=((20.0, 0.0), (20.0, 20.0)))
    g = task.dive

    def at(x, y):
        ph.set_vehicle_state(from_water_frame(g.state(position=(x, y, -3.0)), 0.0, task.current))

    # leg 1 runs along +x (north): starboard is east, world -y
    assert task.cross_track((5.0, -2.0)) == pytest.approx(2.0) and task.cross_track((5.0, 3.0)) == pytest.approx(-3.0)
    assert task.to_go((5.0, 0.0)) == pytest.approx(15.0 + 20.0)
    at(5.0, 0.0)
    task.after_step(ph)
    step = task._speed * glider.CONTROL_TIMESTEP   # what the glide makes good in still water per step
    at(5.0 + step, 0.0)
    task.after_step(ph)
    assert task.get_reward(ph) == pytest.approx(1.0, abs=1e-9)     # in the band, on the leg, full speed
    at(5.0 + 1.5 * step, 0.0)
    task.after_step(ph)
    assert task.get_reward(ph) == pytest.approx(0.5, abs=1e-6)     # half the speed, half the progress
    at(5.0 + 1.5 * step, -12.0)
    task.after_step(ph)
    assert task.get_reward(ph) == 0.0                             # moved away: no progress
    # arrival within the radius; the next leg runs west (+y): starboard is north (+x)
    at(20.0 - 2.9, 0.0)
    task.after_step(ph)
    assert task.target_index == 1 and len(task.arrival_times) == 1 and task.get_termination(ph) is None
    np.testing.assert_allclose(task.get_observation(ph)["leg"], [0.0, 1.0])
    assert task.cross_track((21.0, 5.0)) == pytest.approx(1.0)
    at(20.0, 20.0 - 2.9)
    task.after_step(ph)
    assert task.done and task.get_termination(ph) == 0.0
    # off the leg by more than the window: terminated
    env, task, ph = _env()
    at(10.0, -glider.TRACK_WINDOW - 0.5)
    assert task.get_termination(ph) == 0.0


def test_bad_options_are_clear_errors():
    for kwargs, match in [({"waypoints": ()}, "waypoints"), ({"waypoints": ((1.0, 2.0, 3.0),)}, "waypoints"),
                          ({"waypoints": ((2.0, 0.0),)}, "farther than arrival_radius"),
                          ({"current": (0.0, 0.0, 0.1)}, "horizontal"), ({"current": (0.2, 0.0)}, "at most"),
                          ({"current": (np.nan, 0.0)}, "current"), ({"arrival_radius": 0.0}, "arrival_radius"),
                          ({"vehicle": "petrel"}, "vehicle must be one of"), ({"rudder_limit": 2.0}, "rudder_limit")]:
        with pytest.raises(ValueError, match=match):
            tasks.load("waypoint", task_kwargs=kwargs)


def test_compass_conventions_and_the_crab_angle():
    """The ground velocity U h(psi) + c of the crab heading lies along the course (vector sum,
    independent of the formula), across random currents slower than the glider."""
    np.testing.assert_allclose(compass_vector(np.pi / 2), [0.0, -1.0], atol=1e-16)   # east: world -y
    assert compass_angle([0.0, 1.0]) == pytest.approx(-np.pi / 2)                     # west
    np.testing.assert_allclose(right_normal([1.0, 0.0]), [0.0, -1.0])                 # north's starboard: east
    rng = np.random.default_rng(1)
    for _ in range(50):
        chi, u = rng.uniform(-np.pi, np.pi), rng.uniform(0.1, 0.3)
        c = rng.uniform(-1, 1, 2) * 0.09
        psi = crab_heading(chi, c, u)
        ground = u * compass_vector(psi) + c
        along = ground @ compass_vector(chi)
        assert along > 0 and abs(ground @ right_normal(compass_vector(chi))) < 1e-15
    # line of sight: to starboard of the leg (e > 0) the course turns to port by atan(e / Delta)
    assert course_to_leg([1.0, 0.0], 5.0, 20.0) == pytest.approx(-np.arctan(0.25))
    with pytest.raises(ValueError, match="water_speed"):
        crab_heading(0.0, (0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="lookahead"):
        course_to_leg([1.0, 0.0], 0.0, -1.0)


@pytest.mark.slow
def test_baseline_flies_the_route_and_the_crab_is_what_arrives():
    """The default route (docs/tasks.md): the roll pilot reaches all three waypoints within the
    episode, within 10 m of every leg and in the band; without the crab correction the line of
    sight settles Delta tan(asin(c / U)) = 8.3 m downstream of the first leg (U = 0.13 m/s, the
    sawtooth's average speed through the water) and never arrives."""
    out = {}
    for name in ("pilot", "pilot_no_crab"):
        env = tasks.load("waypoint", task_kwargs={"random": 0})
        t, states, _, _, obs = baselines.record_episode(env, baselines.make_policy(name, env))
        ct = np.array([o["cross_track"][0] for o in obs])
        out[name] = (env.task, ct, -states.position[:, 2])
    task, ct, depth = out["pilot"]
    assert task.done and len(task.arrival_times) == 3
    assert np.abs(ct).max() < 10.0 and 1.0 <= depth.min() and depth.max() <= 6.0
    task, ct, _ = out["pilot_no_crab"]
    assert not task.arrival_times


def sawtooth_of_route(seconds: float = 600.0, vehicles=("rogue", "slocum")) -> dict:
    """The ways of turning compared (docs/tasks.md, "Roll against rudder"): each vehicle's
    baseline pilot on its default route, seed 0, for ``seconds``: :func:`sawtooth_of` its flight."""
    out = {}
    for vehicle in vehicles:
        env = tasks.load("glider/waypoint", task_kwargs={"vehicle": vehicle, "random": 0, "time_limit": seconds})
        t, states, _, _, obs = baselines.record_episode(env, baselines.make_policy("pilot", env))
        out[vehicle] = sawtooth_of(env.task, t, states, obs)
    return out


def sawtooth_of(task, t, states, obs, seconds: float | None = None) -> dict:
    """The sawtooth of a recorded flight (record_episode's t, states, observations; its first
    ``seconds`` [s] if given): time per cycle [s], depth overshoot past the band after its first
    bottom and top [m] (|miss|, max), the first two misses, the slowest speed through the water
    [m/s], the waypoints reached by then, every miss [m] (past the edge positive, short negative)
    in the order flown."""
    from test_inflection import turn_arounds
    n = t.size if seconds is None else int(np.searchsorted(t, seconds + 1e-9))
    t, depth = t[:n], -states.position[:n, 2]
    speed = np.linalg.norm([o["body_velocity"] for o in obs[:n]], axis=1)
    times, depths, bottom = turn_arounds(t, depth)
    over = np.where(bottom, depths - task.depth_bottom, task.depth_top - depths)
    late = times > max(times[bottom][0], times[~bottom][0]) + 1.0
    return {"turns_by": "rudder" if task.rudder_limit else "roll",
            "cycle_s": float(np.mean(np.diff(times[bottom & late]))),
            "overshoot_bottom_m": float(np.abs(over[bottom & late]).max()),
            "overshoot_top_m": float(np.abs(over[~bottom & late]).max()),
            "first_overshoot_m": [float(over[bottom][0]), float(over[~bottom][0])],
            "speed_min_m_s": float(speed[t > 10.0].min()),
            "reached": int(np.sum(np.asarray(task.arrival_times) <= t[-1])), "misses_m": over.tolist()}


@pytest.mark.slow
def test_roll_and_rudder_pilots_fly_the_sawtooth_onto_the_band():
    """Both vehicles' pilots (600 s): after the first turns ROGUE within 1 cm of the band, the
    Slocum within 15 cm (its battery pitch servo pitches over within the battery's +-2.16 cm of
    travel, models/slocum: 4.1 / 2.2 cm measured, docs/glider.md; the LQR's 5.6 / 2.8 cm drove
    the battery past that travel), the Slocum never slower than 0.15 m/s; each reaches the first
    waypoint."""
    m = sawtooth_of_route(600.0)
    assert m["rogue"]["overshoot_bottom_m"] < 0.01 and m["rogue"]["overshoot_top_m"] < 0.01
    assert m["slocum"]["overshoot_bottom_m"] < 0.15 and m["slocum"]["overshoot_top_m"] < 0.15
    assert m["slocum"]["speed_min_m_s"] > 0.15 and m["rogue"]["reached"] >= 1 and m["slocum"]["reached"] >= 1


def _unicycle_reaches(target, psi0: float, pursue, radius: float, capture: float, speed: float = 0.25,
                      dt: float = 1.0, seconds: float = 2000.0) -> float:
    """Closest approach [m] to ``target`` of a unicycle at ``speed`` [m/s] from the origin at compass
    heading psi0 [rad] whose turn rate is clipped to speed / radius (Dubins' car), steering with
    HeadingLaw's first-order law toward the course ``pursue(rel, psi, turn) -> (chi, turn)`` gives."""
    from movingmass.control.heading import HeadingLaw
    law = HeadingLaw(max_rate=speed / radius)
    p, psi, turn, best = np.zeros(2), float(psi0), 0, np.inf
    for _ in range(int(seconds / dt)):
        rel = np.asarray(target, float) - p
        best = min(best, float(np.hypot(*rel)))
        if best <= capture:
            break
        chi, turn = pursue(rel, psi, turn)
        psi += law.turn_rate(chi, psi) * dt
        p = p + speed * dt * compass_vector(psi)
    return best


def test_pursuit_course_reaches_points_inside_the_turning_circle():
    """pursuit_course on Dubins' car (an independent kinematic model: constant speed, turn rate
    clipped to V / R): every point of a ring 1..4 R around the start, at every bearing, is passed
    within the 1 m capture radius, including those inside a turning circle (bearing 60..120 deg at
    1.0..1.5 R), where pure pursuit (the bearing alone) orbits without reaching them; the car's
    radius R = 20 m, the pilot's 1.2 R (the heading law's first-order approach turns less hard)."""
    from movingmass.control.waypoint import pursuit_course
    radius, capture = 20.0, 1.0
    pilot = lambda rel, psi, turn: pursuit_course(rel, psi, 1.2 * radius, capture, turn)   # noqa: E731
    bare = lambda rel, psi, turn: (float(compass_angle(rel)), 0)                          # noqa: E731
    inside_missed = 0
    for distance in (1.0, 1.5, 2.5, 4.0):
        for degrees in range(-180, 180, 30):
            target = distance * radius * compass_vector(np.radians(degrees))
            assert _unicycle_reaches(target, 0.0, pilot, radius, capture) <= capture, (distance, degrees)
            if distance <= 1.5 and 60 <= abs(degrees) <= 120:
                inside_missed += _unicycle_reaches(target, 0.0, bare, radius, capture) > capture
    assert inside_missed >= 6        # of 12: without the circle check at least half orbit
    with pytest.raises(ValueError, match="turn_radius"):
        pursuit_course((1.0, 0.0), 0.0, 0.0)


@pytest.mark.slow
def test_the_slocum_flies_its_own_route():
    """The Slocum (rudder) on its default route (tasks.glider.WAYPOINT_ROUTES, docs/tasks.md "Roll
    against rudder"), seed 0: legs of 2.5-4 of its turn radii R = U / r_max (U = V cos xi of
    its glide, r_max its heading loop's hardest turn: 0.27 / 0.0174 = 15.5 m; 50 m legs, 3.2 R),
    the band of "about three" every vehicle's route is in (docs/tasks.md, "The route's size is
    the vehicle's": ROGUE 3.4 R, the Seawing 3.6 R): below 2.5 R the waypoint after the 90 deg
    corner may lie inside the turning circle the corner leaves (2.4 R across with the pilot's
    turn margin 1.2); above 4 R the corners are a smaller part of the mission than on the other
    vehicles' routes. The pursuit pilot reaches all three waypoints
    within the episode (1500 s; flown in 868 s), so never 50 m off a leg (that ends the
    episode). The first leg has no corner: the crabbed pursuit holds it within the 3 m arrival
    radius (0.95 m measured: the crab's residue, U being an average). After the 90 deg corner at
    (L, 0) the turn can carry it at most R off the second leg (an arc of radius R from the
    corner, tangent to the first leg, is R from the second's line when it has turned 90 deg; the
    pursuit turns back sooner: 6.9 m measured). The depth stays within the reward's band, 1 m
    beyond the switching depths 2 and 5 m (1.72-5.31 m measured: the first dive's and climb's
    misses, before the learned lead)."""
    env = tasks.load("glider/waypoint", task_kwargs={"vehicle": "slocum", "random": 0})
    policy = baselines.make_policy("pilot", env)
    leg = glider.WAYPOINT_ROUTES["slocum"][0]
    g = env.task.dive
    radius = g.speed * np.cos(g.glide_angle) / policy.pilot.max_rate
    assert 2.5 <= leg / radius <= 4.0, radius                 # the rule's band (docstring)
    t, states, _, _, obs = baselines.record_episode(env, policy)
    ct = np.array([o["cross_track"][0] for o in obs])
    depth = -states.position[:, 2]
    task = env.task
    assert task.done and len(task.arrival_times) == 3
    first = t <= task.arrival_times[0]
    second = (t > task.arrival_times[0]) & (t <= task.arrival_times[1])
    assert np.abs(ct[first]).max() < task.arrival_radius
    assert np.abs(ct[second]).max() < radius
    assert 1.0 <= depth.min() and depth.max() <= 6.0


def test_battery_pitch_servo_holds_the_glide_and_stays_in_its_travel():
    """BatteryPitchServo on the Slocum's glides: at the glide's own state its force is the glide's
    holding force u0 (from the steady-glide solution, independently) to round-off, its pump rate
    0; a nose higher than the glide's moves the battery's set-point forward, a large error clips
    it inside the slide's travel; refusals name the field."""
    from movingmass.control.pitch import BatteryPitchServo
    from movingmass.state import gravity_direction
    task = tasks.load("glider/waypoint", task_kwargs={"random": 0, "time_limit": SHORT, "vehicle": "slocum"}).task
    servo = BatteryPitchServo(task.params, (-0.02159, 0.02159))
    for glide in (task.dive, task.climb):
        g = gravity_direction(glide.quaternion)
        u, rate = servo.command_from(glide, g, np.zeros(3), glide.mass_position, np.zeros(3), glide.engine_volume)
        # u0 ~ 88 N: a few ulp of it
        np.testing.assert_allclose(u, glide.control, rtol=0, atol=1e-12 * 88.0)
        assert rate == 0.0
        up = gravity_direction(glide_quaternion_at(glide.pitch + 0.1))
        assert servo.setpoint(glide, up, np.zeros(3))[0] > glide.mass_position[0]
        far = gravity_direction(glide_quaternion_at(glide.pitch + 1.0))
        assert servo.setpoint(glide, far, np.zeros(3))[0] == pytest.approx(servo.travel[1])
    with pytest.raises(ValueError, match="travel"):
        BatteryPitchServo(task.params, (0.0, 0.001))
    with pytest.raises(ValueError, match="k_phi"):
        BatteryPitchServo(task.params, (-0.02, 0.02), k_phi=-0.01)
    with pytest.raises(ValueError, match="k_theta"):
        BatteryPitchServo(task.params, (-0.02, 0.02), k_theta=0.0)


def glide_quaternion_at(pitch: float) -> np.ndarray:
    from movingmass.analysis.glide import glide_quaternion
    return glide_quaternion(pitch)


def test_the_pilot_refuses_bad_pursuit_options():
    """WaypointPilot: turn_margin below 1 or not finite, a negative capture_radius, and a pitch
    servo on a rolling vehicle are refused, naming the option."""
    from movingmass.control.pitch import BatteryPitchServo
    from movingmass.control.waypoint import WaypointPilot
    env = tasks.load("waypoint", task_kwargs={"random": 0, "time_limit": SHORT})
    pilot = baselines.make_policy("pilot", env).pilot
    inf, steer = pilot.inflection, pilot.steer
    for kwargs, match in [({"turn_margin": 0.5}, "turn_margin"), ({"turn_margin": np.nan}, "turn_margin"),
                          ({"capture_radius": -1.0}, "capture_radius"),
                          ({"servo": BatteryPitchServo(env.task.params, (-0.02, 0.02))}, "pitch servo")]:
        with pytest.raises(ValueError, match=match):
            WaypointPilot(inf, steer, **kwargs)
