"""The Seawing (models/seawing: the battery slides along and rotates about the long axis) in
glider/waypoint: the action over the mechanism's own actuators, read from the model; the battery
servo against the steady glide's holding controls; the battery-roll heading autopilot's law and
refusals; and (slow) the autopilot flying a heading change in MuJoCo (docs/tasks.md, "Roll
against rudder")."""

from __future__ import annotations

import numpy as np
import pytest

from movingmass import tasks
from movingmass.analysis.glide import battery_controls, battery_spiral
from movingmass.analysis.seawing import seawing
from movingmass.control.heading import BatteryRollAutopilot, HeadingLaw, battery_turn_gain
from movingmass.control.pitch import EccentricBatteryServo
from movingmass.tasks import baselines

SHORT = 0.49   # 10 control steps


@pytest.fixture(scope="module")
def env():
    return tasks.load("glider/waypoint", task_kwargs={"vehicle": "seawing", "random": 0, "time_limit": SHORT})


def test_the_seawing_variant_acts_on_its_mechanism(env):
    """vehicle="seawing": the action is (slide drive, roll drive, pump), bounded by the model's own
    ctrlranges, written to the actuators the mechanism names; the battery starts on the dive's
    trim (its centre of mass the State's, to the start's 2 sqrt(2) mm perturbation)."""
    ph, task = env.physics, env.task
    mech = ph.vehicle.mechanism
    ids = [a.id for j in mech.moving[0].joints for a in mech.moving[0].actuators if a.joint == j.name]
    spec = env.action_spec()
    assert spec.shape == (3,) and spec.name == "drives_and_pump_rate"
    np.testing.assert_array_equal(spec.maximum[:2], ph.model.actuator_ctrlrange[ids, 1])
    assert spec.maximum[2] == task.params.buoyancy_engine.max_rate
    ts = env.reset()
    r = ts.observation["mass_position"]
    assert abs(r[0] - task.dive.mass_position[0]) < 3e-3 and abs(np.hypot(r[1], r[2]) - 0.014) < 1e-12
    env.step([12.5, -1.25, 1e-6])   # inside the drives' +-215.82 N and +-3.02148 N m
    np.testing.assert_array_equal(ph.data.ctrl[ids], [12.5, -1.25])
    assert ph.data.ctrl[ph.vehicle.engine] == 1e-6
    env.step([1e4, -1e4, 1.0])   # clipped to the bounds
    np.testing.assert_array_equal(ph.data.ctrl[ids], ph.model.actuator_ctrlrange[ids, [1, 0]])


def test_the_battery_servo_holds_the_steady_glide_with_its_holding_controls():
    """At the dive's steady glide (the battery on its trim, at rest, gamma 0) the servo's slide
    force and hinge torque are battery_controls of the same glide as a battery spiral (an
    independent path: the holding force of the steady-motion equations), to round-off."""
    params, battery = seawing()
    task = tasks.load("glider/waypoint", task_kwargs={"vehicle": "seawing", "random": 0, "time_limit": SHORT}).task
    g = task.dive
    spiral = battery_spiral(params, battery, g.mass_position[0], 0.0, g.engine_volume)
    want = battery_controls(spiral, battery, 0.0)
    gravity = np.array([-np.sin(g.pitch), 0.0, np.cos(g.pitch)])
    servo = EccentricBatteryServo(params, battery)
    (force, torque), _ = servo.command_from(g, 0.0, gravity, np.zeros(3), np.asarray(g.mass_position), np.zeros(3),
                                            g.engine_volume)
    assert force == pytest.approx(want[0], rel=1e-9)   # the spiral's solve to ~1e-12, its pitch
    assert torque == pytest.approx(want[1], abs=1e-9)  # 0 by symmetry at gamma 0
    # Rotated: the weight's moment about the axis carried, m g R sin(gamma) Gamma_3
    r = battery.position(g.mass_position[0], 0.3)
    (_, torque), _ = servo.command_from(g, 0.3, gravity, np.zeros(3), r, np.zeros(3), g.engine_volume)
    assert torque == pytest.approx(battery.mass * params.gravity * 0.014 * np.sin(0.3) * gravity[2], rel=1e-12)
    s, gamma, _, gd = servo.joints(r, np.array([0.0, -0.014 * np.cos(0.3), -0.014 * np.sin(0.3)]) * 0.2)
    assert (s, gamma, gd) == pytest.approx((g.mass_position[0], 0.3, 0.2), abs=1e-12)


