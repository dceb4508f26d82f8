"""The steady glide of a vehicle at every sample of a record, vectorized.

At a steady glide in the vertical plane (Omega = 0, v constant) the full 6-DOF equations of
motion reduce, for the translation, to lift and drag balancing the net weight (docs/glider.md;
the added-mass terms P x Omega vanish with Omega, and the Munk moment only sets where the moving
mass sits, not the glide). With pitch theta (nose up positive), angle of attack alpha =
atan2(v3, v1) (body e3 down) and glide angle xi = theta - alpha (a dive: xi < 0, alpha > 0)::

    D = (K_D0 + K_D alpha^2) V^2 = -m0 g sin(xi)       (along the path)
    L = (K_L0 + K_L alpha) V^2   =  m0 g cos(xi)       (across it)

so alpha is the root of f(alpha) = (K_L0 + K_L alpha) tan(theta - alpha) + K_D0 + K_D alpha^2 of
smallest |alpha| on Leonard & Graver's branch (the one movingmass.analysis.glide.glide_from_pitch
returns; tests/test_realdata_steady.py checks the two agree), and V^2 = m0 g cos(xi) / (K_L0 + K_L alpha).
The net weight m0 = m - rho (V0 (1 - eps p) + dV) [kg] takes the in-situ density rho, the
hull's compressibility eps at the gauge pressure p and the pumped volume dV, as gliderflight
(Merckelbach et al. 2019) does. Where no glide exists at the sample's pitch and weight (pitch
and weight disagree, as in a turn, or a glide shallower than the vehicle can fly), the steady
model has no answer: the sample gets V = 0, alpha = 0, xi = theta (gliderflight does the same,
setting U = 0) and is counted in :attr:`SteadyFlight.no_glide`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["SteadyFlight", "net_buoyancy", "steady_flight", "DBAR"]

DBAR = 1e4   # [Pa] per dbar

# The search grid for the smallest-|alpha| root: 512 points from 0 to the steepest angle of
# attack that keeps the glide a dive (or a climb), |alpha| < 90 deg - |theta|, bracketing the
# first sign change, then bisection to 2^-50 of the bracket (round-off: alpha to ~1e-16 rad).
_GRID = 512
_BISECT = 50
# The fast path: the exact root on a table of pitches (per sign of m0), linear interpolation
# (error ~ (spacing)^2 alpha'' / 8: < 1e-5 rad at 256 points over a 1 rad span), then Newton
# steps (quadratic: 1e-6 -> 1e-12 -> round-off). A polish that moves more than _POLISH_MOVE
# has left the table's root (near the shallowest glide, where two roots meet): solved exactly.
_TABLE = 256
_NEWTON = 4
_POLISH_MOVE = 1e-3   # [rad]


@dataclasses.dataclass(frozen=True, eq=False)
class SteadyFlight:
    """The steady glide at each sample (n,): alpha [rad] (positive in a dive), speed V [m/s]
    through the water, glide angle xi [rad] (negative in a dive), w = V sin(xi) [m/s] the
    vertical velocity (positive up), u = V cos(xi) [m/s] horizontal, no_glide (n,) bool."""

    alpha: np.ndarray
    speed: np.ndarray
    glide_angle: np.ndarray
    no_glide: np.ndarray

    @property
    def w(self) -> np.ndarray:
        return self.speed * np.sin(self.glide_angle)

    @property
    def u(self) -> np.ndarray:
        return self.speed * np.cos(self.glide_angle)


def net_buoyancy(mass, volume, compressibility, density, pressure_dbar, buoyancy_drive_cc) -> np.ndarray:
    """m0 = m - rho (V0 (1 - eps p) + dV) [kg] (positive: heavy, a dive).

    mass m [kg] (hull and moving mass), volume V0 [m^3], compressibility eps [1/Pa], density rho
    [kg/m^3] (n,), pressure [dbar] (n,) (gauge), buoyancy_drive dV [cc] (n,) (positive: lighter).
    The engine's dV is added as it is (it does not compress), as in gliderflight.
    """
    p = np.asarray(pressure_dbar, dtype=float) * DBAR
    return mass - np.asarray(density) * (volume * (1.0 - compressibility * p)
                                         + np.asarray(buoyancy_drive_cc) * 1e-6)


def _f(alpha, theta, k):
    return (k["K_L0"] + k["K_L"] * alpha) * np.tan(theta - alpha) + k["K_D0"] + k["K_D"] * alpha ** 2


def _exact_alpha(theta, s, k):
    """The smallest-|alpha| root at each (theta, s): bracketed on a grid, then bisection.
    Returns (alpha, found)."""
    # The glide must stay within 90 deg of the horizontal: a dive (s = +1) needs xi = theta -
    # alpha > -pi/2, i.e. alpha < pi/2 + theta; a climb, -alpha < pi/2 - theta. Both: s alpha <
    # pi/2 + s theta (and never more than pi/2).
    top = np.clip(np.pi / 2 + s * theta, 0.0, np.pi / 2) * (1.0 - 1e-9)
    grid = np.linspace(0.0, 1.0, _GRID)[:, None] * top[None, :]         # s*alpha on [0, top]
    vals = _f(s * grid, theta, k)
    change = (vals[:-1] * vals[1:] <= 0) & np.isfinite(vals[:-1]) & np.isfinite(vals[1:])
    found = change.any(axis=0)
    first = np.argmax(change, axis=0)
    cols = np.arange(theta.size)
    lo = grid[first, cols].copy()
    hi = grid[np.minimum(first + 1, _GRID - 1), cols].copy()
    flo = _f(s * lo, theta, k)
    for _ in range(_BISECT):
        mid = 0.5 * (lo + hi)
        fm = _f(s * mid, theta, k)
        left = np.sign(fm) == np.sign(flo)
        lo = np.where(left, mid, lo)
        flo = np.where(left, fm, flo)
        hi = np.where(left, hi, mid)
    return np.where(found, s * 0.5 * (lo + hi), 0.0), found


def _df(alpha, theta, k):
    t = np.tan(theta - alpha)
    return k["K_L"] * t - (k["K_L0"] + k["K_L"] * alpha) * (1.0 + t * t) + 2.0 * k["K_D"] * alpha


def _alpha(theta, s, k):
    """The smallest-|alpha| root, fast: alpha(theta) depends on the pitch and the sign of m0
    only, so it is solved exactly (:func:`_exact_alpha`) on a table of _TABLE pitches per sign,
    interpolated, and polished by Newton steps; a sample whose polish fails to converge, or
    moves further than the table's interpolation error allows, is solved exactly."""
    alpha = np.zeros_like(theta)
    found = np.zeros(theta.shape, bool)
    for sign in (1.0, -1.0):
        sel = s == sign
        if not sel.any():
            continue
        th = theta[sel]
        grid = np.linspace(th.min(), th.max(), _TABLE) if th.size > _TABLE else np.unique(th)
        ta, tf = _exact_alpha(grid, np.full(grid.shape, sign), k)
        if grid.size > 1:
            a0 = np.interp(th, grid, ta)
            ok0 = np.interp(th, grid, tf.astype(float)) == 1.0
        else:
            a0, ok0 = np.full(th.shape, ta[0]), np.full(th.shape, bool(tf[0]))
        a = a0.copy()
        for _ in range(_NEWTON):
            a = a - _f(a, th, k) / _df(a, th, k)
        scale = k["K_D0"] + k["K_L"] * np.abs(a)
        good = ok0 & np.isfinite(a) & (np.abs(_f(a, th, k)) <= 1e-12 * scale) \
            & (np.abs(a - a0) <= _POLISH_MOVE) & (sign * a >= 0)
        if not good.all():
            bad = ~good
            a[bad], f_bad = _exact_alpha(th[bad], np.full(int(bad.sum()), sign), k)
            good = good.copy()
            good[bad] = f_bad
        alpha[sel], found[sel] = a, good
    return alpha, found


