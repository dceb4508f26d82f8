"""MuJoCo's linearization of a glide on each template against the reference's (docs/stability.md,
"MuJoCo's linearization per model"): the count of modes per model's degrees of freedom, the
Slocum's rudder servo identified by its own kp, kv, the rest the reference's with the rudder."""

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from movingmass.analysis.glide import glide_from_pitch, steady_glide
from movingmass.analysis.glide_stability import (
    _phugoid,
    _without,
    glide_stability,
    match_eigenvalues,
    mujoco_linearization,
    with_model_surfaces,
)
from movingmass.cli import main
from movingmass.mujoco.model import build_model
from movingmass.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "renders" / "scenarios"
SLOCUM = load_scenario(SCENARIOS / "slocum_g2.json")
PITCH_DEG, M0 = -26.0, 0.23   # docs/stability.md's Slocum glide (0.357 m/s, -28.4 deg)


@pytest.fixture(scope="module")
def slocum():
    p = SLOCUM.vehicle
    g = glide_from_pitch(p, np.radians(PITCH_DEG), M0, float(SLOCUM.initial.mass_position[2]))
    return p, g


def _servo_roots(params) -> np.ndarray:
    """The rudder servo's own pair: I s^2 + kv s + kp = 0 with kp, kv the position actuator's and
    I the hinge's diagonal of MuJoCo's mass matrix (its armature plus the 1e-12 kg body)."""
    m = build_model(params, model="slocum")
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "rudder")
    dof = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "rudder")]
    kp, kv = m.actuator_gainprm[a, 0], -m.actuator_biasprm[a, 2]
    return np.roots([full[dof, dof], kv, kp]).astype(complex)


COLUMN = [[0.0, 1000.0], [100.0, 1010.0]]   # docs/stability.md's example column


@pytest.mark.parametrize("column", [False, True], ids=["uniform, surface", "docs' column, 20 m"])
def test_slocum_mujoco_modes_are_the_reference_with_its_rudder_plus_the_servo(slocum, column):
    # MuJoCo's state on models/slocum: nv = 10 (free joint 6, battery slides 3, rudder hinge 1),
    # na = 1 (the pump): 21 coordinates. Removed: x, y, heading and the pump's volume; the height
    # stays (the hull's compressibility, 5e-10 1/Pa, makes the buoyancy change with depth even in
    # uniform water: depth_coupled). 17 = the reference's 15 + the rudder servo's pair. The
    # reference describes the same physics only with the template's rudder held straight
    # (with_model_surfaces): then every one of the 15 must agree to the reference's own error
    # estimate (tolerance, 1.1e-6 here) plus MuJoCo's central-difference round-off (1e-6, as in
    # test_glide_stability's ROGUE bound), and the servo pair to 1e-7 (the hinge is coupled to the
    # hull only through the 1e-12 kg body, 1e-9 of the 1e-3 kg m^2 armature: 4e-8 1/s at -36 1/s;
    # measured 1.3e-10). A removal that kept a
    # structural zero or dropped the depth mode (+1.6e-4 1/s) breaks the count or the match.
    p, g = slocum
    if column:
        p = p.with_(density_profile=COLUMN)
        g = glide_from_pitch(p, np.radians(PITCH_DEG), M0, float(SLOCUM.initial.mass_position[2]), depth=20.0)
    K, D = SLOCUM.controller.K, SLOCUM.controller.D
    held, names = with_model_surfaces(p, "slocum")
    assert names == ("rudder",)
    s = glide_stability(held, g, K, D)
    lin = mujoco_linearization(p, g, K, D, template="slocum")
    assert s.depth_state and s.eigenvalues.size == 15
    assert lin.eigenvalues.size == 17 == 2 * 10 + 1 - 4
    servo = _servo_roots(p)
    assert max(np.abs(lin.eigenvalues - z).min() for z in servo) < 1e-7
    rest = _without(lin.eigenvalues, servo)
    err = np.abs(rest[match_eigenvalues(s.eigenvalues, rest)] - s.eigenvalues)
    assert err.max() < s.tolerance + 1e-6, err
    # The test can fail: the scenario's vehicle alone (no fin) misses the fin's lateral damping.
    finless = glide_stability(p, g, K, D).eigenvalues
    assert np.abs(rest[match_eigenvalues(finless, rest)] - finless).max() > 0.1


