"""The terms beyond the ideal fluid in MuJoCo (plugin and callback) against the reference.

Damping, lift/drag, the buoyancy engine, a heavy hull and a uniform current, each alone and all
together (movingmass.analysis.validation.fluid_cases): RK4 at 1 ms against DOP853 at 1e-12 on the
paper's momentum equations with the external wrench, written independently
(movingmass.reference.forces and .water). Galilean invariance and drift with the current are
exact up to round-off of the shifted positions.

Horizon and bound: here 5 s at 1e-9 (`movingmass validate` and docs/validation.md run the same
cases over 20 s at the validation's 1e-8). RK4's global error over 5 s is 1.6e-11 - 3.2e-10
(measured for every case with the plugin, and all_terms with the callback: mass position
2.1e-10 - 2.4e-10, the damped case's orientation 3.2e-10), so 1e-9 keeps a 3x margin; the
reference's own error (~1e-12) is far below. The short runs still test every term: each moves
the trajectory by >= 1e6 x the bound over the 5 s (measured 2.9e-2 - 1.2 m;
test_each_term_changes_the_motion).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from movingmass.analysis import validation as V
from movingmass.mujoco import plugin
from movingmass.mujoco.simulate import simulate_mujoco
from movingmass.reference.equations import hydrodynamic_power, total_energy
from movingmass.scenario import default_scenario

T_SHORT = 5.0   # s: the horizon of these runs (module docstring)
BOUND = 1e-9    # m and rad, for position, orientation and mass_position over T_SHORT
CASES = {c.name: dataclasses.replace(c, t_final=T_SHORT) for c in V.fluid_cases()}
BACKENDS = ["plugin", "callback"] if plugin.load() else ["callback"]
# Every case with the plugin; the callback (~20x slower per step) on all_terms, which has every
# term at once; tests/test_hydro_description.py holds the two to 1e-12 at random states with
# every term on, and `movingmass validate --hydro callback` runs every case (docs/validation.md).
RUNS = [(name, BACKENDS[0]) for name in CASES] + ([("all_terms", "callback")] if len(BACKENDS) > 1 else [])


@pytest.fixture(scope="module")
def references():
    return {}


def _reference(references, name):
    if name not in references:
        references[name] = V.run_reference(CASES[name])
    return references[name]


@pytest.mark.parametrize("name, hydro", RUNS)
def test_mujoco_matches_the_reference_with_each_term(references, name, hydro):
    ref = _reference(references, name)
    err = V.max_errors(ref, V.run_case(CASES[name], hydro=hydro))
    for key in V.BOUNDS:
        assert err[key] <= BOUND, (name, hydro, err)


def test_each_term_changes_the_motion(references):
    """The cases test something: over the same 5 s each term moves the trajectory (the ideal
    fluid's, same start and control) by >= 1e6 x the bound the runs are held to."""
    assert all(c.t_final == T_SHORT for c in CASES.values())
    base = V.run_reference(dataclasses.replace(CASES["damping"], params=default_scenario().vehicle))
    for name in CASES:
        moved = V.max_errors(base, _reference(references, name))
        assert max(moved["position"], moved["mass_position"]) >= 1e6 * BOUND, (name, moved)


# The callback's runs of the two current tests are the slow tier's (~8 s of CPU each, 5 s at
# ~20x the plugin's cost per step); the plugin's stay in the fast tier.
BACKENDS_TIERED = [pytest.param(b, marks=pytest.mark.slow) if b == "callback" else b for b in BACKENDS]


@pytest.mark.parametrize("hydro", BACKENDS_TIERED)
def test_a_current_is_a_change_of_frame(hydro):
    """In a uniform current c, starting with the ground velocity of the still-water run plus c,
    the run is the still-water run carried along: positions shifted by c t, body velocities by
    R^T c, everything else equal. RK4 commutes with that shift, so the only difference is the
    round-off of positions ~|c| t = 1.5 m (1e-15 relative, a few thousand steps): bound 1e-11 m."""
    sc = default_scenario()
    c = np.array(V.CROSS_CURRENT)
    params = sc.vehicle.with_(damping=V.DAMPING, lift_drag=V.LIFT_DRAG)
    t = np.linspace(0.0, 5.0, 51)
    still = simulate_mujoco(params, sc.initial, t, sc.controller.build(), hydro=hydro)
    from movingmass._linalg import quat_to_mat
    R0 = quat_to_mat(sc.initial.quaternion)
    moving = simulate_mujoco(params, sc.initial._replace(velocity=sc.initial.velocity + R0.T @ c), t,
                             sc.controller.build(), hydro=hydro, current=c)
    np.testing.assert_allclose(moving.position, still.position + c * t[:, None], rtol=0, atol=1e-11)
    np.testing.assert_allclose(moving.quaternion, still.quaternion, rtol=0, atol=1e-12)
    np.testing.assert_allclose(moving.mass_position, still.mass_position, rtol=0, atol=1e-12)
    Rt = np.swapaxes(quat_to_mat(still.quaternion), -1, -2)
    np.testing.assert_allclose(moving.velocity, still.velocity + Rt @ c, rtol=0, atol=1e-11)


@pytest.mark.parametrize("hydro", BACKENDS_TIERED)
def test_released_at_rest_in_the_water_it_drifts_with_it(hydro):
    """Neutral, at rest relative to the current, the mass at the centre of buoyancy held against
    its weight (u = -mbar g Gamma): no net force or moment on anything, so the hull moves at
    exactly c (the only error: round-off of the position sums)."""
    p = default_scenario().vehicle.with_(damping=V.DAMPING, lift_drag=V.LIFT_DRAG)
    c = np.array([0.2, -0.1, 0.05])
    s0 = default_scenario().initial._replace(angular_velocity=np.zeros(3), mass_velocity=np.zeros(3),
                                             mass_position=np.zeros(3))
    from movingmass._linalg import quat_to_mat
    s0 = s0._replace(velocity=quat_to_mat(s0.quaternion).T @ c)
    t = np.linspace(0.0, 5.0, 6)
    from movingmass.state import gravity_direction
    hold = lambda t_, s: -p.moving_mass * p.gravity * gravity_direction(s.quaternion)  # noqa: E731
    run = simulate_mujoco(p, s0, t, hold, hydro=hydro, current=c)
    np.testing.assert_allclose(run.position, c * t[:, None], rtol=0, atol=1e-12)
    # Weight and buoyancy (~700 N each) cancel to eps m g ~ 2e-13 N; over J ~ 13 kg m^2 and 5 s
    # that is ~1e-13 rad/s of spin (measured 7e-14 after 10 s): bound 1e-12.
    np.testing.assert_allclose(run.angular_velocity, 0.0, atol=1e-12)


def test_dissipation_identity_in_mujoco():
    """MuJoCo's run of the damped, lift/drag vehicle (engine fixed, no control power: the mass
    is held by a spring, whose energy counts): the mechanical energy lost equals the integral of
    the hydrodynamic power, computed with the reference's independent formulas from MuJoCo's
    states. Trapezoid rule over 1 ms samples: error ~ T dt^2 |P''| / 12 ~ 1e-7 J on a loss of ~1 J
    (measured below); bound 1e-5 of the loss."""
    sc = default_scenario()
    p = sc.vehicle.with_(damping=V.DAMPING, lift_drag=V.LIFT_DRAG)
    t = np.arange(0.0, 5.0 + 1e-9, 1e-3)
    run = simulate_mujoco(p, sc.initial, t, sc.controller.build(), hydro=BACKENDS[0])
    arr = p.arrays()
    k = np.asarray(sc.controller.K)
    energy = total_energy(run, arr) + 0.5 * np.sum(k * run.mass_position ** 2, axis=-1)
    power = hydrodynamic_power(run, arr)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(t))])
    loss = energy[0] - energy[-1]
    assert loss > 0.1   # the terms really dissipate
    assert np.abs((energy - energy[0]) - work).max() <= 1e-5 * loss
