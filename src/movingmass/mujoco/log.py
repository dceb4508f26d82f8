"""MuJoCo's warning messages, kept for our own message instead of written to MUJOCO_LOG.TXT.

MuJoCo's default warning handler prints ``WARNING: Nan, Inf or huge value in QACC ...`` on
stdout and appends it to ``MUJOCO_LOG.TXT`` in the working folder: a stray file beside every
run that warned, and a line before ours on the terminal. :func:`install` routes warnings
(``mujoco.set_mju_user_warning``) here instead: the newest :data:`KEPT` texts are kept, and
:func:`movingmass.mujoco.simulate.check_warnings` quotes the last one in its
``MujocoWarningError`` (the command line's exit 3 message). MuJoCo still counts every warning in
``MjData.warning``, which is what our runs (and dm_control's Physics) check after each step, so
nothing is lost by not printing.

Installed when ``movingmass.mujoco`` is imported, and again after dm_control is imported
(:mod:`movingmass.tasks`), since dm_control installs its own handler (absl logging) on import.
Thread-safe: rollout's worker threads may warn (a deque's append is atomic).
"""

from __future__ import annotations

import collections

import mujoco

__all__ = ["install", "installed", "messages", "last", "clear", "KEPT"]

KEPT = 20   # newest messages kept (a run that warns at every step must not grow memory)

_MESSAGES: collections.deque = collections.deque(maxlen=KEPT)


def _keep(message) -> None:
    text = message.decode(errors="replace") if isinstance(message, bytes) else str(message)
    _MESSAGES.append(" ".join(text.split()))


def install() -> None:
    """Route MuJoCo's warnings to :func:`messages` (idempotent; replaces dm_control's handler)."""
    if mujoco.get_mju_user_warning() is not _keep:
        mujoco.set_mju_user_warning(_keep)


def installed() -> bool:
    return mujoco.get_mju_user_warning() is _keep


def messages() -> list[str]:
    """The newest MuJoCo warning texts, oldest first (at most KEPT)."""
    return list(_MESSAGES)


def last() -> str:
    """The newest MuJoCo warning text ("" if none since the last :func:`clear`)."""
    try:
        return _MESSAGES[-1]
    except IndexError:
        return ""


def clear() -> None:
    _MESSAGES.clear()
