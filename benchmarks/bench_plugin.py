"""Cost per step of the hydrodynamics backends, and batch throughput against thread count.

Same vehicle (VehicleParams(), the paper's Section 5 hull and mass), same state, four models:
  bare     -- MuJoCo without hydrodynamics (rigid bodies and gravity only)
  fluid    -- MuJoCo's own ellipsoid fluid model (fluidshape="ellipsoid", <option density=rho>)
  plugin   -- the native plugin movingmass.hydrodynamics (mjplugin/)
  callback -- the Python mjcb_passive backend (movingmass.callback)
each stepped with RK4 and with implicitfast. Two loops:
  C loop      -- mujoco.rollout on one thread: nstep mj_step calls inside C (no Python per step);
                 the callback cannot run there (a Python callback needs the interpreter)
  Python loop -- `for _ in range(n): mujoco.mj_step(m, d)`, which adds the bindings' call
                 overhead to every step (how most scripts step)
Every timing is the best of --repeat runs of --nstep steps from the same state (the minimum is
the least noisy estimate of the cost on a shared machine); ratios are to "bare" in the same run.
Batch: mujoco.batch.Batch(plugin model, nsim) stepped --batch-nstep steps per call, for each
thread count, in steps per second.

Command (docs/benchmarks.md): PYTHONPATH=src python benchmarks/bench_plugin.py
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import mujoco
import numpy as np
from tqdm import tqdm

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
from test_plugin_models import model_xml, vehicle  # noqa: E402  (the tests' independent MJCF)

from movingmass import _plugin  # noqa: E402
from movingmass.params import VehicleParams  # noqa: E402

BACKENDS = ("bare", "fluid", "plugin", "callback")
INTEGRATORS = ("RK4", "implicitfast")


def build(params: VehicleParams, backend: str, integrator: str) -> mujoco.MjModel:
    hydro = {"bare": "none"}.get(backend, backend)
    density = params.fluid_density if backend == "fluid" else None
    xml = model_xml([vehicle(params, hydro=hydro)], gravity=params.gravity, integrator=integrator,
                    timestep=1e-3, density=density)
    return mujoco.MjModel.from_xml_string(xml)


def initial_state(m: mujoco.MjModel) -> np.ndarray:
    """Descent attitude (body 3-axis down) perturbed, moving at ~0.5 m/s, mass off centre."""
    d = mujoco.MjData(m)
    q = np.array([0.05, 1.0, 0.03, -0.02])
    d.qpos[3:7] = q / np.linalg.norm(q)
    d.qpos[7:10] = (0.01, -0.02, 0.05)
    d.qvel[0:6] = (0.05, 0.02, -0.5, 0.1, -0.05, 0.02)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    out = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, out, spec)
    return out


def time_python_loop(m, state, nstep, repeat) -> float:
    """Best seconds per step of a Python loop over mj_step."""
    d = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    best = np.inf
    for _ in range(repeat):
        mujoco.mj_setState(m, d, state, spec)
        t0 = time.perf_counter()
        for _ in range(nstep):
            mujoco.mj_step(m, d)
        best = min(best, time.perf_counter() - t0)
    return best / nstep


def time_c_loop(m, state, nstep, repeat) -> float:
    """Best seconds per step of mujoco.rollout on the calling thread (one trajectory)."""
    from mujoco import rollout

    d = mujoco.MjData(m)
    out = np.zeros((1, nstep, state.size))
    best = np.inf
    with rollout.Rollout(nthread=0) as r:
        for _ in range(repeat):
            t0 = time.perf_counter()
            r.rollout(m, d, state[None], nstep=nstep, state=out)
            best = min(best, time.perf_counter() - t0)
    return best / nstep


def batch_throughput(m, state, nsim, nstep, threads, repeat) -> dict:
    """Steps per second of mujoco.batch.Batch on the plugin model, per thread count."""
    from mujoco import batch

    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    out = {}
    for nthread in threads:
        b = batch.Batch(m, nsim=nsim, nthread=nthread)
        best = np.inf
        for _ in range(repeat):
            b.qpos[:], b.qvel[:], b.time[:] = d.qpos, d.qvel, d.time
            t0 = time.perf_counter()
            b.step(nstep=nstep)
            best = min(best, time.perf_counter() - t0)
        out[nthread] = nsim * nstep / best
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--nstep", type=int, default=2000, help="steps per timed run")
    ap.add_argument("--repeat", type=int, default=7, help="timed runs per measurement (best kept)")
    ap.add_argument("--nsim", type=int, default=256, help="simulations in the batch")
    ap.add_argument("--batch-nstep", type=int, default=200, help="steps per batch call")
    ap.add_argument("--threads", type=int, nargs="+", default=None,
                    help="batch thread counts (default 1, 2, 4, ... up to the CPU count)")
    ap.add_argument("--json", help="also write the numbers to this file")
    args = ap.parse_args(argv)
    if args.nstep < 1 or args.repeat < 1 or args.nsim < 1 or args.batch_nstep < 1:
        ap.error("--nstep, --repeat, --nsim and --batch-nstep must be positive")
    if not _plugin.load():
        print(f"the plugin is unavailable: {_plugin.REASON}", file=sys.stderr)
        return 1
    from movingmass import callback

    cpus = os.cpu_count() or 1
    threads = args.threads or sorted({1, *[2 ** k for k in range(1, 8) if 2 ** k <= cpus], cpus})
    params = VehicleParams()
    per_step = {}
    jobs = [(i, b) for i in INTEGRATORS for b in BACKENDS]
    for integrator, backend in tqdm(jobs, desc="per-step cost", unit="model"):
        m = build(params, backend, integrator)
        s = initial_state(m)
        entry = {}
        if backend == "callback":
            with callback.installed():
                entry["python"] = time_python_loop(m, s, args.nstep, args.repeat)
        else:
            entry["c"] = time_c_loop(m, s, args.nstep, args.repeat)
            entry["python"] = time_python_loop(m, s, args.nstep, args.repeat)
        per_step[(integrator, backend)] = entry
    mplug = build(params, "plugin", "RK4")
    mbare = build(params, "bare", "RK4")
    thr_plugin = batch_throughput(mplug, initial_state(mplug), args.nsim, args.batch_nstep,
                                  threads, max(1, args.repeat // 2))
    thr_bare = batch_throughput(mbare, initial_state(mbare), args.nsim, args.batch_nstep,
                                threads, max(1, args.repeat // 2))

    print(f"\nper-step cost (best of {args.repeat} x {args.nstep} steps), ratio to bare MuJoCo "
          f"in the same loop\n")
    print("| integrator | backend | C loop [us/step] | ratio | Python loop [us/step] | ratio |")
    print("|---|---|---|---|---|---|")
    for integrator in INTEGRATORS:
        base = per_step[(integrator, "bare")]
        for backend in BACKENDS:
            e = per_step[(integrator, backend)]
            c = (f"{e['c'] * 1e6:.2f} | {e['c'] / base['c']:.2f}x" if "c" in e else "n/a | n/a")
            py = f"{e['python'] * 1e6:.2f} | {e['python'] / base['python']:.2f}x"
            print(f"| {integrator} | {backend} | {c} | {py} |")
    print(f"\nbatch throughput, RK4, nsim = {args.nsim}, {args.batch_nstep} steps per call, "
          f"{cpus} CPUs\n")
    print("| threads | plugin [steps/s] | speed-up | bare [steps/s] | plugin / bare |")
    print("|---|---|---|---|---|")
    for k in threads:
        print(f"| {k} | {thr_plugin[k]:.3g} | {thr_plugin[k] / thr_plugin[threads[0]]:.2f}x | "
              f"{thr_bare[k]:.3g} | {thr_plugin[k] / thr_bare[k]:.2f} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"per_step": {f"{i}/{b}": v for (i, b), v in per_step.items()},
                       "batch_plugin": thr_plugin, "batch_bare": thr_bare,
                       "args": vars(args), "cpus": cpus}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
