"""The physical state of one vehicle, shared by every model (reference equations, MuJoCo, tasks).

Frames (docs/model.md): the world is MuJoCo's, z up, gravity along -z; body vectors are in hull
body axes at the body origin (the paper's body coordinate origin).
"""

from __future__ import annotations

from typing import NamedTuple, Sequence

import numpy as np

from movingmass._linalg import matvec, quat_to_mat

__all__ = ["State", "K_DOWN", "gravity_direction", "pitch_from_gravity", "tilt_deg", "stack_states"]

K_DOWN = np.array([0.0, 0.0, -1.0])  # the paper's k, the direction of gravity, in MuJoCo's world


class State(NamedTuple):
    """Physical state, independent of any formulation; every field may carry leading dims (...).

    position b (..., 3) [m] and quaternion q (..., 4) (w, x, y, z; body to world) of the hull;
    angular_velocity Omega (..., 3) [rad/s] and velocity v (..., 3) [m/s] of the body origin, body
    axes, relative to the ground; mass_position r_mbar (..., 3) [m] and mass_velocity r_mbar-dot
    (..., 3) [m/s] of the point mass relative to the hull, body axes; engine_volume dV (...) [m^3],
    the buoyancy engine's displaced-volume change (0 for a vehicle without one).
    """

    position: np.ndarray
    quaternion: np.ndarray
    angular_velocity: np.ndarray
    velocity: np.ndarray
    mass_position: np.ndarray
    mass_velocity: np.ndarray
    engine_volume: np.ndarray | float = 0.0

    def at(self, k) -> "State":
        """Sample k of a trajectory (every field indexed along its first axis)."""
        return State(*(np.asarray(f)[k] for f in self))


def stack_states(states: Sequence[State]) -> State:
    """One State of arrays with a new leading axis (T, ...) from a sequence of States."""
    return State(*(np.stack([np.asarray(f, dtype=float) for f in fields]) for fields in zip(*states)))


def gravity_direction(q: np.ndarray) -> np.ndarray:
    """Gamma = R^T k (..., 3): the direction of gravity in body axes, for quaternions (..., 4)."""
    q = np.asarray(q, dtype=float)
    return matvec(np.swapaxes(quat_to_mat(q), -1, -2), np.broadcast_to(K_DOWN, q.shape[:-1] + (3,)))


def pitch_from_gravity(gamma: np.ndarray) -> np.ndarray:
    """Pitch theta = asin(-Gamma_1) [rad], nose up positive (a dive has theta < 0), shape (...,),
    from the direction of gravity in body axes Gamma (..., 3) (``gravity_direction``): the
    elevation of the body 1-axis above the horizontal, in [-pi/2, pi/2].

    -Gamma_1 is clipped to [-1, 1]: a unit Gamma from a rotation matrix may carry |Gamma_1| = 1 +
    a few eps at +-90 deg, where arcsin would give NaN. A (3,) Gamma gives a 0-d array (callers
    wanting a Python float write float(...)).
    """
    gamma = np.asarray(gamma)
    return np.arcsin(np.clip(-gamma[..., 0], -1.0, 1.0))


def tilt_deg(quaternion: np.ndarray) -> np.ndarray:
    """Angle between the body 3-axis and the downward vertical [deg], shape (...,)."""
    return np.degrees(np.arccos(np.clip(gravity_direction(quaternion)[..., 2], -1.0, 1.0)))
