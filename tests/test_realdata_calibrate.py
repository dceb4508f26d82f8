"""The calibration's fit and its identifiability report on synthetic records whose truth is known
(issue 16 item 4)."""

from __future__ import annotations

import numpy as np
import pytest

from movingmass.analysis.realdata import calibrate as cal
from movingmass.analysis.realdata.data import FlightData
from movingmass.analysis.realdata.profiles import split_profiles
from movingmass.analysis.realdata.steady import DBAR, net_buoyancy, steady_flight

RHO = 1005.0
STEP = 1.0   # [s] between samples: ~230 a leg
TRUTH = cal.Coefficients(K_D0=7.6, K_D=527.0, K_L0=0.0, K_L=378.0, hull_mass=61.1,
                         displaced_volume=70 / 1004, compressibility=0.0, moving_mass=9.0, gravity=9.81)


def _record(pitches, drive=230.0):
    """Yo-yos between 5 and 40 dbar, one leg per |pitch| [rad] (dive, climb, ...), flown by the
    steady model itself: with eps = 0 and one density each leg's w is constant, so the pressure
    is linear in time and its central difference (the measured w) is the model's w to round-off."""
    m = TRUTH.hull_mass + TRUTH.moving_mass
    k = {n: getattr(TRUTH, n) for n in ("K_D0", "K_D", "K_L0", "K_L")}
    t, p, th, dv = [], [], [], []
    now, depth = 0.0, 5.0
    for j, pitch in enumerate(pitches):
        sign = -1.0 if j % 2 == 0 else 1.0            # dive (nose down, heavy), climb
        m0 = net_buoyancy(m, TRUTH.displaced_volume, 0.0, np.array([RHO]), np.array([20.0]),
                          np.array([sign * drive]))
        w = steady_flight([sign * pitch], m0, k, TRUTH.gravity).w[0]
        rate = -w * RHO * TRUTH.gravity / DBAR           # dbar/s
        n = int(35.0 / abs(rate) / STEP)
        t.append(now + STEP * np.arange(n))
        p.append(depth + rate * STEP * np.arange(n))
        th.append(np.full(n, sign * pitch))
        dv.append(np.full(n, sign * drive))
        now, depth = now + STEP * n, depth + rate * STEP * n
    cat = np.concatenate
    time = cat(t)
    return FlightData(time=time, pressure=cat(p), pitch=cat(th), buoyancy_drive=cat(dv),
                      density=np.full(time.size, RHO))


@pytest.mark.slow   # ~5 s: the three-coefficient fit wanders along its flat direction
def test_fit_recovers_the_truth_and_flags_constant_pitch():
    data = _record([0.45] * 6)
    profiles = split_profiles(data.pressure, (10, 35))
    assert len(profiles) == 6
    # A start within the pump's +-0.23 kg of the truth: further off, the dives start light (no
    # glide, w = 0, a flat cost) and no local method finds its way back.
    start = TRUTH.with_(K_D0=6.5, hull_mass=61.0)
    res = cal.calibrate(data, data.pitch, profiles, [0, 1, 2], [3, 4, 5], start, ("K_D0", "hull_mass"))
    # Exact data (w to round-off, ~1e-16 m/s): the least squares returns the truth to its
    # tolerances (xtol 1e-12 on steps of the coefficients' own size).
    assert abs(res.coefficients.K_D0 - TRUTH.K_D0) <= 1e-8 * TRUTH.K_D0
    assert abs(res.coefficients.hull_mass - TRUTH.hull_mass) <= 1e-8 * TRUTH.hull_mass
    assert res.report["holdout"]["w_rms"] <= 1e-10
    assert res.report["unidentifiable"] == []
    both = cal.calibrate(data, data.pitch, profiles, [0, 1, 2], [3, 4, 5], start, ("K_D0", "K_D", "hull_mass"))
    # One pitch: the drag is K_D0 + K_D alpha^2 at one alpha, the two are one coefficient.
    assert set(both.report["unidentifiable"]) >= {"K_D0", "K_D"}


def test_varying_pitch_separates_the_drag_terms():
    data = _record([0.3, 0.3, 0.6, 0.6, 0.9, 0.9])
    profiles = split_profiles(data.pressure, (10, 35))
    res = cal.calibrate(data, data.pitch, profiles, list(range(6)), [5], TRUTH.with_(K_D0=6.0, K_D=400.0),
                        ("K_D0", "K_D"))
    assert res.report["unidentifiable"] == []
    assert abs(res.coefficients.K_D - TRUTH.K_D) <= 1e-6 * TRUTH.K_D
