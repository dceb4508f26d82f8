"""Baseline policies for the vehicle tasks and their mean returns over seeds.

* ``potential_shaping``: the paper's law u = -K (r_mbar - r*) (Section 5);
* ``damping_injection``: u = -K (r_mbar - r*) - D r_mbar-dot, which bleeds the energy that
  potential shaping alone conserves;
* ``random``: u uniform in the action bounds.

The glider's ``sawtooth`` task has its own (:data:`GLIDER_POLICIES`): ``lqr``, Leonard & Graver's
LQR regulators of the commanded glide (:class:`movingmass.control.glide.SawtoothPilot`'s two,
the one of the phase the task commands), and ``random`` (uniform in its four action bounds).

Descent and recover use the paper's law exactly, u = -K r_mbar (- D r_mbar-dot), whose
equilibrium holds the mass at gamma e3 = mbar g K^-1 e3 below the centre of buoyancy.

Reorient needs the hull to balance tilted. At rest it balances when the mass lies along gravity,
r = gamma* Gamma*, where Gamma* is the body-frame gravity direction once the target is reached
(the current Gamma turned by the smallest rotation that takes the target onto the long axis) and
gamma* <= gamma keeps the mass within 60 % of the sliders' travel. The policies then servo the
mass to r_t = gamma* Gamma* against its whole weight, u = -K (r - r_t) - mbar g Gamma (- D rdot):
the shaped potential of the mass is (r - r_t).K(r - r_t)/2 and the hull is a pendulum whose
centre of gravity sits at r_t. A mass held fixed in the hull dissipates nothing, so reorient's
damping injection also shifts r_t by -c (Gamma x Omega): the weight of the mass then exerts the
moment -c mbar g Omega_perp on the hull. (Shifting the paper's law instead, u = -K (r - r*), leaves the
mass only millimetres off the axis while the hull is still near vertical -- the lateral
compliance mbar g / k1 = 6.5 cm is as large as the offset gamma* sin(angle) it should hold --
and it stalled: in a trial (seeds 0 and 1) the long axis stayed 35-55 deg off target for 20 s.)

Gains K are the default scenario's (Theorem 5.1 with margin); D is chosen here (see docs/tasks.md).

Command (prints the table of docs/tasks.md)::

    PYTHONPATH=src python -m movingmass.tasks.baselines --seeds 10
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from movingmass.scenario import DEFAULT_GAMMA, default_scenario

__all__ = ["POLICIES", "GLIDER_POLICIES", "WAYPOINT_POLICIES", "SawtoothLQRPolicy", "WaypointPolicy", "rudder_gains", "rudder_turns", "BatteryHeadingPolicy", "battery_heading_change", "PILOT_VEHICLES", "SEAWING_MAX_RATE", "SEAWING_MAX_ROLL", "SEAWING_TURN_ROLLS", "battery_gains", "battery_curves", "battery_turn_probe", "DEFAULT_DAMPING", "DEFAULT_RATE_DAMPING", "RETURN_BANDS", "BAND_TEST_SEED", "make_policy", "run_episode", "record_episode", "evaluate", "main"]

POLICIES = ("potential_shaping", "damping_injection", "random")
GLIDER_POLICIES = ("lqr", "random")
# glider/waypoint: the pilot crabbing into the current (rolling, or with the rudder of a vehicle
# that has one), the same without the crab, random
WAYPOINT_POLICIES = ("pilot", "pilot_no_crab", "random")
# The glider/waypoint vehicles the waypoint pilot flies (rolling, rudder, battery rotation).
PILOT_VEHICLES = ("rogue", "slocum", "seawing")
# D [N s/m] per axis: about 1.2x critical damping of the mass on the lateral springs
# (2 sqrt(k1 mbar) = 245 N s/m) and 0.9x on the axial one (2 sqrt(327 * 10) = 114 N s/m);
# the lateral motion of the mass is what takes energy out of the hull's swing. Chosen from
# D in {30, 100, 300, 1000} on recover (docs/tasks.md).
DEFAULT_DAMPING = (300.0, 300.0, 100.0)
# Reorient's damping injection also moves the mass's set-point against the swing of the hull,
# r_t -> r_t - c (Gamma x Omega), so gravity on the mass exerts the moment -c mbar g Omega_perp;
# c [m s/rad]: 0.05 m of offset per rad/s.
DEFAULT_RATE_DAMPING = 0.05
# Documented return bands (docs/tasks.md): mean +- 4 std over seeds 0..19 from
# ``python -m movingmass.tasks.baselines --seeds 20``, clipped to [0, episode steps]; the test
# checks a seed outside that set (BAND_TEST_SEED) lands inside.
RETURN_BANDS = {
    "descent": {"potential_shaping": (0.0, 228.9), "damping_injection": (572.1, 1000.0),
                "random": (0.0, 12.1)},
    "recover": {"potential_shaping": (0.0, 1.6), "damping_injection": (494.4, 985.3),
                "random": (0.0, 1.3)},
    "reorient": {"potential_shaping": (0.0, 5.4), "damping_injection": (532.7, 1000.0),
                 "random": (0.0, 4.5)},
}
BAND_TEST_SEED = 20
_SETPOINT_MARGIN = 0.6  # gamma* uses at most 60 % of the slider travel along Gamma*


def _rotate_onto(a: np.ndarray, b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """x turned by the smallest rotation that takes unit vector a onto unit vector b."""
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(a @ b)
    if s < 1e-12:
        return x.copy() if c > 0 else -x  # aligned (or opposite: any half turn; reflect)
    k = axis / s
    return x * c + np.cross(k, x) * s + k * (k @ x) * (1 - c)


class ShapedPolicy:
    """u = -K (r - r*) - D rdot, clipped to the action bounds; callable on a dm_env TimeStep."""

    def __init__(self, K, D, weight: float, gamma: float, half_ranges, u_max: float,
                 rate_damping: float = 0.0):
        self._c = float(rate_damping)
        self.K, self.D = np.asarray(K, dtype=float), np.asarray(D, dtype=float)
        self._weight, self._gamma = float(weight), float(gamma)
        self._half = np.asarray(half_ranges, dtype=float)
        self._u_max = float(u_max)

    def setpoint(self, obs):
        """(r_t, Gamma_t): where the law holds the mass and the gravity direction it aims for."""
        e3 = np.array([0.0, 0.0, 1.0])
        if "target" not in obs:
            return self._gamma * e3, e3
        target = obs["target"] / np.linalg.norm(obs["target"])
        g_star = _rotate_onto(target, e3, obs["gravity"])
        g_star /= np.linalg.norm(g_star)
        room = np.min(self._half / np.maximum(np.abs(g_star), 1e-12))
        return min(self._gamma, _SETPOINT_MARGIN * room) * g_star, g_star

    def __call__(self, time_step) -> np.ndarray:
        obs = time_step.observation
        r, rdot, gravity = obs["mass_position"], obs["mass_velocity"], obs["gravity"]
        r_t, g_t = self.setpoint(obs)
        if "target" in obs:
            # Servo the mass to r_t against its whole weight (see the module docstring).
            r_t = r_t - self._c * np.cross(gravity, obs["body_rates"])
            u = -self.K * (r - r_t) - self._weight * gravity
        else:
            u = -self.K * (r - r_t) - self._weight * g_t  # = -K r, the paper's law
        return np.clip(u - self.D * rdot, -self._u_max, self._u_max)


class RandomPolicy:
    """An action uniform in [-bound, bound] (per component), from its own seeded generator."""

    def __init__(self, bound, seed: int):
        self._bound = np.asarray(bound, dtype=float)
        self._rng = np.random.default_rng(seed)

    def __call__(self, time_step) -> np.ndarray:
        return self._rng.uniform(-self._bound, self._bound)


class SawtoothLQRPolicy:
    """The sawtooth task's baseline: the LQR regulator (:class:`movingmass.control.glide.GlideLQR`)
    of the glide the task commands (observation ``command``: -1 dive, +1 climb), on the observed
    Gamma, Omega, v, r, r-dot and dV; the two regulators are a SawtoothPilot's."""

    def __init__(self, task):
        from movingmass.control.glide import SawtoothPilot
        self.pilot = SawtoothPilot(task.params, task.dive, task.climb, task.depth_top, task.depth_bottom)

    def __call__(self, time_step) -> np.ndarray:
        obs = time_step.observation
        lqr = self.pilot.regulators["dive" if obs["command"][0] < 0 else "climb"]
        u, rate = lqr.command_from(obs["gravity"], obs["body_rates"], obs["body_velocity"],
                                   obs["mass_position"], obs["mass_velocity"], obs["engine_volume"])
        return np.append(u, rate)


