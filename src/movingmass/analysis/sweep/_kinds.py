"""The kinds of evaluation a sweep row can be: its options, its result columns, its evaluation.

* ``stability``: the stability map's point check (movingmass.analysis.stability.point): Theorem
  5.1, the energy-Casimir certificate, the spectrum and (option ``simulate``) the nonlinear tilt
  run, for the scenario's vehicle and gains K (or the map's axes gamma_over_crit, k_over_k3);
* ``glide``: a steady glide of the scenario's vehicle (movingmass.analysis.glide): from
  glide_angle_deg and speed (steady_glide) or from pitch_deg and net_buoyancy (glide_from_pitch);
* ``mission``: a short run (movingmass.simulate) and its summary (movingmass.analysis.summary).

A row that cannot be evaluated is not an error of the sweep: its status says why (``invalid``:
a ValueError or an OverflowError, e.g. a drawn value no scenario accepts; ``no_glide``: NoSteadyGlide; ``budget``:
BudgetExceeded; ``diverged``: any other SimulationDiverged) and its error column gives the message.
Anything else (a bug) propagates.
"""

from __future__ import annotations

import json
import math

import numpy as np

from movingmass.analysis.glide import NoSteadyGlide, glide_from_pitch, steady_glide
from movingmass.analysis.stability.point import (MAP_COLUMNS, OMEGA_DT, SAMPLE, linear_row,
                                                 nonlinear_rows, point_gains)
from movingmass.errors import BudgetExceeded, SimulationDiverged, short

__all__ = ["KINDS", "kind_of", "outcome", "STATUSES"]

KINDS = ("stability", "glide", "mission")
MAX_TASKS = 1_000_000
STATUSES = ("ok", "invalid", "no_glide", "budget", "diverged")


def outcome(exc: BaseException) -> tuple:
    """(status, one-line message) of a row's failure."""
    status = ("no_glide" if isinstance(exc, NoSteadyGlide)
              else "invalid" if isinstance(exc, (ValueError, OverflowError))
              else "budget" if isinstance(exc, BudgetExceeded) else "diverged")
    return status, " ".join(str(exc).split())[:500] or type(exc).__name__


# An overflow (OverflowError: float ** of a huge drawn value) is the row's input out of range, not
# a bug: the row stays a row, "invalid", instead of stopping the sweep.
ROW_ERRORS = (ValueError, SimulationDiverged, OverflowError)


def _flatten(values: dict) -> dict:
    """{'a': [1, 2]} -> {'a[0]': 1, 'a[1]': 2}; None -> nan."""
    out = {}
    for key, v in values.items():
        if isinstance(v, (list, tuple, np.ndarray)):
            out.update({f"{key}[{i}]": float(x) for i, x in enumerate(v)})
        else:
            out[key] = float("nan") if v is None else v
    return out


class _Kind:
    """name; defaults: every option with its default; inputs: the numeric options a sweep may vary
    (named ``<kind>.<option>``); columns: the result columns."""

    name = ""
    defaults: dict = {}
    inputs: tuple = ()
    columns: tuple = ()

    def tasks_per_worker(self, options: dict) -> int:
        """How many tasks to cut the rows into per worker by default (load balance vs overhead)."""
        return 8

    def check_options(self, given, where: str = "spec.options") -> dict:
        """The options with defaults filled in; ValueError names the bad one."""
        if not isinstance(given, dict):
            raise ValueError(f"{where} must be an object, got {short(given)}")
        unknown = sorted(set(given) - set(self.defaults))
        if unknown:
            raise ValueError(f"{where}: unknown option(s) {unknown} for kind {self.name!r}; "
                             f"known: {sorted(self.defaults)}")
        out = {**self.defaults, **given}
        for key in self.defaults:
            self._check(f"{where}.{key}", key, out[key])
        return out

    def _check(self, where: str, key: str, value) -> None:
        raise NotImplementedError

    def check_row(self, options: dict) -> dict:
        """A row's options (swept inputs included) checked again, named as its columns."""
        for key, value in options.items():
            self._check(f"{self.name}.{key}", key, value)
        return options

    def check_swept(self, options: dict, swept: tuple) -> None:
        """Whether the fixed options and the swept inputs make a complete row (at parse time)."""

    def evaluate(self, items: list) -> list:
        """items: [(Scenario or the ValueError that refused it, options)]; returns, per item,
        (status, error message, {column: value}) with the columns of :attr:`columns`."""
        out = []
        for scenario, options in items:
            try:
                if isinstance(scenario, Exception):
                    raise scenario
                out.append(("ok", "", self.evaluate_one(scenario, self.check_row(options))))
            except ROW_ERRORS as exc:
                out.append((*outcome(exc), {}))
        return out

    def evaluate_one(self, scenario, options: dict) -> dict:
        raise NotImplementedError


