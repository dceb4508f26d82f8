"""Integrators: Case 1 vs Case 2, conservation laws, convergence order, SO(3), batching."""

import numpy as np
import pytest

from movingmass.reference import equations as D
from movingmass._linalg import quat_to_mat
from movingmass.control.laws import equilibrium, potential_shaping
from movingmass.reference.integrate import RK4_ORDER, reference, rk4_batch
from movingmass.params import VehicleParams, stack_arrays
from movingmass.scenario import default_scenario


def _wild_vehicle():
    """Off-nominal vehicle: r_g != 0, buoyancy off the origin (Theta_12 != 0), triaxial hull."""
    return VehicleParams(semi_axes=(0.2, 0.15, 0.7), moving_mass=8.0, hull_cg=(0.01, -0.02, 0.05),
                         hull_centre=(0.0, 0.03, -0.05))


def _wavy_control(t, s):
    """An arbitrary, time-varying u_int(t, state) [N] that also feeds back on the state."""
    k = np.array([300.0, 250.0, 400.0])
    wave = np.stack([20 * np.sin(1.3 * t), 15 * np.cos(0.7 * t), 30 * np.sin(0.4 * t + 1)], -1)
    return -k * (s.mass_position - [0.0, 0.0, 0.2]) - 5.0 * s.mass_velocity + wave


def _perturbed_start(p):
    s = equilibrium(p, [1500.0, 1500.0, p.moving_mass * p.gravity / 0.25], 0.5)
    return s._replace(angular_velocity=np.array([0.1, -0.05, 0.2]),
                      mass_velocity=np.array([0.02, -0.01, 0.03]),
                      mass_position=s.mass_position + [0.03, -0.02, 0.0])


@pytest.fixture(scope="module")
def case_runs():
    """30 s of the wild vehicle under the wavy control, in both formulations."""
    p = _wild_vehicle()
    a = p.arrays()
    s0 = _perturbed_start(p)
    t = np.linspace(0.0, 30.0, 301)
    y1 = reference(D.case1_rhs, D.state_to_case1(s0, a), t, a, _wavy_control)
    y2 = reference(D.case2_rhs, D.state_to_case2(s0, a), t, a, _wavy_control)
    return p, a, t, y1, y2


@pytest.mark.slow
def test_case1_and_case2_agree_over_30s_under_time_varying_control(case_runs):
    p, a, t, y1, y2 = case_runs
    s1, s2 = D.case1_to_state(y1, a), D.case2_to_state(y2, a)
    # Two independent formulations at rtol = atol = 1e-12 each; DOP853's global error over
    # ~1e4 accepted steps stays below ~1e4 * 1e-12 per unit of state, so 1e-9 is the bound.
    for f in s1._fields:
        np.testing.assert_allclose(getattr(s1, f), getattr(s2, f), rtol=0, atol=1e-9, err_msg=f)
    assert np.abs(s1.angular_velocity).max() > 0.05  # the run actually moved


@pytest.mark.slow   # shares the 30 s runs of case_runs (~20 s of CPU) with the test above
def test_casimirs_are_conserved_for_arbitrary_control(case_runs):
    p, a, t, y1, y2 = case_runs
    for y, cas in ((y1, D.casimirs1), (y2, D.casimirs2)):
        c = cas(D.reduced_of(y))
        scale = np.abs(c).max(axis=0)
        # Global error of the 1e-12-tolerance runs (as above), relative to each Casimir's size.
        assert np.all(np.abs(c - c[0]).max(axis=0) < 1e-9 * np.maximum(scale, 1.0))


@pytest.mark.slow
def test_energy_is_conserved_under_potential_shaping():
    p = _wild_vehicle()
    a = p.arrays()
    k = np.array([800.0, 900.0, 400.0])
    t = np.linspace(0.0, 20.0, 201)
    y = reference(D.case1_rhs, D.state_to_case1(_perturbed_start(p), a), t, a, potential_shaping(k))
    x = D.reduced_of(y)
    energy = D.hamiltonian1(x, a) + 0.5 * np.sum(k * x[:, 9:12] ** 2, -1)
    kinetic = D.hamiltonian1(x, a) - D._potential(x, a)
    # H1 + V is the closed-loop Hamiltonian (Remark after (3)); the 1e-12 runs bound its drift
    # by ~1e-9 of the energy's scale.
    assert np.abs(energy - energy[0]).max() < 1e-9 * np.abs(energy).max()
    assert np.ptp(kinetic) > 1e-3 * np.abs(energy).max()  # energy really moved between forms


