"""Waypoint guidance through a current: the heading to steer for a leg, and the pilot that flies it.

A glider in a current c (uniform, horizontal, world frame) moves over the ground at U h(psi) + c,
U its horizontal speed through the water and h(psi) the unit vector of its heading. To make good
a course chi (the direction of the ground track wanted) it must point into the current by the
crab angle: the cross-course part of U h + c must vanish, U sin(psi - chi) = -c_perp, so

    psi = chi - asin(c_perp / U),        c_perp = c . n(chi)

with n(chi) the unit vector 90 deg to starboard of chi (:func:`crab_heading`; when |c_perp| >= U
no heading holds the course, and the glider points straight across it). The course itself comes
from line-of-sight guidance onto the leg (Fossen, "Handbook of Marine Craft Hydrodynamics and
Motion Control", 2011, Sec. 10.3.2): chi = chi_leg - atan(e / Delta), e the cross-track error
(positive to starboard of the leg) and Delta the look-ahead distance, so that the glider steers
back onto the line and, on it, flies along it (:func:`course_to_leg`).

:class:`WaypointPilot` flies a sawtooth on a leg: :class:`movingmass.control.inflection.
PumpFirstInflection` decides the dives and climbs, :class:`movingmass.control.heading.
RollAutopilot` turns to the heading :func:`crab_heading` asks for (or, for a Slocum, a
:class:`RudderAutopilot` with a battery pitch servo; for a Seawing, a
:class:`BatteryRollAutopilot` with its eccentric battery's servo).

Angles are compass angles (clockwise seen from above from world +x; docs/glider.md, "Heading
autopilots"): in MuJoCo's z-up world (x, y) a compass angle a points along (cos a, -sin a).

**Waypoints for a vehicle that turns wide** (:func:`pursuit_course`, the pilot's
``turn_margin``). The line of sight onto the leg flies a corner as a turn at the heading loop's
largest rate r_max, on a radius R = U / r_max. ROGUE's R is 8.7 m; the Slocum's rudder gives
0.0174 rad/s, R = 15.5 m. Switching to the next leg a turn radius ahead of the waypoint would
round the corner: the arc tangent to both legs of a 90 deg corner passes R (sqrt(2) - 1) =
6.4 m from it, outside a 3 m arrival circle (for a 135 deg corner, R (1 / sin(22.5 deg) - 1) =
25 m). So the pilot steers for the waypoint itself (its bearing,
crabbed into the current) and accounts for its turning circles: a point inside the turning
circle on the side it lies (centre R to that side of the heading) cannot be reached by turning
toward it (pure pursuit would orbit it for ever). Ahead, the pilot holds its heading until the
point has left that circle; abeam or astern, it turns hard the other way, committed to that
direction, until the point is ahead and reachable (Dubins' shortest paths to a point, Bui,
Boissonnat, Soueres and Laumond, ICRA 1994: a point inside a turning circle needs the distance
opened first). A heading law with time constant tau turns less hard than r_max near the
bearing, hence the margin on R. docs/tasks.md ("Roll against rudder") gives what this buys the
Slocum, and what it cannot.
"""

from __future__ import annotations

import math

import numpy as np

from movingmass.control.heading import BatteryRollAutopilot, RollAutopilot, RudderAutopilot, heading, wrap_angle
from movingmass.control.inflection import PumpFirstInflection

__all__ = ["compass_angle", "compass_vector", "right_normal", "course_to_leg", "crab_heading",
           "pursuit_course", "WaypointPilot", "DEFAULT_LOOKAHEAD", "heading"]

# Look-ahead Delta [m]: the glider steers back onto the leg over ~Delta. ROGUE at 0.2 m/s turns on
# a radius of >= 9 m at the heading loop's 0.02 rad/s: a shorter look-ahead would ask for
# turns it cannot make; 20 m brings it back from a 5 m error within ~1.5 look-aheads.
DEFAULT_LOOKAHEAD = 20.0


def compass_vector(angle) -> np.ndarray:
    """(..., 2) world (x, y) unit vector of compass angle(s) [rad]: (cos a, -sin a)."""
    a = np.asarray(angle, dtype=float)
    if a.ndim == 0:   # one angle (the pilot, every step): libm's cos and sin, as numpy's here
        x = float(a)
        return np.array([math.cos(x), -math.sin(x)])
    return np.stack([np.cos(a), -np.sin(a)], axis=-1)


