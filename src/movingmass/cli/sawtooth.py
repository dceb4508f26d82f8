"""``movingmass render-sawtooth``: ROGUE's sawtooth mission flown by the LQR baseline, as a video
and a plot.

The glider task ``sawtooth`` (movingmass.tasks.glider) runs in MuJoCo with its baseline (the
LQR regulators of movingmass.control.glide, the phase the task commands); every control step
is recorded. The video (tracking camera, the path traced, an overlay with time, phase, depth,
pitch, net buoyancy and the mass's position) plays the mission ``--speedup`` times faster than
real time; the plot shows depth, pitch, speed and engine volume against time. Prints the
mission's numbers; exit status 1 if the glider left the depth band (the switching depths
widened by the task's BAND_MARGIN) or the episode terminated.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from movingmass._atomic import check_writable
from movingmass._progress import bar
from movingmass.cli.report import print_summary


# An hour of mission: 72000 control steps held in memory (~32 cycles); the flight alone takes ~15 min.
MAX_SECONDS = 3600.0


def register(sub) -> None:
    p = sub.add_parser("render-sawtooth", help="fly the glider's sawtooth mission (LQR) to a video and a plot",
                       description="Fly the dm_control task glider/sawtooth with its LQR baseline in "
                                   "MuJoCo; write a time-lapse video and a plot of depth, pitch, speed "
                                   "and engine volume.")
    p.add_argument("-o", "--out", type=Path, default=Path("renders/glider_sawtooth.mp4"),
                   help="video, .mp4 or .gif (default renders/glider_sawtooth.mp4)")
    p.add_argument("--plot", type=Path, default=Path("renders/glider_sawtooth.png"),
                   help="plot, .png (default renders/glider_sawtooth.png)")
    p.add_argument("--seconds", type=float, default=400.0, help="mission length [s] (default 400: 3.5 cycles)")
    p.add_argument("--speedup", type=float, default=10.0, help="time-lapse factor of the video (default 10)")
    p.add_argument("--seed", type=int, default=0, help="the task's seed (its perturbed start; default 0)")
    p.add_argument("--size", default="640x360", help="frame size WxH in pixels (default 640x360)")
    p.add_argument("--fps", type=int, default=25, help="frames per second (default 25)")
    p.add_argument("--camera", default="follow", help="camera of the scene (default: follow, tracking the hull)")
    p.add_argument("--hydro", choices=("plugin", "callback"), help="hydrodynamics backend (default: plugin if built)")
    p.add_argument("--no-video", action="store_true", help="only the plot and the numbers")
    p.add_argument("--json", action="store_true", help="print the numbers as JSON")
    p.set_defaults(func=run)


def check_flight(args) -> None:
    """The options every glider-task flight command shares (--seconds, --speedup, --seed):
    ValueError naming the option."""
    for name, value in (("--seconds", args.seconds), ("--speedup", args.speedup)):
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be a positive number, got {value!r}")
    if args.seconds > MAX_SECONDS:
        raise ValueError(f"--seconds must be at most {MAX_SECONDS:g} (a mission is recorded in memory at "
                         f"every control step), got {args.seconds:g}")
    from movingmass.tasks.glider import CONTROL_TIMESTEP
    steps = args.seconds / CONTROL_TIMESTEP   # dm_control would round the mission up to whole steps
    if steps < 1 - 1e-9 or abs(steps - round(steps)) > 1e-9 * steps:
        raise ValueError(f"--seconds must be a whole number of the task's control steps ({CONTROL_TIMESTEP} s), "
                         f"got {args.seconds:g}")
    if not 0 <= args.seed < 2 ** 32:   # the task's RandomState takes [0, 2**32)
        raise ValueError(f"--seed must be an integer in [0, 2**32), got {args.seed}")


def _check(args):
    from movingmass.viz.render import RenderSettings, parse_size
    from movingmass.tasks.glider import CONTROL_TIMESTEP
    check_flight(args)
    if args.plot.suffix.lower() != ".png":
        raise ValueError(f"--plot must end in .png, got {str(args.plot)!r}")
    if not args.no_video and args.out.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"--out must end in .mp4 or .gif, got {str(args.out)!r}")
    width, height = parse_size(args.size)
    settings = RenderSettings(None, width, height, args.fps, args.camera)
    if not args.no_video and args.speedup / settings.fps < CONTROL_TIMESTEP - 1e-12:
        raise ValueError(f"--speedup {args.speedup:g} at {settings.fps} fps is slower than the task's control "
                         f"step ({CONTROL_TIMESTEP} s a frame at least: --speedup >= {CONTROL_TIMESTEP * settings.fps:g})")
    for path in [args.plot] + ([] if args.no_video else [args.out]):   # before the mission, not after it
        check_writable(path)
    return settings


def mission_summary(task, t, states, rewards, terminated: bool) -> dict:
    """The mission's numbers (what the command prints and docs/glider.md quotes)."""
    from movingmass.tasks.glider import BAND_MARGIN
    depth = -states.position[:, 2]
    lo, hi = task.depth_top - BAND_MARGIN, task.depth_bottom + BAND_MARGIN
    dives = sum(1 for k in range(1, len(task.switch_times) + 1) if k % 2 == 0)   # climb -> dive: a cycle
    return {"seconds": round(float(t[-1]), 6), "switches": len(task.switch_times), "cycles": dives,
            "switch_times_s": [round(x, 2) for x in task.switch_times],
            "depth_min_m": float(depth.min()), "depth_max_m": float(depth.max()),
            "band_m": [lo, hi], "in_band": bool(lo <= depth.min() and depth.max() <= hi),
            "terminated": bool(terminated), "mean_reward": float(np.mean(rewards)),
            "engine_volume_range_m3": [float(np.min(states.engine_volume)), float(np.max(states.engine_volume))]}


