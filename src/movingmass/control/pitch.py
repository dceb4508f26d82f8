"""A Slocum-style battery pitch servo: the glider's own pitch loop, not an LQR on the whole state.

A Slocum's onboard controller holds a commanded pitch by moving its battery pack along its one
slide, the long axis (Webb, Simonetti and Jones, "SLOCUM: an underwater glider propelled by
environmental energy", IEEE JOE 26, 2001; Teledyne's pitch servo: the battery position is
stepped toward the one that gives the commanded pitch). :class:`BatteryPitchServo` does that on the
point mass of the model:

* the battery's set-point along e1 is the glide's trim plus a pitch correction,
  r_1* = r_p1(glide) + k_theta (theta - theta_d) + k_q q, clipped to the slide's travel less a
  margin (moving the battery forward pitches the nose down: a nose too high moves it forward);
* the vertical slide is held at the glide's r_p3, and the lateral one at the glide's r_p2 (a
  Slocum has no lateral battery: its rudder turns it level, on its CG 6.4 mm below the CB,
  docs/tasks.md "Roll against rudder"); with k_phi, k_p > 0 it levels the hull instead,
  r_2* = r_p2 - k_phi phi - k_p p (the model needed that while its CG sat on the CB);
* the force on the mass places it at r* as a critically damped second-order servo of natural
  frequency omega_n, over the weight it carries: u_int = -m g Gamma - m (omega_n^2 (r - r*) +
  2 zeta omega_n r-dot), clipped to the force limit;
* the pump runs toward the glide's engine volume, at its limit until within max_rate x tau_pump.

Unlike the glide LQR (ROGUE's Bryson weights), it never drives the battery beyond its stops: the
Slocum's battery travels +-2.159 cm (models/slocum), and the LQR's pitch-over asks for more.
Pitch theta = asin(-Gamma_1), roll phi = atan2(Gamma_2, Gamma_3) from the body-frame gravity
direction Gamma (docs/glider.md's signs: a dive has theta < 0).
"""

from __future__ import annotations

import numpy as np

from movingmass.analysis.glide import SteadyGlide
from movingmass.control.laws import actuator_force_limit
from movingmass.params import VehicleParams
from movingmass.reference.equations import pump_rate
from movingmass.state import pitch_from_gravity

__all__ = ["BatteryPitchServo", "EccentricBatteryServo"]


def _require_engine(params: VehicleParams) -> None:
    """ValueError for a vehicle without a buoyancy engine (the servos' pump is an input)."""
    if params.buoyancy_engine is None:
        raise ValueError("vehicle.buoyancy_engine is required for the pitch servo (the pump is an input)")


def _check_gains(gains: dict) -> None:
    """ValueError naming the first gain that is not a positive number."""
    for name, v in gains.items():
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number, got {v!r}")


def _pitch(gravity: np.ndarray) -> float:
    """theta = asin(-Gamma_1) [rad] from the body-frame gravity direction, a float."""
    return float(pitch_from_gravity(gravity))


def _pump(servo, glide: SteadyGlide, engine_volume, pump: float | None) -> float:
    """The pump rate [m^3/s]: ``pump``, or the approach to the glide's volume over tau_pump,
    within the engine's rate and stroke."""
    dv = float(np.asarray(engine_volume, dtype=float).reshape(-1)[0])
    if pump is None:
        pump = (glide.engine_volume - dv) / servo.tau_pump
    engine = servo.params.buoyancy_engine
    rate = np.clip(pump, -engine.max_rate, engine.max_rate)
    return float(pump_rate(rate, dv, servo._arrays))


