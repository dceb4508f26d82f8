"""Pump-first inflections: turn a glider from a dive to a climb (and back) as its pilots do.

:class:`movingmass.control.glide.SawtoothPilot` switches from the dive's LQR to the climb's at
once. The climb's regulator then pitches the glider up within ~10 s while the engine, pumping at
its limit, has not yet made it light: a heavy glider pitched for a climb stalls (ROGUE slows to
0.04 m/s at every switch and sinks on past the band). Glider pilots fly the inflection the other
way round (Slocum's and Seaglider's dive and climb logic; Rudnick et al., "Underwater gliders for
ocean research", MTS Journal 38, 2004): at the inflection depth the pump runs first, the battery
holds the old pitch, and the glider pitches over only once the net buoyancy has changed sign,
when the weight that drove the old glide is gone and the new one can be flown.

:class:`PumpFirstInflection` does that on top of the two LQR regulators:

* ``flying`` (the regulator of the glide in progress): the LQR of that glide, unchanged;
* ``pumping`` (after the commanded phase changed): the old glide's regulator holds the mass and the
  attitude (its force rows, with the engine's deviation taken as zero, so that the volume change
  does not move the mass), while the pump runs at its limit toward the new glide's volume;
* once the net buoyancy m0 = m0(dV = 0) - rho dV has the sign of the new glide's, the new
  glide's regulator takes over (the pitch-over), and the state is ``flying`` again.

The phase itself (which glide is commanded) comes from outside: the sawtooth task's command, or
:meth:`decide` on depth as the SawtoothPilot does. Both answer ``command(...) -> (u_int (3,) [N],
pump_rate [m^3/s])``.
"""

from __future__ import annotations

import numpy as np

from movingmass.control.glide import PHASES, GlideLQR, depth_of
from movingmass.params import VehicleParams
from movingmass.reference.equations import pump_rate
from movingmass.state import State, gravity_direction

__all__ = ["PumpFirstInflection", "STAGES", "net_buoyancy", "predicted_overshoot"]

STAGES = ("flying", "pumping")


def net_buoyancy(params: VehicleParams, engine_volume) -> np.ndarray:
    """m0 [kg] (positive heavy) at the engine volume dV [m^3]: m0(dV = 0) - rho dV."""
    return params.net_buoyancy - params.fluid_density * np.asarray(engine_volume, dtype=float)


def predicted_overshoot(glide, params: VehicleParams, pitch_fraction: float) -> float:
    """Depth [m] the glider still travels vertically after its inflection starts, quasi-steady.

    Pumping at max_rate takes m0 from the glide's m0_0 to pitch_fraction x m0_0 (where the
    pitch-over starts) in (1 - f) T0, T0 = |m0_0| / (rho max_rate). A steady glide at a fixed
    angle has V proportional to sqrt(|m0|) (lift and drag ~ V^2 balance the net weight), so the
    vertical speed w0 sqrt(1 - t / T0) integrates to w0 (2/3) T0 (1 - f^1.5), w0 = V |sin xi|
    the glide's. The pitch-over itself adds a little more (the pilot learns it: see
    :class:`PumpFirstInflection`).
    """
    m0 = abs(float(net_buoyancy(params, glide.engine_volume)))
    t0 = m0 / (params.fluid_density * params.buoyancy_engine.max_rate)
    f = min(max(float(pitch_fraction), 0.0), 1.0)
    return float(glide.speed * abs(np.sin(glide.glide_angle)) * 2.0 / 3.0 * t0 * (1.0 - f ** 1.5))