class WaypointPolicy:
    """The waypoint task's baseline (:class:`movingmass.control.waypoint.WaypointPilot`): pump-first
    inflections ahead of the band's edges, a heading autopilot steering the line-of-sight course
    onto the leg, crabbed into the observed current (``correct_current``), on the observed
    quantities (the velocity relative to the water). A vehicle with a rudder (the task's
    rudder_limit) turns with it (:class:`RudderAutopilot`, its turn rate per deflection from
    :func:`rudder_gains`); a vehicle read by its mechanism with an eccentric battery (the
    Seawing) flies its glides on the battery's slide (:class:`EccentricBatteryServo`) and turns
    by the battery's rotation (:class:`BatteryRollAutopilot`, its d omega3 / d gamma per phase
    from :func:`battery_gains`); one without either rolls (:class:`RollAutopilot`). The two that
    turn wide (rudder, battery) steer for each waypoint with the turning circle (the pursuit)."""

    def __init__(self, task, correct_current: bool = True):
        from movingmass.control.glide import SawtoothPilot
        from movingmass.control.heading import BatteryRollAutopilot, HeadingLaw, RollAutopilot, Rudder, RudderAutopilot
        from movingmass.control.inflection import PumpFirstInflection
        from movingmass.control.waypoint import DEFAULT_LOOKAHEAD, WaypointPilot
        from movingmass.mujoco.model import reads_mechanism
        regulators = SawtoothPilot(task.params, task.dive, task.climb, task.depth_top, task.depth_bottom).regulators
        lookahead, servo, r_max = DEFAULT_LOOKAHEAD, None, None
        mechanism = reads_mechanism(task.model_name)   # reads the model folder's MJCF: once
        if mechanism:
            # an eccentric battery (models/seawing): its slide is the pitch servo, its rotation turns
            from movingmass.control.pitch import EccentricBatteryServo
            from movingmass.mujoco.battery import model_battery
            battery = model_battery(task.model_name)
            servo = EccentricBatteryServo(task.params, battery)
            # the rotation asked for from the steady spirals' turn at each rotation (omega3 is not
            # linear in gamma: the climb's 0.0030 rad/s per rad at 0 turns 0.0058 at 75 deg)
            steer = BatteryRollAutopilot(battery_gains(task, battery), max_roll=SEAWING_MAX_ROLL,
                                         curves=battery_curves(task, battery))
            # the hardest turn the rotation holds in the slower-turning phase (the climb's, at
            # SEAWING_MAX_ROLL): the turning circle the pursuit avoids
            r_max = min(steer.max_rate(p) for p in ("dive", "climb"))
            steer.law = HeadingLaw(max_rate=r_max)
        elif task.rudder_limit is None:
            steer = RollAutopilot(regulators)
        else:
            # a rudder vehicle (the Slocum) flies its glides as its pilots do: the battery's pitch
            # servo within the slide's travel (the LQR's pitch-over drives it into the stops)
            from movingmass.control.pitch import BatteryPitchServo
            from movingmass.scenario import slide_ranges_of
            servo = BatteryPitchServo(task.params, slide_ranges_of(task.model_name, task.params)[0])
            gains = rudder_gains(task, regulators, servo)
            # the hardest turn the rudder holds, in the slower-turning phase, with a 20 % margin
            r_max = 0.8 * min(abs(b) for b in gains.values()) * task.rudder_limit
            steer = {p: RudderAutopilot(Rudder(b, task.rudder_limit), HeadingLaw(max_rate=r_max))
                     for p, b in gains.items()}
        if r_max is not None:
            # the line of sight reaches beyond the turn this rate allows (radius V cos xi / r_max)
            lookahead = max(DEFAULT_LOOKAHEAD, LOOKAHEAD_PER_RADIUS * task.dive.speed * np.cos(task.dive.glide_angle) / r_max)
        # the pitch-over at a fraction of the old m0: ROGUE's regulators at 0.3; the battery servos
        # at the one that misses the band least (docs/tasks.md, "Roll against rudder")
        fraction = (0.3 if servo is None else SLOCUM_PITCH_FRACTION if task.rudder_limit is not None
                    else SEAWING_PITCH_FRACTION)
        # a rudder or a battery's rotation turns too wide for the line of sight to make the corners
        # (docs/tasks.md): steer for each waypoint, accounting for the turning circle
        margin = None if r_max is None else RUDDER_TURN_MARGIN
        self.pilot = WaypointPilot(PumpFirstInflection(regulators, depth_top=task.depth_top,
                                                       depth_bottom=task.depth_bottom, pitch_fraction=fraction),
                                   steer, lookahead=lookahead, correct_current=correct_current, turn_margin=margin,
                                   capture_radius=0.5 * task.arrival_radius, servo=servo,
                                   ground_course=mechanism)

    def __call__(self, time_step) -> np.ndarray:
        o = time_step.observation
        psi = float(np.arctan2(o["heading"][1], o["heading"][0]))
        u, rate, delta = self.pilot.command_from(float(o["depth"][0]), psi, o["leg"], float(o["cross_track"][0]),
                                                 o["current"], o["gravity"], o["body_rates"], o["body_velocity"],
                                                 o["mass_position"], o["mass_velocity"], o["engine_volume"],
                                                 target=o["target"])
        return np.append(u, rate) if delta is None else np.append(u, [rate, delta])


