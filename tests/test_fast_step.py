"""The step's fast paths against the readable batched functions (issue 19 targets 1 and 2).

The tasks compute observation, reward and termination three ways: the readable batched
functions (``batch_observation``, ``batch_reward``, ``batch_termination`` of
tasks/vehicle.py, the reference), the scalar path of one state (``row_outputs``: the single
env's and the dm_control step, and the vector env's rows up to ``SCALAR_ROWS``) and the fast
batched path (``fast_batch_outputs``: the vector env's rows beyond). The fast paths repeat the
readable formulas' operations in their order, so on this machine they agree bit for bit; the
tests allow round-off (below), since numpy's transcendental functions may differ from libm's
in the last bits on other CPUs (e.g. numpy's AVX-512 exp and arccos).

Tolerances, derived: every observation is a sum of at most three products of a rotation entry
(|R_ij| <= 1, each ~10 flops from the quaternion) and a state component (|v| < 10 m/s here),
so two evaluations in different rounding differ by at most ~30 eps x 10 = 7e-14; 1e-13. The
rewards are products of gaussians of an angle acos(c): outside the bounds (>= 2 deg) the
derivative is at most s e^-1/2 / margin x 1 / sin(2 deg) ~ 3.7 x 28.6 ~ 110 per unit of c, and
c carries ~10 eps: ~2.4e-13, plus exp's own few ulp; 1e-12. Terminations compare the same
floats (the slides' qpos, no rotation) and must be equal.
"""

from __future__ import annotations

import collections
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from dm_control.rl import control

import movingmass.envs as menvs
from movingmass import tasks
from movingmass.envs import _vector
from movingmass.mujoco.layout import VehicleLayout

OBS_TOL, REWARD_TOL = 1e-13, 1e-12
STEPS = 300   # control steps per task: 6 s of physics, several episodes (terminations and resets)


def _actions(rng, obs, u_max):
    """The damped law with noise at 30 % of the limit: episodes of tens of steps, ending at an
    end stop now and then."""
    r, rdot = obs[..., 9:12], obs[..., 12:15]
    return -1500.0 * r - 300.0 * rdot + rng.uniform(-0.3, 0.3, obs.shape[:-1] + (3,)) * u_max


def _readable(task, physics):
    """(flat observation, reward, terminated) of the physics' state by the batched functions."""
    obs = np.concatenate(list(collections.OrderedDict(
        (k, v[0]) for k, v in task._one(task.batch_observation, physics).items()).values()))
    reward = float(task._one(task.batch_reward, physics)[0])
    return obs, reward, task.batch_termination(physics.vehicle, physics.data.qpos[None])[0]


@pytest.mark.parametrize("task_name", list(tasks.TASKS))
def test_scalar_step_path_equals_the_batched_functions(task_name):
    env = menvs.VehicleEnv(task_name, time_limit=1.0)
    dm = env.dm_env
    obs, _ = env.reset(seed=5)
    rng, u_max, ends = np.random.default_rng(5), env.action_space.high, 0
    for _ in range(STEPS):
        obs, reward, terminated, truncated, _ = env.step(_actions(rng, obs, u_max))
        ref_obs, ref_reward, ref_terminated = _readable(dm.task, dm.physics)
        np.testing.assert_allclose(obs, ref_obs, rtol=0, atol=OBS_TOL)
        assert abs(reward - ref_reward) <= REWARD_TOL, (reward, ref_reward)
        assert terminated == ref_terminated
        if terminated or truncated:
            ends += 1
            obs, _ = env.reset()
    assert ends >= 3, ends   # several episodes, both kinds of end among them in practice


