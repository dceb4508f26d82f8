"""Stability of glides in a water column (docs/stability.md, "Glides in a water column"): where
the buoyancy depends on the depth, the linearization keeps the depth as a state and gains one
mode; checked against the closed-form heave of a neutral float, the quasi-static rate of the
steady glides at neighbouring depths, MuJoCo's own linearization (the plugin's column) and runs
of both models."""

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from movingmass.analysis.glide import glide_eigenvalues, spiral_eigenvalues, steady_glide, steady_spiral
from movingmass.analysis.glide_stability import (
    DOC_COLUMN_DEPTH,
    DOC_COLUMN_EPS,
    DOC_COLUMN_PROFILE,
    DOC_FLOAT_AMPLITUDES,
    DOC_FLOAT_LATERAL_GAIN,
    depth_coupled,
    depth_mode_shape,
    fit_depth_mode,
    fit_float_heave,
    float_heave_eigenvalues,
    glide_stability,
    mujoco_linearization,
    neutral_float,
    quasi_static_depth_rate,
)
from movingmass.cli import main
from movingmass.params import Damping
from movingmass.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[1] / "renders" / "scenarios" / "rogue_glide.json"
SC = load_scenario(SCENARIO)
ROGUE, K, D = SC.vehicle, SC.controller.K, SC.controller.D
# docs/stability.md's column: stably stratified (0.1 kg/m^3 per m, N = 0.031 rad/s), a glider-like
# hull (3e-9 1/Pa), at 20 m.
PROFILE = [list(row) for row in DOC_COLUMN_PROFILE]
EPS = DOC_COLUMN_EPS
COLUMN = ROGUE.with_(density_profile=PROFILE, compressibility=EPS)
DEPTH = DOC_COLUMN_DEPTH


def _errors(ref, other):
    """|other - ref| of the closest distinct eigenvalues of ``other`` to each of ``ref`` (fewer allowed)."""
    rows, cols = linear_sum_assignment(np.abs(ref[:, None] - other[None, :]))
    return np.abs(other[cols[np.argsort(rows)]] - ref)


@pytest.fixture(scope="module")
def g30():
    return steady_glide(COLUMN, np.radians(-30.0), 0.30, 0.04, depth=DEPTH)


def test_a_column_without_a_depth_effect_keeps_every_eigenvalue_bit_for_bit():
    # A constant-density table with an incompressible hull, or the held end beyond the table:
    # the buoyancy does not change with the depth, the depth's column of the Jacobian is exactly
    # zero, and the 14 modes must be those without a column, to the bit.
    base = glide_stability(ROGUE, steady_glide(ROGUE, np.radians(-30.0), 0.30, 0.04), K, D)
    assert not base.depth_state and base.depth_mode is None and base.eigenvalues.size == 14
    for profile, depth in (([[0.0, 1000.0], [100.0, 1000.0]], DEPTH), ([[0.0, 990.0], [10.0, 1000.0]], 50.0)):
        p = ROGUE.with_(density_profile=profile)
        g = steady_glide(p, np.radians(-30.0), 0.30, 0.04, depth=depth)
        s = glide_stability(p, g, K, D)
        assert not depth_coupled(p, g, K, D) and not s.depth_state and s.depth_mode is None
        np.testing.assert_array_equal(s.eigenvalues, base.eigenvalues)
        assert s.to_dict()["depth_mode_eigenvalues"] is None and s.to_dict()["depth_state"] is False


