"""Cross-validation of the MuJoCo model against the reference integrator of equations (2).

Used by ``movingmass validate`` and by docs/validation.md; regenerate the doc's numbers and
figure with ``PYTHONPATH=src python -m movingmass.analysis.validation --doc``.

Cases (each 20 s, sampled every 10 ms): the Section 5 example (equilibrium (9) perturbed in
attitude, rates, mass position and velocity), the same with r_g != 0 and a non-diagonal hull
inertia, with the body origin off the ellipsoid centre (Theta_12 != 0, buoyancy off the origin),
and with an arbitrary time-varying u_int added to the feedback.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from movingmass._linalg import quat_angle
from movingmass._progress import Progress, bar, meter
from movingmass.reference.equations import case1_rhs, case1_to_state, state_to_case1
from movingmass.state import State
from movingmass.reference.integrate import reference
from movingmass.params import VehicleParams

__all__ = ["Case", "cases", "ocean_cases", "ocean_report", "trajectory_errors", "max_errors", "run_reference", "run_case",
           "validate", "fluid_comparison", "BOUNDS", "QUANTITIES"]

# The validation bars (RK4, dt = 1 ms, 20 s): hull position [m], orientation [rad], mass position [m].
BOUNDS = {"position": 1e-8, "orientation": 1e-8, "mass_position": 1e-8}
QUANTITIES = ("position", "orientation", "mass_position", "velocity", "angular_velocity", "mass_velocity")
# RK4's error ratio for dt -> dt/2 is 2^4 = 16; the O(dt^5) term and the reference's own error
# (~1e-12) move it by well under 25%.
RATIO_BOUNDS = (12.0, 20.0)
SAMPLE = 0.01  # s between compared samples
T_FINAL = 20.0


@dataclasses.dataclass(frozen=True)
class Case:
    """One cross-validation run: vehicle, initial State, control u(t, State), horizon [s],
    pump rate(t, State) [m^3/s] of a buoyancy engine (None: none), uniform current (3,) [m/s]
    world frame (None: still water)."""

    name: str
    description: str
    params: VehicleParams
    initial: State
    control: Callable
    t_final: float = T_FINAL
    pump: Callable | None = None
    current: tuple | None = None

    @property
    def times(self) -> np.ndarray:
        return np.arange(int(round(self.t_final / SAMPLE)) + 1) * SAMPLE


def _time_varying(K):
    k = np.asarray(K, dtype=float)

    def control(t, s):
        # Potential shaping plus an arbitrary smooth forcing [N] (not a function of the state).
        return -k * s.mass_position + np.array(
            [3.0 * np.sin(1.3 * t), 2.0 * np.cos(0.7 * t + 0.4), 5.0 * np.sin(0.3 * t) ** 2])

    return control


def cases() -> list[Case]:
    """The cross-validation cases (see the module docstring)."""
    from movingmass.scenario import default_scenario

    sc = default_scenario()
    feedback = sc.controller.build()
    rg = sc.vehicle.with_(hull_cg=(0.006, -0.004, 0.02),
                          hull_inertia=[[7.3, 0.05, -0.02], [0.05, 7.2, 0.03], [-0.02, 0.03, 0.6]])
    # Centre of buoyancy towards the tail (up in the descent, keeping the vehicle bottom-heavy)
    # and off the axis: Theta_12 != 0 and a buoyancy moment about the origin.
    off = sc.vehicle.with_(hull_centre=(0.004, -0.003, -0.05))
    return [
        Case("section5", "Section 5 example, equilibrium (9) perturbed (attitude, rates, mass "
             "position and velocity)", sc.vehicle, sc.initial, feedback),
        Case("hull_cg", "r_g = (6, -4, 20) mm and a non-diagonal hull inertia", rg, sc.initial, feedback),
        Case("off_centre", "body origin off the ellipsoid centre: c = (4, -3, -50) mm (Theta_12 != 0)",
             off, sc.initial, feedback),
        Case("time_varying_u", "u_int = -K r + (3 sin 1.3t, 2 cos(0.7t + 0.4), 5 sin^2 0.3t) N",
             sc.vehicle, sc.initial, _time_varying(sc.controller.K)),
    ]


# The fluid terms beyond the ideal fluid, on the Section 5 vehicle (each alone, then together).
DAMPING = {"linear": [4.0, 4.0, 1.0, 30.0, 30.0, 5.0], "quadratic": [2.0, 2.0, 0.5, 40.0, 40.0, 8.0]}
# The spheroid flies along its long axis e3 (nose down): forward e3, "down" e1.
LIFT_DRAG = {"forward_axis": [0.0, 0.0, 1.0], "down_axis": [1.0, 0.0, 0.0], "K_D0": 8.0, "K_D": 40.0,
             "K_beta": -30.0, "K_L": 60.0, "K_MR": 1.0, "K_p": -2.0, "K_M": -6.0, "K_q": -3.0,
             "K_MY": 6.0, "K_r": -3.0}
ENGINE = {"position": [0.01, 0.0, -0.4], "volume_range": [-1e-3, 1e-3], "max_rate": 1e-4}
CROSS_CURRENT = (0.3, 0.0, 0.0)   # m/s, world frame: across the descent


def _pump(t, s):
    """A smooth pump schedule [m^3/s] that keeps dV inside ENGINE's stroke (|dV| <= 8e-5 m^3)."""
    return 2e-5 * np.sin(0.25 * t + 0.3)