def compass_angle(vector) -> np.ndarray:
    """The compass angle [rad] of world (x, y) vector(s) (..., 2): atan2(-y, x)."""
    v = np.asarray(vector, dtype=float)
    return np.arctan2(-v[..., 1], v[..., 0])


def right_normal(direction) -> np.ndarray:
    """(..., 2): the world (x, y) unit vector 90 deg to starboard of ``direction`` (clockwise seen
    from above): (d_y, -d_x)."""
    d = np.asarray(direction, dtype=float)
    if d.shape == (2,):
        return np.array([d[1], -d[0]])
    return np.stack([d[..., 1], -d[..., 0]], axis=-1)


def course_to_leg(leg_direction, cross_track: float, lookahead: float = DEFAULT_LOOKAHEAD) -> float:
    """chi [rad]: line-of-sight course onto a leg of world (x, y) direction ``leg_direction`` from
    cross-track error e [m] (positive to starboard of the leg): chi_leg - atan(e / lookahead)."""
    if not (np.isfinite(lookahead) and lookahead > 0):
        raise ValueError(f"lookahead must be a positive distance [m], got {lookahead!r}")
    return float(compass_angle(leg_direction) - np.arctan(float(cross_track) / lookahead))


def crab_heading(course: float, current, water_speed: float) -> float:
    """psi [rad] that makes good ``course`` [rad] at horizontal speed ``water_speed`` U [m/s]
    through the water in the current c (2,) [m/s] (world x, y): chi - asin(c_perp / U), the
    argument clipped to [-1, 1] when the current across the course is as fast as the glider."""
    u = float(water_speed)
    if not (np.isfinite(u) and u > 0):
        raise ValueError(f"water_speed must be a positive speed [m/s], got {water_speed!r}")
    c_perp = float(np.asarray(current, dtype=float)[:2] @ right_normal(compass_vector(course)))
    return float(course - np.arcsin(np.clip(c_perp / u, -1.0, 1.0)))


def pursuit_course(target, psi: float, turn_radius: float, capture_radius: float = 0.0,
                   committed: int = 0) -> tuple[float, int]:
    """(chi [rad], turn): the course for the waypoint ``target`` (2,) [m] (world (x, y), relative
    to the glider at heading psi [rad]) of a vehicle turning on radius ``turn_radius`` R [m],
    and the turn direction it commits to (+1 starboard, -1 port, 0 none).

    The bearing of the waypoint, unless it lies inside the turning circle on its side (centre R
    to that side of the heading) by more than ``capture_radius`` a [m] (the arrival circle:
    passing within a of the point is reaching it), where no turn toward it reaches it: then,
    while it is ahead (within 90 deg of the heading) the glider holds its heading (chi = psi,
    opening the distance), and once it is abeam or behind it turns hard the other way (chi 90
    deg from psi), committing to that direction (``committed``, returned) until the waypoint is
    ahead and reachable, so that the choice does not flip when the point passes astern.
    ValueError for a bad radius."""
    radius = float(turn_radius)
    if not (np.isfinite(radius) and radius > 0):
        raise ValueError(f"turn_radius must be a positive distance [m], got {turn_radius!r}")
    t = np.asarray(target, dtype=float)[:2]
    chi = float(compass_angle(t))
    error = float(wrap_angle(chi - psi))
    side = 1 if error >= 0 else -1                     # +1: the waypoint lies to starboard
    centre = side * radius * right_normal(compass_vector(psi))
    reachable = np.hypot(*(t - centre)) >= radius - float(capture_radius)
    ahead = abs(error) <= np.pi / 2
    if committed and not (ahead and reachable):
        if side == committed and reachable:
            return chi, committed                      # the committed turn now reaches it
        return float(psi + committed * np.pi / 2), committed
    if reachable:
        return chi, 0
    if ahead:
        return float(psi), 0
    return float(psi - side * np.pi / 2), -side


