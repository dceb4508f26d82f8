"""dm_control domain ``vehicle``: the moving-mass underwater vehicle, in the suite's style.

The physics is the project's MuJoCo model (``movingmass.mujoco.model.build_model``: the shared scene
with its cameras, hydrodynamics from the native plugin or the Python callback). Actions are the
internal force u_int on the moving mass [N], body axes, bounded per axis by
:func:`actuator_force_limit`. Three tasks:

* ``descent``  -- hold steady long-axis descent from a perturbed start (tilt <= 10 deg);
* ``recover``  -- return to long-axis descent from a tilt of 60-90 deg;
* ``reorient`` -- bring the long axis, from rest, to a commanded direction 20-60 deg off vertical.

Every episode starts with the total linear momentum the task can live with: straight down with
the magnitude of steady descent at ``speed`` (descent, recover), or zero (reorient). Linear
momentum is conserved in the world (the paper's model has no drag), so this choice decides which
steady motions are reachable at all; see docs/tasks.md.
An episode terminates (discount 0) when the mass would leave the hull: it reaches an end stop of
its sliders (the model's ranges are the largest box inside the hull ellipsoid) or the ellipsoid.
"""

from __future__ import annotations

import collections
import math
import operator
import os

# dm_control picks its rendering backend when first imported: offscreen EGL (works on CPU-only
# machines, no display) unless the user chose another, so physics.render() works headless.
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from absl import logging  # noqa: E402
from dm_control import mujoco as dm_mujoco  # noqa: E402
from dm_control.mujoco import engine as dm_engine  # noqa: E402
from dm_control.rl import control  # noqa: E402
from movingmass.tasks import _base as base  # noqa: E402  (not dm_control.suite: it loads every domain)
from dm_control.utils import containers, rewards  # noqa: E402
from dm_env import specs  # noqa: E402

from movingmass._linalg import matvec, quat_mul, quat_to_mat
from movingmass.control.laws import DOWN_QUATERNION, actuator_force_limit
from movingmass.state import State
from movingmass.params import VehicleParams
from movingmass.scenario import DEFAULT_GAMMA, DEFAULT_SPEED
from movingmass.mujoco.layout import VehicleLayout

__all__ = ["SUITE", "TASKS", "TIME_LIMIT", "Physics", "Descent", "Recover", "Reorient", "actuator_force_limit",
           "descent", "recover", "reorient", "CONTROL_TIMESTEP", "PHYSICS_TIMESTEP"]

SUITE = containers.TaggedTasks()

# RK4 at 5 ms: the fastest closed-loop motion (the mass on a 1500 N/m spring, 10 kg) has
# omega dt ~ 0.06 rad, so RK4's local error ~ (omega dt)^5 / 120 ~ 1e-8 per step;
# tests/test_tasks.py checks the task physics against the DOP853 reference.
PHYSICS_TIMESTEP = 0.005
CONTROL_TIMESTEP = 0.02  # 50 Hz: a small embedded controller's rate; 4 physics steps per action
TIME_LIMIT = {"descent": 20.0, "recover": 30.0, "reorient": 20.0}
_E3 = np.array([0.0, 0.0, 1.0])


_RK4 = mujoco.mjtIntegrator.mjINT_RK4.value
_WARNING_NAMES = list(mujoco.mjtWarning.__members__)


