"""The callback's scalar fast path (movingmass.mujoco.wrench_fast) against the readable wrench.

wrench_fast evaluates the same terms as movingmass.mujoco.wrench with Python floats and written-
out products (the callback backend uses it); here both are evaluated at random hulls, states,
currents and gravities. The two sum the same products in different orders, so they agree to
round-off: each entry is a sum of at most ~40 products, whose rounding errors are at most
~40 x 2^-53 ~ 5e-15 of the largest term; ROUND_OFF = 1e-13 of the largest entry leaves a factor
of 20 for the magnitudes of the partial sums, and any wrong sign, index or term is off by O(1).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from movingmass.mujoco import wrench
from movingmass.mujoco.hydro import HydroDescription
from movingmass.mujoco.wrench_fast import FastHull

ROUND_OFF = 1e-13
LOWER = [i * 6 + j for i in range(6) for j in range(i + 1)]  # M's stored lower triangle, row by row


def rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def hull(rng, full: bool, damping: bool, lift: bool) -> HydroDescription:
    if full:
        a = rng.normal(size=(6, 6))
        theta = a @ a.T + np.diag([1.0, 2.0, 3.0, 20.0, 30.0, 40.0])
    else:
        theta = np.diag(rng.uniform(0.5, 60.0, size=6))
    f = rotation(rng)
    kw = {}
    if damping:
        kw.update(damping_linear=rng.uniform(0, 10, 6), damping_quadratic=rng.uniform(0, 20, 6))
    if lift:
        kw.update(forward_axis=f[:, 0], down_axis=f[:, 2], coefficients=rng.normal(size=12) * 10)
    return HydroDescription(density=1025.0, volume=0.07, centre=rng.normal(size=3) * 0.05,
                            added_inertia=theta, **kw)


CASES = [dict(full=full, damping=damping, lift=lift) for full in (False, True)
         for damping, lift in ((False, False), (True, False), (False, True), (True, True))]


@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join(k for k, v in c.items() if v) or "diag")
def test_fast_path_equals_readable_wrench_to_round_off(case):
    rng = np.random.default_rng(sum(1 << i for i, v in enumerate(case.values()) if v))
    h = hull(rng, **case)
    fast = FastHull(h)
    assert not fast.readable and fast.diagonal == (not case["full"])
    for k in range(10):
        R = rotation(rng)
        qvel = rng.normal(size=6) * np.array([0.5, 0.5, 0.5, 0.3, 0.3, 0.3])
        gravity = None if k % 4 == 3 else rng.normal(size=3) * 5
        current = rng.normal(size=3) * 0.3 if k % 2 else np.zeros(3)
        dv, pe = (rng.uniform(-1e-3, 1e-3), rng.normal(size=3) * 0.3) if k % 3 else (0.0, None)
        want = wrench.qfrc_free_joint(h, R, qvel, gravity, current, dv, pe)
        got = fast.qfrc(R.reshape(-1).tolist(), qvel.tolist(),
                        None if gravity is None else gravity.tolist(), current.tolist(), dv, pe)
        np.testing.assert_allclose(got, want, rtol=0, atol=ROUND_OFF * np.abs(want).max())
        block = wrench.added_mass_block(R, h.added_inertia).reshape(-1)[LOWER]
        np.testing.assert_allclose(fast.block(R.reshape(-1).tolist()), block, rtol=0,
                                   atol=ROUND_OFF * np.abs(block).max())


def test_block_is_cached_for_the_last_orientation_only():
    rng = np.random.default_rng(4)
    h = hull(rng, full=False, damping=False, lift=False)
    fast = FastHull(h)
    R1, R2 = (rotation(rng).reshape(-1).tolist() for _ in range(2))
    b1 = fast.block(R1).copy()
    assert np.array_equal(fast.block(list(R1)), b1)   # same orientation: the cached entries
    fast._key = None
    np.testing.assert_array_equal(fast.block(R1), b1)  # recomputed: the same numbers
    b2 = fast.block(R2)
    want = wrench.added_mass_block(np.reshape(R2, (3, 3)), h.added_inertia).reshape(-1)[LOWER]
    np.testing.assert_allclose(b2, want, rtol=0, atol=ROUND_OFF * np.abs(want).max())
    assert not np.allclose(b1, b2)


def test_unknown_description_field_goes_to_the_readable_wrench():
    """A field this module does not evaluate (a term added to the readable twin first) hands
    the hull to wrench.qfrc_free_joint whole, unless it is at its default."""
    Extended = dataclasses.make_dataclass("Extended", [("new_term", float, dataclasses.field(default=0.0))],
                                          bases=(HydroDescription,), frozen=True, eq=False)
    rng = np.random.default_rng(5)
    base = hull(rng, full=True, damping=True, lift=False)
    fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    assert not FastHull(Extended(**fields)).readable
    h = Extended(**fields, new_term=1.0)
    fast = FastHull(h)
    assert fast.readable
    R, qvel = rotation(rng), rng.normal(size=6)
    want = wrench.qfrc_free_joint(h, R, qvel, [0, 0, -9.81], [0.1, 0, 0])
    got = fast.qfrc(R.reshape(-1).tolist(), qvel.tolist(), [0, 0, -9.81], [0.1, 0, 0])
    np.testing.assert_array_equal(got, want)


def test_water_column_goes_to_the_readable_wrench():
    """A density profile or a compressibility (buoyancy by depth) is left to wrench.py, with the
    body origin's position; at their defaults the hull stays on the fast path."""
    rng = np.random.default_rng(6)
    base = hull(rng, full=False, damping=False, lift=False)
    fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base)}
    assert not FastHull(base).readable
    h = HydroDescription(**dict(fields, density_profile=[[0.0, 1020.0], [200.0, 1030.0]],
                                compressibility=3e-10))
    fast = FastHull(h)
    assert fast.readable
    R, qvel, origin = rotation(rng), rng.normal(size=6), np.array([1.0, 2.0, -40.0])
    want = wrench.qfrc_free_joint(h, R, qvel, [0, 0, -9.81], [0, 0, 0], 2e-4, [0, 0, 0.3], origin)
    got = fast.qfrc(R.reshape(-1).tolist(), qvel.tolist(), [0, 0, -9.81], [0, 0, 0], 2e-4,
                    [0, 0, 0.3], origin)
    np.testing.assert_array_equal(got, want)
