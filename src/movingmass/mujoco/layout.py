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
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from movingmass._linalg import matvec, quat_to_mat
from movingmass.state import State

__all__ = ["HULL", "MASS", "SLIDER_JOINTS", "ACTUATORS", "ENGINE", "VehicleLayout"]

HULL = "hull"
MASS = "mass"
SLIDER_JOINTS = ("mass_x", "mass_y", "mass_z")
ACTUATORS = ("u_x", "u_y", "u_z")
ENGINE = "pump"


def _id(m: mujoco.MjModel, obj, name: str) -> int:
    return int(mujoco.mj_name2id(m, obj, name))


class VehicleLayout:
    """Addresses of vehicle ``prefix`` ("" or e.g. "v1/") in model ``m``.

    Attributes: hull, mass (body ids); qpos_free (7,), dof_free (6,); qpos_slide (3,),
    dof_slide (3,); actuators (3,) ids of u_x, u_y, u_z; ranges (3, 2) slider end stops [m]
    (+-inf where unlimited); engine (actuator id or -1), engine_act (act address or -1);
    semi_axes (3,), centre (3,) of the hull's ellipsoid geom [m].

    Raises ValueError naming what is missing or of the wrong kind.
    """

    def __init__(self, m: mujoco.MjModel, prefix: str = ""):
        B = mujoco.mjtObj
        self.prefix = prefix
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
        self.engine = _id(m, B.mjOBJ_ACTUATOR, prefix + ENGINE)
        self.engine_act = int(m.actuator_actadr[self.engine]) if self.engine >= 0 else -1
        if self.engine >= 0 and self.engine_act < 0:
            raise ValueError(f"actuator {prefix + ENGINE!r} must have an activation (dV)")
        geoms = [g for g in range(m.body_geomadr[self.hull], m.body_geomadr[self.hull] + m.body_geomnum[self.hull])
                 if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_ELLIPSOID]
        if not geoms:
            raise ValueError(f"body {prefix + HULL!r} has no ellipsoid geom (the hull)")
        self.semi_axes = m.geom_size[geoms[0]].copy()
        self.centre = m.geom_pos[geoms[0]].copy()
        # The scalar path of get_state (one MjData, read at every integrator stage by the
        # controllers of simulate_mujoco): plain slices where the addresses are contiguous.
        self._qpos0, self._dof0 = int(self.qpos_free[0]), int(self.dof_free[0])
        contiguous = lambda a: slice(int(a[0]), int(a[0]) + 3) if np.array_equal(np.diff(a), [1, 1]) else a  # noqa: E731
        self._slide_q, self._slide_v = contiguous(self.qpos_slide), contiguous(self.dof_slide)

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
        return State(qpos[..., self.qpos_free[:3]].copy(), q, qvel[..., self.dof_free[3:]].copy(),
                     matvec(np.swapaxes(R, -1, -2), v_world), qpos[..., self.qpos_slide].copy(),
                     qvel[..., self.dof_slide].copy(), dv)

    def write(self, state: State, qpos: np.ndarray, qvel: np.ndarray, act: np.ndarray | None = None) -> None:
        """Write a State into qpos, qvel (and act) in place; other entries are left alone."""
        q = np.asarray(state.quaternion, dtype=float)
        n = np.linalg.norm(q, axis=-1, keepdims=True)
        if q.shape[-1:] != (4,) or not np.all(np.isfinite(n)) or np.any(n == 0):
            raise ValueError(f"state.quaternion must be non-zero (w, x, y, z), got {state.quaternion!r}")
        q = q / n
        qpos[..., self.qpos_free[:3]] = state.position
        qpos[..., self.qpos_free[3:]] = q
        qvel[..., self.dof_free[:3]] = matvec(quat_to_mat(q), np.asarray(state.velocity, dtype=float))
        qvel[..., self.dof_free[3:]] = state.angular_velocity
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
        u0, u1, u2 = qvel[v:v + 3].tolist()
        # v_body = R^T v_world, R of quat_to_mat (column i of R dotted with v_world)
        vb = [(1 - 2 * (y * y + z * z)) * u0 + 2 * (x * y + w * z) * u1 + 2 * (x * z - w * y) * u2,
              2 * (x * y - w * z) * u0 + (1 - 2 * (x * x + z * z)) * u1 + 2 * (y * z + w * x) * u2,
              2 * (x * z + w * y) * u0 + 2 * (y * z - w * x) * u1 + (1 - 2 * (x * x + y * y)) * u2]
        dv = float(d.act[self.engine_act]) if self.engine_act >= 0 else 0.0
        return State(qpos[a:a + 3].copy(), np.array([w, x, y, z]), qvel[v + 3:v + 6].copy(), np.array(vb),
                     qpos[self._slide_q].copy(), qvel[self._slide_v].copy(), dv)

    def set_state(self, d: mujoco.MjData, state: State) -> None:
        """Write a State into d.qpos / d.qvel / d.act (call mj_forward afterwards)."""
        self.write(state, d.qpos, d.qvel, d.act)

    def set_force(self, d: mujoco.MjData, u) -> None:
        """ctrl of u_x, u_y, u_z so that the internal force on the mass is u (3,) [N], body axes."""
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
        r = np.asarray(qpos)[..., self.qpos_slide]
        return np.sum(((r - c) / a) ** 2, axis=-1)

    def at_end_stop_of(self, qpos: np.ndarray, tolerance: float = 1e-3, ranges=None) -> np.ndarray:
        """at_end_stop of each qpos (..., nq) -> (...) bool; ``ranges`` (..., 3, 2) override this
        model's slider ranges."""
        lim = self.ranges if ranges is None else ranges
        q = np.asarray(qpos)[..., self.qpos_slide]
        return np.any(q <= lim[..., 0] + tolerance, axis=-1) | np.any(q >= lim[..., 1] - tolerance, axis=-1)

    def leaving_hull_of(self, qpos: np.ndarray, ranges=None, semi_axes=None, centre=None) -> np.ndarray:
        """(...) bool: the mass at a slider end stop (within 1 mm) or outside the hull ellipsoid."""
        return self.at_end_stop_of(qpos, ranges=ranges) | (self.hull_fill_of(qpos, semi_axes, centre) >= 1.0)
