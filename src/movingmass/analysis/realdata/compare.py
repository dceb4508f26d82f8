"""Side by side with gliderflight (issue 16 item 7): the same data, window and split, our steady
glide fitted in (K_D0, hull_mass) and gliderflight's SteadyStateCalibrate in its equivalent
(Cd0, mg), both scored on the hold-out profiles against the same measured w and speed.

Needs the ``gliderflight`` extra (``pip install -e '.[gliderflight]'``). The figures of
docs/realdata.md come from::

    python -m movingmass.analysis.realdata.compare DATA... --speed DVL.npy [--json]

with gliderflight's comet files (its repository's folder data/), window 10-35 dbar, pitch
0.86 m_pitch - 0.004, profiles 0-17 for training and 18-35 held out (the defaults below).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from movingmass.analysis.realdata import calibrate as cal
from movingmass.analysis.realdata.profiles import Profile

__all__ = ["gliderflight_fit", "compare", "COMET"]

# gliderflight's example for comet (its examples/steady_state_example.py and create_data_file.py)
COMET = {"rho0": 1004.0, "ah": 3.8, "Cd1": 10.5, "Cd0": 0.15, "mg": 70.0, "Vg": 70.0 / 1004.0,
         "epsilon": 5e-10, "window": (10.0, 35.0), "pitch_correction": (0.86, -0.004)}


def gliderflight_fit(data, pitch, train_mask: np.ndarray, start: dict = COMET):
    """gliderflight's SteadyStateCalibrate of (Cd0, mg) on the samples ``train_mask`` (n,) bool;
    returns (the model solved on every sample: dict U, w, alpha (its signs: alpha < 0 in a
    dive), the fitted {"Cd0", "mg"}, seconds)."""
    import gliderflight

    t0 = time.perf_counter()
    gm = gliderflight.SteadyStateCalibrate(rho0=start["rho0"])
    gm.define(ah=start["ah"], Cd1=start["Cd1"], epsilon=start["epsilon"])
    gm.set_input_data(time=np.array(data.time), pressure=np.array(data.pressure) / 10.0,   # bar
                      pitch=np.array(pitch), buoyancy_change=np.array(data.buoyancy_drive),
                      density=np.array(data.density))
    gm.OR(~train_mask)   # gliderflight's mask: True = left out of the cost
    gm.define(Cd0=start["Cd0"], mg=start["mg"], Vg=start["Vg"])
    fitted = gm.calibrate("Cd0", "mg")
    result = gm.solve(gm.input_data)
    return ({"U": np.asarray(result.U), "w": np.asarray(result.w), "alpha": np.asarray(result.alpha)},
            {k: float(v) for k, v in fitted.items()}, time.perf_counter() - t0)


def compare(data, pitch, profiles: list[Profile], train: list[int], holdout: list[int],
            start: cal.Coefficients, comet: dict = COMET) -> dict:
    """Both fits on the same training profiles; both scored (calibrate.scores) on the same
    samples against the same measured w (ours: -dp/dt / (rho g)) and speed."""
    t0 = time.perf_counter()
    ours = cal.calibrate(data, pitch, profiles, train, holdout, start, ("K_D0", "hull_mass"))
    ours_s = time.perf_counter() - t0
    mask = np.zeros(len(data), bool)
    for k in train:
        mask[profiles[k].index] = True
    gf, gf_fit, gf_s = gliderflight_fit(data, pitch, mask, comet)
    w_meas = ours.w_measured
    tr = [profiles[k] for k in train]
    ho = [profiles[k] for k in holdout]
    every = np.concatenate([q.index for q in profiles])
    gf_ok = every[gf["U"][every] > 0]
    rho0 = comet["rho0"]
    return {
        "ours": {"coefficients": ours.report["coefficients"],
                 "C_d0": ours.coefficients.K_D0 / (0.5 * rho0 * 0.1), "m_g": ours.coefficients.hull_mass
                 + ours.coefficients.moving_mass,
                 "train": ours.report["train"], "holdout": ours.report["holdout"],
                 "alpha_median_deg": ours.report["alpha_median_deg"], "seconds": ours_s},
        "gliderflight": {"coefficients": gf_fit, "C_d0": gf_fit["Cd0"], "m_g": gf_fit["mg"],
                         "train": cal.scores(data, gf["w"], gf["U"], w_meas, tr),
                         "holdout": cal.scores(data, gf["w"], gf["U"], w_meas, ho),
                         "alpha_median_deg": float(np.degrees(np.median(np.abs(gf["alpha"][gf_ok])))),
                         "seconds": gf_s},
        "profiles": {"train": list(train), "holdout": list(holdout)},
    }


def main(argv=None) -> int:
    from movingmass.analysis.realdata.profiles import holdout_split, split_profiles
    from movingmass.analysis.realdata.readers import read_data, read_speed, speed_on
    from movingmass.scenario import load_scenario
    from movingmass._paths import data_dir

    p = argparse.ArgumentParser(prog="python -m movingmass.analysis.realdata.compare",
                                description="our steady-glide fit and gliderflight's, side by side")
    p.add_argument("data", nargs="+")
    p.add_argument("--speed", required=True)
    p.add_argument("--scenario", default=str(data_dir("scenarios") / "slocum_g2.json"))
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    data = read_data(args.data)
    t, u = read_speed(args.speed)
    data = data.with_(speed=speed_on(data.time, t, u))
    pitch = data.corrected_pitch(*COMET["pitch_correction"])
    profiles = split_profiles(data.pressure, COMET["window"])
    train, holdout = holdout_split(profiles)
    start = cal.coefficients_of(load_scenario(args.scenario).vehicle).with_(compressibility=COMET["epsilon"])
    out = compare(data, pitch, profiles, train, holdout, start)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"{'':24s} {'ours':>12s} {'gliderflight':>12s}")
    rows = [("C_d0", lambda r: r["C_d0"]), ("m_g [kg]", lambda r: r["m_g"]),
            ("train w RMS [m/s]", lambda r: r["train"]["w_rms"]),
            ("holdout w RMS [m/s]", lambda r: r["holdout"]["w_rms"]),
            ("holdout w R2", lambda r: r["holdout"]["w_r2"]),
            ("holdout w RMS 31-smooth", lambda r: r["holdout"]["w_rms_smoothed"]),
            ("train speed RMS [m/s]", lambda r: r["train"]["speed_rms"]),
            ("holdout speed RMS [m/s]", lambda r: r["holdout"]["speed_rms"]),
            ("median |alpha| [deg]", lambda r: r["alpha_median_deg"]),
            ("fit time [s]", lambda r: r["seconds"])]
    for name, get in rows:
        print(f"{name:24s} {get(out['ours']):12.6g} {get(out['gliderflight']):12.6g}")
    print(f"profiles: train {out['profiles']['train'][0]}-{out['profiles']['train'][-1]}, "
          f"holdout {out['profiles']['holdout'][0]}-{out['profiles']['holdout'][-1]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
