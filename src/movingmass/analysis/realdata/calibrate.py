"""Calibrating the steady glide of a scenario's vehicle on real dives, and scoring it.

The data: a :class:`FlightData` record, its profiles inside a pressure window, split into
training and hold-out profiles. The model: :func:`steady.steady_flight` at each sample with the
record's pitch (corrected), in-situ density, pressure and pumped volume. The fit: least squares
(scipy.optimize.least_squares, trust region) of the modelled depth rate w against the measured
one on the training samples, plus ``speed_weight`` times the modelled speed against a measured
speed through water where one is given. docs/realdata.md gives the commands and the figures.

The measured w is -dp/dt / (rho g): the pressure's rate (numpy.gradient over the record, the
sample times as they are) over the in-situ density and gravity (positive up, as the model's
w = V sin(xi)).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import least_squares

from movingmass.analysis.realdata.data import FlightData
from movingmass.analysis.realdata.pitch import PitchRelation, fit_pitch_relation, predict_pitch
from movingmass.analysis.realdata.profiles import Profile
from movingmass.analysis.realdata.steady import DBAR, SteadyFlight, net_buoyancy, steady_flight
from movingmass.params import VehicleParams

__all__ = ["FIT_NAMES", "DEFAULT_FIT", "SMOOTHING", "Coefficients", "coefficients_of", "measured_w",
           "model_flight", "fit", "scores", "unidentifiable", "Calibration", "fitted_vehicle",
           "density_profile_of"]

# What --fit may name, and the default set (issue 16 item 4).
FIT_NAMES = ("K_D0", "K_D", "K_L0", "K_L", "hull_mass", "displaced_volume", "compressibility")
DEFAULT_FIT = ("K_D0", "K_L", "hull_mass")
LIFT_NAMES = ("K_D0", "K_D", "K_L0", "K_L")
SMOOTHING = 31          # samples of the centred running mean of w_rms_smoothed
# A direction of the fit's Jacobian (columns scaled to unit norm) whose singular value is below
# this fraction of the largest is one the data cannot tell from the others: a change of the
# residuals of 0.1 % moves the parameters along it by as much as the parameters themselves.
UNIDENTIFIABLE_RATIO = 1e-3
# A name counts in such a direction when its share of the singular vector (squared component)
# is above this.
UNIDENTIFIABLE_SHARE = 0.05


@dataclasses.dataclass(frozen=True)
class Coefficients:
    """The steady model's coefficients: K_D0 [kg/m], K_D [kg/(m rad^2)], K_L0 [kg/m], K_L
    [kg/(m rad)], hull_mass [kg] (the hull without the moving mass), displaced_volume V0 [m^3],
    compressibility eps [1/Pa]; moving_mass [kg] and gravity [m/s^2] are held."""

    K_D0: float
    K_D: float
    K_L0: float
    K_L: float
    hull_mass: float
    displaced_volume: float
    compressibility: float
    moving_mass: float
    gravity: float

    def with_(self, **changes) -> "Coefficients":
        return dataclasses.replace(self, **changes)

    def fitted(self, names) -> dict:
        return {n: float(getattr(self, n)) for n in names}


def coefficients_of(vehicle: VehicleParams) -> Coefficients:
    """The coefficients of a scenario's vehicle (ValueError if it has no lift_drag)."""
    if vehicle.lift_drag is None:
        raise ValueError("scenario.vehicle.lift_drag is null: the steady glide needs K_D0, K_D, K_L0, K_L")
    c = vehicle.lift_drag.coefficients
    return Coefficients(c["K_D0"], c["K_D"], c["K_L0"], c["K_L"], float(vehicle.hull_mass),
                        float(vehicle.displaced_volume), float(getattr(vehicle, "compressibility", 0.0)),
                        float(vehicle.moving_mass), float(vehicle.gravity))