_RUDDER_GAINS: dict = {}
# The pump-first pitch-over of the rudder vehicle (the Slocum, its battery pitch servo): once m0
# is 0.3 of the old glide's.
SLOCUM_PITCH_FRACTION = 0.3
# The Seawing's (its eccentric battery servo): once m0 is this fraction of the old glide's.
SEAWING_PITCH_FRACTION = 0.6
# A rudder vehicle's waypoint pursuit: the turning circle it avoids, in turn radii at its largest
# turn rate (the heading loop's first-order approach turns less hard than r_max at first).
RUDDER_TURN_MARGIN = 1.2
# A rudder vehicle's look-ahead in turn radii at its largest turn rate.
LOOKAHEAD_PER_RADIUS = 1.5
# The deflection [rad] and the flight [s] of the steady turns rudder_gains measures (the last
# 10 s averaged: the turn has settled by then, the yaw lag being a few seconds).
RUDDER_PROBE = (0.1, 60.0)


def rudder_gains(task, regulators, servo=None) -> dict:
    """{phase: b [rad/s per rad]}: the steady turn rate per rudder angle of each glide, measured in
    MuJoCo (:func:`rudder_turns` at RUDDER_PROBE's deflection and flight); cached per vehicle,
    glide and servo."""
    key = (repr(task.params), repr(task.dive), repr(task.climb), None if servo is None else
           (servo.travel, servo.k_theta, servo.k_q, servo.k_phi, servo.k_p, servo.omega_n, servo.zeta, servo.tau_pump))
    if key not in _RUDDER_GAINS:
        _RUDDER_GAINS[key] = {p: t["gain"] for p, t in rudder_turns(task, regulators, servo).items()}
    return _RUDDER_GAINS[key]