def run(args) -> int:
    from movingmass import tasks
    from movingmass.tasks import baselines
    from movingmass.viz.plots import plot_sawtooth

    settings = _check(args)
    env = tasks.load("sawtooth", task_kwargs={"random": args.seed, "time_limit": args.seconds, "hydro": args.hydro})
    task = env.task
    if not args.no_video:   # the video's scene has the task's cameras: check before the flight
        from movingmass.viz.render import check_camera
        check_camera(env.physics.model.ptr, args.camera, "--camera")
    with bar("flying the sawtooth", enabled=not args.json and sys.stderr.isatty(), unit="step") as progress:
        t, states, actions, rewards, observations = baselines.record_episode(
            env, baselines.make_policy("lqr", env), progress)
    # dm_control ends a full episode at the time limit; earlier, the task terminated it
    summary = mission_summary(task, t, states, rewards, terminated=bool(t[-1] < args.seconds - env.control_timestep()))
    phase = np.array([o["command"][0] for o in observations])
    commanded = np.where(phase < 0, task.dive.pitch, task.climb.pitch)
    plot_sawtooth(t, states, args.plot, depth_band=(task.depth_top, task.depth_bottom),
                  stroke=tuple(task.params.buoyancy_engine.volume_range), commanded=commanded,
                  title=f"ROGUE sawtooth, LQR baseline: {summary['cycles']} cycles between "
                        f"{task.depth_top:g} and {task.depth_bottom:g} m (seed {args.seed})")
    written = [str(args.plot)]
    if not args.no_video:
        written.append(str(_video(args, settings, env, task, t, states, phase)))
    summary["wrote"] = written
    print_summary(summary, args.json)
    return 0 if summary["in_band"] and not summary["terminated"] else 1


def _video(args, settings, env, task, t, states, phase):
    from movingmass.mujoco.model import build_model
    from movingmass.state import gravity_direction, pitch_from_gravity
    from movingmass.viz.render import posed_frames, write_video

    # frame k shows the mission at k * speedup / fps seconds (the nearest recorded control step)
    n = int(np.floor(t[-1] * settings.fps / args.speedup + 1e-9)) + 1
    idx = np.minimum(np.rint(np.arange(n) * args.speedup / settings.fps / (t[1] - t[0])).astype(int), t.size - 1)
    frames_states = states.at(idx)
    params = task.params
    pitch = np.degrees(pitch_from_gravity(gravity_direction(frames_states.quaternion)))
    m0 = params.net_buoyancy - params.fluid_density * np.asarray(frames_states.engine_volume)

    def lines(k, _t, s):
        r = s.mass_position
        return [f"t = {t[idx[k]]:6.1f} s (x{args.speedup:g})   {'dive' if phase[idx[k]] < 0 else 'climb'}",
                f"depth {-s.position[2]:5.2f} m   pitch {pitch[k]:+5.1f} deg",
                f"net buoyancy {m0[k]:+.3f} kg",
                f"mass r = ({100 * r[0]:+.1f}, {100 * r[1]:+.1f}, {100 * r[2]:+.1f}) cm"]

    model = build_model(params, "none", scene=True, model="glider")
    frames = posed_frames(model, settings, frames_states, t[idx], lines, trail_points=n)
    return write_video(args.out, frames, (settings.height, settings.width), settings.fps, n,
                       show_progress=not args.json and sys.stderr.isatty())
