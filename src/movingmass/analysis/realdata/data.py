"""FlightData: the channels of a glider record that the flight model uses, checked once."""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["FlightData", "REQUIRED", "OPTIONAL"]

# Channel -> unit, as the table readers name them (docs/realdata.md, "Input").
REQUIRED = {"time": "s since 1970", "pressure": "dbar", "pitch": "rad", "buoyancy_drive": "cc",
            "density": "kg/m^3"}
OPTIONAL = {"battery_position": "in", "speed": "m/s"}


def _nan_runs(x: np.ndarray) -> list[tuple[int, int]]:
    """[(first, last)] sample index of every run of NaN (or inf) in x."""
    bad = ~np.isfinite(x)
    if not bad.any():
        return []
    edges = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1))


@dataclasses.dataclass(frozen=True, eq=False)
class FlightData:
    """One glider record, one sample per CTD scan.

    time (n,) [s since 1970], strictly increasing; pressure (n,) [dbar]; pitch (n,) [rad] as
    recorded (no correction; nose up positive); buoyancy_drive (n,) [cc] (the pumped volume,
    positive: lighter); density (n,) [kg/m^3] in situ; battery_position (n,) [in] or None;
    speed (n,) [m/s] or None, a measured speed through water (NaN where none); source: where
    it was read from (for messages).

    Raises ValueError (one line, naming the channel and the source) for: fewer than 2 samples,
    arrays of different lengths, a time that does not increase or repeats, and any NaN or inf in
    a required channel or in battery_position (the first run is named). NaN in ``speed`` means
    "not measured here" and is allowed.
    """

    time: np.ndarray
    pressure: np.ndarray
    pitch: np.ndarray
    buoyancy_drive: np.ndarray
    density: np.ndarray
    battery_position: np.ndarray | None = None
    speed: np.ndarray | None = None
    source: str = "the data"

    def __post_init__(self):
        n = None
        for name in (*REQUIRED, *OPTIONAL):
            value = getattr(self, name)
            if value is None:
                continue
            arr = np.array(value, dtype=float).ravel()
            if n is None:
                n = arr.size
                if n < 2:
                    raise ValueError(f"{self.source}: {n} samples (an empty or unreadable record)")
            elif arr.size != n:
                raise ValueError(f"{self.source}: channel {name} has {arr.size} samples, time has {n}")
            if name != "speed":
                runs = _nan_runs(arr)
                if runs:
                    a, b = runs[0]
                    raise ValueError(f"{self.source}: channel {name} has {int((~np.isfinite(arr)).sum())} "
                                     f"NaN samples in {len(runs)} run(s), the first at samples {a}..{b}")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        dt = np.diff(self.time)
        if np.any(dt == 0):
            k = int(np.argmax(dt == 0))
            raise ValueError(f"{self.source}: duplicated timestamps: samples {k} and {k + 1} both at "
                             f"t = {self.time[k]!r} s")
        if np.any(dt < 0):
            k = int(np.argmax(dt < 0))
            raise ValueError(f"{self.source}: time does not increase: sample {k + 1} at "
                             f"t = {self.time[k + 1]!r} s comes after {self.time[k]!r} s")

    def __len__(self) -> int:
        return self.time.size

    def with_(self, **changes) -> "FlightData":
        return dataclasses.replace(self, **changes)

    def take(self, index) -> "FlightData":
        """The samples ``index`` (a boolean mask or sorted indices), the same channels."""
        cut = {f.name: (getattr(self, f.name)[index] if getattr(self, f.name) is not None
                        and f.name != "source" else getattr(self, f.name))
               for f in dataclasses.fields(self)}
        return FlightData(**cut)

    def corrected_pitch(self, scale: float = 1.0, offset: float = 0.0) -> np.ndarray:
        """SCALE * pitch + OFFSET [rad] (--pitch-correction; gliderflight's example for comet:
        0.86, -0.004)."""
        return scale * self.pitch + offset