def steady_flight(pitch, m0, coefficients: dict, gravity: float) -> SteadyFlight:
    """The steady glide at pitch theta [rad] (n,) and net weight m0 [kg] (n,).

    coefficients: K_D0 [kg/m], K_D [kg/(m rad^2)], K_L0 [kg/m], K_L [kg/(m rad)] (missing: 0;
    K_L > 0 and K_D0 > 0 required: ValueError otherwise); gravity g [m/s^2].
    """
    k = {name: float(coefficients.get(name, 0.0)) for name in ("K_D0", "K_D", "K_L0", "K_L")}
    if not k["K_L"] > 0 or not k["K_D0"] > 0 or k["K_D"] < 0:
        raise ValueError(f"the steady model needs K_L > 0, K_D0 > 0 and K_D >= 0, got {k}")
    theta = np.asarray(pitch, dtype=float)
    m0 = np.asarray(m0, dtype=float)
    theta, m0 = (np.array(x, dtype=float).ravel() for x in np.broadcast_arrays(theta, m0))
    s = np.where(m0 > 0, 1.0, -1.0)                 # alpha has the sign of m0 (dive: +)
    alpha, found = _alpha(theta, s, k)
    found &= m0 != 0
    xi = theta - alpha
    lift_per_v2 = k["K_L0"] + k["K_L"] * alpha
    with np.errstate(divide="ignore", invalid="ignore"):
        v2 = m0 * gravity * np.cos(xi) / lift_per_v2
    # Leonard & Graver's branch: at a given glide angle the balance is a quadratic in alpha,
    # K_D alpha^2 + K_L tan(xi) alpha + K_D0 + K_L0 tan(xi) = 0, and their glide is its root of
    # smaller |alpha|, on this side of the vertex -K_L tan(xi) / (2 K_D). A root beyond it (a
    # heavy glider nose up "diving" at 40 deg of attack) is the other branch: no glide there.
    branch = 2.0 * k["K_D"] * s * alpha <= -s * k["K_L"] * np.tan(xi) * (1.0 + 1e-12)
    ok = found & branch & np.isfinite(v2) & (v2 > 0)
    speed = np.where(ok, np.sqrt(np.where(ok, v2, 0.0)), 0.0)
    return SteadyFlight(np.where(ok, alpha, 0.0), speed, np.where(ok, xi, theta), ~ok)
