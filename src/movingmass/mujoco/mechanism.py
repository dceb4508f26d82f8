"""A vehicle's internal mechanism as the MJCF builds it: the bodies inside the hull, their joints
and the actuators that drive them, read from the model's structure (no names are fixed).

The hull is the body on a free joint (the one named ``<prefix>hull`` when several bodies are free);
every body of its subtree is an internal body. Each internal body is classified by its joints
(docs/model.md, "Internal mechanisms in MJCF"):

* ``fixed``          -- no joint: ballast carried rigidly by the hull;
* ``slide``          -- one slide (Slocum's pitch battery);
* ``slide_hinge``    -- a slide and a hinge about the same axis (Seaglider/Seawing: the battery
                        slides along and rolls about the long axis; its mass off the axis);
* ``hinge``          -- one hinge;
* ``three_slides``   -- three orthogonal slides (the point mass of today's vehicles);
* ``other``          -- any other combination of slides and hinges (ball joints are refused).

Each actuator whose transmission is a joint of an internal body is classified as ``motor``
(force/torque = gear * ctrl), ``position`` (a servo: gear * kp (ctrl - q) - kv q-dot) or
``other``. The hydrodynamics plugin concerns the hull alone; this module only reads. Control
surfaces (bodies carrying ``movingmass.surface``, docs/hydrodynamics.md section 12) are not
internal bodies and are left out.

:class:`movingmass.mujoco.layout.VehicleLayout` keeps its own fixed-name fast path for today's
one-mass vehicles (tests/test_mechanism.py checks that both read the same addresses there).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from movingmass._linalg import quat_to_mat
from movingmass.mujoco.surface import is_surface_body

__all__ = ["Joint", "Actuator", "InternalBody", "Mechanism", "read_mechanism", "find_hull",
           "reference_system", "vehicle_params"]

_J = mujoco.mjtJoint


@dataclass(frozen=True)
class Joint:
    """One joint of an internal body: ``kind`` "slide" or "hinge"; ``axis`` (3,) in the body's
    frame; ``qpos``/``dof`` addresses; ``range`` (2,) [m or rad] (+-inf when unlimited)."""

    name: str
    id: int
    kind: str
    axis: np.ndarray
    qpos: int
    dof: int
    range: np.ndarray


@dataclass(frozen=True)
class Actuator:
    """An actuator on a joint of an internal body: ``kind`` "motor", "position" or "other";
    ``gear``; ``kp``, ``kv`` the servo's gains (0 for a motor); ``ctrlrange`` (2,) (+-inf)."""

    name: str
    id: int
    joint: str
    kind: str
    gear: float
    kp: float
    kv: float
    ctrlrange: np.ndarray


@dataclass(frozen=True)
class InternalBody:
    """A body inside the hull: its ``kind`` (see the module docstring), ``mass`` [kg], centre of
    mass ``ipos`` (3,) and principal ``inertia`` (3,) [kg m^2] in its own frame, the ``parent``
    body's name, its ``joints`` and the ``actuators`` on them."""

    name: str
    id: int
    kind: str
    mass: float
    ipos: np.ndarray
    inertia: np.ndarray
    parent: str
    joints: tuple
    actuators: tuple

    @property
    def qpos(self) -> np.ndarray:
        return np.array([j.qpos for j in self.joints], dtype=int)

    @property
    def dofs(self) -> np.ndarray:
        return np.array([j.dof for j in self.joints], dtype=int)


