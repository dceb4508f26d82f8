"""Start-up cost of the package and its commands, as ratios to importing what they are built on.

Each variant is a fresh Python process; its cost is the CPU time (user + system) of that process,
from os.wait4's rusage, which the 7 other jobs on a shared 2-core machine disturb far less than the
wall clock (they delay the process; they do not make it do more work). The variants run
interleaved, one of each per round in a shuffled order, and each reports the median of its
rounds; the ratios are taken within the run:

  numpy_mujoco        python -c "import numpy, mujoco"                       (the base)
  movingmass          python -c "import movingmass"                          target <= 1.3x base
  envs                python -c "import movingmass.envs"                      target <= 1.8x base
  numpy_mujoco_scipy  python -c "import numpy, mujoco, scipy.optimize"       (the glide's base)
  glide               movingmass glide --scenario renders/scenarios/rogue_glide.json
                      --glide-angle -30 --speed 0.30 --mass-z 0.04 --json    target <= 1.5x that

--compare SRC adds movingmass, envs and glide run from another checkout's src/ (PYTHONPATH=SRC,
e.g. the commit before a change), in the same rounds: a before/after in one run.

Command (docs/benchmarks.md): .venv/bin/python benchmarks/bench_imports.py
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

from _rounds import header, interleaved, medians, spread

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
GLIDE = [PY, "-m", "movingmass", "glide", "--scenario", str(ROOT / "renders/scenarios/rogue_glide.json"),
         "--glide-angle", "-30", "--speed", "0.30", "--mass-z", "0.04", "--json"]
VARIANTS = {
    "numpy_mujoco": [PY, "-c", "import numpy, mujoco"],
    "movingmass": [PY, "-c", "import movingmass"],
    "envs": [PY, "-c", "import movingmass.envs"],
    "numpy_mujoco_scipy": [PY, "-c", "import numpy, mujoco, scipy.optimize"],
    "glide": GLIDE,
}
# variant -> (base, target ratio)
TARGETS = {"movingmass": ("numpy_mujoco", 1.3), "envs": ("numpy_mujoco", 1.8),
           "glide": ("numpy_mujoco_scipy", 1.5)}


def cpu_seconds(cmd: list[str], src: str | None = None) -> float:
    """CPU time (user + system) [s] of one run of ``cmd`` (with PYTHONPATH=src if given); raises
    if it fails."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    if src:
        env["PYTHONPATH"] = src
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, cwd=ROOT, env=env)
    _, status, usage = os.wait4(proc.pid, 0)
    err = proc.stderr.read().decode()
    proc.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"{cmd} failed: {err.strip()}")
    return usage.ru_utime + usage.ru_stime


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=15, help="rounds (each runs every variant once)")
    parser.add_argument("--seed", type=int, default=0, help="of the shuffled order in each round")
    parser.add_argument("--compare", metavar="SRC", help="another checkout's src/ to time as well")
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be positive")
    runs = {k: (cmd, None) for k, cmd in VARIANTS.items()}
    if args.compare:
        for name in list(TARGETS):
            runs[f"{name} ({args.compare})"] = (VARIANTS[name], str(Path(args.compare).resolve()))
            TARGETS[f"{name} ({args.compare})"] = TARGETS[name]
    for cmd, src in runs.values():   # warm the file cache and the bytecode caches once, untimed
        cpu_seconds(cmd, src)
    times = interleaved({k: (lambda r=r: cpu_seconds(*r)) for k, r in runs.items()}, args.repeat,
                        args.seed)
    med = medians(times)
    print(header(f"median of {args.repeat} interleaved rounds, CPU time (user + system) of each process"))
    print("| variant | CPU [s] (median) | min-max | ratio | target |")
    print("|---|---|---|---|---|")
    for name in runs:
        base, target = TARGETS.get(name, (None, None))
        ratio = f"{med[name] / med[base]:.2f}x {base}" if base else "(base)"
        tgt = f"<= {target}x" if target else ""
        print(f"| {name} | {med[name]:.3f} | {spread(times[name], '.3f')} | {ratio} | {tgt} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
