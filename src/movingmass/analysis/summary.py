"""Numbers that describe a run: attitude, mass travel and the conserved quantities' drift."""

from __future__ import annotations

import numpy as np

from movingmass.reference.equations import casimirs1, hamiltonian1, reduced_of, state_to_case1
from movingmass.state import State, tilt_deg   # tilt_deg is state's; still importable from here
from movingmass.scenario import Scenario

__all__ = ["tilt_deg", "summarize"]


def _first_exit(scenario: Scenario, t: np.ndarray, r: np.ndarray):
    """First sample time [s] with r_mbar outside the hull ellipsoid, or None."""
    v = scenario.vehicle
    outside = np.sum(((r - v.hull_centre) / v.semi_axes) ** 2, axis=-1) >= 1.0
    return float(t[np.argmax(outside)]) if np.any(outside) else None


def summarize(scenario: Scenario, t: np.ndarray, states: State) -> dict:
    """A JSON-ready summary; the energy drift is given only for conservative controllers."""
    p = scenario.vehicle.arrays()
    x1 = reduced_of(state_to_case1(states, p))
    cas = casimirs1(x1)
    tilt = tilt_deg(states.quaternion)
    out = {
        "t_final": float(t[-1]),
        "samples": int(t.size),
        "final_position": states.position[-1].tolist(),
        "final_tilt_deg": float(tilt[-1]),
        "max_tilt_deg": float(tilt.max()),
        "max_mass_offset": float(np.abs(states.mass_position - states.mass_position[0]).max()),
        # The reference model has no hull walls (the MuJoCo model's sliders stop the mass): say
        # when the point mass first left the hull ellipsoid, so such a run is not read as physics.
        "mass_left_hull_at": _first_exit(scenario, t, states.mass_position),
        "casimir_drift": np.abs(cas - cas[0]).max(axis=0).tolist(),
    }
    # A mechanism's bodies and servos are not in the one-mass Hamiltonian: no energy drift there.
    if scenario.controller.type in ("potential_shaping", "none") and not scenario.mechanism:
        k = np.asarray(scenario.controller.K) if scenario.controller.type != "none" else np.zeros(3)
        r = states.mass_position
        energy = hamiltonian1(x1, p) + 0.5 * np.sum(k * r * r, axis=-1)
        out["energy_drift"] = float(np.abs(energy - energy[0]).max())
        out["energy_scale"] = float(np.abs(energy).max())
    return out