@dataclass(frozen=True)
class Mechanism:
    """The hull (body id ``hull``, name ``hull_name``; free-joint addresses ``qpos_free`` (7,),
    ``dof_free`` (6,)) and its internal ``bodies`` in model order; ``prefix`` the vehicle's."""

    hull: int
    hull_name: str
    qpos_free: np.ndarray
    dof_free: np.ndarray
    bodies: tuple
    prefix: str = ""
    # The control surfaces' bodies (not masses: outside the hull), read the same way, so that
    # their deflection servos can be set by name (setpoint_table) and their hinges recorded.
    surfaces: tuple = ()

    def __getitem__(self, name: str) -> InternalBody:
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(f"no internal body {name!r}; the model has {[b.name for b in self.bodies]}")

    @property
    def names(self) -> tuple:
        return tuple(b.name for b in self.bodies)

    @property
    def moving(self) -> tuple:
        """The internal bodies with joints."""
        return tuple(b for b in self.bodies if b.joints)

    @property
    def total_mass(self) -> float:
        """sum of the internal bodies' masses [kg] (the reference's moving_mass)."""
        return float(sum(b.mass for b in self.bodies))

    # ----- where the bodies are, from an MjData after kinematics (mj_forward) -----------------
    def positions(self, d: mujoco.MjData) -> np.ndarray:
        """Centres of mass r_i (n, 3) [m] of the internal bodies in hull axes, about the hull
        origin (needs d.xipos, d.xpos, d.xquat: call mj_forward or mj_kinematics first)."""
        R = quat_to_mat(d.xquat[self.hull])
        ids = [b.id for b in self.bodies]
        return (d.xipos[ids] - d.xpos[self.hull]) @ R

    def velocities(self, m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
        """r_i-dot (n, 3) [m/s]: the centres of mass' velocities relative to the hull, hull axes
        (needs mj_forward: d.cvel)."""
        R = quat_to_mat(d.xquat[self.hull])
        res = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, self.hull, res, 0)
        omega, v0 = res[:3].copy(), res[3:].copy()
        out = np.zeros((len(self.bodies), 3))
        for k, b in enumerate(self.bodies):
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b.id, res, 0)
            rel = res[3:] - v0 - np.cross(omega, d.xipos[b.id] - d.xpos[self.hull])
            out[k] = rel @ R
        return out

    def arrays(self, m: mujoco.MjModel, d: mujoco.MjData) -> dict:
        """The internal bodies' state by name (docs/model.md, "Internal mechanisms in MJCF"):
        ``internal/<name>/position`` r_i (3,) [m] and ``internal/<name>/velocity`` r_i-dot (3,)
        [m/s] (centre of mass, hull axes, relative to the hull), and for a body with joints
        ``internal/<name>/joints`` (k,) and ``internal/<name>/joint_velocities`` (k,) (qpos and
        qvel of its joints in model order [m or rad, m/s or rad/s]); for a control surface with a
        deflection hinge ``surface/<name>/joints`` and ``surface/<name>/joint_velocities``. <name>
        is the body's name without the vehicle's prefix. Needs mj_forward (positions and d.cvel)."""
        out = {}
        r, rd = self.positions(d), self.velocities(m, d)
        for k, b in enumerate(self.bodies):
            key = "internal/" + b.name[len(self.prefix):] + "/"
            out[key + "position"], out[key + "velocity"] = r[k], rd[k]
            if b.joints:
                out[key + "joints"] = d.qpos[b.qpos].copy()
                out[key + "joint_velocities"] = d.qvel[b.dofs].copy()
        for b in self.surfaces:
            if b.joints:
                key = "surface/" + b.name[len(self.prefix):] + "/"
                out[key + "joints"] = d.qpos[b.qpos].copy()
                out[key + "joint_velocities"] = d.qvel[b.dofs].copy()
        return out

    # ----- per-body initial state and set-points, by name ------------------------------------
    def _body(self, name: str, where: str) -> InternalBody:
        for b in self.bodies:
            if b.name[len(self.prefix):] == name:
                return b
        known = [b.name[len(self.prefix):] for b in self.bodies]
        raise ValueError(f"{where}: no internal body {name!r}; the model has {known}")

    def set_bodies(self, d: mujoco.MjData, initial: dict, where: str = "initial.masses") -> None:
        """Write each named body's joints into d: initial = {name: {"joints": [k],
        "joint_velocities": [k]}} (either key may be left out: unchanged), [m or rad, m/s or
        rad/s], one value per joint in model order. Bodies not named are left alone.

        Raises ValueError naming the field (``where``.<name>.<key>) for an unknown body, a fixed
        body, a wrong length, a non-finite value or a position outside the joint's range; nothing
        is written then."""
        writes = []
        for name, fields in initial.items():
            b = self._body(name, where)
            if not isinstance(fields, dict) or set(fields) - {"joints", "joint_velocities"}:
                raise ValueError(f"{where}.{name} must be an object with 'joints' and/or "
                                 f"'joint_velocities', got {fields!r}")
            for key, addr in (("joints", b.qpos), ("joint_velocities", b.dofs)):
                if key not in fields:
                    continue
                value = np.asarray(fields[key], dtype=float) if _numeric(fields[key]) else None
                field = f"{where}.{name}.{key}"
                if not b.joints:
                    raise ValueError(f"{field}: body {name!r} is fixed (it has no joints)")
                if value is None or value.shape != (len(b.joints),) or not np.all(np.isfinite(value)):
                    raise ValueError(f"{field} must be {len(b.joints)} finite numbers (joints "
                                     f"{[j.name for j in b.joints]}), got {fields[key]!r}")
                if key == "joints":
                    for j, x in zip(b.joints, value):
                        if not j.range[0] <= x <= j.range[1]:
                            raise ValueError(f"{field}: {float(x)!r} is outside joint {j.name!r}'s range "
                                             f"{j.range.tolist()}")
                writes.append((d.qpos if key == "joints" else d.qvel, addr, value))
        for array, addr, value in writes:
            array[addr] = value

    def set_points(self, d: mujoco.MjData, setpoints: dict, where: str = "controller.setpoints") -> None:
        """Set the ctrl of each named body's actuators: setpoints = {name: [one per actuator, in
        the order of ``InternalBody.actuators``]} (a position servo's target [m or rad], a motor's
        force or torque [N or N m]). Raises ValueError naming the field for an unknown body, a
        body without actuators, a wrong length, a non-finite value or one outside the actuator's
        ctrlrange; nothing is written then."""
        writes = []
        for name, values in setpoints.items():
            b = self._body(name, where)
            field = f"{where}.{name}"
            if not b.actuators:
                raise ValueError(f"{field}: body {name!r} has no actuators")
            value = np.asarray(values, dtype=float) if _numeric(values) else None
            if value is None or value.shape != (len(b.actuators),) or not np.all(np.isfinite(value)):
                raise ValueError(f"{field} must be {len(b.actuators)} finite numbers (actuators "
                                 f"{[a.name for a in b.actuators]}), got {values!r}")
            for a, x in zip(b.actuators, value):
                if not a.ctrlrange[0] <= x <= a.ctrlrange[1]:
                    raise ValueError(f"{field}: {float(x)!r} is outside actuator {a.name!r}'s ctrlrange "
                                     f"{a.ctrlrange.tolist()}")
            writes.append(([a.id for a in b.actuators], value))
        for ids, value in writes:
            d.ctrl[ids] = value

    def setpoint_table(self, setpoints: dict, where: str = "controller.setpoints"):
        """The ctrl of the named actuators over time: (ids (k,), times (n,), values (n, k)).

        setpoints = {name: entry}, name an actuator's or a body's (an internal body's or a control
        surface's, without the vehicle's prefix);
        entry for an actuator: a number (held) or a schedule [[t, value], ...]; for a body: one
        number per actuator of ``InternalBody.actuators`` or a schedule [[t, v_1, .., v_k], ...]
        (a servo's target [m or rad], a motor's force or torque [N or N m]; times [s] >= 0 and
        strictly increasing, linear between rows and held outside them). The rows of all entries
        are merged on the union of their times (exact: each is linear between its own rows).
        n = 1 when nothing is scheduled; k = 0 when ``setpoints`` is empty.

        Raises ValueError naming the field (``where``.<name>) for an unknown name, an actuator
        named twice (by itself and by its body), a body without actuators, a wrong shape, a
        non-finite value, times not increasing, or a value outside the actuator's ctrlrange."""
        if not isinstance(setpoints, dict):
            raise ValueError(f"{where} must be an object {{actuator or body name: value or "
                             f"schedule}}, got {setpoints!r}")
        acts = {a.name[len(self.prefix):]: a for b in self.bodies + self.surfaces for a in b.actuators}
        bodies = {b.name[len(self.prefix):]: b for b in self.bodies + self.surfaces}
        columns = {}                     # actuator id -> (Actuator, times (n,), values (n,), field)
        for name, entry in setpoints.items():
            field = f"{where}.{name}"
            if name in acts:
                targets = [acts[name]]
            elif name in bodies:
                targets = list(bodies[name].actuators)
                if not targets:
                    raise ValueError(f"{field}: body {name!r} has no actuators")
            else:
                raise ValueError(f"{field}: no actuator or internal body {name!r}; the model has "
                                 f"actuators {sorted(acts)} and bodies {sorted(bodies)}")
            k = len(targets)
            value = np.asarray(entry, dtype=float) if _numeric(entry) else None
            if value is not None and value.ndim == 2 and value.shape[1] == 1 + k and len(value) >= 1:
                times, rows = value[:, 0], value[:, 1:]
                if np.any(times < 0) or np.any(np.diff(times) <= 0):
                    raise ValueError(f"{field}: the schedule's times must be >= 0 and strictly "
                                     f"increasing, got {times.tolist()}")
            elif value is not None and ((value.shape == () and k == 1)
                                        or (value.shape == (k,) and name not in acts)):
                times, rows = np.zeros(1), value.reshape(1, k)
            else:
                what = "a number" if k == 1 and name in acts else f"{k} numbers (actuators {[a.name for a in targets]})"
                raise ValueError(f"{field} must be {what} or a schedule [[t, {k} value(s)], ...], "
                                 f"got {entry!r}")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{field} must be finite numbers, got {entry!r}")
            for col, a in enumerate(targets):
                lo, hi = a.ctrlrange
                if np.any(rows[:, col] < lo) or np.any(rows[:, col] > hi):
                    raise ValueError(f"{field}: a value is outside actuator {a.name!r}'s ctrlrange "
                                     f"{a.ctrlrange.tolist()}")
                if a.id in columns:
                    raise ValueError(f"{field}: actuator {a.name!r} is already set by "
                                     f"{columns[a.id][3]}")
                columns[a.id] = (a, times, rows[:, col], field)
        ids = np.array(sorted(columns), dtype=int)
        scheduled = [c[1] for c in columns.values() if c[1].size > 1 or c[1][0] != 0]
        times = np.unique(np.concatenate(scheduled)) if scheduled else np.zeros(1)
        values = np.empty((times.size, ids.size))
        for k, i in enumerate(ids):
            _, t_i, v_i, _ = columns[int(i)]
            values[:, k] = np.interp(times, t_i, v_i)
        return ids, times, values

    def angular_velocities(self, m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
        """omega_i (n, 3) [rad/s]: each body's angular velocity relative to the hull, hull axes."""
        R = quat_to_mat(d.xquat[self.hull])
        res = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, self.hull, res, 0)
        omega = res[:3].copy()
        out = np.zeros((len(self.bodies), 3))
        for k, b in enumerate(self.bodies):
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b.id, res, 0)
            out[k] = (res[:3] - omega) @ R
        return out


