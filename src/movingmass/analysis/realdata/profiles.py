"""Dives and climbs: splitting a record into profiles, and the pressure window.

A profile is a monotonic leg of the pressure record between two turning points (the surface or
the bottom of a yo). Turning points are found with a hysteresis: the pressure must come back by
:data:`TURN_HYSTERESIS` dbar from its last extreme before a turn counts, so that sensor noise
and the wobble at the surface make none. The window [PMIN, PMAX] dbar then cuts the surface and
the turns, where the flight is not steady. Profiles are numbered from 0 in time order among those
that keep at least :data:`MIN_SAMPLES` samples in the window: the numbers that the command line's
``--holdout-profiles`` takes.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["Profile", "split_profiles", "TURN_HYSTERESIS", "MIN_SAMPLES", "holdout_split"]

# [dbar] Twenty times the 0.1 dbar noise of a Slocum CTD's pressure (comet: steps of 0.01 bar):
# no noise makes a turn, and a leg shorter than 2 dbar (2 m) is no profile of the steady model.
TURN_HYSTERESIS = 2.0
# A profile needs one 31-sample running mean (w_rms_smoothed) in its windowed stretch.
MIN_SAMPLES = 31


@dataclasses.dataclass(frozen=True)
class Profile:
    """One dive or climb: number (0.. in time order), kind "dive" or "climb", and the indices
    (sorted, into the record) of its samples inside the pressure window."""

    number: int
    kind: str
    index: np.ndarray

    @property
    def n(self) -> int:
        return int(self.index.size)


def _turning_points(p: np.ndarray, h: float) -> list[int]:
    """Indices of the alternating extremes of p, each confirmed by a retreat of more than h."""
    turns = [0]
    direction = 0          # +1 going down (pressure up), -1 going up, 0 not yet known
    ext = 0                # index of the running extreme
    for k in range(1, p.size):
        if direction >= 0 and p[k] > p[ext] and direction == 1:
            ext = k
        elif direction <= 0 and p[k] < p[ext] and direction == -1:
            ext = k
        if direction == 0:
            if p[k] - p[0] > h:
                direction, ext = 1, int(np.argmax(p[:k + 1]))
                turns[0] = int(np.argmin(p[:k + 1]))
            elif p[0] - p[k] > h:
                direction, ext = -1, int(np.argmin(p[:k + 1]))
                turns[0] = int(np.argmax(p[:k + 1]))
        elif direction == 1 and p[ext] - p[k] > h:
            turns.append(ext)
            direction, ext = -1, k
        elif direction == -1 and p[k] - p[ext] > h:
            turns.append(ext)
            direction, ext = 1, k
    turns.append(p.size - 1 if direction == 0 else ext)
    return turns


def split_profiles(pressure, window=(None, None), hysteresis: float = TURN_HYSTERESIS,
                   min_samples: int = MIN_SAMPLES) -> list[Profile]:
    """The profiles of a pressure record [dbar] (n,) inside ``window`` (PMIN, PMAX) [dbar].

    window: None for an end means no cut there. Returns the profiles in time order, numbered
    from 0 (only those with at least ``min_samples`` samples inside the window). Raises
    ValueError if the window is empty or inverted, or if no dive or climb crosses it.
    """
    p = np.asarray(pressure, dtype=float)
    lo = -np.inf if window[0] is None else float(window[0])
    hi = np.inf if window[1] is None else float(window[1])
    if not lo < hi:
        raise ValueError(f"--window: PMIN must be less than PMAX [dbar], got {window[0]} {window[1]}")
    # The turning points are found on the pressure's 5-sample running median: a spike of one or
    # two samples (a bad scan) makes no turn.
    pad = np.pad(p, 2, mode="edge")
    smooth = np.median(np.lib.stride_tricks.sliding_window_view(pad, 5), axis=1)
    turns = _turning_points(smooth, hysteresis)
    inside = (p >= lo) & (p <= hi)
    out = []
    for a, b in zip(turns[:-1], turns[1:]):
        if b <= a:
            continue
        idx = np.arange(a, b + 1)
        idx = idx[inside[idx]]
        if idx.size < min_samples:
            continue
        kind = "dive" if smooth[b] > smooth[a] else "climb"
        out.append(Profile(len(out), kind, idx))
    if not out:
        raise ValueError(f"no dive or climb in the window [{window[0]}, {window[1]}] dbar with at least "
                         f"{min_samples} samples (pressures in the data: {np.nanmin(p):.3g} to "
                         f"{np.nanmax(p):.3g} dbar)")
    return out


def holdout_split(profiles: list[Profile], holdout=None) -> tuple[list[int], list[int]]:
    """(train, holdout) profile numbers. holdout: None for the second half (the last n // 2
    profiles: 18..35 of 36; of an odd number the middle one trains), or a list of profile
    numbers. Raises ValueError for unknown numbers, repeats, or an empty side."""
    n = len(profiles)
    if holdout is None:
        held = list(range(n - n // 2, n))   # the second half; an odd profile more trains
    else:
        held = [int(k) for k in holdout]
        bad = sorted({k for k in held if not 0 <= k < n})
        if bad:
            raise ValueError(f"--holdout-profiles: no profile(s) {bad} (the window keeps profiles 0..{n - 1})")
        if len(set(held)) != len(held):
            raise ValueError(f"--holdout-profiles: a profile is listed twice: {held}")
        held = sorted(held)
    train = [k for k in range(n) if k not in set(held)]
    if not train:
        raise ValueError(f"no training profiles: all {n} profiles of the window are held out")
    if not held:
        raise ValueError(f"no hold-out profiles: the window keeps {n} profile(s)")
    return train, held