class Physics(dm_mujoco.Physics):
    """Physics with named accessors of the vehicle (all vectors in hull body axes unless said)."""

    def _reload_from_data(self, data):
        super()._reload_from_data(data)
        # The raw MuJoCo objects and the views the step path reads and writes (the buffers of
        # an MjData never move; a reload makes new ones, hence here).
        self._m, self._d = self.model.ptr, data.ptr
        self._qpos, self._qvel, self._ctrl = self._d.qpos, self._d.qvel, self._d.ctrl
        self._warmstart = self._d.qacc_warmstart
        self._vehicle_index = None

    def step(self, nstep: int = 1) -> None:
        """dm_control's Physics.step: the same calls (RK4: mj_step, then mj_step1 with
        legacy_step) and the same PhysicsError (or logged warning) when MuJoCo raised a new
        warning, without its context manager and array copies (a few us of a ~60 us control
        step); other integrators take dm_control's own path."""
        m, d, warnings = self._m, self._d, self._warnings
        if self.legacy_step and m.opt.integrator != _RK4:
            return super().step(nstep)
        before = warnings.tobytes()
        mujoco.mj_step(m, d, nstep)
        if self.legacy_step:
            mujoco.mj_step1(m, d)
        if warnings.tobytes() != before:   # counts only grow: a change is a new warning
            new = warnings > np.frombuffer(before, dtype=warnings.dtype)
            message = dm_engine._INVALID_PHYSICS_STATE.format(
                warning_names=", ".join(np.compress(new, _WARNING_NAMES)))
            if self._warnings_cause_exception:
                raise control.PhysicsError(message)
            logging.warn(message)

    @property
    def vehicle(self) -> VehicleLayout:
        """Addresses of the hull and mass in this model (cached)."""
        index = getattr(self, "_vehicle_index", None)
        if index is None:
            index = VehicleLayout(self.model.ptr)
            self._vehicle_index = index
        return index

    @property
    def rows(self) -> "ScalarLayout":
        """The vehicle's addresses and hull as Python numbers, for the scalar step path (cached)."""
        rows = getattr(self, "_rows", None)
        if rows is None or rows.source is not self.vehicle:
            rows = self._rows = ScalarLayout(self.vehicle)
        return rows

    def gravity_direction(self) -> np.ndarray:
        """Gamma = R^T (0, 0, -1): the direction of gravity in body axes, (3,) unit vector."""
        return self.vehicle.gravity_direction(self.data.ptr)

    def long_axis(self) -> np.ndarray:
        """World direction of the hull's long (body 3-) axis, (3,) unit vector."""
        return self.vehicle.rotation(self.data.ptr)[:, 2].copy()

    def tilt(self) -> float:
        """Angle between the long axis and straight down [rad], in [0, pi]."""
        return float(np.arccos(np.clip(self.gravity_direction()[2], -1.0, 1.0)))

    def body_rates(self) -> np.ndarray:
        """Angular velocity Omega [rad/s], (3,)."""
        return self.vehicle.get_state(self.data.ptr).angular_velocity

    def body_velocity(self) -> np.ndarray:
        """Velocity v of the body origin [m/s], (3,)."""
        return self.vehicle.get_state(self.data.ptr).velocity

    def mass_position(self) -> np.ndarray:
        """Moving-mass position r_mbar [m], (3,)."""
        return self.vehicle.get_state(self.data.ptr).mass_position

    def mass_velocity(self) -> np.ndarray:
        """Moving-mass velocity relative to the hull r_mbar-dot [m/s], (3,)."""
        return self.vehicle.get_state(self.data.ptr).mass_velocity

    def descent_speed(self) -> float:
        """Downward world speed of the body origin [m/s] (negative when rising)."""
        return float(-self.vehicle.world_velocity(self.data.ptr)[2])

    def hull_fill(self) -> float:
        """sum (r_i / a_i)^2 of the mass about the hull ellipsoid: >= 1 means outside the hull."""
        return self.vehicle.hull_fill(self.data.ptr)

    def mass_leaving_hull(self) -> bool:
        """True when the mass reaches a slider end stop (the edge of the hull's usable interior)
        or lies outside the hull ellipsoid."""
        return self.vehicle.leaving_hull(self.data.ptr)

    def vehicle_state(self) -> State:
        """The full physical State (position, quaternion, rates, velocity, mass)."""
        return self.vehicle.get_state(self.data.ptr)

    def set_vehicle_state(self, state: State) -> None:
        """Write a State into qpos/qvel and recompute derived quantities."""
        self.vehicle.set_state(self.data.ptr, state)
        self.forward()

    def set_internal_force(self, u) -> None:
        """Set the actuators so that the internal force on the mass is u [N], (3,)."""
        self.vehicle.set_force(self.data.ptr, u)


class ScalarLayout:
    """A VehicleLayout's addresses and hull as Python ints and floats, for the scalar path of
    :class:`_VehicleTask` (:meth:`_VehicleTask.row_outputs`), which reads a state as two lists.

    ranges (3, 2), semi_axes (3,), centre (3,) override the layout's hull (a vehicle of a vector
    env with different hulls), as in :meth:`VehicleLayout.leaving_hull_of`.
    """

    __slots__ = ("source", "quat", "omega", "velocity", "slide_q", "slide_v", "actuators", "low", "high",
                 "centre", "semi_axes", "slide_q_of", "slide_v_of", "hull")

    END_STOP_TOLERANCE = 1e-3   # [m]: VehicleLayout.at_end_stop_of's default, as leaving_hull_of uses it

    def __init__(self, layout: VehicleLayout, ranges=None, semi_axes=None, centre=None):
        self.source = layout
        q, v = int(layout.qpos_free[0]), int(layout.dof_free[0])
        self.quat = slice(q + 3, q + 7)
        self.velocity, self.omega = slice(v, v + 3), slice(v + 3, v + 6)
        self.slide_q = [int(i) for i in layout.qpos_slide]
        self.slide_v = [int(i) for i in layout.dof_slide]
        self.actuators = [int(i) for i in layout.actuators]
        lim = np.asarray(layout.ranges if ranges is None else ranges, dtype=float)
        tol = self.END_STOP_TOLERANCE
        # the thresholds at_end_stop_of compares with: the same sums, so the same floats
        self.low = (lim[:, 0] + tol).tolist()
        self.high = (lim[:, 1] - tol).tolist()
        self.centre = np.asarray(layout.centre if centre is None else centre, dtype=float).tolist()
        self.semi_axes = np.asarray(layout.semi_axes if semi_axes is None else semi_axes, dtype=float).tolist()
        self.slide_q_of, self.slide_v_of = operator.itemgetter(*self.slide_q), operator.itemgetter(*self.slide_v)
        self.hull = (*self.low, *self.high, *self.centre, *self.semi_axes)


