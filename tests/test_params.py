"""VehicleParams: derived quantities and every bad-input path."""

import numpy as np
import pytest

from movingmass._linalg import hat
from movingmass.control import theorem51
from movingmass.params import VehicleParams, solid_ellipsoid_inertia


def test_defaults_are_the_section5_example():
    p = VehicleParams()
    assert p.semi_axes.tolist() == [0.15, 0.15, 0.75]  # 1.5 m x 0.3 m prolate spheroid
    np.testing.assert_allclose(p.displaced_mass, 1025.0 * 4 / 3 * np.pi * 0.15 * 0.15 * 0.75, rtol=1e-15)
    assert p.hull_mass + p.moving_mass == pytest.approx(p.displaced_mass, rel=1e-15)  # neutral
    assert 0.10 <= p.moving_mass / p.displaced_mass <= 0.15
    # Section 5: M_1 diagonal, m1 = m2 > m3 (prolate about axis 3).
    m1 = p.M1
    assert np.count_nonzero(m1 - np.diag(np.diag(m1))) == 0
    assert m1[3, 3] == m1[4, 4] > m1[5, 5]
    th = theorem51(p, [1500.0, 1500.0, p.moving_mass * p.gravity / 0.3], 0.5)
    assert th.stable and th.gamma > 1.5 * th.gamma_crit


def test_hull_inertia_default_is_a_solid_ellipsoid_about_its_cg():
    rg = np.array([0.01, -0.02, 0.05])
    p = VehicleParams(hull_cg=rg)
    np.testing.assert_allclose(p.hull_inertia_cg, solid_ellipsoid_inertia(p.semi_axes, p.hull_mass), rtol=1e-14)
    # Parallel axis theorem: about the origin the inertia is J_cg - m_b hat(r_g)^2.
    np.testing.assert_allclose(p.J_b, p.hull_inertia_cg - p.hull_mass * hat(rg) @ hat(rg), rtol=1e-14)
    # Case 1 coupling block m_b hat(r_g) appears (the paper's printed Case 1 momenta omit it: docs/model.md, "Equations implemented").
    np.testing.assert_allclose(p.M1[:3, 3:6], p.hull_mass * hat(rg), rtol=1e-15)


def test_case2_inertia_is_kinetic_energy_of_body_fluid_and_mass():
    p = VehicleParams(hull_cg=(0.01, 0.0, 0.02), hull_centre=(0.0, 0.01, 0.0))
    rng = np.random.default_rng(3)
    r = rng.uniform(-0.1, 0.1, 3)
    omega, v, rdot = rng.normal(size=(3, 3))
    eta1 = np.concatenate([omega, v, v + np.cross(omega, r) + rdot])
    eta2 = np.concatenate([omega, v, rdot])
    # M_2 is M_1 seen through v_mbar = v + Omega x r + r-dot: the same kinetic energy.
    assert eta2 @ p.M2(r) @ eta2 == pytest.approx(eta1 @ p.M1 @ eta1, rel=1e-13)
    assert np.all(np.linalg.eigvalsh(p.M2(r)) > 0)


def test_immutable():
    p = VehicleParams()
    with pytest.raises(Exception):
        p.moving_mass = 3.0
    with pytest.raises(ValueError):
        p.semi_axes[0] = 1.0  # read-only array


@pytest.mark.parametrize("field, value", [
    ("semi_axes", [0.1, 0.2]), ("semi_axes", [0.1, -0.2, 0.3]), ("semi_axes", [0.0, 0.2, 0.3]),
    ("semi_axes", [np.nan, 0.2, 0.3]), ("semi_axes", "big"),
    ("fluid_density", 0.0), ("fluid_density", -1025.0), ("fluid_density", np.nan), ("fluid_density", "x"),
    ("gravity", 0.0), ("gravity", np.inf),
    ("moving_mass", 0.0), ("moving_mass", 1e6), ("moving_mass", -1.0),
    ("hull_cg", [0.0, 0.0]), ("hull_cg", [0.0, np.nan, 0.0]),
    ("hull_centre", [0.0] * 4),
    ("hull_inertia", np.eye(2)), ("hull_inertia", -np.eye(3)), ("hull_inertia", [[1, 2, 0], [0, 1, 0], [0, 0, 1]]),
    ("added_inertia", np.eye(3)), ("added_inertia", -np.eye(6)), ("added_inertia", np.triu(np.ones((6, 6)))),
    ("added_inertia", np.full((6, 6), np.nan)),
])
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"vehicle.{field}"):
        VehicleParams(**{field: value})


def test_added_inertia_may_be_semidefinite():
    VehicleParams(added_inertia=np.zeros((6, 6)))  # no fluid inertia at all is legal