def measured_w(data: FlightData, gravity: float) -> np.ndarray:
    """The measured vertical velocity (n,) [m/s], positive up: -dp/dt / (rho g)."""
    return -np.gradient(data.pressure * DBAR, data.time) / (data.density * gravity)


def model_flight(data: FlightData, pitch: np.ndarray, c: Coefficients, index=None) -> SteadyFlight:
    """The steady glide at the samples ``index`` (default all) of the record."""
    sl = slice(None) if index is None else index
    m0 = net_buoyancy(c.hull_mass + c.moving_mass, c.displaced_volume, c.compressibility,
                      data.density[sl], data.pressure[sl], data.buoyancy_drive[sl])
    return steady_flight(pitch[sl], m0, {n: getattr(c, n) for n in LIFT_NAMES}, c.gravity)


def _scale(name: str, c: Coefficients) -> float:
    """The size of a step in ``name`` that matters: its own magnitude, or (for a zero start) a
    typical value relative to the others."""
    value = abs(getattr(c, name))
    if value > 0:
        return value
    return {"K_L0": 0.01 * c.K_L, "K_D": 0.1 * c.K_L, "compressibility": 5e-10}.get(name, 1.0)


def _residuals(data, pitch, index, w_meas, speed, weight, names, base, scales):
    use_speed = speed is not None and weight > 0
    size = index.size + (int(np.isfinite(speed[index]).sum()) if use_speed else 0)

    def fun(x):
        c = base.with_(**{n: getattr(base, n) + s * xi for n, s, xi in zip(names, scales, x)})
        try:
            flight = model_flight(data, pitch, c, index)
        except ValueError:   # K_L or K_D0 stepped to <= 0: no model there
            return np.full(size, 1e3)
        r = flight.w - w_meas[index]
        if use_speed:
            ok = np.isfinite(speed[index])
            r = np.concatenate([r, weight * (flight.speed[ok] - speed[index][ok])])
        return r
    return fun


def fit(data: FlightData, pitch: np.ndarray, index: np.ndarray, start: Coefficients, names,
        speed_weight: float = 0.0) -> tuple[Coefficients, np.ndarray]:
    """Least squares of w (and speed_weight x speed) on the samples ``index``.

    Returns the fitted coefficients and the Jacobian (m, p) of the residuals with respect to the
    fitted names, each column per unit of that name's scale (the size of its start value).
    Raises ValueError for an empty index or a fit that leaves the model's domain.
    """
    names = tuple(names)
    if index.size == 0:
        raise ValueError("no training samples in the window")
    w_meas = measured_w(data, start.gravity)
    scales = [_scale(n, start) for n in names]
    fun = _residuals(data, pitch, index, w_meas, data.speed, speed_weight, names, start, scales)
    res = least_squares(fun, np.zeros(len(names)), method="trf", x_scale=1.0, diff_step=1e-6,
                        xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=200 * (len(names) + 1))
    best = start.with_(**{n: getattr(start, n) + s * x for n, s, x in zip(names, scales, res.x)})
    for n in ("K_D0", "K_L", "hull_mass", "displaced_volume"):
        if not getattr(best, n) > 0:
            raise ValueError(f"the fit drove {n} to {getattr(best, n):.6g} (must be > 0): the data do not "
                             f"constrain it; fit fewer coefficients (--fit)")
    if best.K_D < 0 or best.compressibility < 0:
        raise ValueError("the fit drove K_D or compressibility below 0: the data do not constrain them; "
                         "fit fewer coefficients (--fit)")
    return best, _central_jacobian(fun, res.x)


def _central_jacobian(fun, x, step=1e-5):
    cols = []
    for j in range(x.size):
        e = np.zeros_like(x)
        e[j] = step
        cols.append((fun(x + e) - fun(x - e)) / (2 * step))
    return np.stack(cols, axis=1)