# Constants of rewards.tolerance(..., value_at_margin=0.1, sigmoid="gaussian"), computed by its
# own expression, for the scalar path.
_GAUSSIAN_SCALE = float(np.sqrt(-2 * np.log(0.1)))


def _gaussian_tolerance(x: float, lower: float, upper: float, margin: float) -> float:
    """rewards.tolerance(x, bounds=(lower, upper), margin, value_at_margin=0.1, sigmoid="gaussian")
    of a float, in its order of operations (x ** 2 of an array is x * x)."""
    if lower <= x <= upper:
        return 1.0
    t = ((lower - x) if x < lower else (x - upper)) / margin * _GAUSSIAN_SCALE
    return math.exp(-0.5 * (t * t))


def _gaussian_tolerance_of_nonnegative(x: np.ndarray, upper: float, margin: float) -> np.ndarray:
    """_gaussian_tolerance(x, 0, upper, margin) of an array x >= 0 (or nan) (angles, norms)."""
    t = (x - upper) / margin * _GAUSSIAN_SCALE
    return np.where(x <= upper, 1.0, np.exp(-0.5 * (t * t)))


def _acos_clipped_array(c: np.ndarray) -> np.ndarray:
    return np.arccos(np.clip(c, -1.0, 1.0))


# quat_to_mat's entries as base + coef (q_a q_b + sign q_c q_d), q = (w, x, y, z) = 0..3, row-major
_R_A1, _R_A2 = np.array([2, 1, 1, 1, 1, 2, 1, 2, 1]), np.array([2, 2, 3, 2, 1, 3, 3, 3, 1])
_R_B1, _R_B2 = np.array([3, 0, 0, 0, 3, 0, 0, 0, 2]), np.array([3, 3, 2, 3, 3, 1, 2, 1, 2])
_R_SIGN = np.array([1.0, -1.0, 1.0, 1.0, 1.0, -1.0, -1.0, 1.0, 1.0])
_R_BASE = np.array([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])
_R_COEF = np.array([-2.0, 2.0, 2.0, 2.0, -2.0, 2.0, 2.0, 2.0, -2.0])


def _acos_clipped(c: float) -> float:
    """np.arccos(np.clip(c, -1, 1)) of a float (nan stays nan)."""
    return math.acos(-1.0 if c < -1.0 else 1.0 if c > 1.0 else c)


# ----- initial states -----------------------------------------------------------------------
def _axis_angle(axis, angle) -> np.ndarray:
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def tilted_quaternion(tilt: float, azimuth: float, roll: float) -> np.ndarray:
    """Hull orientation with the long axis ``tilt`` [rad] off straight down, leaning toward the
    world azimuth ``azimuth`` [rad], rolled by ``roll`` [rad] about the long axis. (4,) (w,x,y,z)."""
    q_roll = _axis_angle(_E3, roll)                       # body frame, first
    horizontal = np.array([-np.sin(azimuth), np.cos(azimuth), 0.0])
    # Rotating "down" (0,0,-1) about h = (-sin az, cos az, 0) by -tilt leans it toward az.
    q_tilt = _axis_angle(horizontal, -tilt)
    return quat_mul(q_tilt, quat_mul(DOWN_QUATERNION, q_roll))


def velocity_for_momentum(params: VehicleParams, quaternion, omega, r, rdot, momentum_world) -> np.ndarray:
    """Body velocity v (3,) [m/s] that gives total linear momentum ``momentum_world`` [kg m/s].

    Uses Case 2's P = M_2(r)[3:6] (Omega, v, r_mbar-dot) (rows of the linear momentum).
    """
    rot = quat_to_mat(np.asarray(quaternion, dtype=float))
    m2 = params.M2(np.asarray(r, dtype=float))[3:6]
    rhs = rot.T @ np.asarray(momentum_world, dtype=float) - m2[:, :3] @ omega - m2[:, 6:] @ rdot
    return np.linalg.solve(m2[:, 3:6], rhs)


def descent_momentum(params: VehicleParams, speed: float, gamma: float) -> np.ndarray:
    """World linear momentum (3,) [kg m/s] of the steady descent (9) at ``speed``, mass at gamma e3."""
    eta = np.concatenate([np.zeros(3), speed * _E3, np.zeros(3)])
    p_body = params.M2(gamma * _E3)[3:6] @ eta
    return quat_to_mat(DOWN_QUATERNION) @ p_body