def _numeric(x) -> bool:
    """True for a number or a (nested) list/array of numbers (not bools or strings)."""
    if isinstance(x, (bool, np.bool_, str, bytes)):
        return False
    if isinstance(x, (list, tuple, np.ndarray)):
        return all(_numeric(v) for v in x)
    return isinstance(x, (int, float, np.integer, np.floating))


def _name(m, obj, i: int) -> str:
    return mujoco.mj_id2name(m, obj, i) or f"#{i}"


def find_hull(m: mujoco.MjModel, prefix: str = "") -> int:
    """The hull's body id: the world child named ``prefix`` + anything with a free joint (the one
    named ``<prefix>hull`` if several). ValueError naming the candidates otherwise."""
    B = mujoco.mjtObj.mjOBJ_BODY
    free = []
    for b in range(1, m.nbody):
        name = _name(m, B, b)
        if m.body_parentid[b] != 0 or not name.startswith(prefix) or m.body_jntnum[b] != 1:
            continue
        if int(m.jnt_type[m.body_jntadr[b]]) == int(_J.mjJNT_FREE):
            free.append(b)
    if len(free) == 1:
        return free[0]
    named = [b for b in free if _name(m, B, b) == prefix + "hull"]
    if len(named) == 1:
        return named[0]
    which = [_name(m, B, b) for b in free]
    raise ValueError(f"the model has {len(free)} free bodies with prefix {prefix!r} ({which}) and "
                     f"none is named {prefix + 'hull'!r}: cannot tell which is the hull")