def rudder_turns(task, regulators, servo=None, delta: float = RUDDER_PROBE[0], seconds: float = RUDDER_PROBE[1]) -> dict:
    """{phase: {"gain": b [rad/s per rad], "rate": d psi/dt [rad/s], "roll": phi [rad]}}: the steady
    turn of each glide with the rudder held at ``delta`` [rad] for ``seconds`` [s] (the last 10 s
    averaged: the turn has settled by then, the yaw lag being a few seconds), in MuJoCo (the
    task's vehicle and model with the plugin; the phase's LQR, or ``servo`` (a BatteryPitchServo)
    on its glide, flying). psi is the compass heading, phi = atan2(Gamma_2, Gamma_3) the roll
    (starboard down > 0)."""
    import mujoco

    from movingmass.control.heading import heading
    from movingmass.mujoco.layout import VehicleLayout
    from movingmass.mujoco.model import build_model
    from .glider import CONTROL_TIMESTEP, PHYSICS_TIMESTEP
    from movingmass.state import gravity_direction
    model = build_model(task.params, "plugin", model=task.model_name, timestep=PHYSICS_TIMESTEP, integrator="RK4")
    rudder = model.actuator("rudder").id
    n = int(round(CONTROL_TIMESTEP / PHYSICS_TIMESTEP))
    out = {}
    for phase, lqr in regulators.items():
        d = mujoco.MjData(model)
        lay = VehicleLayout(model)
        lay.set_state(d, lqr.glide.state(position=(0.0, 0.0, -50.0)))
        mujoco.mj_forward(model, d)
        psi, roll = [], []
        for _ in range(int(round(seconds / CONTROL_TIMESTEP))):
            s = lay.get_state(d)
            g = gravity_direction(np.asarray(s.quaternion, float))
            if servo is None:
                d.ctrl[lay.actuators], d.ctrl[lay.engine] = lqr.command(s)
            else:
                d.ctrl[lay.actuators], d.ctrl[lay.engine] = servo.command_from(
                    lqr.glide, g, s.angular_velocity, s.mass_position, s.mass_velocity, s.engine_volume)
            d.ctrl[rudder] = delta
            psi.append(float(heading(s.quaternion)))
            roll.append(float(np.arctan2(g[1], g[2])))
            for _ in range(n):
                mujoco.mj_step(model, d)
        psi = np.unwrap(psi)
        k = int(round(10.0 / CONTROL_TIMESTEP))
        rate = float((psi[-1] - psi[-1 - k]) / (k * CONTROL_TIMESTEP))
        out[phase] = {"gain": rate / delta, "rate": rate, "roll": float(np.mean(roll[-k:]))}
    return out


