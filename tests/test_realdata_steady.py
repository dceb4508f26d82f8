"""The vectorized steady glide of real-data work (analysis/realdata/steady.py) against the root
solve of the full 6-DOF equations (analysis/glide.glide_from_pitch), sample by sample."""

from __future__ import annotations

import numpy as np
import pytest

from movingmass.analysis.glide import glide_from_pitch
from movingmass.analysis.realdata.steady import net_buoyancy, steady_flight
from movingmass.scenario import load_scenario
from movingmass._paths import data_dir


@pytest.fixture(scope="module")
def rogue():
    return load_scenario(data_dir("scenarios") / "rogue_glide.json").vehicle


def test_matches_the_full_equations(rogue):
    rng = np.random.default_rng(3)
    theta = np.concatenate([rng.uniform(-1.2, -0.35, 3), rng.uniform(0.35, 1.2, 3)])
    m0 = np.concatenate([rng.uniform(0.05, 0.5, 3), -rng.uniform(0.05, 0.5, 3)])
    got = steady_flight(theta, m0, rogue.lift_drag.coefficients, rogue.gravity)
    assert not got.no_glide.any()
    for k in range(theta.size):
        ref = glide_from_pitch(rogue, theta[k], m0[k], mass_z=0.04, check_engine=False)
        # Both are root solves to round-off of the same balance (the 6-DOF one also solves the
        # moment and the mass position): agreement to 1e-12 relative, measured ~1e-16.
        assert abs(got.alpha[k] - ref.alpha) <= 1e-12
        assert abs(got.speed[k] - ref.speed) <= 1e-12 * ref.speed
        assert abs(got.glide_angle[k] - ref.glide_angle) <= 1e-12


def test_no_glide_off_the_branch_and_at_neutral(rogue):
    k = rogue.lift_drag.coefficients
    got = steady_flight([0.4, -0.4, 0.3, -0.05], [0.3, -0.3, 0.0, 0.3], k, rogue.gravity)
    # Heavy with the nose up (light, nose down): the balance's only roots lie on the far branch
    # (alpha ~ 42 deg), where glide_from_pitch finds no glide either; neutral: no glide. A pitch
    # of -3 deg heavy does glide (alpha 14.8 deg, xi -17.7 deg, steeper than the shallowest).
    assert got.no_glide.tolist() == [True, True, True, False] and np.all(got.speed[:3] == 0)
    for j in range(2):
        with pytest.raises(ValueError):
            glide_from_pitch(rogue, [0.4, -0.4][j], [0.3, -0.3][j], mass_z=0.04, check_engine=False)
    ref = glide_from_pitch(rogue, -0.05, 0.3, mass_z=0.04, check_engine=False)
    assert abs(got.alpha[3] - ref.alpha) <= 1e-12 and abs(got.speed[3] - ref.speed) <= 1e-12


def test_net_buoyancy_terms():
    # m - rho (V0 (1 - eps p) + dV): 20 dbar = 2e5 Pa, eps 5e-10: V0 shrinks by 1e-4.
    m0 = net_buoyancy(70.0, 0.07, 5e-10, np.array([1005.0]), np.array([20.0]), np.array([-100.0]))
    assert m0[0] == pytest.approx(70.0 - 1005.0 * (0.07 * (1 - 1e-4) - 1e-4), rel=1e-15)


def test_static_pitch_relation_matches_the_full_equations():
    """The moment equation of analysis/realdata/pitch.py against the 6-DOF steady glide: at a
    glide of pitch theta and weight m0, glide_from_pitch solves every equation (the Munk moment,
    K_M, the pump's buoyancy at x_e, the battery's weight) for the battery position r_p1; the
    relation, given that position as m_battpos, must predict theta back."""
    from movingmass.analysis.realdata.data import FlightData
    from movingmass.analysis.realdata.pitch import INCH, PitchRelation, _held, predict_pitch

    sc = load_scenario(data_dir("scenarios") / "slocum_g2.json")
    v = sc.vehicle
    r3 = float(sc.initial.mass_position[2])
    b0 = 0.75
    # M3: the first moment below the CB of the battery and the hull's CG (2.97 mm, models/slocum)
    rel = PitchRelation(M3=v.moving_mass * r3 + v.hull_mass * v.hull_cg[2], M1_0=-v.moving_mass * INCH * b0, **_held(v))
    thetas = np.radians([-26.0, -20.0, 22.0, 27.0])
    m0s = np.array([0.2, 0.15, -0.15, -0.2])
    battery, drive = [], []
    for th, m0 in zip(thetas, m0s):
        g = glide_from_pitch(v, th, m0, mass_z=r3)
        battery.append(g.mass_position[0] / INCH + b0)
        drive.append(g.engine_volume * 1e6)   # cc
    n = thetas.size
    data = FlightData(time=np.arange(n, dtype=float), pressure=np.zeros(n), pitch=thetas,
                      buoyancy_drive=np.array(drive), density=np.full(n, v.fluid_density),
                      battery_position=np.array(battery))
    got = predict_pitch(rel, data, m0s, v.lift_drag.coefficients, np.arange(n))
    # The relation's only approximation is none: it is the same moment balance, solved by a
    # fixed point that converges to round-off (measured ~1e-15 rad).
    np.testing.assert_allclose(got, thetas, rtol=0, atol=1e-10)
