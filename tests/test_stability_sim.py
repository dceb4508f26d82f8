"""Nonlinear tilt runs behind the stability map: verdicts, accuracy against DOP853, bad inputs."""

import numpy as np
import pytest

from movingmass import VehicleParams
from movingmass.analysis.stability.nonlinear import (_initial_states, detectable_growth, simulate_tilt_mujoco,
                                       simulate_tilts, verdict_label)
from movingmass.control import potential_shaping
from movingmass.reference.equations import case1_rhs, reduced_of
from movingmass.reference.integrate import reference, rk4_batch
from movingmass.analysis.stability.linear import gains_for, setting, spectrum

P0 = VehicleParams()


def _gains(gamma, k12):
    return gains_for(P0, gamma, k12)


@pytest.mark.slow
def test_stable_and_unstable_runs_are_told_apart():
    # Default example (stable, slowest period 6.1 s) and a soft lateral spring k = 400 N/m
    # (below the sharp bound 459 N/m: unstable, sigma = 0.26 1/s, departs within 20 s).
    K = np.array([_gains(0.3, (1500.0, 1500.0)), _gains(0.3, (400.0, 400.0))])
    sp = [spectrum(setting(P0, k, 0.5)) for k in K]
    omega = max(np.abs(s.leaf_eigenvalues).max() for s in sp)
    v = simulate_tilts(P0, K, 0.5, horizon=20.0, omega_max=omega)
    slow = [np.abs(s.leaf_eigenvalues).min() for s in sp]
    labels = [verdict_label(bool(d), v.horizon, w) for d, w in zip(v.departed, slow)]
    assert labels == ["bounded", "departed"]
    # Energy is conserved by the flow; RK4 at w dt <= 0.2 loses at most (w dt)^6 / 144 = 4.4e-7
    # of the fastest mode's amplitude per step, 1600 steps here: energy (amplitude^2) < 1.5e-3.
    assert v.energy_drift[0] < 1.5e-3
    assert v.max_tilt[0] < 10 * v.tilt0 and v.max_mass_radius[0] < 1


@pytest.mark.slow
def test_rk4_tilt_run_matches_dop853_within_its_richardson_error():
    K = _gains(0.3, (600.0, 600.0))  # between the two boundaries: stable, theorem silent
    y0 = _initial_states(P0, K[None], 0.5, 0.005)
    t = np.linspace(0.0, 10.0, 201)
    arrays = P0.arrays()
    ctrl = potential_shaping(K)
    ref = reference(case1_rhs, y0[0], t, arrays, ctrl)
    coarse = rk4_batch(case1_rhs, y0, t, arrays, ctrl, substeps=2)[:, 0]
    fine = rk4_batch(case1_rhs, y0, t, arrays, ctrl, substeps=4)[:, 0]
    tilt = lambda y: np.arccos(np.clip(reduced_of(y)[..., 8], -1, 1))  # noqa: E731
    err = np.abs(tilt(coarse) - tilt(ref)).max()
    # Order 4: err(h) ~ 16/15 |y_h - y_h/2|; a factor 2 for the estimate's own error, plus the
    # reference's tolerance (1e-12 relative on states of size 1).
    richardson = 16 / 15 * np.abs(tilt(coarse) - tilt(fine)).max()
    assert err <= 2 * richardson + 1e-10


@pytest.mark.slow
def test_mujoco_model_gives_the_same_tilt_history():
    # Independent implementation (MuJoCo's RK4 on qpos/qvel, hydro callback) vs the batch RK4 on
    # momenta, same step: both are 4th order with errors (w dt)^4 ~ 2e-5 relative at most here,
    # far below the verdict's scale; the MuJoCo tests check the convergence itself.
    for k12 in ((600.0, 600.0), (400.0, 400.0)):
        K = _gains(0.3, k12)
        mj = simulate_tilt_mujoco(P0, K, 0.5, horizon=6.0, dt=0.01)
        rk = simulate_tilts(P0, K[None], 0.5, horizon=6.0, dt=0.01)
        assert abs(mj.max_tilt[0] / rk.max_tilt[0] - 1) < 1e-4
        assert abs(mj.growth[0] / rk.growth[0] - 1) < 1e-4
        assert mj.departed[0] == rk.departed[0]   # the two models reach the same verdict
    # ... and the verdict over a horizon long enough for the unstable mode (sigma = 0.26 1/s):
    # 600 N/m stays bounded, 400 N/m departs, in both models.
    for k12, departs in (((600.0, 600.0), False), ((400.0, 400.0), True)):
        K = _gains(0.3, k12)
        mj = simulate_tilt_mujoco(P0, K, 0.5, horizon=20.0, dt=0.01)
        rk = simulate_tilts(P0, K[None], 0.5, horizon=20.0, dt=0.01)
        assert bool(mj.departed[0]) is departs and bool(rk.departed[0]) is departs, k12


def test_labels_and_resolution():
    assert verdict_label(True, 10.0, 1.0) == "departed"
    assert verdict_label(False, 10.0, 2 * np.pi / 4.0) == "bounded"  # 2.5 periods
    assert verdict_label(False, 10.0, 2 * np.pi / 6.0) == "inconclusive"  # 1.7 periods
    assert detectable_growth(200.0, 2.0) == pytest.approx(2 * np.log(2) / 200.0, rel=1e-15)


@pytest.mark.parametrize("kw,msg", [
    (dict(K=[[-1.0, 1.0, 1.0]]), "controller.K"),
    (dict(tilt0=0.0), "tilt0"),
    (dict(tilt0=2.0), "tilt_limit"),
    (dict(horizon=-1.0), "horizon"),
    (dict(growth_factor=0.5), "growth_factor"),
    (dict(dt=None, omega_max=None), "omega_max"),
])
def test_bad_simulation_inputs(kw, msg):
    args = dict(K=[_gains(0.3, (1500.0, 1500.0))], tilt0=0.005, horizon=1.0, dt=0.01)
    args.update(kw)
    K = args.pop("K")
    with pytest.raises(ValueError, match=msg):
        simulate_tilts(P0, K, 0.5, **args)


@pytest.mark.slow
def test_growth_criterion_alone_catches_a_linear_instability():
    # k = 440 N/m, just outside the sharp boundary (458.9 N/m): one real eigenvalue sigma =
    # 0.26 1/s. Over T = 8 s the tilt stays far below the pi/2 limit, so only criterion (a) can
    # see the instability; by the documented rule it must, since sigma > 2 ln 2 / T (= 0.173).
    # (A factor of 20 instead of 2 in criterion (a) passed every other test.)
    K = _gains(0.3, (440.0, 440.0))
    sigma, horizon = spectrum(setting(P0, K, 0.5)).max_real, 8.0
    assert sigma > detectable_growth(horizon, 2.0)
    v = simulate_tilts(P0, K[None], 0.5, horizon=horizon, dt=0.01)
    assert v.max_tilt[0] < 0.1 * v.tilt_limit and v.max_mass_radius[0] < 1
    assert v.departed[0]
    # ... while a stable setting over the same horizon is not flagged (its growth stays ~ 1).
    assert not simulate_tilts(P0, _gains(0.3, (600.0, 600.0))[None], 0.5, horizon=horizon, dt=0.01).departed[0]