class BatteryHeadingPolicy:
    """Heading by battery rotation on a mechanism vehicle of glider/waypoint (models/seawing): the
    battery's slide flies the dive glide (:class:`movingmass.control.pitch.EccentricBatteryServo`)
    and its rotation holds the heading ``psi_desired`` [rad] (:class:`BatteryRollAutopilot` on the
    dive's d omega3 / d gamma from :func:`movingmass.control.heading.battery_turn_gain`). The dive
    only: no inflections (fly it in a band deep enough for the heading change). law: a HeadingLaw
    (default tau 20 s, max_rate 0.005 rad/s: gamma = 0.005 / 0.0067 = 43 deg, about the
    published spiral's 45 deg); max_roll [rad]. Action: (slide force, hinge torque, pump rate)."""

    def __init__(self, env, psi_desired: float, law=None, max_roll: float = np.radians(60.0)):
        from movingmass.control.heading import BatteryRollAutopilot, HeadingLaw
        from movingmass.control.pitch import EccentricBatteryServo
        from movingmass.mujoco.battery import model_battery
        task = env.task
        battery = model_battery(task.model_name)
        self.glide, self.psi_desired = task.dive, float(psi_desired)
        self.gain = battery_gains(task, battery)["dive"]
        self.autopilot = BatteryRollAutopilot({"dive": self.gain}, law or HeadingLaw(max_rate=SEAWING_MAX_RATE),
                                              max_roll=max_roll)
        self.servo = EccentricBatteryServo(task.params, battery)

    def __call__(self, time_step) -> np.ndarray:
        o = time_step.observation
        psi = float(np.arctan2(o["heading"][1], o["heading"][0]))
        gamma = self.autopilot.roll("dive", self.psi_desired, psi)
        u, rate = self.servo.command_from(self.glide, gamma, o["gravity"], o["body_rates"], o["mass_position"],
                                          o["mass_velocity"], o["engine_volume"])
        return np.append(u, rate)


# The Seawing's heading loop turns at most 0.005 rad/s: the battery rotated 43 deg in the dive (the
# published spiral's 45 deg, at which Zhang et al.'s Seawing turns 0.0039 rad/s at 0.49 m/s).
SEAWING_MAX_RATE = 0.005
# The waypoint pilot's largest battery rotation [rad] (the hinge travels +-90 deg, models/seawing):
# 75 deg, where the climb's steady spiral turns 0.0058 rad/s, a radius of 42 m at the glide's
# 0.246 m/s over the water, inside the task's 50 m track window (a 90 deg corner flown on a
# radius R passes R beyond the next leg's line); the dive's pitch there 40.7 deg, the climb's
# 38.5, the hull rolled 27 / 42 deg. SEAWING_TURN_ROLLS: the rotations of the steady-turn curve.
SEAWING_MAX_ROLL = np.radians(75.0)
SEAWING_TURN_ROLLS = np.radians([15.0, 30.0, 45.0, 60.0, 75.0])
_BATTERY_GAINS: dict = {}
_BATTERY_CURVES: dict = {}