def unidentifiable(jacobian: np.ndarray, names) -> list[str]:
    """The fitted names that the data cannot separate: those with a share above
    UNIDENTIFIABLE_SHARE in a right singular vector of the column-normalized Jacobian whose
    singular value is below UNIDENTIFIABLE_RATIO of the largest (or exactly zero: rank)."""
    names = list(names)
    norms = np.linalg.norm(jacobian, axis=0)
    flat = [n for n, s in zip(names, norms) if not s > 0]          # no effect on the residuals at all
    keep = norms > 0
    if keep.sum() == 0:
        return flat
    j = jacobian[:, keep] / norms[keep]
    _, sv, vt = np.linalg.svd(j, full_matrices=False)
    out = set(flat)
    kept = [n for n, k in zip(names, keep) if k]
    for s, v in zip(sv, vt):
        if s < UNIDENTIFIABLE_RATIO * sv[0]:
            out.update(n for n, comp in zip(kept, v) if comp ** 2 > UNIDENTIFIABLE_SHARE)
    return [n for n in names if n in out]


def _running_mean(x: np.ndarray, n: int) -> np.ndarray:
    if x.size < n:
        return np.zeros(0)
    c = np.cumsum(np.concatenate([[0.0], x]))
    return (c[n:] - c[:-n]) / n


def _stretches(index: np.ndarray) -> list[np.ndarray]:
    """Contiguous runs of sample indices."""
    if index.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(index) != 1) + 1
    return np.split(index, cuts)


def scores(data: FlightData, flight_w: np.ndarray, flight_speed: np.ndarray, w_meas: np.ndarray,
           profiles: list[Profile]) -> dict:
    """{n, w_rms, w_r2, w_rms_smoothed, speed_rms} over the windowed samples of ``profiles``.

    flight_w, flight_speed, w_meas: (n_record,) arrays. w_r2 = 1 - SS_res / SS_tot of w on the
    same samples; w_rms_smoothed: both w's smoothed by a centred SMOOTHING-sample running mean
    within each profile's contiguous windowed stretch (only full windows: a stretch of m samples
    gives m - 30 means); speed_rms: against data.speed where finite, None without one.
    """
    index = np.concatenate([q.index for q in profiles]) if profiles else np.zeros(0, int)
    r = flight_w[index] - w_meas[index]
    n = int(index.size)
    ss_tot = float(np.sum((w_meas[index] - w_meas[index].mean()) ** 2)) if n else 0.0
    smooth = []
    for q in profiles:
        for run in _stretches(q.index):
            smooth.append(_running_mean(flight_w[run], SMOOTHING) - _running_mean(w_meas[run], SMOOTHING))
    smooth = np.concatenate(smooth) if smooth else np.zeros(0)
    speed_rms = None
    if data.speed is not None:
        ok = np.isfinite(data.speed[index])
        if ok.any():
            speed_rms = float(np.sqrt(np.mean((flight_speed[index][ok] - data.speed[index][ok]) ** 2)))
    return {"n": n,
            "w_rms": float(np.sqrt(np.mean(r ** 2))) if n else None,
            "w_r2": float(1.0 - np.sum(r ** 2) / ss_tot) if ss_tot > 0 else None,
            "w_rms_smoothed": float(np.sqrt(np.mean(smooth ** 2))) if smooth.size else None,
            "speed_rms": speed_rms}


@dataclasses.dataclass(frozen=True, eq=False)
class Calibration:
    """The result of :func:`calibrate`: the fitted coefficients, the model at every sample, the
    scores, and the report of ``movingmass calibrate --json``."""

    coefficients: Coefficients
    names: tuple
    flight: SteadyFlight
    w_measured: np.ndarray
    train: list
    holdout: list
    report: dict
    pitch_relation: PitchRelation | None = None