@pytest.mark.slow
def test_rk4_batch_converges_at_fourth_order():
    sc = default_scenario()
    p = sc.vehicle
    a = p.arrays()
    y0 = D.state_to_case1(sc.initial, a)[None]
    ctrl = sc.controller.build()
    t = np.linspace(0.0, 4.0, 5)
    ref = reference(D.case1_rhs, y0[0], t, a, ctrl)
    errors = []
    # The stiffest mode is the mass on its spring, omega ~ sqrt(k/mbar) ~ 13 rad/s; RK4 is in its
    # asymptotic regime for omega dt <= 0.3, hence dt = 0.025, 0.0125, 0.00625 s.
    for substeps in (160, 320, 640):
        y = rk4_batch(D.case1_rhs, y0, t, a, ctrl, substeps=substeps)
        # Max over the samples: at one instant the error oscillates through near-zeros.
        errors.append(np.abs(y[:, 0] - ref).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    # Asymptotic regime: the measured order is the declared one within 0.15.
    assert np.all(np.abs(orders - RK4_ORDER) < 0.15), orders


@pytest.mark.slow
def test_orientation_stays_on_so3():
    sc = default_scenario()
    a = sc.vehicle.arrays()
    y0 = D.state_to_case1(sc.initial, a)[None]
    t = np.linspace(0.0, 20.0, 2001)
    y = rk4_batch(D.case1_rhs, y0, t, a, sc.controller.build())
    r = quat_to_mat(y[:, 0, 3:7])
    # R is built from the renormalized quaternion: orthogonal to a few ulps, with no drift.
    err = np.abs(np.swapaxes(r, -1, -2) @ r - np.eye(3)).max(axis=(-1, -2))
    assert err.max() < 1e-15 * 10
    assert np.abs(np.linalg.norm(D.gamma_of(y[:, 0, 3:7]), axis=-1) - 1).max() < 1e-15 * 10


def test_batch_over_parameters_equals_individual_runs():
    vehicles = [VehicleParams(), _wild_vehicle(), VehicleParams(moving_mass=5.0)]
    arrays = [v.arrays() for v in vehicles]
    starts = [D.state_to_case1(_perturbed_start(v), a) for v, a in zip(vehicles, arrays)]
    k = np.array([[1500.0, 1500.0, 300.0], [900.0, 800.0, 500.0], [1000.0, 1000.0, 200.0]])
    t = np.linspace(0.0, 2.0, 21)
    batch = rk4_batch(D.case1_rhs, np.stack(starts), t, stack_arrays(vehicles), potential_shaping(k))
    for i in range(3):
        one = rk4_batch(D.case1_rhs, starts[i][None], t, arrays[i], potential_shaping(k[i]))
        # The same arithmetic on a batch row: equal to a few ulps (BLAS may reorder sums).
        np.testing.assert_allclose(batch[:, i], one[:, 0], rtol=1e-13, atol=1e-13)


def test_equilibrium_holds_under_the_reference_integrator():
    p = VehicleParams()
    a = p.arrays()
    k = [1500.0, 1500.0, p.moving_mass * p.gravity / 0.3]
    s = equilibrium(p, k, 0.5)
    y = reference(D.case1_rhs, D.state_to_case1(s, a), np.linspace(0, 10, 11), a, potential_shaping(k))
    st = D.case1_to_state(y, a)
    # At (9) every momentum rate vanishes to round-off (test_dynamics) and b-dot = R v is
    # constant, which DOP853 integrates exactly: what is left is round-off, measured 2.7e-15 m
    # and exactly 0 for r and Omega; 1e-12 is that with a wide margin, far below any drift.
    np.testing.assert_allclose(st.position[:, 2], -0.5 * np.linspace(0, 10, 11), rtol=0, atol=1e-12)
    assert np.abs(st.mass_position - s.mass_position).max() < 1e-12
    assert np.abs(st.angular_velocity).max() < 1e-12


@pytest.mark.parametrize("bad_t", [[0.0], [0.0, 0.0], [1.0, 0.5], [0.0, np.nan]])
def test_bad_sample_times(bad_t):
    a = VehicleParams().arrays()
    with pytest.raises(ValueError, match="sample times"):
        reference(D.case1_rhs, np.eye(D.STATE_SIZE)[3], bad_t, a)


def test_bad_initial_state_shapes():
    a = VehicleParams().arrays()
    with pytest.raises(ValueError, match="y0"):
        reference(D.case1_rhs, np.zeros(18), [0, 1], a)
    with pytest.raises(ValueError, match="y0"):
        rk4_batch(D.case1_rhs, np.zeros(D.STATE_SIZE), [0, 1], a)
    with pytest.raises(ValueError, match="substeps"):
        rk4_batch(D.case1_rhs, np.ones((1, D.STATE_SIZE)), [0, 1], a, substeps=0)