class WaypointPilot:
    """Sawtooth along a leg in a current: pump-first inflections and a heading autopilot.

    inflection: a :class:`PumpFirstInflection` with depths (it decides the dives and climbs);
    steer: a :class:`RollAutopilot` on the same regulators (it turns by the mass's lateral
    offset), {phase: :class:`RudderAutopilot`} (the regulators fly the glide, the rudder turns:
    a rudder's turn rate per deflection differs between the dive and the climb), or a
    :class:`BatteryRollAutopilot` with a gain for each phase (an eccentric battery's rotation
    turns: models/seawing); servo: with a rudder, a
    :class:`movingmass.control.pitch.BatteryPitchServo` flying the glides in place of the
    regulators (which then only name the glides and their engine volumes); with a battery-roll
    autopilot, the :class:`movingmass.control.pitch.EccentricBatteryServo` (required) whose slide
    flies the glides and whose hinge holds the rotation the autopilot asks for; lookahead [m];
    correct_current: crab
    into the current (False: steer the line-of-sight course itself, as if there were none).
    turn_margin: None (the line of sight onto the leg) or k >= 1: steer for the waypoint itself,
    accounting for the turning circle of radius k U / r_max (:func:`pursuit_course`; r_max the
    heading law's largest turn rate, the slowest phase's; U the averaged water speed below): for
    a vehicle whose turn radius is comparable with the legs (the module doc). ground_course: the
    pursuit's turning circles about the course over the ground (the heading plus the crab) instead
    of the heading (with correct_current; the Seawing's pilot, whose crab is 16 deg).

    The water speed U of the crab is the horizontal speed through the water averaged over the
    sawtooth (``water_speed``): the glide's V cos(xi) at first, then an exponential average of
    the observed one with time constant ``averaging`` [s] (a cycle, ~90 s for ROGUE's mission),
    sampled every ``dt`` [s]. The average, not the instant's: the glider slows to ~0.05 m/s at
    every turn-around while the current pushes on at full speed, so the track is made good over
    a cycle (ROGUE's mission: 0.13 m/s on average against the glide's 0.173), and a crab of
    asin(c / 0.05) at each turn-around would ask for turns the glider cannot make there.
    """

    def __init__(self, inflection: PumpFirstInflection, steer,
                 lookahead: float = DEFAULT_LOOKAHEAD, correct_current: bool = True,
                 averaging: float = 90.0, dt: float = 0.05, turn_margin: float | None = None,
                 capture_radius: float = 0.0, servo=None, ground_course: bool = False):
        if inflection.depth_top is None:
            raise ValueError("the waypoint pilot's inflection needs depth_top and depth_bottom")
        battery = isinstance(steer, BatteryRollAutopilot)
        if not (isinstance(steer, RollAutopilot) or (battery and set(steer.gains) >= set(inflection.regulators))
                or (isinstance(steer, dict) and set(steer) == set(inflection.regulators)
                    and all(isinstance(r, RudderAutopilot) for r in steer.values()))):
            raise ValueError("steer must be a RollAutopilot, a RudderAutopilot for each of the dive and the climb, "
                             "or a BatteryRollAutopilot with a gain for each")
        self.inflection, self.steer = inflection, steer
        self.lookahead, self.correct_current = float(lookahead), bool(correct_current)
        course_to_leg((1.0, 0.0), 0.0, self.lookahead)   # refuses a bad look-ahead here
        for name, v in (("averaging", averaging), ("dt", dt)):
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive time [s], got {v!r}")
        if turn_margin is not None and not (np.isfinite(turn_margin) and turn_margin >= 1):
            raise ValueError(f"turn_margin must be None or a number >= 1 (of the turn radius), got {turn_margin!r}")
        self.turn_margin = None if turn_margin is None else float(turn_margin)
        if not (np.isfinite(capture_radius) and capture_radius >= 0):
            raise ValueError(f"capture_radius must be a non-negative distance [m], got {capture_radius!r}")
        self.capture_radius = float(capture_radius)
        self._turn = 0      # the pursuit's committed turn direction (pursuit_course)
        self.ground_course = bool(ground_course)
        if servo is not None and isinstance(steer, RollAutopilot):
            raise ValueError("a pitch servo flies a rudder vehicle's glides; a rolling one turns with its regulators")
        from movingmass.control.pitch import EccentricBatteryServo
        if battery != isinstance(servo, EccentricBatteryServo):
            raise ValueError("a BatteryRollAutopilot steers with an EccentricBatteryServo flying the glides (and only it)")
        self.servo = servo
        laws = [steer.law] if isinstance(steer, (RollAutopilot, BatteryRollAutopilot)) else [a.law for a in steer.values()]
        self.max_rate = min(law.max_rate for law in laws)
        g = inflection.regulators[inflection.flying].glide
        self.water_speed = float(g.speed * np.cos(g.glide_angle))
        self._blend = float(dt) / float(averaging)

    @property
    def turn_radius(self) -> float:
        """R [m] the pursuit accounts for: turn_margin x U / r_max (nan without turn_margin)."""
        return float("nan") if self.turn_margin is None else self.turn_margin * self.water_speed / self.max_rate

    def desired_heading(self, leg_direction, cross_track: float, current, target=None,
                        psi: float | None = None) -> float:
        """psi_d [rad] for the leg, or with turn_margin for the waypoint ``target`` (2,) [m]
        relative to the glider at heading psi [rad] (see the module doc)."""
        if self.turn_margin is not None and target is not None and psi is not None:
            along = psi
            if self.ground_course and self.correct_current:
                # the turning circles about the course over the ground, U h(psi) + c: crabbed by
                # asin(c_perp / U) (16 deg for the Seawing's 0.18 m/s in the 0.05 m/s current), the
                # heading is not where the glider goes, and a waypoint dead ahead on the ground
                # would lie in a turning circle about the heading (the pursuit then flips between
                # holding the heading and the bearing at every step)
                along = float(compass_angle(self.water_speed * compass_vector(psi) + np.asarray(current, float)[:2]))
            chi, self._turn = pursuit_course(target, along, self.turn_radius, self.capture_radius, self._turn)
        else:
            chi = course_to_leg(leg_direction, cross_track, self.lookahead)
        if not self.correct_current:
            return chi
        return crab_heading(chi, current, self.water_speed)

    def command_from(self, depth: float, psi: float, leg_direction, cross_track: float, current,
                     gravity, angular_velocity, velocity, mass_position, mass_velocity,
                     engine_volume, target=None) -> tuple[np.ndarray, float, float | None]:
        """(u_int (3,) [N] (with a battery-roll autopilot: the battery's (slide force [N], hinge
        torque [N m])), pump rate [m^3/s], rudder angle [rad] or None (rolling)) from the
        depth [m], heading psi [rad], the leg's world (x, y) direction, cross-track error [m],
        current (2,) [m/s], and the heading-free quantities of :meth:`GlideLQR.command_from`
        (velocity relative to the water); target (2,) [m]: the waypoint relative to the glider,
        world (x, y) (used with turn_margin)."""
        inf = self.inflection
        inf.decide(depth)
        v, g = np.asarray(velocity, dtype=float), np.asarray(gravity, dtype=float)
        horizontal = float(np.sqrt(max(v @ v - (v @ g) ** 2, 0.0)))   # |v| without its part along Gamma
        self.water_speed += self._blend * (horizontal - self.water_speed)
        lqr, reference, rate = inf.plan(engine_volume, depth)
        psi_d = self.desired_heading(leg_direction, cross_track, current, target, psi)
        if isinstance(self.steer, RollAutopilot):
            u, own, _ = self.steer.command_from(inf.flying, psi_d, psi, gravity, angular_velocity, velocity,
                                                mass_position, mass_velocity, engine_volume, lqr=lqr,
                                                engine_reference=reference)
            delta = None
        elif isinstance(self.steer, BatteryRollAutopilot):   # the battery's slide pitches, its rotation turns
            gamma = self.steer.roll(inf.flying, psi_d, psi)
            u, own = self.servo.command_from(lqr.glide, gamma, gravity, angular_velocity, mass_position,
                                             mass_velocity, engine_volume, pump=rate)
            delta = None
        elif self.servo is not None:     # the battery's pitch servo flies the glide, pump first
            u, own = self.servo.command_from(lqr.glide, gravity, angular_velocity, mass_position, mass_velocity,
                                             engine_volume, pump=rate)
            delta = self.steer[inf.flying].deflection(psi_d, psi, float(np.asarray(angular_velocity, float) @ g))
        else:
            u, own = lqr.command_from(gravity, angular_velocity, velocity, mass_position, mass_velocity,
                                      engine_volume if reference is None else reference)
            # the turn rate about the downward vertical: Omega . Gamma
            delta = self.steer[inf.flying].deflection(psi_d, psi, float(np.asarray(angular_velocity, float) @ g))
        return u, own if rate is None else rate, delta
