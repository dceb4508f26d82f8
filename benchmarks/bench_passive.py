"""What the plugin's passive stage costs, in C: mj_passive against mj_makeM + mj_factorM.

The plugin's compute callback (mjplugin/hydrodynamics.c) rebuilds M from the composite rigid
bodies (mj_makeM), adds the added-inertia block, evaluates the wrench terms and refactors M
(mj_factorM), so that the passive stage is idempotent. This script measures, with no Python
per call, (a) one mj_passive of each model (bare: MuJoCo's own passive forces; plugin: plus the
hydrodynamics; all_terms: plus damping, lift/drag, the engine and the current) and (b) one
mj_makeM + mj_factorM of the same model, so that plugin - bare (per mj_passive) can be split
into the second M build/factorization and the arithmetic of the terms. RK4 calls mj_passive 4
times per step.

It writes a small C driver to a temporary directory, compiles it with `cc` against the headers
and libmujoco of the installed mujoco wheel, saves each model (built as in bench_plugin.py, RK4,
at that script's initial state) as .mjb and runs the driver: best of --repeat rounds of --calls
calls, in ns per call.

Command (docs/benchmarks.md): PYTHONPATH=src python benchmarks/bench_passive.py
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import mujoco

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_plugin import build, initial_state

from movingmass.mujoco import plugin as _plugin

# The drivers' common part: register the plugins, load the model and set the state. An .mjb names
# plugins by their slot in the global table, so they are registered in the order the Python
# bindings did: the wheel's own plugin directory first (at import mujoco), then ours.
LOAD_C = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <mujoco/mujoco.h>

/* plugin_lib, model.mjb, state.txt (full physics state, then ctrl), the wheel's plugin dir; the
   state is set in *pd and returned (malloc'ed); exits on a bad file */
static mjtNum* load(const char* lib, const char* mjb, const char* txt, const char* wheel,
                    mjModel** pm, mjData** pd) {
  mj_loadAllPluginLibraries(wheel, NULL);
  mj_loadPluginLibrary(lib);
  mjModel* m = mj_loadModel(mjb, NULL);
  if (!m) { fprintf(stderr, "cannot load %s\n", mjb); exit(1); }
  mjData* d = mj_makeData(m);
  int spec = mjSTATE_FULLPHYSICS, n = mj_stateSize(m, spec);
  mjtNum* s = malloc(sizeof(mjtNum) * n);
  FILE* f = fopen(txt, "r");
  for (int i = 0; i < n; i++) if (fscanf(f, "%lf", s + i) != 1) exit(2);
  for (int i = 0; i < m->nu; i++) if (fscanf(f, "%lf", d->ctrl + i) != 1) exit(3);
  fclose(f);
  mj_setState(m, d, s, spec);
  *pm = m;
  *pd = d;
  return s;
}
"""

DRIVER = LOAD_C + r"""
#include <time.h>

static double now(void) {
  struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char** argv) {
  /* argv: plugin_lib model.mjb state.txt calls repeat wheel_plugin_dir */
  mjModel* m;
  mjData* d;
  mjtNum* s = load(argv[1], argv[2], argv[3], argv[6], &m, &d);
  int spec = mjSTATE_FULLPHYSICS;
  mj_forward(m, d);
  long calls = atol(argv[4]); int repeat = atoi(argv[5]);
  double best_p = 1e30, best_m = 1e30, best_s = 1e30;
  for (int r = 0; r < repeat; r++) {
    double t0 = now();
    for (long k = 0; k < calls; k++) mj_passive(m, d);
    double t1 = now();
    for (long k = 0; k < calls; k++) { mj_makeM(m, d); mj_factorM(m, d); }
    double t2 = now();
    mj_setState(m, d, s, spec);
    for (long k = 0; k < calls / 80; k++) mj_step(m, d);
    double t3 = now();
    mj_setState(m, d, s, spec);
    mj_forward(m, d);
    if (t1 - t0 < best_p) best_p = t1 - t0;
    if (t2 - t1 < best_m) best_m = t2 - t1;
    if (t3 - t2 < best_s) best_s = t3 - t2;
  }
  printf("%.1f %.1f %.1f\n", 1e9 * best_p / calls, 1e9 * best_m / calls, 1e9 * best_s / (calls / 80));
  mj_deleteData(d); mj_deleteModel(m); free(s);
  return 0;
}
"""

MODELS = ("bare", "bare_engine", "plugin", "all_terms")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--calls", type=int, default=20000, help="calls per timed round")
    ap.add_argument("--repeat", type=int, default=15, help="rounds (best kept)")
    args = ap.parse_args(argv)
    if args.calls < 10 or args.repeat < 1:
        ap.error("--calls must be >= 10 and --repeat positive")
    if not _plugin.load():
        print(f"the plugin is unavailable: {_plugin.REASON}", file=sys.stderr)
        return 1
    mj = Path(mujoco.__file__).parent
    lib = next(mj.glob("libmujoco.so*"), None) or next(mj.glob("libmujoco*.dylib"))
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        exe = tmp / "passive"
        (tmp / "passive.c").write_text(DRIVER)
        subprocess.run(["cc", "-O2", "-std=c11", f"-I{mj / 'include'}", str(tmp / "passive.c"), "-o",
                        str(exe), str(lib), f"-Wl,-rpath,{mj}"], check=True)
        rows = {}
        for name in MODELS:
            m = build(name, "RK4")
            state, ctrl = initial_state(m)
            mujoco.mj_saveModel(m, str(tmp / f"{name}.mjb"))
            (tmp / f"{name}.txt").write_text(" ".join(repr(float(x)) for x in [*state, *ctrl]))
            out = subprocess.run([str(exe), str(_plugin.library_path()), str(tmp / f"{name}.mjb"),
                                  str(tmp / f"{name}.txt"), str(args.calls), str(args.repeat),
                                  str(mj / "plugin")],
                                 check=True, capture_output=True, text=True).stdout
            rows[name] = [float(x) for x in out.split()]
    print(f"\nC driver, best of {args.repeat} x {args.calls} calls, ns per call\n")
    print("| model | mj_passive [ns] | minus bare [ns] | mj_makeM + mj_factorM [ns] | mj_step (RK4, calls/80 steps) [ns] |")
    print("|---|---|---|---|---|")
    for name in MODELS:
        p, mf, st = rows[name]
        print(f"| {name} | {p:.0f} | {p - rows['bare'][0]:.0f} | {mf:.0f} | {st:.0f} |")
    print(f"\nload average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
