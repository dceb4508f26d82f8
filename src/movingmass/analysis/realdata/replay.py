"""A dynamic replay of a real record in MuJoCo (issue 16 item 6b), through its surfacings.

The fitted scenario's vehicle (``movingmass calibrate -o``, with the record's density profile
as ``environment.density_profile``) is driven by the record itself, from one sample on, as one
continuous run through dives, climbs, turns and surfacings: the battery position as the hold
servo's set-point (``controller.setpoint_schedule``) on the model's own slide, r_p1 = 0.0254
(m_battpos - 0.75) within its travel +-2.159 cm (models/slocum), the static pitch relation's zero
b0 carried as the hull's CG along e1, r_g1 = mbar 0.0254 (0.75 - b0) / m_b
(:func:`.pitch.hull_cg_x`: the same static pitch as r_p1 = 0.0254 (m_battpos - b0) with r_g1 = 0,
whose set-points would leave the slide), the pumped volume as the engine's volume
(``controller.engine_volume_schedule``). The sea surface is the density profile's: air above,
the hull's submerged fraction across its height (:mod:`.sea_surface`). Nothing is fitted to the
motion: the depth and pitch that come out are predictions, compared with the record sample by
sample over the whole run and per profile (the turns included, no pressure window).

By default the run is the hold-out half: from the turning point that starts the first hold-out
profile's leg to the one that ends the last's (profiles numbered as ``movingmass calibrate``
numbers them in ``--window``).

    python -m movingmass.analysis.realdata.replay DATA... --scenario FITTED.json --b0 B0 \
        [--window PMIN PMAX] [--holdout-profiles LIST | --from-min T0 --to-min T1] [--no-surface] \
        [--plot REPLAY.png] [--video REPLAY.mp4] [--speedup K] [--save-run RUN.npz | --from-run RUN.npz] \
        [--write-scenario REPLAY.json] [--json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from movingmass.analysis.glide import glide_quaternion
from movingmass.analysis.realdata import calibrate as cal
from movingmass.analysis.realdata.pitch import BATTERY_ZERO, INCH, hull_cg_x
from movingmass.analysis.realdata.profiles import holdout_split, split_profiles
from movingmass.analysis.realdata.steady import DBAR
from movingmass.analysis.realdata.sea_surface import with_sea_surface

__all__ = ["replay_scenario", "compare_replay", "holdout_span", "save_run", "load_run", "write_video",
           "SERVO_K", "DT", "EVERY", "CONTROL_MODE"]

# The battery servo: stiff enough that gravity's pull along the slide at 26 deg of pitch
# (mbar g sin 26 = 39 N) moves it by 0.2 mm (0.03 deg of pitch), critically damped with 9 kg.
SERVO_K = 2e5        # [N/m]
DT = 0.005           # [s] RK4 step: the servo's 149 rad/s times DT = 0.75, inside RK4's region
EVERY = 5            # schedule rows every 5 record samples (~5 s): the pump and the battery
                     # change over tens of seconds
OUTPUT_INTERVAL = 1.0  # [s] the run's samples (the record's ~1 Hz)
SURFACE_DEPTH = 1.0    # [m] a recorded depth above this is a surface stay (comet reads 0.3-0.5 m
                       # there; its dives and climbs turn at 0.3-0.7 dbar, crossing it in ~5 s)
# The servo's force set once per step (zero-order hold) instead of at every RK4 stage: 3.5x less
# CPU (the Python controller dominates), and over the first 400 s of the hold-out replay the
# depth moves by 4.4e-5 m and the pitch by 0.005 deg at most (the command: docs/realdata.md).
CONTROL_MODE = "hold"


def holdout_span(data, window, holdout=None) -> tuple[int, int]:
    """(first, last) sample indices (inclusive) of the hold-out half of ``data``: from the
    turning point that starts the leg of the first hold-out profile to the turning point that
    ends the leg of the last one, everything between included (the other legs, the turns and the
    surfacings). window (PMIN, PMAX) [dbar] and holdout (None: the second half, or profile
    numbers) number the profiles as ``movingmass calibrate`` does. Raises ValueError as
    :func:`split_profiles` and :func:`holdout_split` do."""
    profiles = split_profiles(data.pressure, window)
    _, held = holdout_split(profiles, holdout)
    legs = split_profiles(data.pressure, (None, None), min_samples=2)
    a, b = profiles[held[0]].index[0], profiles[held[-1]].index[-1]
    first = max(int(q.index[0]) for q in legs if q.index[0] <= a)
    last = min(int(q.index[-1]) for q in legs if q.index[-1] >= b)
    return first, last


def replay_scenario(fitted: dict, data, pitch, b0: float, first: int, last: int,
                    surface: bool = True) -> dict:
    """The scenario JSON of the replay of samples first..last (inclusive) of ``data``.

    fitted: the fitted scenario as a dict (its vehicle, environment); pitch (n,) [rad] the
    corrected pitch; b0 [in] the battery zero of the pitch relation (the hull's CG along e1 is set
    from it, :func:`.pitch.hull_cg_x`; the battery moves on the model's own zero); surface: put the sea surface into the density
    profile (:func:`.sea_surface.with_sea_surface` with the hull's vertical semi-axis). Time 0 is
    data.time[first]; the run starts at that sample's depth and pitch, on the steady glide
    there (at rest where that has none, as at the surface), the battery and the pump at their
    recorded values.
    """
    from movingmass.scenario import parse_scenario

    if data.battery_position is None:
        raise ValueError("the record has no battery position (m_battpos, or a battery_position "
                         "column): the replay's mass set-point")
    sc = parse_scenario(fitted)
    v = sc.vehicle
    if v.buoyancy_engine is None:
        raise ValueError("scenario.vehicle.buoyancy_engine is null: the replay drives the engine's volume")
    c = cal.coefficients_of(v)
    mbar, g = v.moving_mass, v.gravity
    r3 = float(sc.initial.mass_position[2])
    t = data.time[first:last + 1] - data.time[first]
    rows = np.arange(0, t.size, EVERY)
    lo, hi = v.buoyancy_engine.volume_range
    dv = np.clip(data.buoyancy_drive[first:last + 1] * 1e-6, lo, hi)
    rp1 = INCH * (data.battery_position[first:last + 1] - BATTERY_ZERO)
    f0 = cal.model_flight(data, pitch, c, np.array([first]))
    depth0 = float(data.pressure[first] * DBAR / (data.density[first] * g))
    duration = float(np.floor(t[-1]))
    d = sc.to_dict()
    d["name"] = f"{sc.name}_replay"[:200]
    d["vehicle"]["hull_cg"][0] = hull_cg_x(b0, mbar, v.hull_mass)
    d["controller"] = {"type": "hold", "K": [SERVO_K] * 3, "D": [2 * np.sqrt(SERVO_K * mbar)] * 3,
                       "setpoint": [float(rp1[0]), 0.0, r3], "feedforward": [0.0, 0.0, -mbar * g],
                       "pump_rate": [],
                       "setpoint_schedule": [[float(t[k]), float(rp1[k]), 0.0, r3] for k in rows],
                       "engine_volume_schedule": [[float(t[k]), float(dv[k])] for k in rows]}
    alpha, speed = float(f0.alpha[0]), float(f0.speed[0])
    if not (np.isfinite(alpha) and np.isfinite(speed) and speed > 0):
        alpha = speed = 0.0   # no steady glide at this pitch and weight: start at rest
    d["initial"] = {"position": [0.0, 0.0, -depth0],
                    "quaternion": glide_quaternion(float(pitch[first])).tolist(),
                    "velocity": [speed * np.cos(alpha), 0.0, speed * np.sin(alpha)],
                    "angular_velocity": [0.0, 0.0, 0.0], "mass_position": [float(rp1[0]), 0.0, r3],
                    "mass_velocity": [0.0, 0.0, 0.0], "engine_volume": float(dv[0])}
    if surface:
        env = dict(d.get("environment") or {})
        water = env.get("density_profile")
        env["density_profile"] = with_sea_surface(v.fluid_density if water is None else water,
                                                  float(v.semi_axes[2]))
        d["environment"] = env
    d["t_final"], d["dt"], d["output_interval"] = duration, DT, OUTPUT_INTERVAL
    parse_scenario(d)
    return d


def _pitch_of(quaternion: np.ndarray) -> np.ndarray:
    """Pitch [rad] (nose up +) of body-to-world quaternions (n, 4): e1's elevation."""
    from movingmass.state import gravity_direction, pitch_from_gravity
    return pitch_from_gravity(gravity_direction(quaternion))


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def compare_replay(run, data, pitch, first: int, last: int, profiles=()) -> dict:
    """RMS of depth [m] and pitch [deg] against the record, whole run and per leg (the dives and
    climbs between turning points, the turns and the surface stays included), at the run's
    output times. profiles: the windowed profiles (``split_profiles``) whose numbers label the
    legs that hold them (``profile``: null for a leg that holds none)."""
    t = data.time[first:last + 1] - data.time[first]
    depth_rec = data.pressure[first:last + 1] * DBAR / (data.density[first:last + 1] * 9.81)
    d_rec = np.interp(run.t, t, depth_rec)
    p_rec = np.interp(run.t, t, pitch[first:last + 1])
    d_mod = -np.asarray(run.states.position)[:, 2]
    p_mod = _pitch_of(run.states.quaternion)
    legs = split_profiles(data.pressure[first:last + 1], (None, None), min_samples=2)
    out = {"duration_s": float(run.t[-1]), "samples": int(run.t.size),
           "depth_rms_m": _rms(d_mod - d_rec),
           "pitch_rms_deg": float(np.degrees(_rms(p_mod - p_rec))),
           "per_profile": []}
    # where the error comes from: the surface stays (the record within SURFACE_DEPTH of it)
    # against the rest; both are inside the whole run's figures above
    for name, part in (("at_surface", d_rec < SURFACE_DEPTH), ("submerged", d_rec >= SURFACE_DEPTH)):
        out[name] = {"samples": int(part.sum()),
                     "depth_rms_m": _rms(d_mod[part] - d_rec[part]) if part.any() else None,
                     "pitch_rms_deg": float(np.degrees(_rms(p_mod[part] - p_rec[part]))) if part.any() else None}
    for q in legs:
        t0, t1 = t[q.index[0]], t[q.index[-1]]
        i = np.flatnonzero((run.t >= t0) & (run.t <= t1))
        if i.size == 0:
            continue
        held = [p.number for p in profiles if first + q.index[0] <= p.index[0] <= first + q.index[-1]]
        out["per_profile"].append({"profile": held[0] if held else None, "kind": q.kind,
                                   "t0_s": float(t0), "t1_s": float(t1),
                                   "depth_rms_m": _rms(d_mod[i] - d_rec[i]),
                                   "pitch_rms_deg": float(np.degrees(_rms(p_mod[i] - p_rec[i])))})
    out["_series"] = {"t": run.t, "depth_model": d_mod, "depth_record": d_rec, "pitch_model": p_mod,
                      "pitch_record": p_rec}
    return out


def plot(path, result, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = result["_series"]
    t = s["t"] / 60.0
    fig, (a, b) = plt.subplots(2, 1, figsize=(12, 6), sharex=True, constrained_layout=True)
    a.axhline(0.0, color="C0", lw=0.8, ls=":", label="sea surface")
    a.plot(t, -s["depth_record"], color="0.3", lw=1.2, label="record")
    a.plot(t, -s["depth_model"], color="C3", lw=1.0, label="MuJoCo replay")
    a.set_ylabel("-depth [m]")
    a.set_title(f"{title}: depth RMS {result['depth_rms_m']:.2f} m, pitch RMS {result['pitch_rms_deg']:.2f} deg")
    a.legend(loc="lower right")
    b.plot(t, np.degrees(s["pitch_record"]), color="0.3", lw=1.2, label="record (corrected)")
    b.plot(t, np.degrees(s["pitch_model"]), color="C3", lw=1.0, label="MuJoCo replay")
    b.set_ylabel("pitch [deg]")
    b.set_xlabel("time from the start [min]")
    from movingmass._atomic import atomic_path
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


VIDEO_SPEEDUP = 120.0   # two hours of flight in a minute of video


def save_run(path, run) -> None:
    """The run's times and States (.npz: t and one array per State field), written atomically."""
    from movingmass._atomic import atomic_path
    from movingmass.state import State
    with atomic_path(path) as tmp:
        np.savez(tmp, t=run.t, **{f: np.asarray(getattr(run.states, f)) for f in State._fields})


def load_run(path):
    """A run saved by :func:`save_run`: an object with ``t`` (T,) and ``states`` (State)."""
    from types import SimpleNamespace

    from movingmass.state import State
    with np.load(path) as z:
        return SimpleNamespace(t=z["t"], states=State(*(z[f] for f in State._fields)))


def write_video(path, scenario, result, speedup: float = VIDEO_SPEEDUP, size=(640, 360), fps: int = 25):
    """The replay as a video: the vehicle's scene posed in the run's States every speedup / fps
    simulated seconds (the nearest output sample), the tracking camera, the path traced, and an
    overlay with the time and the modelled depth and pitch against the record's."""
    from movingmass.mujoco.model import build_model
    from movingmass.viz import render

    s = result["_series"]
    states, t = result["_states"], s["t"]
    settings = render.RenderSettings(None, size[0], size[1], fps, "follow", speedup)
    every = settings.speed_up / settings.fps
    n = int(np.floor(t[-1] / every + 1e-9)) + 1
    idx = np.minimum(np.rint(np.arange(n) * every / (t[1] - t[0])).astype(int), t.size - 1)
    picked = type(states)(*(np.asarray(f)[idx] for f in states))
    model = build_model(scenario.vehicle, "none", scene=True, model=scenario.model)

    def lines(k, _t, _s):
        i = idx[k]
        return [f"t = {t[i] / 60:6.1f} min (x{speedup:g})   comet, record vs MuJoCo",
                f"depth {s['depth_record'][i]:5.1f} m | {s['depth_model'][i]:5.1f} m",
                f"pitch {np.degrees(s['pitch_record'][i]):+5.1f} | {np.degrees(s['pitch_model'][i]):+5.1f} deg"]

    frames = render.posed_frames(model, settings, picked, t[idx], lines)
    return render.write_video(path, frames, (settings.height, settings.width), settings.fps, n)


class _Parser(argparse.ArgumentParser):
    """argparse whose refusals are one line (no usage block), exit status 2."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {' '.join(message.split())}\n")


def _check_outputs(args) -> None:
    """Refuse bad output options before the physics (ValueError / OSError naming the option)."""
    from movingmass._atomic import check_writable
    from movingmass.viz.render import RenderSettings
    for option, path, suffixes in (("--plot", args.plot, (".png", ".pdf", ".svg")),
                                   ("--video", args.video, (".mp4", ".gif")),
                                   ("--save-run", args.save_run, (".npz",)),
                                   ("--write-scenario", args.write_scenario, (".json",))):
        if path is None:
            continue
        if not str(path).lower().endswith(suffixes):
            raise ValueError(f"{option} must end in {' or '.join(suffixes)}, got {path!r}")
        check_writable(path)
    if args.video:
        RenderSettings(None, 640, 360, 25, "follow", args.speedup)   # refuses a bad --speedup


def main(argv=None) -> int:
    """The command line (module docstring); bad input: one line on stderr, exit status 2."""
    import sys
    try:
        return _main(argv)
    except (ValueError, OSError) as exc:
        print(f"python -m movingmass.analysis.realdata.replay: error: {' '.join(str(exc).split())}",
              file=sys.stderr)
        return 2


def _main(argv=None) -> int:
    from movingmass.analysis.realdata.readers import read_data
    from movingmass.driver import simulate
    from movingmass._json import read_json_file
    from movingmass._progress import bar as progress_bar

    p = _Parser(prog="python -m movingmass.analysis.realdata.replay")
    p.add_argument("data", nargs="+")
    p.add_argument("--scenario", required=True)
    p.add_argument("--b0", type=float, required=True, help="battery zero [in] (calibrate's pitch_relation)")
    p.add_argument("--window", type=float, nargs=2, default=(10.0, 35.0), metavar=("PMIN", "PMAX"),
                   help="pressure window [dbar] that numbers the profiles (default 10 35)")
    p.add_argument("--holdout-profiles", help="comma-separated profile numbers (default: the second half)")
    p.add_argument("--from-min", type=float, help="start [min into the record] instead of the hold-out half")
    p.add_argument("--to-min", type=float, help="end [min into the record] instead of the hold-out half")
    p.add_argument("--no-surface", action="store_true", help="no sea surface in the density profile")
    p.add_argument("--pitch-correction", type=float, nargs=2, default=(0.86, -0.004))
    p.add_argument("--plot", help="PNG: depth and pitch, modelled against measured")
    p.add_argument("--video", help="MP4: the replay in the scene, --speedup times real time")
    p.add_argument("--speedup", type=float, default=VIDEO_SPEEDUP,
                   help=f"the video's time-lapse factor (default {VIDEO_SPEEDUP:g})")
    p.add_argument("--save-run", help="NPZ: the run's times and States, for --from-run")
    p.add_argument("--from-run", help="NPZ of --save-run: skip the physics, score and draw that run")
    p.add_argument("--write-scenario")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    if (args.from_min is None) != (args.to_min is None):
        p.error("--from-min and --to-min go together")
    if args.from_run and args.save_run:
        p.error("--save-run and --from-run exclude each other")
    _check_outputs(args)
    data = read_data(args.data)
    pitch = data.corrected_pitch(*args.pitch_correction)
    profiles = split_profiles(data.pressure, tuple(args.window))
    if args.from_min is None:
        try:
            held = None if args.holdout_profiles is None else [int(k) for k in args.holdout_profiles.split(",")]
        except ValueError:
            raise ValueError(f"--holdout-profiles must be comma-separated profile numbers, got "
                             f"{args.holdout_profiles!r}") from None
        first, last = holdout_span(data, tuple(args.window), held)
    else:
        minutes = (data.time - data.time[0]) / 60.0
        first = int(np.searchsorted(minutes, args.from_min))
        last = int(np.searchsorted(minutes, args.to_min)) - 1
        if not 0 <= first < last:
            raise ValueError(f"--from-min {args.from_min:g} --to-min {args.to_min:g}: no stretch of the "
                             f"record ({minutes[-1]:.1f} min long) with two samples or more")
    d = replay_scenario(read_json_file(args.scenario, "scenario file"), data, pitch, args.b0, first, last,
                        surface=not args.no_surface)
    if args.write_scenario:
        from movingmass._atomic import atomic_path
        with atomic_path(args.write_scenario) as tmp, open(tmp, "w") as fp:
            json.dump(d, fp, indent=1)
    from movingmass.scenario import parse_scenario
    sc = parse_scenario(d)
    if args.from_run:
        run = load_run(args.from_run)
        if run.t.size < 2 or abs(run.t[-1] - sc.t_final) > 1e-9 or run.t[0] != 0.0:
            raise ValueError(f"--from-run {args.from_run!r} spans {run.t[0]:g}-{run.t[-1]:g} s, this replay "
                             f"0-{sc.t_final:g} s: a run of another stretch or scenario")
    else:
        with progress_bar("replay", None, unit="step") as bar:
            run = simulate(sc, model="mujoco", hydro="plugin", progress=bar, control_mode=CONTROL_MODE)
        if args.save_run:
            save_run(args.save_run, run)
    res = compare_replay(run, data, pitch, first, last, profiles)
    res["_states"] = run.states
    t0 = (data.time[first] - data.time[0]) / 60.0
    res["from_min"], res["to_min"] = float(t0), float(t0 + res["duration_s"] / 60.0)
    if args.plot:
        plot(args.plot, res, f"{data.source}, {res['from_min']:.1f}-{res['to_min']:.1f} min")
    if args.video:
        write_video(args.video, sc, res, args.speedup)
    res.pop("_series")
    res.pop("_states")
    print(json.dumps(res, indent=2) if args.json else res)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
