"""dm_control domain ``glider``: ROGUE (Leonard & Graver 2001) flying a sawtooth, in the suite's style.

>>> from movingmass import tasks
>>> env = tasks.load("sawtooth", task_kwargs={"random": 0})      # or tasks.load("glider/sawtooth")
>>> time_step = env.reset()

The physics is the glider's MuJoCo model (``models/glider/``, built from
``renders/scenarios/rogue_glide.json``'s vehicle: plugin or callback hydrodynamics, lift/drag, the
buoyancy engine). One task:

* ``sawtooth`` -- dive to ``depth_bottom``, pump, climb to ``depth_top``, repeat: the mission
  commands the dive glide until the depth passes ``depth_bottom`` and the climb glide until it
  passes ``depth_top`` (the phase is part of the observation); the reward is for flying the
  commanded glide path (its glide angle and speed) and for staying in the depth band.

Action: (u_x, u_y, u_z, pump_rate): the force on the moving mass [N] (body axes, bounded by
:func:`movingmass.control.laws.actuator_force_limit`, 2 mbar g) and the engine's pump rate [m^3/s]
(bounded by its max_rate; MuJoCo's integrator actuator stops the volume at the stroke's ends).
Observations are fixed-size float arrays with finite bounds (:data:`OBSERVATION_BOUNDS`; a state
outside them ends the episode), and :meth:`Sawtooth.flat_observation` /
:meth:`Sawtooth.flat_observation_spec` give one float32 vector, for Gymnasium-style wrappers.
An episode also terminates (discount 0) when the mass would leave the hull, as in ``vehicle``.
"""

from __future__ import annotations

import collections
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
from dm_control.rl import control  # noqa: E402
from movingmass.tasks import _base as base  # noqa: E402  (not dm_control.suite: it loads every domain)
from dm_control.utils import containers, rewards  # noqa: E402
from dm_env import specs  # noqa: E402

from movingmass._paths import data_dir
from movingmass.analysis.glide import SteadyGlide, glide_quaternion, steady_glide
from movingmass.control.laws import actuator_force_limit
from movingmass.params import VehicleParams
from movingmass.state import State, pitch_from_gravity

from . import vehicle
from .vehicle import Physics as VehiclePhysics

__all__ = ["SUITE", "GliderPhysics", "Sawtooth", "sawtooth", "rogue", "mission_glides",
           "OBSERVATION_BOUNDS", "CONTROL_TIMESTEP", "PHYSICS_TIMESTEP", "DEFAULT_MISSION",
           "Waypoint", "waypoint", "WAYPOINT_MISSION", "WAYPOINT_OBSERVATION_BOUNDS", "TRACK_WINDOW",
           "MAX_CURRENT", "slocum", "seawing", "VEHICLES", "WAYPOINT_ROUTES", "route_waypoints"]

SUITE = containers.TaggedTasks()

# RK4 at 5 ms as the vehicle tasks (tests/test_glider_task.py checks it against the reference);
# one action every 50 ms (20 Hz): the LQR baseline's sampled loop is stable up to 65 ms (its
# spectral radius at 50 ms is 0.987, the slowest mode's exp(-0.26 x 0.05)).
PHYSICS_TIMESTEP = 0.005
CONTROL_TIMESTEP = 0.05
# The mission: Leonard & Graver's 30 deg glides, here at 0.2 m/s (net buoyancy +-0.157 kg, so
# each switch pumps 3.15e-4 m^3: 31.5 s at the engine's 1e-5 m^3/s), switching at 2 m and 5 m;
# r_p3 = 4 cm. One cycle takes ~110 s; the default episode, 400 s, flies 3.5 of them.
DEFAULT_MISSION = {"glide_angle": np.radians(30.0), "speed": 0.2, "mass_z": 0.04,
                   "depth_top": 2.0, "depth_bottom": 5.0}
_TIME_LIMIT = 400.0
# How far past the switching depths the band of the reward reaches [m] (a switch overshoots by
# ~0.2 m: the glider keeps sinking while the pump turns it around), and where the episode ends.
BAND_MARGIN = 1.0
WINDOW = 10.0

# Observation name -> (size, low, high): finite bounds, each a hard limit of the model or a
# ceiling that a step cannot cross unnoticed (the episode ends once an observation is outside:
# docs/tasks.md). depth's are relative to the band: see Sawtooth.observation_bounds. The mass's
# speed: from rest across the x slide (2 x 0.138 m) under the largest force plus its weight,
# 3 mbar g, it reaches sqrt(2 x 3 g x 0.277 m) = 4.0 m/s (4.4 with the hull's recoil); the
# hull's rates and speed from that recoil: ~5 rad/s, ~1 m/s.
OBSERVATION_BOUNDS = collections.OrderedDict([
    ("depth", (1, None, None)),              # [m], [depth_top - WINDOW, depth_bottom + WINDOW]
    ("gravity", (3, -1.0, 1.0)),             # Gamma, body axes (a unit vector)
    ("body_rates", (3, -10.0, 10.0)),        # Omega [rad/s]
    ("body_velocity", (3, -3.0, 3.0)),       # v [m/s], relative to the water
    ("mass_position", (3, None, None)),      # r [m]: within the hull's semi-axes
    ("mass_velocity", (3, -5.0, 5.0)),       # r-dot [m/s]
    ("engine_volume", (1, None, None)),      # dV [m^3]: the engine's stroke
    ("command", (3, None, None)),            # (phase -1 dive / +1 climb, glide angle [rad], speed [m/s])
])


