"""Side by side with gliderflight 1.2.1 (the `gliderflight` extra; skipped without it), issue 16
item 7, on the shipped comet fixture (segment 001: 8 profiles in 10-35 dbar, 0-3 train, 4-7
held out), the same window, split and pitch correction as the full-data figures of
docs/realdata.md (which `python -m movingmass.analysis.realdata.compare` measures)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

gliderflight = pytest.importorskip("gliderflight")

# ~10 s on 2 idle cores (gliderflight's Nelder-Mead fit ~6 s of it): the slow tier.
pytestmark = pytest.mark.slow

from movingmass.analysis.realdata import calibrate as cal  # noqa: E402
from movingmass.analysis.realdata.compare import COMET, compare  # noqa: E402
from movingmass.analysis.realdata.profiles import holdout_split, split_profiles  # noqa: E402
from movingmass.analysis.realdata.readers import read_data, read_speed, speed_on  # noqa: E402
from movingmass.scenario import load_scenario  # noqa: E402
from movingmass._paths import data_dir  # noqa: E402

FIXTURE = Path(__file__).parent / "data" / "comet-2016-174"


@pytest.fixture(scope="module")
def side_by_side():
    data = read_data([FIXTURE / "comet-2016-174-05-001.dbd", FIXTURE / "comet-2016-174-05-001.ebd"])
    t, u = read_speed(FIXTURE / "U_kalman_datasetIII_001.npy")
    data = data.with_(speed=speed_on(data.time, t, u))
    pitch = data.corrected_pitch(*COMET["pitch_correction"])
    profiles = split_profiles(data.pressure, COMET["window"])
    train, holdout = holdout_split(profiles)
    vehicle = load_scenario(data_dir("scenarios") / "slocum_g2.json").vehicle
    start = cal.coefficients_of(vehicle).with_(compressibility=COMET["epsilon"])
    out = compare(data, pitch, profiles, train, holdout, start)
    index = np.concatenate([q.index for q in profiles])
    out["density_range"] = (float(data.density[index].min()), float(data.density[index].max()))
    flight = cal.model_flight(data, pitch, cal.coefficients_of(vehicle).with_(
        K_D0=out["ours"]["coefficients"]["K_D0"], hull_mass=out["ours"]["coefficients"]["hull_mass"]))
    out["speed_median"] = float(np.median(flight.speed[index]))
    return out


def test_same_split(side_by_side):
    assert side_by_side["profiles"] == {"train": [0, 1, 2, 3], "holdout": [4, 5, 6, 7]}


def test_holdout_w_rms_matches_gliderflight(side_by_side):
    ours, gf = side_by_side["ours"]["holdout"], side_by_side["gliderflight"]["holdout"]
    # The same physics (lift and drag balancing m_g - rho (V0 (1 - eps p) + dV)) fitted in the
    # same two coefficients to the same samples; they differ in gliderflight's q = 1/2 rho S U^2
    # with the in-situ rho (ours: rho0 in K_L, K_D0, K_D; 1004.5-1007 against 1004, <= 0.3 %)
    # and its fmin tolerance (xtol 1e-4). The bound: within 2 %.
    assert abs(ours["w_rms"] - gf["w_rms"]) <= 0.02 * gf["w_rms"]
    assert ours["w_rms"] <= 0.043


def test_speed_no_worse_than_gliderflight(side_by_side):
    ours, gf = side_by_side["ours"]["holdout"], side_by_side["gliderflight"]["holdout"]
    # The one difference of the models that moves the speed: gliderflight's q = 1/2 rho U^2 S
    # takes the in-situ rho, ours rho0 = 1004 in K_D0, K_D, K_L. At the same forces the speeds
    # differ by the factor sqrt(rho / rho0) - 1 <= sqrt(1007.1 / 1004) - 1 = 0.15 % of ~0.32 m/s
    # = 5e-4 m/s, which can move the RMS against the DVL either way by as much. On the full
    # record ours is the lower (docs/realdata.md); on this segment they agree within it.
    rho = side_by_side["density_range"]
    bound = side_by_side["speed_median"] * (np.sqrt(rho[1] / COMET["rho0"]) - 1.0)
    assert ours["speed_rms"] <= gf["speed_rms"] + bound
    assert ours["speed_rms"] <= 0.038


def test_fitted_coefficients_agree(side_by_side):
    ours, gf = side_by_side["ours"], side_by_side["gliderflight"]
    assert ours["m_g"] == pytest.approx(gf["m_g"], rel=1e-3)
    assert ours["C_d0"] == pytest.approx(gf["C_d0"], rel=0.03)
    assert 2.5 <= ours["alpha_median_deg"] <= 3.5