def _per_glide(cache: dict, task, battery, turn) -> dict:
    """{phase: turn(slide [m], engine_volume [m^3])} for the task's dive and climb, the battery's
    slide position of each glide's mass position (its centre of mass less its offset); cached in
    ``cache`` per vehicle, battery and glides."""
    key = (repr(task.params), repr(battery), repr(task.dive), repr(task.climb))
    if key not in cache:
        cache[key] = {p: turn(float(g.mass_position[0] - battery.offset[0]), g.engine_volume)
                      for p, g in (("dive", task.dive), ("climb", task.climb))}
    return cache[key]


def battery_curves(task, battery) -> dict:
    """{phase: (SEAWING_TURN_ROLLS, omega3 (5,) [rad/s])}: the steady turn at each rotation of the
    task's dive and climb (:func:`movingmass.control.heading.battery_turn_curve`); cached."""
    from movingmass.control.heading import battery_turn_curve
    return _per_glide(_BATTERY_CURVES, task, battery, lambda slide, dv: (
        SEAWING_TURN_ROLLS, battery_turn_curve(task.params, battery, slide, dv, SEAWING_TURN_ROLLS)))


def battery_gains(task, battery) -> dict:
    """{phase: d omega3 / d gamma [rad/s per rad]} of the task's dive and climb glides with the
    eccentric ``battery`` (:func:`movingmass.control.heading.battery_turn_gain` at each glide's
    slide and engine volume: the Seawing's +0.0067 and +0.0030); cached per vehicle and glide."""
    from movingmass.control.heading import battery_turn_gain
    return _per_glide(_BATTERY_GAINS, task, battery, lambda slide, dv: battery_turn_gain(task.params, battery, slide, dv))


def battery_heading_change(turn: float, duration: float = 200.0, seed: int = 0, depth_bottom: float = 80.0):
    """The Seawing (glider/waypoint, vehicle="seawing") ordered ``turn`` [rad] off its start heading
    and flown for ``duration`` [s] on one dive (the band's bottom at ``depth_bottom`` [m], out of
    reach: no inflection) by :class:`BatteryHeadingPolicy`. Returns (t (n,) [s], heading error
    psi - psi_desired (n,) [rad], the policy)."""
    from movingmass import tasks
    from movingmass.control.heading import heading, wrap_angle
    env = tasks.load("glider/waypoint", task_kwargs={"vehicle": "seawing", "random": seed,
                                                     "time_limit": float(duration), "depth_bottom": float(depth_bottom)})
    ts = env.reset()
    psi_d = float(heading(env.physics.vehicle_state().quaternion)) + float(turn)
    policy = BatteryHeadingPolicy(env, psi_d)
    t, err = [], []
    while not ts.last():
        ts = env.step(policy(ts))
        h = ts.observation["heading"]
        t.append(float(env.physics.data.time))
        err.append(float(wrap_angle(np.arctan2(h[1], h[0]) - psi_d)))
    return np.array(t), np.array(err), policy