def rogue() -> VehicleParams:
    """ROGUE's parameters: the vehicle of renders/scenarios/rogue_glide.json."""
    from movingmass.scenario import load_scenario
    return load_scenario(data_dir("scenarios") / "rogue_glide.json").vehicle


def slocum() -> VehicleParams:
    """The Slocum G2 of renders/scenarios/slocum_g2.json (models/slocum/, its rudder in the MJCF),
    made incompressible in water of uniform density: the glide regulators linearize the reduced
    equations, whose buoyancy must not depend on the depth (the hull's 5e-10 1/Pa changes m0 by
    0.6 g over the band's 3 m)."""
    import dataclasses

    from movingmass.scenario import load_scenario
    p = load_scenario(data_dir("scenarios") / "slocum_g2.json").vehicle
    return dataclasses.replace(p, compressibility=0.0, density_profile=None)


def seawing() -> VehicleParams:
    """The Seawing of renders/scenarios/seawing_spiral.json (models/seawing/: the eccentric battery
    that slides along and rotates about the long axis, Zhang et al. 2013)."""
    from movingmass.analysis.seawing import seawing as scenario
    return scenario()[0]


# The vehicles of the glider tasks: name -> (parameters, models/ folder, mission glides
# (glide_angle [rad], speed [m/s], mass_z [m])). The Slocum flies its usual 26 deg at 0.3 m/s with
# the battery 3 cm below the axis (models/slocum's home; with the hull's CG 2.97 mm below the CB
# the first moment M3 = 0.451 kg m that comet's pitch relation fits, which also restores its roll).
VEHICLES = {"rogue": (rogue, "glider", (DEFAULT_MISSION["glide_angle"], DEFAULT_MISSION["speed"], DEFAULT_MISSION["mass_z"])),
            "slocum": (slocum, "slocum", (np.radians(26.0), 0.3, 0.03)),
            # The Seawing's 35 deg glides (its published spiral's pitch) at 0.3 m/s (net buoyancy
            # +-0.119 kg, within the engine's +-0.51 kg), the battery unrotated: its centre of mass
            # R = 14 mm below the axis, the slide at 0.4217 m (dive) and 0.3821 m (climb).
            "seawing": (seawing, "seawing", (np.radians(35.0), 0.3, 0.014))}


def mission_glides(params: VehicleParams, glide_angle: float, speed: float, mass_z: float) -> tuple[SteadyGlide, SteadyGlide]:
    """(dive, climb): the steady glides at -glide_angle and +glide_angle [rad], speed [m/s], r_p3."""
    if not 0 < glide_angle < np.pi / 2:
        raise ValueError(f"glide_angle must be in (0, pi/2) rad (the dive flies its negative), got {glide_angle!r}")
    return (steady_glide(params, -glide_angle, speed, mass_z), steady_glide(params, glide_angle, speed, mass_z))


class GliderPhysics(VehiclePhysics):
    """The vehicle accessors plus the glider's (MuJoCo's z-up world, depth positive down)."""

    def depth(self) -> float:
        """Depth of the hull's origin [m]: -z."""
        return float(-self.data.qpos[self.vehicle.qpos_free[2]])

    def pitch(self) -> float:
        """Pitch theta [rad], nose up positive: asin(-Gamma_1)."""
        return float(pitch_from_gravity(self.gravity_direction()))

    def roll(self) -> float:
        """Roll [rad], starboard down positive: atan2(Gamma_2, Gamma_3)."""
        g = self.gravity_direction()
        return float(np.arctan2(g[1], g[2]))

    def speed(self) -> float:
        """|v| [m/s] relative to the water."""
        return float(np.linalg.norm(self.water_velocity()))

    def water_velocity(self, state: State | None = None, rotation: np.ndarray | None = None) -> np.ndarray:
        """v - R^T c (3,) [m/s], body axes: the velocity relative to the water in the current c
        (opt.wind; the body velocity itself when there is none). ``state`` (the vehicle_state)
        and ``rotation`` (vehicle.rotation) of this physics, when the caller has them already
        (an observation), are not computed again."""
        v = (state or self.vehicle_state()).velocity
        wind = self.model.opt.wind
        if not np.any(wind):
            return v
        R = self.vehicle.rotation(self.data.ptr) if rotation is None else rotation
        return v - R.T @ wind

    def glide_angle(self) -> float:
        """Glide-path angle xi [rad] of the world velocity, climbing positive (nan at rest)."""
        v = self.vehicle.world_velocity(self.data.ptr)
        return float(np.arctan2(v[2], np.hypot(v[0], v[1]))) if np.any(v) else float("nan")

    def angle_of_attack(self) -> float:
        """alpha = atan2(v3, v1) [rad] (body axes)."""
        v = self.body_velocity()
        return float(np.arctan2(v[2], v[0]))

    def engine_volume(self) -> float:
        """The engine's volume change dV [m^3] (the act of actuator ``pump``)."""
        return float(self.data.act[self.vehicle.engine_act])

    def net_buoyancy(self, params: VehicleParams) -> float:
        """m0 = m0(dV = 0) - rho dV [kg], positive heavy."""
        return float(params.net_buoyancy - params.fluid_density * self.engine_volume())

    def set_pump_rate(self, rate: float) -> None:
        """ctrl of the pump [m^3/s] (MuJoCo clamps it to +-max_rate)."""
        self.data.ctrl[self.vehicle.engine] = rate