@pytest.mark.parametrize("task_name", list(tasks.TASKS))
def test_fast_batched_path_equals_the_rows_and_the_batched_functions(task_name):
    n = _vector.SCALAR_ROWS + 4   # beyond the scalar rows: the fast batched path
    env = menvs.VehicleVectorEnv(task_name, n, threads=0, time_limit=0.5,
                                 params=menvs.randomized_params(n, seed=2))   # a different hull per row
    obs, _ = env.reset(seed=9)
    rng, u_max, ends = np.random.default_rng(9), env.action_space.high, 0
    for _ in range(STEPS // 4):
        obs, reward, terminated, truncated, _ = env.step(_actions(rng, obs, u_max))
        fast, rows, readable = env._outputs_fast(), env._outputs_by_row(), env._outputs_batched()
        for other in (rows, readable):
            np.testing.assert_allclose(fast[0], other[0], rtol=0, atol=OBS_TOL)
            np.testing.assert_allclose(fast[1], other[1], rtol=0, atol=REWARD_TOL)
            np.testing.assert_array_equal(fast[2], other[2])
        ends += int(np.sum(terminated | truncated))
    assert ends >= n, ends


def test_vector_env_beyond_the_scalar_rows_equals_single_envs():
    """The physics bit for bit, the episode ends exactly, observations and rewards to round-off."""
    n, task = _vector.SCALAR_ROWS + 2, "recover"
    vec = menvs.VehicleVectorEnv(task, n, threads=2, time_limit=0.19)
    ref = gym.vector.SyncVectorEnv([lambda: menvs.VehicleEnv(task, time_limit=0.19)] * n)
    obs, _ = vec.reset(seed=4)
    ref_obs, _ = ref.reset(seed=4)
    np.testing.assert_array_equal(obs, ref_obs)
    rng, u_max, ended = np.random.default_rng(4), vec.single_action_space.high, 0
    for _ in range(30):
        actions = _actions(rng, ref_obs, u_max)
        out, ref_out = vec.step(actions), ref.step(actions)
        np.testing.assert_allclose(out[0], ref_out[0], rtol=0, atol=OBS_TOL)
        np.testing.assert_allclose(out[1], ref_out[1], rtol=0, atol=REWARD_TOL)
        np.testing.assert_array_equal(out[2], ref_out[2])
        np.testing.assert_array_equal(out[3], ref_out[3])
        ref_obs = ref_out[0]
        ended += int(np.sum(out[2] | out[3]))
    for i, env in enumerate(ref.envs):   # the states themselves: rollout = mj_step, bit for bit
        physics = env.unwrapped.dm_env.physics
        np.testing.assert_array_equal(vec._state[i, vec._qpos], physics.data.qpos)
    assert ended > 0


def test_fast_paths_fall_back_on_a_degenerate_quaternion():
    """A zero quaternion: the scalar path hands over to the batched functions (their nan)."""
    dm = tasks.load("descent", task_kwargs={"random": 0})
    dm.reset()
    physics = dm.physics
    physics.data.qpos[physics.vehicle.qpos_free[3:]] = 0.0
    task = dm.task
    assert task.row_outputs(physics.rows, physics.data.qpos.tolist(), physics.data.qvel.tolist(), []) is None
    with np.errstate(invalid="ignore"):
        reward, obs, _ = task.step_outputs(physics)
        ref_obs, ref_reward, _ = _readable(task, physics)
    np.testing.assert_array_equal(obs, ref_obs)   # nan where the readable path has nan
    assert np.isnan(reward) and np.isnan(ref_reward)


def test_lean_physics_step_still_raises_on_an_invalid_state():
    """vehicle.Physics.step skips dm_control's context manager, not its check."""
    dm = tasks.load("descent", task_kwargs={"random": 0})
    dm.reset()
    dm.physics.data.qvel[:] = np.nan
    with pytest.raises(control.PhysicsError, match="BADQVEL"):
        dm.step(np.zeros(3))


def test_a_task_rewriting_a_batched_function_without_its_twins_steps_on_the_batched_functions():
    class Level(tasks.Descent):
        @classmethod
        def batch_reward(cls, layout, qpos, qvel, goal, rot=None):
            return np.full(qpos.shape[0], 0.25)

    assert tasks.Descent.fused_outputs and not Level.fused_outputs
    from movingmass.tasks import _base
    env = _base.Environment(tasks.make_physics(), Level(random=0), time_limit=0.19,
                            control_timestep=tasks.CONTROL_TIMESTEP)
    env.reset()
    assert env.step(np.zeros(3)).reward == 0.25


@pytest.mark.parametrize("task", ["recover", "reorient"])
def test_one_env_stepped_by_mj_step_is_bit_identical_to_the_single_env(task):
    """num_envs = 1 steps with mj_step instead of rollout: the same numbers, every output."""
    vec = menvs.VehicleVectorEnv(task, 1, threads=1, time_limit=0.19)
    single = menvs.VehicleEnv(task, time_limit=0.19)
    obs, _ = vec.reset(seed=6)
    ref_obs, _ = single.reset(seed=6)
    rng, u_max, ends, done = np.random.default_rng(6), single.action_space.high, set(), False
    for k in range(40):
        np.testing.assert_array_equal(obs[0], ref_obs)
        # the damped law (a time limit first), then random at 75 % of the limit (an end stop)
        action = _actions(rng, ref_obs, u_max) if k < 12 else rng.uniform(-0.75, 0.75, 3) * u_max
        obs, reward, terminated, truncated, _ = vec.step(action[None])
        if done:   # NEXT_STEP autoreset: the vector row restarts; the single env is reset
            ref_obs, _ = single.reset()
            assert reward[0] == 0.0 and not (terminated[0] or truncated[0])
            done = False
            continue
        ref_obs, ref_reward, ref_terminated, ref_truncated, _ = single.step(action)
        assert (reward[0], terminated[0], truncated[0]) == (ref_reward, ref_terminated, ref_truncated)
        if ref_terminated or ref_truncated:
            ends.add("terminated" if ref_terminated else "truncated")
            done = True
    assert ends == {"terminated", "truncated"}, ends


# ----- a vehicle read by its mechanism (models/seawing, tests/fixtures/tandem) -------------------
# VehicleLayout.get_state and leaving_hull of one MjData against the readable batched state and
# leaving_hull_of. The one-state path repeats their operations in their order (the same MuJoCo
# calls on the scratch, quat_to_mat's second normalization, matvec's and np.sum's sums left to
# right), so here they agree bit for bit; the tolerance allows round-off: every component is a
# sum of at most three products of a rotation entry (|R_ij| <= 1) and a state component (|v| <
# 10 m/s, |r| < 1 m), ~30 eps x 10 = 7e-14 apart in a different rounding; 1e-13 (OBS_TOL).
# leaving_hull compares the same floats with the same thresholds: equal.
TANDEM = Path(__file__).parent / "fixtures" / "tandem" / "tandem.xml"


def _same_state(layout, d):
    fast, readable = layout.get_state(d), layout.state(d.qpos, d.qvel, d.act)
    for name, a, b in zip(fast._fields, fast, readable):
        assert np.shape(a) == np.shape(b), name
        np.testing.assert_allclose(a, b, rtol=0, atol=OBS_TOL, err_msg=name)
    assert layout.leaving_hull(d) == bool(layout.leaving_hull_of(d.qpos))


def _random_mechanism_states(m, d, layout, rng, n):
    """n states of d: random hull pose and twist, the internal joints anywhere in (and 5 % past
    the ends of) their ranges (end stops and the hull's edge among them), random joint rates."""
    mech = layout.mechanism
    for _ in range(n):
        mujoco.mj_resetData(m, d)
        q = rng.normal(size=4)
        d.qpos[layout.qpos_free[:3]] = rng.uniform(-50, 50, 3)
        d.qpos[layout.qpos_free[3:]] = q / np.linalg.norm(q) * rng.uniform(0.999, 1.001)   # |q| drifts
        d.qvel[layout.dof_free] = rng.uniform(-1, 1, 6)
        for b in mech.moving:
            for j in b.joints:
                lo, hi = j.range if np.all(np.isfinite(j.range)) else (-1.0, 1.0)
                d.qpos[j.qpos] = rng.uniform(lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo))
                d.qvel[j.dof] = rng.uniform(-2, 2)
        if layout.engine_act >= 0:
            d.act[layout.engine_act] = rng.uniform(-1e-3, 1e-3)
        yield d
    # each limited joint just inside, at and just outside its end stops' 1 mm tolerance (the
    # others mid-range): the comparisons' edges
    limited = [j for b in mech.moving for j in b.joints if np.all(np.isfinite(j.range))]
    for j in limited:
        for x in (j.range[0] + 0.5e-3, j.range[0] + 1e-3, j.range[0] + 2e-3,
                  j.range[1] - 2e-3, j.range[1] - 1e-3, j.range[1] - 0.5e-3):
            mujoco.mj_resetData(m, d)
            for k in limited:
                d.qpos[k.qpos] = 0.5 * (k.range[0] + k.range[1])
            d.qpos[j.qpos] = x
            yield d


