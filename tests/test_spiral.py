"""Steady spirals (movingmass.analysis.glide.steady_spiral; Zhang et al. 2013, Ocean Eng. 60; docs/glider.md, "Steady spirals").

Without a lateral offset the spiral is the planar glide of steady_glide/glide_from_pitch; it is a
root of the other (Case 1) formulation too; a simulation started near it under a stiff servo on
the mass settles into it, in the reference and in MuJoCo, at the rate of its slowest mode; bad
input is refused, and the glide command's third direction prints it.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from movingmass._linalg import quat_to_mat
from movingmass._paths import data_dir
from movingmass.analysis.glide import (
    NoSteadyGlide,
    glide_eigenvalues,
    glide_from_pitch,
    spiral_eigenvalues,
    spiral_quaternion,
    steady_glide,
    steady_spiral,
)
from movingmass.cli import main
from movingmass.control.laws import hold_mass
from movingmass.driver import simulate
from movingmass.reference.equations import case1_rhs, state_to_case1
from movingmass.scenario import load_scenario
from movingmass.state import State, gravity_direction

SCENARIO = data_dir("scenarios") / "rogue_glide.json"
ROGUE_SCENARIO = load_scenario(SCENARIO)
ROGUE = ROGUE_SCENARIO.vehicle
GLIDE = steady_glide(ROGUE, np.radians(-30.0), 0.30, 0.04)   # the table's glide: r_p1, dV of the trims


def _trim(r2: float) -> np.ndarray:
    return np.array([GLIDE.mass_position[0], r2, 0.04])


@pytest.mark.parametrize("xi, speed, r3", [(-30.0, 0.30, 0.04), (-45.0, 0.37, 0.04), (35.0, 0.3, 0.05)])
def test_without_lateral_offset_it_is_the_planar_glide(xi, speed, r3):
    g = steady_glide(ROGUE, np.radians(xi), speed, r3)
    s = steady_spiral(ROGUE, g.mass_position, g.engine_volume)
    back = glide_from_pitch(ROGUE, s.pitch, s.net_buoyancy, r3)
    # Separate root solves of the same equations, each to ~1e-15 of rho V g: measured differences
    # <= 2.3e-16 in speed and angles, 3.6e-15 N in u_int (~20 N); 1e-12 leaves room for the
    # Jacobian's conditioning (~1e2) and other platforms' round-off.
    for other in (g, back):
        for name in ("speed", "alpha", "pitch", "glide_angle", "net_buoyancy", "engine_volume"):
            assert abs(getattr(s, name) - getattr(other, name)) < 1e-12, name
        np.testing.assert_allclose(s.velocity, other.velocity, rtol=0, atol=1e-12)
        np.testing.assert_allclose(s.control, other.control, rtol=0, atol=1e-12)
        np.testing.assert_allclose(s.quaternion, other.quaternion, rtol=0, atol=1e-12)
    assert abs(back.mass_position[0] - g.mass_position[0]) < 1e-12
    # The lateral unknowns are exactly zero (solved in the plane), so it does not turn.
    assert s.turn_rate == 0.0 and s.roll == 0.0 and s.beta == 0.0 and s.turn_radius == np.inf
    assert not np.any(s.angular_velocity) and s.to_dict()["turn_radius"] is None


def test_the_spiral_is_a_root_of_the_case1_field_and_turns_about_the_vertical():
    """Solved with Case 2's equations; Case 1's (momenta split differently) must vanish there
    too, and the attitude must turn about the world's vertical at turn_rate."""
    p = ROGUE.with_(hull_cg=(0.002, 0.0, 0.005),
                    damping={"linear": [0.1, 0.2, 0.3, 1.0, 2.0, 3.0], "quadratic": [0.0] * 3 + [4.0] * 3})
    s = steady_spiral(p, _trim(0.015), GLIDE.engine_volume)
    a = p.arrays()
    dy = case1_rhs(0.0, state_to_case1(s.state(), a), a, lambda t, st: s.control)
    # Round-off of the rates ~1e-16 of the forces (~100 N): measured 8e-15; 1e-12 as in
    # tests/test_glide.py.
    assert np.abs(dy[7:19]).max() < 1e-12   # Pi~, P~, r-dot, P~_mbar
    R = quat_to_mat(s.quaternion)
    np.testing.assert_allclose(R @ s.angular_velocity, [0.0, 0.0, -s.turn_rate], rtol=0, atol=1e-15)
    world_v = R @ s.velocity
    assert abs(np.hypot(world_v[0], world_v[1]) / abs(s.turn_rate) - s.turn_radius) < 1e-12
    assert abs(np.arctan2(world_v[2], np.hypot(world_v[0], world_v[1])) - s.glide_angle) < 1e-14
    # A starboard offset rolls it to starboard and turns it to starboard (clockwise from above:
    # the world angular velocity points down, -z); mirrored offsets mirror the spiral.
    assert s.roll > 0 and s.turn_rate > 0
    m = steady_spiral(p, _trim(-0.015), GLIDE.engine_volume)
    for name in ("roll", "beta", "turn_rate"):
        assert abs(getattr(m, name) + getattr(s, name)) < 1e-12, name
    assert abs(m.speed - s.speed) < 1e-12 and abs(m.pitch - s.pitch) < 1e-12