def _subtree(m, root: int) -> list:
    out = []
    for b in range(root + 1, m.nbody):
        p = b
        while p not in (0, root):
            p = m.body_parentid[p]
        if p == root:
            out.append(b)
    return out


def _kind(joints) -> str:
    kinds = [j.kind for j in joints]
    if not joints:
        return "fixed"
    if kinds == ["slide"]:
        return "slide"
    if kinds == ["hinge"]:
        return "hinge"
    if sorted(kinds) == ["hinge", "slide"] and abs(abs(joints[0].axis @ joints[1].axis) - 1.0) < 1e-12:
        return "slide_hinge"
    if kinds == ["slide"] * 3:
        axes = np.array([j.axis for j in joints])
        if np.allclose(axes @ axes.T, np.eye(3), atol=1e-12):
            return "three_slides"
    return "other"


def _actuator(m, a: int, joint: str) -> Actuator:
    gear = float(m.actuator_gear[a, 0])
    gain, bias = m.actuator_gainprm[a], m.actuator_biasprm[a]
    fixed_gain = int(m.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED)
    no_dyn = int(m.actuator_dyntype[a]) == int(mujoco.mjtDyn.mjDYN_NONE)
    kind, kp, kv = "other", 0.0, 0.0
    if fixed_gain and no_dyn and int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_NONE):
        kind = "motor"
    elif (fixed_gain and no_dyn and int(m.actuator_biastype[a]) == int(mujoco.mjtBias.mjBIAS_AFFINE)
          and gain[0] > 0 and bias[0] == 0 and bias[1] == -gain[0]):
        kind, kp, kv = "position", float(gain[0]), float(-bias[2])
    limited = bool(m.actuator_ctrllimited[a])
    rng = m.actuator_ctrlrange[a].copy() if limited else np.array([-np.inf, np.inf])
    return Actuator(_name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a), a, joint, kind, gear, kp, kv, rng)