class Sawtooth(base.Task):
    """The sawtooth mission between ``depth_top`` and ``depth_bottom`` [m] (see the module doc).

    params: the glider (default :func:`rogue`); glide_angle [rad], speed [m/s], mass_z [m]: the
    commanded glides (+-glide_angle, from :func:`mission_glides`); random: seed or RandomState.
    Each episode starts in the dive at depth_top on the dive glide, perturbed (seeded): pitch
    U(+-3 deg), speed U(+-10 %), the mass U(+-2 mm) per axis, the engine U(+-3e-5 m^3).
    """

    OBSERVATIONS = OBSERVATION_BOUNDS   # name -> (size, low, high), in the observation's order

    def __init__(self, params: VehicleParams | None = None, glide_angle: float = DEFAULT_MISSION["glide_angle"],
                 speed: float = DEFAULT_MISSION["speed"], mass_z: float = DEFAULT_MISSION["mass_z"],
                 depth_top: float = DEFAULT_MISSION["depth_top"], depth_bottom: float = DEFAULT_MISSION["depth_bottom"],
                 random=None):
        self._params = params or rogue()
        if self._params.buoyancy_engine is None:
            raise ValueError("the sawtooth task needs a vehicle with a buoyancy engine (vehicle.buoyancy_engine)")
        top, bottom = float(depth_top), float(depth_bottom)
        if not (np.isfinite(top) and np.isfinite(bottom) and 0.0 <= top < bottom):
            raise ValueError(f"need 0 <= depth_top < depth_bottom [m], got {depth_top!r}, {depth_bottom!r}")
        self.dive, self.climb = mission_glides(self._params, glide_angle, speed, mass_z)
        self.depth_top, self.depth_bottom = top, bottom
        self._u_max = actuator_force_limit(self._params)
        self._rate_max = self._params.buoyancy_engine.max_rate
        self._action_max = np.array([self._u_max] * 3 + [self._rate_max])
        self._phase = "dive"
        self.switch_times: list[float] = []
        self._obs, self._obs_key = None, None
        self._bounds = self.observation_bounds()
        # the same, concatenated in the observation's order (outside_bounds compares them at once)
        self._flat_bounds = tuple(np.concatenate([b[i].reshape(-1) for b in self._bounds.values()]) for i in (0, 1))
        super().__init__(random=random)

    @property
    def params(self) -> VehicleParams:
        return self._params

    @property
    def phase(self) -> str:
        """"dive" or "climb": the commanded glide."""
        return self._phase

    @property
    def commanded(self) -> SteadyGlide:
        """The glide of the current phase."""
        return self.dive if self._phase == "dive" else self.climb

    # ----- specs -------------------------------------------------------------------------------
    def action_spec(self, physics):
        return specs.BoundedArray((4,), np.float64, -self._action_max, self._action_max,
                                  name="u_int_and_pump_rate")

    def observation_bounds(self) -> collections.OrderedDict:
        """name -> (low (n,), high (n,)) of every observation (:data:`OBSERVATION_BOUNDS`)."""
        lo, hi = self._params.buoyancy_engine.volume_range
        semi = np.asarray(self._params.semi_axes, dtype=float)
        v_max = OBSERVATION_BOUNDS["body_velocity"][2]
        special = {"depth": ([self.depth_top - WINDOW], [self.depth_bottom + WINDOW]),
                   "mass_position": (-semi, semi), "engine_volume": ([lo], [hi]),
                   "command": ([-1.0, -np.pi / 2, 0.0], [1.0, np.pi / 2, v_max])}
        out = collections.OrderedDict()
        for name, (n, low, high) in OBSERVATION_BOUNDS.items():
            low, high = special[name] if low is None else (np.full(n, low), np.full(n, high))
            out[name] = (np.asarray(low, dtype=float), np.asarray(high, dtype=float))
        return out

    def observation_spec(self, physics):
        return collections.OrderedDict(
            (name, specs.BoundedArray(low.shape, np.float64, low, high, name=name))
            for name, (low, high) in self._bounds.items())

    def flat_observation_spec(self) -> specs.BoundedArray:
        """One float32 vector: the observations in :attr:`OBSERVATIONS` order ((20,) for the
        sawtooth, :data:`OBSERVATION_BOUNDS`; (26,) for the waypoint task)."""
        bounds = self.observation_bounds().values()
        low = np.concatenate([b[0] for b in bounds]).astype(np.float32)
        high = np.concatenate([b[1] for b in bounds]).astype(np.float32)
        return specs.BoundedArray(low.shape, np.float32, low, high, name="observation")

    @classmethod
    def flat_observation(cls, observation) -> np.ndarray:
        """The observation dict as one float32 vector (:meth:`flat_observation_spec`)."""
        return np.concatenate([np.asarray(observation[k], dtype=np.float32).reshape(-1)
                               for k in cls.OBSERVATIONS]).astype(np.float32)

    # ----- episode -----------------------------------------------------------------------------
    def initial_state(self) -> State:
        rnd = self.random
        g = self.dive
        s = g.state(position=(0.0, 0.0, -self.depth_top))
        return s._replace(quaternion=glide_quaternion(g.pitch + rnd.uniform(-1, 1) * np.radians(3.0)),
                          velocity=s.velocity * (1.0 + rnd.uniform(-0.1, 0.1)),
                          mass_position=s.mass_position + rnd.uniform(-0.002, 0.002, 3),
                          engine_volume=np.float64(g.engine_volume + rnd.uniform(-3e-5, 3e-5)))

    def initialize_episode(self, physics):
        self._phase = "dive"
        self.switch_times = []
        physics.set_vehicle_state(self.initial_state())
        super().initialize_episode(physics)

    def before_step(self, action, physics):
        a = np.clip(np.asarray(action, dtype=float), -self._action_max, self._action_max)
        physics.set_internal_force(a[:3])
        physics.set_pump_rate(a[3])

    def after_step(self, physics):
        depth = physics.depth()
        if self._phase == "dive" and depth > self.depth_bottom:
            self._phase = "climb"
            self.switch_times.append(float(physics.data.time))
        elif self._phase == "climb" and depth < self.depth_top:
            self._phase = "dive"
            self.switch_times.append(float(physics.data.time))

    def get_observation(self, physics):
        return collections.OrderedDict((k, v.copy()) for k, v in self._observation(physics).items())

    def _observation(self, physics) -> collections.OrderedDict:
        """The observation of the physics' state, computed once per state (the termination reads
        it too): the cached dict itself (get_observation hands out copies), and its values
        concatenated, self._obs_flat."""
        key = (physics.data.time, physics.data.qpos.tobytes(), physics.data.qvel.tobytes(),
               physics.data.act.tobytes(), self._phase)
        if self._obs is not None and self._obs_key == key:   # reward, termination, observation
            return self._obs
        s = physics.vehicle_state()
        g = self.commanded
        obs = collections.OrderedDict()
        obs["depth"] = -s.position[2:3]
        obs["gravity"] = physics.gravity_direction()
        obs["body_rates"] = s.angular_velocity
        obs["body_velocity"] = s.velocity
        obs["mass_position"] = s.mass_position
        obs["mass_velocity"] = s.mass_velocity
        obs["engine_volume"] = np.array([float(s.engine_volume)])
        obs["command"] = np.array([-1.0 if self._phase == "dive" else 1.0, g.glide_angle, g.speed])
        self._obs, self._obs_key = obs, key
        self._obs_flat = np.concatenate([obs[k].reshape(-1) for k in self._bounds])
        return obs

    def outside_bounds(self, physics) -> bool:
        """True when an observation leaves its bounds (the glider tumbles or leaves its window):
        one comparison of them all, concatenated, with the bounds concatenated once (nan is
        inside, as an element-wise comparison has it)."""
        self._observation(physics)   # computes (or keeps) self._obs and self._obs_flat
        lo, hi = self._flat_bounds
        obs = self._obs_flat
        return bool((obs < lo).any() or (obs > hi).any())

    def get_termination(self, physics):
        if physics.mass_leaving_hull() or self.outside_bounds(physics):
            return 0.0
        return None

    def get_reward(self, physics):
        """band x (1 + path) / 2: band is 1 within BAND_MARGIN of the switching depths (0.1 a
        metre further), path the product of the glide angle's (1 within 2 deg of the command,
        0.1 at 15 deg) and the speed's (1 within 0.02 m/s, 0.1 at 0.1 m/s) tolerances."""
        g = self.commanded
        band = rewards.tolerance(physics.depth(), bounds=(self.depth_top - BAND_MARGIN, self.depth_bottom + BAND_MARGIN),
                                 margin=1.0, value_at_margin=0.1, sigmoid="gaussian")
        xi = physics.glide_angle()
        angle = 0.0 if not np.isfinite(xi) else rewards.tolerance(
            xi - g.glide_angle, bounds=(-np.radians(2.0), np.radians(2.0)), margin=np.radians(13.0),
            value_at_margin=0.1, sigmoid="gaussian")
        speed = rewards.tolerance(physics.speed() - g.speed, bounds=(-0.02, 0.02), margin=0.08,
                                  value_at_margin=0.1, sigmoid="gaussian")
        return float(band * (1.0 + angle * speed) / 2.0)