def test_mechanism_one_state_path_equals_the_batched_functions_on_the_seawing_waypoint_task():
    env = tasks.load("glider/waypoint", task_kwargs={"vehicle": "seawing", "random": 3})
    physics, task = env.physics, env.task
    layout = physics.vehicle
    assert layout.mechanism is not None
    rng = np.random.default_rng(3)
    spec = env.action_spec()
    ts, ends, leaving = env.reset(), 0, 0
    for _ in range(150):   # random drives and pump: the battery runs to its end stops
        ts = env.step(rng.uniform(spec.minimum, spec.maximum))
        d = physics.data.ptr
        _same_state(layout, d)
        obs = task.get_observation(physics)
        # the observation's rotation and water velocity, computed once, are the accessors'
        np.testing.assert_array_equal(obs["gravity"], physics.gravity_direction())
        np.testing.assert_array_equal(obs["body_velocity"], physics.water_velocity())
        readable = any(np.any(obs[k] < lo) or np.any(obs[k] > hi) for k, (lo, hi) in task._bounds.items())
        assert task.outside_bounds(physics) == readable
        p, i = physics.data.qpos[layout.qpos_free[:2]], task.target_index
        if i < len(task.waypoints):   # to_go's route after the target, summed once, is the readable sum
            rest = np.diff(task.waypoints[i:], axis=0)
            assert task.to_go(p) == float(np.linalg.norm(task.waypoints[i] - p) + np.hypot(rest[:, 0], rest[:, 1]).sum())
        leaving += layout.leaving_hull(d)
        if ts.last():
            ends += 1
            ts = env.reset()
    for d in _random_mechanism_states(physics.model.ptr, physics.data.ptr, layout, rng, 300):
        _same_state(layout, d)
        leaving += layout.leaving_hull(d)
    assert leaving > 0 and ends > 0, (leaving, ends)   # both outcomes met