# ----- tasks --------------------------------------------------------------------------------
class _VehicleTask(base.Task):
    """Common parts: action = u_int, observations, termination when the mass leaves the hull."""

    def __init__(self, params: VehicleParams | None = None, speed: float = DEFAULT_SPEED,
                 gamma: float = DEFAULT_GAMMA, random=None):
        self._params = params or VehicleParams()
        if not np.isfinite(speed) or speed < 0:
            raise ValueError(f"speed must be a non-negative descent speed [m/s], got {speed!r}")
        if not 0 < gamma < self._params.semi_axes[2]:
            raise ValueError(f"gamma must lie inside the hull, 0 < gamma < {self._params.semi_axes[2]} m, "
                             f"got {gamma!r}")
        self._speed = float(speed)
        self._gamma = float(gamma)
        self._u_max = actuator_force_limit(self._params)
        super().__init__(random=random)

    @property
    def params(self) -> VehicleParams:
        return self._params

    def action_spec(self, physics):
        bound = np.full(3, self._u_max)
        return specs.BoundedArray((3,), np.float64, -bound, bound, name="u_int")

    def before_step(self, action, physics):
        u = self._u_max
        if type(action) is np.ndarray and action.shape == (3,) and action.dtype == np.float64:
            # the fast path of the usual action: the same numbers as np.clip, on floats
            ctrl, (i, j, k) = physics._ctrl, physics.rows.actuators
            a0, a1, a2 = action.tolist()
            ctrl[i], ctrl[j], ctrl[k] = min(max(a0, -u), u), min(max(a1, -u), u), min(max(a2, -u), u)
        else:
            physics.set_internal_force(np.clip(action, -u, u))
        # Start the constraint solver cold, as mujoco.rollout starts every row: a control step is
        # then a function of the MuJoCo state (mjSTATE_FULLPHYSICS) and the action alone, and
        # movingmass.envs' vector env reproduces it bit for bit. Only the sliders' end stops and
        # the seabed make constraints; with none active the warm-start is not read at all.
        physics._warmstart.fill(0.0)

    def initialize_episode(self, physics):
        physics.set_vehicle_state(self.initial_state())
        super().initialize_episode(physics)

    def initial_state(self) -> State:  # pragma: no cover - abstract
        raise NotImplementedError

    def _state(self, quaternion, omega, r, rdot, momentum) -> State:
        v = velocity_for_momentum(self._params, quaternion, omega, r, rdot, momentum)
        return State(np.zeros(3), quaternion, omega, v, r, rdot)

    # ----- one formula for one Physics and for a batch of states ----------------------------
    # Observation, reward and termination are functions of qpos, qvel (and the episode's goal)
    # with a leading batch axis (B, ...). get_observation / get_reward / get_termination pass
    # this Physics as a batch of one; the vector env (movingmass.envs) passes N rollout states;
    # so the two give bit-identical numbers. A batch of one rather than 1-D arrays because
    # numpy's float64 *scalar* x ** 2 differs from the array square x * x in the last bit for a
    # few inputs in a thousand, and rewards.tolerance squares a scalar when given one.
    def goal(self) -> np.ndarray:
        """This episode's goal as a vector, (k,): empty here (descent, recover have none)."""
        return np.zeros(0)

    @staticmethod
    def batch_rotation(layout: VehicleLayout, qpos) -> np.ndarray:
        """R (B, 3, 3), hull body to world, of qpos (B, nq): pass it as ``rot`` to the batched
        functions below to compute it once for all of them."""
        return quat_to_mat(qpos[..., layout.qpos_free[3:]])

    @classmethod
    def batch_observation(cls, layout: VehicleLayout, qpos, qvel, goal, rot=None) -> collections.OrderedDict:
        """Observations (name -> (B, 3)) of states qpos (B, nq), qvel (B, nv); goal (B, k)."""
        rot = cls.batch_rotation(layout, qpos) if rot is None else rot
        rot_t = np.swapaxes(rot, -1, -2)
        obs = collections.OrderedDict()
        obs["gravity"] = -rot[..., 2, :]
        obs["body_rates"] = qvel[..., layout.dof_free[3:]].copy()
        obs["body_velocity"] = matvec(rot_t, qvel[..., layout.dof_free[:3]])
        obs["mass_position"], obs["mass_velocity"] = layout.mass_of(qpos, qvel)   # the layout reads the mechanism
        return obs

    @classmethod
    def batch_reward(cls, layout: VehicleLayout, qpos, qvel, goal, rot=None) -> np.ndarray:  # pragma: no cover
        """Reward (B,) of states qpos (B, nq), qvel (B, nv) with goals (B, k)."""
        raise NotImplementedError

    @staticmethod
    def batch_termination(layout: VehicleLayout, qpos, ranges=None, semi_axes=None, centre=None) -> np.ndarray:
        """(B,) bool: the episode ends (discount 0) because the mass would leave the hull.

        ranges (B, 3, 2), semi_axes (B, 3), centre (B, 3) override the layout's numbers for a
        batch of different hulls.
        """
        return layout.leaving_hull_of(qpos, ranges, semi_axes, centre)

    def _one(self, batch_fn, physics):
        d = physics.data
        return batch_fn(physics.vehicle, d.qpos[None], d.qvel[None], self.goal()[None])

    def get_observation(self, physics):
        return collections.OrderedDict((k, v[0]) for k, v in self._one(self.batch_observation, physics).items())

    def get_reward(self, physics):
        return float(self._one(self.batch_reward, physics)[0])

    def get_termination(self, physics):
        if self.batch_termination(physics.vehicle, physics.data.qpos[None])[0]:
            return 0.0
        return None

    # ----- the same on Python floats, for one state: the step's fast path ---------------------
    # One read of qpos and qvel per control step, then scalar arithmetic in the batched
    # functions' order of operations (their sums run left to right over the last axis), instead
    # of ~100 numpy calls on a batch of one (~0.3 ms against ~60 us of physics:
    # docs/benchmarks.md, issue 19 target 1). tests/test_tasks.py holds it to the batched
    # functions over whole episodes. A task opts in by writing the twins of what it writes in
    # batched form (_row_reward and _fast_reward with batch_reward, the _extra_observation pair
    # with batch_observation); one that rewrites a batched function without them (or rewrites the
    # rotation or termination, which the fast paths spell out) steps on the batched functions.
    fused_outputs = False   # no reward here yet

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        own, fused = vars(cls), cls.fused_outputs
        if "batch_reward" in own:
            fused = "_row_reward" in own and "_fast_reward" in own
        if "batch_observation" in own:
            fused = fused and "_row_extra_observation" in own and "_fast_extra_observation" in own
        if "batch_termination" in own or "batch_rotation" in own:
            fused = False
        cls.fused_outputs = fused

    def step_outputs(self, physics):
        """(reward, observation (n,) flat, termination None | 0.0) of this Physics' state: the
        values of get_reward, get_observation (concatenated) and get_termination."""
        row = self.row_outputs(physics.rows, physics._qpos.tolist(), physics._qvel.tolist(), self._goal_list())
        if row is None:   # a zero or non-finite quaternion: the batched path's nan semantics
            obs = np.concatenate(list(self.get_observation(physics).values()))
            return self.get_reward(physics), obs, self.get_termination(physics)
        obs, reward, leaving = row
        return reward, np.array(obs), (0.0 if leaving else None)

    def _goal_list(self) -> list:
        return []

    @classmethod
    def row_outputs(cls, rows: ScalarLayout, qpos: list, qvel: list, goal: list):
        """(observation: list of n floats, reward: float, terminated: bool) of one state (qpos,
        qvel as lists, goal as a list of k floats); the batched functions' numbers, or None when
        the quaternion is zero or not finite (use those functions then)."""
        w, x, y, z = qpos[rows.quat]
        n = math.sqrt(w * w + x * x + y * y + z * z)
        if not 0.0 < n < math.inf:
            return None
        w, x, y, z = w / n, x / n, y / n, z / n
        # quat_to_mat's nine expressions, each product computed once (the same floats)
        xx, yy, zz, xy, xz, yz, wx, wy, wz = x * x, y * y, z * z, x * y, x * z, y * z, w * x, w * y, w * z
        rot = ((1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)),
               (2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)),
               (2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)))
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rot
        u0, u1, u2 = qvel[rows.velocity]
        omega = qvel[rows.omega]
        m0, m1, m2 = rows.slide_q_of(qpos)
        obs = [-r20, -r21, -r22, *omega,
               r00 * u0 + r10 * u1 + r20 * u2, r01 * u0 + r11 * u1 + r21 * u2, r02 * u0 + r12 * u1 + r22 * u2,
               m0, m1, m2, *rows.slide_v_of(qvel)]
        cls._row_extra_observation(rot, goal, obs)
        # leaving_hull_of: an end stop within its tolerance, or sum ((r - c) / a)^2 >= 1 (numpy's
        # sum from the first term: t0^2 + t1^2 + t2^2, left to right)
        lo0, lo1, lo2, hi0, hi1, hi2, c0, c1, c2, a0, a1, a2 = rows.hull
        t0, t1, t2 = (m0 - c0) / a0, (m1 - c1) / a1, (m2 - c2) / a2
        leaving = (m0 <= lo0 or m1 <= lo1 or m2 <= lo2 or m0 >= hi0 or m1 >= hi1 or m2 >= hi2
                   or t0 * t0 + t1 * t1 + t2 * t2 >= 1.0)
        return obs, cls._row_reward(rot, omega, goal), leaving

    @staticmethod
    def _row_extra_observation(rot, goal, obs) -> None:
        """Append the task's observations after the common five (none here)."""

    # ----- and on a batch, in the same order of operations: the vector env's fast path -------
    @staticmethod
    def gather_columns(rows: ScalarLayout, qpos_start: int, qvel_start: int) -> np.ndarray:
        """(16,) indices, into a state vector holding qpos from ``qpos_start`` and qvel from
        ``qvel_start``, of what :meth:`fast_batch_outputs` reads: q (4), the world velocity (3),
        Omega (3), r_mbar (3), r_mbar-dot (3)."""
        return np.r_[qpos_start + np.arange(rows.quat.start, rows.quat.stop),
                     qvel_start + np.arange(rows.velocity.start, rows.omega.stop),
                     qpos_start + np.array(rows.slide_q), qvel_start + np.array(rows.slide_v)]

    @classmethod
    def fast_batch_outputs(cls, x, goal, low, high, centre, semi_axes):
        """(observations (B, n), rewards (B,), terminated (B,) bool) of states gathered as x (B, 16)
        (:meth:`gather_columns`), goals (B, k), end-stop thresholds low, high (B, 3) (the ranges
        -+ ScalarLayout.END_STOP_TOLERANCE), hulls centre, semi_axes (B, 3): :meth:`row_outputs`
        on every row, each float computed by the same operations in the same order (so the same
        numbers), in a fixed number of numpy calls whatever B. Zero or non-finite quaternions give nan rows
        (use the batched functions there)."""
        q = x[:, 0:4]
        q2 = q * q
        q = q / np.sqrt(q2[:, 0] + q2[:, 1] + q2[:, 2] + q2[:, 3])[:, None]
        # R (B, 9), row-major: base + coef * (q_a q_b + sign q_c q_d), quat_to_mat's nine
        # expressions (a - b is a + (-b), 1 - 2 s is 1 + (-2) s, exactly)
        rot = _R_BASE + _R_COEF * (q[:, _R_A1] * q[:, _R_A2] + _R_SIGN * (q[:, _R_B1] * q[:, _R_B2]))
        r0, r1, r2 = rot[:, 0:3], rot[:, 3:6], rot[:, 6:9]
        v = x[:, 4:7]
        body_velocity = r0 * v[:, 0:1] + r1 * v[:, 1:2] + r2 * v[:, 2:3]
        parts = [-r2, x[:, 7:10], body_velocity, x[:, 10:16]]
        parts += cls._fast_extra_observation(r0, r1, r2, goal)
        obs = np.concatenate(parts, axis=1)
        omega = x[:, 7:10]
        swing = _gaussian_tolerance_of_nonnegative(np.sqrt(omega[:, 0] * omega[:, 0] + omega[:, 1] * omega[:, 1]),
                                                   0.01, 0.2)
        reward = cls._fast_reward(rot, goal) * (1.0 + swing) / 2.0
        r = x[:, 10:13]
        t = (r - centre) / semi_axes
        t = t * t
        leaving = (r <= low).any(axis=1) | (r >= high).any(axis=1) | (t[:, 0] + t[:, 1] + t[:, 2] >= 1.0)
        return obs, reward, leaving

    @staticmethod
    def _fast_extra_observation(r0, r1, r2, goal) -> list:
        return []

    @classmethod
    def _fast_reward(cls, rot, goal) -> np.ndarray:  # pragma: no cover - abstract
        """The task's factor before (1 + swing) / 2, (B,), of rotations (B, 9) row-major."""
        raise NotImplementedError

    @classmethod
    def _row_reward(cls, rot, omega, goal) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    @staticmethod
    def _row_swing(omega) -> float:
        """_swing of one Omega (a list)."""
        o0, o1 = omega[0], omega[1]
        return _gaussian_tolerance(math.sqrt(o0 * o0 + o1 * o1), 0.0, 0.01, 0.2)

    @staticmethod
    def _swing(omega) -> np.ndarray:
        """(B,): 1 while the swing rate |(Omega_1, Omega_2)| is below 0.01 rad/s, 0.1 at 0.2 rad/s.

        Spin about the long axis is left out: it does not disturb the descent, and for an
        axisymmetric hull gravity exerts no moment about that axis to remove it.
        """
        return rewards.tolerance(np.linalg.norm(omega[..., :2], axis=-1), bounds=(0.0, 0.01),
                                 margin=0.2, value_at_margin=0.1, sigmoid="gaussian")

    @classmethod
    def _steady(cls, physics) -> float:
        """The swing term of this Physics' reward (see _swing)."""
        return float(cls._swing(physics.body_rates()[None])[0])

    @staticmethod
    def _tilt(rot) -> np.ndarray:
        """(B,) angle of the long axis from straight down [rad] of rotations (B, 3, 3)."""
        return np.arccos(np.clip(-rot[..., 2, 2], -1.0, 1.0))


