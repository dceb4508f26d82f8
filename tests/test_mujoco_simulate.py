"""simulate_mujoco's fast paths against its plain ones: the same trajectories, to round-off.

* VehicleLayout.get_state (the scalar path read at every integrator stage) against
  VehicleLayout.state (the array path) at random, unnormalized coordinates;
* a linear controller run in C (MuJoCo's affine actuator bias, movingmass.mujoco.simulate.
  linear_law) against the same law as an opaque Python callable (read at every RK4 stage);
* the refusals of the C path (integrators, actuators it cannot stand in for exactly) and the
  model left as it was found.
"""

import dataclasses

import mujoco
import numpy as np
import pytest

from movingmass.analysis import validation as V
from movingmass.control import damped_potential_shaping, hold_mass, potential_shaping
from movingmass.mujoco.layout import VehicleLayout
from movingmass.mujoco.model import build_model
from movingmass.mujoco.plugin import default_backend
from movingmass.mujoco.simulate import linear_law, simulate_mujoco
from movingmass.reference.equations import zero_control
from movingmass.scenario import default_scenario

SC = default_scenario()
HYDRO = default_backend()
T = np.arange(0.0, 0.5 + 1e-9, 0.01)   # 500 RK4 steps: the mass and the hull both move


def opaque(law):
    """The same law without its ``linear`` gains: simulate_mujoco must call it from Python."""
    return lambda t, s: law(t, s)


def test_scalar_state_read_is_the_array_path():
    m = build_model(SC.vehicle.with_(buoyancy_engine=V.ENGINE), HYDRO)
    lay, d = VehicleLayout(m), mujoco.MjData(m)
    rng = np.random.default_rng(1)
    for _ in range(50):
        d.qpos[:], d.qvel[:], d.act[:] = rng.normal(size=m.nq), rng.normal(size=m.nv), rng.normal(size=m.na)
        fast, plain = lay.get_state(d), lay.state(d.qpos, d.qvel, d.act)
        for name, a, b in zip(fast._fields, fast, plain):
            # The same formulas in another order: a few ulps of values of order 1-10.
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-14, err_msg=name)
    d.qpos[lay.qpos_free[3:]] = 0.0   # a zero quaternion: the array path's nan, not an exception
    with np.errstate(invalid="ignore"):
        assert np.all(np.isnan(lay.get_state(d).quaternion))


LAWS = {
    "potential_shaping": potential_shaping(SC.controller.K),
    "damped": damped_potential_shaping(SC.controller.K, [40.0, 40.0, 10.0]),
    "hold": hold_mass([0.01, -0.02, 0.05], [1.0, -2.0, 30.0], SC.controller.K, [40.0, 40.0, 10.0]),
    "none": zero_control,
}


@pytest.mark.parametrize("name", list(LAWS))
@pytest.mark.parametrize("integrator", ["RK4", "Euler"])
def test_linear_law_in_c_is_the_python_callback(name, integrator):
    law = LAWS[name]
    m = build_model(SC.vehicle, HYDRO)
    assert linear_law(m, VehicleLayout(m), law, integrator) is not None   # the C path is taken
    fast = simulate_mujoco(SC.vehicle, SC.initial, T, law, hydro=HYDRO, integrator=integrator)
    slow = simulate_mujoco(SC.vehicle, SC.initial, T, opaque(law), hydro=HYDRO, integrator=integrator)
    assert np.ptp(slow.mass_position[:, 0]) > 1e-3   # the runs move
    for f, a, b in zip(fast._fields, fast, slow):
        # u_ff + K r_set - K r - D v in C against u_ff - K (r - r_set) - D v in Python: a few ulps
        # of forces ~100 N per stage, carried over 500 steps (potential shaping: bit-identical).
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-11, err_msg=f"{name} {integrator} {f}")


def test_c_path_with_a_python_pump_is_the_python_callback():
    case = dataclasses.replace(next(c for c in V.fluid_cases() if c.name == "engine"), t_final=0.5)
    kw = dict(pump=case.pump, hydro=HYDRO)
    fast = simulate_mujoco(case.params, case.initial, case.times, case.control, **kw)
    slow = simulate_mujoco(case.params, case.initial, case.times, opaque(case.control), **kw)
    assert np.ptp(slow.engine_volume) > 1e-7
    for f, a, b in zip(fast._fields, fast, slow):
        np.testing.assert_array_equal(a, b, err_msg=f)   # potential shaping: bit-identical


def test_c_path_refusals_and_the_model_left_as_found():
    law = LAWS["damped"]
    m = build_model(SC.vehicle, HYDRO)
    lay = VehicleLayout(m)
    # implicit integrators would differentiate the bias in velocity: a different scheme
    assert linear_law(m, lay, law, "implicitfast") is None and linear_law(m, lay, law, "implicit") is None
    assert linear_law(m, lay, opaque(law), "RK4") is None
    assert linear_law(m, lay, potential_shaping(np.ones((2, 3))), "RK4") is None   # batch gains
    limited = build_model(SC.vehicle, HYDRO)
    limited.actuator_ctrllimited[lay.actuators] = 1   # the callback's ctrl would be clamped
    limited.actuator_ctrlrange[lay.actuators] = [-50.0, 50.0]
    assert linear_law(limited, lay, law, "RK4") is None
    before = m.actuator_biastype.copy(), m.actuator_biasprm.copy()
    simulate_mujoco(SC.vehicle, SC.initial, T[:3], law, model=m, hydro=HYDRO)
    np.testing.assert_array_equal(m.actuator_biastype, before[0])
    np.testing.assert_array_equal(m.actuator_biasprm, before[1])