def _positive_or_none(where, value, allow_none=True, positive=True):
    if value is None and allow_none:
        return
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 1e308:
        raise ValueError(f"{where} must be a number within float range, got an integer of "
                         f"{len(str(abs(value)))} digits")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
            or (positive and value <= 0):
        need = "a positive finite number" if positive else "a finite number"
        raise ValueError(f"{where} must be {need}{' or null' if allow_none else ''}, got {short(value)}")


def _bool(where, value):
    if not isinstance(value, bool):
        raise ValueError(f"{where} must be true or false, got {short(value)}")


class Stability(_Kind):
    name = "stability"
    defaults = {"simulate": True, "horizon": 200.0, "tilt0": 0.005, "tilt_limit": math.pi / 2,
                "growth_factor": 2.0, "dt": None, "speed": None, "gamma_over_crit": None, "k_over_k3": None}
    inputs = ("horizon", "tilt0", "tilt_limit", "growth_factor", "dt", "speed", "gamma_over_crit", "k_over_k3")
    columns = MAP_COLUMNS + ("k2_N_per_m", "gamma_crit_m", "fastest_frequency", "rk4_dt")

    def tasks_per_worker(self, options):
        # One batch per worker: batch RK4 costs ~1 ms a step whatever its size up to ~150 runs
        # (measured: 70 ms a run at 72 runs, 40 ms at 288 and 576, 10 s horizon), so big batches.
        return 1 if options["simulate"] else 8

    def _check(self, where, key, value):
        if key == "simulate":
            _bool(where, value)
        elif key == "speed":
            _positive_or_none(where, value, positive=False)
        else:
            _positive_or_none(where, value, allow_none=key in ("dt", "gamma_over_crit", "k_over_k3"))
        if key == "tilt_limit" and not value <= math.pi:
            raise ValueError(f"{where} must be at most pi, got {value!r}")
        if key == "growth_factor" and not value > 1:
            raise ValueError(f"{where} must exceed 1, got {value!r}")
        if key == "dt" and value is not None and not value <= SAMPLE:
            # The tilt runs sample every SAMPLE s and step a whole number of times per sample: a
            # longer step silently became SAMPLE (dt = 100 ran at 0.05 s).
            raise ValueError(f"{where} must be at most the tilt runs' sample interval {SAMPLE:g} s "
                             f"(it is rounded down to divide it), got {value!r}")

    def check_row(self, options):
        options = super().check_row(options)
        if not options["tilt0"] < options["tilt_limit"]:
            raise ValueError(f"stability.tilt0 ({options['tilt0']}) must be below stability.tilt_limit "
                             f"({options['tilt_limit']})")
        return options

    def evaluate(self, items):
        out, pending = [], {}
        for i, (scenario, options) in enumerate(items):
            try:
                if isinstance(scenario, Exception):
                    raise scenario
                options = self.check_row(options)
                if scenario.controller.type != "potential_shaping":
                    raise ValueError(f"scenario.controller.type must be 'potential_shaping' for a "
                                     f"stability row (u = -K r_mbar), got {scenario.controller.type!r}")
                params = scenario.vehicle
                speed = float(scenario.initial.velocity[2]) if options["speed"] is None else options["speed"]
                K, gamma, g_hat, k_hat, gamma_crit = point_gains(
                    params, speed, scenario.controller.K, options["gamma_over_crit"], options["k_over_k3"])
                row = linear_row(params, K, speed, options["horizon"], gamma, g_hat, k_hat)
            except ROW_ERRORS as exc:
                out.append((*outcome(exc), {}))
                continue
            row.update(gamma_crit_m=gamma_crit, rk4_dt=float("nan"))
            out.append(("ok", "", row))
            if options["simulate"]:
                crit = {k: float(options[k]) for k in ("horizon", "tilt0", "tilt_limit", "growth_factor")}
                # Runs of one vehicle, speed and criterion share a batch (the key compares contents).
                key = (json.dumps(params.to_dict(), sort_keys=True), row["speed_m_per_s"],
                       tuple(sorted(crit.items())))
                dt = options["dt"] if options["dt"] is not None else OMEGA_DT / row["fastest_frequency"]
                pending.setdefault(key, (params, crit, []))[2].append((i, K, dt, row["slowest_frequency"]))
        for (_, speed, _), (params, crit, members) in pending.items():
            runs = nonlinear_rows(params, np.array([m[1] for m in members]), speed,
                                  np.array([m[2] for m in members]), np.array([m[3] for m in members]), **crit)
            for (i, *_), run in zip(members, runs):
                if isinstance(run, Exception):
                    out[i] = (*outcome(run), {})
                else:
                    out[i][2].update(run)
        return out


