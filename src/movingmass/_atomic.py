"""Atomic output: a file appears complete or not at all (an interrupted run leaves nothing)."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

__all__ = ["atomic_path"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(out):
    """Yield a temporary path beside ``out``; rename it to ``out`` if the block completes.

    The temporary file keeps ``out``'s suffix (writers that pick a format from it still work) and
    gets the ordinary permissions of a new file (0666 less the umask), not mkstemp's 0600.
    """
    out = Path(out)
    if not out.parent.is_dir():
        raise FileNotFoundError(f"output folder does not exist: {out.parent}")
    fd, tmp = tempfile.mkstemp(prefix=f".{out.stem}.partial-", suffix=out.suffix, dir=out.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, out)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