def test_spiral_linearization_at_zero_offset_is_the_glides():
    """Two linearizations (the reduced field at the spiral; the full field in q at the glide)."""
    c = ROGUE_SCENARIO.controller
    s = steady_spiral(ROGUE, GLIDE.mass_position, GLIDE.engine_volume)
    a, b = spiral_eigenvalues(ROGUE, s, c.K, c.D), glide_eigenvalues(ROGUE, GLIDE, c.K, c.D)
    # Central differences of step 1e-7: truncation ~1e-14 x third derivatives, round-off
    # ~eps / step ~1e-9 relative; measured agreement 1.2e-8 on modes of size <= 50 1/s.
    np.testing.assert_allclose(np.sort_complex(a), np.sort_complex(b), rtol=0, atol=1e-6)


# ----- the simulations settle into it ------------------------------------------------------------
# A stiff, critically-damped-ish servo on the mass (mbar = 2 kg: 32 rad/s); its modes (-51 1/s,
# -18.6 +- 29.5j 1/s) are well inside RK4's stability region at dt = 0.01 s (|lambda dt| <= 0.6).
HOLD_K, HOLD_D = (2000.0,) * 3, (60.0,) * 3
T_FINAL = 20.0


def _settle(model: str, s, t_final: float = T_FINAL, offset: bool = True):
    """Run ``model`` from near the spiral s (2 deg more pitch, 3 deg less roll, 5 % slower, not
    turning; offset False: on it) with the mass servoed at r_p, dt 0.01 s, samples every 0.1 s."""
    tilt = np.radians([2.0, -3.0]) if offset else np.zeros(2)
    init = {"position": [0.0, 0.0, 0.0], "quaternion": spiral_quaternion(s.pitch + tilt[0], s.roll + tilt[1]).tolist(),
            "velocity": ((0.95 if offset else 1.0) * s.velocity).tolist(),
            "angular_velocity": (np.zeros(3) if offset else s.angular_velocity).tolist(),
            "mass_position": s.mass_position.tolist(), "mass_velocity": [0.0, 0.0, 0.0],
            "engine_volume": s.engine_volume}
    controller = {"type": "hold", "K": list(HOLD_K), "D": list(HOLD_D), "setpoint": s.mass_position.tolist(),
                  "feedforward": s.control.tolist(), "pump_rate": []}
    scen = ROGUE_SCENARIO.with_(controller=controller, initial=init, t_final=t_final, dt=0.01, output_interval=0.1)
    return simulate(scen, model=model)


def _measured(run) -> dict:
    """speed [m/s], turn_rate (Omega along the vertical) [rad/s], pitch, roll [rad], (T,) each."""
    st = run.states
    gam = gravity_direction(st.quaternion)
    return {"speed": np.linalg.norm(st.velocity, axis=-1), "turn_rate": np.sum(gam * st.angular_velocity, -1),
            "pitch": -np.arcsin(gam[:, 0]), "roll": np.arctan2(gam[:, 1], gam[:, 2]),
            "down": np.sum(gam * st.velocity, -1)}


