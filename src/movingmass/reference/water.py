"""A uniform, constant current as a change of frame (Galilean invariance).

The water moves with the constant world-frame velocity c [m/s]. In the frame that moves with the
water (origin at c t, axes parallel to the world's), the water is at rest and the problem is
exactly the still-water one: the frame is inertial (c is constant), gravity is unchanged, and every
hydrodynamic term (added-mass momenta, damping, lift/drag) depends on the velocity relative to
the water, which is the velocity in that frame. So the reference equations are integrated in the
water frame and the result is mapped back:

    b = b' + c t,   v = v' + R^T c    (Omega, q, r_mbar, r_mbar-dot, dV unchanged)

(docs/model.md, "Current"). Controllers and pumps are written for the ground frame; the wrappers
here hand them the ground-frame State at every call.
"""

from __future__ import annotations

import functools

import numpy as np

from movingmass._linalg import matvec, quat_to_mat
from movingmass.params import DynamicsArrays
from movingmass.reference import equations as E
from movingmass.reference.integrate import reference
from movingmass.state import State

__all__ = ["to_water_frame", "from_water_frame", "ground_frame_callable", "reference_in_current"]


def _shift(state: State, t, current, sign: float) -> State:
    c = np.asarray(current, dtype=float)
    t = np.asarray(t, dtype=float)
    r_t = np.swapaxes(quat_to_mat(state.quaternion), -1, -2)
    c_body = matvec(r_t, np.broadcast_to(c, np.shape(state.velocity)))
    return state._replace(position=state.position + sign * c * t[..., None],
                          velocity=state.velocity + sign * c_body)


def to_water_frame(state: State, t, current) -> State:
    """The State seen from the frame moving with the water: b' = b - c t, v' = v - R^T c.

    state: ground-frame State (any leading dims); t: time(s) [s], scalar or broadcastable to the
    State's batch shape (e.g. (T,) for a trajectory); current: c (3,) or (..., 3) [m/s], world.
    """
    return _shift(state, t, current, -1.0)


def from_water_frame(state: State, t, current) -> State:
    """The inverse of :func:`to_water_frame`: b = b' + c t, v = v' + R^T c."""
    return _shift(state, t, current, +1.0)


def ground_frame_callable(f, current):
    """Wrap a control u(t, State) or pump(t, State) written for the ground frame so that it can be
    called with the water-frame State of the integration (it sees from_water_frame(state, t, c))."""
    def wrapped(t, state: State):
        return f(t, from_water_frame(state, t, current))
    wrapped.__wrapped__ = f
    return wrapped


def reference_in_current(params: DynamicsArrays, initial: State, t, current, control=E.zero_control,
                         pump=None, case: int = 1, **kwargs) -> State:
    """DOP853 reference run in a uniform current; returns the ground-frame States at the times t.

    params: unbatched DynamicsArrays; initial: ground-frame State at t[0]; current: c (3,) [m/s];
    control, pump: ground-frame callables (see :func:`ground_frame_callable`); case: 1 or 2 (the
    momentum formulation); kwargs go to :func:`movingmass.reference.integrate.reference`.
    """
    if case not in (1, 2):
        raise ValueError(f"case must be 1 or 2, got {case!r}")
    c = np.asarray(current, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"current must be a finite world-frame vector of shape (3,), got {current!r}")
    t = np.asarray(t, dtype=float)
    rhs, to_y, to_state = ((E.case1_rhs, E.state_to_case1, E.case1_to_state) if case == 1 else
                           (E.case2_rhs, E.state_to_case2, E.case2_to_state))
    if pump is not None:
        rhs = functools.partial(rhs, pump=ground_frame_callable(pump, c))
    if params.has_ocean:   # the water column stays with the ground: it needs the ground's height
        rhs = functools.partial(rhs, current=c)
    y0 = to_y(to_water_frame(initial, t[0], c), params)
    if params.has_ocean:   # restart at the column's rows, met at the ground's height
        from movingmass.reference.ocean import row_coordinate
        kwargs.setdefault("rows", row_coordinate(params, c))
    y = reference(rhs, y0, t, params, ground_frame_callable(control, c), **kwargs)
    return from_water_frame(to_state(y, params), t, c)
