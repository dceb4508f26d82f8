"""The reference model of a scenario whose vehicle is read by its mechanism (docs/model.md,
"The reference of a mechanism scenario"): its MJCF read into :mod:`movingmass.reference.masses`
and integrated by DOP853, so that ``movingmass simulate --model reference`` flies it too.

MuJoCo reads the model (the masses, their joints' kinematics and the actuators); the dynamics
are the reference's, with no MuJoCo. What the reference can hold:

- a moving body whose every joint carries a position servo at a constant set-point: a prescribed
  point mass at the centre of mass its joints give at the set-points (an ideal servo: MuJoCo's
  servo sags from it by load / kp), which must also be where ``initial.masses`` starts it, at rest;
- a body on three slides with motors: a free point mass pushed by them (constant ctrl or a
  schedule in ``controller.setpoints``, linear between rows as MuJoCo's);
- a body on a slide and a hinge about the same axis (the eccentric battery) with a motor on each
  joint (constant or scheduled ctrl): a rigid body on those joints (a JointMass, its full inertia), pushed
  along the slide and turned about the hinge by them, started at ``initial.masses``;
- fixed bodies (merged into the hull) and control surfaces, a hinged one at its servo's set-point
  if that is 0 (where MuJoCo starts it: ``initial.masses`` names no surface);
- the MJCF's buoyancy engine pumped by ``controller.pump_rate`` (or ``engine_volume_schedule``),
  and ``environment.current`` (the run integrated in the frame of the water), as the one-mass
  reference does (:func:`movingmass.reference.masses.trajectory`).

A prescribed body's own rotational inertia is the reference's isotropic one (reference_system
refuses another); it does not turn relative to the hull (constant set-points: a servo's schedule
is refused, as is a scheduled surface). Anything else is
refused with a one-line ValueError naming the field.
"""

from __future__ import annotations

import mujoco
import numpy as np

from movingmass.reference import masses as mm
from movingmass.state import State

__all__ = ["simulate_mechanism_reference"]


def _setpoints(mech, setpoints: dict):
    """(ctrl {actuator id: ctrl at t = 0}, schedule(id) -> (t -> ctrl) or None where constant)
    of controller.setpoints (0 where not named; schedules linear between rows, held outside)."""
    ids, times, values = mech.setpoint_table(setpoints, "scenario.controller.setpoints")
    ctrl = {int(i): float(np.interp(0.0, times, values[:, k])) for k, i in enumerate(ids)}
    columns = {int(i): np.ascontiguousarray(values[:, k]) for k, i in enumerate(ids)
               if np.any(values[:, k] != values[0, k])}

    def schedule(i: int):
        if i not in columns:
            return None
        return lambda t, c=columns[i]: float(np.interp(t, times, c))
    return ctrl, schedule


def _held(actuators, schedule) -> None:
    """ValueError naming the field if a servo (held ideal at its set-point) is scheduled."""
    for a in actuators:
        if schedule(a.id) is not None:
            raise ValueError(f"scenario.controller.setpoints: {a.name!r} is a position servo, which "
                             f"the reference holds at a constant set-point (an ideal servo); a "
                             f"schedule for it is not in the reference (use --model mujoco)")


def _motor_forces(m, actuators, ctrl, schedule, coefficients):
    """t -> sum_a coefficient_a * ctrl_a(t) (the motors' joint forces, each gear * gain * ctrl
    times its coefficient: an axis (3,) or a unit vector of the joints (2,))."""
    parts = [(np.asarray(c, dtype=float) * a.gear * float(m.actuator_gainprm[a.id, 0]),
              ctrl.get(a.id, 0.0), schedule(a.id)) for a, c in zip(actuators, coefficients)]
    const = sum((c * v for c, v, f in parts if f is None), np.zeros(len(coefficients[0])))
    timed = [(c, f) for c, _, f in parts if f is not None]
    if not timed:
        return lambda t: const
    return lambda t: const + sum(c * f(t) for c, f in timed)


def _joints_of(masses: dict, name: str, key: str, k: int) -> np.ndarray:
    entry = masses.get(name, {})
    return np.asarray(entry.get(key, np.zeros(k)), dtype=float).reshape(k)


