"""MJCF of the paper's vehicle for the plugin tests (and benchmarks/bench_plugin.py), written here
independently of movingmass.mujoco.model, and tests that this MJCF holds the paper's masses.

A hull body on a free joint (world parent) with one ellipsoid geom and an explicit inertial (m_b at
r_g, the CG inertia minus EPS I), a child "mass" body on three slide joints along the hull axes
(mass mbar, inertia EPS I, so that the total is the paper's), three motors on the slides.
hydro selects the hydrodynamics: "plugin" (movingmass.hydrodynamics with explicit numbers from
VehicleParams, or the given config), "callback" (the movingmass_hydro:B custom text of
movingmass.mujoco.callback), "fluid" (MuJoCo's own ellipsoid fluid model), "none" (bare MuJoCo).
"""

from __future__ import annotations

import numpy as np

from movingmass.params import VehicleParams

EPS = 1e-6  # kg m^2: rotational inertia of the point mass body, taken from the hull
#                (docs/hydrodynamics.md)


def numbers(x) -> str:
    """Space-separated round-trip (17 significant digits) decimal numbers."""
    return " ".join(repr(float(v)) for v in np.ravel(x))


def upper21(theta) -> np.ndarray:
    """The 21 numbers of a symmetric 6x6: upper triangle row by row."""
    theta = np.asarray(theta, dtype=float)
    return np.array([theta[r, c] for r in range(6) for c in range(r, 6)])


def explicit_config(p: VehicleParams) -> dict:
    """Plugin config with every number from VehicleParams (the one source of truth)."""
    return {"density": repr(p.fluid_density), "volume": repr(p.volume),
            "centre": numbers(p.hull_centre), "added_inertia": numbers(upper21(p.theta))}


def vehicle(p: VehicleParams, name: str = "hull", pos=(0.0, 0.0, 0.0), hydro: str = "plugin",
            config: dict | None = None, joint: str = "free", geoms: str | None = None,
            with_mass: bool = True, attach: bool = True) -> dict:
    """Pieces of MJCF for one vehicle: body, actuators, plugin instance, callback text."""
    j = p.hull_inertia_cg - EPS * np.eye(3)
    full = [j[0, 0], j[1, 1], j[2, 2], j[0, 1], j[0, 2], j[1, 2]]
    fluid = 'fluidshape="ellipsoid"' if hydro == "fluid" else ""
    if geoms is None:
        geoms = (f'<geom name="{name}_shell" type="ellipsoid" size="{numbers(p.semi_axes)}" '
                 f'pos="{numbers(p.hull_centre)}" contype="0" conaffinity="0" {fluid}/>')
    joint_xml = {"free": f'<freejoint name="{name}_free"/>',
                 "hinge": f'<joint name="{name}_hinge" type="hinge"/>', "none": ""}[joint]
    mass = ""
    actuators = ""
    if with_mass:
        slides = "".join(f'<joint name="{name}_{ax}" type="slide" axis="{axis}"/>'
                         for ax, axis in zip("xyz", ("1 0 0", "0 1 0", "0 0 1")))
        mass = (f'<body name="{name}_mass"><inertial pos="0 0 0" mass="{p.moving_mass!r}" '
                f'diaginertia="{EPS} {EPS} {EPS}"/>{slides}</body>')
        actuators = "".join(f'<motor name="{name}_u{ax}" joint="{name}_{ax}"/>' for ax in "xyz")
    instance = numeric = ""
    plugin_tag = ""
    if hydro == "plugin":
        cfg = explicit_config(p) if config is None else config
        keys = "".join(f'<config key="{k}" value="{v}"/>' for k, v in cfg.items() if v is not None)
        instance = f'<instance name="{name}_hydro">{keys}</instance>'
        if attach:
            plugin_tag = f'<plugin instance="{name}_hydro"/>'
    elif hydro == "callback":
        from movingmass.mujoco.hydro import HydroDescription
        text = HydroDescription.from_params(p).text()
        numeric = f'<text name="movingmass_hydro:{name}" data="{text}"/>'
    body = (f'<body name="{name}" pos="{numbers(pos)}">{joint_xml}{plugin_tag}'
            f'<inertial pos="{numbers(p.hull_cg)}" mass="{p.hull_mass!r}" '
            f'fullinertia="{numbers(full)}"/>{geoms}{mass}</body>')
    return {"body": body, "actuators": actuators, "instance": instance, "numeric": numeric}


def model_xml(vehicles, gravity: float = 9.81, integrator: str = "RK4", timestep: float = 1e-3,
              density: float | None = None, wrap=None) -> str:
    """A whole model from vehicle() pieces; wrap(body_xml) may nest the bodies (for bad cases)."""
    bodies = "".join(v["body"] for v in vehicles)
    if wrap is not None:
        bodies = wrap(bodies)
    instances = "".join(v["instance"] for v in vehicles)
    numerics = "".join(v["numeric"] for v in vehicles)
    extension = (f'<extension><plugin plugin="movingmass.hydrodynamics">{instances}</plugin>'
                 f'</extension>') if instances else ""
    custom = f"<custom>{numerics}</custom>" if numerics else ""
    dens = "" if density is None else f'density="{density!r}" viscosity="0"'
    return (f'<mujoco model="vehicle"><option timestep="{timestep!r}" integrator="{integrator}" '
            f'gravity="0 0 {-gravity!r}" {dens}/>{extension}{custom}<worldbody>{bodies}'
            f'</worldbody><actuator>{"".join(v["actuators"] for v in vehicles)}</actuator>'
            f'</mujoco>')


# ----- the builder itself: the MJCF must carry exactly the paper's masses ------------------------

def test_bare_model_has_the_papers_mass_and_inertia():
    """Total mass = rho V (neutral buoyancy) and the composite inertia about the hull origin at
    r_mbar = 0 is J_b (the EPS taken from the hull is given back by the point mass body)."""
    import mujoco

    p = VehicleParams(hull_cg=(0.01, -0.02, 0.03))
    m = mujoco.MjModel.from_xml_string(model_xml([vehicle(p, hydro="none")]))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    # round-off of a few sums of numbers of magnitude m [kg] / J [kg m^2]: 1e-12 relative
    np.testing.assert_allclose(m.body_mass[1:].sum(), p.displaced_mass, rtol=1e-12)
    np.testing.assert_allclose(full[3:6, 3:6], p.J_b, rtol=0, atol=1e-12 * np.abs(p.J_b).max())
    np.testing.assert_allclose(full[0:3, 0:3], p.displaced_mass * np.eye(3), rtol=0,
                               atol=1e-12 * p.displaced_mass)