def test_slocum_rudder_leaves_the_glide_and_its_vertical_plane_modes(slocum):
    # Straight, in the vertical plane, the fin sees no sideways flow: its force is exactly 0 and
    # the mirror symmetry keeps its derivatives out of the 9 vertical-plane modes.
    p, g = slocum
    K, D = SLOCUM.controller.K, SLOCUM.controller.D
    held, _ = with_model_surfaces(p, "slocum")
    g2 = glide_from_pitch(held, np.radians(PITCH_DEG), M0, float(SLOCUM.initial.mass_position[2]))
    assert g2.speed == pytest.approx(g.speed, rel=1e-12)
    a, b = glide_stability(p, g, K, D), glide_stability(held, g, K, D)
    assert np.abs(a.longitudinal - b.longitudinal).max() < a.tolerance


def test_rogue_has_no_template_surfaces_and_keeps_its_count():
    sc = load_scenario(SCENARIOS / "rogue_glide.json")
    assert with_model_surfaces(sc.vehicle, "glider") == (sc.vehicle, ())


def test_mujoco_linearization_refuses_a_model_read_by_its_mechanism():
    # models/seawing's battery turns and slides (2 joints, 2 actuators): the law's three forces
    # do not drive it; a clear refusal, not numpy's broadcast error inside the control callback.
    sc = load_scenario(SCENARIOS / "seawing_spiral.json")
    g = steady_glide(sc.vehicle, np.radians(-30.0), 0.3, float(sc.initial.mass_position[2]))
    with pytest.raises(ValueError, match="three slides"):
        mujoco_linearization(sc.vehicle, g, template="seawing")


def test_phugoid_is_none_when_the_slowest_is_real_and_the_next_complex():
    # Not a pair: reporting the real parts (-0.07, -0.10) would print a number that is no eigenvalue.
    lon = np.array([-0.0732, -0.1025 + 0.539j, -0.1025 - 0.539j, -0.828])
    assert _phugoid(lon, 1e-6) == (None, None, None)
    pair, period, zeta = _phugoid(np.array([-0.1 + 0.5j, -0.1 - 0.5j, -0.9]), 1e-6)
    assert period == pytest.approx(2 * np.pi / 0.5) and zeta == pytest.approx(0.1 / abs(-0.1 + 0.5j))


def test_glide_stability_cli_on_the_slocum(capsys):
    # The Slocum scenario's --stability: the linearization with its rudder held straight (named),
    # the same numbers as glide_stability of with_model_surfaces, and every phugoid eigenvalue
    # reported is one of the eigenvalues.
    assert main(["glide", "--scenario", str(SCENARIOS / "slocum_g2.json"), "--pitch", str(PITCH_DEG),
                 "--net-buoyancy", str(M0), "--stability", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["stability_surfaces"] == ["rudder"]
    p = SLOCUM.vehicle
    g = glide_from_pitch(p, np.radians(PITCH_DEG), M0, float(SLOCUM.initial.mass_position[2]))
    s = glide_stability(with_model_surfaces(p, "slocum")[0], g, SLOCUM.controller.K, SLOCUM.controller.D)
    ev = np.array([complex(*z) for z in out["eigenvalues"]])
    assert np.array_equal(ev, s.eigenvalues)
    assert out["depth_state"] and out["depth_mode_eigenvalues"] == [[ev[0].real, 0.0]]
    for z in out["phugoid_eigenvalues"] or []:
        assert np.abs(ev - complex(*z)).min() < s.tolerance