class BatteryPitchServo:
    """The battery pitch servo of the module doc, for ``params`` (VehicleParams).

    travel (2,) [m]: the battery's e1 slide range (the model's); margin [m] kept from its ends;
    k_theta [m/rad], k_q [m s/rad]: the pitch gains; k_phi [m/rad], k_p [m s/rad]: the roll
    gains of the lateral slide (default 0: held at the glide's r_p2, as a Slocum has no lateral
    battery); omega_n [1/s], zeta: the mass servo; tau_pump [s]: the pump's approach to its
    volume. ValueError for a vehicle without an engine, an empty travel, a non-positive gain or a
    negative roll gain.
    """

    def __init__(self, params: VehicleParams, travel, margin: float = 1e-3, k_theta: float = 0.05,
                 k_q: float = 0.5, k_phi: float = 0.0, k_p: float = 0.0, omega_n: float = 4.0,
                 zeta: float = 0.9, tau_pump: float = 4.0):
        _require_engine(params)
        lo, hi = (float(x) for x in np.asarray(travel, dtype=float).reshape(2))
        if not (np.isfinite(lo) and np.isfinite(hi) and hi - lo > 2 * margin >= 0):
            raise ValueError(f"travel must be a range wider than 2 x margin [m], got {travel!r}")
        _check_gains({"k_theta": k_theta, "k_q": k_q, "omega_n": omega_n, "zeta": zeta, "tau_pump": tau_pump})
        for name, v in (("k_phi", k_phi), ("k_p", k_p)):
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {v!r}")
        self.params, self._arrays = params, params.arrays()
        self.travel = (lo + margin, hi - margin)
        self.k_theta, self.k_q, self.k_phi, self.k_p = float(k_theta), float(k_q), float(k_phi), float(k_p)
        self.omega_n, self.zeta, self.tau_pump = float(omega_n), float(zeta), float(tau_pump)
        self.force_limit = actuator_force_limit(params)

    def setpoint(self, glide: SteadyGlide, gravity, angular_velocity) -> np.ndarray:
        """r* (3,) [m]: the battery's set-point for ``glide`` at body gravity direction Gamma (3,)
        and body rates Omega (3,) [rad/s] (see the module doc)."""
        g, w = np.asarray(gravity, dtype=float), np.asarray(angular_velocity, dtype=float)
        theta = _pitch(g)
        phi = float(np.arctan2(g[1], g[2]))
        r = np.array(glide.mass_position, dtype=float)
        r[0] = np.clip(r[0] + self.k_theta * (theta - glide.pitch) + self.k_q * w[1], *self.travel)
        r[1] -= self.k_phi * phi + self.k_p * w[0]
        return r

    def command_from(self, glide: SteadyGlide, gravity, angular_velocity, mass_position, mass_velocity,
                     engine_volume, pump: float | None = None) -> tuple[np.ndarray, float]:
        """(u_int (3,) [N], pump rate [m^3/s]) holding ``glide``'s pitch; pump: a rate to run
        instead of the approach to the glide's volume (the pump-first stage's)."""
        g = np.asarray(gravity, dtype=float)
        r, rd = np.asarray(mass_position, dtype=float), np.asarray(mass_velocity, dtype=float)
        m = self.params.moving_mass
        target = self.setpoint(glide, g, angular_velocity)
        u = -m * self.params.gravity * g - m * (self.omega_n ** 2 * (r - target) + 2 * self.zeta * self.omega_n * rd)
        return np.clip(u, -self.force_limit, self.force_limit), _pump(self, glide, engine_volume, pump)


