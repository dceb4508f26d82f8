"""Steady glides (movingmass.analysis.glide) and the ``movingmass glide`` command.

The ROGUE table of Leonard & Graver 2001 (docs/glider.md, "Steady glides") to the digits printed, the closed
forms of section 4 against the root solve of the full vector field, the inverse direction, the
refusals, and the command's contract.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from movingmass._paths import data_dir
from movingmass.analysis.glide import (
    NoSteadyGlide,
    closed_form_glide,
    glide_from_pitch,
    shallowest_glide_angles,
    steady_glide,
)
from movingmass.cli import main
from movingmass.reference.equations import case1_rhs, state_to_case1
from movingmass.scenario import load_scenario

SCENARIO = data_dir("scenarios") / "rogue_glide.json"
ROGUE = load_scenario(SCENARIO).vehicle

# Leonard & Graver 2001: xi [deg], V [m/s] -> alpha [deg], theta [deg], m0 [kg], r_p1 [cm] (r_p3 = 4 cm).
TABLE = [(-30.0, 0.30, 6.26, -23.74, 0.354, 0.41), (-45.0, 0.37, 3.44, -41.56, 0.363, 2.17)]


@pytest.mark.parametrize("solver", [closed_form_glide, steady_glide])
@pytest.mark.parametrize("xi, speed, alpha, theta, m0, rp1", TABLE)
def test_rogue_table_to_the_digits_printed(solver, xi, speed, alpha, theta, m0, rp1):
    g = solver(ROGUE, np.radians(xi), speed, 0.04)
    assert round(np.degrees(g.alpha), 2) == alpha
    assert round(np.degrees(g.pitch), 2) == theta
    assert round(g.net_buoyancy, 3) == m0
    assert round(100 * g.mass_position[0], 2) == rp1
    assert g.mass_position[2] == 0.04 and g.mass_position[1] == 0.0
    # The engine gives m0: m0(dV = 0) = 8.22 + 2 - 11.22 = -1 kg, so dV = -(m0 + 1) / rho.
    assert abs(g.engine_volume + (g.net_buoyancy + 1.0) / 1000.0) < 1e-17


def test_shallowest_glide_is_16_15_deg():
    dive, climb = shallowest_glide_angles(ROGUE)
    assert round(np.degrees(climb), 2) == 16.15 and dive == -climb
    # Just steeper than the bound there is a glide; just shallower there is none.
    steady_glide(ROGUE, dive - 1e-6, 0.3, 0.04, check_engine=False)
    with pytest.raises(NoSteadyGlide, match=r"too shallow; the shallowest possible dive is -16\.1461 deg"):
        steady_glide(ROGUE, dive + 1e-6, 0.3, 0.04)
    with pytest.raises(ValueError, match=r"shallowest possible climb is 16\.1461 deg"):
        closed_form_glide(ROGUE, np.radians(10.0), 0.3, 0.04)


@pytest.mark.parametrize("xi", [-80.0, -60.0, -45.0, -30.0, -20.0, -16.2, 16.2, 25.0, 45.0, 70.0])
@pytest.mark.parametrize("r3", [0.0, 0.04, -0.02])
def test_closed_forms_equal_the_root_solve(xi, r3):
    a = closed_form_glide(ROGUE, np.radians(xi), 0.3, r3, check_engine=False)
    b = steady_glide(ROGUE, np.radians(xi), 0.3, r3, check_engine=False)
    for name in ("alpha", "pitch", "glide_angle", "speed", "net_buoyancy"):
        assert abs(getattr(a, name) - getattr(b, name)) < 1e-10, name
    np.testing.assert_allclose(b.mass_position, a.mass_position, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.velocity, a.velocity, rtol=0, atol=1e-10)
    assert abs(b.engine_volume - a.engine_volume) < 1e-13
    # Climbs mirror dives.
    m = closed_form_glide(ROGUE, np.radians(-xi), 0.3, r3, check_engine=False)
    assert abs(m.alpha + a.alpha) < 1e-15 and abs(m.net_buoyancy + a.net_buoyancy) < 1e-15


def test_the_root_solve_is_an_equilibrium_of_the_other_formulation_too():
    """Solved with Case 2's equations; Case 1's (momenta split differently) must be zero there."""
    p = ROGUE.with_(damping={"linear": [0.1, 0.2, 0.3, 1.0, 2.0, 3.0], "quadratic": [0.0] * 3 + [4.0] * 3},
                    hull_cg=(0.003, 0.0, 0.01))
    g = steady_glide(p, np.radians(-35.0), 0.33, 0.03, check_engine=False)
    a = p.arrays()
    dy = case1_rhs(0.0, state_to_case1(g.state(), a), a, lambda t, s: g.control)
    assert np.abs(dy[3:]).max() < 1e-12
    # ... and it differs from the closed forms, which know neither damping nor r_g.
    c = closed_form_glide(p, np.radians(-35.0), 0.33, 0.03, check_engine=False)
    assert abs(c.net_buoyancy - g.net_buoyancy) > 1e-3 and abs(c.mass_position[0] - g.mass_position[0]) > 1e-3


@pytest.mark.parametrize("xi, speed, r3", [(-30.0, 0.30, 0.04), (-45.0, 0.37, 0.04), (-60.0, 0.25, 0.02),
                                           (30.0, 0.30, 0.04), (50.0, 0.2, 0.05)])
def test_the_inverse_direction_round_trips(xi, speed, r3):
    g = steady_glide(ROGUE, np.radians(xi), speed, r3)
    back = glide_from_pitch(ROGUE, g.pitch, g.net_buoyancy, r3)
    assert abs(back.speed - speed) < 1e-12 and abs(np.degrees(back.glide_angle) - xi) < 1e-10
    assert abs(back.alpha - g.alpha) < 1e-12
    np.testing.assert_allclose(back.mass_position, g.mass_position, rtol=0, atol=1e-12)
    assert back.engine_volume == g.engine_volume


def test_refusals():
    with pytest.raises(ValueError, match="outside the engine's stroke"):
        steady_glide(ROGUE, np.radians(-30.0), 1.0, 0.04)     # m0 = 3.9 kg: the engine gives at most 0.5
    with pytest.raises(ValueError, match="lift_drag is required"):
        steady_glide(ROGUE.with_(lift_drag=None), np.radians(-30.0), 0.3)
    with pytest.raises(ValueError, match=r"speed must be in \(0, 1000\] m/s"):
        steady_glide(ROGUE, np.radians(-30.0), 0.0)
    with pytest.raises(ValueError, match=r"glide angle must be in"):
        steady_glide(ROGUE, np.radians(-90.0), 0.3)
    with pytest.raises(NoSteadyGlide, match=r"heavy glider \(m0 > 0\) dives, at pitches below \+7\.1373 deg"):
        glide_from_pitch(ROGUE, np.radians(8.0), 0.3, 0.04)
    with pytest.raises(NoSteadyGlide, match=r"light glider"):
        glide_from_pitch(ROGUE, np.radians(-30.0), -0.3, 0.04)
    with pytest.raises(NoSteadyGlide, match="nonzero"):
        glide_from_pitch(ROGUE, np.radians(-30.0), 0.0, 0.04)


# ----- the command ---------------------------------------------------------------------------------
def _glide(capsys, *args):
    rc = main(["glide", "--scenario", str(SCENARIO), *args])
    out, err = capsys.readouterr()
    return rc, out, err


def test_command_from_glide_angle_and_speed(capsys):
    rc, out, _ = _glide(capsys, "--glide-angle", "-30", "--speed", "0.30", "--json")
    d = json.loads(out)
    assert rc == 0
    assert round(d["alpha_deg"], 2) == 6.26 and round(d["pitch_deg"], 2) == -23.74
    assert round(d["net_buoyancy_kg"], 3) == 0.354 and round(100 * d["mass_position"][0], 2) == 0.41
    assert len(d["mass_position"]) == 3 and len(d["velocity"]) == 3 and d["mass_position"][2] == 0.04
    g = steady_glide(ROGUE, np.radians(-30.0), 0.30, 0.04)
    assert d["engine_volume"] == g.engine_volume and d["velocity"] == g.velocity.tolist()
    rc, out, _ = _glide(capsys, "--glide-angle", "-45", "--speed", "0.37", "--mass-z", "0.05", "--json")
    d = json.loads(out)
    assert rc == 0 and d["mass_position"][2] == 0.05
    assert d["mass_position"][0] == steady_glide(ROGUE, np.radians(-45.0), 0.37, 0.05).mass_position[0]


def test_command_from_pitch_and_net_buoyancy(capsys):
    g = steady_glide(ROGUE, np.radians(-45.0), 0.37, 0.04)
    rc, out, _ = _glide(capsys, "--pitch", repr(float(np.degrees(g.pitch))), "--net-buoyancy", repr(float(g.net_buoyancy)),
                        "--json")
    d = json.loads(out)
    assert rc == 0
    assert abs(d["speed"] - 0.37) < 1e-12 and abs(d["glide_angle_deg"] + 45.0) < 1e-10
    assert abs(d["alpha_deg"] - np.degrees(g.alpha)) < 1e-10 and len(d["velocity"]) == 3
    rc, out, _ = _glide(capsys, "--pitch", "-23.74", "--net-buoyancy", "0.354")   # text output
    assert rc == 0 and "glide_angle_deg:" in out and "speed:" in out


@pytest.mark.parametrize("args, message", [
    (("--glide-angle", "-10", "--speed", "0.3"), "shallowest possible dive is -16.1461 deg"),
    (("--glide-angle", "abc", "--speed", "0.3"), "--glide-angle must be a number"),
    (("--glide-angle", "-30", "--speed", "nan"), "--speed must be finite"),
    (("--glide-angle", "-30",), "--glide-angle and --speed go together"),
    (("--pitch", "-20",), "--pitch and --net-buoyancy go together"),
    ((), "give either"),
    (("--glide-angle", "-30", "--speed", "0.3", "--pitch", "-20", "--net-buoyancy", "0.3"), "give either"),
    (("--glide-angle", "-30", "--speed", "2"), "outside the engine's stroke"),
    (("--pitch", "10", "--net-buoyancy", "0.3"), "dives, at pitches below"),
])
def test_command_bad_input_is_one_line_and_exit_2(capsys, args, message):
    rc, out, err = _glide(capsys, *args)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("movingmass glide: error: ") and message in err


def test_command_needs_a_scenario_with_lift_drag(capsys, tmp_path):
    rc = main(["glide", "--glide-angle", "-30", "--speed", "0.3"])
    assert rc == 2 and "--scenario is required" in capsys.readouterr().err
    plain = tmp_path / "s.json"
    plain.write_text("{}")
    rc = main(["glide", "--scenario", str(plain), "--glide-angle", "-30", "--speed", "0.3"])
    assert rc == 2 and "lift_drag is required" in capsys.readouterr().err


def test_linearized_glide_backs_the_model_readme():
    """models/glider/README.md: under a constant force the -30 deg glide is unstable (+6.99 1/s in
    the vertical plane, +4.87 1/s laterally); under the scenario's controller every mode decays
    (slowest -0.098 1/s); without the lateral coefficients it is directionally unstable (+2.65 1/s)."""
    from movingmass.analysis.glide import glide_eigenvalues

    c = load_scenario(SCENARIO).controller
    g = steady_glide(ROGUE, np.radians(-30.0), 0.30, 0.04)
    ev = glide_eigenvalues(ROGUE, g)
    assert round(ev[0].real, 2) == 6.99 and round(ev[1].real, 2) == 4.87 and ev[0].imag == 0
    ev = glide_eigenvalues(ROGUE, g, c.K, c.D)
    assert round(ev[0].real, 3) == -0.098 and np.all(ev.real < 0)
    np.testing.assert_allclose(glide_eigenvalues(ROGUE, g, c.K, c.D, step=1e-6)[:4], ev[:4], atol=1e-6)
    lateral = ("K_beta", "K_MY", "K_p", "K_r")
    bare = ROGUE.with_(lift_drag={k: v for k, v in ROGUE.lift_drag.to_dict().items() if k not in lateral})
    ev = glide_eigenvalues(bare, steady_glide(bare, np.radians(-30.0), 0.30, 0.04), c.K, c.D)
    assert round(ev[0].real, 2) == 2.65 and ev[0].imag == 0


# ----- a negative zero-angle lift (K_L0 < 0) ---------------------------------------------------------
# ROGUE with K_L0 = -4 kg/m: the wing lifts nothing at alpha = -K_L0/K_L = 0.75 deg (a wing set at a
# negative incidence, or cambered the other way, as the Seawing's K_L0 < 0). The closed forms hold
# for either sign; the root solves must not refuse it.
NEGATIVE = ROGUE.with_(lift_drag={**ROGUE.lift_drag.to_dict(), "K_L0": -4.0})


@pytest.mark.parametrize("xi", [-70.0, -45.0, -30.0, -20.0, 20.0, 30.0, 45.0, 80.0])
def test_negative_zero_angle_lift_glides_equal_the_closed_forms(xi):
    """The root solve of the full field against Leonard & Graver's closed forms (which this vehicle
    meets: r_g = 0, no damping or rate terms), to the 1e-10 of the K_L0 = 0 test above; and the
    solve is a root of Case 1's field too (1e-12, as above). At 80 deg with r_p3 = 0.04 m the
    glide needs the mass at r_p1 = -0.232 m, outside the hull (refused in every mode): r_p3 = 0
    there."""
    r3 = 0.0 if xi == 80.0 else 0.04
    a = closed_form_glide(NEGATIVE, np.radians(xi), 0.3, r3, check_engine=False)
    b = steady_glide(NEGATIVE, np.radians(xi), 0.3, r3, check_engine=False)
    for name in ("alpha", "pitch", "glide_angle", "speed", "net_buoyancy"):
        assert abs(getattr(a, name) - getattr(b, name)) < 1e-10, name
    np.testing.assert_allclose(b.mass_position, a.mass_position, rtol=0, atol=1e-10)
    arr = NEGATIVE.arrays()
    dy = case1_rhs(0.0, state_to_case1(b.state(), arr), arr, lambda t, s: b.control)
    assert np.abs(dy[3:]).max() < 1e-12
    # The lift balances across the path: D cos(xi) + L sin(xi) = 0, with L = (K_L0 + K_L alpha) V^2.
    k = NEGATIVE.lift_drag.coefficients
    lift, drag = k["K_L0"] + k["K_L"] * b.alpha, k["K_D0"] + k["K_D"] * b.alpha ** 2
    assert abs(drag * np.cos(b.glide_angle) + lift * np.sin(b.glide_angle)) < 1e-9


def test_negative_zero_angle_lift_steep_climb_flies_at_positive_alpha():
    """A climb needs L < 0; with K_L0 < 0 a steep one gets it at a small alpha > 0 (here alpha =
    (-K_L0 - D cot xi) / K_L > 0 for xi > 77 deg), which a search on alpha's dive-or-climb sign
    alone misses. The inverse direction finds it and round-trips. (r_p3 = 0: at 0.04 m this glide
    needs the mass outside the hull, which every mode refuses.)"""
    g = steady_glide(NEGATIVE, np.radians(80.0), 0.3, 0.0, check_engine=False)
    assert g.alpha > 0 and g.net_buoyancy < 0
    back = glide_from_pitch(NEGATIVE, g.pitch, g.net_buoyancy, 0.0, check_engine=False)
    assert abs(back.alpha - g.alpha) < 1e-12 and abs(back.speed - 0.3) < 1e-12


def test_negative_zero_angle_lift_spiral_and_command(capsys, tmp_path):
    from movingmass.analysis.glide import steady_spiral
    g = steady_glide(NEGATIVE, np.radians(-30.0), 0.3, 0.04)
    s = steady_spiral(NEGATIVE, [g.mass_position[0], 0.01, 0.04], g.engine_volume)
    arr = NEGATIVE.arrays()
    dy = case1_rhs(0.0, state_to_case1(s.state(), arr), arr, lambda t, st: s.control)
    assert np.abs(dy[7:19]).max() < 1e-12 and s.turn_rate > 0   # a steady turn to starboard
    # `movingmass glide` refused this vehicle ("steady glides need ... K_L0 >= 0"); now it solves it.
    sc = json.loads(SCENARIO.read_text())
    sc["vehicle"]["lift_drag"]["K_L0"] = -4.0
    path = tmp_path / "negative.json"
    path.write_text(json.dumps(sc))
    rc = main(["glide", "--scenario", str(path), "--glide-angle", "-30", "--speed", "0.3", "--json"])
    out = capsys.readouterr().out
    assert rc == 0 and abs(json.loads(out)["alpha_deg"] - np.degrees(g.alpha)) < 1e-10
