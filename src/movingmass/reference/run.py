"""Run a Scenario with the reference integrator (DOP853 on the Case 1 equations (1)-(2))."""

from __future__ import annotations

import numpy as np

from movingmass.reference.equations import case1_rhs, case1_to_state, state_to_case1
from movingmass.state import State
from movingmass.reference.integrate import reference
from movingmass.scenario import Scenario

__all__ = ["simulate_reference"]


def simulate_reference(scenario: Scenario, progress=None) -> State:
    """States at ``scenario.times`` as a State of arrays with leading dimension T.

    A current or a pump schedule runs through movingmass.reference.water (the frame of the
    water, where the current vanishes); otherwise DOP853 integrates the ground-frame state.
    """
    p = scenario.vehicle.arrays()
    pump = scenario.controller.build_pump()
    if pump is not None or np.any(np.asarray(scenario.current) != 0):
        from movingmass.reference.water import reference_in_current
        return reference_in_current(p, scenario.initial, scenario.times, scenario.current,
                                    scenario.controller.build(), pump, progress=progress)
    from movingmass.reference.ocean import row_coordinate
    y = reference(case1_rhs, state_to_case1(scenario.initial, p), scenario.times, p,
                  scenario.controller.build(), progress=progress, rows=row_coordinate(p))
    return case1_to_state(y, p)
