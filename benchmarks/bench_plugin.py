"""Cost per step of the hydrodynamics backends, and batch throughput against thread count.

Every model is built from a VehicleParams through movingmass.mujoco.model (build_model /
build_spec: one source of truth, the shipped template models/movingmass/movingmass.xml patched
from the parameters), RK4 or implicitfast at dt = 1 ms, slides unlimited (slider_limits=False:
nv = 9 and no constraint rows, so the ratios are those of the hydrodynamics alone). The
paper's vehicle is VehicleParams() (the Section 5 hull and moving mass); "every term" is that
vehicle with movingmass.analysis.validation's DAMPING, LIFT_DRAG (nonzero coefficients, forward
axis e3, the spheroid's long axis), ENGINE and CROSS_CURRENT (opt.wind), 0.4 kg heavy, as in the
validation case all_terms. Backends:
  bare        -- build_model(VehicleParams(), "none"): rigid bodies and gravity only
  bare_engine -- bare with the buoyancy engine's actuator and site (build_model(params with
                 ENGINE, "none")): an actuator with an activation costs MuJoCo time of its own,
                 so this is the fair baseline of all_terms
  fluid       -- bare plus MuJoCo's own ellipsoid fluid model on the hull geom (fluidshape=
                 "ellipsoid", MuJoCo's default coefficients, <option density=rho>; shown for its
                 cost only). Built by build_spec(.., "none") + those settings: build_model's
                 "mujoco_fluid" takes its buoyancy from the Python callback, which the C loop
                 cannot run
  plugin      -- build_model(VehicleParams(), "plugin"): the native plugin, the paper's terms
  all_terms   -- build_model(every term, "plugin", current=CROSS_CURRENT)
  callback    -- build_model(VehicleParams(), "callback"): the Python mjcb_passive backend
                 (movingmass.mujoco.callback, physics in movingmass.mujoco.wrench, numpy)
  callback_all_terms -- the callback with every term on
each stepped with RK4 and with implicitfast; the engine's pump runs at ctrl = 2e-5 m^3/s. Loops:
  C loop      -- mujoco.rollout on one thread: nstep mj_step calls inside C (no Python per step);
                 the callback cannot run there (a Python callback needs the interpreter)
  Python loop -- `for _ in range(n): mujoco.mj_step(m, d)`, which adds the bindings' call
                 overhead to every step (how most scripts step)
Every timing is the best of --repeat rounds (default 40) of --nstep steps (default 250) from
the same state (the minimum is the least noisy estimate of the cost on a shared machine, and
short runs are more often uninterrupted); each round times every model once, in turn (the
callback installed only while its own models run), so that load changes hit all alike; ratios are to "bare" (and all_terms also to
"bare_engine") in the same run and the same loop.
--clock cpu times the calling thread's CPU time (time.thread_time) instead of the wall clock:
on a machine shared with other jobs the wall clock also counts the time the process waited for a
core, the CPU time nearly only its own work (mujoco.rollout runs on the calling thread here).
--backends restricts the models (bare is always included: it is the ratios' baseline).
Batch: mujoco.batch.Batch(model, nsim) stepped --batch-nstep steps per call (plugin, all_terms,
bare, RK4), for each thread count, in steps per second.

Command (docs/benchmarks.md): PYTHONPATH=src python benchmarks/bench_plugin.py
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import json
import os
import platform
import sys
import time

import mujoco
import numpy as np
from tqdm import tqdm

from movingmass.mujoco import plugin as _plugin
from movingmass.mujoco.layout import ENGINE, HULL, MASS
from movingmass.params import VehicleParams

BACKENDS = ("bare", "bare_engine", "fluid", "plugin", "all_terms", "callback", "callback_all_terms")
CALLBACKS = ("callback", "callback_all_terms")   # Python loop only
INTEGRATORS = ("RK4", "implicitfast")
PUMP_RATE = 2e-5   # m^3/s, the engine's ctrl (within ENGINE's max_rate 1e-4)


def vehicles():
    """(the paper's vehicle, the same with every optional term, the paper's with the engine only,
    the current [m/s])."""
    from movingmass.analysis.validation import CROSS_CURRENT, DAMPING, LIFT_DRAG
    from movingmass.analysis.validation import ENGINE as ENGINE_CFG

    paper = VehicleParams()
    every = paper.with_(damping=DAMPING, lift_drag=LIFT_DRAG, buoyancy_engine=ENGINE_CFG,
                        hull_mass=paper.hull_mass + 0.4)
    engine_only = paper.with_(buoyancy_engine=ENGINE_CFG)
    return paper, every, engine_only, tuple(CROSS_CURRENT)


def build(backend: str, integrator: str) -> mujoco.MjModel:
    from movingmass.mujoco.model import build_model, build_spec, compile_spec

    paper, every, engine_only, current = vehicles()
    kw = {"integrator": integrator, "timestep": 1e-3, "slider_limits": False}
    if backend == "bare":
        return build_model(paper, "none", **kw)
    if backend == "bare_engine":
        return build_model(engine_only, "none", **kw)
    if backend == "plugin":
        return build_model(paper, "plugin", **kw)
    if backend == "all_terms":
        return build_model(every, "plugin", current=current, **kw)
    if backend == "callback":
        return build_model(paper, "callback", **kw)
    if backend == "callback_all_terms":
        return build_model(every, "callback", current=current, **kw)
    if backend == "fluid":
        spec = build_spec(paper, "none", **kw)
        spec.option.density = paper.fluid_density
        spec.option.viscosity = 0.0
        spec.geom(HULL).fluid_ellipsoid = 1.0          # MuJoCo's default coefficients
        mass_geom = spec.geom(MASS)                    # inside the hull: no fluid force on it
        mass_geom.fluid_ellipsoid = 1.0
        mass_geom.fluid_coefs = [0.0] * 5
        m = compile_spec(spec)
        m.geom_fluid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, MASS), 1:] = 0.0
        return m
    raise ValueError(backend)


def initial_state(m: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """(full physics state, ctrl): descent attitude (body 3-axis down) perturbed, moving at
    ~0.5 m/s, mass off centre, engine dV = 2e-4 m^3 pumping at PUMP_RATE."""
    d = mujoco.MjData(m)
    q = np.array([0.05, 1.0, 0.03, -0.02])
    d.qpos[3:7] = q / np.linalg.norm(q)
    d.qpos[7:10] = (0.01, -0.02, 0.05)
    d.qvel[0:6] = (0.05, 0.02, -0.5, 0.1, -0.05, 0.02)
    pump = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, ENGINE)
    if pump >= 0:
        d.act[m.actuator_actadr[pump]] = 2e-4
        d.ctrl[pump] = PUMP_RATE
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    out = np.zeros(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, out, spec)
    return out, d.ctrl.copy()


CLOCKS = {"wall": time.perf_counter, "cpu": time.thread_time}
clock = CLOCKS["wall"]


def python_loop(m, state, ctrl, nstep, hook=contextlib.nullcontext):
    """A timer: seconds for nstep steps of a Python loop over mj_step from state, inside
    ``with hook():`` (the callback's installed(), so that other models run without it)."""
    d = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS

    def run():
        with hook():
            mujoco.mj_setState(m, d, state, spec)
            d.ctrl[:] = ctrl
            t0 = clock()
            for _ in range(nstep):
                mujoco.mj_step(m, d)
            return clock() - t0

    return run


def c_loop(m, state, ctrl, nstep, pool):
    """A timer: seconds for nstep steps of mujoco.rollout on the calling thread (pool: a
    Rollout(nthread=0))."""
    d = mujoco.MjData(m)
    out = np.zeros((1, nstep, state.size))
    control = np.asarray(ctrl, dtype=float).reshape(1, 1, -1) if m.nu else None  # tiled

    def run():
        t0 = clock()
        pool.rollout(m, d, state[None], control, nstep=nstep, state=out)
        return clock() - t0

    return run


def batch_loop(m, state, ctrl, nsim, nstep, nthread):
    """A timer: seconds for nstep steps of mujoco.batch.Batch(m, nsim, nthread)."""
    from mujoco import batch

    d = mujoco.MjData(m)
    mujoco.mj_setState(m, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    b = batch.Batch(m, nsim=nsim, nthread=nthread)

    def run():
        b.qpos[:], b.qvel[:], b.time[:] = d.qpos, d.qvel, d.time
        if m.na:
            b.act[:] = d.act
        b.ctrl[:] = ctrl
        t0 = time.perf_counter()
        b.step(nstep=nstep)
        return time.perf_counter() - t0

    return run


def best_times(timers: dict, repeat: int, desc: str) -> dict:
    """Best time of each timer over `repeat` rounds; each round runs every timer once, in turn,
    so that a change of the machine's load during the run hits all of them alike."""
    best = {k: np.inf for k in timers}
    for _ in tqdm(range(repeat), desc=desc, unit="round"):
        for k, run in timers.items():
            best[k] = min(best[k], run())
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    # Short runs, many rounds: on a shared machine a run of a few ms often gets a time slice to
    # itself, a run of 30 ms hardly ever, so the best of many short runs is the stabler estimate.
    ap.add_argument("--nstep", type=int, default=250, help="steps per timed run")
    ap.add_argument("--repeat", type=int, default=40, help="timed runs per measurement (best kept)")
    ap.add_argument("--batch-repeat", type=int, default=4, help="timed batch calls (best kept)")
    ap.add_argument("--nsim", type=int, default=256, help="simulations in the batch")
    ap.add_argument("--batch-nstep", type=int, default=200, help="steps per batch call")
    ap.add_argument("--threads", type=int, nargs="+", default=None,
                    help="batch thread counts (default 1, 2, 4, ... up to the CPU count)")
    ap.add_argument("--no-batch", action="store_true", help="skip the batch throughput")
    ap.add_argument("--json", help="also write the numbers to this file")
    ap.add_argument("--clock", choices=sorted(CLOCKS), default="wall",
                    help="wall clock or the thread's CPU time (see the module docstring)")
    ap.add_argument("--backends", nargs="+", choices=BACKENDS, default=None,
                    help="only these models (and bare)")
    args = ap.parse_args(argv)
    global clock
    clock = CLOCKS[args.clock]
    backends = BACKENDS if args.backends is None else tuple(
        b for b in BACKENDS if b == "bare" or b in args.backends
        or (b == "bare_engine" and any("all_terms" in x for x in args.backends)))
    if min(args.nstep, args.repeat, args.batch_repeat, args.nsim, args.batch_nstep) < 1:
        ap.error("--nstep, --repeat, --batch-repeat, --nsim and --batch-nstep must be positive")
    if args.threads is not None and min(args.threads) < 1:
        ap.error("--threads must be positive")
    if not _plugin.load():
        print(f"the plugin is unavailable: {_plugin.REASON}", file=sys.stderr)
        return 1
    from mujoco import rollout

    from movingmass.mujoco import callback

    cpus = os.cpu_count() or 1
    threads = args.threads or sorted({1, *[2 ** k for k in range(1, 8) if 2 ** k <= cpus], cpus})
    pool = rollout.Rollout(nthread=0)
    timers = {}
    for integrator in INTEGRATORS:
        for backend in backends:
            m = build(backend, integrator)
            s, ctrl = initial_state(m)
            if backend in CALLBACKS:  # a Python callback cannot run inside the C loop
                timers[(integrator, backend, "python")] = python_loop(m, s, ctrl, args.nstep,
                                                                      callback.installed)
            else:
                timers[(integrator, backend, "c")] = c_loop(m, s, ctrl, args.nstep, pool)
                timers[(integrator, backend, "python")] = python_loop(m, s, ctrl, args.nstep)
    best = best_times(timers, args.repeat, "per-step cost")
    pool.close()
    per_step = {}
    for (integrator, backend, loop), t in best.items():
        per_step.setdefault((integrator, backend), {})[loop] = t / args.nstep

    print(f"\nper-step cost (best of {args.repeat} x {args.nstep} steps, {args.clock} clock), ratio "
          f"to bare MuJoCo in the same loop; all_terms also to bare_engine\n")
    print("| integrator | backend | C loop [us/step] | ratio | Python loop [us/step] | ratio |")
    print("|---|---|---|---|---|---|")
    for integrator in INTEGRATORS:
        for backend in backends:
            e = per_step[(integrator, backend)]
            bases = [("bare", per_step[(integrator, "bare")])]
            if backend in ("all_terms", "callback_all_terms"):
                bases.append(("bare_engine", per_step[(integrator, "bare_engine")]))

            def cell(loop, e=e, bases=bases):
                if loop not in e:
                    return "n/a | n/a"
                r = ", ".join(f"{e[loop] / b[loop]:.2f}x" + ("" if n == "bare" else f" ({n})")
                              for n, b in bases)
                return f"{e[loop] * 1e6:.2f} | {r}"

            print(f"| {integrator} | {backend} | {cell('c')} | {cell('python')} |")
    out = {"per_step": {f"{i}/{b}": v for (i, b), v in per_step.items()}, "args": vars(args),
           "cpus": cpus, "date": datetime.date.today().isoformat(), "machine": platform.processor(),
           "loadavg": os.getloadavg()}
    if not args.no_batch:
        names = ("plugin", "all_terms", "bare")
        btimers = {}
        for name in names:
            bm = build(name, "RK4")
            s, ctrl = initial_state(bm)
            for k in threads:
                btimers[(name, k)] = batch_loop(bm, s, ctrl, args.nsim, args.batch_nstep, k)
        bbest = best_times(btimers, args.batch_repeat, "batch throughput")
        thr = {n: {k: args.nsim * args.batch_nstep / bbest[(n, k)] for k in threads} for n in names}
        print(f"\nbatch throughput, RK4, nsim = {args.nsim}, {args.batch_nstep} steps per call, "
              f"{cpus} CPUs (best of {args.batch_repeat})\n")
        print("| threads | plugin [steps/s] | speed-up | all_terms [steps/s] | speed-up | "
              "bare [steps/s] | speed-up | plugin / bare | all_terms / bare |")
        print("|---|---|---|---|---|---|---|---|---|")
        k0 = threads[0]
        for k in threads:
            cells = " | ".join(f"{thr[n][k]:.3g} | {thr[n][k] / thr[n][k0]:.2f}x" for n in names)
            print(f"| {k} | {cells} | {thr['plugin'][k] / thr['bare'][k]:.2f} | "
                  f"{thr['all_terms'][k] / thr['bare'][k]:.2f} |")
        out.update({f"batch_{n}": thr[n] for n in names})
    print(f"\nload average after the run: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
