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
``other``. The hydrodynamics plugin concerns the hull alone; this module only reads.

:class:`movingmass.mujoco.layout.VehicleLayout` keeps its own fixed-name fast path for today's
one-mass vehicles (tests/test_mechanism.py checks that both read the same addresses there).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from movingmass._linalg import quat_to_mat

__all__ = ["Joint", "Actuator", "InternalBody", "Mechanism", "read_mechanism", "find_hull"]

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
        qvel of its joints in model order [m or rad, m/s or rad/s]). <name> is the body's name
        without the vehicle's prefix. Needs mj_forward (positions and d.cvel)."""
        out = {}
        r, rd = self.positions(d), self.velocities(m, d)
        for k, b in enumerate(self.bodies):
            key = "internal/" + b.name[len(self.prefix):] + "/"
            out[key + "position"], out[key + "velocity"] = r[k], rd[k]
            if b.joints:
                out[key + "joints"] = d.qpos[b.qpos].copy()
                out[key + "joint_velocities"] = d.qvel[b.dofs].copy()
        return out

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
    for b in _subtree(m, hull):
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
        bodies.append(InternalBody(bname, b, _kind(joints), float(m.body_mass[b]), m.body_ipos[b].copy(),
                                   m.body_inertia[b].copy(), _name(m, O.mjOBJ_BODY, m.body_parentid[b]),
                                   tuple(joints), actuators))
    return Mechanism(hull, _name(m, O.mjOBJ_BODY, hull), m.jnt_qposadr[jnt] + np.arange(7),
                     m.jnt_dofadr[jnt] + np.arange(6), tuple(bodies), prefix)
