"""``movingmass render-waypoint``: a glider (ROGUE, the Slocum or the Seawing) flying its glider/waypoint route
(tasks.glider.WAYPOINT_ROUTES: legs scaled to its turn) through a current with a baseline pilot,
its numbers, and a video of the track seen from above.

The dm_control task ``glider/waypoint`` (movingmass.tasks.glider) runs in MuJoCo with the baseline
of movingmass.tasks.baselines: pump-first inflections, a heading autopilot (ROGUE rolls, the
Slocum turns with its rudder, the Seawing by rotating its eccentric battery), the crab into the
current (``--no-crab``: the line-of-sight course alone); every control step is recorded. Prints, per leg, the time to its waypoint and the track error (the
signed distance from the leg's line, positive to starboard; docs/tasks.md), and writes a video
from a camera above the route (the legs, the arrival circles, the traced track). Exit status 1
if a waypoint was not reached.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from movingmass._atomic import check_writable
from movingmass._progress import bar
from movingmass.cli.report import print_summary
from movingmass.cli.sawtooth import check_flight

VEHICLES = ("rogue", "slocum", "seawing")


def register(sub) -> None:
    p = sub.add_parser("render-waypoint", help="fly the glider's waypoint route in a current; numbers and a video from above",
                       description="Fly the dm_control task glider/waypoint with a baseline pilot in MuJoCo; "
                                   "print the time to each waypoint and the track error; write a video of "
                                   "the track seen from above.")
    p.add_argument("-o", "--out", type=Path, default=Path("renders/waypoint.mp4"),
                   help="video, .mp4 or .gif (default renders/waypoint.mp4)")
    p.add_argument("--vehicle", choices=VEHICLES, default="rogue",
                   help="rogue (turns by rolling, the default), slocum (turns with its rudder) or seawing "
                        "(turns by rotating its eccentric battery)")
    p.add_argument("--no-crab", action="store_true", help="steer the line-of-sight course without the crab into the current")
    p.add_argument("--seconds", type=float, help="episode limit [s] (default: the vehicle's route's "
                                                  "episode, tasks.glider.WAYPOINT_ROUTES)")
    p.add_argument("--speedup", type=float, default=40.0, help="time-lapse factor of the video (default 40)")
    p.add_argument("--seed", type=int, default=0, help="the task's seed (its perturbed start; default 0)")
    p.add_argument("--size", default="640x480", help="frame size WxH in pixels (default 640x480)")
    p.add_argument("--fps", type=int, default=25, help="frames per second (default 25)")
    p.add_argument("--hydro", choices=("plugin", "callback"), help="hydrodynamics backend (default: plugin if built)")
    p.add_argument("--no-video", action="store_true", help="only the numbers")
    p.add_argument("--json", action="store_true", help="print the numbers as JSON")
    p.set_defaults(func=run)


def _check(args):
    from movingmass.tasks.glider import CONTROL_TIMESTEP, WAYPOINT_ROUTES
    from movingmass.viz.render import RenderSettings, parse_size
    if args.seconds is None:   # the vehicle's route's episode (its legs scaled to its turn)
        args.seconds = WAYPOINT_ROUTES[args.vehicle][1]
    check_flight(args)
    if not args.no_video and args.out.suffix.lower() not in (".mp4", ".gif"):
        raise ValueError(f"--out must end in .mp4 or .gif, got {str(args.out)!r}")
    width, height = parse_size(args.size)
    settings = RenderSettings(None, width, height, args.fps, "top")
    if not args.no_video and args.speedup / settings.fps < CONTROL_TIMESTEP - 1e-12:
        raise ValueError(f"--speedup {args.speedup:g} at {settings.fps} fps is slower than the task's control "
                         f"step (--speedup >= {CONTROL_TIMESTEP * settings.fps:g})")
    if not args.no_video:
        check_writable(args.out)
    return settings


def route_summary(task, t, states, observations) -> dict:
    """Per leg: time to its waypoint [s] (null if not reached) and the track error over the leg
    [m] (RMS, max |e|); the route's totals. What the command prints and docs/tasks.md quotes."""
    ct = np.array([o["cross_track"][0] for o in observations])
    idx = np.array([0] + [int(np.searchsorted(t, a)) for a in task.arrival_times])
    legs = []
    for k, wp in enumerate(task.waypoints):
        start = idx[k] if k < idx.size else None
        end = idx[k + 1] if k + 1 < idx.size else t.size
        reached = k < len(task.arrival_times)
        seg = ct[start:end] if start is not None else np.array([])
        legs.append({"waypoint": [float(x) for x in wp],
                     "time_s": round(task.arrival_times[k] - (task.arrival_times[k - 1] if k else 0.0), 2) if reached else None,
                     "track_rms_m": round(float(np.sqrt(np.mean(seg ** 2))), 3) if seg.size else None,
                     "track_max_m": round(float(np.abs(seg).max()), 3) if seg.size else None})
    depth = -states.position[:, 2]
    return {"legs": legs, "reached": len(task.arrival_times), "of": len(task.waypoints),
            "arrival_times_s": [round(a, 2) for a in task.arrival_times], "seconds": round(float(t[-1]), 2),
            "track_rms_m": round(float(np.sqrt(np.mean(ct ** 2))), 3), "track_max_m": round(float(np.abs(ct).max()), 3),
            "depth_m": [round(float(depth.min()), 3), round(float(depth.max()), 3)],
            "current_m_s": task.current[:2].tolist(), "arrival_radius_m": task.arrival_radius}