def fluid_cases() -> list[Case]:
    """The cases of the terms beyond the ideal fluid (see docs/validation.md)."""
    from movingmass.scenario import default_scenario

    sc = default_scenario()
    v, s0, fb = sc.vehicle, sc.initial, sc.controller.build()
    heavy = v.with_(hull_mass=v.hull_mass + 0.4)   # 0.4 kg heavy: it sinks, as a glider dives
    everything = v.with_(damping=DAMPING, lift_drag=LIFT_DRAG, buoyancy_engine=ENGINE,
                         hull_mass=v.hull_mass + 0.4)
    return [
        Case("damping", "Fossen damping, linear and quadratic", v.with_(damping=DAMPING), s0, fb),
        Case("lift_drag", "Leonard & Graver lift, drag, side force and moments along e3",
             v.with_(lift_drag=LIFT_DRAG), s0, fb),
        Case("engine", "buoyancy engine at the tail, pumping 2e-5 sin(0.25 t + 0.3) m^3/s",
             v.with_(buoyancy_engine=ENGINE), s0, fb, pump=_pump),
        Case("heavy", "hull 0.4 kg heavier than neutral", heavy, s0, fb),
        Case("current", "0.3 m/s cross-current, ideal fluid", v, s0, fb, current=CROSS_CURRENT),
        Case("all_terms", "every term together, heavy, in the cross-current", everything, s0, fb,
             pump=_pump, current=CROSS_CURRENT),
    ]


# The water column (docs/hydrodynamics.md, "The water column"): a stratified profile whose rows
# the 20 s runs do not cross (the hull starts at 20 m and sinks to 33 m, inside the 10-45 m pair:
# rho' = 0.114 kg/m^4 there, above eps rho^2 g = 0.031 kg/m^4, so the column is stable), and a
# glider hull's compressibility. OCEAN_PYCNOCLINE has a row at 25 m that the run crosses.
OCEAN_PROFILE = [[0.0, 1021.0], [10.0, 1022.0], [45.0, 1026.0], [200.0, 1028.0]]
OCEAN_PYCNOCLINE = [[0.0, 1020.0], [12.0, 1020.5], [25.0, 1025.5], [60.0, 1027.0]]
OCEAN_EPS = 3e-9                      # 1/Pa
OCEAN_START = (0.0, 0.0, -20.0)       # m: 20 m deep
OCEAN_CURRENT = (0.3, 0.0, 0.05)      # m/s: with a vertical part, so the depth is the ground's


def ocean_cases() -> list[Case]:
    """The water-column cases: the profile and eps alone, in a current with a vertical part, with
    every other term, and across a row of the profile (see docs/validation.md)."""
    from movingmass.scenario import default_scenario

    sc = default_scenario()
    v, fb = sc.vehicle, sc.controller.build()
    s0 = sc.initial._replace(position=np.array(OCEAN_START))
    column = v.with_(density_profile=OCEAN_PROFILE, compressibility=OCEAN_EPS)
    everything = column.with_(damping=DAMPING, lift_drag=LIFT_DRAG, buoyancy_engine=ENGINE)
    return [
        Case("ocean", "stratified profile (rows not crossed) and eps = 3e-9 1/Pa, from 20 m", column, s0, fb),
        Case("ocean_current", "the same in a current (0.3, 0, 0.05) m/s", column, s0, fb, current=OCEAN_CURRENT),
        Case("ocean_all_terms", "the same with damping, lift/drag and the engine pumping, in the current",
             everything, s0, fb, pump=_pump, current=OCEAN_CURRENT),
        Case("ocean_pycnocline", "a profile row (25 m) crossed at t ~ 10 s: rho' jumps by 0.34 kg/m^4",
             v.with_(density_profile=OCEAN_PYCNOCLINE, compressibility=OCEAN_EPS), s0, fb),
    ]