def battery_turn_probe(phase: str, roll: float, seconds: float = 240.0, settle: float = 80.0, seed: int = 0):
    """The Seawing (glider/waypoint, vehicle="seawing", seed ``seed``) flown onto its ``phase``
    glide ("dive" or "climb") from the task's start by :class:`EccentricBatteryServo` (the pump
    first, then the steady glide), the battery's rotation stepped from 0 to ``roll`` [rad] at
    ``settle`` [s] and held to ``seconds``: (t (n,) [s], heading psi (n,) [rad], unwrapped). The
    physics is stepped directly, past the task's depth window (a climb leaves it within a
    minute), every CONTROL_TIMESTEP: the turn a rotation holds in MuJoCo, against
    :func:`movingmass.control.heading.battery_turn_curve`."""
    from movingmass import tasks
    from movingmass.control.heading import heading
    from movingmass.control.pitch import EccentricBatteryServo
    from movingmass.mujoco.battery import model_battery
    from .glider import CONTROL_TIMESTEP, PHYSICS_TIMESTEP
    if phase not in ("dive", "climb"):
        raise ValueError(f"phase must be 'dive' or 'climb', got {phase!r}")
    env = tasks.load("glider/waypoint", task_kwargs={"vehicle": "seawing", "random": seed, "time_limit": float(seconds)})
    env.reset()
    ph, task = env.physics, env.task
    servo = EccentricBatteryServo(task.params, model_battery(task.model_name))
    glide = task.dive if phase == "dive" else task.climb
    n = int(round(CONTROL_TIMESTEP / PHYSICS_TIMESTEP))
    t, psi = [], []
    for _ in range(int(round(seconds / CONTROL_TIMESTEP))):
        o = task.get_observation(ph)
        u, rate = servo.command_from(glide, 0.0 if ph.data.time < settle else float(roll), o["gravity"],
                                     o["body_rates"], o["mass_position"], o["mass_velocity"], o["engine_volume"])
        task.before_step(np.append(u, rate), ph)
        ph.step(n)
        t.append(float(ph.data.time))
        psi.append(float(heading(ph.vehicle_state().quaternion)))
    return np.array(t), np.unwrap(psi)


def make_policy(name: str, env, seed: int = 0, damping=DEFAULT_DAMPING):
    """Policy ``name`` for environment ``env`` (its task's vehicle and bounds): one of POLICIES
    for the vehicle tasks, of GLIDER_POLICIES for the glider's sawtooth, of WAYPOINT_POLICIES for
    glider/waypoint."""
    from .glider import Sawtooth, Waypoint
    known = (WAYPOINT_POLICIES if isinstance(env.task, Waypoint) else
             GLIDER_POLICIES if isinstance(env.task, Sawtooth) else POLICIES)
    if name not in known:
        raise ValueError(f"unknown policy {name!r}; known: {list(known)}")
    if name == "random":
        return RandomPolicy(env.action_spec().maximum, seed)
    if name == "lqr":
        return SawtoothLQRPolicy(env.task)
    if name in ("pilot", "pilot_no_crab"):
        return WaypointPolicy(env.task, correct_current=name == "pilot")
    u_max = float(env.action_spec().maximum[0])
    params = env.task.params
    K = default_scenario().controller.K
    D = damping if name == "damping_injection" else (0.0, 0.0, 0.0)
    ranges = env.physics.vehicle.ranges
    half = np.minimum(-ranges[:, 0], ranges[:, 1])
    half = np.where(np.isfinite(half), half, env.physics.vehicle.semi_axes / np.sqrt(3.0))
    c = DEFAULT_RATE_DAMPING if name == "damping_injection" else 0.0
    return ShapedPolicy(K, D, params.moving_mass * params.gravity, DEFAULT_GAMMA, half, u_max, c)


def run_episode(env, policy) -> tuple[float, int]:
    """(undiscounted return, number of steps) of one episode from reset to its last step."""
    time_step = env.reset()
    total, steps = 0.0, 0
    while not time_step.last():
        time_step = env.step(policy(time_step))
        total += time_step.reward
        steps += 1
    return total, steps


def record_episode(env, policy, progress=None):
    """One episode from reset, recorded at every control step: (t (T,) [s], states (a State of
    (T, ...) arrays, from env.physics.vehicle_state()), actions (T - 1, n), rewards (T - 1,),
    observations (a list of T dicts)). progress: a tqdm-compatible meter, in control steps."""
    from movingmass._progress import meter
    from movingmass.state import stack_states
    bar = meter(progress)
    bar.reset(total=int(np.ceil(env._step_limit)))
    time_step = env.reset()
    t, states, actions, rewards, observations = [], [], [], [], []
    while True:
        t.append(float(env.physics.data.time))
        states.append(env.physics.vehicle_state())
        observations.append(time_step.observation)
        if time_step.last():
            break
        action = np.asarray(policy(time_step), dtype=float)
        time_step = env.step(action)
        actions.append(action)
        rewards.append(time_step.reward)
        bar.update(1)
    return np.array(t), stack_states(states), np.array(actions), np.array(rewards), observations