def test_the_battery_roll_autopilot_asks_for_the_rotation_of_the_turn_rate():
    params, battery = seawing()
    law = HeadingLaw(tau=20.0, max_rate=0.005)
    ap = BatteryRollAutopilot({"dive": 0.0067}, law, max_roll=np.radians(60.0))
    assert ap.roll("dive", 0.01, 0.0) == pytest.approx(0.01 / 20.0 / 0.0067)
    assert ap.roll("dive", 2.0, 0.0) == pytest.approx(0.005 / 0.0067)
    assert ap.roll("dive", -2.0, 0.0) == pytest.approx(-0.005 / 0.0067)
    assert BatteryRollAutopilot({"dive": 0.0067}, law, max_roll=0.2).roll("dive", 2.0, 0.0) == 0.2
    with pytest.raises(ValueError, match="max_roll"):
        BatteryRollAutopilot({"dive": 0.0067}, max_roll=2.0)
    with pytest.raises(ValueError, match="does not turn"):
        BatteryRollAutopilot({"dive": 0.0})
    # The gain: the dive turns to starboard (omega3 > 0) with the battery rotated positive, its
    # centre of mass to port (r_2 = -R sin gamma), the signs of the published spiral (gamma 45 deg:
    # roll -13.7 deg, omega3 +0.0039 rad/s); 0.0067 rad/s per rad measured at 0.3 m/s.
    g = battery_turn_gain(params, battery, 0.4217, -1.1593e-4)
    assert 0.0060 < g < 0.0075


@pytest.mark.slow
@pytest.mark.parametrize("turn_deg", [30.0, -30.0])
def test_the_seawing_turns_by_battery_roll_as_its_heading_law_asks(turn_deg):
    """A 30 deg heading change on one dive (~3.9 s). The law's own answer, if the turn rate is the
    commanded one: saturated at 0.005 rad/s down to tau r_max = 5.73 deg (84.7 s), then first order
    with tau = 20 s, within 1 deg at 84.7 + 20 ln 5.73 = 119.6 s, 0.018 deg left at 200 s.
    Measured (seed 0): 119.7 s both ways, 0.011 deg, no overshoot. A 5 % error in the measured
    d omega3 / d gamma would move the saturated phase by 4 s: the 5 s margin tests the gain to
    ~6 %, the final error allows the start's transient (its U(+-3 deg) pitch, +-10 % speed)."""
    t, e, policy = baselines.battery_heading_change(np.radians(turn_deg), 200.0)
    assert t[-1] == pytest.approx(200.0, abs=0.06)   # the episode ran to its end
    within = t[np.flatnonzero(np.abs(e) < np.radians(1.0))[0]]
    assert abs(within - 119.6) < 5.0
    assert abs(e[-1]) < np.radians(0.1)
    assert np.max(e * np.sign(turn_deg)) < np.radians(0.1)   # no overshoot past the heading


def test_the_battery_roll_autopilot_inverts_the_steady_turn_curve():
    """With curves, the rotation asked for is the curve's inverse (linear between its points, from
    the origin to the first, odd in the turn rate), clipped at max_roll; max_rate is the curve's
    at max_roll; a curve that does not rise, or of the other sign than the gain, is refused."""
    rolls, rates = np.radians([15.0, 30.0, 45.0]), np.array([0.001, 0.0025, 0.0045])
    law = HeadingLaw(tau=10.0, max_rate=0.01)
    ap = BatteryRollAutopilot({"climb": 0.003}, law, max_roll=rolls[-1], curves={"climb": (rolls, rates)})
    assert ap.max_rate("climb") == 0.0045
    assert ap.roll("climb", 10.0 * 0.0025, 0.0) == pytest.approx(rolls[1], rel=1e-12)
    assert ap.roll("climb", -10.0 * 0.00175, 0.0) == pytest.approx(-np.radians(22.5), rel=1e-12)
    assert ap.roll("climb", 10.0 * 0.0005, 0.0) == pytest.approx(np.radians(7.5), rel=1e-12)
    assert ap.roll("climb", 2.0, 0.0) == pytest.approx(rolls[-1])       # beyond the curve: max_roll
    down = BatteryRollAutopilot({"climb": -0.003}, law, max_roll=rolls[-1], curves={"climb": (rolls, -rates)})
    assert down.roll("climb", 10.0 * 0.0025, 0.0) == pytest.approx(-rolls[1], rel=1e-12)   # r_c / gain's sign
    for bad in ((rolls, rates[::-1]), (rolls, -rates), (rolls[::-1], rates), (rolls + 1.0, rates)):
        with pytest.raises(ValueError, match="curve must rise"):
            BatteryRollAutopilot({"climb": 0.003}, law, max_roll=rolls[-1], curves={"climb": bad})


