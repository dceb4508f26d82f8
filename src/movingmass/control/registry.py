"""The vehicle's control laws by name: what a scenario's ``controller.type`` means.

A scenario names its law and gives its numbers (docs/model.md); :func:`build_controller` turns
them into the callable u(t, State) -> (3,) [N] of :mod:`movingmass.control.laws`. A new law is
one function in laws.py and one entry here (its scenario fields are parsed in scenario.py).
"""

from __future__ import annotations

from typing import Callable

from movingmass.control.laws import (damped_potential_shaping, hold_mass, hold_mass_schedule, potential_shaping,
                                     zero_control)

__all__ = ["CONTROLLERS", "build_controller"]



def _hold(K, D, setpoint, feedforward, setpoint_schedule):
    if setpoint_schedule:   # a recorded set-point ((t, x, y, z), ...) replaces the fixed one
        return hold_mass_schedule(setpoint_schedule, feedforward, K, D)
    return hold_mass(setpoint, feedforward, K, D)


# name -> builder(K, D, setpoint, feedforward, setpoint_schedule): each takes the fields it uses.
# The order is the order the scenario's error message lists them in.
CONTROLLERS: dict[str, Callable] = {
    "potential_shaping": lambda K, D, setpoint, feedforward, schedule: potential_shaping(K),
    "damped_potential_shaping": lambda K, D, setpoint, feedforward, schedule: damped_potential_shaping(K, D),
    "hold": _hold,
    "none": lambda K, D, setpoint, feedforward, schedule: zero_control,
}


def build_controller(name: str, K=(0.0, 0.0, 0.0), D=(0.0, 0.0, 0.0), setpoint=(0.0, 0.0, 0.0),
                     feedforward=(0.0, 0.0, 0.0), setpoint_schedule=()):
    """The law ``name`` (a key of :data:`CONTROLLERS`) with gains K (3,) [N/m], D (3,) [N s/m]
    and, for "hold", setpoint (3,) [m] or setpoint_schedule ((t, x, y, z), ...) [s, m] (empty:
    the fixed setpoint) and feedforward (3,) [N]: a callable u(t, State) -> (3,) [N].

    Raises ValueError naming ``controller.type`` for an unknown name, and the law's own
    ValueError for bad gains.
    """
    try:
        builder = CONTROLLERS[name]
    except (KeyError, TypeError):
        raise ValueError(f"controller.type must be one of {tuple(CONTROLLERS)}, got {name!r}") from None
    return builder(K, D, setpoint, feedforward, setpoint_schedule)