# ----- the neutral float: a closed form -------------------------------------------------------------
@pytest.mark.parametrize("profile, eps, damping", [
    (PROFILE, EPS, 0.0),            # stratification beats the hull's compressibility: an oscillation
    (PROFILE, EPS, 0.2),            # with linear heave damping: a damped one (zeta 0.25)
    (None, EPS, 0.0),               # uniform water, a compressible hull: it runs (one real root > 0)
], ids=["stratified", "damped", "compressible"])
def test_float_heave_is_the_closed_form(profile, eps, damping):
    # At rest, level, neutral at 20 m, the heave (hull + added mass, and the mass on the law's
    # spring K3 and damper D3) decouples: its four roots are the quartic of
    # float_heave_eigenvalues (the profile by np.interp and quadrature, not reference/ocean).
    # The Jacobian's error is its own estimate (tolerance: central differences at two steps,
    # 2.3e-7 1/s here: round-off ~1e-16 x 110 N / 1e-7 m on a buoyancy stiffness k_b of 6.8e-3
    # N/m, 1.6e-5 of omega^2, 1.3e-7 1/s of omega = 0.0167 rad/s).
    lin = None if damping == 0 else Damping(linear=np.array([0, 0, 0, 0, 0, damping]), quadratic=np.zeros(6))
    p = ROGUE.with_(density_profile=profile, compressibility=eps, lift_drag=None, damping=lin)
    fl = neutral_float(p, DEPTH, 0.04)
    s = glide_stability(p, fl, K, D)
    closed = float_heave_eigenvalues(p, fl, K[2], D[2])
    assert s.depth_state and s.eigenvalues.size == 15 and s.longitudinal.size == 9
    err = _errors(closed, s.longitudinal)
    assert err.max() <= s.tolerance, (err, s.tolerance)
    heave = closed[np.argsort(np.abs(closed))[:2]]              # the slow pair (the mass spring is fast)
    assert np.max(_errors(heave, s.depth_mode)) <= s.tolerance
    if profile is None:                                         # B(d) falls with depth: a divergence
        assert np.all(s.depth_mode.imag == 0) and s.depth_mode.real.max() > 1e-3 and not s.stable
    elif damping == 0:
        assert abs(s.depth_mode[0].real) <= s.tolerance and s.depth_mode[0].imag > 0.01
    else:
        assert s.depth_mode[0].real < -10 * s.tolerance
    # The stiff-mass limit of the quartic is N^2-like: omega^2 = g dB/dd / (m_h + mbar); the
    # law's spring moves it by ~ omega^2 mbar / K3 relative (1e-6), the Jacobian by 1.6e-5.
    if profile is not None and damping == 0:
        kb_over_m = (s.depth_mode[0].imag ** 2)
        rho, pressure = 1002.0, 9.81 * (1000.0 * DEPTH + 0.1 * DEPTH ** 2 / 2)
        dbdd = p.displaced_volume * (0.1 * (1 - EPS * pressure) - EPS * 9.81 * rho ** 2) + 0.1 * fl.engine_volume
        stiff = 9.81 * dbdd / (p.hull_mass + p.theta[5, 5] + p.moving_mass)
        assert abs(kb_over_m / stiff - 1) < 1e-4, kb_over_m / stiff - 1


def test_float_heave_in_mujoco_is_the_closed_form():
    # MuJoCo (plugin, RK4 at 5 ms: phase error (omega dt)^4 ~ 1e-17) from the float 0.5 and 0.25 m
    # high, everything else at rest: the depth oscillates at the heave pair (Prony's method on
    # 20-400 s, after the mass spring's transient, -5.5 1/s, has gone). The nonlinearity (the
    # column's B(d) is not linear) makes the fit's error O(a): halving a halves it, and the
    # linear extrapolation to a = 0 leaves the O(a^2) remainder (< 5 % of the error at a/2). The
    # Jacobian's pair is within its own error estimate of both. The lateral gains are raised to
    # 1000 N/m, above mbar g / r_p3 = 490 N/m, so that the float's roll is stable (it is not
    # excited here, but a run should not rest on an unstable mode staying at zero).
    gains = (K[0], DOC_FLOAT_LATERAL_GAIN, DOC_FLOAT_LATERAL_GAIN)
    p = COLUMN.with_(lift_drag=None)
    fl = neutral_float(p, DEPTH, 0.04)
    closed = float_heave_eigenvalues(p, fl, gains[2], D[2])
    heave = closed[np.argmin(np.abs(closed - 0.0167j))]
    fits = [fit_float_heave(p, fl, amp, heave, gains, D) for amp in DOC_FLOAT_AMPLITUDES]
    e1, e2 = (abs(f - heave) for f in fits)
    assert 1.9 < e1 / e2 < 2.1 and e1 < 1e-8, (e1, e2)
    assert abs(2 * fits[1] - fits[0] - heave) < 0.05 * e2
    s = glide_stability(p, fl, gains, D)
    assert np.min(np.abs(s.depth_mode - heave)) <= s.tolerance


# ----- glides ------------------------------------------------------------------------------------------
def test_depth_mode_of_a_glide_is_the_quasi_static_rate(g30):
    # lambda = -c (A - lambda)^-1 b exactly (J = [[A, b], [c, 0]], the depth last); the steady
    # glides of the same controls at d +- 1 m give -c A^-1 b = dW/dz (root solves, no Jacobian).
    # They differ by lambda c (A - lambda)^-1 A^-1 b, relative |lambda| / |lambda_k| per
    # longitudinal mode k when the modes' shares do not cancel: twice that bound. And it is
    # second order: the column weakened 10 times moves the relative difference 10 times less.
    s = glide_stability(COLUMN, g30, K, D)
    assert s.depth_state and s.eigenvalues.size == 15 and s.depth_mode.size == 1
    lam = s.depth_mode[0].real
    others = np.abs(s.longitudinal[np.abs(s.longitudinal - lam) > 1e-12]).min()
    qs = quasi_static_depth_rate(COLUMN, g30, K)
    rel = abs(qs / lam - 1)
    assert rel <= 2 * abs(lam) / others, (lam, qs)
    weak = ROGUE.with_(density_profile=[[0.0, 1000.0], [100.0, 1001.0]], compressibility=EPS / 10)
    gw = steady_glide(weak, np.radians(-30.0), 0.30, 0.04, depth=DEPTH)
    lw = glide_stability(weak, gw, K, D).depth_mode[0].real
    rel_w = abs(quasi_static_depth_rate(weak, gw, K) / lw - 1)
    assert 8 < rel / rel_w < 12 and 8 < lam / lw < 12
    # The phugoid is still the slowest pair of the other eight (not the depth mode).
    assert s.phugoid_period_s == pytest.approx(17.1, abs=0.1)


