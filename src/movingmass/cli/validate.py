"""``movingmass validate``: the MuJoCo model against the reference of equations (2)."""

from __future__ import annotations

import json
import sys

from movingmass._progress import bar
from movingmass.analysis.validation import BOUNDS, QUANTITIES, RATIO_BOUNDS, validate


def register(sub) -> None:
    p = sub.add_parser(
        "validate", help="cross-validate the MuJoCo model against the reference integrator",
        description="Run the cross-validation cases (20 s each, RK4 at dt = 1 ms, the native plugin's "
                    "hydrodynamics if it loads) against DOP853 on equations (2); print the maximum error per "
                    f"quantity. Exit status 1 if a bound is exceeded ({BOUNDS}; RK4's error ratio "
                    f"for dt/2 within {RATIO_BOUNDS}).")
    p.add_argument("--json", action="store_true", help="print the full report as JSON")
    p.add_argument("--hydro", choices=("callback", "plugin", "auto"), default="auto",
                   help="hydrodynamics backend of the MuJoCo model (default auto: the native plugin if "
                        "it loads, else the Python callback; callback: the Python callback, slower)")
    p.set_defaults(func=run)


def _table(report: dict) -> str:
    units = {"position": "m", "orientation": "rad", "mass_position": "m", "velocity": "m/s",
             "angular_velocity": "rad/s", "mass_velocity": "m/s"}
    head = f"{'case':<16}" + "".join(f"{q + ' [' + units[q] + ']':>26}" for q in QUANTITIES) + "  result"
    lines = [f"MuJoCo (RK4, dt = {report['dt']} s, hydro = {report['hydro']}) vs the reference, "
             f"{report['t_final']:g} s per case", head]
    for name, res in report["cases"].items():
        errs = res["max_errors"]
        lines.append(f"{name:<16}" + "".join(f"{errs[q]:>26.3e}" for q in QUANTITIES)
                     + ("  ok" if res["passed"] else "  FAILED"))
    conv = report["convergence"]
    ratios = ", ".join(f"{k} {v:.2f}" for k, v in conv["ratio"].items())
    lines.append(f"RK4 error ratio dt 1 ms -> 0.5 ms ({conv['case']}): {ratios} "
                 f"(expected 16, bounds {tuple(conv['ratio_bounds'])})" + ("  ok" if conv["passed"] else "  FAILED"))
    lines.append("bounds: " + ", ".join(f"{k} <= {v:g}" for k, v in BOUNDS.items()))
    lines.append("PASSED" if report["passed"] else "FAILED: a bound is exceeded")
    return "\n".join(lines)


def run(args) -> int:
    # On a terminal a bar; in a log (stderr redirected) a line per case: a run takes minutes.
    with bar("movingmass validate", enabled=None if not args.json or not sys.stderr.isatty() else False,
             unit="run", lines=True) as meter_:
        report = validate(progress=meter_, hydro=args.hydro)
    print(json.dumps(report, indent=2) if args.json else _table(report))
    return 0 if report["passed"] else 1
