"""Readers of real glider data, into :class:`FlightData`.

* Slocum binary files (.dbd/.ebd/.sbd/.tbd/.mbd/.nbd and their compressed .?cd forms) through
  dbdreader, with their sensor-list cache files (.cac) read from ``cache_dir``;
* a plain table: CSV with a header row, or NPZ, with the columns of :data:`TABLE_COLUMNS`;
* a measured speed through water: a .npy of rows (time, speed) or a CSV with those columns.

The density is in situ, from TEOS-10 (gsw): practical salinity from the conductivity, absolute
salinity with gsw's Baltic conversion inside the Baltic (gsw.SA_from_SP_Baltic, the sea of the
comet data) and the global one elsewhere, then rho_t_exact at the in-situ temperature and
pressure. Every failure is a ValueError (or FileNotFoundError) of one line naming the file and
the sensor or column; none is dbdreader's or numpy's traceback.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np

from movingmass.analysis.realdata.data import FlightData

__all__ = ["SLOCUM_SENSORS", "SLOCUM_SUFFIXES", "TABLE_COLUMNS", "nmea_to_decimal", "in_situ_density",
           "read_slocum", "read_table", "read_data", "read_speed", "speed_on"]

# Slocum sensor -> (FlightData channel, factor to the channel's unit). Synchronised on the CTD's
# own clock, sci_ctd41cp_timestamp (gliderflight's choice: one sample per CTD scan).
SLOCUM_TIME = "sci_ctd41cp_timestamp"
SLOCUM_SENSORS = {
    "sci_water_pressure": ("pressure", 10.0),       # bar -> dbar
    "m_pitch": ("pitch", 1.0),                     # rad
    "m_ballast_pumped": ("buoyancy_drive", 1.0),   # cc
    "sci_water_cond": ("conductivity", 10.0),      # S/m -> mS/cm (what gsw takes)
    "sci_water_temp": ("temperature", 1.0),        # deg C
}
SLOCUM_OPTIONAL = {"m_battpos": ("battery_position", 1.0)}   # inches
SLOCUM_SUFFIXES = (".dbd", ".ebd", ".sbd", ".tbd", ".mbd", ".nbd",
                   ".dcd", ".ecd", ".scd", ".tcd", ".mcd", ".ncd")

# Table columns and units (CSV header names, or NPZ array names).
TABLE_COLUMNS = {"time": "s since 1970", "pressure": "dbar", "pitch": "rad", "buoyancy_drive": "cc",
                 "density": "kg/m^3", "conductivity": "S/m", "temperature": "deg C",
                 "battery_position": "in", "speed": "m/s"}

# Slocum's "no value" for positions (69696969 in NMEA), and anything not on the globe.
_BAD_NMEA = 69696969.0


def nmea_to_decimal(x) -> np.ndarray:
    """Slocum positions, NMEA ddmm.mm (or dddmm.mm), to decimal degrees; bad values -> NaN.

    5430.12 -> 54 + 30.12/60 = 54.502 (sign kept: -5430.12 -> -54.502). Values of 69696969
    (Slocum's "no fix"), minutes >= 60 or magnitudes beyond 180 degrees become NaN.
    """
    x = np.asarray(x, dtype=float)
    a = np.abs(x)
    deg = np.floor(a / 100.0)
    minutes = a - 100.0 * deg
    out = np.sign(x) * (deg + minutes / 60.0)
    bad = ~np.isfinite(x) | (a >= _BAD_NMEA) | (minutes >= 60.0) | (deg > 180.0)
    return np.where(bad, np.nan, out)


def in_situ_density(conductivity, temperature, pressure, latitude: float, longitude: float) -> np.ndarray:
    """In-situ density [kg/m^3] (n,) from conductivity [mS/cm], temperature [deg C] (ITS-90) and
    sea pressure [dbar] (TEOS-10 through gsw) at one position [deg].

    Absolute salinity from gsw.SA_from_SP_Baltic where the position is in the Baltic (where gsw's
    Baltic relation holds; NaN elsewhere), else gsw.SA_from_SP.
    """
    import gsw

    sp = gsw.SP_from_C(conductivity, temperature, pressure)
    lon = np.full_like(sp, float(longitude))
    lat = np.full_like(sp, float(latitude))
    sa = gsw.SA_from_SP_Baltic(sp, lon, lat)
    if np.all(np.isnan(sa)):   # not in the Baltic
        sa = gsw.SA_from_SP(sp, pressure, lon, lat)
    return np.asarray(gsw.rho_t_exact(sa, temperature, pressure), dtype=float)


def _check_position(position, source: str) -> tuple[float, float]:
    lat, lon = (float(v) for v in position)
    if not (np.isfinite(lat) and -90.0 <= lat <= 90.0):
        raise ValueError(f"--position: latitude must be in [-90, 90] deg, got {lat!r}")
    if not (np.isfinite(lon) and -360.0 <= lon <= 360.0):
        raise ValueError(f"--position: longitude must be in [-360, 360] deg, got {lon!r}")
    return lat, lon


@contextlib.contextmanager
def _no_home_cache():
    """Import dbdreader with HOME pointing at a throwaway folder.

    dbdreader creates its default cache folder (~/.local/share/dbdreader) when it is imported.
    We always pass the cache folder explicitly, so that default is never used: importing it
    under a temporary HOME keeps the user's home untouched (and the tests' too).
    """
    old = os.environ.get("HOME")
    with tempfile.TemporaryDirectory(prefix="movingmass-dbdreader-") as tmp:
        os.environ["HOME"] = tmp
        try:
            yield
        finally:
            if old is None:
                del os.environ["HOME"]
            else:
                os.environ["HOME"] = old


def _dbdreader():
    import sys
    if "dbdreader" not in sys.modules:
        with _no_home_cache():
            import dbdreader  # noqa: F401
    return sys.modules["dbdreader"]


def _check_files(paths) -> list[Path]:
    out = []
    for p in paths:
        p = Path(p)
        if not p.exists():
            raise FileNotFoundError(f"data file not found: {p}")
        if p.is_dir():
            raise IsADirectoryError(f"data file is a directory: {p}")
        if p.stat().st_size == 0:
            raise ValueError(f"data file {p} is empty")
        out.append(p)
    return out


def _cache_ids(dbd, path: Path) -> str:
    """The sensor-list CRC that names a Slocum file's cache file (its header's sensor_list_crc)."""
    try:
        with open(path, "rb") as fp:
            head = fp.read(4096).decode("ascii", errors="replace")
    except OSError:
        return "?"
    for line in head.splitlines():
        if line.startswith("sensor_list_crc:"):
            return line.split(":", 1)[1].strip().lower()
    return "?"


def read_slocum(paths, cache_dir=None, position=None) -> FlightData:
    """Slocum binary files (one glider, any number of segments) -> FlightData.

    paths: the .dbd/.ebd/... files (flight and science files of the same segments); cache_dir:
    the folder of their .cac sensor-list files (default: the folder of the first file);
    position: (latitude, longitude) [deg] for gsw, default the median of m_lat/m_lon (NMEA
    ddmm.mm in the files). Samples: one per CTD scan (sci_ctd41cp_timestamp > 0), every sensor
    interpolated onto it (dbdreader's get_sync); scans at the ends of the record where a
    sensor has no value yet (or any more) are cut. m_battpos is read when the files hold it.

    Raises ValueError (one line) for an unreadable file, a missing cache file (naming the
    sensor-list file and the folder searched), a missing sensor, and what FlightData refuses.
    """
    files = _check_files(paths)
    if not files:
        raise ValueError("no data files given")
    for p in files:
        if p.suffix.lower() not in SLOCUM_SUFFIXES:
            raise ValueError(f"{p}: not a Slocum binary file (expected one of {', '.join(SLOCUM_SUFFIXES)})")
    cache = Path(cache_dir) if cache_dir is not None else files[0].parent
    if not cache.is_dir():
        raise FileNotFoundError(f"--cache-dir: folder not found: {cache}")
    dbdreader = _dbdreader()
    source = files[0].name if len(files) == 1 else f"{files[0].name} (+{len(files) - 1} files)"
    for p in files:   # dbdreader's own messages for these are several lines or a traceback
        crc = _cache_ids(dbdreader, p)
        if crc == "?":
            raise ValueError(f"{p}: unreadable (no Slocum header with a sensor_list_crc)")
        if not (cache / f"{crc}.cac").is_file():
            raise ValueError(f"{p.name}: its sensor-list cache file {crc}.cac is missing from {cache} "
                             f"(--cache-dir: the folder of the .cac files)")
    try:
        dbd = dbdreader.MultiDBD(filenames=[str(p) for p in files], cacheDir=str(cache))
    except dbdreader.DbdError as exc:
        raise ValueError(f"{source}: dbdreader cannot read the files: {str(exc).strip().splitlines()[0]}") from None
    try:
        available = set(dbd.parameterNames["eng"]) | set(dbd.parameterNames["sci"])
        missing = [s for s in (SLOCUM_TIME, *SLOCUM_SENSORS) if s not in available]
        if missing:
            raise ValueError(f"{source}: sensor(s) {', '.join(missing)} missing from the files")
        optional = [s for s in SLOCUM_OPTIONAL if s in available]
        names = [*SLOCUM_SENSORS, *optional]
        try:
            synced = dbd.get_sync(SLOCUM_TIME, *names)
        except dbdreader.DbdError as exc:
            raise ValueError(f"{source}: dbdreader cannot read the sensors: "
                             f"{str(exc).strip().splitlines()[0]}") from None
        arrays = np.asarray(synced, dtype=float)
        # arrays: the time base of sci_ctd41cp_timestamp, its values (the CTD's own clock), then
        # each sensor. Samples with no CTD time (0) are scans without a CTD record.
        keep = arrays[1] > 0
        arrays = arrays[:, keep]
        # At the ends of the record a sensor may have no value to interpolate from (the science
        # computer logs a few scans after the flight computer stops): those edge samples are cut.
        # A NaN run inside the record stays, and FlightData refuses it.
        ok = np.all(np.isfinite(arrays), axis=0)
        if ok.any():
            first, last = int(np.argmax(ok)), ok.size - int(np.argmax(ok[::-1]))
            arrays = arrays[:, first:last]
        channels = {SLOCUM_SENSORS.get(s, SLOCUM_OPTIONAL.get(s))[0]: arrays[2 + k]
                    * SLOCUM_SENSORS.get(s, SLOCUM_OPTIONAL.get(s))[1] for k, s in enumerate(names)}
        if position is None:
            lat_lon = []
            for s in ("m_lat", "m_lon"):
                if s not in available:
                    raise ValueError(f"{source}: sensor {s} missing from the files (or give --position LAT LON)")
                _, v = dbd.get(s, decimalLatLon=False, discardBadLatLon=False)
                v = nmea_to_decimal(v)
                v = v[np.isfinite(v)]
                if v.size == 0:
                    raise ValueError(f"{source}: sensor {s} holds no valid position (give --position LAT LON)")
                lat_lon.append(float(np.median(v)))
            position = tuple(lat_lon)
    finally:
        dbd.close()
    lat, lon = _check_position(position, source)
    time = arrays[1]
    _check_time(time, source)
    rho = in_situ_density(channels["conductivity"], channels["temperature"], channels["pressure"], lat, lon)
    return FlightData(time=time, pressure=channels["pressure"], pitch=channels["pitch"],
                      buoyancy_drive=channels["buoyancy_drive"], density=_finite_density(rho, source),
                      battery_position=channels.get("battery_position"), source=source)


def _check_time(time, source):
    """The checks of FlightData on time alone, before the density (which NaN would confuse)."""
    if time.size < 2:
        raise ValueError(f"{source}: {time.size} CTD samples (an empty or unreadable record)")


def _finite_density(rho: np.ndarray, source: str) -> np.ndarray:
    bad = ~np.isfinite(rho)
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"{source}: the in-situ density is NaN at {int(bad.sum())} samples (first: "
                         f"sample {k}): conductivity, temperature or pressure out of TEOS-10's range")
    return rho


def _read_csv(path: Path) -> dict:
    try:
        with open(path, encoding="utf-8") as fp:
            header = fp.readline()
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text CSV file") from None
    names = [h.strip() for h in header.strip().split(",")]
    if not header.strip() or any(not n for n in names):
        raise ValueError(f"{path}: the first line must be a header of column names separated by commas")
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: repeated column name in the header {names}")
    try:
        with warnings.catch_warnings():   # "input contained no data": said below, in one line
            warnings.simplefilter("ignore", UserWarning)
            values = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=float)
    except ValueError as exc:
        raise ValueError(f"{path}: not a table of numbers under the header: {str(exc).splitlines()[0]}") from None
    if values.shape[0] == 0:
        raise ValueError(f"{path}: no rows under the header")
    if values.shape[1] != len(names):
        raise ValueError(f"{path}: {values.shape[1]} columns of numbers but {len(names)} names in the header")
    return {n: values[:, k] for k, n in enumerate(names)}


def _read_npz(path: Path) -> dict:
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: np.asarray(z[k]) for k in z.files}
    except (ValueError, OSError) as exc:
        raise ValueError(f"{path}: not a readable NPZ file ({str(exc).splitlines()[0]})") from None


def read_table(path, position=None) -> FlightData:
    """A CSV (header row) or NPZ table -> FlightData.

    Columns (names exactly; units fixed): time [s since 1970], pressure [dbar], pitch [rad],
    buoyancy_drive [cc], and density [kg/m^3] or conductivity [S/m] with temperature [deg C]
    (then ``position`` (lat, lon) [deg] is required, for gsw); optionally battery_position [in]
    and speed [m/s]. Other columns are refused (a typo would otherwise be silently ignored).
    """
    path = _check_files([path])[0]
    cols = _read_npz(path) if path.suffix.lower() == ".npz" else _read_csv(path)
    source = path.name
    unknown = sorted(set(cols) - set(TABLE_COLUMNS))
    if unknown:
        raise ValueError(f"{source}: unknown column(s) {unknown}; known: {list(TABLE_COLUMNS)}")
    for name, arr in cols.items():
        if arr.dtype.kind not in "iuf" or arr.ndim != 1:
            raise ValueError(f"{source}: column {name} must be one-dimensional numbers, got "
                             f"dtype {arr.dtype} shape {arr.shape}")
    missing = [c for c in ("time", "pressure", "pitch", "buoyancy_drive") if c not in cols]
    if missing:
        raise ValueError(f"{source}: column(s) {', '.join(missing)} missing")
    if "density" in cols:
        rho = cols["density"]
    elif "conductivity" in cols and "temperature" in cols:
        if position is None:
            raise ValueError(f"{source}: the density is computed from conductivity and temperature with "
                             f"gsw, which needs the position: give --position LAT LON")
        lat, lon = _check_position(position, source)
        c, t, p = (np.asarray(cols[k], dtype=float) for k in ("conductivity", "temperature", "pressure"))
        ok = np.isfinite(c) & np.isfinite(t) & np.isfinite(p)
        rho = np.full(c.shape, np.nan)
        rho[ok] = in_situ_density(c[ok] * 10.0, t[ok], p[ok], lat, lon)   # S/m -> mS/cm
        if not np.all(np.isfinite(rho[ok])):
            rho[ok] = _finite_density(rho[ok], source)
    else:
        raise ValueError(f"{source}: column density missing (or conductivity and temperature, with --position)")
    return FlightData(time=cols["time"], pressure=cols["pressure"], pitch=cols["pitch"],
                      buoyancy_drive=cols["buoyancy_drive"], density=rho,
                      battery_position=cols.get("battery_position"), speed=cols.get("speed"),
                      source=source)


def read_data(paths, cache_dir=None, position=None) -> FlightData:
    """Slocum binary files, or one CSV/NPZ table, by their suffixes (see the readers)."""
    paths = [Path(p) for p in paths]
    if not paths:
        raise ValueError("no data files given")
    tables = [p for p in paths if p.suffix.lower() in (".csv", ".npz")]
    if tables:
        if len(paths) > 1:
            raise ValueError(f"a table ({tables[0].name}) must be the only data file, got {len(paths)} files")
        return read_table(paths[0], position)
    return read_slocum(paths, cache_dir, position)


def read_speed(path) -> tuple[np.ndarray, np.ndarray]:
    """A measured speed through water: (time [s since 1970], speed [m/s]), time increasing.

    A .npy of shape (2, n), rows (time, speed) as the comet DVL file U_kalman_datasetIII.npy,
    or a CSV with the columns time and speed. NaN speeds are kept (no measurement there), and
    so is a speed <= 0 made NaN: a glider in flight is never at rest in the water, and the comet
    DVL file stores 0 where the DVL has no estimate (every climb).
    """
    path = _check_files([path])[0]
    if path.suffix.lower() == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise ValueError(f"--speed {path}: not a readable .npy file ({str(exc).splitlines()[0]})") from None
        if arr.ndim != 2 or arr.shape[0] != 2 or arr.dtype.kind not in "iuf":
            raise ValueError(f"--speed {path}: expected an array of two rows (time, speed), got shape "
                             f"{arr.shape} dtype {arr.dtype}")
        t, u = np.asarray(arr[0], float), np.asarray(arr[1], float)
    else:
        cols = _read_csv(path)
        if set(cols) != {"time", "speed"}:
            raise ValueError(f"--speed {path}: expected the columns time, speed, got {list(cols)}")
        t, u = cols["time"], cols["speed"]
    u = np.where(u > 0, u, np.nan)
    if t.size < 2 or not np.all(np.isfinite(t)):
        raise ValueError(f"--speed {path}: needs at least 2 samples with finite times")
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise ValueError(f"--speed {path}: time does not increase at sample {k + 1} ({t[k + 1]!r} after {t[k]!r})")
    return t, u


def speed_on(time: np.ndarray, speed_time: np.ndarray, speed: np.ndarray,
             max_gap: float | None = None) -> np.ndarray:
    """The measured speed interpolated (linearly) onto ``time``; NaN outside its time span, at
    NaN speeds, and across gaps longer than ``max_gap`` [s] (default: 3 times its median
    spacing), where an interpolation would invent a measurement."""
    if max_gap is None:
        max_gap = 3.0 * float(np.median(np.diff(speed_time)))
    out = np.interp(time, speed_time, speed, left=np.nan, right=np.nan)
    k = np.clip(np.searchsorted(speed_time, time), 1, speed_time.size - 1)
    gap = speed_time[k] - speed_time[k - 1]
    bad = (gap > max_gap) | ~np.isfinite(speed[k]) | ~np.isfinite(speed[k - 1])
    out[bad] = np.nan
    return out
