"""Heading autopilots, one for each way a glider turns: by rolling (battery roll) or by a rudder.

Both share one outer law (:class:`HeadingLaw`): the heading error e = wrap(psi_d - psi) asks for
the turn rate r_c = clip(e / tau, +-r_max) [rad/s], a first-order approach to the commanded
heading with time constant tau that saturates into a constant-rate turn for large errors. What
differs is how a turn rate is made:

* :class:`RollAutopilot` (ROGUE's lateral mass slide; Seaglider, Seawing and Petrel do the same by
  rotating an eccentric battery): the moving mass off to one side rolls the glider, and the
  tilted lift turns it into a steady spiral (docs/glider.md, "Steady spirals"). The steady
  spirals of :func:`movingmass.analysis.glide.steady_spiral` about the glide flown give, to first
  order in the mass's lateral offset r_p2, the trim family d(z, u_int, omega3)/d r_p2: the
  deviation of the whole heading-free state z from the glide, the holding force and the turn rate
  per metre of offset. The autopilot asks for the offset r_p2 = r_c / (d omega3 / d r_p2)
  and flies the glide's LQR about the spiral of that offset: w = u0 + u' r_p2 - K (z - z' r_p2),
  so that the steady spiral is the closed loop's equilibrium (the LQR alone would pull the mass
  back to the straight glide). The sign of d omega3 / d r_p2 flips between the dive and the climb
  (the lift that turns the glider points the other way): for ROGUE's mission glides +5.69 rad/s
  per metre in the dive, -5.62 in the climb. The offset is bounded by ``max_offset``.
* :class:`RudderAutopilot` (Slocum): a rudder deflection delta yaws the hull; the autopilot asks
  for delta = r_c / b + k_r (r_c - r) within +-max_deflection, b [rad/s per rad] the steady turn
  rate per deflection at the glide flown and k_r [s] a yaw-rate damping. It is written against
  :class:`Rudder`, the little a heading loop needs to know of a rudder (its gain b and its
  limit); the MuJoCo rudder and its b come with the control surfaces (issue 17 item 2). Until
  then it is tested on Nomoto's first-order steering model T r-dot + r = b delta (Fossen,
  "Handbook of Marine Craft Hydrodynamics and Motion Control", 2011, Sec. 7.2).

Heading psi [rad]: the compass angle of the hull's long axis, seen from above, clockwise (to
starboard) from the world's +x; in MuJoCo's z-up world (x, y) = (north, west) this is
psi = atan2(-X_y, X_x) for the long axis X = R e1 (:func:`heading`), and psi-dot is the turn
rate omega3 of docs/glider.md (positive to starboard).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from movingmass.analysis.glide import spiral_quaternion, steady_spiral
from movingmass.control.glide import GlideLQR
from movingmass.state import State

__all__ = ["heading", "wrap_angle", "HeadingLaw", "TurnTrim", "turn_trim", "RollAutopilot", "Rudder",
           "RudderAutopilot", "DEFAULT_TAU", "DEFAULT_MAX_RATE", "battery_turn_gain", "battery_turn_curve",
           "BatteryRollAutopilot"]

# The heading loop: tau = 20 s (the glide LQR's slowest attitude mode is ~1.4 s, the engine's 4 s:
# the loop sits well below them), and turns at most 0.02 rad/s (1.1 deg/s: ROGUE's spiral at
# 3.5 mm of offset, radius 10 m at 0.2 m/s, within the small-offset range where omega3 is linear
# in r_p2 to 0.5 %: docs/glider.md).
DEFAULT_TAU = 20.0
DEFAULT_MAX_RATE = 0.02


def wrap_angle(a):
    """a [rad] wrapped into [-pi, pi)."""
    return (np.asarray(a, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


def heading(quaternion) -> np.ndarray:
    """psi (...) [rad] of quaternions (..., 4) (w, x, y, z) body to MuJoCo's world: the long axis's
    compass angle, clockwise seen from above from world +x (see the module doc)."""
    q = np.asarray(quaternion, dtype=float)
    if q.shape == (4,):
        # One quaternion (every step of the waypoint task's observation): the same expressions on
        # Python floats (the same bits: norm's sum of squares left to right, libm's atan2),
        # without the array machinery.
        w, x, y, z = q.tolist()
        n = math.sqrt(w * w + x * x + y * y + z * z)
        w, x, y, z = w / n, x / n, y / n, z / n
        return np.float64(math.atan2(-2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z)))
    w, x, y, z = np.moveaxis(q / np.linalg.norm(q, axis=-1, keepdims=True), -1, 0)
    # R e1 = (1 - 2(y^2 + z^2), 2(xy + wz), 2(xz - wy))
    return np.arctan2(-2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))


@dataclasses.dataclass(frozen=True)
class HeadingLaw:
    """r_c = clip(wrap(psi_d - psi) / tau, +-max_rate) [rad/s]: the turn rate a heading error asks for.

    tau [s] > 0, max_rate [rad/s] > 0 (ValueError otherwise)."""

    tau: float = DEFAULT_TAU
    max_rate: float = DEFAULT_MAX_RATE

    def __post_init__(self):
        for name in ("tau", "max_rate"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive number, got {v!r}")

    def turn_rate(self, psi_desired: float, psi: float) -> float:
        return float(np.clip(wrap_angle(psi_desired - psi) / self.tau, -self.max_rate, self.max_rate))


@dataclasses.dataclass(frozen=True)
class TurnTrim:
    """The steady spirals about a glide, to first order in the mass's lateral offset r_p2 [m]:
    dz (15,) [z per m], du (3,) [N/m], rate [rad/s per m] (d omega3 / d r_p2), from central
    differences of :func:`steady_spiral` at +-step."""

    dz: np.ndarray
    du: np.ndarray
    rate: float
    step: float


def turn_trim(lqr: GlideLQR, step: float = 1e-3) -> TurnTrim:
    """:class:`TurnTrim` of ``lqr``'s glide (its vehicle, mass position and engine volume).

    step [m]: the offset of the two spirals (1 mm: omega3 is linear in r_p2 to 1e-3 there; the
    difference's truncation is O(step^2)). NoSteadyGlide/ValueError from steady_spiral."""
    g, params = lqr.glide, lqr.params
    rows = []
    for r2 in (step, -step):
        s = steady_spiral(params, np.asarray(g.mass_position, float) + np.array([0.0, r2, 0.0]), g.engine_volume)
        state = State(np.zeros(3), spiral_quaternion(s.pitch, s.roll), s.angular_velocity, s.velocity,
                      s.mass_position, np.zeros(3), np.float64(s.engine_volume))
        rows.append((lqr.linearization.coordinates(state), np.asarray(s.control, float), s.turn_rate))
    (zp, up, wp), (zm, um, wm) = rows
    return TurnTrim(dz=(zp - zm) / (2 * step), du=(up - um) / (2 * step), rate=float((wp - wm) / (2 * step)),
                    step=float(step))


class RollAutopilot:
    """Heading by battery roll (the lateral mass offset), on the glide regulators ``regulators``
    ({phase: GlideLQR}, e.g. a SawtoothPilot's): see the module doc.

    law: a :class:`HeadingLaw`; max_offset [m] (default 5 mm: omega3 stays linear in r_p2 to ~1 %
    there). :meth:`command_from` takes the phase whose regulator flies. ValueError for a glide
    whose spirals do not turn (d omega3 / d r_p2 = 0) or a bad max_offset.
    """

    def __init__(self, regulators: dict, law: HeadingLaw | None = None, max_offset: float = 5e-3):
        self.law = law or HeadingLaw()
        self.max_offset = float(max_offset)
        if not (np.isfinite(self.max_offset) and self.max_offset > 0):
            raise ValueError(f"max_offset must be a positive length [m], got {max_offset!r}")
        self.regulators = dict(regulators)
        self.trims = {p: turn_trim(r) for p, r in self.regulators.items()}
        for p, t in self.trims.items():
            if not (np.isfinite(t.rate) and abs(t.rate) > 1e-9):
                raise ValueError(f"the {p} glide does not turn with the mass's lateral offset "
                                 f"(d omega3 / d r_p2 = {t.rate!r})")

    def offset(self, phase: str, psi_desired: float, psi: float) -> float:
        """The lateral offset r_p2 [m] asked for: r_c / (d omega3 / d r_p2), within +-max_offset."""
        r_c = self.law.turn_rate(psi_desired, psi)
        return float(np.clip(r_c / self.trims[phase].rate, -self.max_offset, self.max_offset))

    def command_from(self, phase: str, psi_desired: float, psi: float, gravity, angular_velocity, velocity,
                     mass_position, mass_velocity, engine_volume, lqr: GlideLQR | None = None,
                     engine_reference=None) -> tuple[np.ndarray, float, float]:
        """(u_int (3,) [N], pump rate [m^3/s], r_p2 [m]): ``phase``'s regulator (or ``lqr``) about
        the spiral of the offset the heading asks for. engine_reference: the dV the regulator's
        force rows see (None: the observed one; the pump-first stage passes the glide's own)."""
        lqr = lqr or self.regulators[phase]
        trim = self.trims[phase] if lqr is self.regulators[phase] else turn_trim(lqr)
        r2 = self.offset(phase, psi_desired, psi)
        dv = engine_volume if engine_reference is None else engine_reference
        z = lqr.linearization.deviation(gravity, angular_velocity, velocity, mass_position, mass_velocity, dv)
        u, rate = lqr._law(z - trim.dz * r2, float(np.asarray(engine_volume).reshape(-1)[0]))
        u = np.clip(u + trim.du * r2, -lqr.force_limit, lqr.force_limit)
        return u, rate, r2

    def command(self, phase: str, psi_desired: float, state: State) -> tuple[np.ndarray, float, float]:
        """:meth:`command_from` of a State."""
        from movingmass.state import gravity_direction
        return self.command_from(phase, psi_desired, float(heading(state.quaternion)),
                                 gravity_direction(np.asarray(state.quaternion, float)), state.angular_velocity,
                                 state.velocity, state.mass_position, state.mass_velocity, state.engine_volume)


@dataclasses.dataclass(frozen=True)
class Rudder:
    """What a heading loop needs of a rudder: turn_rate_gain b [rad/s per rad of deflection] (the
    steady turn rate per deflection at the glide flown, positive: a positive deflection turns to
    starboard) and max_deflection [rad]."""

    turn_rate_gain: float
    max_deflection: float

    def __post_init__(self):
        b, m = self.turn_rate_gain, self.max_deflection
        if not (np.isfinite(b) and b != 0):
            raise ValueError(f"turn_rate_gain must be a non-zero number [rad/s per rad], got {b!r}")
        if not (np.isfinite(m) and 0 < m < np.pi / 2):
            raise ValueError(f"max_deflection must be in (0, pi/2) rad, got {m!r}")


class RudderAutopilot:
    """Heading by rudder: delta = r_c / b + k_r (r_c - r), within +-max_deflection [rad].

    rudder: a :class:`Rudder`; law: a :class:`HeadingLaw`; rate_damping k_r [s] >= 0 (default
    1/|b|). On Nomoto's model T r-dot + r = b delta the inner loop is r = r_c with time constant
    T / (1 + |b| k_r) (the default halves the hull's yaw lag T), and the heading's closed loop
    T' psi'' + psi' = wrap(psi_d - psi) / tau has real poles (no overshoot) while T' <= tau / 4.
    ValueError for a bad rudder or rate_damping."""

    def __init__(self, rudder: Rudder, law: HeadingLaw | None = None, rate_damping: float | None = None):
        if not isinstance(rudder, Rudder):
            raise ValueError(f"rudder must be a Rudder, got {type(rudder).__name__}")
        self.rudder, self.law = rudder, law or HeadingLaw()
        k = 1.0 / abs(rudder.turn_rate_gain) if rate_damping is None else float(rate_damping)
        if not (np.isfinite(k) and k >= 0):
            raise ValueError(f"rate_damping must be a non-negative number [s], got {rate_damping!r}")
        self.rate_damping = k

    def deflection(self, psi_desired: float, psi: float, turn_rate: float) -> float:
        """delta [rad] for the heading psi, the desired psi_desired [rad] and the turn rate r [rad/s]."""
        r_c = self.law.turn_rate(psi_desired, psi)
        b = self.rudder.turn_rate_gain
        delta = r_c / b + self.rate_damping * np.sign(b) * (r_c - float(turn_rate))
        return float(np.clip(delta, -self.rudder.max_deflection, self.rudder.max_deflection))


def battery_turn_gain(params, battery, slide: float, engine_volume: float, step: float = np.radians(1.0)) -> float:
    """d omega3 / d gamma [rad/s per rad] of the steady spirals of an eccentric battery
    (:class:`movingmass.battery.EccentricBattery`) held at ``slide`` [m] and rotated by gamma about
    the long axis, at gamma = 0 (the straight glide), by central differences of
    :func:`movingmass.analysis.glide.battery_spiral` at +-step [rad] (1 deg: the difference's
    truncation is O(step^2)). NoSteadyGlide/ValueError from battery_spiral."""
    from movingmass.analysis.glide import battery_spiral
    up = battery_spiral(params, battery, slide, step, engine_volume).turn_rate
    down = battery_spiral(params, battery, slide, -step, engine_volume).turn_rate
    return float((up - down) / (2.0 * step))


def battery_turn_curve(params, battery, slide: float, engine_volume: float, rolls) -> np.ndarray:
    """omega3 [rad/s] (k,) of the steady spirals of an eccentric battery held at ``slide`` [m] and
    rotated by each of ``rolls`` (k,) [rad] (:func:`movingmass.analysis.glide.battery_spiral`): the
    turn rate the rotation holds beyond the linear range of :func:`battery_turn_gain` (the
    Seawing's climb turns 0.0041 rad/s at 60 deg, 0.0058 at 75, where its slope at 0 gives 0.0031
    and 0.0039). NoSteadyGlide/ValueError from battery_spiral."""
    from movingmass.analysis.glide import battery_spiral
    return np.array([battery_spiral(params, battery, slide, float(g), engine_volume).turn_rate
                     for g in np.asarray(rolls, dtype=float).reshape(-1)])


class BatteryRollAutopilot:
    """Heading by rotating an eccentric battery (Seaglider, Seawing, Petrel): the battery's rotation
    gamma [rad] about the long axis moves its centre of mass across it (r_2 = -R sin gamma), which
    rolls the glider, and the tilted lift turns it: :class:`RollAutopilot`'s law with the trim
    family per rotation instead of per lateral offset, gamma = r_c / (d omega3 / d gamma) within
    +-max_roll.

    gains {phase: d omega3 / d gamma [rad/s per rad]} (:func:`battery_turn_gain` at each glide's
    slide and engine volume; their signs need not flip between the dive and the climb as ROGUE's
    do: the Seawing's are +0.0067 and +0.0030 at its 35 deg, 0.3 m/s glides);
    law: a :class:`HeadingLaw`; max_roll [rad] in (0, pi/2]. curves (optional) {phase: (rolls (k,)
    [rad], omega3 (k,) [rad/s])}: the steady turn at each rotation (:func:`battery_turn_curve`,
    rolls increasing in (0, max_roll], |omega3| increasing, of the gain's sign); with them the
    rotation asked for is the curve's inverse (linear between its points, the gain's line below
    the first from the origin, gamma odd in r_c: the spirals are mirror images), so that a large turn is asked
    of the rotation that holds it where omega3 is no longer linear in gamma.
    ValueError for a zero or non-finite gain, a bad max_roll or a curve that does not rise.
    """

    def __init__(self, gains: dict, law: HeadingLaw | None = None, max_roll: float = np.radians(45.0),
                 curves: dict | None = None):
        self.law = law or HeadingLaw()
        self.max_roll = float(max_roll)
        if not (np.isfinite(self.max_roll) and 0 < self.max_roll <= np.pi / 2):
            raise ValueError(f"max_roll must be in (0, pi/2] rad, got {max_roll!r}")
        self.gains = {p: float(g) for p, g in dict(gains).items()}
        for p, g in self.gains.items():
            if not (np.isfinite(g) and abs(g) > 1e-12):
                raise ValueError(f"the {p} glide does not turn with the battery's rotation "
                                 f"(d omega3 / d gamma = {g!r})")
        self.curves = {}
        for p, (rolls, rates) in dict(curves or {}).items():
            rolls, rates = np.asarray(rolls, dtype=float).reshape(-1), np.asarray(rates, dtype=float).reshape(-1)
            turn = rates * np.sign(self.gains.get(p, np.nan))
            if not (p in self.gains and rolls.size == turn.size >= 1 and np.all(np.isfinite(turn))
                    and rolls[0] > 0 and rolls[-1] <= self.max_roll + 1e-12 and np.all(np.diff(rolls) > 0)
                    and turn[0] > 0 and np.all(np.diff(turn) > 0)):
                raise ValueError(f"the {p} curve must rise: rotations increasing in (0, max_roll], turn rates "
                                 f"of the gain's sign, growing in magnitude (got {rolls!r}, {rates!r})")
            # through the origin: below the first point the rotation is linear
            self.curves[p] = (np.concatenate([[0.0], rolls]), np.concatenate([[0.0], turn]))

    def max_rate(self, phase: str) -> float:
        """|omega3| [rad/s] at the hardest rotation the autopilot asks for in ``phase``: the curve's
        at max_roll (its last point), or the gain's line there."""
        if phase in self.curves:
            rolls, turn = self.curves[phase]
            return float(np.interp(self.max_roll, rolls, turn, right=turn[-1]))
        return abs(self.gains[phase]) * self.max_roll

    def roll(self, phase: str, psi_desired: float, psi: float) -> float:
        """The battery rotation gamma [rad] asked for: r_c / (d omega3 / d gamma), or the curve's
        inverse at r_c, within +-max_roll."""
        r_c = self.law.turn_rate(psi_desired, psi)
        if phase in self.curves:
            rolls, turn = self.curves[phase]
            gamma = np.sign(r_c) * np.sign(self.gains[phase]) * np.interp(abs(r_c), turn, rolls, right=rolls[-1])
        else:
            gamma = r_c / self.gains[phase]
        return float(np.clip(gamma, -self.max_roll, self.max_roll))