def evaluate(task: str, policy: str, seeds, time_limit=None, hydro=None):
    """(returns, lengths), each (len(seeds),), of ``policy`` on ``task``; a fresh env per seed."""
    from . import load
    out = []
    for seed in seeds:
        kwargs = {"random": int(seed), "hydro": hydro}
        if time_limit is not None:
            kwargs["time_limit"] = time_limit
        env = load(task, task_kwargs=kwargs)
        out.append(run_episode(env, make_policy(policy, env, seed=int(seed))))
    returns, lengths = zip(*out)
    return np.array(returns), np.array(lengths)


def _episode_steps(task: str, time_limit=None) -> int:
    """Control steps of a full episode of ``task`` (its default length unless overridden)."""
    from . import load
    env = load(task, task_kwargs={"random": 0} if time_limit is None else
               {"random": 0, "time_limit": time_limit})
    return int(np.ceil(env._step_limit))   # dm_control stops once the step count reaches it


def _control_timestep(task: str) -> float:
    from . import CONTROL_TIMESTEP, GLIDER_TASKS, glider
    return glider.CONTROL_TIMESTEP if task in GLIDER_TASKS else CONTROL_TIMESTEP


def main(argv=None) -> int:
    from movingmass._progress import bar

    from . import ALL_TASKS, GLIDER_TASKS
    parser = argparse.ArgumentParser(prog="python -m movingmass.tasks.baselines",
                                     description="Mean returns of the baseline policies per task.")
    parser.add_argument("--seeds", type=int, default=10, help="number of seeds (0..N-1)")
    parser.add_argument("--tasks", nargs="+", default=list(ALL_TASKS), choices=list(ALL_TASKS + GLIDER_TASKS),
                        help="tasks (default: the vehicle domain's; sawtooth: the glider's)")
    parser.add_argument("--time-limit", type=float, default=None, help="override each task's episode length [s]")
    parser.add_argument("--hydro", default=None, help="hydrodynamics backend passed to build_model")
    parser.add_argument("--json", action="store_true", help="print JSON instead of a Markdown table")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds must be at least 1, got {args.seeds}")
    seeds = range(args.seeds)
    results = {}
    policies = {t: WAYPOINT_POLICIES if t == "waypoint" else GLIDER_POLICIES if t in GLIDER_TASKS else POLICIES
                for t in args.tasks}
    # a bar on a terminal only (redirected into a log, it would be a line per redraw)
    with bar("episodes", None, unit="episode", total=sum(map(len, policies.values())) * args.seeds,
             leave=True) as meter_:
        for task in args.tasks:
            for policy in policies[task]:
                returns, lengths = [], []
                for seed in seeds:
                    r, n = evaluate(task, policy, [seed], args.time_limit, args.hydro)
                    returns.append(r[0])
                    lengths.append(n[0])
                    meter_.update()
                r, n = np.array(returns), np.array(lengths)
                # a reward per step is at most 1: no return exceeds the episode's step count
                steps = _episode_steps(task, args.time_limit)
                results[(task, policy)] = {"mean": float(r.mean()), "std": float(r.std()),
                                           "min": float(r.min()), "max": float(r.max()),
                                           "band": [float(max(0.0, r.mean() - 4 * r.std())),
                                                    float(min(steps, r.mean() + 4 * r.std()))],
                                           "mean_steps": float(n.mean())}
    if args.json:
        print(json.dumps({f"{t}/{p}": v for (t, p), v in results.items()}, indent=2))
        return 0
    steps = ", ".join(f"{t}: {_control_timestep(t)} s" for t in args.tasks)
    print(f"Returns over seeds 0..{args.seeds - 1} (one step = {steps}; reward per step in [0, 1])\n")
    print("| task | policy | mean | std | min | max | band (mean +- 4 std) | mean steps |")
    print("|---|---|---|---|---|---|---|---|")
    for (t, p), v in results.items():
        print(f"| {t} | {p} | {v['mean']:.1f} | {v['std']:.1f} | {v['min']:.1f} | {v['max']:.1f} "
              f"| {v['band'][0]:.1f} - {v['band'][1]:.1f} | {v['mean_steps']:.0f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
