"""Cost of ``simulate --model mujoco`` against a bare mj_step loop with the same controller.

The scenario is the default one (the paper's Section 5 descent, potential shaping u = -K r_mbar,
RK4 at dt = 1 ms, native plugin, a sample at every step) cut to --seconds. Each round times, in
a shuffled order, in CPU time of this process (time.process_time: the work done, which the
other jobs of a shared machine disturb far less than the wall clock):

  simulate        movingmass.simulate(scenario, model="mujoco"): what the command runs between
                  reading the scenario and writing the npz (model build, checks, the run, the
                  State arrays), with the controller in C (an affine actuator bias:
                  movingmass.mujoco.simulate.linear_law)
  simulate_py     the same with the controller as an opaque Python callable (no ``linear``
                  gains): the Python path, reading the State at every RK4 stage
  bare_py         the least a Python user writes: the same model, built once outside the timing,
                  mjcb_control = the same law on qpos directly (ctrl = -K qpos[slides]), a loop of
                  mj_step, qpos and qvel copied at every step
  bare_c          the same steps with the law as the affine bias and mujoco.rollout (no Python
                  per step): the physics alone

Reported: the median [us/step] over --repeat rounds and the ratios to bare_py (target 3 of
issue 19: simulate <= 1.5x bare_py); min and max too.

Command (docs/benchmarks.md): PYTHONPATH=src .venv/bin/python benchmarks/bench_simulate.py
"""

from __future__ import annotations

import argparse
import sys
import time

import mujoco
import numpy as np
from _rounds import header, interleaved, medians, spread
from mujoco import rollout

import movingmass
from movingmass.mujoco.layout import VehicleLayout
from movingmass.mujoco.model import build_model
from movingmass.mujoco.simulate import linear_control_in_c, linear_law, simulate_mujoco


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="simulated time per round [s]")
    parser.add_argument("--repeat", type=int, default=11, help="rounds (every variant once in each)")
    parser.add_argument("--seed", type=int, default=0, help="of the shuffled order")
    args = parser.parse_args(argv)
    if not args.seconds > 0 or args.repeat < 1:
        parser.error("--seconds and --repeat must be positive")

    sc = movingmass.default_scenario().with_(t_final=args.seconds)
    nstep = sc.times.size - 1
    law = sc.controller.build()
    k = np.asarray(sc.controller.K, dtype=float)
    opaque = lambda t, s: law(t, s)  # noqa: E731  (no .linear: the Python path)

    m = build_model(sc.vehicle, "plugin", timestep=sc.dt)
    lay = VehicleLayout(m)
    d = mujoco.MjData(m)
    slides, acts = lay.qpos_slide, lay.actuators

    def bare_py():
        mujoco.mj_resetData(m, d)
        lay.set_state(d, sc.initial)
        ctrl, qpos = d.ctrl, d.qpos

        def cb(m_, d_):
            ctrl[acts] = -k * qpos[slides]

        Q, V = np.empty((nstep + 1, m.nq)), np.empty((nstep + 1, m.nv))
        mujoco.set_mjcb_control(cb)
        try:
            mujoco.mj_forward(m, d)
            Q[0], V[0] = d.qpos, d.qvel
            for i in range(1, nstep + 1):
                mujoco.mj_step(m, d)
                Q[i], V[i] = d.qpos, d.qvel
        finally:
            mujoco.set_mjcb_control(None)
        return Q

    bias = linear_law(m, lay, law, "RK4")
    pool, d_roll = rollout.Rollout(nthread=0), mujoco.MjData(m)

    def bare_c():
        mujoco.mj_resetData(m, d)
        lay.set_state(d, sc.initial)
        with linear_control_in_c(m, d, lay, bias):
            x0 = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
            mujoco.mj_getState(m, d, x0, mujoco.mjtState.mjSTATE_FULLPHYSICS)
            out = np.empty((1, nstep, x0.size))
            pool.rollout([m], [d_roll], x0[None], np.zeros((1, nstep, m.nu)), nstep=nstep, state=out,
                         skip_checks=True)
        return out

    variants = {
        "simulate": lambda: movingmass.simulate(sc, model="mujoco", hydro="plugin"),
        "simulate_py": lambda: simulate_mujoco(sc.vehicle, sc.initial, sc.times, opaque, dt=sc.dt, hydro="plugin"),
        "bare_py": bare_py,
        "bare_c": bare_c,
    }
    # The variants compute the same trajectory (to round-off): checked once, untimed.
    ref = movingmass.simulate(sc, model="mujoco", hydro="plugin").states
    q_bare, x_c = bare_py(), bare_c()
    assert np.abs(q_bare[:, lay.qpos_slide] - ref.mass_position).max() < 1e-12
    qpos_c = x_c[0, -1, 1 + lay.qpos_slide]   # FULLPHYSICS: time, then qpos
    assert np.abs(qpos_c - ref.mass_position[-1]).max() < 1e-12
    def per_step(run):
        def measure():
            t0 = time.process_time()
            run()
            return (time.process_time() - t0) / nstep * 1e6
        return measure

    times = interleaved({name: per_step(run) for name, run in variants.items()}, args.repeat, args.seed)
    pool.close()
    med = medians(times)
    print(header(f"{nstep} RK4 steps of {sc.dt} s per round, median of {args.repeat} interleaved "
                 f"rounds, CPU time"))
    print("| variant | CPU [us/step] (median) | min-max | / bare_py | / bare_c |")
    print("|---|---|---|---|---|")
    for name in variants:
        print(f"| {name} | {med[name]:.1f} | {spread(times[name])} | "
              f"{med[name] / med['bare_py']:.2f}x | {med[name] / med['bare_c']:.2f}x |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