class Descent(_VehicleTask):
    """Hold steady long-axis descent from a start tilted up to ``max_tilt`` [rad]."""

    def __init__(self, max_tilt: float = np.radians(10.0), **kwargs):
        if not 0.0 <= max_tilt <= np.pi:
            raise ValueError(f"max_tilt must be in [0, pi] rad, got {max_tilt!r}")
        self._max_tilt = float(max_tilt)
        super().__init__(**kwargs)

    def _momentum(self) -> np.ndarray:
        """The steady descent's world linear momentum (3,) [kg m/s]: fixed per task, computed once."""
        if getattr(self, "_descent_momentum", None) is None:
            self._descent_momentum = descent_momentum(self._params, self._speed, self._gamma)
        return self._descent_momentum

    def initial_state(self) -> State:
        rnd = self.random
        quat = tilted_quaternion(rnd.uniform(0.0, self._max_tilt), rnd.uniform(0, 2 * np.pi),
                                 rnd.uniform(0, 2 * np.pi))
        omega = rnd.normal(0.0, 0.05, 3)
        r = self._gamma * _E3 + rnd.uniform(-0.02, 0.02, 3)
        rdot = rnd.normal(0.0, 0.01, 3)
        return self._state(quat, omega, r, rdot, self._momentum())

    UPRIGHT_BOUND, UPRIGHT_MARGIN = np.radians(2.0), np.radians(20.0)  # [rad]

    @classmethod
    def batch_reward(cls, layout, qpos, qvel, goal, rot=None):
        rot = cls.batch_rotation(layout, qpos) if rot is None else rot
        upright = rewards.tolerance(cls._tilt(rot), bounds=(0.0, cls.UPRIGHT_BOUND),
                                    margin=cls.UPRIGHT_MARGIN, value_at_margin=0.1, sigmoid="gaussian")
        return upright * (1.0 + cls._swing(qvel[..., layout.dof_free[3:]])) / 2.0

    @classmethod
    def _row_reward(cls, rot, omega, goal) -> float:
        upright = _gaussian_tolerance(_acos_clipped(-rot[2][2]), 0.0, cls.UPRIGHT_BOUND, cls.UPRIGHT_MARGIN)
        return upright * (1.0 + cls._row_swing(omega)) / 2.0

    @classmethod
    def _fast_reward(cls, rot, goal):
        return _gaussian_tolerance_of_nonnegative(_acos_clipped_array(-rot[:, 8]), cls.UPRIGHT_BOUND,
                                                  cls.UPRIGHT_MARGIN)


