"""Integrators, separate from the vector fields.

* :func:`reference` -- scipy's DOP853 (explicit Runge-Kutta of order 8, adaptive) at tolerances
  near 1e-12: the ground truth every other model is judged by.
* :func:`rk4_batch` -- classical Runge-Kutta of order 4 with a fixed step, vectorized over a
  batch (N, 19) of initial conditions and parameters.

Both return samples of the full state y (see :mod:`movingmass.reference.equations`). The quaternion is
renormalized after each RK4 step (a projection that keeps the order) and R is always built
from q/|q|, so R^T R = I and |Gamma| = 1 hold to round-off.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from movingmass._linalg import normalize
from movingmass._progress import meter
from movingmass.errors import BudgetExceeded, SimulationDiverged
from movingmass.reference.equations import STATE_SIZE, zero_control
from movingmass.params import DynamicsArrays

__all__ = ["reference", "rk4_batch", "REFERENCE_ORDER", "RK4_ORDER", "REFERENCE_RTOL", "REFERENCE_ATOL",
           "reference_budget", "RK4_MAX_WORK"]

REFERENCE_ORDER = 8
RK4_ORDER = 4
REFERENCE_RTOL = 1e-12
REFERENCE_ATOL = 1e-12

Rhs = Callable[..., np.ndarray]

# Budgets, so that a stiff input fails in seconds instead of grinding for hours (exit status 3).
# DOP853 right-hand-side evaluations: measured 922 per simulated second on the default Section 5
# run (18434 for 20 s), 711-908 on the three scenarios of renders/scenarios/ (15128-21344); the
# budget allows ~22x the fastest-evaluating of those plus a floor for short runs (gains of 1e8
# need 10847 for 0.05 s and still fit; 1e12 needs millions). At ~0.17 ms an evaluation the
# budget is ~3.4 s of wall time per simulated second, plus ~3.4 s.
REFERENCE_NFEV_FLOOR = 20_000
REFERENCE_NFEV_PER_SECOND = 20_000
# Batch RK4: steps x (batch size + RK4_STEP_OVERHEAD). Measured on 2 cores: the default
# stability map (576 runs, 44000 steps each for 200 s) takes ~100 s, ~4 us a run-step; one run
# (`stability --simulate`, 16000 steps) takes 12.5 s, ~0.8 ms a step: the fixed cost of a step
# is that of ~200 runs. Default map: 44000 x 776 = 3.4e7; `stability --simulate`: 3.2e6. The
# budget, 1e8, is ~3x the default map: at most ~5-7 min of wall time.
RK4_STEP_OVERHEAD = 200
RK4_MAX_WORK = 100_000_000


def reference_budget(t0: float, t1: float) -> int:
    """The DOP853 evaluation budget for a horizon [t0, t1] (see REFERENCE_NFEV_PER_SECOND)."""
    return int(REFERENCE_NFEV_FLOOR + REFERENCE_NFEV_PER_SECOND * (t1 - t0))


class _OverBudget(Exception):
    pass


def _check_times(t) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError("sample times must be a strictly increasing 1-D array of >= 2 finite values")
    return t


def _solve_between_rows(fun, span, y0, t_eval, rows, rtol, atol):
    """solve_ivp from span[0] to span[1], with every step ending at or before the next kink of
    the field: rows(t, y) is continuous and integer at the kinks (the water column's rows).

    A piece runs until rows reaches the integer below or above its start (k - 1 or k + 1 when it
    starts on row k, so a row it turns back across before meeting another is stepped through).
    The step that crossed used the field beyond the kink, so it is redone: from the start of that
    step to the event time exactly, and the next piece starts there. Returns (sol, t, y (19, n))
    at t_eval (sol: the last solve_ivp result, for its status and message).
    """
    from scipy.integrate import solve_ivp   # lazily, as in reference()

    t_now, y_now = span[0], np.asarray(y0, dtype=float)
    ts, ys = [], []

    def keep(sol, upto):
        ts.append(sol.t[sol.t <= upto])
        ys.append(sol.y[:, sol.t <= upto])

    while True:
        s0 = float(rows(t_now, y_now))
        k = round(s0)
        lo, hi = (k - 1, k + 1) if abs(s0 - k) < 1e-9 else (np.floor(s0), np.ceil(s0))
        events = [lambda tt, yy, b=b: float(rows(tt, yy)) - b for b in (lo, hi)]
        for e in events:
            e.terminal = True
        todo = t_eval[t_eval > t_now] if ts else t_eval[t_eval >= t_now]
        sol = solve_ivp(fun, (t_now, span[1]), y_now, method="DOP853", t_eval=todo, rtol=rtol,
                        atol=atol, events=events, dense_output=True)
        if not sol.success:
            return sol, None, None
        if sol.status != 1:   # reached the end
            keep(sol, span[1])
            return sol, np.concatenate(ts), np.concatenate(ys, axis=1)
        t_event = float(next(te for te in sol.t_events if len(te))[0])
        t_step = float(sol.sol.ts[-2])   # the start of the step that crossed the row
        keep(sol, t_step)
        y_step = sol.sol(t_step)
        redo_eval = todo[(todo > t_step) & (todo <= t_event)]
        redo = solve_ivp(fun, (t_step, t_event), y_step, method="DOP853", rtol=rtol, atol=atol,
                         dense_output=True)
        if not redo.success:
            return redo, None, None
        if redo_eval.size:   # the samples from the dense output, as t_eval would give them
            ts.append(redo_eval)
            ys.append(redo.sol(redo_eval))
        t_now, y_now = t_event, redo.y[:, -1]


def reference(rhs: Rhs, y0, t, params: DynamicsArrays, control=zero_control,
              rtol: float = REFERENCE_RTOL, atol: float = REFERENCE_ATOL,
              progress=None, max_nfev: int | None = None, rows=None) -> np.ndarray:
    """Integrate one trajectory with DOP853; returns y at the times t, shape (len(t), 19).

    rhs: case1_rhs or case2_rhs; y0: (19,); params: unbatched DynamicsArrays; control u(t, State).
    progress: a tqdm-compatible meter (movingmass._progress), counted in output samples; with one
    the run is split into 20 segments, each restarted from the previous end state (an error of
    the order of the tolerance, not of a lower order).
    max_nfev: budget of right-hand-side evaluations over the whole run (default:
    :func:`reference_budget`); past it, BudgetExceeded (a SimulationDiverged). A failure of the
    integrator or a non-finite state is SimulationDiverged too.
    rows: None, or rows(t, y) -> float, continuous and integer where the field has a kink (the
    rows of a density profile crossed by the centre of buoyancy,
    :func:`movingmass.reference.ocean.row_coordinate`): the integration is restarted at each,
    so that DOP853 never steps across one (its error estimate assumes a smooth field).
    """
    t = _check_times(t)
    y0 = np.asarray(y0, dtype=float)
    if y0.shape != (STATE_SIZE,) or not np.all(np.isfinite(y0)):
        raise ValueError(f"y0 must be a finite array of shape ({STATE_SIZE},), got shape {y0.shape}")
    budget = reference_budget(t[0], t[-1]) if max_nfev is None else int(max_nfev)
    count = [0]
    where = [t[0]]

    def fun(s, y):
        count[0] += 1
        if count[0] > budget:
            raise _OverBudget
        if s > where[0]:   # the latest time reached (a NaN step size gives s = nan: skipped)
            where[0] = s
        return rhs(s, y, params, control)

    from scipy.integrate import solve_ivp   # here: the commands that never integrate do not load it

    edges = [0, t.size - 1] if progress is None else np.unique(np.linspace(0, t.size - 1, 21).astype(int))
    out = np.empty((t.size, STATE_SIZE))
    out[0] = y0
    bar = meter(progress)
    bar.reset(total=t.size - 1)
    for a, b in zip(edges[:-1], edges[1:]):
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                if rows is None:
                    sol = solve_ivp(fun, (t[a], t[b]), out[a], method="DOP853", t_eval=t[a:b + 1],
                                    rtol=rtol, atol=atol)
                    times, values = sol.t, sol.y
                else:
                    sol, times, values = _solve_between_rows(fun, (t[a], t[b]), out[a], t[a:b + 1],
                                                             rows, rtol, atol)
        except _OverBudget:
            raise BudgetExceeded(
                f"the reference integrator (DOP853 at rtol {rtol:g}) used its budget of {budget} "
                f"right-hand-side evaluations by t = {where[0]:.6g} s of {t[-1]:.6g} s: the "
                f"scenario is too stiff or too fast for it (very large controller gains K, D or "
                f"angular velocities); lower them, shorten t_final, or use --model mujoco") from None
        if not sol.success:
            raise SimulationDiverged(f"reference integrator failed at t = {t[a]:.6g} s: {sol.message}")
        if not np.all(np.isfinite(values)):
            raise SimulationDiverged(f"the reference integration produced non-finite states "
                                     f"between t = {t[a]:.6g} s and {t[b]:.6g} s")
        out[a:b + 1] = values.T
        bar.update(int(b - a))
    out[:, 3:7] = normalize(out[:, 3:7])
    return out


def check_rk4_work(steps: int, batch: int, max_work: int = RK4_MAX_WORK) -> None:
    """BudgetExceeded if ``steps`` RK4 steps of a batch of ``batch`` exceed ``max_work``
    (work = steps x (batch + RK4_STEP_OVERHEAD))."""
    work = float(steps) * (float(batch) + RK4_STEP_OVERHEAD)
    if not work <= max_work:
        raise BudgetExceeded(
            f"batch RK4 would take {float(steps):.3g} steps x ({batch} runs + {RK4_STEP_OVERHEAD}) = "
            f"{work:.3g}, more than its budget of {max_work:.3g} (RK4_MAX_WORK): shorten the "
            f"horizon, lower the gains (the step is set by the fastest mode) or run fewer cases")


def rk4_batch(rhs: Rhs, y0, t, params: DynamicsArrays, control=zero_control,
              substeps: int = 1, progress=None, max_work: int = RK4_MAX_WORK) -> np.ndarray:
    """Fixed-step RK4 over a batch; returns y at the times t, shape (len(t), N, 19).

    y0: (N, 19); params: DynamicsArrays broadcastable to (N, ...); each sample interval is split
    into ``substeps`` equal steps. progress: a tqdm-compatible meter, counted in samples.
    max_work: budget of steps x batch size, checked before the first step (BudgetExceeded).
    """
    t = _check_times(t)
    y = np.array(y0, dtype=float)
    if y.ndim != 2 or y.shape[-1] != STATE_SIZE or not np.all(np.isfinite(y)):
        raise ValueError(f"y0 must be a finite array of shape (N, {STATE_SIZE}), got {y.shape}")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be a positive integer, got {substeps!r}")
    check_rk4_work((t.size - 1) * int(substeps), y.shape[0], max_work)
    out = np.empty((t.size,) + y.shape)
    out[0] = y
    bar = meter(progress)
    bar.reset(total=t.size - 1)
    f = lambda s, x: rhs(s, x, params, control)  # noqa: E731
    for k in range(1, t.size):
        h = (t[k] - t[k - 1]) / substeps
        s = t[k - 1]
        for _ in range(int(substeps)):
            k1 = f(s, y)
            k2 = f(s + h / 2, y + h / 2 * k1)
            k3 = f(s + h / 2, y + h / 2 * k2)
            k4 = f(s + h, y + h * k3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            y[:, 3:7] = normalize(y[:, 3:7])
            s = s + h
        out[k] = y
        bar.update(1)
    return out
