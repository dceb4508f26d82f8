"""Where one vehicle's State lives in a MuJoCo model: qpos, qvel, act and ctrl addresses, by name.

A vehicle in a model (models/<name>/<name>.xml, or vehicle ``prefix`` of a multi-vehicle model)
is a hull body ``hull`` on a free joint, a child body ``mass`` on the slides ``mass_x``,
``mass_y``, ``mass_z`` along the hull's body axes, the force actuators ``u_x``, ``u_y``, ``u_z``
on those slides and, optionally, the buoyancy engine actuator ``pump`` (its act is dV). So:

* the free joint's qpos = (b, q), qvel = (R v, Omega): world velocity of the body origin, body
  angular velocity; the slides' qpos = r_mbar, qvel = r_mbar-dot (body axes); ctrl of u_* =
  u_int [N] (body axes); act of the pump = dV [m^3], ctrl of the pump = its rate [m^3/s].

:class:`VehicleLayout` is the one place that maps State <-> (qpos, qvel, act): simulation, tasks,
rendering and tests use it, on an MjData or on arrays with leading batch dimensions (rollouts).

A vehicle without those fixed names (no body ``<prefix>mass`` on a slide ``<prefix>mass_x``) is
read by its mechanism (:func:`movingmass.mujoco.mechanism.read_mechanism`: the hull is the body on
a free joint, every body inside it an internal body on whatever slides and hinges it has). Its
State's ``mass_position``/``mass_velocity`` are then the centre of mass of its moving internal
bodies and its velocity (hull axes, relative to the hull; what r_mbar is for one point mass), and
:meth:`VehicleLayout.internal` gives one array per internal body by its name (docs/model.md,
"Internal mechanisms in MJCF"). Today's vehicles keep the fixed-name path unchanged.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from movingmass._linalg import matvec, quat_to_mat
from movingmass.state import State

__all__ = ["HULL", "MASS", "SLIDER_JOINTS", "ACTUATORS", "ENGINE", "VehicleLayout", "has_fixed_layout"]

HULL = "hull"
MASS = "mass"
SLIDER_JOINTS = ("mass_x", "mass_y", "mass_z")
ACTUATORS = ("u_x", "u_y", "u_z")
ENGINE = "pump"


_BODY = mujoco.mjtObj.mjOBJ_BODY
_END_STOP_TOLERANCE = 1e-3   # [m or rad]: at_end_stop_of's default, as leaving_hull_of uses it


def _to_body(w: float, x: float, y: float, z: float, u0: float, u1: float, u2: float) -> list:
    """v_body = R^T v_world [3 floats] for the unit quaternion (w, x, y, z) and v_world (u0, u1,
    u2), R of quat_to_mat: column i of R dotted with v_world, on Python floats (the one-state
    paths of get_state)."""
    return [(1 - 2 * (y * y + z * z)) * u0 + 2 * (x * y + w * z) * u1 + 2 * (x * z - w * y) * u2,
            2 * (x * y - w * z) * u0 + (1 - 2 * (x * x + z * z)) * u1 + 2 * (y * z + w * x) * u2,
            2 * (x * z + w * y) * u0 + 2 * (y * z - w * x) * u1 + (1 - 2 * (x * x + y * y)) * u2]


def _id(m: mujoco.MjModel, obj, name: str) -> int:
    return int(mujoco.mj_name2id(m, obj, name))


def has_fixed_layout(m: mujoco.MjModel, prefix: str = "") -> bool:
    """True when vehicle ``prefix`` is today's one-mass layout (a body ``<prefix>mass`` and a
    joint ``<prefix>mass_x``): VehicleLayout's fixed-name path reads (and checks) it; any other
    vehicle is read by its mechanism."""
    return (_id(m, mujoco.mjtObj.mjOBJ_BODY, prefix + MASS) >= 0
            and _id(m, mujoco.mjtObj.mjOBJ_JOINT, prefix + SLIDER_JOINTS[0]) >= 0)


class VehicleLayout:
    """Addresses of vehicle ``prefix`` ("" or e.g. "v1/") in model ``m``.

    Attributes: hull, mass (body ids); qpos_free (7,), dof_free (6,); qpos_slide (3,),
    dof_slide (3,); actuators (3,) ids of u_x, u_y, u_z; ranges (3, 2) slider end stops [m]
    (+-inf where unlimited); engine (actuator id or -1), engine_act (act address or -1);
    semi_axes (3,), centre (3,) of the hull's ellipsoid geom [m]; mechanism: None on today's
    fixed-name layout.

    A vehicle read by its mechanism (see the module docstring) has ``mechanism`` (a
    :class:`~movingmass.mujoco.mechanism.Mechanism`), ``mass`` = -1, ``qpos_slide`` /
    ``dof_slide`` / ``ranges`` None and ``actuators`` the ids of every actuator on its internal
    joints (:meth:`set_force` refuses: there is no three-axis force).

    Raises ValueError naming what is missing or of the wrong kind.
    """

    def __init__(self, m: mujoco.MjModel, prefix: str = ""):
        B = mujoco.mjtObj
        self.prefix = prefix
        self.mechanism = None
        if not has_fixed_layout(m, prefix):
            self._init_mechanism(m, prefix)
            return
        self.hull = _id(m, B.mjOBJ_BODY, prefix + HULL)
        if self.hull < 0:
            raise ValueError(f"the model has no body {prefix + HULL!r}")
        jnt = m.body_jntadr[self.hull]
        if m.body_jntnum[self.hull] != 1 or m.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"body {prefix + HULL!r} must have exactly one joint, a free joint")
        self.qpos_free = m.jnt_qposadr[jnt] + np.arange(7)
        self.dof_free = m.jnt_dofadr[jnt] + np.arange(6)
        self.mass = _id(m, B.mjOBJ_BODY, prefix + MASS)
        slides = [_id(m, B.mjOBJ_JOINT, prefix + n) for n in SLIDER_JOINTS]
        acts = [_id(m, B.mjOBJ_ACTUATOR, prefix + n) for n in ACTUATORS]
        if self.mass < 0 or min(slides) < 0 or min(acts) < 0:
            raise ValueError(f"the model lacks body {prefix + MASS!r}, slides {SLIDER_JOINTS} or "
                             f"actuators {ACTUATORS} (prefix {prefix!r})")
        for k, j in enumerate(slides):
            if (m.jnt_type[j] != mujoco.mjtJoint.mjJNT_SLIDE or m.jnt_bodyid[j] != self.mass
                    or not np.array_equal(m.jnt_axis[j], np.eye(3)[k])):
                raise ValueError(f"joint {prefix + SLIDER_JOINTS[k]!r} must slide body "
                                 f"{prefix + MASS!r} along body axis {k + 1}")
        if (m.body_parentid[self.mass] != self.hull or np.any(m.body_pos[self.mass])
                or np.any(m.body_quat[self.mass] != [1, 0, 0, 0])):
            raise ValueError(f"body {prefix + MASS!r} must be a child of {prefix + HULL!r} at its origin, "
                             f"unrotated (so the slides' qpos is r_mbar in body axes)")
        self.qpos_slide = np.array([m.jnt_qposadr[j] for j in slides])
        self.dof_slide = np.array([m.jnt_dofadr[j] for j in slides])
        self.actuators = np.array(acts)
        limited = m.jnt_limited[slides].astype(bool)
        self.ranges = np.where(limited[:, None], m.jnt_range[slides], [-np.inf, np.inf])
        self._engine_and_hull(m, prefix, prefix + HULL)
        # The scalar path of get_state (one MjData, read at every integrator stage by the
        # controllers of simulate_mujoco): plain slices where the addresses are contiguous.
        self._qpos0, self._dof0 = int(self.qpos_free[0]), int(self.dof_free[0])
        contiguous = lambda a: slice(int(a[0]), int(a[0]) + 3) if np.array_equal(np.diff(a), [1, 1]) else a  # noqa: E731
        self._slide_q, self._slide_v = contiguous(self.qpos_slide), contiguous(self.dof_slide)

    def _engine_and_hull(self, m: mujoco.MjModel, prefix: str, hull_name: str) -> None:
        """engine, engine_act (the actuator ``<prefix>pump``) and the hull's ellipsoid geom."""
        self.engine = _id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + ENGINE)
        self.engine_act = int(m.actuator_actadr[self.engine]) if self.engine >= 0 else -1
        if self.engine >= 0 and self.engine_act < 0:
            raise ValueError(f"actuator {prefix + ENGINE!r} must have an activation (dV)")
        geoms = [g for g in range(m.body_geomadr[self.hull], m.body_geomadr[self.hull] + m.body_geomnum[self.hull])
                 if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_ELLIPSOID]
        if not geoms:
            raise ValueError(f"body {hull_name!r} has no ellipsoid geom (the hull)")
        self.semi_axes = m.geom_size[geoms[0]].copy()
        self.centre = m.geom_pos[geoms[0]].copy()

    def _init_mechanism(self, m: mujoco.MjModel, prefix: str) -> None:
        from movingmass.mujoco.mechanism import read_mechanism   # lazy: mechanism imports _linalg only
        mech = read_mechanism(m, prefix)
        self.mechanism = mech
        self.hull, self.mass = mech.hull, -1
        self.qpos_free, self.dof_free = mech.qpos_free, mech.dof_free
        self.qpos_slide = self.dof_slide = self.ranges = None
        self.actuators = np.array([a.id for b in mech.bodies for a in b.actuators], dtype=int)
        self._engine_and_hull(m, prefix, mech.hull_name)
        self._qpos0, self._dof0 = int(self.qpos_free[0]), int(self.dof_free[0])
        # Kinematics of the internal bodies relative to the hull on a scratch MjData whose hull
        # sits at the world origin, unrotated and at rest: world axes are then hull axes, and
        # the bodies' centres of mass and velocities are relative to the hull by construction.
        self._model, self._scratch = m, mujoco.MjData(m)
        self._internal_q = np.concatenate([b.qpos for b in mech.moving]) if mech.moving else np.zeros(0, int)
        self._internal_v = np.concatenate([b.dofs for b in mech.moving]) if mech.moving else np.zeros(0, int)
        self._moving = np.array([k for k, b in enumerate(mech.bodies) if b.joints], dtype=int)
        masses = np.array([b.mass for b in mech.bodies])
        total = masses[self._moving].sum()
        self._weights = masses[self._moving] / total if total > 0 else np.zeros(self._moving.size)
        # The one-state path (get_state, leaving_hull: every control step of a task) reads these
        # maps, computed once: the internal bodies' ids and their kinematic trees' roots, and
        # the limited internal joints' qpos addresses with the thresholds at_end_stop_of
        # compares with (range -+ tolerance, the same sums, so the same floats).
        self._ids = np.array([b.id for b in mech.bodies], dtype=int)
        self._moving_weights = [(int(self._ids[k]), float(w)) for k, w in zip(self._moving, self._weights)]
        self._res = np.zeros(6)
        stops = [j for b in mech.moving for j in b.joints if np.all(np.isfinite(j.range))]
        self._stop_q = [int(j.qpos) for j in stops]
        self._stop_range = np.array([j.range for j in stops], dtype=float).reshape(-1, 2)
        tol = _END_STOP_TOLERANCE
        self._stop_low = [float(j.range[0]) + tol for j in stops]
        self._stop_high = [float(j.range[1]) - tol for j in stops]
        # The scratch's entries other than the internal joints' are constants (the other
        # joints at qpos0, the hull at the origin, unrotated, at rest): set here, and again by
        # _relative; the one-state path writes the internal joints only.
        self._reset_scratch()

    def _reset_scratch(self) -> None:
        m, d = self._model, self._scratch
        d.qpos[:] = m.qpos0
        d.qvel[:] = 0.0
        d.qpos[self.qpos_free] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]

    # ----- a mechanism's internal bodies ---------------------------------------------------
    def _relative(self, qpos: np.ndarray, qvel: np.ndarray):
        """(r (..., n, 3), r-dot (..., n, 3)) of the n internal bodies' centres of mass relative to
        the hull, hull axes, for qpos (..., nq), qvel (..., nv) (mechanism vehicles only)."""
        m, d, mech = self._model, self._scratch, self.mechanism
        qpos, qvel = np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)
        lead = qpos.shape[:-1]
        q_int = qpos.reshape(-1, qpos.shape[-1])[:, self._internal_q]
        v_int = qvel.reshape(-1, qvel.shape[-1])[:, self._internal_v]
        n = len(mech.bodies)
        r, rd = np.empty((q_int.shape[0], n, 3)), np.empty((q_int.shape[0], n, 3))
        self._reset_scratch()
        ids = [b.id for b in mech.bodies]
        res = np.zeros(6)
        for k in range(q_int.shape[0]):
            d.qpos[self._internal_q] = q_int[k]
            d.qvel[self._internal_v] = v_int[k]
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_comVel(m, d)
            r[k] = d.xipos[ids]
            for i, b in enumerate(ids):
                mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, res, 0)
                rd[k, i] = res[3:]
        return r.reshape(lead + (n, 3)), rd.reshape(lead + (n, 3))

    def _positions_one(self, qpos: np.ndarray) -> np.ndarray:
        """r (n, 3) of _relative for one qpos (nq,): the same kinematics on the same scratch,
        positions only (mj_kinematics), without the batch's reshapes."""
        d = self._scratch
        d.qpos[self._internal_q] = qpos[self._internal_q]
        mujoco.mj_kinematics(self._model, d)
        return d.xipos[self._ids]

    def _moving_centre_one(self, qpos: np.ndarray, qvel: np.ndarray):
        """_moving_centre of one state (qpos (nq,), qvel (nv,)), as lists: _relative's MuJoCo
        calls on the scratch for the moving bodies only, and np.sum's weighted sum over them in
        its order (from the first term, left to right), on Python floats (the same bits). A
        loop over the moving bodies (one on the Seawing, two on tandem): one mj_objectVelocity
        each, as _relative reads r-dot."""
        m, d = self._model, self._scratch
        d.qpos[self._internal_q] = qpos[self._internal_q]
        d.qvel[self._internal_v] = qvel[self._internal_v]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        res, xipos = self._res, d.xipos
        c = cd = None
        for body, w in self._moving_weights:
            mujoco.mj_objectVelocity(m, d, _BODY, body, res, 0)
            x, y, z = xipos[body].tolist()
            _, _, _, u, v, s = res.tolist()
            if c is None:
                c, cd = [x * w, y * w, z * w], [u * w, v * w, s * w]
            else:
                c = [c[0] + x * w, c[1] + y * w, c[2] + z * w]
                cd = [cd[0] + u * w, cd[1] + v * w, cd[2] + s * w]
        return c, cd

    def internal(self, qpos: np.ndarray, qvel: np.ndarray) -> dict:
        """One array per internal body by its name (without the vehicle's prefix), for qpos
        (..., nq) and qvel (..., nv): ``internal/<name>/position`` (..., 3) [m] and
        ``internal/<name>/velocity`` (..., 3) [m/s] (its centre of mass relative to the hull
        origin and its velocity relative to the hull, hull axes), and for a body with joints
        ``internal/<name>/joints`` (..., k) and ``internal/<name>/joint_velocities`` (..., k)
        (its joints' qpos and qvel in model order [m or rad, m/s or rad/s]); a control surface's
        deflection as ``surface/<name>/joints`` and ``/joint_velocities``. The names and values
        of :meth:`Mechanism.arrays` (mechanism vehicles only; ValueError otherwise)."""
        if self.mechanism is None:
            raise ValueError("VehicleLayout.internal: this vehicle is today's one-mass layout "
                             "(its mass is State.mass_position)")
        qpos, qvel = np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)
        r, rd = self._relative(qpos, qvel)
        out = {}
        for k, b in enumerate(self.mechanism.bodies):
            key = "internal/" + b.name[len(self.prefix):] + "/"
            out[key + "position"], out[key + "velocity"] = r[..., k, :], rd[..., k, :]
            if b.joints:
                out[key + "joints"] = qpos[..., b.qpos].copy()
                out[key + "joint_velocities"] = qvel[..., b.dofs].copy()
        for b in self.mechanism.surfaces:
            if b.joints:
                key = "surface/" + b.name[len(self.prefix):] + "/"
                out[key + "joints"] = qpos[..., b.qpos].copy()
                out[key + "joint_velocities"] = qvel[..., b.dofs].copy()
        return out

    def _moving_centre(self, qpos, qvel):
        """Centre of mass of the moving internal bodies and its velocity (..., 3), hull axes."""
        if self._moving.size == 0:
            shape = np.asarray(qpos).shape[:-1] + (3,)
            return np.zeros(shape), np.zeros(shape)
        r, rd = self._relative(qpos, qvel)
        w = self._weights[:, None]
        return np.sum(r[..., self._moving, :] * w, axis=-2), np.sum(rd[..., self._moving, :] * w, axis=-2)

    # ----- arrays (leading batch dims allowed) ----------------------------------------------
    def state(self, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray | None = None) -> State:
        """The State in qpos (..., nq), qvel (..., nv) and act (..., na) (copies)."""
        qpos, qvel = np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)
        q = qpos[..., self.qpos_free[3:]]
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
        R = quat_to_mat(q)
        v_world = qvel[..., self.dof_free[:3]]
        # a copy: act[..., k] of a 1-D act is a 0-d view that the next step would change
        dv = (np.array(np.asarray(act, dtype=float)[..., self.engine_act])
              if self.engine_act >= 0 and act is not None
              else np.zeros(qpos.shape[:-1]) if qpos.ndim > 1 else 0.0)
        r, rd = self.mass_of(qpos, qvel)
        return State(qpos[..., self.qpos_free[:3]].copy(), q, qvel[..., self.dof_free[3:]].copy(),
                     matvec(np.swapaxes(R, -1, -2), v_world), r, rd, dv)

    def mass_of(self, qpos: np.ndarray, qvel: np.ndarray):
        """(mass_position (..., 3), mass_velocity (..., 3)) of qpos (..., nq), qvel (..., nv)
        (copies): the slides' qpos and qvel on today's layout, the moving bodies' centre of mass
        and its velocity on a mechanism (as :meth:`state`)."""
        if self.mechanism is None:
            return qpos[..., self.qpos_slide].copy(), qvel[..., self.dof_slide].copy()
        return self._moving_centre(qpos, qvel)

    def write(self, state: State, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray | None = None) -> None:
        """Write a State into qpos, qvel (and act) in place; other entries are left alone.

        A mechanism vehicle's internal joints are not written (its State's mass_position is
        derived from them): set them with ``mechanism.set_bodies`` (the scenario's
        ``initial.masses``)."""
        q = np.asarray(state.quaternion, dtype=float)
        n = np.linalg.norm(q, axis=-1, keepdims=True)
        if q.shape[-1:] != (4,) or not np.all(np.isfinite(n)) or np.any(n == 0):
            raise ValueError(f"state.quaternion must be non-zero (w, x, y, z), got {state.quaternion!r}")
        q = q / n
        qpos[..., self.qpos_free[:3]] = state.position
        qpos[..., self.qpos_free[3:]] = q
        qvel[..., self.dof_free[:3]] = matvec(quat_to_mat(q), np.asarray(state.velocity, dtype=float))
        qvel[..., self.dof_free[3:]] = state.angular_velocity
        if self.mechanism is None:
            qpos[..., self.qpos_slide] = state.mass_position
            qvel[..., self.dof_slide] = state.mass_velocity
        if self.engine_act >= 0 and act is not None:
            act[..., self.engine_act] = state.engine_volume
        elif np.any(np.asarray(state.engine_volume) != 0):
            raise ValueError(f"state.engine_volume is {state.engine_volume!r} but the vehicle has no "
                             f"buoyancy engine (actuator {self.prefix + ENGINE!r})")

    # ----- an MjData ------------------------------------------------------------------------
    def get_state(self, d: mujoco.MjData) -> State:
        """The vehicle's State in d (copies; valid before mj_forward).

        The same numbers as :meth:`state` on d's arrays, to round-off, on a scalar path: a
        controller reads the state at every RK4 stage, and numpy's per-call overhead on 3-vectors
        was ~50 us of a ~15 us physics step (docs/benchmarks.md, simulate).
        """
        qpos, qvel = d.qpos, d.qvel
        a, v = self._qpos0, self._dof0
        w, x, y, z = qpos[a + 3:a + 7].tolist()
        n = math.sqrt(w * w + x * x + y * y + z * z)
        if not 0.0 < n < math.inf:   # zero or non-finite: the array path's nan/inf semantics
            return self.state(qpos, qvel, d.act)
        w, x, y, z = w / n, x / n, y / n, z / n
        if self.mechanism is not None:
            return self._mechanism_state_one(d, (w, x, y, z))
        vb = _to_body(w, x, y, z, *qvel[v:v + 3].tolist())
        dv = float(d.act[self.engine_act]) if self.engine_act >= 0 else 0.0
        return State(qpos[a:a + 3].copy(), np.array([w, x, y, z]), qvel[v + 3:v + 6].copy(), np.array(vb),
                     qpos[self._slide_q].copy(), qvel[self._slide_v].copy(), dv)

    def _mechanism_state_one(self, d: mujoco.MjData, q: tuple) -> State:
        """get_state of a mechanism vehicle: :meth:`state`'s operations on one MjData, in its
        order, so the same bits (tests/test_fast_step.py): q = qpos's quaternion / |q| (state's
        q), normalized again as quat_to_mat normalizes it before its rotation (so v_body is
        R(q / |q|)^T v_world, as state's matvec sums it: column i of R dotted with v_world)."""
        qpos, qvel = d.qpos, d.qvel
        a, v = self._qpos0, self._dof0
        w, x, y, z = q
        n = math.sqrt(w * w + x * x + y * y + z * z)
        vb = _to_body(w / n, x / n, y / n, z / n, *qvel[v:v + 3].tolist())
        dv = np.array(float(d.act[self.engine_act])) if self.engine_act >= 0 else 0.0
        if self._moving_weights:
            r, rd = self._moving_centre_one(qpos, qvel)
            r, rd = np.array(r), np.array(rd)
        else:
            r, rd = np.zeros(3), np.zeros(3)
        return State(qpos[a:a + 3].copy(), np.array(q), qvel[v + 3:v + 6].copy(), np.array(vb), r, rd, dv)

    def leaving_hull(self, d: mujoco.MjData) -> bool:
        """leaving_hull_of(d.qpos) (its default tolerance, this model's hull), for one MjData:
        on a mechanism vehicle the same comparisons and sums on Python floats, one kinematics
        pass (positions only); today's layout takes leaving_hull_of."""
        if self.mechanism is None:
            return bool(self.leaving_hull_of(d.qpos))
        qpos = d.qpos
        for addr, lo, hi in zip(self._stop_q, self._stop_low, self._stop_high):
            x = qpos[addr]
            if x <= lo or x >= hi:
                return True
        if self._moving.size == 0:
            return False
        r = self._positions_one(qpos)[self._moving].tolist()
        (a0, a1, a2), (c0, c1, c2) = self.semi_axes.tolist(), self.centre.tolist()
        for x, y, z in r:   # hull_fill_of's sum, t0^2 + t1^2 + t2^2 left to right (x ** 2 of an array is x * x)
            t0, t1, t2 = (x - c0) / a0, (y - c1) / a1, (z - c2) / a2
            if t0 * t0 + t1 * t1 + t2 * t2 >= 1.0:
                return True
        return False

    def set_state(self, d: mujoco.MjData, state: State) -> None:
        """Write a State into d.qpos / d.qvel / d.act (call mj_forward afterwards)."""
        self.write(state, d.qpos, d.qvel, d.act)

    def set_force(self, d: mujoco.MjData, u) -> None:
        """ctrl of u_x, u_y, u_z so that the internal force on the mass is u (3,) [N], body axes."""
        if self.mechanism is not None:
            raise ValueError(f"this vehicle has no force actuators u_x, u_y, u_z on one point mass "
                             f"(its internal bodies: {list(self.mechanism.names)}): set its "
                             f"actuators' ctrl by name (controller.setpoints)")
        d.ctrl[self.actuators] = u

    def rotation(self, d: mujoco.MjData) -> np.ndarray:
        """R (3, 3), hull body to world, from qpos (valid before mj_forward)."""
        return quat_to_mat(d.qpos[self.qpos_free[3:]])

    def gravity_direction(self, d: mujoco.MjData) -> np.ndarray:
        """Gamma = R^T (0, 0, -1), (3,)."""
        return -self.rotation(d)[2].copy()

    def world_velocity(self, d: mujoco.MjData) -> np.ndarray:
        """World velocity of the body origin [m/s], (3,)."""
        return d.qvel[self.dof_free[:3]].copy()

    def hull_fill(self, d: mujoco.MjData) -> float:
        """sum ((r - c) / a)^2 of the mass about the hull ellipsoid (>= 1: outside)."""
        return float(self.hull_fill_of(d.qpos))

    def at_end_stop(self, d: mujoco.MjData, tolerance: float = 1e-3) -> bool:
        """True when a slider is within ``tolerance`` [m] of (or past) one of its end stops."""
        return bool(self.at_end_stop_of(d.qpos, tolerance))

    # ----- the same on qpos arrays (..., nq): one formula for an MjData and a batch ------------
    def hull_fill_of(self, qpos: np.ndarray, semi_axes=None, centre=None) -> np.ndarray:
        """hull_fill of each qpos (..., nq) -> (...); ``semi_axes``/``centre`` (..., 3) override
        this model's (a batch of vehicles with different hulls)."""
        a = self.semi_axes if semi_axes is None else semi_axes
        c = self.centre if centre is None else centre
        if self.mechanism is not None:   # the largest of the moving bodies' centres of mass
            if self._moving.size == 0:
                return np.zeros(np.asarray(qpos).shape[:-1])
            qpos = np.asarray(qpos, dtype=float)
            r = self._relative(qpos, np.zeros(qpos.shape[:-1] + (self._model.nv,)))[0][..., self._moving, :]
            return np.max(np.sum(((r - np.asarray(c)[..., None, :]) / np.asarray(a)[..., None, :]) ** 2, axis=-1), axis=-1)
        r = np.asarray(qpos)[..., self.qpos_slide]
        return np.sum(((r - c) / a) ** 2, axis=-1)

    def at_end_stop_of(self, qpos: np.ndarray, tolerance: float = _END_STOP_TOLERANCE, ranges=None) -> np.ndarray:
        """at_end_stop of each qpos (..., nq) -> (...) bool; ``ranges`` (..., 3, 2) override this
        model's slider ranges."""
        if self.mechanism is not None:   # any limited internal joint at its end stop
            if ranges is not None:
                raise ValueError("ranges override the three slides of today's vehicles only")
            if not self._stop_q:
                return np.zeros(np.asarray(qpos).shape[:-1], dtype=bool)
            q = np.asarray(qpos)[..., self._stop_q]
            lim = self._stop_range
            return np.any(q <= lim[:, 0] + tolerance, axis=-1) | np.any(q >= lim[:, 1] - tolerance, axis=-1)
        lim = self.ranges if ranges is None else ranges
        q = np.asarray(qpos)[..., self.qpos_slide]
        return np.any(q <= lim[..., 0] + tolerance, axis=-1) | np.any(q >= lim[..., 1] - tolerance, axis=-1)

    def leaving_hull_of(self, qpos: np.ndarray, ranges=None, semi_axes=None, centre=None) -> np.ndarray:
        """(...) bool: the mass at a slider end stop (within 1 mm) or outside the hull ellipsoid."""
        return self.at_end_stop_of(qpos, ranges=ranges) | (self.hull_fill_of(qpos, semi_axes, centre) >= 1.0)