class Recover(Descent):
    """Return to long-axis descent from a tilt of ``min_tilt``..``max_tilt`` [rad] (60-90 deg)."""

    def __init__(self, min_tilt: float = np.radians(60.0), max_tilt: float = np.radians(90.0), **kwargs):
        if not 0.0 <= min_tilt <= max_tilt <= np.pi:
            raise ValueError(f"need 0 <= min_tilt <= max_tilt <= pi, got {min_tilt!r}, {max_tilt!r}")
        self._min_tilt = float(min_tilt)
        super().__init__(max_tilt=max_tilt, **kwargs)

    def initial_state(self) -> State:
        rnd = self.random
        quat = tilted_quaternion(rnd.uniform(self._min_tilt, self._max_tilt),
                                 rnd.uniform(0, 2 * np.pi), rnd.uniform(0, 2 * np.pi))
        omega = rnd.normal(0.0, 0.05, 3)
        r = self._gamma * _E3 + rnd.uniform(-0.02, 0.02, 3)
        rdot = rnd.normal(0.0, 0.01, 3)
        return self._state(quat, omega, r, rdot, self._momentum())

    UPRIGHT_BOUND, UPRIGHT_MARGIN = np.radians(5.0), np.radians(60.0)  # [rad]; Descent's reward


class Reorient(_VehicleTask):
    """From rest near long-axis-down, point the long axis along a commanded world direction.

    The target lies ``min_angle``..``max_angle`` [rad] off straight down, in the vertical plane
    of the initial long axis: with zero linear and (almost) zero angular momentum the internal
    mass can tilt the hull in that plane but cannot yaw it (gravity exerts no moment about the
    vertical), so targets out of the plane would not be reachable by a steady pose.
    """

    def __init__(self, min_angle: float = np.radians(20.0), max_angle: float = np.radians(60.0), **kwargs):
        if not 0.0 <= min_angle <= max_angle < np.pi / 2:
            raise ValueError(f"need 0 <= min_angle <= max_angle < pi/2, got {min_angle!r}, {max_angle!r}")
        self._min_angle, self._max_angle = float(min_angle), float(max_angle)
        self._target = np.array([0.0, 0.0, -1.0])
        super().__init__(**kwargs)

    @property
    def target(self) -> np.ndarray:
        """Commanded world direction of the long axis, (3,) unit vector."""
        return self._target.copy()

    def initial_state(self) -> State:
        rnd = self.random
        azimuth = rnd.uniform(0, 2 * np.pi)
        angle = rnd.uniform(self._min_angle, self._max_angle)
        self._target = np.array([np.sin(angle) * np.cos(azimuth), np.sin(angle) * np.sin(azimuth),
                                 -np.cos(angle)])
        quat = tilted_quaternion(rnd.uniform(0.0, np.radians(5.0)), azimuth, rnd.uniform(0, 2 * np.pi))
        omega = rnd.normal(0.0, 0.01, 3)
        r = self._gamma * _E3 + rnd.uniform(-0.02, 0.02, 3)
        rdot = rnd.normal(0.0, 0.01, 3)
        return self._state(quat, omega, r, rdot, np.zeros(3))

    def goal(self) -> np.ndarray:
        """The commanded direction (world), (3,)."""
        return self.target

    def target_error(self, physics) -> float:
        """Angle between the long axis and the commanded direction [rad]."""
        rot = self.batch_rotation(physics.vehicle, physics.data.qpos[None])
        return float(self._target_error(rot, self._target[None])[0])

    @staticmethod
    def _target_error(rot, target) -> np.ndarray:
        """(B,) angle [rad] between the long axes of rotations (B, 3, 3) and targets (B, 3)."""
        axis = rot[..., :, 2]
        return np.arccos(np.clip(np.sum(axis * target, axis=-1), -1.0, 1.0))

    ALIGNED_BOUND, ALIGNED_MARGIN = np.radians(3.0), np.radians(30.0)  # [rad]

    @classmethod
    def batch_observation(cls, layout, qpos, qvel, goal, rot=None):
        rot = cls.batch_rotation(layout, qpos) if rot is None else rot
        obs = super().batch_observation(layout, qpos, qvel, goal, rot)
        obs["target"] = matvec(np.swapaxes(rot, -1, -2), goal)
        return obs

    @classmethod
    def batch_reward(cls, layout, qpos, qvel, goal, rot=None):
        rot = cls.batch_rotation(layout, qpos) if rot is None else rot
        aligned = rewards.tolerance(cls._target_error(rot, goal), bounds=(0.0, cls.ALIGNED_BOUND),
                                    margin=cls.ALIGNED_MARGIN, value_at_margin=0.1, sigmoid="gaussian")
        return aligned * (1.0 + cls._swing(qvel[..., layout.dof_free[3:]])) / 2.0

    def _goal_list(self) -> list:
        return self._target.tolist()

    @staticmethod
    def _row_extra_observation(rot, goal, obs) -> None:
        g0, g1, g2 = goal   # target = R^T goal
        obs += [rot[0][i] * g0 + rot[1][i] * g1 + rot[2][i] * g2 for i in range(3)]

    @classmethod
    def _row_reward(cls, rot, omega, goal) -> float:
        error = _acos_clipped(rot[0][2] * goal[0] + rot[1][2] * goal[1] + rot[2][2] * goal[2])
        aligned = _gaussian_tolerance(error, 0.0, cls.ALIGNED_BOUND, cls.ALIGNED_MARGIN)
        return aligned * (1.0 + cls._row_swing(omega)) / 2.0

    @staticmethod
    def _fast_extra_observation(r0, r1, r2, goal) -> list:
        return [r0 * goal[:, 0:1] + r1 * goal[:, 1:2] + r2 * goal[:, 2:3]]

    @classmethod
    def _fast_reward(cls, rot, goal):
        error = _acos_clipped_array(rot[:, 2] * goal[:, 0] + rot[:, 5] * goal[:, 1] + rot[:, 8] * goal[:, 2])
        return _gaussian_tolerance_of_nonnegative(error, cls.ALIGNED_BOUND, cls.ALIGNED_MARGIN)