def ocean_report(backends=("plugin", "callback"), progress: Progress | None = None) -> dict:
    """Max errors of each water-column case against the reference with each backend, RK4 at
    1 ms, and at 0.5 ms for the plugin (the error ratio: 16 for RK4's order 4; a row crossing
    costs order, see docs/validation.md)."""
    todo = ocean_cases()
    bar_ = meter(progress)
    bar_.reset(total=len(todo) * (2 + len(backends)))
    out = {}
    for case in todo:
        ref = run_reference(case)
        bar_.update()
        res = {"description": case.description}
        for hydro in backends:
            res[hydro] = max_errors(ref, run_case(case, hydro=hydro))
            bar_.update()
        half = max_errors(ref, run_case(case, dt=5e-4, hydro=backends[0]))
        res["ratio_half_dt"] = {k: res[backends[0]][k] / half[k] for k in BOUNDS}
        bar_.update()
        out[case.name] = res
    return out


def trajectory_errors(ref: State, other: State) -> dict[str, np.ndarray]:
    """Per-sample errors (T,): |db| [m], rotation angle [rad], |dr_mbar| [m], |dv| [m/s],
    |dOmega| [rad/s], |dr_mbar-dot| [m/s]."""
    n = lambda a, b: np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1)  # noqa: E731
    return {
        "position": n(ref.position, other.position),
        "orientation": quat_angle(ref.quaternion, other.quaternion),
        "mass_position": n(ref.mass_position, other.mass_position),
        "velocity": n(ref.velocity, other.velocity),
        "angular_velocity": n(ref.angular_velocity, other.angular_velocity),
        "mass_velocity": n(ref.mass_velocity, other.mass_velocity),
    }


def max_errors(ref: State, other: State) -> dict[str, float]:
    """Maximum over the samples of each quantity of :func:`trajectory_errors`."""
    return {k: float(v.max()) for k, v in trajectory_errors(ref, other).items()}


def run_reference(case: Case) -> State:
    """The reference (DOP853, rtol = atol = 1e-12, on equations (1)-(2)) at case.times; in a
    current it integrates in the frame of the water (movingmass.reference.water)."""
    p = case.params.arrays()
    if case.current is not None or case.pump is not None:
        from movingmass.reference.water import reference_in_current
        return reference_in_current(p, case.initial, case.times, case.current or (0.0, 0.0, 0.0),
                                    case.control, case.pump)
    from movingmass.reference.ocean import row_coordinate
    y = reference(case1_rhs, state_to_case1(case.initial, p), case.times, p, case.control,
                  rows=row_coordinate(p))
    return case1_to_state(y, p)


def run_case(case: Case, dt: float = 1e-3, integrator: str = "RK4", hydro: str = "callback",
             **kwargs) -> State:
    """The MuJoCo model at case.times (callback hydrodynamics unless ``hydro`` says otherwise)."""
    from movingmass.mujoco.simulate import simulate_mujoco

    return simulate_mujoco(case.params, case.initial, case.times, case.control, pump=case.pump,
                           current=case.current, dt=dt, integrator=integrator, hydro=hydro, **kwargs)


