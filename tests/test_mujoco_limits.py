"""Constraints next to the hydrodynamics: slider limits, contacts with the seabed, warnings.

The callback changes M and refactors it in the passive stage (and re-projects the constraints),
so MuJoCo's constraint solver works with M + A; these runs check that nothing breaks.
"""

import math

import mujoco
import numpy as np
import pytest

from movingmass.mujoco import callback
from movingmass.mujoco import model as mjcf
from movingmass.state import State
from movingmass.mujoco.layout import VehicleLayout
from movingmass.mujoco.simulate import MujocoWarningError, simulate_mujoco
from movingmass.params import VehicleParams
from movingmass.scenario import default_scenario


def test_slider_limit_stops_the_mass_inside_the_hull():
    sc = default_scenario()
    p = sc.vehicle
    limit = mjcf.slider_ranges(p)[0, 1]
    push = np.array([200.0, 0.0, 0.0])
    k = np.asarray(sc.controller.K)
    control = lambda t, s: push - np.array([0.0, 0.0, k[2]]) * s.mass_position  # noqa: E731
    t = np.linspace(0.0, 2.0, 201)
    s = simulate_mujoco(p, sc.initial, t, control)   # raises on any MuJoCo warning or NaN
    x = s.mass_position[:, 0]
    assert x.max() > limit - 1e-3   # it reached the stop
    # MuJoCo's limit is a soft constraint: default solref (tau, zeta) = (0.02 s, 1), solimp
    # dmax = 0.95, i.e. a critically damped spring of omega = 1 / (dmax tau zeta) = 53 rad/s.
    # Hitting it at speed v overshoots by at most v / (e omega) (critical damping), plus 50% for
    # the impedance ramp; at rest the push a0 = F / m_eff (<= 25 m/s^2, the hull recoils) is
    # held with a penetration (1 - d) a0 / (d omega^2) <= 0.1 * 25 / (0.9 * 2770) ~ 1 mm.
    omega = 1.0 / (0.95 * 0.02 * 1.0)
    v_hit = s.mass_velocity[:, 0].max()
    assert x.max() < limit + 1.5 * v_hit / (math.e * omega), (x.max() - limit, v_hit)
    assert abs(x[-1] - limit) < 1.5e-3, x[-1] - limit
    inside = np.sum(((s.mass_position - p.hull_centre) / p.semi_axes) ** 2, axis=1)
    assert inside.max() < 1.0
    # The hull feels the reaction of the stop: it is pushed along its 1-axis.
    assert np.all(np.isfinite(s.velocity)) and abs(s.velocity[-1, 0]) > 1e-3


def test_hull_lands_on_the_seabed_without_nan():
    p = VehicleParams()
    m = mjcf.build_model(p, "callback", scene=True)
    d = mujoco.MjData(m)
    seabed = m.geom_pos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "seabed"), 2]
    # Lying horizontally (body 3-axis along world x), 10 cm above the seabed, sinking at 0.5 m/s.
    half = math.sqrt(0.5)
    s0 = State(np.array([0.0, 0.0, seabed + p.semi_axes[0] + 0.1]), np.array([half, 0.0, half, 0.0]),
               np.zeros(3), np.array([0.5, 0.0, 0.0]), np.zeros(3), np.zeros(3))
    VehicleLayout(m).set_state(d, s0)
    contacts, lowest = 0, np.inf
    with callback.installed():
        for _ in range(1500):
            mujoco.mj_step(m, d)
            contacts = max(contacts, d.ncon)
            lowest = min(lowest, d.qpos[2] - p.semi_axes[0])
    s = VehicleLayout(m).get_state(d)
    assert contacts > 0
    assert not d.warning.number.any(), d.warning.number
    assert all(np.all(np.isfinite(f)) for f in s)
    # Soft contact: millimetres of penetration at most; afterwards no longer sinking.
    assert lowest > seabed - 5e-3, lowest - seabed
    world_v = d.qvel[2]
    assert world_v > -0.05, world_v


def test_mujoco_warnings_are_raised_clearly():
    sc = default_scenario()
    t = np.linspace(0.0, 0.01, 3)
    with pytest.raises(MujocoWarningError, match="mjWARN_BADCTRL"):
        simulate_mujoco(sc.vehicle, sc.initial, t, lambda tt, s: np.array([np.nan, 0.0, 0.0]))


def test_bad_simulation_arguments():
    sc = default_scenario()
    with pytest.raises(ValueError, match="whole multiples of dt"):
        simulate_mujoco(sc.vehicle, sc.initial, [0.0, 0.0015], dt=1e-3)
    with pytest.raises(ValueError, match="control_mode must be one of"):
        simulate_mujoco(sc.vehicle, sc.initial, [0.0, 0.001], control_mode="sometimes")
    with pytest.raises(ValueError, match="quaternion"):
        simulate_mujoco(sc.vehicle, sc.initial._replace(quaternion=np.zeros(4)), [0.0, 0.001])