def _fitted_radius(run, since: float) -> float:
    """Radius [m] of the circle fitted (least squares, algebraic) to the horizontal track after ``since``."""
    win = run.t >= since
    x, y = run.states.position[win, 0], run.states.position[win, 1]
    c = np.linalg.lstsq(np.c_[2 * x, 2 * y, np.ones_like(x)], x * x + y * y, rcond=None)[0]
    return float(np.sqrt(c[2] + c[0] ** 2 + c[1] ** 2))


def deviations(model: str, r2: float, t_final: float = T_FINAL, offset: bool = True) -> dict:
    """|simulated - predicted| at t_final of speed, turn_rate, pitch, roll and the radius fitted
    over the last 5 s (docs/glider.md prints these)."""
    s = steady_spiral(ROGUE, _trim(r2), GLIDE.engine_volume)
    run = _settle(model, s, t_final, offset)
    out = {k: float(abs(v[-1] - getattr(s, k))) for k, v in _measured(run).items() if k != "down"}
    out["turn_radius"] = abs(_fitted_radius(run, t_final - 5.0) - s.turn_radius)
    return out


# The reference's 20 s DOP853 run is the slow tier's (~5 s of CPU); MuJoCo's stays fast.
@pytest.mark.parametrize("model", [pytest.param("reference", marks=pytest.mark.slow), "mujoco"])
def test_simulation_settles_into_the_predicted_spiral(model):
    s = steady_spiral(ROGUE, _trim(0.02), GLIDE.engine_volume)
    lam = spiral_eigenvalues(ROGUE, s, HOLD_K, HOLD_D)
    slowest, next_ = lam[0], lam[1]
    assert slowest.imag == 0 and slowest.real < 0 and next_.real < slowest.real   # -0.488, -1.12 1/s
    run = _settle(model, s)
    measured = _measured(run)
    down = measured.pop("down")
    half, end = np.searchsorted(run.t, T_FINAL / 2), len(run.t) - 1
    # Every deviation from the prediction must decay like the slowest mode, exp(lambda_1 t): by
    # T/2 = 10 s the next mode has fallen exp((lambda_2 - lambda_1) 10) ~ 2e-3 below it, so
    # e(T) = e(T/2) exp(lambda_1 T/2) (1 +- ~1e-2) (measured: within 0.5 %, both models). The
    # integrators add far less: DOP853 at rtol 1e-12; MuJoCo's RK4 at 0.01 s shifts the spiral
    # by O(dt^4) (measured from on it: 2e-10 rad/s in turn rate, 8e-12 rad in roll; docs/glider.md)
    # and errs by (lambda dt)^5 ~ 1e-10 of the transient. A prediction off by delta would make e
    # plateau at delta (ratio >> 1), a wrong linearization decay at another rate: 5 % resolves
    # both, delta down to ~5e-9 (e(T) ~ 1e-7 .. 3e-6).
    decay = np.exp(slowest.real * (run.t[end] - run.t[half]))
    for name, x in measured.items():
        e = np.abs(x - getattr(s, name))
        assert e[0] > 1e-3, name                      # it started off the spiral
        assert abs(e[end] / (e[half] * decay) - 1.0) < 0.05, (name, e[half], e[end], decay)
    # The turn radius, independently: a circle fitted to the last 5 s of the horizontal track. Its
    # radius averages the local V_h / omega3 over the window, so it errs by at most
    # R (|dV_h|/V_h + |d omega3|/omega3) at the window's start (the deviations decay); 2x that
    # (first order). Measured: 9.0e-5 m off, bound 4.2e-4 m (R = 2.42 m).
    radius = _fitted_radius(run, T_FINAL - 5.0)
    i = np.searchsorted(run.t, T_FINAL - 5.0)
    v_h = np.sqrt(measured["speed"] ** 2 - down ** 2)
    s_vh = s.speed * np.cos(s.glide_angle)
    bound = 2.0 * s.turn_radius * (abs(v_h[i] - s_vh) / s_vh + abs(measured["turn_rate"][i] - s.turn_rate)
                                   / s.turn_rate)
    assert abs(radius - s.turn_radius) <= bound, (radius, s.turn_radius, bound)