def calibrate(data: FlightData, pitch: np.ndarray, profiles: list[Profile], train: list[int],
              holdout: list[int], start: Coefficients, names=DEFAULT_FIT,
              speed_weight: float = 0.0, vehicle: VehicleParams | None = None) -> Calibration:
    """Fit ``names`` on the training profiles and score train and hold-out (see module doc).

    With ``vehicle`` (the scenario's) and a battery position in the data, also the static pitch
    relation (:mod:`.pitch`) on the training profiles: report["pitch"] = {train_rms_deg,
    holdout_rms_deg} of the pitch predicted from the battery and the pump against the pitch used.
    """
    names = tuple(names)
    tr = [profiles[k] for k in train]
    ho = [profiles[k] for k in holdout]
    index = np.concatenate([q.index for q in tr])
    best, jac = fit(data, pitch, index, start, names, speed_weight)
    flight = model_flight(data, pitch, best)
    w_meas = measured_w(data, best.gravity)
    every = np.concatenate([q.index for q in profiles])
    glides = every[~flight.no_glide[every]]
    report = {
        "coefficients": best.fitted(names),
        "train": scores(data, flight.w, flight.speed, w_meas, tr),
        "holdout": scores(data, flight.w, flight.speed, w_meas, ho),
        "alpha_median_deg": float(np.degrees(np.median(np.abs(flight.alpha[glides])))) if glides.size else None,
        "pitch": None,
        "profiles": {"train": list(train), "holdout": list(holdout)},
        "unidentifiable": unidentifiable(jac, names),
    }
    relation = None
    if vehicle is not None and data.battery_position is not None:
        relation = fit_pitch_relation(vehicle, data, pitch, flight, index)
        m0 = net_buoyancy(best.hull_mass + best.moving_mass, best.displaced_volume, best.compressibility,
                          data.density, data.pressure, data.buoyancy_drive)
        k = {n: getattr(best, n) for n in LIFT_NAMES}
        rms = {}
        for side, qs in (("train", tr), ("holdout", ho)):
            idx = np.concatenate([q.index for q in qs])
            err = predict_pitch(relation, data, m0, k, idx) - pitch[idx]
            rms[f"{side}_rms_deg"] = float(np.degrees(np.sqrt(np.mean(err ** 2))))
        report["pitch"] = rms
    return Calibration(best, names, flight, w_meas, list(train), list(holdout), report, relation)


# Rows of the density profile written into a fitted scenario: 1 m bins (a CTD's usual binning),
# at most the plugin's table size (MAX_PROFILE_ROWS, 256).
PROFILE_BIN = 1.0   # [m]


def density_profile_of(data: FlightData, gravity: float, max_rows: int = 256) -> list:
    """The record's density against depth, [[depth m, density kg/m^3], ...]: the mean in-situ
    density of the samples in each PROFILE_BIN-m depth bin (depth = p / (rho g)), at the bin's
    mean depth, bins without samples left out; coarser bins if more than max_rows would result.
    ValueError if fewer than 2 bins hold samples."""
    depth = data.pressure * DBAR / (data.density * gravity)
    width = PROFILE_BIN
    while True:
        k = np.floor(depth / width).astype(int)
        bins = np.unique(k)
        if bins.size <= max_rows:
            break
        width *= 2.0
    rows = [[float(depth[k == b].mean()), float(data.density[k == b].mean())] for b in bins]
    if len(rows) < 2:
        raise ValueError("the record spans less than two depth bins: no density profile")
    return rows


def fitted_vehicle(vehicle_dict: dict, c: Coefficients) -> dict:
    """The scenario's vehicle (as a dict) with the fitted coefficients put in."""
    v = dict(vehicle_dict)
    ld = dict(v["lift_drag"])
    for n in LIFT_NAMES:
        ld[n] = float(getattr(c, n))
    v["lift_drag"] = ld
    v["hull_mass"] = float(c.hull_mass)
    v["displaced_volume"] = float(c.displaced_volume)
    if "compressibility" in v or c.compressibility != 0.0:
        v["compressibility"] = float(c.compressibility)
    return v