def validate(progress: Progress | None = None, hydro: str = "callback") -> dict:
    """Run every case, the paper's and the fluid terms' (RK4 at 1 ms, and 0.5 ms for the
    convergence check); returns a JSON-ready report with ``passed``.

    hydro: the MuJoCo model's backend ("callback", "plugin" or "auto", see simulate_mujoco);
    progress: a tqdm-compatible meter, counted in runs (each case, then the convergence run).
    """
    if hydro == "auto":
        from movingmass.mujoco.plugin import default_backend
        hydro = default_backend()
    report = {"bounds": BOUNDS, "dt": 1e-3, "integrator": "RK4", "hydro": hydro, "t_final": T_FINAL,
              "cases": {}}
    todo = cases() + fluid_cases()
    bar = meter(progress)
    bar.reset(total=len(todo) + 1)
    passed = True
    ref0 = None
    for case in todo:
        t0 = time.perf_counter()
        ref = run_reference(case)
        t1 = time.perf_counter()
        mj = run_case(case, hydro=hydro)
        t2 = time.perf_counter()
        errs = max_errors(ref, mj)
        ok = all(errs[k] <= b for k, b in BOUNDS.items())
        passed &= ok
        report["cases"][case.name] = {"description": case.description, "max_errors": errs,
                                      "passed": ok, "seconds_reference": round(t1 - t0, 2),
                                      "seconds_mujoco": round(t2 - t1, 2)}
        if ref0 is None:
            ref0, case0, err0 = ref, case, errs
        bar.update()
    # Convergence: RK4's global error falls 2^4 = 16x when dt halves.
    half = max_errors(ref0, run_case(case0, dt=5e-4, hydro=hydro))
    ratios = {k: err0[k] / half[k] for k in BOUNDS}
    lo, hi = RATIO_BOUNDS
    conv_ok = all(lo < ratios[k] < hi for k in ("position", "mass_position"))
    report["convergence"] = {"case": case0.name, "dt": [1e-3, 5e-4], "max_errors_half_dt": half,
                             "ratio": ratios, "ratio_bounds": list(RATIO_BOUNDS), "passed": conv_ok}
    passed &= conv_ok
    bar.update()
    report["passed"] = bool(passed)
    return report


def fluid_comparison(case: Case | None = None) -> dict:
    """Errors over time of the callback model and of MuJoCo's ellipsoid fluid model (+ our
    buoyancy) against the reference, same case, RK4 at 1 ms."""
    case = cases()[0] if case is None else case
    ref = run_reference(case)
    ours = trajectory_errors(ref, run_case(case, hydro="callback"))
    fluid = trajectory_errors(ref, run_case(case, hydro="mujoco_fluid"))
    return {"case": case.name, "t": case.times, "callback": ours, "mujoco_fluid": fluid}


def plot_fluid_comparison(comp: dict, path: Path) -> None:
    """PNG of |db|, angle and |dr_mbar| over time for both models (log scale)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), sharex=True)
    titles = {"position": "hull position error [m]", "orientation": "orientation error [rad]",
              "mass_position": "mass position error [m]"}
    t = comp["t"]
    for ax, key in zip(axes, titles):
        for name, style in (("callback", "-"), ("mujoco_fluid", "--")):
            e = np.maximum(comp[name][key], 1e-16)
            label = "ours (added inertia in M, callback)" if name == "callback" else \
                "MuJoCo ellipsoid fluid model + buoyancy"
            ax.semilogy(t, e, style, label=label)
        ax.set_title(titles[key])
        ax.set_xlabel("t [s]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle(f"MuJoCo vs the reference of equations (2), case {comp['case']}, RK4 dt = 1 ms")
    fig.tight_layout()
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)


def _orders(case: Case, integrator: str, dts=(2e-3, 1e-3, 5e-4), t_final: float = 2.0) -> dict:
    """Observed order of ``integrator``: log2 of the error ratio for halved dt (2 s horizon)."""
    short = dataclasses.replace(case, t_final=t_final)
    ref = run_reference(short)
    errs = [max_errors(ref, run_case(short, dt=dt, integrator=integrator)) for dt in dts]
    return {"dt": list(dts), "max_errors": errs,
            "order": {k: [float(np.log2(a[k] / b[k])) for a, b in zip(errs, errs[1:])] for k in BOUNDS}}


def _zero_order_hold(case: Case, dts=(1e-3, 5e-4)) -> dict:
    """Errors of u = -K r held over each step (a digital controller) against the continuous
    closed loop of the reference (docs/validation.md, "Controller timing")."""
    ref = run_reference(case)
    return {"dt": list(dts),
            "max_errors": [max_errors(ref, run_case(case, dt=dt, control_mode="hold")) for dt in dts]}


def _fluid_timeline(comp: dict, threshold: float = 1e-4, at=(1.0, 2.0)) -> dict:
    """When MuJoCo's fluid model first departs by ``threshold`` [m], and its angle error at ``at``."""
    t, err = comp["t"], comp["mujoco_fluid"]
    first = {k: float(t[np.argmax(err[k] > threshold)]) if np.any(err[k] > threshold) else None
             for k in ("position", "mass_position")}
    return {"threshold_m": threshold, "first_time_above_s": first,
            "orientation_at_s": {str(a): float(err["orientation"][np.searchsorted(t, a)]) for a in at}}


