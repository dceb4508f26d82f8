"""The turn rate against the fin angle (analysis/realdata/turning.py, docs/realdata.md "Turning on
the rudder"): on a synthetic record whose gain is known, and on the shipped comet fixture."""

from __future__ import annotations

import types
from pathlib import Path

import numpy as np
import pytest

from movingmass.analysis.realdata import turning
from movingmass.analysis.realdata.profiles import Profile

FIXTURE = Path(__file__).parent / "data" / "comet-2016-174"
STEP = 4.33            # [s]: comet's flight-computer spacing
K_TRUE = {"dive": 0.15, "climb": 0.23}   # [1/m per rad]
SPEED = {"dive": 0.31, "climb": 0.34}    # [m/s]
BIAS = 0.002           # [rad/s]: a constant turn (a trim, a current)
NOISE = 0.01           # [rad]: the compass's noise per sample


def _synthetic(seed=0, legs=8, samples=80):
    """Alternating dives and climbs, each `samples` flight-computer samples long, a fin wandering
    about zero as an autopilot's does, the heading integrated exactly from
    r = K U fin + BIAS (trapezoid of the piecewise-linear fin) plus white compass noise; and the
    CTD's record that split_profiles would give (one sample per flight-computer sample here)."""
    rng = np.random.default_rng(seed)
    t = STEP * np.arange(legs * samples)
    fin = np.zeros(t.size)
    for j in range(1, t.size):   # mean-reverting, as an autopilot's fin: AR(1), sd ~0.1 rad
        fin[j] = 0.9 * fin[j - 1] + rng.normal(0.0, 0.044)
    phase = np.repeat([("dive", "climb")[j % 2] for j in range(legs)], samples)
    u = np.array([SPEED[p] for p in phase])
    rate = np.array([K_TRUE[p] for p in phase]) * u * fin + BIAS
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * STEP)])
    heading = np.mod(psi + rng.normal(0.0, NOISE, t.size), 2 * np.pi)   # a compass: wrapped
    rec = turning.TurnRecord(t, heading, fin, fin, np.zeros_like(t), np.zeros_like(t))
    data = types.SimpleNamespace(time=t, pressure=np.zeros_like(t))
    profiles = [Profile(j, ("dive", "climb")[j % 2], np.arange(j * samples, (j + 1) * samples))
                for j in range(legs)]
    return rec, data, profiles, u


def test_recovers_a_known_gain():
    rec, data, profiles, u = _synthetic()
    out = turning.turning(rec, data, profiles, u, draws=400)
    for phase in ("dive", "climb"):
        k = out[phase]["k"]
        # the bootstrap's spread is the uncertainty claimed: the truth within 3 of it, and that
        # spread small enough (below 5 % of the gain) that a gain 15 % off would be told apart
        assert abs(k["slope"] - K_TRUE[phase]) < 3 * k["slope_sd"], (phase, k)
        assert k["slope_sd"] < 0.05 * K_TRUE[phase], (phase, k)
        # b = k U at the one speed flown in the phase
        assert out[phase]["b"]["slope"] == pytest.approx(K_TRUE[phase] * SPEED[phase], rel=0.15)
        assert out[phase]["b"]["intercept"] == pytest.approx(BIAS, abs=5e-4)


def test_a_wrong_gain_is_told_apart():
    """The same record with the climb's gain 20 % higher: the estimate moves with it, by more
    than 3 of its uncertainties (the regression can fail)."""
    rec, data, profiles, u = _synthetic()
    base = turning.turning(rec, data, profiles, u, draws=400)["climb"]["k"]
    K_TRUE["climb"] *= 1.2
    try:
        rec2, *_ = _synthetic()
    finally:
        K_TRUE["climb"] /= 1.2
    moved = turning.turning(rec2, data, profiles, u, draws=400)["climb"]["k"]
    assert moved["slope"] - base["slope"] > 3 * max(base["slope_sd"], moved["slope_sd"])