def make_physics(params: VehicleParams | None = None, hydro: str | None = None, model: str = "glider") -> GliderPhysics:
    """The glider's scene (models/<model>/scene.xml, default models/glider/) as a GliderPhysics
    (see :func:`movingmass.tasks.vehicle.make_physics`), RK4 at PHYSICS_TIMESTEP."""
    from movingmass.mujoco.model import reads_mechanism
    return vehicle.make_physics(params or rogue(), hydro, model=model, physics_class=GliderPhysics,
                                timestep=PHYSICS_TIMESTEP, mechanism=reads_mechanism(model))


@SUITE.add("benchmarking")
def sawtooth(time_limit=None, random=None, params=None, hydro=None, environment_kwargs=None, **task_kwargs):
    """Dive, pump, climb, repeat between two depths, on the commanded glide path."""
    return _environment(Sawtooth, _TIME_LIMIT, time_limit, random, params, hydro, environment_kwargs, task_kwargs)


def _environment(task_class, default_limit, time_limit, random, params, hydro, environment_kwargs, task_kwargs,
                 model: str = "glider"):
    """control.Environment of a glider task (ROGUE by default), one action per CONTROL_TIMESTEP."""
    params = params or rogue()
    physics = make_physics(params, hydro, model)
    task = task_class(params=params, random=random, **task_kwargs)
    environment_kwargs = dict(environment_kwargs or {})
    environment_kwargs.setdefault("control_timestep", CONTROL_TIMESTEP)
    limit = default_limit if time_limit is None else time_limit
    return control.Environment(physics, task, time_limit=limit, **environment_kwargs)


