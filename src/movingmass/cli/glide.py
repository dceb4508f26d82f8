"""``movingmass glide``: the steady glide of a scenario's vehicle, or its steady spiral.

Three directions (movingmass.analysis.glide, the root solve of the full reference vector field):

* ``--glide-angle DEG --speed V [--mass-z R3]``: the glide of that angle and speed; prints
  alpha_deg, pitch_deg, net_buoyancy_kg, engine_volume [m^3], mass_position [3] [m] and
  velocity [3] [m/s] (body axes, relative to the water);
* ``--pitch DEG --net-buoyancy KG [--mass-z R3]``: the glide at that pitch and net buoyancy;
  prints speed [m/s], glide_angle_deg, alpha_deg, velocity [3] (and the rest);
* ``--mass-position X Y Z --engine-volume DV``: the steady motion with the mass held there (body
  axes [m]) and the engine at DV [m^3]: a glide in the vertical plane at Y = 0, a steady spiral
  otherwise; prints the fields of SteadySpiral.to_dict (speed, alpha_deg, beta_deg, pitch_deg,
  roll_deg, turn_rate [rad/s] (positive: to starboard), turn_radius [m] (null: no turn), ...);
* ``--battery-slide X --battery-roll DEG --engine-volume DV`` (or ``--net-buoyancy KG`` for DV:
  the engine volume that makes the vehicle KG heavy): the same for a vehicle whose
  moving mass is an eccentric battery (models/seawing): X its slide along e1 [m] (Zhang's r_rx),
  DEG its rotation about e1 [deg] (right-handed: positive swings it from below the axis to port),
  read with the battery's geometry from the scenario's model folder; adds battery_slide,
  battery_roll_deg and battery_controls (slide force [N], hinge torque [N m]).

``--depth D`` [m] (default 0, the surface; world z = -D) is the depth of the glide: in a water
column (``environment.density_profile``, ``vehicle.compressibility``) the net buoyancy and the
engine volume are those there, rho(d) and V0 (1 - eps p(d)), as the equations of motion have them
(docs/glider.md, "At a depth"); every output carries ``depth``. Without a column it changes
nothing.

``--stability`` adds the glide's linearization (movingmass.analysis.glide_stability) with the
mass held about the glide by the scenario controller's gains, u = u_glide - K (r - r_p) - D r-dot:
eigenvalues ([re, im] pairs [1/s], least stable first), stable, phugoid_period_s (null when the
phugoid is overdamped), phugoid_damping_ratio, phugoid_eigenvalues, least_stable_mode,
eigenvalue_tolerance, stability_gains and stability_surfaces (the control surfaces of the
scenario's model folder that its vehicle lacks, models/slocum's rudder, included held straight:
their servos' own modes are not among the eigenvalues) (glides only: not with --mass-position); depth_state and
depth_mode_eigenvalues: in a water column whose buoyancy changes with depth the depth is a state
of the linearization, with one mode more (docs/stability.md, "Glides in a water column"; else
false and null).

Angles follow docs/glider.md: a dive has a negative glide angle and pitch. R3 (r_p3, the mass's
offset along e3) defaults to the scenario's initial mass_position[2]. Bad input, or no steady
glide (too shallow: the message names the shallowest angle), is a one-line error, exit status 2.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from movingmass.analysis.glide import (
    battery_controls,
    battery_spiral,
    buoyancy_at,
    check_depth,
    glide_from_pitch,
    shallowest_glide_angles,
    steady_glide,
    steady_spiral,
)
from movingmass.cli.report import print_summary
from movingmass.scenario import load_scenario


def register(sub) -> None:
    p = sub.add_parser("glide", help="steady glide or spiral of a scenario's vehicle",
                       description="Steady glide in the vertical plane (docs/glider.md) of the "
                                   "scenario's vehicle, by a root solve of the full equations: from the "
                                   "glide angle and speed, or from the pitch and net buoyancy; or the "
                                   "steady spiral (section 6) from the mass position and engine volume.")
    # Numbers are read as text and checked here, so that bad input is one line (argparse's own
    # errors print the usage too). argparse (< 3.13) takes "-1.35e-3" for an option, not a
    # negative number, unlike "-0.00135": an engine volume is naturally written so. Its 3.13 rule.
    # "-inf" and "-nan" too, so that they reach the check that names the option.
    p._negative_number_matcher = re.compile(r"^-(\.?\d|inf|nan)", re.IGNORECASE)
    p.add_argument("--scenario", type=Path, help="scenario JSON file whose vehicle has lift_drag (required)")
    p.add_argument("--glide-angle", metavar="DEG", help="glide-path angle xi [deg] (a dive: negative)")
    p.add_argument("--speed", metavar="V", help="speed through the water [m/s]")
    p.add_argument("--pitch", metavar="DEG", help="pitch theta [deg] (nose down: negative)")
    p.add_argument("--net-buoyancy", metavar="KG", help="net buoyancy m0 [kg] (heavy, a dive: positive)")
    p.add_argument("--mass-z", metavar="R3", help="r_p3, the moving mass along e3 [m] (default: the "
                                                  "scenario's initial mass_position[2])")
    p.add_argument("--mass-position", metavar="R", nargs="*",
                   help="X Y Z: the moving mass, held in the hull [m] (body axes; Y != 0: a spiral)")
    p.add_argument("--battery-slide", metavar="X", help="the eccentric battery's slide along e1 [m] "
                                                         "(Zhang's r_rx; with --battery-roll: a spiral)")
    p.add_argument("--battery-roll", metavar="DEG", help="the eccentric battery's rotation about e1 [deg] "
                                                         "(positive: the mass swings towards port)")
    p.add_argument("--engine-volume", metavar="DV", help="the buoyancy engine's volume change [m^3]")
    p.add_argument("--depth", metavar="D", help="depth of the glide [m] (default 0, the surface): where the "
                                                "density profile and the hull's compressibility are "
                                                "evaluated for the net buoyancy and the engine volume")
    p.add_argument("--stability", action="store_true",
                   help="add the glide's eigenvalues, stable, phugoid period and damping ratio (the mass "
                        "held about the glide by the scenario controller's K and D; in a water column the "
                        "depth is a state: depth_mode_eigenvalues)")
    p.add_argument("--json", action="store_true", help="print a machine-readable result")
    p.set_defaults(func=run)


def _number(option: str, text) -> float | None:
    if text is None:
        return None
    try:
        x = float(text)
    except ValueError:
        raise ValueError(f"{option} must be a number, got {text!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{option} must be finite, got {text!r}")
    return x


def _mass_position(text) -> list[float] | None:
    if text is None:
        return None
    if len(text) != 3:
        raise ValueError(f"--mass-position takes three numbers X Y Z [m], got {len(text)}")
    return [_number("--mass-position", x) for x in text]


def run(args) -> int:
    nums = {k: _number(f"--{k.replace('_', '-')}", getattr(args, k))
            for k in ("glide_angle", "speed", "pitch", "net_buoyancy", "mass_z", "engine_volume",
                      "battery_slide", "battery_roll", "depth")}
    mass_position = _mass_position(args.mass_position)
    battery = nums["battery_slide"] is not None or nums["battery_roll"] is not None
    if battery and mass_position is not None:
        raise ValueError("--mass-position and --battery-slide/--battery-roll exclude each other (a point "
                         "mass or an eccentric battery)")
    if battery and (nums["battery_slide"] is None or nums["battery_roll"] is None):
        raise ValueError("--battery-slide and --battery-roll go together")
    # With the battery, the net buoyancy may stand for the engine volume (Zhang's control).
    battery_m0 = battery and nums["net_buoyancy"] is not None and nums["pitch"] is None
    forward = nums["glide_angle"] is not None or nums["speed"] is not None
    inverse = nums["pitch"] is not None or (nums["net_buoyancy"] is not None and not battery_m0)
    spiral = mass_position is not None or battery or nums["engine_volume"] is not None
    if forward + inverse + spiral != 1:
        raise ValueError("give either --glide-angle and --speed, or --pitch and --net-buoyancy, or "
                         "--mass-position (or --battery-slide and --battery-roll) and --engine-volume")
    if forward and (nums["glide_angle"] is None or nums["speed"] is None):
        raise ValueError("--glide-angle and --speed go together")
    if inverse and (nums["pitch"] is None or nums["net_buoyancy"] is None):
        raise ValueError("--pitch and --net-buoyancy go together")
    if battery and battery_m0 == (nums["engine_volume"] is not None):
        raise ValueError("--battery-slide and --battery-roll take one of --engine-volume and --net-buoyancy")
    if spiral and not battery and nums["engine_volume"] is None:
        raise ValueError("--mass-position and --engine-volume go together")
    if spiral and not battery and mass_position is None:
        raise ValueError("--mass-position and --engine-volume go together")
    if spiral and args.stability:
        raise ValueError("--stability goes with --glide-angle or --pitch (a glide's modes; a spiral's: "
                         "movingmass.analysis.glide.spiral_eigenvalues)")
    if spiral and nums["mass_z"] is not None:
        raise ValueError("--mass-z goes with --glide-angle or --pitch (--mass-position gives r_p3)")
    if args.scenario is None:
        raise ValueError("--scenario is required (a scenario whose vehicle has lift_drag)")
    depth = check_depth(nums["depth"] if nums["depth"] is not None else 0.0, "--depth")
    scenario = load_scenario(args.scenario)
    params = scenario.vehicle
    if battery:
        dv = nums["engine_volume"]
        if dv is None:
            # At the level attitude: the engine's depth moves by its lever times the pitch, a change
            # of rho (d rho/d d) x that lever; net_buoyancy_kg reports the solved spiral's own m0.
            base, rho_e = buoyancy_at(params, depth)
            dv = (base - nums["net_buoyancy"]) / rho_e
            engine = params.buoyancy_engine
            lo, hi = engine.volume_range if engine is not None else (0.0, 0.0)
            if not lo <= dv <= hi:
                raise ValueError(f"--net-buoyancy {nums['net_buoyancy']!r} kg needs the engine at {dv:.6g} m^3, "
                                 f"outside its stroke [{lo:.6g}, {hi:.6g}] m^3")
        out = _battery_spiral(scenario, nums["battery_slide"], nums["battery_roll"], dv, depth)
        out["scenario"] = str(args.scenario)
        print_summary(out, args.json)
        return 0
    if spiral:
        out = steady_spiral(params, mass_position, nums["engine_volume"], depth).to_dict()
        out["scenario"] = str(args.scenario)
        print_summary(out, args.json)
        return 0
    r3 = nums["mass_z"] if nums["mass_z"] is not None else float(scenario.initial.mass_position[2])
    if forward:
        g = steady_glide(params, math.radians(nums["glide_angle"]), nums["speed"], r3, depth=depth)
        keys = ("alpha_deg", "pitch_deg", "net_buoyancy_kg", "engine_volume", "mass_position", "velocity",
                "glide_angle_deg", "speed", "control", "depth")
    else:
        g = glide_from_pitch(params, math.radians(nums["pitch"]), nums["net_buoyancy"], r3, depth=depth)
        keys = ("speed", "glide_angle_deg", "alpha_deg", "velocity", "pitch_deg", "net_buoyancy_kg",
                "engine_volume", "mass_position", "control", "depth")
    d = g.to_dict()
    dive, climb = shallowest_glide_angles(params)
    out = {k: d[k] for k in keys}
    out["shallowest_glide_angles_deg"] = [float(np.degrees(dive)), float(np.degrees(climb))]
    out["scenario"] = str(args.scenario)
    if args.stability:
        out.update(_stability(params, g, scenario))
    print_summary(out, args.json)
    return 0


def _battery_spiral(scenario, slide: float, roll_deg: float, engine_volume: float, depth: float = 0.0) -> dict:
    """The spiral of the scenario's vehicle with its eccentric battery (read from the scenario's
    model folder) at ``slide`` [m] and ``roll_deg`` [deg]."""
    from movingmass.mujoco.battery import model_battery

    try:
        battery = model_battery(scenario.model)
    except ValueError as e:
        raise ValueError(f"--battery-slide needs a vehicle with an eccentric battery: {e}") from None
    lo, hi = np.degrees(battery.roll_range)
    if not lo <= roll_deg <= hi:
        raise ValueError(f"--battery-roll {roll_deg!r} deg is outside the battery's travel "
                         f"[{lo:.6g}, {hi:.6g}] deg")
    slide, roll = battery.check(slide, math.radians(roll_deg), ("--battery-slide", "--battery-roll"))
    s = battery_spiral(scenario.vehicle, battery, slide, roll, engine_volume, depth)
    out = s.to_dict()
    out.update(battery_slide=slide, battery_roll_deg=roll_deg,
               battery_controls=battery_controls(s, battery, roll).tolist())
    return out


def _stability(params, glide, scenario) -> dict:
    """The --stability keys: the glide's modes under the controller's gains about the glide, with
    the control surfaces of the scenario's model folder held straight (stability_surfaces)."""
    from movingmass.analysis.glide_stability import glide_stability
    from movingmass.mujoco.mechanism import with_model_surfaces

    controller = scenario.controller
    zero = (0.0, 0.0, 0.0)
    K = zero if controller.type == "none" else controller.K
    D = controller.D if controller.type in ("damped_potential_shaping", "hold") else zero
    # A surface of the model folder's MJCF that the scenario's vehicle does not list (a user's
    # Slocum scenario without the rudder slocum_g2.json lists): no force in the glide (so the
    # glide above is the same), but the fin's damping of sideslip and yaw is in its lateral modes.
    params, names = with_model_surfaces(params, scenario.model)
    return {**glide_stability(params, glide, K, D).to_dict(), "stability_surfaces": list(names)}