class EccentricBatteryServo:
    """:class:`BatteryPitchServo` for a battery that slides along e1 and rotates about it
    (:class:`movingmass.battery.EccentricBattery`, models/seawing): the slide is the pitch servo,
    the hinge holds the rotation gamma* a heading autopilot asks for (BatteryRollAutopilot).

    * the slide's set-point s* = the glide's slide + k_theta (theta - theta_d) + k_q q, clipped to
      the travel less ``margin``; its force F = -m g Gamma_1 - m (omega_n^2 (s - s*) + 2 zeta
      omega_n s-dot) [N] (the weight along e1 carried, a critically damped servo over the rest);
    * the hinge's torque tau = -e1 . (c x m g Gamma) - J (omega_r^2 (gamma - gamma*) + 2 zeta
      omega_r gamma-dot) [N m], c the centre of mass's offset from the axis (its weight's moment
      about e1 carried), J = I_11 + m R^2 the battery's inertia about the axis;
    * the pump as BatteryPitchServo's.

    The slide s and rotation gamma are read from the centre of mass r (3,) and its velocity (the
    one-mass State's mass_position / mass_velocity): s = r_1 - c0_1, gamma = the angle of
    (r_2, r_3) from the offset's (c0_2, c0_3). Both clipped to the joints' travel less margin.
    ValueError for a vehicle without an engine or a non-positive gain.
    """

    def __init__(self, params: VehicleParams, battery, margin: float = 1e-3, k_theta: float = 0.05,
                 k_q: float = 0.5, omega_n: float = 4.0, omega_roll: float = 4.0, zeta: float = 0.9,
                 tau_pump: float = 4.0):
        _require_engine(params)
        _check_gains({"k_theta": k_theta, "k_q": k_q, "omega_n": omega_n,
                      "omega_roll": omega_roll, "zeta": zeta, "tau_pump": tau_pump})
        self.params, self.battery, self._arrays = params, battery, params.arrays()
        c = np.asarray(battery.offset, dtype=float)
        self._c0, self._angle0, self._radius = c, float(np.arctan2(c[2], c[1])), float(np.hypot(c[1], c[2]))
        if not self._radius > 0:
            raise ValueError("the battery's centre of mass must lie off its rotation axis (offset c_2, c_3)")
        self.slide_travel = (float(battery.slide_range[0]) + margin, float(battery.slide_range[1]) - margin)
        self.roll_travel = (float(battery.roll_range[0]) + margin, float(battery.roll_range[1]) - margin)
        self.k_theta, self.k_q = float(k_theta), float(k_q)
        self.omega_n, self.omega_roll, self.zeta, self.tau_pump = float(omega_n), float(omega_roll), float(zeta), float(tau_pump)
        self.axis_inertia = float(np.asarray(battery.inertia, dtype=float)[0, 0] + battery.mass * self._radius ** 2)

    def joints(self, mass_position, mass_velocity) -> tuple[float, float, float, float]:
        """(s [m], gamma [rad], s-dot [m/s], gamma-dot [rad/s]) of the centre of mass r and r-dot."""
        r, rd = np.asarray(mass_position, dtype=float), np.asarray(mass_velocity, dtype=float)
        gamma = float(np.arctan2(r[2], r[1]) - self._angle0)
        gamma = float((gamma + np.pi) % (2 * np.pi) - np.pi)
        gamma_dot = float((r[1] * rd[2] - r[2] * rd[1]) / (r[1] ** 2 + r[2] ** 2))
        return float(r[0] - self._c0[0]), gamma, float(rd[0]), gamma_dot

    def slide_setpoint(self, glide: SteadyGlide, gravity, angular_velocity) -> float:
        """s* [m] for ``glide`` (its slide: the mass position's e1 part less the offset's)."""
        g, w = np.asarray(gravity, dtype=float), np.asarray(angular_velocity, dtype=float)
        theta = _pitch(g)
        s = float(glide.mass_position[0] - self._c0[0]) + self.k_theta * (theta - glide.pitch) + self.k_q * w[1]
        return float(np.clip(s, *self.slide_travel))

    def command_from(self, glide: SteadyGlide, roll: float, gravity, angular_velocity, mass_position,
                     mass_velocity, engine_volume, pump: float | None = None) -> tuple[np.ndarray, float]:
        """((slide force [N], hinge torque [N m]), pump rate [m^3/s]) holding ``glide``'s pitch
        with the battery rotated to ``roll`` [rad]; pump as BatteryPitchServo's."""
        g = np.asarray(gravity, dtype=float)
        m, grav = self.battery.mass, self.params.gravity
        s, gamma, sd, gd = self.joints(mass_position, mass_velocity)
        s_set = self.slide_setpoint(glide, g, angular_velocity)
        g_set = float(np.clip(roll, *self.roll_travel))
        force = -m * grav * g[0] - m * (self.omega_n ** 2 * (s - s_set) + 2 * self.zeta * self.omega_n * sd)
        # -(c x m g Gamma)_1 with c = r - (s, 0, 0) off the axis: np.cross's first component,
        # c_2 b_3 - c_3 b_2, on floats (c_2, c_3 = r_2, r_3)
        _, c2, c3 = np.asarray(mass_position, dtype=float).tolist()
        mg = m * grav
        carry = -(c2 * (mg * float(g[2])) - c3 * (mg * float(g[1])))
        torque = carry - self.axis_inertia * (self.omega_roll ** 2 * (gamma - g_set) + 2 * self.zeta * self.omega_roll * gd)
        return np.array([force, torque]), _pump(self, glide, engine_volume, pump)
