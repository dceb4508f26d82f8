"""Plots of runs (matplotlib, Agg: no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from movingmass._atomic import atomic_path
from movingmass._linalg import quat_angle
from movingmass.state import State
from movingmass.analysis.summary import tilt_deg

__all__ = ["plot_example", "plot_sawtooth"]


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)


def plot_example(t: np.ndarray, reference: State, mujoco: State | None, path, title: str = "") -> None:
    """Four panels: tilt, depth, mass position (reference), and |MuJoCo - reference| (log)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    ax[0, 0].plot(t, tilt_deg(reference.quaternion))
    ax[0, 0].set_ylabel("tilt of long axis from vertical [deg]")
    ax[0, 1].plot(t, reference.position[:, 2])
    ax[0, 1].set_ylabel("height z [m]")
    for i, name in enumerate(("r1", "r2", "r3 - r3(0)")):
        r = reference.mass_position[:, i] - (reference.mass_position[0, i] if i == 2 else 0.0)
        ax[1, 0].plot(t, 1e3 * r, label=name)
    ax[1, 0].set_ylabel("mass position [mm] (body axes)")
    ax[1, 0].legend()
    if mujoco is not None:
        eps = 1e-18  # keep exact zeros on a log axis
        ax[1, 1].semilogy(t, np.linalg.norm(mujoco.position - reference.position, axis=-1) + eps,
                          label="hull position [m]")
        ax[1, 1].semilogy(t, quat_angle(mujoco.quaternion, reference.quaternion) + eps,
                          label="orientation [rad]")
        ax[1, 1].semilogy(t, np.linalg.norm(mujoco.mass_position - reference.mass_position, axis=-1) + eps,
                          label="mass position [m]")
        ax[1, 1].legend()
        ax[1, 1].set_ylabel("|MuJoCo - reference|")
    for a in ax[1]:
        a.set_xlabel("t [s]")
    for a in ax.flat:
        a.grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)


def plot_sawtooth(t: np.ndarray, states: State, path, depth_band=None, stroke=None, commanded=None,
                  title: str = "") -> None:
    """Four panels against time t (T,) [s]: depth [m] (the switching depths ``depth_band`` (top,
    bottom) dashed), pitch [deg] (``commanded`` (T,) pitch [rad] of the phase dashed), speed
    |v| [m/s] and the engine volume dV [m^3] (the ``stroke`` (lo, hi) dashed)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from movingmass.state import gravity_direction, pitch_from_gravity
    pitch = np.degrees(pitch_from_gravity(gravity_direction(states.quaternion)))
    fig, ax = plt.subplots(4, 1, figsize=(10, 9), sharex=True)
    ax[0].plot(t, -states.position[:, 2])
    ax[0].invert_yaxis()
    ax[0].set_ylabel("depth [m]")
    ax[1].plot(t, pitch, label="pitch")
    ax[2].plot(t, np.linalg.norm(states.velocity, axis=-1))
    ax[2].set_ylabel("speed |v| [m/s]")
    ax[3].plot(t, 1e3 * np.asarray(states.engine_volume))
    ax[3].set_ylabel("engine volume dV [L]")
    ax[1].set_ylabel("pitch [deg]")
    for y in (depth_band or ()):
        ax[0].axhline(y, ls="--", c="k", lw=0.8)
    if commanded is not None:
        ax[1].plot(t, np.degrees(commanded), "k--", lw=0.8, label="commanded glide's pitch")
        ax[1].legend(loc="upper left", fontsize=8)
    for y in (stroke or ()):
        ax[3].axhline(1e3 * y, ls="--", c="k", lw=0.8)
    ax[3].set_xlabel("t [s]")
    for a in ax:
        a.grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
