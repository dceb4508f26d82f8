"""The water column: density and gauge pressure against depth, and the buoyancy they give.

Written from the definitions of docs/hydrodynamics.md ("The water column"), apart from the
plugin's and the wrench's table walks (this one sums hinge functions, vectorized over batches):

* depth d = -z (the sea surface is world z = 0; the world's z axis is up);
* rho(d): the table [[d_0, rho_0], ..., [d_{n-1}, rho_{n-1}]] interpolated linearly, rho_0 held
  for d < d_0 (including above the surface, d < 0) and rho_{n-1} for d > d_{n-1}; no table:
  the constant ``fluid_density``;
* p(d) = g integral_0^d rho(s) ds, exact for the piecewise-linear rho (negative above the
  surface: the continuation of the same formula, so that p is smooth where the column is);
* the hull's volume V0 (1 - eps p) at its centre of buoyancy, the engine's dV unchanged at its
  own point; each displaced volume feels the density at its own depth.

Every array may carry leading batch dimensions, like the rest of :mod:`movingmass.reference`.
"""

from __future__ import annotations

import numpy as np

from movingmass.params import DynamicsArrays

__all__ = ["column", "hull_buoyancy_mass", "engine_buoyancy_mass", "buoyancy_potential",
           "row_coordinate"]


def _hinges(depth, table):
    """rho(d) and F(d) = integral_{d_0}^{d} rho for a table (..., n, 2), n >= 1 (padded rows of
    zero width contribute nothing)."""
    d = np.asarray(depth, dtype=float)[..., None]           # (..., 1)
    nodes, rho = table[..., :, 0], table[..., :, 1]           # (..., n)
    lo, hi = nodes[..., :-1], nodes[..., 1:]
    width = hi - lo
    slope = np.divide(rho[..., 1:] - rho[..., :-1], width, out=np.zeros_like(width), where=width > 0)
    x = np.clip(d, lo, hi) - lo                               # the part of each segment above d
    first, last = nodes[..., :1], nodes[..., -1:]
    below = np.minimum(d - first, 0.0)[..., 0]                # d above the table: rho_0 held
    beyond = np.maximum(d - last, 0.0)[..., 0]                # d below the table: rho_{n-1} held
    density = rho[..., 0] + np.sum(slope * x, -1)
    integral = (rho[..., 0] * below + np.sum(rho[..., :-1] * x + 0.5 * slope * x * x, -1)
                + rho[..., -1] * beyond)
    return density, integral


def column(depth, p: DynamicsArrays):
    """(rho (...) [kg/m^3], p (...) [Pa]) at ``depth`` (...) [m]: density and gauge pressure."""
    g = p.gravity
    table = np.asarray(p.density_profile, dtype=float)
    if table.shape[-2] == 0:
        rho = np.broadcast_to(p.fluid_density, np.shape(depth)) * 1.0
        return rho, g * p.fluid_density * np.asarray(depth, dtype=float)
    density, integral = _hinges(depth, table)
    _, at_surface = _hinges(np.zeros(np.shape(p.fluid_density)), table)
    return density, g * (integral - at_surface)


def hull_buoyancy_mass(depth, p: DynamicsArrays):
    """rho(d_B) V0 (1 - eps p(d_B)) (...) [kg]: the hull's displaced mass at its CB depth."""
    rho, pressure = column(depth, p)
    volume = p.displaced_mass / p.fluid_density
    return rho * volume * (1.0 - p.compressibility * pressure)


def engine_buoyancy_mass(depth, engine_volume, p: DynamicsArrays):
    """rho(d_e) dV (...) [kg]: the engine's displaced mass at its own depth (eps does not act)."""
    rho, _ = column(depth, p)
    return rho * engine_volume


def buoyancy_potential(depth_cb, depth_engine, engine_volume, p: DynamicsArrays):
    """The potential energy (...) [J] of the buoyancy: V0 (p_B - eps p_B^2 / 2) + dV p_e.

    d/dd of it is g rho V (the buoyancy's magnitude), since dp/dd = g rho: so the buoyancy at
    each point is the (negative) gradient of this potential, and the energy with it is conserved.
    """
    _, p_b = column(depth_cb, p)
    _, p_e = column(depth_engine, p)
    volume = p.displaced_mass / p.fluid_density
    return volume * (p_b - 0.5 * p.compressibility * p_b * p_b) + engine_volume * p_e


def row_coordinate(p: DynamicsArrays, current=None):
    """rows(t, y) -> float for :func:`movingmass.reference.integrate.reference`: the centre of
    buoyancy's depth mapped to the row index (linear between rows, extended beyond the ends by
    the first and last segments' widths), an integer exactly at the rows, where rho has a kink.

    y is the full state (b, q, ...) of :mod:`movingmass.reference.equations`; with ``current`` c
    it is the water frame's, and the ground height is b'_z + c_z t. None without a profile.
    The engine's own crossings (a force ~ rho dV g, 1e-4 of the hull's) are not tracked.
    """
    from movingmass._linalg import quat_to_mat

    table = np.asarray(p.density_profile, dtype=float)
    if table.ndim != 2 or table.shape[0] < 2:
        return None
    nodes = table[:, 0]
    index = np.arange(nodes.size, dtype=float)
    first, last = nodes[1] - nodes[0], nodes[-1] - nodes[-2]
    cz = 0.0 if current is None else float(np.asarray(current, dtype=float)[2])
    centre = np.asarray(p.hull_centre, dtype=float)

    def rows(t, y):
        gam = quat_to_mat(y[3:7] / np.linalg.norm(y[3:7]))[2] * -1.0   # Gamma = R^T (0, 0, -1)
        depth = -(y[2] + cz * t) + gam @ centre
        if depth < nodes[0]:
            return (depth - nodes[0]) / first
        if depth > nodes[-1]:
            return index[-1] + (depth - nodes[-1]) / last
        return float(np.interp(depth, nodes, index))
    return rows