def _doc_numbers(out_png: Path) -> dict:
    with bar("validate") as meter_:
        report = validate(progress=meter_)
    case0 = cases()[0]
    report["orders"] = {integ: _orders(case0, integ) for integ in ("Euler", "implicitfast", "implicit")}
    report["zero_order_hold"] = _zero_order_hold(case0)
    comp = fluid_comparison(case0)
    plot_fluid_comparison(comp, out_png)
    report["fluid_comparison"] = {name: {k: float(v.max()) for k, v in comp[name].items()}
                                  for name in ("callback", "mujoco_fluid")}
    report["fluid_timeline"] = _fluid_timeline(comp)
    report["figure"] = str(out_png)
    return report


def terms_report(backends=("plugin", "callback"), progress: Progress | None = None) -> dict:
    """The fluid-term cases against the reference with each backend: max errors and the error
    timelines (for :func:`plot_terms`)."""
    todo = fluid_cases()
    bar_ = meter(progress)
    bar_.reset(total=len(todo) * (1 + len(backends)))
    out = {"t": todo[0].times, "cases": {}}
    for case in todo:
        ref = run_reference(case)
        bar_.update()
        out["cases"][case.name] = {"description": case.description}
        for hydro in backends:
            errs = trajectory_errors(ref, run_case(case, hydro=hydro))
            out["cases"][case.name][hydro] = errs
            bar_.update()
    return out


def plot_terms(report: dict, path: Path, hydro: str = "plugin") -> None:
    """PNG: |db| and |dr_mbar| against time for each fluid-term case (log scale)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4), sharex=True)
    for name, res in report["cases"].items():
        for ax, key in zip(axes, ("position", "mass_position")):
            ax.semilogy(report["t"], np.maximum(res[hydro][key], 1e-16), label=name)
    for ax, title in zip(axes, ("hull position error [m]", "mass position error [m]")):
        ax.axhline(BOUNDS["position"], color="k", ls=":", lw=1, label="bound 1e-8")
        ax.set_title(title)
        ax.set_xlabel("t [s]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower right", ncol=2)
    fig.suptitle(f"MuJoCo ({hydro}, RK4 dt = 1 ms) minus the reference, terms beyond the ideal fluid")
    fig.tight_layout()
    from movingmass._atomic import atomic_path
    with atomic_path(Path(path)) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m movingmass.analysis.validation",
                                     description="Numbers and figure of docs/validation.md")
    parser.add_argument("--doc", action="store_true", help="also integrator orders and the fluid comparison + PNG")
    parser.add_argument("--png", type=Path, default=Path("docs/validation_fluid.png"))
    parser.add_argument("--terms", action="store_true",
                        help="only the fluid-term cases with both backends, and their PNG")
    parser.add_argument("--terms-png", type=Path, default=Path("docs/validation_terms.png"))
    parser.add_argument("--ocean", action="store_true",
                        help="only the water-column cases (density profile, compressibility)")
    args = parser.parse_args(argv)
    if args.ocean:
        with bar("ocean") as meter_:
            rep = ocean_report(progress=meter_)
        print(json.dumps(rep, indent=2))
        return 0
    if args.terms:
        with bar("terms") as meter_:
            rep = terms_report(progress=meter_)
        plot_terms(rep, args.terms_png)
        summary = {name: {h: {k: float(v.max()) for k, v in res[h].items()} for h in ("plugin", "callback")}
                   for name, res in rep["cases"].items()}
        print(json.dumps(summary, indent=2))
        return 0 if all(e[k] <= b for r in summary.values() for e in r.values() for k, b in BOUNDS.items()) else 1
    if args.doc:
        report = _doc_numbers(args.png)
    else:
        with bar("validate") as meter_:
            report = validate(progress=meter_)
    print(json.dumps(report, indent=2, default=float))
    return 0 if report["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
