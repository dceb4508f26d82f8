"""Reading real glider data (issue 16, items 3 and 8): Slocum binary files through dbdreader on
the shipped fixture (tests/data/comet-2016-174), CSV/NPZ tables, the measured speed, NMEA
positions, gsw's density, the profile split, and the one-line refusals of bad input."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from movingmass.analysis.realdata.data import FlightData
from movingmass.analysis.realdata.profiles import holdout_split, split_profiles
from movingmass.analysis.realdata.readers import (in_situ_density, nmea_to_decimal, read_data,
                                                  read_speed, read_table, speed_on)

FIXTURE = Path(__file__).parent / "data" / "comet-2016-174"
SEGMENT = [FIXTURE / "comet-2016-174-05-001.dbd", FIXTURE / "comet-2016-174-05-001.ebd"]
DVL = FIXTURE / "U_kalman_datasetIII_001.npy"


@pytest.fixture(scope="module")
def comet():
    home = Path(os.path.expanduser("~"))
    before = (home / ".local" / "share" / "dbdreader").exists()
    data = read_data(SEGMENT)
    # dbdreader creates ~/.local/share/dbdreader when imported; the reader keeps $HOME untouched.
    assert (home / ".local" / "share" / "dbdreader").exists() == before
    return data


def test_slocum_fixture_reads_through_dbdreader(comet):
    # Segment 001: 2890 CTD scans; 14 at the end have no flight-computer value to interpolate
    # from and are cut (readers.read_slocum), none inside.
    assert 2800 < len(comet) <= 2890
    assert np.all(np.diff(comet.time) > 0)
    assert 0.0 <= comet.pressure.min() < 1.0 and 41.0 < comet.pressure.max() < 42.0   # dbar (bar x 10)
    assert np.abs(comet.pitch).max() < np.radians(40)          # rad
    assert 225 < np.abs(comet.buoyancy_drive).max() < 232       # cc: the +-230 cc pump
    assert comet.battery_position is not None and 0 < comet.battery_position.max() < 1.6   # inches
    # Bornholm Basin in June: brackish, 1004-1008 kg/m^3 in the upper 42 m.
    assert 1004.0 < comet.density.min() < comet.density.max() < 1008.0


def test_nmea_positions():
    np.testing.assert_allclose(nmea_to_decimal([5445.0, -1506.0, 1506.3]), [54.75, -15.1, 15.105],
                               rtol=0, atol=1e-12)
    assert np.all(np.isnan(nmea_to_decimal([69696969.0, 5460.5, np.nan])))


def test_density_baltic_conversion_matters():
    # The same water at 54.75 N 15.10 E (Baltic) and in the North Sea: gsw's Baltic relation
    # gives a different absolute salinity from the same conductivity, so a different density.
    c, t, p = np.array([10.0]), np.array([12.0]), np.array([20.0])
    baltic = in_situ_density(c, t, p, 54.75, 15.10)
    import gsw
    sp = gsw.SP_from_C(c, t, p)
    sa = gsw.SA_from_SP_Baltic(sp, [15.10], [54.75])
    np.testing.assert_allclose(baltic, gsw.rho_t_exact(sa, t, p), rtol=0, atol=1e-9)
    north = in_situ_density(c, t, p, 56.0, 4.0)
    assert abs(float(north[0] - baltic[0])) > 1e-3


def test_profiles_of_the_fixture(comet):
    profiles = split_profiles(comet.pressure, (10, 35))
    assert [q.kind for q in profiles] == ["dive", "climb"] * 4
    for q in profiles:
        p = comet.pressure[q.index]
        assert p.min() >= 10 and p.max() <= 35
        step = np.diff(p)
        assert (np.mean(step > 0) > 0.9) == (q.kind == "dive")
    assert holdout_split(profiles) == ([0, 1, 2, 3], [4, 5, 6, 7])
    assert holdout_split(profiles, [1, 6]) == ([0, 2, 3, 4, 5, 7], [1, 6])


def test_speed_file_and_interpolation(comet):
    t, u = read_speed(DVL)
    on = speed_on(comet.time, t, u)
    # The DVL stores 0 on climbs (no estimate): read as NaN. Dives have their speed.
    profiles = split_profiles(comet.pressure, (10, 35))
    for q in profiles:
        finite = np.isfinite(on[q.index]).mean()
        assert (finite > 0.9) if q.kind == "dive" else (finite == 0.0), (q, finite)
    assert np.all(on[np.isfinite(on)] > 0)
    # Linear interpolation between the DVL's samples: exact at its own times.
    inside = (t > comet.time[0]) & (t < comet.time[-1])
    inside[1:-1] &= np.isfinite(u[:-2]) & np.isfinite(u[1:-1]) & np.isfinite(u[2:])
    inside[[0, -1]] = False
    np.testing.assert_allclose(speed_on(t[inside], t, u), u[inside], rtol=0, atol=1e-15)
    # A gap longer than 3 median spacings is not bridged.
    tt = np.array([0.0, 1.0, 2.0, 10.0, 11.0])
    got = speed_on(np.array([1.5, 5.0, 10.5]), tt, np.arange(5.0))
    assert got[0] == 1.5 and np.isnan(got[1]) and got[2] == 3.5


def _table(tmp_path, comet, **extra):
    cols = {"time": comet.time, "pressure": comet.pressure, "pitch": comet.pitch,
            "buoyancy_drive": comet.buoyancy_drive, "density": comet.density, **extra}
    path = tmp_path / "t.csv"
    path.write_text(",".join(cols) + "\n" + "\n".join(
        ",".join(repr(float(v[k])) for v in cols.values()) for k in range(len(comet))) + "\n")
    return path, cols


def test_csv_and_npz_tables_give_the_same_data(tmp_path, comet):
    path, cols = _table(tmp_path, comet, battery_position=comet.battery_position)
    a = read_table(path)
    np.savez(tmp_path / "t.npz", **cols)
    b = read_data([tmp_path / "t.npz"])
    for name in ("time", "pressure", "pitch", "buoyancy_drive", "density", "battery_position"):
        np.testing.assert_array_equal(getattr(a, name), getattr(comet, name))
        np.testing.assert_array_equal(getattr(b, name), getattr(comet, name))


def test_table_density_from_conductivity_needs_the_position(tmp_path, comet):
    cols = {"time": comet.time[:50], "pressure": comet.pressure[:50], "pitch": comet.pitch[:50],
            "buoyancy_drive": comet.buoyancy_drive[:50], "conductivity": np.full(50, 1.0),
            "temperature": np.full(50, 12.0)}
    np.savez(tmp_path / "c.npz", **cols)
    with pytest.raises(ValueError, match="--position"):
        read_data([tmp_path / "c.npz"])
    d = read_data([tmp_path / "c.npz"], position=(54.75, 15.10))
    np.testing.assert_allclose(d.density, in_situ_density(np.full(50, 10.0), np.full(50, 12.0),
                                                          comet.pressure[:50], 54.75, 15.10), rtol=0, atol=0)


# ----- item 8: refusals, one line each, naming the problem ---------------------------------------

def _one_line(exc_info) -> str:
    text = str(exc_info.value)
    assert "\n" not in text and "Traceback" not in text
    return text


def test_missing_cache_file_names_the_sensor_list_file(tmp_path):
    for p in SEGMENT:
        shutil.copy(p, tmp_path)
    shutil.copy(FIXTURE / "9e3250d8.cac", tmp_path)
    with pytest.raises(ValueError) as e:
        read_data([tmp_path / p.name for p in SEGMENT])
    assert "11d38bfd.cac" in _one_line(e) and "comet-2016-174-05-001.dbd" in str(e.value)


def test_missing_sensor_is_named(tmp_path):
    # The science file alone has no m_pitch (a flight-computer sensor).
    with pytest.raises(ValueError) as e:
        read_data([SEGMENT[1]], cache_dir=FIXTURE)
    assert "m_pitch" in _one_line(e) and "missing" in str(e.value)


@pytest.mark.parametrize("content", [b"", b"not a slocum file at all\n" * 10])
def test_empty_or_unreadable_slocum_file(tmp_path, content):
    p = tmp_path / "bad.dbd"
    p.write_bytes(content)
    with pytest.raises(ValueError) as e:
        read_data([p], cache_dir=FIXTURE)
    assert "bad.dbd" in _one_line(e)


def test_truncated_slocum_file(tmp_path):
    p = tmp_path / "comet-2016-174-05-001.dbd"
    p.write_bytes(SEGMENT[0].read_bytes()[:3000])
    shutil.copy(SEGMENT[1], tmp_path)
    with pytest.raises(ValueError) as e:
        read_data([p, tmp_path / SEGMENT[1].name], cache_dir=FIXTURE)
    _one_line(e)


@pytest.mark.parametrize("content, match", [
    ("", "is empty"),
    ("\n1,2\n", "header"),
    ("time,pressure,pitch,buoyancy_drive,density\n", "no rows"),
    ("time,pressure,pitch,buoyancy_drive,density\n1,2,x,4,5\n", "not a table of numbers"),
    ("time,pressure,pitch,buoyancy_drive,density,spede\n1,2,3,4,5,6\n2,2,3,4,5,6\n", "unknown column"),
    ("time,pressure,pitch,density\n1,2,3,4\n2,2,3,4\n", "buoyancy_drive"),
    ("time,pressure,pitch,buoyancy_drive,density\n1,2,0,4,1005\n1,2,0,4,1005\n", "duplicated timestamps"),
    ("time,pressure,pitch,buoyancy_drive,density\n2,2,0,4,1005\n1,2,0,4,1005\n", "does not increase"),
    ("time,pressure,pitch,buoyancy_drive,density\n1,2,0,4,1005\n2,nan,0,4,1005\n3,nan,0,4,1005\n"
     "4,2,0,4,1005\n", "pressure has 2 NaN samples in 1 run"),
])
def test_bad_tables_are_refused_in_one_line(tmp_path, content, match):
    p = tmp_path / "bad.csv"
    p.write_text(content)
    with pytest.raises(ValueError, match=match) as e:
        read_table(p)
    _one_line(e)


def test_no_dive_in_the_window(comet):
    with pytest.raises(ValueError, match="no dive or climb in the window") as e:
        split_profiles(comet.pressure, (50, 60))
    _one_line(e)


def test_flightdata_refuses_nan_runs_in_battery_position(comet):
    b = comet.battery_position.copy()
    b[100:103] = np.nan
    with pytest.raises(ValueError, match="battery_position has 3 NaN samples"):
        comet.with_(battery_position=b)
    assert isinstance(comet.with_(speed=np.full(len(comet), np.nan)), FlightData)   # speed may be NaN