def read_mechanism(m: mujoco.MjModel, prefix: str = "") -> Mechanism:
    """The mechanism of vehicle ``prefix`` of model ``m`` (see the module docstring).

    Raises ValueError if no hull is found, an internal body has a ball or free joint, or a joint
    has a non-zero reference position (qpos0; then qpos would not be the displacement).
    """
    O = mujoco.mjtObj
    hull = find_hull(m, prefix)
    jnt = m.body_jntadr[hull]
    bodies = []
    acts_by_joint = {}
    for a in range(m.nu):
        if int(m.actuator_trntype[a]) in (int(mujoco.mjtTrn.mjTRN_JOINT), int(mujoco.mjtTrn.mjTRN_JOINTINPARENT)):
            acts_by_joint.setdefault(int(m.actuator_trnid[a, 0]), []).append(a)
    surfaces = []
    for b in _subtree(m, hull):
        # a control surface is outside the hull, not a mass in it: kept apart
        into = surfaces if is_surface_body(m, b) else bodies
        bname = _name(m, O.mjOBJ_BODY, b)
        joints = []
        for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
            jname = _name(m, O.mjOBJ_JOINT, j)
            t = int(m.jnt_type[j])
            if t not in (int(_J.mjJNT_SLIDE), int(_J.mjJNT_HINGE)):
                raise ValueError(f"joint {jname!r} of internal body {bname!r} is a "
                                 f"{'ball' if t == int(_J.mjJNT_BALL) else 'free'} joint; internal "
                                 f"bodies move on slides and hinges only")
            if m.qpos0[m.jnt_qposadr[j]] != 0:
                raise ValueError(f"joint {jname!r} of internal body {bname!r} has ref "
                                 f"{m.qpos0[m.jnt_qposadr[j]]!r}; internal joints need ref = 0")
            rng = m.jnt_range[j].copy() if m.jnt_limited[j] else np.array([-np.inf, np.inf])
            joints.append(Joint(jname, j, "slide" if t == int(_J.mjJNT_SLIDE) else "hinge",
                                m.jnt_axis[j].copy(), int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j]), rng))
        actuators = tuple(_actuator(m, a, jt.name) for jt in joints for a in acts_by_joint.get(jt.id, []))
        into.append(InternalBody(bname, b, _kind(joints), float(m.body_mass[b]), m.body_ipos[b].copy(),
                                 m.body_inertia[b].copy(), _name(m, O.mjOBJ_BODY, m.body_parentid[b]),
                                 tuple(joints), actuators))
    return Mechanism(hull, _name(m, O.mjOBJ_BODY, hull), m.jnt_qposadr[jnt] + np.arange(7),
                     m.jnt_dofadr[jnt] + np.arange(6), tuple(bodies), prefix, tuple(surfaces))


# ----- the reference's description of the same vehicle -------------------------------------------
def _pose_in_hull(m, hull: int, body: int):
    """(R (3, 3), p (3,)): body ``body``'s frame in the hull's frame at zero joint displacement."""
    R, p = np.eye(3), np.zeros(3)
    chain = []
    while body != hull:
        chain.append(body)
        body = m.body_parentid[body]
    for b in reversed(chain):
        p = p + R @ m.body_pos[b]
        R = R @ quat_to_mat(m.body_quat[b])
    return R, p


def _inertia_in_hull(m, R, b) -> np.ndarray:
    """Body b's rotational inertia about its centre of mass, in hull axes (3, 3)."""
    Ri = R @ quat_to_mat(m.body_iquat[b])
    return Ri @ np.diag(m.body_inertia[b]) @ Ri.T


def _hull(m: mujoco.MjModel, prefix: str, column: bool = False):
    """(mechanism, HydroDescription, m_b, sum m x about the hull origin (3,), J_b about the hull
    origin (3, 3)) of the hull body alone; ValueError for what the reference does not read (a
    water column too unless ``column``: the summary reads it, the reference does not)."""
    from movingmass.mujoco.hydro import HydroDescription

    mech = read_mechanism(m, prefix)
    hydro = HydroDescription.from_model(m, mech.hull)
    if hydro is None:
        raise ValueError(f"body {mech.hull_name!r} carries no hydrodynamics (plugin instance or "
                         f"callback text)")
    if hydro.has_column and not column:
        raise ValueError(f"body {mech.hull_name!r}: a density_profile or compressibility (the water "
                         f"column) is not read into the multi-mass reference yet")
    g = np.asarray(m.opt.gravity, dtype=float)
    if g[0] != 0 or g[1] != 0 or not g[2] < 0:
        raise ValueError(f"the reference needs gravity along -z, the model has {g.tolist()}")
    h = mech.hull
    mass = float(m.body_mass[h])
    Rh = quat_to_mat(m.body_iquat[h])
    moment = mass * m.body_ipos[h]                       # sum m x about the hull origin
    J = Rh @ np.diag(m.body_inertia[h]) @ Rh.T           # about the CG, then moved below
    J = J - mass * _hat(m.body_ipos[h]) @ _hat(m.body_ipos[h])
    return mech, hydro, mass, moment, J


