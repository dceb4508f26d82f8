"""A dynamic replay of a real record in MuJoCo (issue 16 item 6b, between two surfacings).

The fitted scenario's vehicle (``movingmass calibrate -o``, with the record's density profile
where the scenario schema has one) is driven by the record itself, from one sample on, as one
continuous run through dives, climbs and turns: the battery position (m_battpos through the
static pitch relation's zero b0, r_p1 = 0.0254 (m_battpos - b0)) as the hold servo's set-point
(``controller.setpoint_schedule``), the pumped volume as the engine's volume
(``controller.engine_volume_schedule``). Nothing is fitted to the motion: the depth and pitch
that come out are predictions, compared with the record sample by sample.

The model has no sea surface (it is submerged at any z), so a replay runs between surfacings.

    python -m movingmass.analysis.realdata.replay DATA... --scenario FITTED.json --b0 B0 \
        --from-min T0 --to-min T1 [--plot replay.png] [--json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from movingmass.analysis.glide import glide_quaternion
from movingmass.analysis.realdata import calibrate as cal
from movingmass.analysis.realdata.pitch import INCH
from movingmass.analysis.realdata.profiles import split_profiles
from movingmass.analysis.realdata.steady import DBAR

__all__ = ["replay_scenario", "compare_replay", "SERVO_K", "DT", "EVERY"]

# The battery servo: stiff enough that gravity's pull along the slide at 26 deg of pitch
# (mbar g sin 26 = 39 N) moves it by 0.2 mm (0.03 deg of pitch), critically damped with 9 kg.
SERVO_K = 2e5        # [N/m]
DT = 0.005           # [s] RK4 step: the servo's 149 rad/s times DT = 0.75, inside RK4's region
EVERY = 5            # schedule rows every 5 record samples (~5 s): the pump and the battery
                     # change over tens of seconds


def replay_scenario(fitted: dict, data, pitch, b0: float, first: int, last: int) -> dict:
    """The scenario JSON of the replay of samples first..last (inclusive) of ``data``.

    fitted: the fitted scenario as a dict (its vehicle, environment); pitch (n,) [rad] the
    corrected pitch; b0 [in] the battery zero. Time 0 is data.time[first]; the run starts at
    that sample's depth and pitch, on the steady glide there, the battery and the pump at their
    recorded values.
    """
    from movingmass.scenario import parse_scenario

    sc = parse_scenario(fitted)
    v = sc.vehicle
    c = cal.coefficients_of(v)
    mbar, g = v.moving_mass, v.gravity
    r3 = float(sc.initial.mass_position[2])
    t = data.time[first:last + 1] - data.time[first]
    rows = np.arange(0, t.size, EVERY)
    lo, hi = v.buoyancy_engine.volume_range
    dv = np.clip(data.buoyancy_drive[first:last + 1] * 1e-6, lo, hi)
    rp1 = INCH * (data.battery_position[first:last + 1] - b0)
    f0 = cal.model_flight(data, pitch, c, np.array([first]))
    depth0 = float(data.pressure[first] * DBAR / (data.density[first] * g))
    duration = float(np.floor(t[-1]))
    d = sc.to_dict()
    d["name"] = f"{sc.name}_replay"[:200]
    d["controller"] = {"type": "hold", "K": [SERVO_K] * 3, "D": [2 * np.sqrt(SERVO_K * mbar)] * 3,
                       "setpoint": [float(rp1[0]), 0.0, r3], "feedforward": [0.0, 0.0, -mbar * g],
                       "pump_rate": [],
                       "setpoint_schedule": [[float(t[k]), float(rp1[k]), 0.0, r3] for k in rows],
                       "engine_volume_schedule": [[float(t[k]), float(dv[k])] for k in rows]}
    alpha, speed = float(f0.alpha[0]), float(f0.speed[0])
    d["initial"] = {"position": [0.0, 0.0, -depth0],
                    "quaternion": glide_quaternion(float(pitch[first])).tolist(),
                    "velocity": [speed * np.cos(alpha), 0.0, speed * np.sin(alpha)],
                    "angular_velocity": [0.0, 0.0, 0.0], "mass_position": [float(rp1[0]), 0.0, r3],
                    "mass_velocity": [0.0, 0.0, 0.0], "engine_volume": float(dv[0])}
    d["t_final"], d["dt"], d["output_interval"] = duration, DT, 1.0
    parse_scenario(d)
    return d


def _pitch_of(quaternion: np.ndarray) -> np.ndarray:
    """Pitch [rad] (nose up +) of body-to-world quaternions (n, 4): e1's elevation."""
    from movingmass._linalg import quat_to_mat
    e1 = quat_to_mat(np.asarray(quaternion))[:, :, 0]
    return np.arcsin(np.clip(e1[:, 2], -1.0, 1.0))