def run(args) -> int:
    from movingmass import tasks
    from movingmass.tasks import baselines

    settings = _check(args)
    env = tasks.load("glider/waypoint", task_kwargs={"random": args.seed, "time_limit": args.seconds,
                                                     "hydro": args.hydro, "vehicle": args.vehicle})
    task = env.task
    pilot = "pilot_no_crab" if args.no_crab else "pilot"
    with bar("flying the route", enabled=not args.json and sys.stderr.isatty(), unit="step") as progress:
        t, states, _, _, observations = baselines.record_episode(env, baselines.make_policy(pilot, env), progress)
    steering = "rudder" if task.rudder_limit else "battery roll" if task.drives(env.physics) is not None else "roll"
    summary = {"vehicle": args.vehicle, "steering": steering,
               "crab": not args.no_crab, **route_summary(task, t, states, observations)}
    if not args.no_video:
        summary["wrote"] = [str(_video(args, settings, task, t, states, observations))]
    print_summary(summary, args.json)
    return 0 if task.done else 1


def _scene(task):
    """The glider's scene with a camera above the route, the legs, the arrival circles and a
    marker on the hull (visual only: no contacts, no mass), and no fog (it would hide the water
    column from 60 m)."""
    from movingmass.mujoco.model import build_spec
    import mujoco
    spec = build_spec(task.params, "none", scene=True, model=task.model_name)
    pts = np.vstack([np.zeros(2), task.waypoints])
    # the frame: the route and a margin of two arrival radii, or a fifth of the route's size
    # where that is more (a vehicle turning wide is carried past its corners: the Slocum up to
    # 13.5 m off its 50 m legs); 6 m on ROGUE's 30 m legs either way
    margin = max(2 * task.arrival_radius, float(np.abs(pts).max()) / 5)
    lo, hi = pts.min(axis=0) - margin, pts.max(axis=0) + margin
    centre, span = (lo + hi) / 2, float(np.max(hi - lo))
    # the overlay fills the frame's top left: the camera moves north and west (+x, +y) so that
    # the route sits below and right of it
    centre = centre + np.array([0.03, 0.2]) * span
    fovy = 50.0
    height = span / 2 / np.tan(np.radians(fovy / 2)) + 5.0
    # image up = world +x (north), image right = world -y (east)
    spec.worldbody.add_camera(name="top", pos=[centre[0], centre[1], height], xyaxes=[0, -1, 0, 1, 0, 0], fovy=fovy)
    depth = -(task.depth_top + task.depth_bottom) / 2
    for a, b in zip(pts[:-1], pts[1:]):
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[a[0], a[1], depth, b[0], b[1], depth],
                                size=[0.08, 0, 0], rgba=[1, 1, 1, 0.5], contype=0, conaffinity=0, mass=0, group=1)
    for p in task.waypoints:
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=[p[0], p[1], depth],
                                size=[task.arrival_radius, 0.02, 0], rgba=[1.0, 0.6, 0.1, 0.45],
                                contype=0, conaffinity=0, mass=0, group=1)
    # the hull is 0.48 m long, a few pixels from this height: a marker on it (visual only)
    spec.body("hull").add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.006 * span, 0, 0], rgba=[0.9, 0.1, 0.1, 1],
                               contype=0, conaffinity=0, mass=0, group=1)
    model = spec.compile()
    model.vis.map.fogstart, model.vis.map.fogend = 1e3, 2e3
    model.vis.map.zfar = max(model.vis.map.zfar, 2 * height / max(model.stat.extent, 1e-9))
    return model


def _video(args, settings, task, t, states, observations):
    from movingmass.control.heading import heading
    from movingmass.viz.render import posed_frames, write_video

    n = int(np.floor(t[-1] * settings.fps / args.speedup + 1e-9)) + 1
    idx = np.minimum(np.rint(np.arange(n) * args.speedup / settings.fps / (t[1] - t[0])).astype(int), t.size - 1)
    frames_states = states.at(idx)
    psi = np.degrees(heading(frames_states.quaternion))
    arrivals = np.array(task.arrival_times)
    c = task.current

    def lines(k, _t, s):
        i = idx[k]
        reached = int(np.sum(arrivals <= t[i]))
        return [f"t = {t[i]:6.1f} s (x{args.speedup:g})   waypoint {min(reached + 1, len(task.waypoints))}/{len(task.waypoints)}",
                f"depth {-s.position[2]:4.1f} m   heading {psi[k]:+6.1f} deg",
                f"track error {observations[i]['cross_track'][0]:+5.2f} m",
                f"current ({c[0]:+.2f}, {c[1]:+.2f}) m/s   {args.vehicle}{' (no crab)' if args.no_crab else ''}"]

    model = _scene(task)
    frames = posed_frames(model, settings, frames_states, t[idx], lines, trail_points=n)
    return write_video(args.out, frames, (settings.height, settings.width), settings.fps, n,
                       show_progress=not args.json and sys.stderr.isatty())