#: Task name -> Task class (what the suite's environments and movingmass.envs construct).
TASKS = {"descent": Descent, "recover": Recover, "reorient": Reorient}


# ----- environments -------------------------------------------------------------------------
def make_physics(params: VehicleParams | None = None, hydro: str | None = None, *, model: str | None = None,
                 physics_class: type | None = None, timestep: float = PHYSICS_TIMESTEP,
                 mechanism: bool = False) -> Physics:
    """The scene of vehicle ``model`` (a folder of models/; None: the package's default vehicle)
    as a task Physics (``physics_class``,
    default :class:`Physics`), RK4 at ``timestep``, the mass's motors limited to
    +-actuator_force_limit(params).

    hydro: "plugin", "callback" (installed for as long as the Physics lives) or None for the
    package default (the native plugin when it is built, else the callback). mechanism: the
    model is read by its mechanism (docs/model.md; e.g. models/seawing): its actuators keep the
    MJCF's ctrlrange instead of the one-mass force limit.
    """
    import weakref

    from dm_control.mujoco import wrapper

    from movingmass.mujoco import callback; from movingmass.mujoco import model as mjcf
    from movingmass.mujoco.plugin import default_backend
    params = params or VehicleParams()
    hydro = default_backend() if hydro is None else hydro
    mj_model = mjcf.build_model(params, hydro, scene=True, ctrl_limit=None if mechanism else actuator_force_limit(params),
                                timestep=timestep, integrator="RK4", model=model or mjcf.DEFAULT_MODEL)
    physics = (physics_class or Physics).from_model(wrapper.MjModel(mj_model))
    if hydro == "callback":
        callback.install()
        weakref.finalize(physics, callback.uninstall)
    return physics