def test_turn_rate_across_a_gap():
    """No difference is taken across a gap (a surfacing): each stretch has its own rates, and the
    unwrapped heading makes a 2 pi wrap no turn."""
    t = np.r_[np.arange(10.0) * 4, 1000 + np.arange(10.0) * 4]
    psi = np.r_[0.01 * t[:10], 3.0 + 0.02 * (t[10:] - 1000)]
    r = turning.turn_rates(t, np.mod(psi - 0.02, 2 * np.pi))
    np.testing.assert_allclose(r[:10], 0.01, atol=1e-12)
    np.testing.assert_allclose(r[10:], 0.02, atol=1e-12)


def test_refuses_one_profile():
    with pytest.raises(ValueError, match="at least two profiles"):
        turning.turn_gain(np.arange(5.0), np.arange(5.0), np.zeros(5))


@pytest.fixture(scope="module")
def fixture_turns():
    return turning.measure([FIXTURE / "comet-2016-174-05-001.dbd", FIXTURE / "comet-2016-174-05-001.ebd"], draws=400)


def test_fixture_fin_turns_to_starboard(fixture_turns):
    """comet's fin turns it: in both phases the turn rate grows with m_fin, by more than 4 of its
    uncertainties (4 profiles each), clockwise seen from above (starboard) for m_fin > 0; and
    the climb turns faster per fin angle than the dive."""
    for phase in ("dive", "climb"):
        b = fixture_turns[phase]["b"]
        assert b["groups"] == 4
        assert b["slope"] > 4 * b["slope_sd"], (phase, b)
    assert fixture_turns["climb"]["k"]["slope"] > fixture_turns["dive"]["k"]["slope"]


def test_fixture_flies_nearly_level(fixture_turns):
    """The roll hardly follows the fin: below 0.05 rad per rad of fin in either phase (the model's
    rudder with the lateral slide held at zero: ~2.6 rad per rad, docs/tasks.md)."""
    for phase in ("dive", "climb"):
        assert abs(fixture_turns[phase]["roll_slope"]["slope"]) < 0.05, fixture_turns[phase]["roll_slope"]


# comet's curvature per fin angle k [1/m per rad] and its bootstrap uncertainty, on the full record
# (36 profiles; docs/realdata.md, "Turning on the rudder": the module's command on gliderflight's
# files, which the repository does not ship), and its roll per rad of fin.
COMET_K = {"dive": (0.1568, 0.0159), "climb": (0.2399, 0.0079)}


def test_models_slocum_turns_as_comet_with_its_rudder_alone():
    """models/slocum on the waypoint task's glides (26 deg, 0.3 m/s), the lateral slide held at
    zero (BatteryPitchServo's default: a Slocum has no lateral battery), the rudder at 0.1 rad:
    the curvature per fin angle -b / V within 2 of comet's uncertainties in both phases (what its
    fin's effective area was calibrated on), the turn to port for a positive deflection in both
    (before the hull's CG was calibrated below its CB the dive's turn reversed), and the hull
    within 0.05 rad of level (comet: 0.003 and 0.011 rad at its largest fin)."""
    from movingmass import tasks
    from movingmass.control.glide import SawtoothPilot
    from movingmass.control.pitch import BatteryPitchServo
    from movingmass.scenario import slide_ranges_of
    from movingmass.tasks import baselines

    task = tasks.load("glider/waypoint", task_kwargs={"vehicle": "slocum"}).task
    regs = SawtoothPilot(task.params, task.dive, task.climb, task.depth_top, task.depth_bottom).regulators
    servo = BatteryPitchServo(task.params, slide_ranges_of(task.model_name, task.params)[0])
    turns = baselines.rudder_turns(task, regs, servo, 0.1)
    for phase, (k, sd) in COMET_K.items():
        t = turns[phase]
        assert t["gain"] < 0, (phase, t)
        assert abs(-t["gain"] / task.dive.speed - k) < 2 * sd, (phase, t)
        assert abs(t["roll"]) < 0.05, (phase, t)
