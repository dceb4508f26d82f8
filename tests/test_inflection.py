"""Pump-first inflections (movingmass.control.inflection): the stages, the lead's prediction, and
the sawtooth flown both ways in MuJoCo (docs/glider.md, "Pump-first inflections").

ROGUE (renders/scenarios/rogue_glide.json) on the glider task's mission: +-30 deg at 0.2 m/s,
r_p3 = 4 cm, the band 2-5 m; MuJoCo RK4 at 5 ms, the pilot sampled every 50 ms as in the task.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np
import pytest
from scipy.integrate import quad

from movingmass.control.glide import SawtoothPilot
from movingmass.control.inflection import PumpFirstInflection, net_buoyancy, predicted_overshoot
from movingmass.mujoco.layout import VehicleLayout
from movingmass.mujoco.model import build_model
from movingmass.tasks.glider import CONTROL_TIMESTEP, DEFAULT_MISSION, PHYSICS_TIMESTEP, mission_glides, rogue

ROGUE = rogue()
DIVE, CLIMB = mission_glides(ROGUE, DEFAULT_MISSION["glide_angle"], DEFAULT_MISSION["speed"], DEFAULT_MISSION["mass_z"])
TOP, BOTTOM = DEFAULT_MISSION["depth_top"], DEFAULT_MISSION["depth_bottom"]


@functools.lru_cache(maxsize=None)
def _regulators():
    return SawtoothPilot(ROGUE, DIVE, CLIMB, TOP, BOTTOM).regulators


def make_pilot(name: str):
    """"at_once" (SawtoothPilot: today's), "pump_first" (with the lead), "pump_first_at_edge"."""
    if name == "at_once":
        return SawtoothPilot(ROGUE, DIVE, CLIMB, TOP, BOTTOM)
    return PumpFirstInflection(_regulators(), depth_top=TOP, depth_bottom=BOTTOM,
                               anticipate=name == "pump_first")


def fly(pilot, seconds: float, start_depth: float = TOP):
    """MuJoCo flight from the dive glide at start_depth: t (T,) [s], depth, speed [m/s] and
    alpha [rad] (T,), pump rates (T,) [m^3/s]; the pilot sampled every CONTROL_TIMESTEP."""
    model = build_model(ROGUE, "plugin", model="glider", timestep=PHYSICS_TIMESTEP, integrator="RK4")
    d = mujoco.MjData(model)
    lay = VehicleLayout(model)
    lay.set_state(d, DIVE.state(position=(0.0, 0.0, -start_depth)))
    mujoco.mj_forward(model, d)
    n = int(round(CONTROL_TIMESTEP / PHYSICS_TIMESTEP))
    rows = []
    for _ in range(int(round(seconds / CONTROL_TIMESTEP))):
        s = lay.get_state(d)
        u, rate = pilot.command(s)
        d.ctrl[lay.actuators], d.ctrl[lay.engine] = u, rate
        v = s.velocity
        rows.append((d.time, -s.position[2], np.linalg.norm(v), np.arctan2(v[2], v[0]), rate))
        for _ in range(n):
            mujoco.mj_step(model, d)
    return tuple(np.array(c) for c in zip(*rows))


def turn_arounds(t, depth, half_window: float = 20.0):
    """(times [s], depths [m], is_bottom) of the depth's turn-arounds: the extremes of each
    +-half_window stretch."""
    k = int(round(half_window / (t[1] - t[0])))
    out = []
    for i in range(k, t.size - k):
        w = depth[i - k:i + k + 1]
        if depth[i] == w.max() or depth[i] == w.min():
            out.append((t[i], depth[i], depth[i] == w.max()))
    return [np.array(c) for c in zip(*out)] if out else [np.array([])] * 3


def measure(seconds: float = 600.0) -> dict:
    """Time per cycle [s], depth overshoot past the band [m], slowest speed [m/s] and alpha range
    [deg] of each pilot (docs/glider.md's table); the overshoots and cycles after the first
    bottom and top (the lead's learning; first_overshoot_m: those two, bottom and top)."""
    out = {}
    for name in ("at_once", "pump_first_at_edge", "pump_first"):
        t, depth, speed, alpha, _ = fly(make_pilot(name), seconds)
        times, depths, bottom = turn_arounds(t, depth)
        over = np.where(bottom, depths - BOTTOM, TOP - depths)
        late = times > max(times[bottom][0], times[~bottom][0]) + 1.0   # after the first bottom and top
        after = t > times[0]
        out[name] = {"cycle_s": float(np.mean(np.diff(times[bottom & late]))) if np.sum(bottom & late) > 1 else None,
                     "overshoot_bottom_m": float(over[bottom & late].max()), "overshoot_top_m": float(over[~bottom & late].max()),
                     "first_overshoot_m": [float(over[bottom][0]), float(over[~bottom][0])], "speed_min_m_s": float(speed[after].min()),
                     "alpha_deg": [float(np.degrees(alpha[after].min())), float(np.degrees(alpha[after].max()))],
                     "depth_m": [float(depth.min()), float(depth.max())]}
    return out


def test_predicted_overshoot_is_the_quasi_steady_integral():
    """The closed form against a quadrature of V(m0(t)) |sin xi|, V = V0 sqrt(m0 / m0_0)."""
    rate, rho = ROGUE.buoyancy_engine.max_rate, ROGUE.fluid_density
    m0 = float(net_buoyancy(ROGUE, DIVE.engine_volume))
    for f in (0.0, 0.3, 0.6):
        t_end = (1 - f) * m0 / (rho * rate)
        w = quad(lambda t: DIVE.speed * abs(np.sin(DIVE.glide_angle)) * np.sqrt(1 - rho * rate * t / m0), 0, t_end)[0]
        assert predicted_overshoot(DIVE, ROGUE, f) == pytest.approx(w, rel=1e-10)   # quad's own tolerance


def test_refusals():
    regs = _regulators()
    with pytest.raises(ValueError, match="regulators"):
        PumpFirstInflection({"dive": regs["dive"]})
    with pytest.raises(ValueError, match="depth_top"):
        PumpFirstInflection(regs, depth_top=1.0)
    with pytest.raises(ValueError, match="depth_top < depth_bottom"):
        PumpFirstInflection(regs, depth_top=5.0, depth_bottom=2.0)
    with pytest.raises(ValueError, match="pitch_fraction"):
        PumpFirstInflection(regs, pitch_fraction=1.0)
    with pytest.raises(ValueError, match="phase"):
        PumpFirstInflection(regs).set_phase("spiral")
    with pytest.raises(ValueError, match="decide"):
        PumpFirstInflection(regs).decide(3.0)


def test_one_inflection_pumps_first_then_pitches_over():
    """From the dive 0.5 m above its inflection depth: the pump runs at its limit while the dive's
    regulator still flies, and the climb's takes over only once m0 has fallen to 0.3 m0_0."""
    pilot = make_pilot("pump_first")
    start = BOTTOM - pilot.leads["dive"] - 0.5
    t, depth, speed, alpha, rates = fly(pilot, 45.0, start_depth=start)
    assert pilot.phase == "climb" and pilot.flying == "climb" and len(pilot.pitch_overs) == 1
    rate = ROGUE.buoyancy_engine.max_rate
    first = np.argmax(rates == rate)   # (the dive's own regulator pumps ~1e-20 m^3/s before)
    # pumping stage: saturated until the pitch-over (0.7 m0_0 pumped: 0.7 x 15.74 s = 11.0 s)
    m0 = float(net_buoyancy(ROGUE, DIVE.engine_volume))
    pumping = 0.7 * m0 / (ROGUE.fluid_density * rate)
    k = int(round(pumping / CONTROL_TIMESTEP))
    assert np.all(rates[first:first + k - 1] == rate)
    # the turn-around lands on the edge within the quasi-steady prediction's miss (measured 4.4 cm)
    assert abs(depth.max() - BOTTOM) < 0.1
    assert speed.min() > 0.04 and np.degrees(np.abs(alpha)).max() < 35.0


@pytest.mark.slow
def test_pump_first_lands_on_the_band_and_flies_slower_angles():
    """600 s of each (docs/glider.md): after the first cycle the pump-first pilot turns within
    1 cm of the band's edges where today's overshoots by > 0.2 m, and flies within a smaller
    angle of attack, faster at its slowest."""
    m = measure(600.0)
    at_once, pump = m["at_once"], m["pump_first"]
    assert at_once["overshoot_bottom_m"] > 0.2 and at_once["overshoot_top_m"] > 0.2
    assert abs(pump["overshoot_bottom_m"]) < 0.01 and abs(pump["overshoot_top_m"]) < 0.01
    assert pump["speed_min_m_s"] > at_once["speed_min_m_s"]
    assert max(map(abs, pump["alpha_deg"])) < max(map(abs, at_once["alpha_deg"]))


def test_a_turn_around_is_flown_out_before_the_next_inflection():
    """Leads together deeper than the band (2 m each in the 2-5 m band; the Seawing's reach ~1.9 m,
    docs/tasks.md): the dive inflects at 3 m, above the climb's inflection depth (4 m), and the
    pumping glider sinks on to 4.9 m. The climb is kept until that turn-around is over (5 cm back
    up from its deepest point), not turned back to the dive at the next step (before, the phase
    flipped at every step until the glider sank past 4 m, and the leads grew without bound)."""
    pilot = PumpFirstInflection(_regulators(), depth_top=TOP, depth_bottom=BOTTOM)
    pilot.leads = {"dive": 2.0, "climb": 2.0}
    assert pilot.decide(2.9) == "dive"
    assert pilot.decide(3.05) == "climb" and pilot.stage == "pumping"
    for depth in (3.1, 3.6, 4.2, 4.9):        # still sinking while it pumps
        assert pilot.decide(depth) == "climb"
    pilot.plan(-DIVE.engine_volume)            # m0 has turned: the climb's regulator flies
    assert pilot.stage == "flying"
    for depth in (4.88, 4.3, 4.05):            # rising: the turn is over 5 cm up, miss -0.1 m
        assert pilot.decide(depth) == "climb"
    assert pilot.turns == [("dive", 4.9)] and pilot.leads["dive"] == pytest.approx(2.0 - 0.1)
    assert pilot.decide(3.95) == "dive"        # above the climb's inflection depth, 2 + 2 m