@pytest.mark.slow   # ~6 s: the 14 steady spirals of the gains and curves
def test_the_waypoint_pilot_flies_the_seawing_on_its_battery(env):
    """make_policy("pilot") on the Seawing: the battery's rotation turns (BatteryRollAutopilot, the
    dive's and the climb's own d omega3 / d gamma), its slide flies the glides
    (EccentricBatteryServo), pump first at SEAWING_PITCH_FRACTION; the turning circle the pursuit
    avoids is the slower phase's: the climb's steady turn at SEAWING_MAX_ROLL, radius
    1.2 U / r_max; the action is the mechanism's (slide force, hinge torque, pump rate)."""
    from movingmass.control.heading import BatteryRollAutopilot, Rudder, RudderAutopilot
    from movingmass.control.waypoint import WaypointPilot
    policy = baselines.make_policy("pilot", env)
    pilot = policy.pilot
    assert isinstance(pilot.steer, BatteryRollAutopilot) and isinstance(pilot.servo, EccentricBatteryServo)
    gains = pilot.steer.gains
    assert 0.0060 < gains["dive"] < 0.0075 and 0.0025 < gains["climb"] < 0.0035
    # the climb's steady spiral at 75 deg (omega3 grows faster than linearly in gamma: the
    # slope's line gives 0.0039 rad/s there), the dive's turning faster at every rotation
    rolls, climb = baselines.battery_curves(env.task, pilot.servo.battery)["climb"]
    assert rolls[-1] == baselines.SEAWING_MAX_ROLL and pilot.max_rate == abs(climb[-1])
    assert 0.0050 < pilot.max_rate < 0.0065 and pilot.max_rate > gains["climb"] * baselines.SEAWING_MAX_ROLL * 1.3
    assert pilot.steer.max_rate("dive") > pilot.steer.max_rate("climb")
    # the rotation asked for is the curve's inverse: at the climb's curve point of 45 deg, 45 deg
    r45 = abs(climb[2])
    law = pilot.steer.law
    assert pilot.steer.roll("climb", law.tau * r45, 0.0) == pytest.approx(rolls[2], rel=1e-12)
    assert pilot.steer.roll("climb", -law.tau * r45, 0.0) == pytest.approx(-rolls[2], rel=1e-12)
    u = env.task.dive.speed * np.cos(env.task.dive.glide_angle)
    assert pilot.turn_radius == pytest.approx(baselines.RUDDER_TURN_MARGIN * u / pilot.max_rate, rel=1e-12)
    assert pilot.inflection.pitch_fraction == baselines.SEAWING_PITCH_FRACTION
    ts = env.reset()
    a = policy(ts)
    spec = env.action_spec()
    assert a.shape == (3,) and np.all(a <= spec.maximum) and np.all(a >= spec.minimum)
    assert "seawing" in baselines.PILOT_VEHICLES
    assert baselines.make_policy("pilot_no_crab", env).pilot.correct_current is False
    # the battery-roll autopilot steers with the eccentric battery's servo, and only with it
    with pytest.raises(ValueError, match="EccentricBatteryServo"):
        WaypointPilot(pilot.inflection, pilot.steer)
    with pytest.raises(ValueError, match="EccentricBatteryServo"):
        WaypointPilot(pilot.inflection, {p: RudderAutopilot(Rudder(0.02, 0.4)) for p in ("dive", "climb")},
                      servo=pilot.servo)


def test_the_seawing_climb_spirals_and_turns_the_same_way_as_its_dive():
    """The climb glide (slide 0.3821 m, m0 -0.118 kg) as a battery spiral at gamma 0 is the same
    glide (its pitch to 1e-9: the spiral's first guess shifted by the hull's centre of mass,
    m_b r_b / mbar, found it), and its d omega3 / d gamma, measured: +0.0030 rad/s per rad, the
    dive's sign (+0.0067), unlike ROGUE's whose sign flips between the dive and the climb."""
    params, battery = seawing()
    task = tasks.load("glider/waypoint", task_kwargs={"vehicle": "seawing", "random": 0, "time_limit": SHORT}).task
    c = task.climb
    spiral = battery_spiral(params, battery, c.mass_position[0], 0.0, c.engine_volume)
    assert spiral.pitch == pytest.approx(c.pitch, abs=1e-9) and spiral.turn_rate == pytest.approx(0.0, abs=1e-12)
    climb = battery_turn_gain(params, battery, c.mass_position[0], c.engine_volume)
    dive = battery_turn_gain(params, battery, task.dive.mass_position[0], task.dive.engine_volume)
    assert 0.0025 < climb < 0.0035 and 0.0060 < dive < 0.0075


@pytest.mark.slow   # ~8 s: 240 s of flight
@pytest.mark.parametrize("roll", [0.5, -0.5])
def test_the_climb_turns_as_its_steady_spiral_says(roll):
    """The heading in the climb, in MuJoCo (baselines.battery_turn_probe): on the climb glide
    flown by the servo, the battery rotated 0.5 rad either way at 80 s turns at the steady
    spiral's omega3 of that rotation (battery_spiral, 0.00159 rad/s; measured 0.00158 over the
    last 100 s). 5 %: the bound of the dive's heading-change test (a 5 % error in the turn per
    rotation moves that change by 4 s); the servo holds the pitch within k_theta's band of the
    glide's, where the spiral's slide is fixed (34.3 deg against 34.1 deg flown). The first
    10 s after the step are left out: the hull rolls for 3 s and the turn builds up over ~10 s
    (docs/tasks.md, "Roll against rudder")."""
    from movingmass.tasks.glider import mission_glides
    params, battery = seawing()
    _, climb = mission_glides(params, np.radians(35.0), 0.3, 0.014)
    want = battery_spiral(params, battery, climb.mass_position[0], roll, climb.engine_volume).turn_rate
    t, psi = baselines.battery_turn_probe("climb", roll, seconds=240.0, settle=80.0)
    late = t >= 140.0
    rate = np.polyfit(t[late], psi[late], 1)[0]
    assert np.sign(rate) == np.sign(roll) and rate == pytest.approx(want, rel=0.05)