def _engine(m: mujoco.MjModel, mech, hydro) -> dict | None:
    """The hull's buoyancy engine as VehicleParams' ``buoyancy_engine`` (None without one): the
    plugin's ``engine`` actuator, acting on a site of the hull (its position, hull axes), its
    activation range the volume range [m^3] and its ctrl range +- the largest rate [m^3/s]
    (docs/hydrodynamics.md; the layout check_model asks of today's vehicles)."""
    if not hydro.engine:
        return None
    a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, hydro.engine)
    site = int(m.actuator_trnid[a, 0]) if a >= 0 else -1
    if (a < 0 or int(m.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_SITE)
            or m.site_bodyid[site] != mech.hull):
        raise ValueError(f"body {mech.hull_name!r}: the buoyancy engine {hydro.engine!r} must be an "
                         f"actuator on a site of the hull")
    lo, hi = m.actuator_ctrlrange[a]
    if not (m.actuator_ctrllimited[a] and m.actuator_actlimited[a] and lo == -hi):
        raise ValueError(f"body {mech.hull_name!r}: the buoyancy engine {hydro.engine!r} needs a "
                         f"symmetric ctrlrange (its rate) and an actrange (its volume)")
    return {"position": m.site_pos[site].tolist(), "volume_range": m.actuator_actrange[a].tolist(),
            "max_rate": float(hi)}


def _params(m, mech, hydro, mass, moment, J, moving_mass, surfaces=()):
    """The VehicleParams of a hull (m_b, moment, J_b about the origin) carrying moving_mass
    (and ``surfaces``, scenario entries of movingmass.params.Surface)."""
    from movingmass.mujoco.hydro import COEFFICIENTS
    from movingmass.params import VehicleParams

    h = mech.hull
    cg = moment / mass
    kwargs = {}
    if hydro.has_damping:
        kwargs["damping"] = {"linear": hydro.damping_linear.tolist(),
                             "quadratic": hydro.damping_quadratic.tolist()}
    if hydro.has_lift_drag:
        kwargs["lift_drag"] = {"forward_axis": hydro.forward_axis.tolist(),
                               "down_axis": hydro.down_axis.tolist(),
                               **dict(zip(COEFFICIENTS, hydro.coefficients.tolist()))}
    if surfaces:
        kwargs["surfaces"] = list(surfaces)
    engine = _engine(m, mech, hydro)
    if engine is not None:
        kwargs["buoyancy_engine"] = engine
    if hydro.has_column:   # the water column the MJCF's hull carries (vehicle_params only)
        kwargs.update(density_profile=hydro.density_profile, compressibility=hydro.compressibility)
    geoms = [gid for gid in range(m.body_geomadr[h], m.body_geomadr[h] + m.body_geomnum[h])
             if int(m.geom_type[gid]) == int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)]
    semi_axes = m.geom_size[geoms[0]].copy() if geoms else None
    return VehicleParams(
        **({} if semi_axes is None else {"semi_axes": semi_axes}),
        fluid_density=hydro.density, gravity=-float(m.opt.gravity[2]),
        moving_mass=float(moving_mass), hull_cg=cg, hull_centre=hydro.centre,
        hull_inertia=0.5 * (J + J.T), added_inertia=hydro.added_inertia,
        displaced_volume=hydro.volume, hull_mass=mass, **kwargs)


def vehicle_params(m: mujoco.MjModel, prefix: str = ""):
    """The one-mass VehicleParams that summarise a vehicle with any mechanism (what a Scenario
    carries as ``vehicle`` for a model read by its mechanism): the hull with its fixed bodies
    merged (as :func:`reference_system`) and moving_mass the sum of the moving bodies' masses
    (their own inertia is theirs, not the hull's: models/seawing's convention for its battery in
    check_model). A summary (docs/model.md), not the dynamics, which MuJoCo and
    :func:`reference_system` carry; the hull's water column (density_profile, compressibility)
    included. Raises ValueError as :func:`reference_system` (but for the water column)."""
    mech, hydro, mass, moment, J = _hull(m, prefix, column=True)
    moving = 0.0
    for b in mech.bodies:
        c, I_c = _centre_and_inertia(m, mech.hull, b)
        if b.kind == "fixed":
            mass, moment, J = _carry(mass, moment, J, b.mass, c, I_c)
        else:
            moving += b.mass
    return _params(m, mech, hydro, mass, moment, J, moving)


def _centre_and_inertia(m, hull: int, b):
    """Body b's centre of mass (3,) and rotational inertia about it (3, 3), hull axes, at zero
    joint displacement."""
    R, p = _pose_in_hull(m, hull, b.id)
    return p + R @ b.ipos, _inertia_in_hull(m, R, b.id)


def _carry(mass, moment, J, m_i, c, I_c):
    """The hull's (m_b, sum m x, J_b about its origin) with a fixed body (m_i at c, I_c) merged."""
    return mass + m_i, moment + m_i * c, J + I_c - m_i * _hat(c) @ _hat(c)