# ----- refusals, the hold controller, the command ------------------------------------------------
@pytest.mark.parametrize("r, dv, error, message", [
    ([0.0, np.nan, 0.04], -1.35e-3, ValueError, "mass_position must be three finite numbers"),
    ([0.0, 0.04], -1.35e-3, ValueError, "mass_position must be three finite numbers"),
    (["a", 0.0, 0.04], -1.35e-3, ValueError, "mass_position must be three finite numbers"),
    ([0.004, 0.01, 0.04], None, ValueError, "engine_volume must be a finite number"),
    ([0.0, 0.11, 0.0], -1.35e-3, ValueError, "not inside the hull ellipsoid"),
    ([0.004, 0.01, 0.04], np.inf, ValueError, "engine_volume must be a finite number"),
    ([0.004, 0.01, 0.04], -2e-3, ValueError, "outside the engine's stroke"),
    ([0.004, 0.01, 0.04], -1e-3, NoSteadyGlide, "neutral glider does not glide"),
    ([-0.05, 0.01, 0.04], -1.35e-3, NoSteadyGlide, r"hold the mass at r_p1 in \[-0\.0"),
])
def test_refusals(r, dv, error, message):
    with pytest.raises(error, match=message):
        steady_spiral(ROGUE, r, dv)


def test_refuses_a_vehicle_without_lift():
    with pytest.raises(ValueError, match="lift_drag is required"):
        steady_spiral(ROGUE.with_(lift_drag=None), _trim(0.01), GLIDE.engine_volume)


def test_hold_controller_and_its_scenario_fields():
    u = hold_mass([0.01, 0.02, 0.03], [1.0, 2.0, 3.0], [10.0, 20.0, 30.0], [1.0, 1.0, 1.0])
    s = State(np.zeros(3), np.array([1.0, 0, 0, 0]), np.zeros(3), np.zeros(3), np.array([0.02, 0.02, 0.03]),
              np.array([0.0, 0.5, 0.0]), 0.0)
    np.testing.assert_allclose(u(0.0, s), [1.0 - 0.1, 2.0 - 0.5, 3.0], rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="controller.setpoint .* is not inside the hull"):
        ROGUE_SCENARIO.with_(controller={"type": "hold", "setpoint": [0.3, 0.0, 0.0]})
    with pytest.raises(ValueError, match="used by type 'hold' only"):
        ROGUE_SCENARIO.with_(controller={"type": "damped_potential_shaping", "feedforward": [0.0, 1.0, 0.0]})


def _glide(capsys, *args):
    rc = main(["glide", "--scenario", str(SCENARIO), *args])
    out, err = capsys.readouterr()
    return rc, out, err


def test_command_spiral_direction(capsys):
    r = _trim(0.01)
    rc, out, _ = _glide(capsys, "--mass-position", *map(repr, r.tolist()), "--engine-volume",
                        repr(GLIDE.engine_volume), "--json")
    assert rc == 0
    d = json.loads(out)
    want = steady_spiral(ROGUE, r, GLIDE.engine_volume).to_dict()
    assert d.pop("scenario") == str(SCENARIO) and d == want
    assert set(want) >= {"alpha_deg", "beta_deg", "pitch_deg", "roll_deg", "speed", "turn_rate", "turn_radius",
                         "velocity", "angular_velocity", "mass_position", "engine_volume", "net_buoyancy_kg"}
    rc, out, _ = _glide(capsys, "--mass-position", "0.004", "0", "0.04", "--engine-volume", "-1.35e-3")
    assert rc == 0 and "roll_deg: 0.0" in out and "turn_radius: None" in out


@pytest.mark.parametrize("args, message", [
    (("--mass-position", "0.004", "0.01", "--engine-volume", "-1.35e-3"), "takes three numbers X Y Z"),
    (("--mass-position", "0.004", "x", "0.04", "--engine-volume", "-1.35e-3"), "--mass-position must be a number"),
    (("--mass-position", "0.004", "0.01", "0.04"), "--mass-position and --engine-volume go together"),
    (("--engine-volume", "-1.35e-3", "--pitch", "-20", "--net-buoyancy", "0.3"), "give either"),
    (("--mass-position", "0.004", "0.01", "0.04", "--engine-volume", "-1.35e-3", "--mass-z", "0.04"),
     "--mass-z goes with"),
    (("--mass-position", "0.004", "0.01", "0.04", "--engine-volume", "-3e-3"), "outside the engine's stroke"),
])
def test_command_spiral_bad_input_is_one_line_and_exit_2(capsys, args, message):
    rc, out, err = _glide(capsys, *args)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("movingmass glide: error: ") and message in err