# ----- glider/waypoint ---------------------------------------------------------------------------
# The route: from the start at the origin (at depth_top) to three waypoints, world (x, y) [m]
# (MuJoCo's z-up world: x north, y west), a leg north, a leg west of the same length and the leg
# home; the current 0.05 m/s toward -y (east: across the first leg, along the second); a waypoint
# is reached within 3 m. The route's size is the vehicle's (WAYPOINT_ROUTES).
WAYPOINT_MISSION = {"current": (0.0, -0.05), "arrival_radius": 3.0}


def route_waypoints(leg: float) -> tuple:
    """The route's waypoints ((x, y), ...) [m] for legs of ``leg`` [m]: north, west, home."""
    leg = float(leg)
    return ((leg, 0.0), (leg, leg), (0.0, 0.0))


# Each vehicle's default route (one source of truth; docs/tasks.md, "Domain glider, task
# waypoint"): vehicle -> (leg [m], episode time limit [s]). A real glider's legs are km long
# against its tens of metres of turn radius; here the legs are about three of the vehicle's turn
# radii R = U / r_max (its heading loop's hardest turn), so that every corner is flown as the
# same mission whatever the vehicle: ROGUE's R 8.7 m (roll, 0.02 rad/s at 0.173 m/s), 30 m legs
# in 1000 s (the route takes ~950 s); the Slocum's R 15.5 m (rudder, 0.0174 rad/s at 0.27 m/s,
# calibrated on comet's turns; docs/tasks.md, "Roll against rudder"), 50 m legs (3.2 R) in 1500 s
# (the route takes 868 s; its 100 m legs of before were 3 R of the 34 m it had uncalibrated); the
# Seawing's R 42 m (battery roll: its slower phase, the climb, turns 0.0058 rad/s
# at its 75 deg rotation, at 0.246 m/s), 150 m legs (3.6 R; on 126 m, 3 R, its last corner
# comes within 1.7 m of the 50 m track window) in 3600 s (the route takes 3412 s; the flight
# commands record at most 3600 s). A task's explicit waypoints= and the factory's time_limit= win.
WAYPOINT_ROUTES = {"rogue": (30.0, 1000.0),
                   "slocum": (50.0, 1500.0),
                   "seawing": (150.0, 3600.0)}
WAYPOINT_MISSION["waypoints"] = route_waypoints(WAYPOINT_ROUTES["rogue"][0])   # Waypoint's default: ROGUE's
# How far the glider may stray from its leg [m] before the episode ends (the observation bound).
TRACK_WINDOW = 50.0
# A current faster than this [m/s] is refused: the glider (0.17 m/s over the water) could not
# hold a course across it.
MAX_CURRENT = 0.15

WAYPOINT_OBSERVATION_BOUNDS = collections.OrderedDict(
    [(k, v) for k, v in OBSERVATION_BOUNDS.items() if k != "command"] + [
        ("heading", (2, -1.0, 1.0)),         # (cos psi, sin psi): the long axis's compass angle
        ("target", (2, None, None)),         # target waypoint - position, world (x, y) [m]
        ("leg", (2, -1.0, 1.0)),             # the leg's unit direction, world (x, y)
        ("cross_track", (1, -TRACK_WINDOW, TRACK_WINDOW)),   # [m], positive to starboard of the leg
        ("current", (2, -MAX_CURRENT, MAX_CURRENT)),         # world (x, y) [m/s]
    ])


