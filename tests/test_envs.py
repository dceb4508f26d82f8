"""Gymnasium environments: API conformance, equality with the dm_control tasks, the vector env.

Episodes are short (SHORT = 10 control steps); the actions small at first (the first episode
reaches its time limit) and then large (the mass reaches an end stop), so that within 25 steps
the comparisons cross both kinds of episode end and the reset after each.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import movingmass.envs as menvs
from movingmass import tasks

# s: 10 control steps (0.19 keeps clear of 0.2 / 0.02 = 10.000000000000002, see test_tasks.py)
SHORT = 0.19
IDS = list(menvs.ENV_IDS)


# The paper's law with damping, u = -K r_mbar - D r_mbar-dot (the damping_injection baseline's
# gains), keeps the mass off its end stops, so episodes under it reach the time limit.
K = np.array([1500.0, 1500.0, 327.0])
D = np.array([300.0, 300.0, 100.0])


def _action(obs, k, rng):
    """Step k's action from a flat observation (..., n): the damped law plus 10 % noise for the
    first 11 steps (the first episode runs into its time limit), then uniform random at 75 % of
    the limit (the mass soon reaches an end stop)."""
    u_max = tasks.actuator_force_limit(tasks.TASKS["descent"]().params)
    noise = rng.uniform(-u_max, u_max, obs.shape[:-1] + (3,))
    if k >= 11:
        return 0.75 * noise
    r, rdot = obs[..., 9:12], obs[..., 12:15]   # mass_position, mass_velocity (observation_layout)
    return -K * r - D * rdot + 0.1 * noise


@pytest.mark.parametrize("env_id", IDS)
def test_check_env(env_id):
    env = gym.make(env_id, render_mode="rgb_array", time_limit=SHORT).unwrapped
    with warnings.catch_warnings():
        # Advisories about our documented choices: the action is u_int [N] within the dm_control
        # bounds (not [-1, 1]), and the observation Box is unbounded (docs/tasks.md).
        warnings.filterwarnings("ignore", message=".*symmetric and normalized space.*")
        warnings.filterwarnings("ignore", message=".*observation space (minimum|maximum) value is.*")
        check_env(env)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_gym_env_equals_the_dm_control_env(env_id):
    """Same seed, same actions: identical observations, rewards and episode ends (exact)."""
    task = menvs.ENV_IDS[env_id]
    env = gym.make(env_id, time_limit=SHORT).unwrapped
    seed = 7
    dm = tasks.load(task, task_kwargs={"random": seed, "time_limit": SHORT})
    layout = menvs.observation_layout(dm.task, dm.physics)
    obs, _ = env.reset(seed=seed)
    ts = dm.reset()
    ends, rng = [], np.random.default_rng(0)
    for k in range(25):
        if task in tasks.TASKS:
            action = _action(obs, k, rng)
        else:   # sawtooth: uniform in its bounds (the mass soon reaches an end stop)
            action = rng.uniform(env.action_space.low, env.action_space.high)
        for name, where in layout.items():
            np.testing.assert_array_equal(obs[where], ts.observation[name])
        if ts.last():
            obs, _ = env.reset()           # both continue their task's RandomState
            ts = dm.reset()
            continue
        obs, reward, terminated, truncated, _ = env.step(action)
        ts = dm.step(action)
        assert reward == ts.reward
        assert (terminated or truncated) == ts.last()
        if ts.last():
            ends.append("terminated" if terminated else "truncated")
            # dm_control: discount 0 for the termination, 1 at the time limit
            assert ts.discount == (0.0 if terminated and not truncated else 1.0)
    # the comparison crossed both kinds of episode end, and the resets after them
    assert {"terminated", "truncated"} <= set(ends), ends


def test_reset_seed_reproduces_the_start_and_errors_are_clear():
    env = menvs.VehicleEnv("reorient", time_limit=SHORT)
    a, _ = env.reset(seed=3)
    b, _ = env.reset(seed=4)
    c, _ = env.reset(seed=3)
    np.testing.assert_array_equal(a, c)
    assert not np.array_equal(a, b)
    assert env.observation_space.shape == (18,) and env.action_space.shape == (3,)
    where = menvs.observation_layout(env.dm_env.task, env.dm_env.physics)
    assert (where["mass_position"], where["mass_velocity"]) == (slice(9, 12), slice(12, 15))  # _action's
    np.testing.assert_array_equal(env.action_space.high, tasks.actuator_force_limit(env.dm_env.task.params))
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    with pytest.raises(ValueError, match="action"):
        env.step([1.0, 2.0])
    with pytest.raises(ValueError, match="action"):
        env.step([np.nan, 0.0, 0.0])
    with pytest.raises(ValueError, match="unknown task"):
        menvs.VehicleEnv("swim")
    with pytest.raises(ValueError, match="render_mode"):
        menvs.VehicleEnv("descent", render_mode="human")
    fresh = menvs.VehicleEnv("descent", time_limit=SHORT)
    with pytest.raises(gym.error.ResetNeeded):
        fresh.step(np.zeros(3))


def test_make_by_module_path():
    # gymnasium 1.x imports the module named before ":" (it has no plugin entry points).
    env = gym.make("movingmass.envs:movingmass/Descent-v0", time_limit=SHORT)
    assert env.unwrapped.task_name == "descent"


# ----- the vector env ---------------------------------------------------------------------------
class _OneByOne:
    """Single envs stepped one by one with NEXT_STEP autoreset, for vehicles whose action bounds
    differ (SyncVectorEnv requires one action space)."""

    def __init__(self, envs):
        self.envs, self.done = envs, np.zeros(len(envs), dtype=bool)

    def reset(self, seed):
        self.done[:] = False
        return np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(self.envs)]), {}

    def step(self, actions):
        rows = [(e.reset()[0], 0.0, False, False) if d else e.step(a)[:4]
                for e, d, a in zip(self.envs, self.done, actions)]
        obs, rew, term, trunc = (np.array(x) for x in zip(*rows))
        self.done = term | trunc
        return obs, rew, term, trunc, {}


def _compare_with_single_envs(task, n_envs, n_steps, threads, params=None, seed=11):
    """Step VehicleVectorEnv and the single envs one by one (SyncVectorEnv of VehicleEnv, or
    _OneByOne for differing vehicles) with the same seeds and actions; every output must be
    bit-identical. Returns the counts of episode ends seen."""
    vec = menvs.VehicleVectorEnv(task, n_envs, threads=threads, time_limit=SHORT, params=params)
    if params is None:
        ref = gym.vector.SyncVectorEnv([lambda: menvs.VehicleEnv(task, time_limit=SHORT)] * n_envs)
        assert vec.single_observation_space == ref.single_observation_space
        assert vec.action_space == ref.action_space
    else:
        ref = _OneByOne([menvs.VehicleEnv(task, time_limit=SHORT, params=p) for p in params])
    obs, _ = vec.reset(seed=seed)
    ref_obs, _ = ref.reset(seed=seed)
    np.testing.assert_array_equal(obs, ref_obs)
    rng = np.random.default_rng(seed)
    ended = {"terminated": 0, "truncated": 0}
    for k in range(n_steps):
        actions = _action(ref_obs, k, rng)
        out, ref_out = vec.step(actions), ref.step(actions)
        for name, a, b in zip(("obs", "reward", "terminated", "truncated"), out[:4], ref_out[:4]):
            assert np.array_equal(a, b), (task, k, name)
            assert a.dtype == b.dtype and a.shape == b.shape, (name, a.dtype, b.dtype)
        ref_obs = ref_out[0]
        ended["terminated"] += int(out[2].sum())
        ended["truncated"] += int(out[3].sum())
    vec.close()
    return ended


@pytest.mark.parametrize("task", list(tasks.TASKS))
def test_vector_env_is_bit_identical_to_single_envs(task):
    ended = _compare_with_single_envs(task, n_envs=4, n_steps=25, threads=2)
    # the 25 steps crossed time limits and terminations, and the autoresets after them
    # (the 14 steps after the first episode's end would fail on a missed or extra reset)
    assert ended["truncated"] > 0 and ended["terminated"] > 0, ended


def test_vector_env_with_randomized_vehicles_is_bit_identical():
    params = menvs.randomized_params(3, seed=0, spread=0.2)
    masses = {p.moving_mass for p in params}
    assert len(masses) == 3  # three different vehicles, three models
    ended = _compare_with_single_envs("descent", n_envs=3, n_steps=25, threads=2, params=params)
    assert ended["truncated"] > 0 and ended["terminated"] > 0, ended
    # the calling thread (threads=0) gives the same numbers as the pool
    assert not np.array_equal(menvs.VehicleVectorEnv("descent", 3, params=params).action_space.high[:, 0],
                              np.full(3, tasks.actuator_force_limit(params[0])))   # per-vehicle bounds
    _compare_with_single_envs("reorient", n_envs=3, n_steps=12, threads=0, params=params)


def test_vector_env_api_and_errors():
    envs = gym.make_vec("movingmass/Descent-v0", num_envs=2, time_limit=SHORT, threads=1)
    assert isinstance(envs, menvs.VehicleVectorEnv)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP
    obs, _ = envs.reset(seed=[5, 9])
    single, _ = menvs.VehicleEnv("descent").reset(seed=9)
    np.testing.assert_array_equal(obs[1], single)
    stepped = envs.step(np.zeros((2, 3)))[0]
    again, _ = envs.reset(options={"reset_mask": np.array([False, True])})
    np.testing.assert_array_equal(again[0], stepped[0])      # row 0 untouched
    assert not np.array_equal(again[1], stepped[1])          # row 1 started anew
    assert envs.observation_space.shape == (2, 15) and envs.action_space.shape == (2, 3)
    with pytest.raises(ValueError, match="action"):
        envs.step(np.zeros(3))
    with pytest.raises(ValueError, match="seed"):
        envs.reset(seed=[1])
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.array([False, False])})
    envs.close()
    with pytest.raises(ValueError, match="num_envs"):
        menvs.VehicleVectorEnv("descent", 0)
    with pytest.raises(ValueError, match="params"):
        menvs.VehicleVectorEnv("descent", 2, params=menvs.randomized_params(3, seed=0))
    with pytest.raises(ValueError, match="threads"):
        menvs.VehicleVectorEnv("descent", 2, threads=-1)
    with pytest.raises(ValueError, match="hydro"):
        menvs.VehicleVectorEnv("descent", 2, hydro="callback")
    # sawtooth has no batched reward: make_vec falls back to SyncVectorEnv, the class says why
    with pytest.raises(ValueError, match="SyncVectorEnv"):
        menvs.VehicleVectorEnv("sawtooth", 2)
    saw = gym.make_vec("movingmass/Sawtooth-v0", num_envs=2, time_limit=SHORT)
    assert isinstance(saw, gym.vector.SyncVectorEnv) and saw.single_action_space.shape == (4,)
    saw.close()


# ----- issue 18 items 13, 14, 16: actions, seeds, sizes, closed envs, the exact step limit -----
EXACT = 0.16   # 0.16 / 0.02 = 8.0 exactly in float64: the step limit is a whole number of steps


def test_vector_env_truncates_at_an_exactly_dividing_limit_like_the_single_env():
    """At a limit of exactly 8 steps both envs truncate at the 8th step, not the 9th. (SHORT =
    9.5 steps could not tell `steps >= limit` from `steps > limit`; at the default 20 s / 0.02 s
    = 1000.0 the latter ran 1001 steps.)"""
    vec = menvs.VehicleVectorEnv("descent", 2, threads=0, time_limit=EXACT)
    ref = gym.vector.SyncVectorEnv([lambda: menvs.VehicleEnv("descent", time_limit=EXACT)] * 2)
    obs, _ = vec.reset(seed=4)
    ref_obs, _ = ref.reset(seed=4)
    rng = np.random.default_rng(4)
    truncated_at = []
    for k in range(10):
        actions = _action(ref_obs, k, rng)   # the damped law: the episodes reach their time limit
        out, ref_out = vec.step(actions), ref.step(actions)
        for a, b in zip(out[:4], ref_out[:4]):
            assert np.array_equal(a, b), k
        assert not out[2].any()
        if out[3].any():
            truncated_at.append(k)
        ref_obs = ref_out[0]
    vec.close()
    assert truncated_at == [7], truncated_at   # step 8 (k = 7) ends both; k = 8 is the autoreset


@pytest.mark.parametrize("make", ["single", "vector"])
@pytest.mark.parametrize("action", [
    np.array([1 + 1j, 0, 0]), np.array([0, 0, 1j]), np.array([True, False, True]),
    np.array(["1", "2", "3"]), np.array([1.0, None, 2.0], dtype=object)], ids=repr)
def test_non_real_actions_are_refused(make, action):
    """Complex actions were cast to float (the imaginary part dropped without a word)."""
    if make == "single":
        env = menvs.VehicleEnv("descent")
        env.reset(seed=0)
        a = action
    else:
        env = menvs.VehicleVectorEnv("descent", 2, threads=0)
        env.reset(seed=0)
        a = np.stack([action, action])
    with pytest.raises(ValueError, match="real numbers"):
        env.step(a)
    env.step(np.zeros_like(a, dtype=np.int64))   # integers are real: accepted
    env.close()


def test_vector_env_takes_every_seed_the_single_env_takes():
    top = 2 ** 32 - 1
    single, _ = menvs.VehicleEnv("descent").reset(seed=top)
    nxt, _ = menvs.VehicleEnv("descent").reset(seed=0)
    for vec in (menvs.VehicleVectorEnv("descent", 2, threads=0),
                gym.make_vec("movingmass/Sawtooth-v0", num_envs=2)):
        obs, _ = vec.reset(seed=top)            # env 1 gets (s + 1) mod 2**32 = 0
        if isinstance(vec, menvs.VehicleVectorEnv):
            np.testing.assert_array_equal(obs[0], single)
            np.testing.assert_array_equal(obs[1], nxt)
        with pytest.raises(ValueError, match="4294967296"):   # the user's own value is quoted
            vec.reset(seed=2 ** 32)
        vec.close()


@pytest.mark.parametrize("env_id", ["movingmass/Sawtooth-v0", "movingmass/Recover-v0"])
def test_make_vec_with_no_envs_is_a_clear_error(env_id):
    with pytest.raises(ValueError, match="num_envs must be a positive integer, got 0"):
        gym.make_vec(env_id, num_envs=0)


def test_num_envs_beyond_the_available_memory_is_refused_with_the_estimate(monkeypatch):
    from movingmass.envs import _vector
    assert _vector.check_num_envs(1000) == 1000   # ~12 MB: fits any machine that runs the suite
    monkeypatch.setattr(_vector, "available_memory", lambda: 100_000_000)   # 100 MB left
    with pytest.raises(ValueError, match=r"num_envs=20000 would need about 126 MB .* 100 MB available"):
        menvs.VehicleVectorEnv("descent", 20000)
    with pytest.raises(ValueError, match=r"would need about 120 MB \(20 vehicle model"):
        gym.make_vec("movingmass/Sawtooth-v0", num_envs=20)   # one model per env
    # a sequence of params: one model per distinct object
    with pytest.raises(ValueError, match=r"\(17 vehicle model"):
        menvs.VehicleVectorEnv("descent", 17, params=menvs.randomized_params(17, seed=0))


@pytest.mark.parametrize("make", ["single", "vector"])
def test_a_closed_env_refuses_to_step_or_reset(make):
    env = menvs.VehicleEnv("descent") if make == "single" else menvs.VehicleVectorEnv("descent", 2, threads=0)
    env.reset(seed=0)
    action = env.action_space.sample() * 0
    env.step(action)
    env.close()
    env.close()   # idempotent
    with pytest.raises(gym.error.ClosedEnvironmentError):
        env.step(action)
    with pytest.raises(gym.error.ClosedEnvironmentError):
        env.reset(seed=0)