def _build(m: mujoco.MjModel, masses: dict, setpoints: dict):
    """(mechanism, VehicleParams, MassSystem, initial (positions (n, 3), velocities (n, 3)) of the
    system's masses and (joints, joint velocities) (n_joint, 2) of its JointMasses (None without),
    (forces(t) (n_free, 3), drive(t) (n_joint, 2)): the motors' at time t, watch) of the model
    with the scenario's fields."""
    from movingmass.mujoco.mechanism import read_mechanism, reference_system

    mech = read_mechanism(m)
    ctrl, schedule = _setpoints(mech, setpoints)
    d = mujoco.MjData(m)
    for b in mech.moving:   # the bodies where initial.masses puts them (kinematics only)
        d.qpos[b.qpos] = _joints_of(masses, b.name, "joints", len(b.joints))
    mujoco.mj_kinematics(m, d)
    start = dict(zip(mech.names, mech.positions(d)))
    paths, free, r0, v0, joint, watch = {}, {}, {}, {}, {}, {}
    for b in mech.moving:
        kinds = [a.kind for a in b.actuators]
        q0 = _joints_of(masses, b.name, "joints", len(b.joints))
        qd0 = _joints_of(masses, b.name, "joint_velocities", len(b.joints))
        field = f"scenario.initial.masses.{b.name}"
        if len(b.actuators) == len(b.joints) and all(k == "position" for k in kinds) \
                and sorted(a.joint for a in b.actuators) == sorted(j.name for j in b.joints):
            _held(b.actuators, schedule)
            by_joint = {a.joint: ctrl.get(a.id, 0.0) for a in b.actuators}
            q_set = np.array([by_joint[j.name] for j in b.joints])
            if np.abs(q0 - q_set).max() > 1e-12 or np.abs(qd0).max() > 0:
                raise ValueError(f"{field}: the reference holds {b.name!r} at its servos' set-points "
                                 f"{q_set.tolist()} (an ideal servo); start it there at rest "
                                 f"(joints {q0.tolist()}, joint_velocities {qd0.tolist()})")
            paths[b.name] = (mm.fixed_path(start[b.name]), None)
        elif b.kind == "three_slides" and kinds == ["motor"] * 3 and len(b.actuators) == 3:
            # The three slides' joint forces gear * gain * ctrl along their axes (hull axes).
            R = d.xmat[mech.hull].reshape(3, 3)
            axes_of = [R.T @ d.xaxis[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, a.joint)]
                       for a in b.actuators]
            free[b.name] = _motor_forces(m, b.actuators, ctrl, schedule, axes_of)
            axes = np.array([R.T @ d.xaxis[j.id] for j in b.joints])
            v0[b.name] = axes.T @ qd0
            # its joints' qpos from its centre of mass: q = axes (r - r at q = 0)
            watch[b.name] = lambda r, _, axes=axes, zero=start[b.name] - axes.T @ q0: (r - zero) @ axes.T
        elif (b.kind == "slide_hinge" and kinds == ["motor"] * 2
              and sorted(a.joint for a in b.actuators) == sorted(j.name for j in b.joints)):
            # (slide, hinge) order, the JointMass's (x, theta): the joints' forces gear * gain * ctrl
            order = [next(k for k, j in enumerate(b.joints) if j.kind == kind) for kind in ("slide", "hinge")]
            slot = {b.joints[k].name: np.eye(2)[n] for n, k in enumerate(order)}   # its row of tau
            joint[b.name] = (_motor_forces(m, b.actuators, ctrl, schedule, [slot[a.joint] for a in b.actuators]),
                             q0[order], qd0[order])
            watch[b.name] = lambda _, jq, back=np.argsort(order): jq[:, back]
        else:
            raise ValueError(f"scenario.model: internal body {b.name!r} ({b.kind}, actuators "
                             f"{[(a.name, a.kind) for a in b.actuators]}) is not in the reference: it "
                             f"holds bodies on position servos and moves point masses on three slides "
                             f"and slide-and-hinge bodies with motors (use --model mujoco)")
    deflections = {}
    for s in mech.surfaces:
        _held(s.actuators, schedule)
        for a in s.actuators:
            if a.kind != "position":
                raise ValueError(f"scenario.model: surface {s.name!r}'s actuator {a.name!r} is a "
                                 f"{a.kind}; the reference holds a surface at a servo's set-point")
            deflections[s.name] = ctrl.get(a.id, 0.0)
            if deflections[s.name] != 0.0:   # initial.masses does not name surfaces: they start at 0
                raise ValueError(f"scenario.controller.setpoints.{a.name}: the reference holds surface "
                                 f"{s.name!r} at its set-point from the start, where MuJoCo's starts "
                                 f"at 0 and turns; only a set-point 0 is the same vehicle in both")
    params, system = reference_system(m, paths=paths, deflections=deflections, joints=tuple(joint))
    n = len(system.masses)
    rs, rds = np.zeros((n, 3)), np.zeros((n, 3))
    for i, x in enumerate(system.masses):
        rs[i] = start[x.name]
        rds[i] = v0.get(x.name, np.zeros(3))
    pushes = [free[system.masses[i].name] for i in system.free]
    names = [system.masses[i].name for i in system.joint]
    turns = [joint[k][0] for k in names]
    forces = lambda t: np.array([f(t) for f in pushes]).reshape(-1, 3)   # noqa: E731
    drive = lambda t: np.array([f(t) for f in turns]).reshape(-1, 2)     # noqa: E731
    jq = np.array([joint[k][1] for k in names]).reshape(-1, 2) if names else None
    jqd = np.array([joint[k][2] for k in names]).reshape(-1, 2) if names else None
    return mech, params, system, (rs, rds, jq, jqd), (forces, drive), watch