class Waypoint(Sawtooth):
    """Sawtooth flight along a route of waypoints through a uniform current (docs/tasks.md).

    waypoints ((x, y), ...) [m], world frame, at least one (default ROGUE's route; the factory
    :func:`waypoint` gives each vehicle its own, :data:`WAYPOINT_ROUTES`); current (2,) or (3,) [m/s], world
    (horizontal: a vertical part is refused; MuJoCo's opt.wind, as a scenario's
    environment.current); arrival_radius [m]: a waypoint is reached within this horizontal
    distance, and the next becomes the target; the other arguments as :class:`Sawtooth` (the
    glides and the band; the glider chooses its own inflections: the task commands none).
    The episode starts at the origin on the dive glide at depth_top (perturbed as the sawtooth
    task's) headed within U(+-30 deg) of the first waypoint, and ends (discount 0) once the last
    waypoint is reached, or as Sawtooth's when the mass would leave the hull or an observation
    leaves its bounds (the depth window, TRACK_WINDOW off the leg).

    rudder_limit [rad]: the vehicle's rudder deflection bound (its servo's ctrlrange), or None
    without a rudder; with one, the action has a fifth component, the rudder angle [rad] (the
    ctrl of the position servo "rudder"). The factory sets it from the model.

    Attributes: ``target_index``, ``arrival_times`` [s] (one per waypoint reached),
    :meth:`cross_track` [m].
    """

    OBSERVATIONS = WAYPOINT_OBSERVATION_BOUNDS

    def __init__(self, params: VehicleParams | None = None, waypoints=WAYPOINT_MISSION["waypoints"],
                 current=WAYPOINT_MISSION["current"], arrival_radius: float = WAYPOINT_MISSION["arrival_radius"],
                 rudder_limit: float | None = None, model_name: str = "glider", random=None, **sawtooth_kwargs):
        self.model_name = str(model_name)   # the models/ folder of the physics (a baseline builds its own)
        if rudder_limit is not None and not (np.isfinite(rudder_limit) and 0 < rudder_limit < np.pi / 2):
            raise ValueError(f"rudder_limit must be in (0, pi/2) rad or None, got {rudder_limit!r}")
        self.rudder_limit = None if rudder_limit is None else float(rudder_limit)
        pts = np.asarray(waypoints, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 1 or not np.all(np.isfinite(pts)):
            raise ValueError(f"waypoints must be one or more finite (x, y) pairs [m], got {waypoints!r}")
        c = np.asarray(current, dtype=float).reshape(-1)
        if c.shape not in ((2,), (3,)) or not np.all(np.isfinite(c)) or (c.size == 3 and c[2] != 0):
            raise ValueError(f"current must be a finite horizontal (x, y) or (x, y, 0) [m/s], got {current!r}")
        if np.hypot(c[0], c[1]) > MAX_CURRENT:
            raise ValueError(f"current must be at most {MAX_CURRENT} m/s (the glider could not hold a "
                             f"course across it), got {np.hypot(c[0], c[1]):.3g} m/s")
        radius = float(arrival_radius)
        if not (np.isfinite(radius) and radius > 0):
            raise ValueError(f"arrival_radius must be a positive distance [m], got {arrival_radius!r}")
        legs = np.diff(np.vstack([np.zeros(2), pts]), axis=0)
        if np.any(np.hypot(legs[:, 0], legs[:, 1]) <= radius):
            raise ValueError("each waypoint must lie farther than arrival_radius from the one before "
                             "(the first from the start at the origin)")
        self.waypoints, self.current, self.arrival_radius = pts, np.array([c[0], c[1], 0.0]), radius
        self._starts = np.vstack([np.zeros(2), pts[:-1]])   # each leg's start
        # the length of the route after each waypoint [m] (to_go's sum, computed once)
        self._rest = [np.hypot(r[:, 0], r[:, 1]).sum() for r in (np.diff(pts[i:], axis=0) for i in range(len(pts)))]
        self._extent = float(np.abs(pts).max()) + TRACK_WINDOW
        self.target_index = 0
        self.arrival_times: list[float] = []
        super().__init__(params=params, random=random, **sawtooth_kwargs)
        self._speed = self.dive.speed * np.cos(self.dive.glide_angle)   # over the water [m/s]
        if self.rudder_limit is not None:
            self._action_max = np.append(self._action_max, self.rudder_limit)

    # ----- the route ---------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        """Every waypoint reached."""
        return self.target_index >= len(self.waypoints)

    def leg(self) -> tuple[np.ndarray, np.ndarray]:
        """(start (2,), end (2,)) [m] of the leg flown (the last one once done)."""
        i = min(self.target_index, len(self.waypoints) - 1)
        return self._starts[i], self.waypoints[i]

    def cross_track(self, position) -> float:
        """Signed distance [m] of the horizontal position from the leg's line, start to target,
        positive to starboard of it (seen from above, facing along the leg)."""
        a, b = self.leg()
        d = (b - a) / np.linalg.norm(b - a)
        p = np.asarray(position, dtype=float)[:2] - a
        return float(p[0] * d[1] - p[1] * d[0])   # p . (d_y, -d_x)

    def to_go(self, position) -> float:
        """Distance [m] left along the route: to the target, then the remaining legs."""
        p = np.asarray(position, dtype=float)[:2]
        i = self.target_index
        if i >= len(self.waypoints):
            return 0.0
        return float(np.linalg.norm(self.waypoints[i] - p) + self._rest[i])

    # ----- specs -------------------------------------------------------------------------------
    def observation_bounds(self) -> collections.OrderedDict:
        """name -> (low, high) of every observation (:data:`WAYPOINT_OBSERVATION_BOUNDS`)."""
        base_bounds = super().observation_bounds()
        out = collections.OrderedDict()
        for name, (n, low, high) in WAYPOINT_OBSERVATION_BOUNDS.items():
            if name in base_bounds:
                out[name] = base_bounds[name]
            elif low is None:   # target: within the route's extent and the track window
                out[name] = (np.full(n, -2 * self._extent), np.full(n, 2 * self._extent))
            else:
                out[name] = (np.full(n, float(low)), np.full(n, float(high)))
        return out

    def drives(self, physics) -> tuple | None:
        """A vehicle read by its mechanism (models/seawing): ((actuator ids (k,), low (k,), high
        (k,)) of its moving body's actuators, in its joints' order (read from the model: no fixed
        names); None for today's point mass on three slides (cached per model)."""
        mech = physics.vehicle.mechanism
        if mech is None:
            return None
        cached = getattr(self, "_drives", None)
        if cached is not None and cached[0] is physics.model.ptr:
            return cached[1]
        if len(mech.moving) != 1:
            raise ValueError(f"the waypoint task flies one moving internal body; this vehicle's are "
                             f"{[b.name for b in mech.moving]}")
        body = mech.moving[0]
        acts = [a for j in body.joints for a in body.actuators if a.joint == j.name]
        ids = np.array([a.id for a in acts], dtype=int)
        low = np.array([a.ctrlrange[0] for a in acts], dtype=float)
        high = np.array([a.ctrlrange[1] for a in acts], dtype=float)
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
            raise ValueError(f"the actuators of {body.name!r} must have a finite ctrlrange (the action's bounds)")
        rate = self._rate_max
        self._drives = (physics.model.ptr, (ids, low, high), (np.append(low, -rate), np.append(high, rate)))
        return self._drives[1]

    def _bounds_of(self, physics) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of the action (the drives' ctrlranges and the pump's rate, cached with them)."""
        drives = self.drives(physics)
        if drives is None:
            return -self._action_max, self._action_max
        return self._drives[2]

    def action_spec(self, physics):
        if self.drives(physics) is not None:
            low, high = self._bounds_of(physics)
            return specs.BoundedArray(low.shape, np.float64, low, high, name="drives_and_pump_rate")
        if self.rudder_limit is None:
            return super().action_spec(physics)
        return specs.BoundedArray((5,), np.float64, -self._action_max, self._action_max,
                                  name="u_int_pump_rate_and_rudder")

    def before_step(self, action, physics):
        drives = self.drives(physics)
        if drives is not None:   # the mechanism's own actuators, then the pump
            low, high = self._bounds_of(physics)
            a = np.clip(np.asarray(action, dtype=float), low, high)
            physics.data.ctrl[drives[0]] = a[:-1]
            physics.set_pump_rate(a[-1])
            return
        a = np.clip(np.asarray(action, dtype=float), -self._action_max, self._action_max)
        physics.set_internal_force(a[:3])
        physics.set_pump_rate(a[3])
        if self.rudder_limit is not None:
            physics.data.ctrl[physics.model.name2id("rudder", "actuator")] = a[4]

    # ----- episode -----------------------------------------------------------------------------
    def initial_state(self) -> State:
        from movingmass.reference.water import from_water_frame
        s = super().initial_state()   # the perturbed dive at depth_top, heading 0
        bearing = float(np.arctan2(-self.waypoints[0, 1], self.waypoints[0, 0]))
        psi = bearing + self.random.uniform(-1, 1) * np.radians(30.0)
        yaw = np.array([np.cos(-psi / 2), 0.0, 0.0, np.sin(-psi / 2)])   # -psi about the up axis
        from movingmass._linalg import quat_mul
        s = s._replace(quaternion=quat_mul(yaw, s.quaternion))
        self._initial = from_water_frame(s, 0.0, self.current)   # on the glide relative to the water
        return self._initial

    def initialize_episode(self, physics):
        physics.model.opt.wind[:] = self.current
        self.target_index = 0
        self.arrival_times = []
        self._to_go = self.to_go(np.zeros(2))
        self._progress = 0.0
        super().initialize_episode(physics)
        mech = physics.vehicle.mechanism
        if mech is not None:
            # A mechanism's joints placed so that its centre of mass is nearest the State's (least
            # squares: the start's +-2 mm per axis is off the Seawing battery's circle about the
            # axis, by at most 2 sqrt(2) mm across it; 3 mm is refused as unreachable).
            from movingmass.mujoco.simulate import place_point_mass
            self.drives(physics)   # refuses several moving bodies
            s = self._initial
            place_point_mass(physics.model.ptr, physics.data.ptr, physics.vehicle, mech.moving[0].id,
                             s.mass_position, s.mass_velocity, tol=3e-3)
            physics.forward()

    def after_step(self, physics):
        super().after_step(physics)   # the band's crossings (Sawtooth.switch_times), informative only
        p = physics.data.qpos[physics.vehicle.qpos_free[:2]]
        while not self.done and np.hypot(*(self.waypoints[self.target_index] - p)) <= self.arrival_radius:
            self.target_index += 1
            self.arrival_times.append(float(physics.data.time))
        to_go = self.to_go(p)
        self._progress = self._to_go - to_go
        self._to_go = to_go

    def _observation(self, physics) -> collections.OrderedDict:
        key = (physics.data.time, physics.data.qpos.tobytes(), physics.data.qvel.tobytes(),
               physics.data.act.tobytes(), self.target_index)
        if self._obs is not None and self._obs_key == key:
            return self._obs
        from movingmass.control.heading import heading
        s = physics.vehicle_state()
        R = physics.vehicle.rotation(physics.data.ptr)
        psi = float(heading(s.quaternion))
        a, b = self.leg()
        obs = collections.OrderedDict()
        obs["depth"] = -s.position[2:3]
        obs["gravity"] = -R[2]   # physics.gravity_direction()
        obs["body_rates"] = s.angular_velocity
        obs["body_velocity"] = physics.water_velocity(s, R)
        obs["mass_position"] = s.mass_position
        obs["mass_velocity"] = s.mass_velocity
        obs["engine_volume"] = np.array([float(s.engine_volume)])
        obs["heading"] = np.array([np.cos(psi), np.sin(psi)])
        obs["target"] = b - s.position[:2]
        obs["leg"] = (b - a) / np.linalg.norm(b - a)
        obs["cross_track"] = np.array([self.cross_track(s.position)])
        obs["current"] = self.current[:2].copy()
        self._obs, self._obs_key = obs, key
        self._obs_flat = np.concatenate([obs[k].reshape(-1) for k in self._bounds])
        return obs

    def get_termination(self, physics):
        if self.done or physics.mass_leaving_hull() or self.outside_bounds(physics):
            return 0.0
        return None

    def get_reward(self, physics):
        """band x progress x (1 + track) / 2, in [0, 1]: band as the sawtooth's; progress the
        distance made good along the route this step over what the glide makes in still water
        (V cos xi x the control step), clipped to [0, 1]; track 1 within 2 m of the leg, 0.1 at
        12 m (gaussian)."""
        band = rewards.tolerance(physics.depth(), bounds=(self.depth_top - BAND_MARGIN, self.depth_bottom + BAND_MARGIN),
                                 margin=1.0, value_at_margin=0.1, sigmoid="gaussian")
        progress = float(np.clip(self._progress / (self._speed * CONTROL_TIMESTEP), 0.0, 1.0))
        track = rewards.tolerance(self.cross_track(physics.data.qpos[physics.vehicle.qpos_free[:2]]),
                                  bounds=(-2.0, 2.0), margin=10.0, value_at_margin=0.1, sigmoid="gaussian")
        return float(band * progress * (1.0 + track) / 2.0)


@SUITE.add("benchmarking")
def waypoint(time_limit=None, random=None, params=None, hydro=None, environment_kwargs=None, **task_kwargs):
    """Sawtooth to a route of waypoints through a uniform current.

    vehicle: "rogue" (default: turns by rolling, its lateral mass slide), "slocum" (turns by
    its rudder, a fifth action) or "seawing" (turns by rotating its eccentric battery; the action
    is its mechanism's actuators and the pump: :meth:`Waypoint.drives`); params overrides the vehicle's parameters, the task's glides
    default to the vehicle's mission (:data:`VEHICLES`), its waypoints and the episode's
    time_limit [s] to the vehicle's route (:data:`WAYPOINT_ROUTES`: legs of about three turn
    radii); an explicit ``waypoints=`` or ``time_limit=`` wins."""
    task_kwargs = dict(task_kwargs)
    name = task_kwargs.pop("vehicle", "rogue")
    if name not in VEHICLES:
        raise ValueError(f"vehicle must be one of {tuple(VEHICLES)}, got {name!r}")
    make_params, model, (angle, speed, mass_z) = VEHICLES[name]
    for key, value in (("glide_angle", angle), ("speed", speed), ("mass_z", mass_z)):
        task_kwargs.setdefault(key, value)
    if model != "glider":
        from movingmass.mujoco.model import build_model
        probe = build_model(params or make_params(), "none", model=model)
        task_kwargs.setdefault("rudder_limit", float(probe.actuator("rudder").ctrlrange[1])
                               if "rudder" in [probe.actuator(i).name for i in range(probe.nu)] else None)
    task_kwargs["model_name"] = model
    leg, limit = WAYPOINT_ROUTES[name]
    task_kwargs.setdefault("waypoints", route_waypoints(leg))
    return _environment(Waypoint, limit, time_limit, random, params or make_params(), hydro,
                        environment_kwargs, task_kwargs, model=model)