def test_depth_mode_sign_is_stratification_against_compressibility():
    # dB/dd = V0 (rho' (1 - eps p) - eps g rho^2) + rho' dV: positive (denser water wins) is
    # stable, negative (the hull loses more than the water gains) unstable.
    for profile, eps, sign in ((PROFILE, 0.0, -1), (None, EPS, 1), ([[0.0, 1000.0], [100.0, 1001.0]], EPS, 1)):
        p = ROGUE.with_(density_profile=profile, compressibility=eps)
        s = glide_stability(p, steady_glide(p, np.radians(-30.0), 0.30, 0.04, depth=DEPTH), K, D)
        assert np.sign(s.depth_mode[0].real) == sign and abs(s.depth_mode[0].real) > 1e3 * s.tolerance
        assert s.stable == (sign < 0)
        if sign > 0:
            assert s.least_stable == s.depth_mode[0] and s.least_stable_kind == "longitudinal"


@pytest.mark.parametrize("gains", [(K, D), ((0.0,) * 3, (0.0,) * 3)], ids=["held", "constant force"])
def test_mujoco_linearization_keeps_the_depth(g30, gains):
    # MuJoCo's plugin evaluates the column itself (mjplugin): its 15 eigenvalues (the height kept,
    # x and y and the heading removed) equal the reference's to the bound of
    # tests/test_glide_stability.py (1e-6 1/s), and the depth mode to 1e-3 of itself (2.8e-8 1/s
    # measured; without the depth state it would be missing, and the quasi-static rate of a mass
    # held rigidly, 23 % off, is the nearest wrong answer).
    s = glide_stability(COLUMN, g30, *gains)
    lin = mujoco_linearization(COLUMN, g30, *gains)
    assert lin.eigenvalues.size == 15
    err = _errors(s.eigenvalues, lin.eigenvalues)
    keep = np.abs(s.eigenvalues) > s.tolerance
    assert err[keep].max() < 1e-6, err
    lam = s.depth_mode[0]
    assert np.min(np.abs(lin.eigenvalues - lam)) < 1e-3 * abs(lam)


@pytest.mark.parametrize("model", ["mujoco", pytest.param("reference", marks=pytest.mark.slow)])
def test_runs_separate_at_the_depth_mode_rate(g30, model):
    # Two runs from the glide +- 1 m of depth along the mode: their half-difference follows
    # e^(lambda t) with an O(amplitude^2) error (odd in the amplitude). The glide sinks 3 m in
    # 20 s through the column, so the rate drifts linearly with the horizon (measured: -1.06e-3
    # and -2.36e-3 relative at 10 and 20 s); the Richardson step removes that, leaving the
    # eigenvector's own drift, of the size of the quasi-static correction: within
    # 2 |lambda|^2 / min |lambda_k| (2.3e-7 1/s; measured 9.4e-8).
    s = glide_stability(COLUMN, g30, K, D)
    lam = s.depth_mode[0].real
    others = np.abs(s.longitudinal[np.abs(s.longitudinal - lam) > 1e-12]).min()
    fit = fit_depth_mode(COLUMN, g30, 20.0, 1.0, K, D, model=model)
    assert fit["eigenvalue"] == lam
    drift_half, drift = fit["rate_half"] - lam, fit["rate"] - lam
    assert 1.8 < drift / drift_half < 2.6 and abs(drift) < 0.01 * abs(lam)
    assert abs(fit["extrapolated"] - lam) <= 2 * lam ** 2 / others, fit


