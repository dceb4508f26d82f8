"""Cost of one dm_control step of glider/waypoint on the Seawing (a vehicle read by its mechanism).

One control step (10 RK4 physics steps of 5 ms, native plugin) of
``tasks.load("glider/waypoint", task_kwargs={"vehicle": "seawing", "random": 0})`` flown by the
"pilot" of tasks.baselines. Each round runs, in a shuffled order, --steps control steps of
  fast      -- the dm_control step (before_step, physics.step, after_step, reward, observation,
               termination) with VehicleLayout's one-state path (get_state, leaving_hull)
  batched   -- the same step of a second, identical environment whose layout reads the state
               with the readable batched functions instead (state(qpos, qvel, act),
               leaving_hull_of(qpos)): the layout's cost before its one-state path. The two fly
               the same flight (the paths agree bit for bit, tests/test_fast_step.py)
  pilot     -- the pilot's own call on the fast environment's time step
  raw       -- the physics alone: mj_step of the same model, 10 steps, then mj_step1 (as
               vehicle.Physics.step), with the controls the fast step applied, on its own MjData
Each variant's cost is its CPU time (time.process_time), the median over --repeat rounds.

--episode N prints instead the CPU time per control step of N steps of one episode,
``env.step(policy(ts))`` (the pilot included), and imports nothing else of movingmass: run it
with PYTHONPATH on another tree (main before a change) alternately with this one to compare
the two.

Command (docs/benchmarks.md): PYTHONPATH=src .venv/bin/python benchmarks/bench_mechanism_step.py
(and --episode 2000)
"""

from __future__ import annotations

import argparse
import copy
import sys
import time

import mujoco
import numpy as np
from _rounds import header, interleaved, medians, spread

from movingmass import tasks
from movingmass.tasks import baselines


def _environment():
    return tasks.load("glider/waypoint", task_kwargs={"vehicle": "seawing", "random": 0})


def _batched(env) -> None:
    """Make env's layout read the state with the batched functions (the readable path)."""
    layout = env.physics.vehicle
    layout.get_state = lambda d: layout.state(d.qpos, d.qvel, d.act)
    layout.leaving_hull = lambda d: bool(layout.leaving_hull_of(d.qpos))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200, help="control steps per round and variant")
    parser.add_argument("--repeat", type=int, default=11, help="rounds (every variant once in each)")
    parser.add_argument("--seed", type=int, default=0, help="of the shuffled order")
    parser.add_argument("--episode", type=int, default=0, help="time N steps of one episode instead")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.repeat < 1 or args.episode < 0:
        parser.error("--steps and --repeat must be positive, --episode not negative")
    if args.episode:
        return _episode(args.episode)

    fast, batched = _environment(), _environment()
    _batched(batched)
    policy = baselines.make_policy("pilot", fast)
    policies = {"fast": policy, "batched": copy.deepcopy(policy)}
    envs = {"fast": fast, "batched": batched}
    steps = {name: env.reset() for name, env in envs.items()}
    m = fast.physics.model.ptr
    d_raw = mujoco.MjData(m)
    n_sub = int(round(fast.control_timestep() / m.opt.timestep))
    recorded = {"state": None, "ctrl": []}
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS

    def step_round(name):
        env, pol, spent = envs[name], policies[name], 0.0
        ts = steps[name]
        if name == "fast":
            x0 = np.empty(mujoco.mj_stateSize(m, full))
            mujoco.mj_getState(m, env.physics.data.ptr, x0, full)
            recorded["state"], recorded["ctrl"] = x0, []
        for _ in range(args.steps):
            if ts.last():
                ts = env.reset()
            a = pol(ts)
            t0 = time.process_time()
            ts = env.step(a)
            spent += time.process_time() - t0
            if name == "fast":
                recorded["ctrl"].append(env.physics.data.ctrl.copy())
        steps[name] = ts
        return spent

    def pilot_round():
        pol, ts = copy.deepcopy(policy), steps["fast"]
        t0 = time.process_time()
        for _ in range(args.steps):
            pol(ts)
        return time.process_time() - t0

    def raw_round():
        if recorded["state"] is None:
            step_round("fast")
        mujoco.mj_setState(m, d_raw, recorded["state"], full)
        spent = 0.0
        for c in recorded["ctrl"]:
            d_raw.ctrl[:] = c
            t0 = time.process_time()
            mujoco.mj_step(m, d_raw, n_sub)
            mujoco.mj_step1(m, d_raw)
            spent += time.process_time() - t0
        return spent

    variants = {"fast": lambda: step_round("fast"), "batched": lambda: step_round("batched"),
                "pilot": pilot_round, "raw": raw_round}
    times = interleaved({k: (lambda f=f: f() / args.steps * 1e6) for k, f in variants.items()},
                        args.repeat, args.seed)
    med = medians(times)
    print(header(f"Seawing glider/waypoint, {args.steps} control steps ({n_sub} physics steps each) "
                 f"per round, median of {args.repeat} interleaved rounds, CPU time"))
    print("| variant | CPU [us/control step] (median) | min-max | / raw |")
    print("|---|---|---|---|")
    for name in variants:
        print(f"| {name} | {med[name]:.1f} | {spread(times[name])} | {med[name] / med['raw']:.2f}x |")
    return 0


def _episode(n: int) -> int:
    env = _environment()
    policy = baselines.make_policy("pilot", env)
    ts = env.reset()
    t0 = time.process_time()
    for _ in range(n):
        ts = env.step(policy(ts))
    spent = time.process_time() - t0
    print(f"{header(f'Seawing glider/waypoint with the pilot, {n} control steps of one episode, CPU time')}\n"
          f"{spent / n * 1e6:.1f} us/control step (last reward {ts.reward!r})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