def _one_mass_state(system, s: mm.MassesState) -> State:
    """The State of a MassesState: mass_position / mass_velocity the system's masses' centre of
    mass and its velocity (MuJoCo's VehicleLayout.state on a mechanism; leading dims allowed)."""
    w = np.array([x.mass for x in system.masses])
    return State(s.position, s.quaternion, s.angular_velocity, s.velocity,
                 np.einsum("i,...ij->...j", w, s.mass_positions) / w.sum(),
                 np.einsum("i,...ij->...j", w, s.mass_velocities) / w.sum(), s.engine_volume)


def _check_joint_ranges(mech, system, t, r, jq, watch) -> None:
    """SimulationDiverged if a force-driven body (a free mass on three slides, a JointMass) left
    a joint's range (MuJoCo's limit, which the reference, with no walls, does not have) at a
    sample: past it the two are different models (checked at the samples, as the one-mass
    check_mass_in_box). r (T, n, 3), jq (T, n_joint, 2) or None; watch {name: (r_i, jq_i) ->
    joint values (T, k) in the body's joint order}."""
    from movingmass.errors import SimulationDiverged
    joint_index = {system.masses[i].name: j for j, i in enumerate(system.joint)}
    for i, x in enumerate(system.masses):
        if x.name not in watch:
            continue
        body = mech[x.name]
        values = watch[x.name](r[:, i], None if jq is None or x.name not in joint_index
                               else jq[:, joint_index[x.name]])
        for k, joint in enumerate(body.joints):
            lo, hi = joint.range
            outside = (values[:, k] < lo) | (values[:, k] > hi)
            if np.any(outside):
                n = int(np.argmax(outside))
                raise SimulationDiverged(
                    f"internal body {body.name!r} reached the end of joint {joint.name!r} (range "
                    f"[{lo:.6g}, {hi:.6g}]) at t = {t[n]:.6g} s, at {values[n, k]:.6g} (reference): past "
                    f"it the reference (no joint limits) and MuJoCo are different models; start or "
                    f"drive the body so that it stays inside, shorten t_final, or use --model mujoco")


def simulate_mechanism_reference(scenario, model: mujoco.MjModel):
    """(State (T, ...) at scenario.times, internal {"internal/<name>/position": (T, 3),
    ".../velocity": (T, 3)}) of the scenario (read by its mechanism) by the several-mass
    reference. The State's mass_position / mass_velocity are the moving bodies' centre of mass
    and its velocity, as MuJoCo's VehicleLayout gives them; fixed bodies' rows are constant.

    environment.current runs in the frame of the water and controller.pump_rate (or
    engine_volume_schedule) drives the MJCF's buoyancy engine, as in the one-mass reference
    (:func:`movingmass.reference.masses.trajectory`); the pump is handed the ground-frame State.

    Raises ValueError naming the field for what the reference cannot hold (module docstring);
    SimulationDiverged if the integration fails or a force-driven body leaves its joints' ranges.
    """
    mech, params, system, (rs, rds, jq, jqd), (forces, drive), watch = _build(
        model, scenario.masses, scenario.controller.setpoints)
    ini = scenario.initial
    t = scenario.times
    scenario_pump = scenario.controller.build_pump()
    pump = None if scenario_pump is None else (lambda t_, s: scenario_pump(t_, _one_mass_state(system, s)))
    out = mm.trajectory(system, mm.MassesState(ini.position, ini.quaternion, ini.angular_velocity,
                                               ini.velocity, rs, rds, float(ini.engine_volume), jq, jqd),
                        t, control=lambda t_, s: forces(t_), pump=pump, current=scenario.current,
                        drive=lambda t_, s: drive(t_))
    r = np.array([s.mass_positions for s in out])        # (T, n, 3)
    rd = np.array([s.mass_velocities for s in out])
    _check_joint_ranges(mech, system, t, r, None if not system.joint else
                        np.array([s.joint_positions for s in out]), watch)
    states = _one_mass_state(system, mm.MassesState(
        np.array([s.position for s in out]), np.array([s.quaternion for s in out]),
        np.array([s.angular_velocity for s in out]), np.array([s.velocity for s in out]), r, rd,
        np.array([s.engine_volume for s in out])))
    internal = {}
    index = {x.name: i for i, x in enumerate(system.masses)}
    d = mujoco.MjData(model)
    mujoco.mj_kinematics(model, d)
    fixed = dict(zip(mech.names, mech.positions(d)))
    for b in mech.bodies:
        if b.name in index:
            internal[f"internal/{b.name}/position"] = r[:, index[b.name]]
            internal[f"internal/{b.name}/velocity"] = rd[:, index[b.name]]
        else:
            internal[f"internal/{b.name}/position"] = np.broadcast_to(fixed[b.name], (t.size, 3)).copy()
            internal[f"internal/{b.name}/velocity"] = np.zeros((t.size, 3))
    return states, internal