def reference_system(m: mujoco.MjModel, prefix: str = "", paths: dict | None = None,
                     deflections: dict | None = None, joints=()):
    """The same vehicle for :mod:`movingmass.reference.masses`: (VehicleParams, MassSystem).

    Read from the model: the hull's mass, CG and inertia, its hydrodynamics (the plugin's config
    or the callback's text: density, volume, centre, added inertia, damping, lift/drag) and g.
    Fixed bodies are merged into the hull (mass, CG, inertia: they move with it). A body on three
    orthogonal slides is a :class:`~movingmass.reference.masses.FreeMass` (a point mass at its
    centre of mass; its own inertia, which only translates, is merged into the hull's J_b). Any
    other moving body is a :class:`~movingmass.reference.masses.PrescribedMass` and needs its path
    in ``paths`` = {name (without prefix): (path, spin or None)}; its inertia must be isotropic (the
    reference's spinning inertia s_i). Names are the bodies' without the vehicle's prefix.
    Control surfaces (docs/hydrodynamics.md section 12) become VehicleParams.surfaces at their
    body's pose; one on a deflection hinge is held at ``deflections[name]`` [rad] (the reference
    has no moving surfaces). A ``slide_hinge`` body named in ``joints`` (names without prefix)
    is a :class:`~movingmass.reference.masses.JointMass` instead, force-driven on its own joints
    with its full rigid inertia: its joint coordinates are (slide qpos, hinge qpos), the slide
    along the hinge's axis (refused otherwise).

    Raises ValueError naming the body for: no hydrodynamics on the hull, a buoyancy engine not
    on a hull site or a water column (not read yet), gravity not along -z, a body inside a moving body, a moving body without a path,
    a prescribed body with an anisotropic inertia, or a hinged surface without a deflection.
    """
    from movingmass.reference import masses as mm

    paths = {} if paths is None else dict(paths)
    mech, hydro, mass, moment, J = _hull(m, prefix)
    h = mech.hull
    moving_ids = {b.id for b in mech.moving}
    masses = []
    for b in mech.bodies:
        name = b.name[len(prefix):]
        parent = m.body_parentid[b.id]
        while parent != h:
            if parent in moving_ids:
                raise ValueError(f"internal body {b.name!r} is carried by the moving body "
                                 f"{mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, parent)!r}: "
                                 f"nested mechanisms are not in the reference")
            parent = m.body_parentid[parent]
        c, I_c = _centre_and_inertia(m, h, b)
        if b.kind == "fixed":
            mass, moment, J = _carry(mass, moment, J, b.mass, c, I_c)
        elif b.kind == "three_slides" and name not in paths:
            masses.append(mm.FreeMass(name, b.mass))
            J = J + I_c
        elif name in joints:
            masses.append(_joint_mass(m, h, b, name, c, I_c))
        else:
            if name not in paths:
                raise ValueError(f"internal body {b.name!r} ({b.kind}) moves on joints the "
                                 f"reference's free masses do not have: give its path (paths[{name!r}])")
            if not np.allclose(b.inertia, b.inertia[0], rtol=1e-12, atol=0):
                raise ValueError(f"internal body {b.name!r}: the reference's prescribed bodies "
                                 f"have an isotropic inertia, this one has {b.inertia.tolist()}")
            path, spin = paths.pop(name)
            masses.append(mm.PrescribedMass(name, b.mass, path, inertia=float(b.inertia[0]), spin=spin))
    if paths:
        raise ValueError(f"paths for unknown bodies {sorted(paths)}; the model has "
                         f"{[b.name[len(prefix):] for b in mech.bodies]}")
    params = _params(m, mech, hydro, mass, moment, J, sum(x.mass for x in masses),
                     _reference_surfaces(m, h, prefix, deflections))
    return params, mm.MassSystem(params.arrays(), masses)


def _joint_mass(m: mujoco.MjModel, hull: int, b, name: str, c, I_c):
    """The JointMass of slide_hinge body b (centre of mass c, inertia I_c about it, hull axes, at
    zero displacement): the hinge's axis and anchor in hull axes, the slide along that axis."""
    from movingmass.reference import masses as mm

    if b.kind != "slide_hinge":
        raise ValueError(f"internal body {b.name!r} ({b.kind}): only a slide_hinge body is a JointMass")
    R, p = _pose_in_hull(m, hull, b.id)
    slide = next(j for j in b.joints if j.kind == "slide")
    hinge = next(j for j in b.joints if j.kind == "hinge")
    axis = R @ hinge.axis / np.linalg.norm(hinge.axis)
    if not np.allclose(R @ slide.axis / np.linalg.norm(slide.axis), axis, rtol=0, atol=1e-12):
        raise ValueError(f"internal body {b.name!r}: its slide {slide.name!r} must run along its "
                         f"hinge {hinge.name!r}'s axis (the same direction) for the reference's JointMass")
    anchor = p + R @ m.jnt_pos[hinge.id]
    return mm.JointMass(name, b.mass, tuple(axis), tuple(anchor), tuple(c - anchor), tuple(map(tuple, I_c)))