def test_spiral_eigenvalues_keep_the_depth(g30):
    # spiral_eigenvalues linearizes the reduced field (Gamma, not the quaternion; b_z-dot =
    # -Gamma . v): at the spiral of the glide's controls (no turn) its 15 must be glide_stability's
    # (the error estimate, 2e-8 1/s); a column without a depth effect gives the 14 of no column,
    # bit for bit; a turning spiral has its own depth mode, near the glide's.
    s = glide_stability(COLUMN, g30, K, D)
    sp = steady_spiral(COLUMN, g30.mass_position, g30.engine_volume, DEPTH)
    ev = spiral_eigenvalues(COLUMN, sp, K, D)
    assert ev.size == 15 and np.max(_errors(s.eigenvalues, ev)) <= s.tolerance
    flat = ROGUE.with_(density_profile=[[0.0, 1000.0], [100.0, 1000.0]])
    g = steady_glide(ROGUE, np.radians(-30.0), 0.30, 0.04)
    np.testing.assert_array_equal(spiral_eigenvalues(flat, steady_spiral(flat, g.mass_position, g.engine_volume,
                                                                         DEPTH), K, D),
                                  spiral_eigenvalues(ROGUE, steady_spiral(ROGUE, g.mass_position, g.engine_volume), K, D))
    turn = steady_spiral(COLUMN, g30.mass_position + np.array([0.0, 0.005, 0.0]), g30.engine_volume, DEPTH)
    assert np.isfinite(turn.turn_radius)
    lam = spiral_eigenvalues(COLUMN, turn, K, D)
    depth_mode = lam[np.argmin(np.abs(lam - s.depth_mode[0]))]
    assert depth_mode.imag == 0 and abs(depth_mode / s.depth_mode[0] - 1) < 0.1


def test_glide_eigenvalues_keep_the_depth(g30):
    # glide_eigenvalues drops the two smallest instead of projecting them out: in the column it
    # must give glide_stability's 15 (to the error estimate), the depth mode (4e-4 1/s) kept.
    s = glide_stability(COLUMN, g30, K, D)
    ev = glide_eigenvalues(COLUMN, g30, K, D)
    assert ev.size == 15 and np.max(_errors(s.eigenvalues, ev)) <= s.tolerance


def test_a_run_from_a_depth_offset_finds_the_eigenvector(g30):
    # From the glide with only its depth moved by +- 1 m, speed, pitch and alpha start at the
    # glide's values (shape 0) and, once the faster modes have died out (the slowest other
    # vertical-plane one, -1.08 1/s, by e^-21 at 20 s), sit on the slow mode: per metre of depth,
    # the depth mode's eigenvector, up to the mode's own drift along the path the glide sinks,
    # relative |lambda| T = 8e-3 (measured: 0.8e-3, 1.3e-3, 4.1e-3).
    r = depth_mode_shape(COLUMN, g30, 20.0, 1.0, K, D)
    lam = r["eigenvalue"]
    assert np.all(np.abs(r["eigenvector"]) > 1e-4)   # the mode moves them: 0.47 mm/s, 0.8 mrad per m
    assert np.all(np.abs(r["run"] / r["eigenvector"] - 1) <= abs(lam) * 20.0), r


# ----- the command -------------------------------------------------------------------------------------
def test_command_reports_the_depth_state(capsys, tmp_path):
    raw = json.loads(SCENARIO.read_text())
    raw["environment"]["density_profile"] = PROFILE
    raw["vehicle"]["compressibility"] = EPS
    path = tmp_path / "column.json"
    path.write_text(json.dumps(raw))
    args = ["glide", "--scenario", str(path), "--glide-angle", "-30", "--speed", "0.3", "--stability", "--json"]
    assert main(args + ["--depth", str(DEPTH)]) == 0
    d = json.loads(capsys.readouterr().out)
    s = glide_stability(COLUMN, steady_glide(COLUMN, np.radians(-30.0), 0.30, 0.04, depth=DEPTH), K, D)
    assert d["depth"] == DEPTH and d["depth_state"] is True and len(d["eigenvalues"]) == 15
    np.testing.assert_allclose([complex(*z) for z in d["depth_mode_eigenvalues"]], s.depth_mode, rtol=1e-6)
    assert main(["glide", "--scenario", str(SCENARIO), "--glide-angle", "-30", "--speed", "0.3", "--stability",
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["depth_state"] is False and d["depth_mode_eigenvalues"] is None and len(d["eigenvalues"]) == 14


def test_bad_input_is_a_value_error(g30):
    with pytest.raises(ValueError, match="outside its stroke"):
        neutral_float(COLUMN, 5000.0, 0.04)            # the compressed hull needs more than the engine has
    with pytest.raises(ValueError, match="without lift_drag"):
        float_heave_eigenvalues(COLUMN, neutral_float(COLUMN, DEPTH, 0.04), K[2], D[2])
    with pytest.raises(ValueError, match="needs a real depth mode"):
        fit_depth_mode(ROGUE, steady_glide(ROGUE, np.radians(-30.0), 0.30, 0.04), 20.0, 1.0, K, D)
    with pytest.raises(ValueError, match="K must be three finite gains"):
        quasi_static_depth_rate(COLUMN, g30, (1.0, 2.0))