def compare_replay(run, data, pitch, first: int, last: int) -> dict:
    """RMS of depth [m] and pitch [deg] against the record, whole run and per profile (legs
    between turning points, the turns included), at the run's output times."""
    t = data.time[first:last + 1] - data.time[first]
    depth_rec = data.pressure[first:last + 1] * DBAR / (data.density[first:last + 1] * 9.81)
    d_rec = np.interp(run.t, t, depth_rec)
    p_rec = np.interp(run.t, t, pitch[first:last + 1])
    d_mod = -np.asarray(run.states.position)[:, 2]
    p_mod = _pitch_of(run.states.quaternion)
    legs = split_profiles(np.interp(run.t, t, data.pressure[first:last + 1]), (None, None), min_samples=2)
    out = {"duration_s": float(run.t[-1]),
           "depth_rms_m": float(np.sqrt(np.mean((d_mod - d_rec) ** 2))),
           "pitch_rms_deg": float(np.degrees(np.sqrt(np.mean((p_mod - p_rec) ** 2)))),
           "per_profile": []}
    for q in legs:
        i = q.index
        out["per_profile"].append({"kind": q.kind, "t0_s": float(run.t[i[0]]), "t1_s": float(run.t[i[-1]]),
                                   "depth_rms_m": float(np.sqrt(np.mean((d_mod[i] - d_rec[i]) ** 2))),
                                   "pitch_rms_deg": float(np.degrees(np.sqrt(np.mean((p_mod[i] - p_rec[i]) ** 2))))})
    out["_series"] = {"t": run.t, "depth_model": d_mod, "depth_record": d_rec, "pitch_model": p_mod,
                      "pitch_record": p_rec}
    return out


def plot(path, result, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = result["_series"]
    t = s["t"] / 60.0
    fig, (a, b) = plt.subplots(2, 1, figsize=(11, 6), sharex=True, constrained_layout=True)
    a.plot(t, -s["depth_record"], color="0.3", lw=1.2, label="record")
    a.plot(t, -s["depth_model"], color="C3", lw=1.0, label="MuJoCo replay")
    a.set_ylabel("-depth [m]")
    a.set_title(f"{title}: depth RMS {result['depth_rms_m']:.2f} m, pitch RMS {result['pitch_rms_deg']:.2f} deg")
    a.legend(loc="lower right")
    b.plot(t, np.degrees(s["pitch_record"]), color="0.3", lw=1.2, label="record (corrected)")
    b.plot(t, np.degrees(s["pitch_model"]), color="C3", lw=1.0, label="MuJoCo replay")
    b.set_ylabel("pitch [deg]")
    b.set_xlabel("time from the start [min]")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    from movingmass.analysis.realdata.readers import read_data
    from movingmass.driver import simulate
    from movingmass._json import read_json_file

    p = argparse.ArgumentParser(prog="python -m movingmass.analysis.realdata.replay")
    p.add_argument("data", nargs="+")
    p.add_argument("--scenario", required=True)
    p.add_argument("--b0", type=float, required=True, help="battery zero [in] (calibrate's pitch_relation)")
    p.add_argument("--from-min", type=float, required=True)
    p.add_argument("--to-min", type=float, required=True)
    p.add_argument("--pitch-correction", type=float, nargs=2, default=(0.86, -0.004))
    p.add_argument("--plot")
    p.add_argument("--write-scenario")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    data = read_data(args.data)
    pitch = data.corrected_pitch(*args.pitch_correction)
    minutes = (data.time - data.time[0]) / 60.0
    first = int(np.searchsorted(minutes, args.from_min))
    last = int(np.searchsorted(minutes, args.to_min)) - 1
    d = replay_scenario(read_json_file(args.scenario, "scenario file"), data, pitch, args.b0, first, last)
    if args.write_scenario:
        with open(args.write_scenario, "w") as fp:
            json.dump(d, fp, indent=1)
    from movingmass.scenario import parse_scenario
    run = simulate(parse_scenario(d), model="mujoco", hydro="plugin")
    res = compare_replay(run, data, pitch, first, last)
    if args.plot:
        plot(args.plot, res, f"{data.source}, {args.from_min:g}-{args.to_min:g} min")
    res.pop("_series")
    print(json.dumps(res, indent=2) if args.json else res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
