"""Lift and drag at every angle (docs/hydrodynamics.md section 7): Leonard & Graver's form inside
the configured ranges, the full-envelope form beyond, a C3 blend between.

The three copies are held to each other elsewhere: the plugin against a flow-frame twin written
in tests/test_plugin_config.py (every zone, configured ranges) and against mujoco/wrench.py in
tests/test_hydro_description.py. Here: the reference (flow frame, reference/forces.py) against
mujoco/wrench.py (body-axis polynomial form) in every zone; the smoothness the blend promises;
the V^2 limit; and the failure that motivated it, a buoyant hull pushed backwards, in MuJoCo
against the reference.
"""

from __future__ import annotations

import numpy as np
import pytest

from movingmass.analysis import validation as V
from movingmass.mujoco import plugin
from movingmass.mujoco.hydro import HydroDescription
from movingmass.mujoco import wrench
from movingmass.params import VehicleParams
from movingmass.reference.forces import flow_angles, lift_drag_wrench as reference
from movingmass.scenario import default_scenario

NAMES = ("K_D0", "K_D", "K_beta", "K_L0", "K_L", "K_MR", "K_p", "K_M0", "K_M", "K_q", "K_MY", "K_r")
RANGES = {"alpha_range": [0.3, 0.6], "beta_range": [0.2, 0.5]}


def readable(omega, v, h: HydroDescription):
    """mujoco/wrench.py's lift/drag, in the reference's argument order."""
    return wrench.lift_drag_wrench(h, omega, v)


def _vehicle(rng, **ranges):
    f = rng.normal(size=3)
    f /= np.linalg.norm(f)
    n = rng.normal(size=3)
    n -= (n @ f) * f
    n /= np.linalg.norm(n)
    lift = {"forward_axis": f.tolist(), "down_axis": n.tolist(), **{k: 10 * rng.normal() for k in NAMES},
            **ranges}
    return VehicleParams(lift_drag=lift)


def _velocity(p, alpha, beta, speed):
    ld = p.lift_drag
    return speed * (np.cos(alpha) * np.cos(beta) * ld.forward_axis + np.sin(beta) * ld.starboard_axis
                    + np.sin(alpha) * np.cos(beta) * ld.down_axis)


# (alpha, beta) ranges to draw from: Leonard & Graver's, the blend in alpha, in beta, the full
# envelope, flow from behind either side of the cut at pi, sideways (beta = +-pi/2).
ZONES = {"leonard_graver": ((0, 0.3), (0, 0.2)), "alpha_blend": ((0.3, 0.6), (0, 0.2)),
         "beta_blend": ((0, 0.3), (0.2, 0.5)), "both_blends": ((0.3, 0.6), (0.2, 0.5)),
         "envelope": ((0.6, np.pi), (0, np.pi / 2)), "from_behind": ((np.pi - 1e-6, np.pi), (0, 0.1)),
         "sideways": ((0, np.pi), (np.pi / 2, np.pi / 2))}