def _environment(task_cls, name, time_limit, random, params, hydro, environment_kwargs, **task_kwargs):
    physics = make_physics(params, hydro)
    task = task_cls(params=params, random=random, **task_kwargs)
    environment_kwargs = dict(environment_kwargs or {})
    environment_kwargs.setdefault("control_timestep", CONTROL_TIMESTEP)
    limit = TIME_LIMIT[name] if time_limit is None else time_limit
    return base.Environment(physics, task, time_limit=limit, **environment_kwargs)


@SUITE.add("benchmarking")
def descent(time_limit=None, random=None, params=None, hydro=None, environment_kwargs=None, **task_kwargs):
    """Hold steady long-axis descent from a perturbed start."""
    return _environment(Descent, "descent", time_limit, random, params, hydro, environment_kwargs, **task_kwargs)


@SUITE.add("benchmarking")
def recover(time_limit=None, random=None, params=None, hydro=None, environment_kwargs=None, **task_kwargs):
    """Return to long-axis descent from a tilt of 60 degrees or more."""
    return _environment(Recover, "recover", time_limit, random, params, hydro, environment_kwargs, **task_kwargs)


@SUITE.add("benchmarking")
def reorient(time_limit=None, random=None, params=None, hydro=None, environment_kwargs=None, **task_kwargs):
    """Bring the long axis to a commanded direction using only the internal mass."""
    return _environment(Reorient, "reorient", time_limit, random, params, hydro, environment_kwargs, **task_kwargs)
