"""Hypothesis strategies for vehicle parameters and states shared by the tests."""

import numpy as np
from hypothesis import strategies as st

from movingmass.params import VehicleParams

# Per-example deadline [ms] of every @settings in the suite: examples take 1-200 ms on 2 cores,
# so a 5 s example is a hang in the making. With max_examples fixed per test (and
# pytest-timeout's 120 s per test, pyproject.toml) generation and shrinking are both bounded.
HYPOTHESIS_DEADLINE = 5000


def _spd(rng, n, scale):
    a = rng.normal(size=(n, n))
    return scale * (a @ a.T / n + 0.2 * np.eye(n))


def _rigid_inertia(rng, scale):
    """A rigid body's inertia about its CG (3, 3): second moments s_i > 0 of a mass distribution
    along rotated axes, I = Q diag(s2 + s3, s1 + s3, s1 + s2) Q^T, so its principal moments keep
    the triangle inequality (a random SPD matrix need not: VehicleParams and MuJoCo refuse it)."""
    sec = scale * rng.uniform(0.1, 1.0, 3)
    q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    return q @ np.diag([sec[1] + sec[2], sec[0] + sec[2], sec[0] + sec[1]]) @ q.T


@st.composite
def vehicles(draw, full_theta=True):
    """Random vehicles: triaxial hull, r_g != 0, r_cb != 0 and (optionally) a full 6x6 Theta."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    a = rng.uniform(0.1, 1.0, 3)
    rho = rng.uniform(800.0, 1100.0)
    m = rho * 4.0 / 3.0 * np.pi * a.prod()
    kwargs = dict(semi_axes=a, fluid_density=rho, gravity=rng.uniform(5.0, 15.0),
                  moving_mass=rng.uniform(0.05, 0.3) * m, hull_cg=rng.uniform(-0.3, 0.3, 3) * a,
                  hull_centre=rng.uniform(-0.2, 0.2, 3) * a)
    if full_theta:
        kwargs["added_inertia"] = _spd(rng, 6, m * a.mean() ** 2)
        # Draw the CG inertia (what must be positive definite) and move it to the body origin.
        from movingmass._linalg import hat
        rg = hat(kwargs["hull_cg"])
        m_b = m - kwargs["moving_mass"]
        kwargs["hull_inertia"] = _rigid_inertia(rng, m * a.mean() ** 2) - m_b * rg @ rg
    return VehicleParams(**kwargs)


@st.composite
def reduced_states(draw, params):
    """A random reduced state x (15,) of momenta of the vehicle's natural scale."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    m, a = params.displaced_mass, params.semi_axes.mean()
    gam = rng.normal(size=3)
    gam /= np.linalg.norm(gam)
    return np.concatenate([rng.normal(size=3) * m * a, rng.normal(size=3) * m, gam,
                           rng.uniform(-0.5, 0.5, 3) * params.semi_axes,
                           rng.normal(size=3) * params.moving_mass])