@pytest.mark.parametrize("zone", sorted(ZONES))
def test_reference_equals_the_readable_wrench_in_every_zone(zone):
    """Two independent writings (flow-frame trigonometry; body-axis polynomials of v / V) agree to
    round-off: 1e-13 of the largest term (the wrench is ~10 V^2 |K| with |K| ~ 10 here)."""
    rng = np.random.default_rng(sorted(ZONES).index(zone))
    (a0, a1), (b0, b1) = ZONES[zone]
    for _ in range(25):
        p = _vehicle(rng, **RANGES)
        a, b = rng.uniform(a0, a1) * rng.choice([-1, 1]), rng.uniform(b0, b1) * rng.choice([-1, 1])
        v, om = _velocity(p, a, b, rng.uniform(0.05, 3.0)), rng.normal(size=3)
        t_ref, f_ref = reference(om, v, p.arrays())
        t_py, f_py = readable(om, v, HydroDescription.from_params(p))
        scale = max(np.abs(t_ref).max(), np.abs(f_ref).max())
        np.testing.assert_allclose(t_py, t_ref, rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(f_py, f_ref, rtol=0, atol=1e-13 * scale)


def test_inside_the_ranges_it_is_leonard_and_gravers_form_bit_for_bit():
    """|alpha| <= alpha_s and |beta| <= beta_s: the default ranges and the widest (pi, pi/2, no
    full envelope left but at the ends) give the same bits, so published tables stay exact."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        p = _vehicle(rng)
        wide = p.with_(lift_drag={**p.lift_drag.to_dict(), "alpha_range": [np.pi - 1e-3, np.pi],
                                  "beta_range": [np.pi / 2 - 1e-3, np.pi / 2]})
        v = _velocity(p, rng.uniform(-0.34, 0.34), rng.uniform(-0.34, 0.34), 0.8)
        om = rng.normal(size=3)
        for fn, make in ((reference, lambda q: q.arrays()), (readable, HydroDescription.from_params)):
            for x, y in zip(fn(om, v, make(p)), fn(om, v, make(wide))):
                assert np.array_equal(x, y)


def _second_differences(p, path, h):
    """max |W(x + h) - 2 W(x) + W(x - h)| over the wrench W (both halves) along a path x -> v."""
    arrays = p.arrays()
    w = [np.concatenate(reference(np.array([0.1, -0.2, 0.3]), path(x), arrays)) for x in (-h, 0.0, h)]
    return np.abs(w[2] - 2 * w[1] + w[0]).max()


@pytest.mark.parametrize("where", ["alpha = pi", "alpha = alpha_s", "alpha = alpha_e", "beta = beta_e",
                                   "beta = pi/2"])
def test_the_wrench_is_smooth_where_the_forms_meet(where):
    """The second difference of a C2 function falls 4x when h halves; across a jump it stays (as
    Leonard & Graver's form across alpha = pi did), across a kink it halves. Measured on paths
    through each seam at V = 0.7 m/s: ratios within [3.5, 4.5] (the O(h^4) term at h = 1e-3 moves
    the ratio by < 1 %; the round-off of 1e-16 |W| / h^2 = 1e-10 |W| is far below the differences)."""
    rng = np.random.default_rng(5)
    p = _vehicle(rng, **RANGES)
    s0 = {"alpha = pi": (np.pi, 0.1), "alpha = alpha_s": (0.3, 0.1), "alpha = alpha_e": (0.6, 0.1),
          "beta = beta_e": (0.2, 0.5), "beta = pi/2": (1.0, np.pi / 2)}[where]
    if where.startswith("alpha"):
        path = lambda x: _velocity(p, s0[0] + x, s0[1], 0.7)  # noqa: E731
    elif where == "beta = beta_e":
        path = lambda x: _velocity(p, s0[0], s0[1] + x, 0.7)  # noqa: E731
    else:   # straight through the pole v = V s: alpha is undefined on the way
        ld = p.lift_drag
        path = lambda x: 0.7 * (ld.starboard_axis + x * ld.forward_axis + 0.3 * x * ld.down_axis)  # noqa: E731
    for h in (1e-3, 5e-4):
        ratio = _second_differences(p, path, h) / _second_differences(p, path, h / 2)
        assert 3.5 <= ratio <= 4.5, (where, h, ratio)


def test_every_force_vanishes_as_v_squared():
    """W(lambda v) = lambda^2 W(v) with Omega = 0, at every angle, exactly up to round-off: the
    wrench is V^2 times a function of the direction; so it is 0 at V = 0 (no NaN)."""
    rng = np.random.default_rng(9)
    p = _vehicle(rng, **RANGES)
    arrays, h = p.arrays(), HydroDescription.from_params(p)
    for _ in range(30):
        v = rng.normal(size=3)
        for lam in (1e-3, 1e-8):
            for fn, q in ((reference, arrays), (readable, h)):
                for small, big in zip(fn(np.zeros(3), lam * v, q), fn(np.zeros(3), v, q)):
                    np.testing.assert_allclose(small, lam ** 2 * big, rtol=1e-12, atol=1e-300)
    for fn, q in ((reference, arrays), (readable, h)):
        for part in fn(rng.normal(size=3), np.zeros(3), q):
            assert np.array_equal(part, np.zeros(3))


def _buoyant_case(t_final):
    """A 6:1 spheroid with every fluid term on (damping, lift/drag along its long axis e3, a
    pumping engine), 0.4 kg light, released nose-down at 0.5 m/s: buoyancy stops it and pushes it
    backwards (v_f < 0 from t = 5.9 s), and its small lateral rocking flips v_n's sign, so the flow
    angle crosses alpha = +-pi every ~0.25 s from t = 6.05 s."""
    sc = default_scenario()
    p6 = sc.vehicle.with_(semi_axes=(0.125, 0.125, 0.75))
    params = p6.with_(damping=V.DAMPING, lift_drag=V.LIFT_DRAG, buoyancy_engine=V.ENGINE,
                      hull_mass=p6.hull_mass - 0.4)
    return V.Case("buoyant_backwards", "pushed backwards", params, sc.initial, sc.controller.build(),
                  t_final=t_final, pump=V._pump)


@pytest.mark.slow   # ~6 s: a 6.6 s reference at 1e-12 and three MuJoCo runs
@pytest.mark.skipif(not plugin.load(), reason="needs the native plugin")
def test_a_hull_pushed_backwards_agrees_with_the_reference_and_converges():
    """Before the full envelope, this run parted from the reference by 2.7e-5 m at dt = 2 ms
    (1.6e-5 m at 1 ms, 2.7e-6 m at 0.5 ms: the step barely mattered; the differences of successive
    steps fell only 2x, first order, from the lift's jump at alpha = pi). Now: within the
    validation's bound 1e-8 (measured 4.7e-10 m at 2 ms; 1.1e-10 m at 1 ms is the reference's own
    error, 1.1e-10 m against a 1e-13 run), and the differences of successive steps (4, 2, 1 ms)
    fall 16x, RK4's order: ratios in V.RATIO_BOUNDS = (12, 20), measured 16.0-16.5."""
    case = _buoyant_case(6.6)
    t = np.arange(0.0, 6.6 + 1e-9, 0.02)
    ref = V.run_reference(case)
    a, _, _ = flow_angles(ref.velocity[:, 2], ref.velocity[:, 1], ref.velocity[:, 0])
    assert np.sum(np.abs(np.diff(a)) > 3.0) >= 2     # the flow really crossed alpha = pi
    from movingmass.mujoco.simulate import simulate_mujoco
    runs = {dt: simulate_mujoco(case.params, case.initial, t, case.control, pump=case.pump, dt=dt,
                                integrator="RK4", hydro="plugin") for dt in (4e-3, 2e-3, 1e-3)}
    err = V.max_errors(_every_other(ref), runs[1e-3])
    for key, bound in V.BOUNDS.items():
        assert err[key] <= bound, err
    coarse, mid = V.max_errors(runs[4e-3], runs[2e-3]), V.max_errors(runs[2e-3], runs[1e-3])
    lo, hi = V.RATIO_BOUNDS
    for key in V.BOUNDS:
        assert lo < coarse[key] / mid[key] < hi, (key, coarse[key], mid[key])


def _every_other(state):
    """The reference sampled every 0.01 s, at the 0.02 s samples of the MuJoCo runs."""
    return type(state)(*(np.asarray(x)[::2] for x in state))
