"""A Slocum's turn rate against its fin angle, from its own record (issue 17: the rudder's gain).

The flight computer logs the compass heading ``m_heading`` [rad], the measured fin angle
``m_fin`` [rad] (the commanded one, ``c_fin``), the roll ``m_roll`` [rad] and the pitch
``m_pitch`` [rad] on its own clock (comet: every 4.33 s). At each such sample inside a profile's
pressure window (profiles.split_profiles of the CTD's pressure: the steady glides), the turn rate
r = d psi / dt is the secant of the unwrapped heading over the sample's two neighbours (never
across a gap of more than GAP_FACTOR median spacings), m_fin its mean over the same interval
(turn_rates), and per phase (dives, climbs) two regressions
by least squares with an intercept (a fin trim, a current's or a compass's bias):

* r = b m_fin + c: the turn rate per fin angle b [rad/s per rad] at the speeds flown;
* r = k U m_fin + c': the curvature per fin angle k [1/m per rad] = b / U, with U the speed
  through the water of the steady-glide model (steady.py) fitted to the record's depth rate
  (calibrate.fit of K_D0 and hull_mass on every profile, gliderflight's pitch correction): a
  rudder's steady turn rate grows with the speed (every hydrodynamic force and moment ~ U^2, the
  yaw damping ~ U r), so k is the number to hold against a model flown at another speed;

and the roll: its median, and the slope of m_roll against m_fin. The samples of one profile are
correlated (the heading autopilot, the compass's noise, the yaw lag), so the uncertainty is a
bootstrap over the profiles of the phase (whole profiles drawn with replacement, BOOTSTRAP draws,
seeded): its standard deviation, next to the ordinary least-squares one. The sign is the
record's: r > 0 turns clockwise seen from above (to starboard) and m_fin > 0 is what does it on
comet. The figures of docs/realdata.md ("Turning on the rudder") come from::

    python -m movingmass.analysis.realdata.turning comet-2016-174-05-00?.[de]bd [--json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np

__all__ = ["TURN_SENSORS", "TurnRecord", "read_turns", "turn_rates", "turn_gain", "turning", "main"]

# The flight computer's sensors read (all in rad), on m_heading's time base.
TURN_SENSORS = ("m_heading", "m_fin", "c_fin", "m_roll", "m_pitch")
# A heading difference across a gap longer than this many median spacings is no turn rate.
GAP_FACTOR = 3.0
# Profiles drawn in the bootstrap of the uncertainty, and its seed.
BOOTSTRAP = 2000
SEED = 0


@dataclasses.dataclass(frozen=True)
class TurnRecord:
    """The flight computer's samples: time (n,) [s since 1970], heading, fin, fin_command, roll,
    pitch (n,) [rad]."""

    time: np.ndarray
    heading: np.ndarray
    fin: np.ndarray
    fin_command: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray


def read_turns(paths, cache_dir=None) -> TurnRecord:
    """The TURN_SENSORS of Slocum files (dbdreader, the .cac files in ``cache_dir``, default the
    first file's folder), synchronised on m_heading; samples where any is missing are dropped.
    Raises ValueError (one line) for a missing sensor or cache file, FileNotFoundError for a
    missing file."""
    from movingmass.analysis.realdata import readers

    files = readers._check_files(paths)
    if not files:
        raise ValueError("no data files given")
    cache = Path(cache_dir) if cache_dir is not None else files[0].parent
    dbdreader = readers._dbdreader()
    for p in files:
        crc = readers._cache_ids(dbdreader, p)
        if crc == "?" or not (cache / f"{crc}.cac").is_file():
            raise ValueError(f"{p.name}: its sensor-list cache file {crc}.cac is missing from {cache}")
    dbd = dbdreader.MultiDBD(filenames=[str(p) for p in files], cacheDir=str(cache))
    try:
        available = set(dbd.parameterNames["eng"])
        missing = [s for s in TURN_SENSORS if s not in available]
        if missing:
            raise ValueError(f"{files[0].name}: sensor(s) {', '.join(missing)} missing from the files")
        arrays = np.asarray(dbd.get_sync(*TURN_SENSORS), dtype=float)
    finally:
        dbd.close()
    ok = np.all(np.isfinite(arrays), axis=0)
    return TurnRecord(*arrays[:, ok])


def turn_rates(time, heading, fin=None, gap_factor: float = GAP_FACTOR):
    """d psi / dt (n,) [rad/s] of a compass heading [rad] (n,) at ``time`` [s] (n,): the secant of
    the unwrapped heading over [t_(i-1), t_(i+1)] within each stretch without a gap of more than
    ``gap_factor`` median spacings (over the one interval at a stretch's ends; NaN for a lone
    sample). With ``fin`` (n,): also the mean of the linearly interpolated fin over the same
    interval, (fin_(i-1) dt_1 + fin_i (dt_1 + dt_2) + fin_(i+1) dt_2) / (2 (dt_1 + dt_2)): the turn
    over an interval is set by the fin's mean over it, and against the sample fin_i alone a fin
    that moves between samples reads a gain too low (by (1 + rho) / 2, rho its lag-one
    correlation, with white heading noise)."""
    t = np.asarray(time, float)
    psi = np.unwrap(np.asarray(heading, float))
    x = np.zeros_like(t) if fin is None else np.asarray(fin, float)
    dt = np.diff(t)
    cuts = np.flatnonzero(dt > gap_factor * np.median(dt)) + 1
    rate, mean = np.full(t.size, np.nan), np.full(t.size, np.nan)
    for idx in np.split(np.arange(t.size), cuts):
        if idx.size < 2:
            continue
        lo = np.r_[idx[0], idx[:-1]]    # the interval [t_lo, t_hi] of each sample
        hi = np.r_[idx[1:], idx[-1]]
        rate[idx] = (psi[hi] - psi[lo]) / (t[hi] - t[lo])
        d1, d2 = t[idx] - t[lo], t[hi] - t[idx]
        mean[idx] = (x[lo] * d1 + x[idx] * (d1 + d2) + x[hi] * d2) / (2 * (d1 + d2))
    return rate if fin is None else (rate, mean)


def _ols(x, y):
    """(slope, intercept, slope's standard error) of y = slope x + intercept."""
    a = np.column_stack([x, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(a, y, rcond=None)
    e = y - a @ coef
    cov = (e @ e) / max(y.size - 2, 1) * np.linalg.inv(a.T @ a)
    return float(coef[0]), float(coef[1]), float(np.sqrt(cov[0, 0]))


def turn_gain(x, y, groups, draws: int = BOOTSTRAP, seed: int = SEED) -> dict:
    """The regression y = slope x + intercept on samples (n,) labelled by ``groups`` (n,) (the
    profile of each), with its uncertainty: {"slope", "intercept", "slope_se" (least squares),
    "slope_sd" (the bootstrap over the groups: ``draws`` resamplings of whole groups), "n",
    "groups"}. Raises ValueError with fewer than two groups."""
    x, y, groups = np.asarray(x, float), np.asarray(y, float), np.asarray(groups)
    labels = np.unique(groups)
    if labels.size < 2:
        raise ValueError(f"the regression needs at least two profiles, got {labels.size}")
    slope, intercept, se = _ols(x, y)
    members = [np.flatnonzero(groups == g) for g in labels]
    rng = np.random.default_rng(seed)
    boot = np.empty(draws)
    for k in range(draws):
        idx = np.concatenate([members[j] for j in rng.integers(0, labels.size, labels.size)])
        boot[k] = _ols(x[idx], y[idx])[0] if np.ptp(x[idx]) > 0 else np.nan
    return {"slope": slope, "intercept": intercept, "slope_se": se, "slope_sd": float(np.nanstd(boot)),
            "n": int(y.size), "groups": int(labels.size)}


def turning(turns: TurnRecord, data, profiles, speed: np.ndarray, draws: int = BOOTSTRAP, glide_angle=None) -> dict:
    """Per phase ("dive", "climb"): the gains b (turn_gain of r on m_fin) and k (of r on U m_fin),
    the roll's median [rad] and its slope against m_fin (turn_gain), the medians of U [m/s], of
    the pitch [rad] and of |m_fin| [rad], and the samples' count. ``data``: the CTD's FlightData
    (its time and pressure split into ``profiles``, profiles.Profile); ``speed`` (len(data),)
    [m/s]: the steady model's U on data's samples, interpolated onto the flight computer's;
    ``glide_angle`` (len(data),) [rad], optional: its glide angle, whose median is reported."""
    r, fin_mean = turn_rates(turns.time, turns.heading, turns.fin)
    u = np.interp(turns.time, data.time, speed)
    out = {}
    for phase in ("dive", "climb"):
        sel, grp = [], []
        for p in profiles:
            if p.kind != phase:
                continue
            t0, t1 = data.time[p.index[0]], data.time[p.index[-1]]
            idx = np.flatnonzero((turns.time >= t0) & (turns.time <= t1) & np.isfinite(r))
            sel.append(idx)
            grp.append(np.full(idx.size, p.number))
        if not sel:
            continue
        idx, grp = np.concatenate(sel), np.concatenate(grp)
        fin = fin_mean[idx]
        out[phase] = {"b": turn_gain(fin, r[idx], grp, draws), "k": turn_gain(u[idx] * fin, r[idx], grp, draws),
                      "roll_slope": turn_gain(fin, turns.roll[idx], grp, draws),
                      "roll_median": float(np.median(turns.roll[idx])), "speed_median": float(np.median(u[idx])),
                      "pitch_median": float(np.median(turns.pitch[idx])),
                      "fin_abs_median": float(np.median(np.abs(fin))), "fin_range": [float(fin.min()), float(fin.max())],
                      "rate_abs_max": float(np.max(np.abs(r[idx])))}
        if glide_angle is not None:
            out[phase]["glide_angle_median"] = float(np.median(np.interp(turns.time[idx], data.time, glide_angle)))
    return out


def measure(paths, cache_dir=None, scenario=None, draws: int = BOOTSTRAP) -> dict:
    """The record's turning (turning) with the steady model fitted to its depth rate: the CTD's
    samples (readers.read_data), gliderflight's comet pitch correction and window
    (compare.COMET), K_D0 and hull_mass fitted on every profile from ``scenario``'s vehicle
    (default models/slocum's, renders/scenarios/slocum_g2.json)."""
    from movingmass._paths import data_dir
    from movingmass.analysis.realdata import calibrate as cal
    from movingmass.analysis.realdata.compare import COMET
    from movingmass.analysis.realdata.profiles import split_profiles
    from movingmass.analysis.realdata.readers import read_data
    from movingmass.scenario import load_scenario

    data = read_data(paths, cache_dir)
    pitch = data.corrected_pitch(*COMET["pitch_correction"])
    profiles = split_profiles(data.pressure, COMET["window"])
    scenario = scenario or data_dir("scenarios") / "slocum_g2.json"
    start = cal.coefficients_of(load_scenario(scenario).vehicle).with_(compressibility=COMET["epsilon"])
    index = np.concatenate([p.index for p in profiles])
    fitted, _ = cal.fit(data, pitch, index, start, ("K_D0", "hull_mass"))
    flight = cal.model_flight(data, pitch, fitted)
    out = turning(read_turns(paths, cache_dir), data, profiles, flight.speed, draws, flight.glide_angle)
    out["fit"] = {"K_D0": fitted.K_D0, "hull_mass": fitted.hull_mass}
    out["profiles"] = len(profiles)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m movingmass.analysis.realdata.turning",
                                description="a Slocum's turn rate against its fin angle, dives and climbs")
    p.add_argument("data", nargs="+", help="the .dbd and .ebd files (flight and science) of the same segments")
    p.add_argument("--cache-dir", help="the folder of their .cac files (default: the data's)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    try:
        out = measure(args.data, args.cache_dir)
    except (ValueError, FileNotFoundError, IsADirectoryError) as exc:
        print(f"error: {exc}")
        return 2
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{'phase':6s} {'b [rad/s/rad]':>22s} {'k [1/m/rad]':>22s} {'U [m/s]':>8s} {'pitch':>7s} {'glide':>7s} "
          f"{'roll':>7s} {'d roll/d fin':>18s} {'n':>5s} {'prof':>4s}")
    for phase in ("dive", "climb"):
        if phase not in out:
            continue
        o = out[phase]
        print(f"{phase:6s} {o['b']['slope']:10.4f} +- {o['b']['slope_sd']:.4f} ({o['b']['slope_se']:.4f}) "
              f"{o['k']['slope']:10.4f} +- {o['k']['slope_sd']:.4f} ({o['k']['slope_se']:.4f}) "
              f"{o['speed_median']:8.4f} {np.degrees(o['pitch_median']):7.2f} {np.degrees(o['glide_angle_median']):7.2f} {np.degrees(o['roll_median']):7.2f} "
              f"{o['roll_slope']['slope']:8.4f} +- {o['roll_slope']['slope_sd']:.4f} {o['b']['n']:5d} {o['b']['groups']:4d}")
    print(f"steady model: K_D0 {out['fit']['K_D0']:.4f} kg/m, hull_mass {out['fit']['hull_mass']:.4f} kg; "
          f"{out['profiles']} profiles in the window")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
