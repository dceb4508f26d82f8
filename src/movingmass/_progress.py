"""The one progress protocol of every long call: a tqdm-compatible meter.

A long function takes ``progress=None`` or any object with tqdm's ``reset(total=...)`` and
``update(n)``: it calls ``reset(total)`` once with the amount of work, in its own unit (steps,
samples, frames, points; the docstring says which), then ``update(n)`` as work is done. Pass a
``tqdm.tqdm()`` to see a bar; the caller owns (and closes) the meter.
"""

from __future__ import annotations

from typing import Any, Protocol

__all__ = ["Progress", "NO_PROGRESS", "meter", "part_of", "bar", "shown", "LogLines"]


class Progress(Protocol):
    def reset(self, total: float | None = None) -> Any: ...

    def update(self, n: float = 1) -> Any: ...


class _NoProgress:
    def reset(self, total=None) -> None:
        pass

    def update(self, n=1) -> None:
        pass


NO_PROGRESS = _NoProgress()


def meter(progress: Progress | None) -> Progress:
    """``progress`` itself, or a meter that does nothing for None."""
    return NO_PROGRESS if progress is None else progress


class _Part:
    """A meter for one part of a larger job: its updates count in the whole; its reset does not."""

    def __init__(self, whole: Progress):
        self._whole = whole

    def reset(self, total=None) -> None:
        pass

    def update(self, n=1) -> None:
        self._whole.update(n)


def part_of(whole: Progress | None) -> Progress:
    """The meter to hand a sub-call whose work ``whole`` already counts in its total."""
    return _Part(meter(whole))


def shown(enabled: bool | None = None) -> bool:
    """Whether to draw a bar: ``enabled``, or for None only when stderr is a terminal (a bar
    redrawn into a log file is hundreds of lines of carriage returns)."""
    import sys

    if enabled is not None:
        return bool(enabled)
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):   # no stderr, or a closed one
        return False


class LogLines:
    """A meter for log files: one plain line on stderr per update, ``DESC: 3/9 UNITs (41 s)``.

    For long calls whose updates are few (a validation case, a sweep row): where stderr is not
    a terminal a tqdm bar would be redrawn as hundreds of carriage-return lines, and nothing at
    all says whether a 5-minute job is alive.
    """

    def __init__(self, desc: str, unit: str = "it", file=None):
        import sys
        import time
        self._desc, self._unit, self._file = desc, unit, file or sys.stderr
        self._clock = time.monotonic
        self._start, self._total, self._done = self._clock(), None, 0.0

    def reset(self, total=None) -> None:
        self._start, self._total, self._done = self._clock(), total, 0.0

    def update(self, n=1) -> None:
        self._done += n
        of = "" if self._total is None else f"/{self._total:g}"
        print(f"{self._desc}: {self._done:g}{of} {self._unit}s ({self._clock() - self._start:.0f} s)",
              file=self._file, flush=True)

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def bar(desc: str, enabled: bool | None = None, unit: str = "it", lines: bool = False, **kwargs):
    """A tqdm bar on stderr (``enabled=None``: only on a terminal), for the command line.

    lines: where no bar is drawn because stderr is not a terminal (``enabled=None``), print a
    :class:`LogLines` line per update instead (for calls with few, long updates).
    """
    import sys

    from tqdm import tqdm
    if lines and enabled is None and not shown(None):
        return LogLines(desc, unit)
    kwargs.setdefault("leave", False)
    return tqdm(desc=desc, unit=unit, file=sys.stderr, disable=not shown(enabled), **kwargs)