class Glide(_Kind):
    name = "glide"
    defaults = {"glide_angle_deg": None, "speed": None, "pitch_deg": None, "net_buoyancy": None,
                "mass_z": None, "check_engine": True}
    inputs = ("glide_angle_deg", "speed", "pitch_deg", "net_buoyancy", "mass_z")
    columns = ("glide_angle_deg", "speed", "alpha_deg", "pitch_deg", "net_buoyancy_kg", "engine_volume",
               *(f"{v}[{i}]" for v in ("mass_position", "velocity", "control") for i in range(3)))

    def _check(self, where, key, value):
        if key == "check_engine":
            _bool(where, value)
        else:
            _positive_or_none(where, value, positive=key == "speed")

    def check_swept(self, options, swept):
        given = {k for k in self.inputs if options[k] is not None} | set(swept)
        forward, inverse = {"glide_angle_deg", "speed"}, {"pitch_deg", "net_buoyancy"}
        if not ((forward <= given and not inverse & given) or (inverse <= given and not forward & given)):
            raise ValueError(f"spec: a glide row needs either glide_angle_deg and speed or pitch_deg and "
                             f"net_buoyancy (in options or swept as glide.NAME), got {sorted(given - {'mass_z'})}")

    def evaluate_one(self, scenario, options):
        params = scenario.vehicle
        r3 = float(scenario.initial.mass_position[2]) if options["mass_z"] is None else options["mass_z"]
        if options["glide_angle_deg"] is not None:
            g = steady_glide(params, math.radians(options["glide_angle_deg"]), options["speed"], r3,
                             check_engine=options["check_engine"])
        else:
            g = glide_from_pitch(params, math.radians(options["pitch_deg"]), options["net_buoyancy"], r3,
                                 check_engine=options["check_engine"])
        return _flatten(g.to_dict())


class Mission(_Kind):
    name = "mission"
    defaults = {"model": "reference", "hydro": "auto"}
    inputs = ()
    columns = ("t_final", "samples", *(f"final_position[{i}]" for i in range(3)), "final_tilt_deg",
               "max_tilt_deg", "max_mass_offset", "mass_left_hull_at",
               *(f"casimir_drift[{i}]" for i in range(3)), "energy_drift", "energy_scale")

    def tasks_per_worker(self, options):
        return MAX_TASKS   # one row per task: a run takes seconds, the task overhead milliseconds

    def _check(self, where, key, value):
        from movingmass.driver import MODELS
        allowed = MODELS if key == "model" else ("auto", "plugin", "callback", "mujoco_fluid")
        if value not in allowed:
            raise ValueError(f"{where} must be one of {allowed}, got {short(value)}")

    def evaluate_one(self, scenario, options):
        from movingmass.analysis.summary import summarize
        from movingmass.driver import simulate
        hydro = {} if options["model"] == "reference" else {"hydro": options["hydro"]}
        run = simulate(scenario, model=options["model"], **hydro)
        summary = _flatten(summarize(scenario, run.t, run.states))
        return {c: summary.get(c, float("nan")) for c in self.columns}


_KINDS = {k.name: k() for k in (Stability, Glide, Mission)}


def kind_of(name: str) -> _Kind:
    return _KINDS[name]
