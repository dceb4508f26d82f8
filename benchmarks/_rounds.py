"""The measuring loop of the CPU-time benchmarks: variants interleaved in rounds, one table.

A loaded machine drifts; running every variant once per round, in a fresh random order each
round, puts the drift on every variant alike, so the ratios of the medians stay meaningful
(docs/benchmarks.md). The scripts beside this file import it (`python benchmarks/bench_x.py`
puts this folder first on sys.path).
"""

from __future__ import annotations

import datetime
import os
import random

import numpy as np


def interleaved(measures: dict, repeat: int, seed: int) -> dict:
    """{name: [one value per round]}: measures maps a name to a callable returning its figure."""
    rng = random.Random(seed)
    out = {name: [] for name in measures}
    for _ in range(repeat):
        order = list(measures)
        rng.shuffle(order)
        for name in order:
            out[name].append(measures[name]())
    return out


def header(what: str) -> str:
    """The table's first line: date, cores, load, and what a round measures."""
    return (f"# {datetime.date.today()}, {os.cpu_count()} cores, load average "
            f"{os.getloadavg()[0]:.1f}; {what}")


def medians(times: dict) -> dict:
    return {name: float(np.median(v)) for name, v in times.items()}


def spread(values, fmt: str = ".1f") -> str:
    """'min-max' of one variant's rounds."""
    return f"{min(values):{fmt}}-{max(values):{fmt}}"