def test_mechanism_one_state_path_equals_the_batched_functions_on_the_tandem_fixture():
    from movingmass.mujoco import plugin
    if not plugin.load():
        pytest.skip(f"native plugin not available: {plugin.REASON}")
    m = mujoco.MjModel.from_xml_path(str(TANDEM))
    d = mujoco.MjData(m)
    layout = VehicleLayout(m)
    assert len(layout.mechanism.moving) == 2   # two moving bodies: the weighted sum over them
    rng, leaving = np.random.default_rng(11), 0
    for d in _random_mechanism_states(m, d, layout, rng, 300):
        _same_state(layout, d)
        leaving += layout.leaving_hull(d)
    assert 0 < leaving < 300, leaving


def test_heading_of_one_quaternion_equals_the_batched_heading():
    """control.heading's Python-float path for one quaternion against its array path: the same
    IEEE operations give atan2 the same arguments (bit for bit here); 1e-15 allows libm's and
    numpy's atan2 to differ by an ulp or two of |psi| <= pi (4.4e-16) on other CPUs."""
    from movingmass.control.heading import heading
    rng = np.random.default_rng(7)
    q = rng.normal(size=(2000, 4))
    q *= rng.uniform(0.999, 1.001, (2000, 1)) / np.linalg.norm(q, axis=1, keepdims=True)
    batched = heading(q)
    one = np.array([heading(row) for row in q])
    assert all(isinstance(heading(row), np.float64) for row in q[:3])
    np.testing.assert_allclose(one, batched, rtol=0, atol=1e-15)