class PumpFirstInflection:
    """Fly ``regulators`` ({"dive": GlideLQR, "climb": GlideLQR}), inflecting pump first.

    phase: the glide to start on (its regulator flies, stage "flying"). pitch_fraction f: the
    pitch-over starts once m0 has fallen to f times the old glide's m0 (0: at the sign change;
    the default 0.3 starts the ~10 s pitch-over ~5 s of pumping before the sign change, so that it
    is under way as m0 crosses zero: docs/glider.md measures f in 0.6..-0.15).

    depth_top < depth_bottom [m] (optional): the band :meth:`decide` flies. Without them the
    phase is set from outside by :meth:`set_phase` (e.g. the sawtooth task's command) and the
    pilot inflects when told. With them, :meth:`decide` inflects *ahead* of the band's edges by a
    lead (``leads``, [m], one per edge) so that the turn-around lands on the edge: first the
    quasi-steady :func:`predicted_overshoot`, then after each turn-around the lead is corrected
    by the miss (the extreme depth past the edge, negative when short), as a pilot trims the
    inflection depth after a dive. anticipate=False inflects at the edges themselves (leads 0).

    Attributes: ``flying`` (the phase whose regulator holds the glider; during a pumping stage
    still the old one), ``stage`` ("flying" or "pumping"), ``pitch_overs`` (list of (new phase,
    depth [m])), ``turns`` (list of (phase turned from, extreme depth [m]) of each completed
    turn-around, with depths only).

    ValueError for regulators that are not a heavy dive and a light climb of one vehicle, bad
    depths or a pitch_fraction outside [-1, 1).
    """

    def __init__(self, regulators: dict, phase: str = "dive", depth_top: float | None = None,
                 depth_bottom: float | None = None, pitch_fraction: float = 0.3, anticipate: bool = True):
        if set(regulators) != set(PHASES) or not all(isinstance(r, GlideLQR) for r in regulators.values()):
            raise ValueError(f"regulators must be a GlideLQR for each of {PHASES}, got {regulators!r}")
        if regulators["dive"].params is not regulators["climb"].params:
            raise ValueError("the dive's and the climb's regulators must be of one vehicle")
        if phase not in PHASES:
            raise ValueError(f"phase must be one of {PHASES}, got {phase!r}")
        if (depth_top is None) != (depth_bottom is None):
            raise ValueError("give both depth_top and depth_bottom, or neither")
        if depth_top is not None and not (np.isfinite(depth_top) and np.isfinite(depth_bottom)
                                          and depth_top < depth_bottom):
            raise ValueError(f"need finite depth_top < depth_bottom [m], got {depth_top!r}, {depth_bottom!r}")
        f = float(pitch_fraction)
        if not -1.0 <= f < 1.0:
            raise ValueError(f"pitch_fraction must be in [-1, 1) (of the old glide's net buoyancy), got {pitch_fraction!r}")
        self.regulators = dict(regulators)
        self.params = regulators["dive"].params
        self._arrays = self.params.arrays()
        self.pitch_fraction = f
        self.depth_top, self.depth_bottom = depth_top, depth_bottom
        self._phase = self.flying = phase
        self.stage = "flying"
        self.pitch_overs: list[tuple[str, float]] = []
        self.turns: list[tuple[str, float]] = []
        # the sign of m0 that each glide flies on (a dive is heavy, a climb light)
        self._m0 = {p: float(net_buoyancy(self.params, r.glide.engine_volume)) for p, r in self.regulators.items()}
        if self._m0["dive"] <= 0 or self._m0["climb"] >= 0:
            raise ValueError("the dive must be heavy and the climb light (net buoyancy of their glides)")
        # lead [m] ahead of each edge: "dive" inflects at depth_bottom - leads["dive"], "climb" at
        # depth_top + leads["climb"]
        self.anticipate = bool(anticipate)
        self.leads = {p: predicted_overshoot(r.glide, self.params, f) if anticipate else 0.0
                      for p, r in self.regulators.items()}
        self._extreme = None   # (phase turned from, extreme depth so far) of the turn under way

    @property
    def phase(self) -> str:
        """The commanded glide: "dive" or "climb"."""
        return self._phase

    def set_phase(self, phase: str) -> None:
        """Command ``phase``; a change starts the pumping stage (the old regulator keeps flying)."""
        if phase not in PHASES:
            raise ValueError(f"phase must be one of {PHASES}, got {phase!r}")
        if phase != self._phase:
            self._phase = phase
            self.stage = "pumping" if phase != self.flying else "flying"

    def decide(self, depth: float) -> str:
        """Inflect ahead of the band's edges (see the class doc) at depth [m]; the phase."""
        if self.depth_top is None:
            raise ValueError("decide() needs depth_top and depth_bottom (or use set_phase)")
        depth = float(depth)
        if self._extreme is not None:   # a turn-around under way: follow its extreme depth
            was, extreme = self._extreme
            down = was == "dive"
            if (depth > extreme) if down else (depth < extreme):
                self._extreme = (was, depth)
            elif self.stage == "flying" and abs(depth - extreme) > 0.05:   # 5 cm back: the turn is over
                miss = extreme - self.depth_bottom if down else self.depth_top - extreme
                if self.anticipate:
                    self.leads[was] += miss
                self.turns.append((was, extreme))
                self._extreme = None
        if self._extreme is not None:
            # a turn-around is flown out before the next inflection: when the two leads together
            # are as deep as the band (the Seawing's, ~1.9 m each in a 3 m band: docs/tasks.md),
            # the other edge's inflection depth lies behind the glider as it starts to pump, and
            # turning back at once would flip the phase at every step
            pass
        elif self._phase == "dive" and depth > self.depth_bottom - self.leads["dive"]:
            self.set_phase("climb")
            self._extreme = ("dive", depth)
        elif self._phase == "climb" and depth < self.depth_top + self.leads["climb"]:
            self.set_phase("dive")
            self._extreme = ("climb", depth)
        return self._phase

    def plan(self, engine_volume, depth: float = float("nan")) -> tuple[GlideLQR, float | None, float | None]:
        """Advance the stage at engine volume dV [m^3] (the pitch-over once m0 has turned) and say
        how to fly this instant: (the regulator, the engine volume its force rows see (None: the
        observed one), the pump rate (None: the regulator's own)). depth [m] labels the
        pitch-overs. :meth:`command_from` and the waypoint pilot apply it."""
        dv = float(np.asarray(engine_volume, dtype=float).reshape(-1)[0])
        if self.stage == "pumping" and (net_buoyancy(self.params, dv) / self._m0[self.flying]
                                        <= self.pitch_fraction):
            self.flying, self.stage = self._phase, "flying"      # the weight is turning: pitch over
            self.pitch_overs.append((self._phase, float(depth)))
        lqr = self.regulators[self.flying]
        if self.stage == "flying":
            return lqr, None, None
        # pumping: the old glide's force law with the engine at its glide volume (the mass and
        # the attitude held where they were), the pump at its limit toward the new volume
        target = self.regulators[self._phase].glide.engine_volume
        rate = np.sign(target - dv) * self.params.buoyancy_engine.max_rate
        return lqr, lqr.glide.engine_volume, float(pump_rate(rate, dv, self._arrays))

    def command_from(self, gravity, angular_velocity, velocity, mass_position, mass_velocity,
                     engine_volume, depth: float = float("nan")) -> tuple[np.ndarray, float]:
        """(u_int (3,) [N], pump rate [m^3/s]) from the heading-free quantities (as
        :meth:`GlideLQR.command_from`); depth [m] only labels the pitch-overs."""
        lqr, reference, rate = self.plan(engine_volume, depth)
        u, own = lqr.command_from(gravity, angular_velocity, velocity, mass_position, mass_velocity,
                                  engine_volume if reference is None else reference)
        return u, own if rate is None else rate

    def command(self, state: State, decide: bool = True) -> tuple[np.ndarray, float]:
        """:meth:`command_from` of a State (after :meth:`decide` on its depth when the pilot has
        depths and ``decide``)."""
        depth = float(depth_of(state))
        if decide and self.depth_top is not None:
            self.decide(depth)
        gravity = gravity_direction(np.asarray(state.quaternion, dtype=float))
        return self.command_from(gravity, state.angular_velocity, state.velocity, state.mass_position,
                                 state.mass_velocity, state.engine_volume, depth)
