"""``movingmass flight``: the flight products of a fitted scenario on real dives (issue 16 item 5).

    movingmass flight DATA --scenario FITTED [--cache-dir DIR] [--pitch-correction SCALE OFFSET]
        [--window PMIN PMAX] [--position LAT LON] -o flight.csv [--plot flight.png] [--json]

One CSV row per sample (every sample of the record; the columns of FLIGHT_COLUMNS, units in
docs/realdata.md): the steady glide of the scenario's vehicle at the sample's pitch, density,
pressure and pumped volume (movingmass.analysis.realdata.steady), and the vertical water
velocity, measured depth rate minus modelled (positive up). ``profile`` is the sample's profile
number inside the window (-1 outside it: the surface and the turns, where the steady model does
not hold and ``water_w`` is not a measurement). --plot draws depth against time coloured by the
water velocity, and w measured against modelled.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from movingmass._atomic import atomic_path, check_writable
from movingmass.analysis.realdata import calibrate as cal
from movingmass.analysis.realdata.profiles import split_profiles
from movingmass.analysis.realdata.steady import DBAR
from movingmass.cli.calibrate import add_data_options, load
from movingmass.cli.report import print_summary

# name -> unit (the CSV header holds the names; docs/realdata.md the units).
FLIGHT_COLUMNS = {"time": "s since 1970", "pressure": "dbar", "depth": "m", "profile": "-",
                  "pitch_deg": "deg", "speed": "m/s", "alpha_deg": "deg", "glide_angle_deg": "deg",
                  "w_model": "m/s", "w_measured": "m/s", "water_w": "m/s", "no_glide": "0/1"}


def register(sub) -> None:
    p = sub.add_parser("flight", help="speed, angle of attack and vertical water velocity from real dives",
                       description="The steady flight of a (fitted) scenario's vehicle at every sample of "
                                   "real glider data: speed through water, angle of attack, glide angle, "
                                   "modelled and measured w, and the vertical water velocity.")
    p._negative_number_matcher = re.compile(r"^-\.?\d")
    add_data_options(p)
    p.add_argument("-o", "--output", type=Path, metavar="flight.csv", help="the per-sample CSV (required)")
    p.add_argument("--plot", type=Path, metavar="flight.png", help="also draw the record")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def products(data, pitch, coefficients, window) -> dict:
    """name -> (n,) array of FLIGHT_COLUMNS for every sample of the record."""
    flight = cal.model_flight(data, pitch, coefficients)
    w_meas = cal.measured_w(data, coefficients.gravity)
    profile = np.full(len(data), -1)
    for q in split_profiles(data.pressure, window):
        profile[q.index] = q.number
    return {"time": data.time, "pressure": data.pressure,
            "depth": data.pressure * DBAR / (data.density * coefficients.gravity),
            "profile": profile, "pitch_deg": np.degrees(pitch), "speed": flight.speed,
            "alpha_deg": np.degrees(flight.alpha), "glide_angle_deg": np.degrees(flight.glide_angle),
            "w_model": flight.w, "w_measured": w_meas, "water_w": w_meas - flight.w,
            "no_glide": flight.no_glide.astype(int)}


def write_csv(path: Path, cols: dict) -> None:
    table = np.column_stack([np.asarray(cols[k], dtype=float) for k in FLIGHT_COLUMNS])
    fmt = ["%.6f", "%.4f", "%.4f", "%d", "%.5f", "%.6f", "%.5f", "%.5f", "%.6f", "%.6f", "%.6f", "%d"]
    with atomic_path(path) as tmp:
        np.savetxt(tmp, table, delimiter=",", header=",".join(FLIGHT_COLUMNS), comments="", fmt=fmt)


def plot(path: Path, cols: dict, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = (cols["time"] - cols["time"][0]) / 60.0
    inside = cols["profile"] >= 0
    # The depth rate from a pressure sensor of 0.01 bar steps at 1 Hz is noisy (+-0.1 m/s a
    # sample): the colours and the measured curve are its 31-sample running mean within each
    # profile (w_rms_smoothed's), the CSV keeps every sample as it is.
    smooth_w, smooth_m = np.full(t.shape, np.nan), np.full(t.shape, np.nan)
    kernel = np.ones(cal.SMOOTHING) / cal.SMOOTHING
    for k in np.unique(cols["profile"][inside]):
        idx = np.flatnonzero(cols["profile"] == k)
        if idx.size >= cal.SMOOTHING:
            half = cal.SMOOTHING // 2
            smooth_w[idx[half:-half]] = np.convolve(cols["water_w"][idx], kernel, mode="valid")
            smooth_m[idx[half:-half]] = np.convolve(cols["w_measured"][idx], kernel, mode="valid")
    shown = np.isfinite(smooth_w)
    fig, (a, b) = plt.subplots(2, 1, figsize=(11, 7), sharex=True, constrained_layout=True)
    lim = float(np.percentile(np.abs(smooth_w[shown]), 99)) if shown.any() else 0.05
    a.plot(t, -cols["depth"], color="0.8", lw=0.8, zorder=1)
    sc = a.scatter(t[shown], -cols["depth"][shown], c=smooth_w[shown], s=3, cmap="RdBu_r",
                   vmin=-lim, vmax=lim, zorder=2)
    fig.colorbar(sc, ax=a, label=f"water w [m/s] (up +; {cal.SMOOTHING}-sample mean)")
    a.set_ylabel("-depth [m]")
    a.set_title(title)
    w_model = np.where(inside, cols["w_model"], np.nan)
    b.plot(t, cols["w_measured"], color="0.85", lw=0.6, label="measured (depth rate), each sample")
    b.plot(t, smooth_m, color="0.2", lw=1.0, label=f"measured, {cal.SMOOTHING}-sample mean")
    b.plot(t, w_model, color="C3", lw=1.0, label="modelled (steady glide, in the window)")
    b.set_ylabel("w [m/s] (up +)")
    b.set_xlabel("time [min]")
    b.legend(loc="upper right")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def run(args) -> int:
    if args.output is None:
        raise ValueError("-o flight.csv is required")
    if args.output.suffix != ".csv":
        raise ValueError(f"-o must end in .csv, got {str(args.output)!r}")
    check_writable(args.output)
    if args.plot is not None:
        if args.plot.suffix.lower() not in (".png", ".pdf", ".svg"):
            raise ValueError(f"--plot must end in .png, .pdf or .svg, got {str(args.plot)!r}")
        check_writable(args.plot)
    scenario, data, pitch, window = load(args)
    c = cal.coefficients_of(scenario.vehicle)
    cols = products(data, pitch, c, window)
    write_csv(args.output, cols)
    if args.plot is not None:
        plot(args.plot, cols, f"{data.source}: {scenario.name}")
    inside = cols["profile"] >= 0
    summary = {"samples": len(data), "in_window": int(inside.sum()),
               "profiles": int(cols["profile"].max() + 1),
               "speed_median": float(np.median(cols["speed"][inside])),
               "alpha_median_deg": float(np.median(np.abs(cols["alpha_deg"][inside]))),
               "water_w_rms": float(np.sqrt(np.mean(cols["water_w"][inside] ** 2))),
               "no_glide_in_window": int(cols["no_glide"][inside].sum()),
               "wrote": [str(args.output)] + ([str(args.plot)] if args.plot is not None else [])}
    print_summary(summary, args.json)
    return 0