def _reference_surfaces(m: mujoco.MjModel, hull: int, prefix: str, deflections) -> list:
    """The hull's control surfaces as scenario entries (movingmass.params.Surface), fixed at the
    pose of their body (a hinged one turned by deflections[name] about its hinge axis)."""
    from movingmass.mujoco.surface import FORCE_COEFFICIENTS, model_surfaces
    from movingmass.mujoco.hydro import COEFFICIENTS

    deflections = {} if deflections is None else dict(deflections)
    out = []
    for s in model_surfaces(m):
        if s.hull != hull:
            continue
        name = s.name[len(prefix):]
        R = quat_to_mat(m.body_quat[s.body])            # the surface body's frame in the hull's
        entry = {"name": name, "position": m.body_pos[s.body].tolist(),
                 "forward_axis": (R @ s.description.forward_axis).tolist(),
                 "down_axis": (R @ s.description.down_axis).tolist(),
                 "alpha_range": s.description.alpha_range.tolist(),
                 "beta_range": s.description.beta_range.tolist(),
                 **{k: float(s.description.coefficients[COEFFICIENTS.index(k)])
                    for k in FORCE_COEFFICIENTS}}
        if s.hinge >= 0:
            if name not in deflections:
                raise ValueError(f"surface {s.name!r} turns on hinge "
                                 f"{mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, s.hinge)!r}: "
                                 f"give its deflection for the reference (deflections[{name!r}], rad)")
            entry["deflection"] = {"axis": (R @ m.jnt_axis[s.hinge]).tolist(),
                                   "angle": float(deflections.pop(name))}
        out.append(entry)
    if deflections:
        raise ValueError(f"deflections for unknown surfaces {sorted(deflections)}")
    return out


def with_model_surfaces(params, model: str):
    """(``params`` with the control surfaces that the model folder ``model``'s MJCF carries and
    params does not (a scenario without models/slocum's rudder), fixed at their body's pose, a
    hinged one straight, and their names).

    Straight is where MuJoCo holds such a surface in a run: nothing sets its servo's ctrl (a
    scenario schedules only the surfaces it lists, or a mechanism's), so a position servo at
    ctrl 0 holds the hinge at qpos 0, and the surface's force acts on the hinge's axis (the hinge
    runs through the surface's point, mjplugin/surface.c), so it has no moment to sag it (the
    Slocum's rudder: |qpos| <= 1e-12 rad over 5 s from a yaw-rate start, tests/test_surface.py).
    Such a surface gives no force in a vertical-plane glide, but its force's derivatives (the
    fin's side force against sideslip and yaw rate) are the model's lateral physics, so the
    reference of ``simulate`` and ``glide --stability`` carry it (docs/model.md, ``vehicle.surfaces``).

    Raises ValueError as build_model, and naming the surface where MuJoCo would not hold it
    straight: a hinge without exactly one position servo on it, or with a non-zero ref (qpos0).
    """
    from movingmass.mujoco.model import build_model
    from movingmass.mujoco.surface import model_surfaces
    m = build_model(params, model=model)
    own = {sf.name for sf in params.surfaces}
    extra = [sf for sf in model_surfaces(m) if sf.name not in own]
    if not extra:
        return params, ()
    for sf in extra:
        if sf.hinge < 0:
            continue
        hinge = _name(m, mujoco.mjtObj.mjOBJ_JOINT, sf.hinge)
        acts = [_actuator(m, a, hinge) for a in range(m.nu)
                if int(m.actuator_trntype[a]) in (int(mujoco.mjtTrn.mjTRN_JOINT),
                                                  int(mujoco.mjtTrn.mjTRN_JOINTINPARENT))
                and int(m.actuator_trnid[a, 0]) == sf.hinge]
        q0 = float(m.qpos0[m.jnt_qposadr[sf.hinge]])
        if len(acts) != 1 or acts[0].kind != "position" or q0 != 0.0:
            raise ValueError(f"scenario.model {model!r}: surface {sf.name!r}, which vehicle.surfaces does "
                             f"not list, turns on hinge {hinge!r} ({[(a.name, a.kind) for a in acts]}, ref "
                             f"{q0!r}), where MuJoCo does not hold it straight: the reference cannot fly it "
                             f"(use --model mujoco)")
    entries = [e for hull in sorted({sf.hull for sf in extra})
               for e in _reference_surfaces(m, hull, "", {sf.name: 0.0 for sf in extra
                                                          if sf.hinge >= 0 and sf.hull == hull})]
    entries = [e for e in entries if e["name"] not in own]
    return params.with_(surfaces=[sf.to_dict() for sf in params.surfaces] + entries), tuple(e["name"] for e in entries)


def _hat(x) -> np.ndarray:
    from movingmass._linalg import hat
    return hat(np.asarray(x, dtype=float))
