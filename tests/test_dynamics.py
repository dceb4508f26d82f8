"""The vector fields against the paper's Hamiltonian forms (3) and (7), at random states."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import HYPOTHESIS_DEADLINE

from movingmass.reference import equations as D
from movingmass.control.laws import equilibrium, potential_shaping
from movingmass.params import VehicleParams, case2_inertia
from strategies import reduced_states, vehicles

SETTINGS = settings(max_examples=40, deadline=HYPOTHESIS_DEADLINE)


def _complex_step_grad(f, x, h=1e-30):
    """Gradient of a real-analytic f by complex steps: exact to round-off, no cancellation."""
    return np.array([f(x + 1j * h * e).imag / h for e in np.eye(x.size)])


@SETTINGS
@given(data=st.data())
def test_poisson_tensors_are_antisymmetric_rank_12_with_casimirs_in_kernel(data):
    p = data.draw(vehicles())
    x = data.draw(reduced_states(p))
    for lam, cas in ((D.poisson1(x), D.casimirs1), (D.poisson2(x), D.casimirs2)):
        assert np.array_equal(lam, -lam.T)
        sv = np.linalg.svd(lam, compute_uv=False)
        # Rank 12: three singular values at round-off level (eps times the largest entry).
        assert np.sum(sv > 1e-10 * sv[0]) == 12
        for k in range(3):
            grad = _complex_step_grad(lambda z: cas(z)[k], x)
            assert np.abs(lam @ grad).max() <= 1e-12 * np.abs(lam).max() * np.abs(grad).max()


@SETTINGS
@given(data=st.data())
def test_hamiltonian_gradients_match_complex_step(data):
    p = data.draw(vehicles())
    a = p.arrays()
    x = data.draw(reduced_states(p))
    for h, grad in ((D.hamiltonian1, D.grad_hamiltonian1), (D.hamiltonian2, D.grad_hamiltonian2)):
        numeric = _complex_step_grad(lambda z: h(z, a), x)
        # Both sides are exact to round-off: relative agreement to ~1e-12 of the largest entry.
        np.testing.assert_allclose(grad(x, a), numeric, rtol=1e-10, atol=1e-12 * np.abs(numeric).max())


@SETTINGS
@given(data=st.data())
def test_hamiltonian_form_equals_explicit_equations(data):
    """Lambda grad H + G u equals equations (2) and (6): full Theta, r_g != 0, r_cb != 0."""
    p = data.draw(vehicles())
    a = p.arrays()
    x = data.draw(reduced_states(p))
    u = np.random.default_rng(data.draw(st.integers(0, 1000))).normal(size=3) * p.moving_mass * p.gravity
    for lam, grad, g, rhs in ((D.poisson1, D.grad_hamiltonian1, D.input1, D.case1_reduced_rhs),
                              (D.poisson2, D.grad_hamiltonian2, D.input2, D.case2_reduced_rhs)):
        ham = lam(x) @ grad(x, a) + g(x) @ u
        explicit = rhs(x, a, u)[0]
        # Same algebra evaluated in two orders: agreement to round-off of the largest term.
        scale = np.abs(lam(x)).max() * np.abs(grad(x, a)).max() + np.abs(u).max() * 10
        np.testing.assert_allclose(ham, explicit, rtol=0, atol=1e-13 * scale)


@SETTINGS
@given(data=st.data())
def test_conversions_round_trip_and_relate_the_two_cases(data):
    p = data.draw(vehicles())
    a = p.arrays()
    rng = np.random.default_rng(data.draw(st.integers(0, 1000)))
    q = rng.normal(size=4)
    s = D.State(rng.normal(size=3), q / np.linalg.norm(q), rng.normal(size=3), rng.normal(size=3),
                rng.uniform(-0.5, 0.5, 3) * p.semi_axes, rng.normal(size=3))
    y1, y2 = D.state_to_case1(s, a), D.state_to_case2(s, a)
    # A product with M (9 x 9) and a solve with it lose ~ 9 eps cond(M) of the velocities'
    # scale each (cond <= 49 over 300 draws; measured round trip 1.8e-15 relative): x 10 margin.
    cond = max(np.linalg.cond(p.M1), np.linalg.cond(case2_inertia(a, s.mass_position)))
    tol = 10 * 2 * 9 * cond * np.finfo(float).eps
    scale = max(1.0, np.abs(np.concatenate([s.angular_velocity, s.velocity, s.mass_velocity])).max())
    for back in (D.case1_to_state(y1, a), D.case2_to_state(y2, a)):
        for f in s._fields:
            np.testing.assert_allclose(getattr(back, f), getattr(s, f), rtol=0, atol=tol * scale)
    x1, x2 = D.reduced_of(y1), D.reduced_of(y2)
    r, pm = x1[9:12], x1[12:15]
    # Case 2 momenta are the totals: Pi = Pi~ + r x P_mbar, P = P~ + P_mbar (Section 4).
    np.testing.assert_allclose(x2[:3], x1[:3] + np.cross(r, pm), rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(x2[3:6], x1[3:6] + pm, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(x2[12:], pm, rtol=1e-12, atol=1e-12)
    # Same round-off bound (H_2 solves with M_2; measured 7e-15 for H, 1e-14 for the Casimirs).
    np.testing.assert_allclose(D.hamiltonian1(x1, a), D.hamiltonian2(x2, a), rtol=tol)
    c2 = D.casimirs2(x2)
    np.testing.assert_allclose(D.casimirs1(x1), c2, rtol=0, atol=tol * np.abs(c2).max())


@pytest.mark.parametrize("speed", [0.1, 0.5, 2.0])
def test_equilibrium_9_is_a_fixed_point_of_both_cases(speed):
    p = VehicleParams()
    a = p.arrays()
    k = np.array([1500.0, 1200.0, p.moving_mass * p.gravity / 0.3])
    s = equilibrium(p, k, speed)
    u = potential_shaping(k)
    for to_y, rhs in ((D.state_to_case1, D.case1_rhs), (D.state_to_case2, D.case2_rhs)):
        dy = rhs(0.0, to_y(s, a), a, u)
        # Only the position moves (b-dot = R v); every momentum, Gamma, r rate is zero to round-off.
        assert np.abs(dy[7:]).max() < 1e-13 * p.displaced_mass * p.gravity
        np.testing.assert_allclose(dy[:3], [0.0, 0.0, -speed], atol=1e-15)
        assert np.abs(dy[3:7]).max() == 0.0
    y1 = D.state_to_case1(s, a)
    # (9) as printed, read as Case 1 (docs/model.md, "Default parameters"): P~_e = (m_b + Theta_22,3) v e3.
    np.testing.assert_allclose(y1[10:13], [0, 0, (p.hull_mass + p.theta[5, 5]) * speed], rtol=1e-14)
    np.testing.assert_allclose(y1[16:19], [0, 0, p.moving_mass * speed], rtol=1e-14)


def test_gamma_is_gravity_in_body_axes():
    # Upright body (identity) in MuJoCo's z-up world: gravity points along -e3.
    np.testing.assert_array_equal(D.gamma_of(np.array([1.0, 0, 0, 0])), [0, 0, -1])
    # Half turn about x: the body 3-axis points down, Gamma = e3 (the descent attitude).
    np.testing.assert_allclose(D.gamma_of(np.array([0.0, 1, 0, 0])), [0, 0, 1], atol=1e-16)
