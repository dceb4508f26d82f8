"""The MuJoCo model of a vehicle: MJCF templates patched from VehicleParams, checked at load.

``models/<name>/<name>.xml`` holds a vehicle with its physics: named default classes, visuals,
cameras, the ``home`` keyframe and the native plugin instance ``movingmass.hydrodynamics`` on
the hull, so plain MuJoCo gets the right physics from the XML alone once the plugin library is
loaded. :func:`build_spec` reads a template and patches every physical number from a
VehicleParams (one source of truth), then sets the hydrodynamics of the chosen backend:

* ``"plugin"``: the native plugin instance on the hull, its config written by
  :class:`~movingmass.mujoco.hydro.HydroDescription`;
* ``"callback"``: no plugin; the same description as the custom text ``movingmass_hydro:hull``
  that :mod:`movingmass.mujoco.callback` acts on (the callback must be installed when stepping);
* ``"mujoco_fluid"``: MuJoCo's own ellipsoid fluid model (``fluidshape="ellipsoid"``, all five
  drag/lift coefficients 0, ``<option density=rho>``, viscosity 0) plus our buoyancy only (the
  callback's text with Theta = 0);
* ``"none"``: the rigid bodies in vacuum (gravity only).

:func:`check_model` compares a compiled model with a VehicleParams (its hydrodynamics included,
read back through HydroDescription.from_model) and raises ValueError naming the first field that
differs; :func:`load_model` loads a file and checks it.
"""

from __future__ import annotations

import dataclasses
import re
import warnings
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

from movingmass._paths import data_dir, model_names
from movingmass.mujoco.hydro import PLUGIN_NAME, TEXT_PREFIX, HydroDescription, hull_carrier
from movingmass.mujoco.surface import TEXT_PREFIX as SURFACE_PREFIX
from movingmass.mujoco.surface import add_surfaces, surfaces_to_texts, xml_surfaces_to_texts
from movingmass.mujoco.layout import ACTUATORS, ENGINE, HULL, MASS, SLIDER_JOINTS, has_fixed_layout
from movingmass.mujoco.slots import compiling
from movingmass.control.laws import equilibrium
from movingmass.params import POINT_MASS_INERTIA, VehicleParams

__all__ = ["MODELS_DIR", "DEFAULT_MODEL", "MODEL_DIR", "MODEL_XML", "SCENE_XML", "model_names", "template_path", "HYDRO_BACKENDS", "EPS_INERTIA", "PLUGIN_NAME",
           "SLIDER_JOINTS", "ACTUATORS", "build_spec", "build_model", "build_multi_spec",
           "check_model", "load_model", "compile_spec", "slider_ranges", "hydro_backend"]

MODELS_DIR = data_dir("models")
DEFAULT_MODEL = "movingmass"
MODEL_DIR = MODELS_DIR / DEFAULT_MODEL
MODEL_XML = MODEL_DIR / "movingmass.xml"
SCENE_XML = MODEL_DIR / "scene.xml"


def template_path(model: str = DEFAULT_MODEL, scene: bool = False) -> Path:
    """models/<model>/<model>.xml (or its scene.xml) for a folder name of models/; for a path
    (a vehicle folder elsewhere, docs/architecture.md "A new vehicle"): the folder
    ``<dir>/<name>/`` holding ``<name>.xml`` (and ``scene.xml``), or an .xml file itself.
    ValueError naming the known models otherwise."""
    if model in model_names():
        return MODELS_DIR / model / ("scene.xml" if scene else f"{model}.xml")
    path = Path(str(model))
    if ("/" in str(model) or str(model).endswith(".xml")) and path.exists():
        if path.is_dir() and (path / f"{path.name}.xml").is_file():
            return path / ("scene.xml" if scene else f"{path.name}.xml")
        if path.is_file() and path.suffix == ".xml":
            return path.parent / "scene.xml" if scene else path
    raise ValueError(f"unknown model {model!r}; models/ holds {model_names()} (or give the path of "
                     f"a vehicle folder <name>/ holding <name>.xml, or of an .xml file)")
HYDRO_BACKENDS = ("callback", "plugin", "mujoco_fluid", "none")
# The point mass needs a non-zero inertia in MuJoCo; the hull gives up the same amount, so the
# total rotational inertia is exactly the paper's (the mass only translates relative to the hull).
EPS_INERTIA = POINT_MASS_INERTIA  # (VehicleParams' triangle check counts it)
# Relative tolerance of check_model: the XML prints numbers with 16-17 significant digits and
# the compiler diagonalises the inertia (eigen-decomposition, ~1e-15 relative); 1e-10 is far
# above that round-off and far below any real mismatch (a number typed to 6 digits: ~1e-7).
CHECK_RTOL = 1e-10


def slider_ranges(params: VehicleParams) -> np.ndarray:
    """(3, 2) slide ranges [m]: the box c +- a_i/sqrt(3), the largest box inside the ellipsoid."""
    return params.slider_box


def _home(params: VehicleParams):
    """The ``home`` keyframe: equilibrium (9) of the default example for these parameters."""
    from movingmass.scenario import DEFAULT_GAMMA, DEFAULT_SPEED  # lazy: scenario imports this package

    k3 = params.moving_mass * params.gravity / DEFAULT_GAMMA
    eq = equilibrium(params, (0.0, 0.0, k3), DEFAULT_SPEED)
    R = np.diag([1.0, -1.0, -1.0])  # quaternion (0, 1, 0, 0)
    qpos = np.concatenate([eq.position, eq.quaternion, eq.mass_position])
    qvel = np.concatenate([R @ eq.velocity, eq.angular_velocity, eq.mass_velocity])
    ctrl = -k3 * eq.mass_position
    return qpos, qvel, ctrl


def _principal(inertia: np.ndarray):
    """(principal moments (3,), quaternion (4,) of the principal axes) of a 3x3 inertia."""
    if not np.count_nonzero(inertia - np.diag(np.diag(inertia))):
        return np.diag(inertia).copy(), np.array([1.0, 0.0, 0.0, 0.0])
    moments, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, axes.reshape(-1))
    return moments, quat


def _check_backend(hydro: str) -> None:
    if hydro not in HYDRO_BACKENDS:
        raise ValueError(f"hydro must be one of {HYDRO_BACKENDS}, got {hydro!r}")


def default_hydro(hydro: str | None) -> str:
    """``hydro``, or for None the backend a model must carry to have its physics under plain
    ``mj_step``: the plugin when it is loaded. Without it the callback it is, and a
    RuntimeWarning says that the callback acts only while installed."""
    if hydro is not None:
        return hydro
    if plugin_available():
        return "plugin"
    from movingmass.mujoco import plugin
    warnings.warn(f"the native plugin is not loaded ({plugin.REASON}): this model carries the Python "
                  f"callback's hydrodynamics, which act only inside `with movingmass.mujoco.callback."
                  f"installed():` -- a plain mj_step outside it simulates the hull without water",
                  RuntimeWarning, stacklevel=3)
    return "callback"


def _patch_vehicle(spec: mujoco.MjSpec, params: VehicleParams, hydro: str, slider_limits: bool,
                   ctrl_limit, slides=None) -> None:
    hull = spec.body(HULL)
    mass = spec.body(MASS)
    if hull is None or mass is None:
        raise ValueError(f"template lacks body {HULL!r} or {MASS!r}")
    # Hull: mass m_b at its CG r_g, inertia about the CG minus the point mass's eps.
    hull.mass = params.hull_mass
    hull.ipos = params.hull_cg
    inertia = params.hull_inertia_cg - EPS_INERTIA * np.eye(3)
    hull.inertia, hull.iquat = _principal(inertia)
    geom = spec.geom(HULL)
    geom.size = params.semi_axes
    geom.pos = params.hull_centre
    geom.quat = [1.0, 0.0, 0.0, 0.0]
    marker = spec.geom("nose_marker")
    if marker is not None:  # a thin stripe from the centre to 0.9 a3 towards the nose (+e3)
        half = 0.45 * params.semi_axes[2]
        marker.pos = params.hull_centre + [0.0, 0.0, half]
        marker.quat = [1.0, 0.0, 0.0, 0.0]
        marker.size = [marker.size[0], half, 0.0]
    # Point mass.
    mass.pos = [0.0, 0.0, 0.0]
    mass.quat = [1.0, 0.0, 0.0, 0.0]
    mass.mass = params.moving_mass
    mass.ipos = [0.0, 0.0, 0.0]
    mass.inertia = [EPS_INERTIA] * 3
    for name, rng in zip(SLIDER_JOINTS, slider_ranges(params) if slides is None else slides):
        joint = spec.joint(name)
        joint.range = rng
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE if slider_limits else mujoco.mjtLimited.mjLIMITED_FALSE
    for name in ACTUATORS:
        act = spec.actuator(name)
        if ctrl_limit is None:
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        else:
            lim = float(ctrl_limit)
            if not np.isfinite(lim) or lim <= 0:
                raise ValueError(f"ctrl_limit must be a positive force [N], got {ctrl_limit!r}")
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.ctrlrange = [-lim, lim]
    engine = _set_engine(spec, hull, getattr(params, "buoyancy_engine", None))
    _set_hydro(spec, hull, geom, params, hydro, engine)
    if hydro != "plugin":   # a template's surfaces go where the backend's hull goes
        surfaces_to_texts(spec, keep=hydro != "none")
    add_surfaces(spec, hull, getattr(params, "surfaces", ()), hydro)


ENGINE_SITE = "engine"


def _set_engine(spec: mujoco.MjSpec, hull, engine) -> str:
    """The buoyancy engine of ``engine`` (a BuoyancyEngine or None) as the actuator ``pump``: ctrl
    = pump rate [m^3/s] within +-max_rate, act = dV [m^3] within volume_range (MuJoCo's
    integrator dynamics; the act is clamped at the range ends), on the site ``engine`` whose
    position is the engine's. It exerts no force itself: the hydrodynamics read its act. Returns
    the actuator's name ("" without an engine; a template's pump is then removed)."""
    act, site = spec.actuator(ENGINE), spec.site(ENGINE_SITE)
    if engine is None:
        for obj in (act, site):
            if obj is not None:
                spec.delete(obj)
        return ""
    if site is None:
        site = hull.add_site(name=ENGINE_SITE)
    site.pos = engine.position
    if act is None:
        act = spec.add_actuator(name=ENGINE)
    act.dyntype = mujoco.mjtDyn.mjDYN_INTEGRATOR
    act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    act.gainprm = [0.0] * 10
    act.biastype = mujoco.mjtBias.mjBIAS_NONE
    act.trntype = mujoco.mjtTrn.mjTRN_SITE
    act.target = ENGINE_SITE
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.ctrlrange = [-engine.max_rate, engine.max_rate]
    act.actlimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.actrange = list(engine.volume_range)
    return ENGINE


def _drop_plugin(spec: mujoco.MjSpec, hull) -> None:
    """Remove the plugin instance the hull carries (if any) from the spec and the hull."""
    if hull.plugin.active:
        instance = spec.plugin(hull.plugin.name) if hull.plugin.name else None
        if instance is not None:
            spec.delete(instance)
        hull.plugin.active = False
        hull.plugin.name = ""


def _set_hydro(spec: mujoco.MjSpec, hull, geom, params: VehicleParams, hydro: str, engine: str) -> None:
    """Replace whatever hydrodynamics the template's hull carries by that of backend ``hydro``."""
    _drop_plugin(spec, hull)
    old = spec.text(TEXT_PREFIX + HULL)
    if old is not None:
        spec.delete(old)
    description = HydroDescription.from_params(params, engine)
    if hydro == "callback":
        spec.add_text(name=TEXT_PREFIX + HULL, data=description.text())
    elif hydro == "mujoco_fluid":
        # Buoyancy only from the callback (Theta = 0); the added mass comes from MuJoCo.
        buoyancy = dataclasses.replace(description, added_inertia=np.zeros((6, 6)))
        spec.add_text(name=TEXT_PREFIX + HULL, data=buoyancy.text())
        geom.fluid_ellipsoid = 1.0
        geom.fluid_coefs = [0.0, 0.0, 0.0, 0.0, 0.0]  # blunt, slender, angular drag, Kutta, Magnus
        # The point mass is inside the hull: no fluid force on it. A body without an ellipsoid-
        # model geom would get MuJoCo's inertia-box drag, so its (visual) geom joins the
        # ellipsoid model with zero coefficients; build_model zeroes the virtual mass/inertia the
        # compiler derives from the sphere.
        mass_geom = spec.geom(MASS)
        mass_geom.fluid_ellipsoid = 1.0
        mass_geom.fluid_coefs = [0.0, 0.0, 0.0, 0.0, 0.0]
    elif hydro == "plugin":
        # A spec built in code must activate the plugin before compiling (MJCF's <extension>
        # does it for XML); without it the compiler says "unrecognized plugin".
        instance = f"{HULL}_hydro"
        spec.activate_plugin(PLUGIN_NAME)
        plugin = spec.add_plugin(name=instance, plugin_name=PLUGIN_NAME, active=True)
        plugin.config = description.config()
        hull.plugin.name = instance
        hull.plugin.active = True


def _patch(spec, params, hydro, slider_limits, ctrl_limit, timestep, integrator, current, slides=None) -> None:
    spec.option.gravity = [0.0, 0.0, -params.gravity]
    # The uniform current is MuJoCo's medium velocity (world frame; settable between steps);
    # MuJoCo's own fluid model stays off except for the mujoco_fluid comparison.
    spec.option.wind = np.zeros(3) if current is None else _current(current)
    if hydro == "mujoco_fluid":
        spec.option.density = params.fluid_density
        spec.option.viscosity = 0.0
    else:
        spec.option.density = 0.0
        spec.option.viscosity = 0.0
    if timestep is not None:
        spec.option.timestep = float(timestep)
    if integrator is not None:
        spec.option.integrator = integrator_enum(integrator)
    _patch_vehicle(spec, params, hydro, slider_limits, ctrl_limit, slides)


def _patch_mechanism(spec, path, hydro, slider_limits, ctrl_limit, timestep, integrator, current,
                     density_profile=None) -> None:
    """A vehicle read by its mechanism (no fixed names: docs/model.md "Internal mechanisms in
    MJCF") keeps every physical number of its MJCF (it is the vehicle's one source of truth, and
    ``params`` are checked against it by check_model); only the run's options and the hydro
    backend's carrier change: "plugin" as written, "callback" the same description as the custom
    text on the hull, "none" without either. "mujoco_fluid", slider_limits=False and ctrl_limit
    are for today's one-mass vehicles and are refused. ``density_profile`` (the scenario's water
    column, environment.density_profile; None: the MJCF's) is the environment's, not the
    vehicle's: it replaces the hull's (docs/model.md, "A one-mass controller on a mechanism")."""
    if hydro == "mujoco_fluid" or not slider_limits or ctrl_limit is not None:
        raise ValueError(f"model {str(path)!r} is read by its mechanism: hydro='mujoco_fluid', "
                         f"slider_limits=False and ctrl_limit are for today's one-mass vehicles")
    from movingmass.mujoco.mechanism import find_hull
    compiled = compile_spec(spec.copy())
    h = find_hull(compiled)
    name = mujoco.mj_id2name(compiled, mujoco.mjtObj.mjOBJ_BODY, h)
    hull = spec.body(name)
    description = HydroDescription.from_model(compiled, h)
    if density_profile is not None:
        if description is None:
            raise ValueError(f"model {str(path)!r}: a density_profile needs hydrodynamics on body {name!r}")
        description = dataclasses.replace(description, density_profile=np.asarray(density_profile, dtype=float))
        if hydro == "plugin":
            instance = next(p for p in spec.plugins if p.name == hull.plugin.name)
            config = dict(instance.config)
            config["density_profile"] = description.config()["density_profile"]
            instance.config = config
    if hydro != "plugin":
        _drop_plugin(spec, hull)
    old = spec.text(TEXT_PREFIX + name)
    if hydro == "plugin" and old is not None:
        raise ValueError(f"model {str(path)!r}: hydro='plugin' but body {name!r} carries the callback's "
                         f"text {TEXT_PREFIX + name!r} (write its plugin instance in the MJCF)")
    if hydro != "plugin" and old is not None:
        spec.delete(old)
    if hydro == "callback":
        if description is None:
            raise ValueError(f"model {str(path)!r}: body {name!r} carries no hydrodynamics")
        spec.add_text(name=TEXT_PREFIX + name, data=description.text())
    if hydro != "plugin":   # its surfaces go where the backend's hull goes (as _patch_vehicle)
        surfaces_to_texts(spec, keep=hydro != "none")
    spec.option.wind = np.zeros(3) if current is None else _current(current)
    if timestep is not None:
        spec.option.timestep = float(timestep)
    if integrator is not None:
        spec.option.integrator = integrator_enum(integrator)


def build_spec(params: VehicleParams | None = None, hydro: str | None = None, *, scene: bool = False,
               slider_limits: bool = True, ctrl_limit: float | None = None,
               timestep: float | None = None, integrator: str | None = None,
               model: str = DEFAULT_MODEL, current=None) -> mujoco.MjSpec:
    """MjSpec of vehicle ``model`` (a folder of models/; or of its scene, ``scene=True``) with
    the numbers of ``params``.

    hydro: one of HYDRO_BACKENDS, or None (the default): "plugin" when the native plugin is
    loaded, so that plain ``mj_step`` has the water; else "callback" with a RuntimeWarning. The
    "callback" backend's forces act only while ``movingmass.mujoco.callback.installed()`` is
    active (simulate_mujoco, the tasks and the viewer install it; a bare mj_step does not).
    slider_limits: keep the slides' ranges (inside the hull).
    ctrl_limit: |u_i| bound [N] (None: unlimited). timestep [s], integrator ("RK4", "Euler",
    "implicit", "implicitfast"): override the template's RK4 at 1 ms. current: (3,) uniform
    current [m/s], world frame, as opt.wind (None: still water).
    """
    params = VehicleParams() if params is None else params
    if not isinstance(params, VehicleParams):
        raise ValueError(f"params must be a VehicleParams, got {type(params).__name__}")
    hydro = default_hydro(hydro)
    _check_backend(hydro)
    if hydro == "plugin":
        _ensure_plugin()  # the library must be registered before the spec activates it
    path = template_path(model, scene)
    if not path.is_file():
        raise FileNotFoundError(f"model template not found: {path}")
    spec = read_template(path)
    if timestep is not None and (not np.isfinite(timestep) or timestep <= 0):
        raise ValueError(f"timestep must be a positive number of seconds, got {timestep!r}")
    if _reads_mechanism(spec):
        _patch_mechanism(spec, path, hydro, slider_limits, ctrl_limit, timestep, integrator, current,
                         params.density_profile)
        return spec
    from movingmass.scenario import slide_ranges_of   # lazy: scenario imports this package

    # The slides' travel: the template's own (models/slocum's battery), within the hull box.
    _patch(spec, params, hydro, slider_limits, ctrl_limit, timestep, integrator, current,
           slide_ranges_of(model, params))
    # The paper's vehicle's home is equilibrium (9) of these parameters; another vehicle's
    # keyframes are its own (its README says what they are) and stay as its template has them.
    key = spec.key("home") if model == DEFAULT_MODEL else None
    if key is not None:
        qpos, qvel, ctrl = _home(params)
        n_extra = len(key.qpos) - qpos.size  # scene objects after the vehicle keep their values
        key.qpos = np.concatenate([qpos, np.asarray(key.qpos)[qpos.size:]]) if n_extra > 0 else qpos
        key.qvel = np.concatenate([qvel, np.asarray(key.qvel)[qvel.size:]]) if len(key.qvel) > qvel.size else qvel
        key.ctrl = ctrl
    return spec


INTEGRATORS = {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4,
               "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
               "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST}


def _current(value) -> np.ndarray:
    c = np.asarray(value, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"current must be three finite numbers [m/s] (world frame), got {value!r}")
    return c


def integrator_enum(name: str):
    """MuJoCo's mjtIntegrator for a name (case-insensitive); ValueError naming the choices."""
    try:
        return INTEGRATORS[str(name).lower()]
    except KeyError:
        raise ValueError(f"integrator must be one of {sorted(INTEGRATORS)}, got {name!r}") from None


def _ensure_plugin() -> None:
    """Register the C plugin library; a clear error if it cannot be used."""
    try:
        from movingmass.mujoco import plugin as _plugin
    except ImportError as exc:
        raise RuntimeError(f"hydro='plugin' needs movingmass.mujoco.plugin (mjplugin/): {exc}") from None
    if not _plugin.load():
        raise RuntimeError(f"hydro='plugin': the MuJoCo plugin {PLUGIN_NAME!r} is unavailable "
                           f"({_plugin.REASON}); use hydro='callback'")


def plugin_available() -> bool:
    """True if the native plugin is registered with MuJoCo (so plugin models load)."""
    from movingmass.mujoco import plugin
    return plugin.load()


def read_template(path) -> mujoco.MjSpec:
    """MjSpec of an MJCF file, also where the plugin's library is not loaded.

    MuJoCo refuses to parse a plugin instance it does not know; the callback backend must still
    be able to use the shipped models then, so the instances of movingmass.hydrodynamics (and
    their references on bodies) are taken out of the file and of the files it includes first.
    """
    path = Path(path)
    if plugin_available():
        return mujoco.MjSpec.from_file(str(path))
    include = {}
    for inc in re.findall(r'<include\s+file="([^"]+)"', path.read_text()):
        include[inc] = _without_plugin((path.parent / inc).read_text()).encode()
    return mujoco.MjSpec.from_string(_without_plugin(path.read_text()), include=include)


def _without_plugin(xml: str) -> str:
    """MJCF text without the instances of movingmass.hydrodynamics and the bodies' uses of them
    (and with those of movingmass.surface moved to the callback's texts)."""
    xml = xml_surfaces_to_texts(xml)
    names = []

    def drop_extension(mo):
        names.extend(re.findall(r'<instance\s+name="([^"]+)"', mo.group(0)))
        return ""

    xml = re.sub(r'<plugin\s+plugin="' + re.escape(PLUGIN_NAME) + r'"\s*>.*?</plugin>', drop_extension,
                 xml, flags=re.S)
    xml = re.sub(r"<extension>\s*</extension>", "", xml)
    for name in names:
        xml = re.sub(r'<plugin\s+instance="' + re.escape(name) + r'"\s*/>', "", xml)
    return xml


def hydro_backend(spec_or_model, body: str = HULL) -> str:
    """Which hydro backend a model/spec carries on hull ``body`` (plugin instance, the callback's
    custom text, MuJoCo's fluid model with our buoyancy, or none)."""
    m = spec_or_model
    if isinstance(m, mujoco.MjSpec):
        m = compile_spec(m)
    b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
    if b < 0:
        raise ValueError(f"the model has no body named {body!r}")
    kind, _ = hull_carrier(m, b)
    if kind == "callback":
        theta = HydroDescription.from_model(m, b).added_inertia
        return "mujoco_fluid" if not theta.any() and m.opt.density > 0 else "callback"
    return kind or "none"


def _reads_mechanism(spec: mujoco.MjSpec) -> bool:
    return spec.body(MASS) is None or spec.joint(SLIDER_JOINTS[0]) is None


def reads_mechanism(model: str = DEFAULT_MODEL) -> bool:
    """True when models/<model>/ is a vehicle read by its mechanism (no fixed-name point mass on
    three slides: docs/model.md, "Internal mechanisms in MJCF"), as build_spec reads it."""
    return _reads_mechanism(read_template(template_path(model, scene=False)))


def compile_spec(spec: mujoco.MjSpec) -> mujoco.MjModel:
    """spec.compile() with movingmass's Python callbacks suspended (see slots.compiling)."""
    with compiling():
        return spec.compile()


def build_model(params: VehicleParams | None = None, hydro: str | None = None, **kwargs) -> mujoco.MjModel:
    """Compiled MjModel of :func:`build_spec` (same arguments), checked with :func:`check_model`.

    The default backend (hydro=None) is the plugin when it is loaded: the model then has its
    physics under a plain ``mj_step``; see :func:`build_spec` for the callback's caveat. A
    template read by its mechanism with params None is checked against its own summary
    (mechanism.vehicle_params: the backend's carriers only).
    """
    given = params is not None
    params = VehicleParams() if params is None else params
    hydro = default_hydro(hydro)
    spec = build_spec(params, hydro, **kwargs)
    model = compile_spec(spec)
    if hydro == "mujoco_fluid":
        model.geom_fluid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, MASS), 1:] = 0.0
    if not given and not has_fixed_layout(model) and hydro != "none":
        from movingmass.mujoco.mechanism import vehicle_params
        params = vehicle_params(model)
    slides = None
    if has_fixed_layout(model):
        from movingmass.scenario import slide_ranges_of
        slides = slide_ranges_of(kwargs.get("model", DEFAULT_MODEL), params)
    check_model(model, params, hydro=hydro, slider_limits=kwargs.get("slider_limits", True), slides=slides)
    return model


def build_multi_spec(vehicles: Sequence[tuple], hydro: str = "callback", **kwargs) -> mujoco.MjSpec:
    """One model with several vehicles: vehicles = [(prefix, VehicleParams, position (3,)), ...].

    Vehicle k's bodies, joints and actuators are named prefix + the single-vehicle names
    (e.g. "v1/hull", "v1/mass_x", "v1/u_x"); its callback text is "movingmass_hydro:" + prefix
    + "hull". The keyframes of the single-vehicle template are dropped.
    """
    _check_backend(hydro)
    if hydro not in ("callback", "none"):
        raise ValueError(f"build_multi_spec supports hydro='callback' or 'none', got {hydro!r} "
                         f"(plugin instances and the fluid model's post-compile fix are per vehicle)")
    if not vehicles:
        raise ValueError("build_multi_spec needs at least one vehicle")
    parent = mujoco.MjSpec()
    first = None
    for prefix, params, pos in vehicles:
        if not isinstance(prefix, str) or not prefix:
            raise ValueError(f"vehicle prefix must be a non-empty string, got {prefix!r}")
        child = build_spec(params, hydro, **kwargs)
        for key in list(child.keys):
            child.delete(key)
        if first is None:
            first = child
            parent.option.gravity = child.option.gravity
            parent.option.timestep = child.option.timestep
            parent.option.integrator = child.option.integrator
            parent.option.density = child.option.density
            parent.option.viscosity = child.option.viscosity
            parent.compiler.autolimits = True
        elif child.option.gravity[2] != first.option.gravity[2]:
            raise ValueError("all vehicles of one model must share the gravity")
        frame = parent.worldbody.add_frame(pos=np.asarray(pos, dtype=float))
        parent.attach(child, prefix=prefix, frame=frame)
    # The callback's texts must be named exactly movingmass_hydro:<body name> (and
    # movingmass_surface:<surface body name>).
    for text in list(parent.texts):
        name = text.name
        for carrier in (TEXT_PREFIX, SURFACE_PREFIX):
            i = name.find(carrier)
            if i > 0:
                text.name = carrier + name[:i] + name[i + len(carrier):]
    return parent


# ----- checking a compiled model against VehicleParams ----------------------------------------
def _close(where: str, got, want, rtol: float = CHECK_RTOL, scale=None) -> None:
    got = np.asarray(got, dtype=float)
    want = np.asarray(want, dtype=float)
    if got.shape != want.shape:
        raise ValueError(f"model/params mismatch: {where} has shape {got.shape}, params give {want.shape}")
    s = np.abs(want).max() if scale is None else scale
    if not np.allclose(got, want, rtol=0.0, atol=rtol * max(s, 1e-300)):
        raise ValueError(f"model/params mismatch: {where} is {np.round(got, 15).tolist()}, "
                         f"VehicleParams give {np.round(want, 15).tolist()}")


def _id(m, obj, name: str) -> int:
    i = mujoco.mj_name2id(m, obj, name)
    if i < 0:
        raise ValueError(f"model/params mismatch: the model has no {obj.name[6:].lower()} named {name!r}")
    return i


def _quat_mat(q) -> np.ndarray:
    out = np.empty(9)
    mujoco.mju_quat2Mat(out, np.asarray(q, dtype=float))
    return out.reshape(3, 3)


def check_model(m: mujoco.MjModel, params: VehicleParams | None = None, *, hydro: str | None = None,
                prefix: str = "", slider_limits: bool = True, slides=None) -> None:
    """Raise ValueError naming the first number of ``m`` that differs from ``params``.

    Checks gravity, hull mass, CG and inertia, the point mass and its eps inertia, the ellipsoid
    geom (semi-axes, centre), the three slides (axes; ranges equal to ``slides`` (3, 2) [m] when
    given, as build_model's scenario.slide_ranges_of, else inside the hull box), the three force
    actuators, and the hydrodynamics of backend ``hydro`` (None: whichever the model carries).
    A vehicle read by its mechanism is checked against its MJCF's one-mass summary instead
    (:func:`_check_mechanism`).
    """
    params = VehicleParams() if params is None else params
    B = mujoco.mjtObj
    _close("opt.gravity", m.opt.gravity, [0.0, 0.0, -params.gravity])
    if not has_fixed_layout(m, prefix):
        # Any mechanism (models/seawing's battery, whose params may be a scenario's point-mass
        # model of it) against its MJCF's summary (mechanism.vehicle_params).
        _check_mechanism(m, params, hydro, prefix)
        return
    hull = _id(m, B.mjOBJ_BODY, prefix + HULL)
    if m.body_parentid[hull] != 0 or m.body_jntnum[hull] != 1 or \
            m.jnt_type[m.body_jntadr[hull]] != mujoco.mjtJoint.mjJNT_FREE:
        raise ValueError(f"model/params mismatch: body {prefix + HULL!r} must hang from the world on one free joint")
    mass = _id(m, B.mjOBJ_BODY, prefix + MASS)
    if m.body_parentid[mass] != hull:
        raise ValueError(f"model/params mismatch: body {prefix + MASS!r} must be a child of {prefix + HULL!r}")
    _close(f"body_mass[{prefix}{HULL}] (m_b)", m.body_mass[hull], params.hull_mass)
    _close(f"body_ipos[{prefix}{HULL}] (hull_cg)", m.body_ipos[hull], params.hull_cg,
           scale=params.semi_axes.max())
    r = _quat_mat(m.body_iquat[hull])
    inertia = r @ np.diag(m.body_inertia[hull]) @ r.T
    _close(f"hull inertia about its CG (body_inertia/iquat[{prefix}{HULL}])", inertia,
           params.hull_inertia_cg - EPS_INERTIA * np.eye(3))
    _close(f"body_mass[{prefix}{MASS}] (moving_mass)", m.body_mass[mass], params.moving_mass)
    _close(f"body_pos/ipos[{prefix}{MASS}]", np.concatenate([m.body_pos[mass], m.body_ipos[mass]]),
           np.zeros(6), scale=params.semi_axes.max())
    _close(f"body_quat[{prefix}{MASS}]", m.body_quat[mass], [1.0, 0.0, 0.0, 0.0], scale=1.0)
    _close(f"body_inertia[{prefix}{MASS}] (eps)", m.body_inertia[mass], [EPS_INERTIA] * 3)
    geom = _id(m, B.mjOBJ_GEOM, prefix + HULL)
    if m.geom_type[geom] != mujoco.mjtGeom.mjGEOM_ELLIPSOID or m.geom_bodyid[geom] != hull:
        raise ValueError(f"model/params mismatch: geom {prefix + HULL!r} must be an ellipsoid of body {prefix + HULL!r}")
    _close(f"geom_size[{prefix}{HULL}] (semi_axes)", m.geom_size[geom], params.semi_axes)
    _close(f"geom_pos[{prefix}{HULL}] (hull_centre)", m.geom_pos[geom], params.hull_centre,
           scale=params.semi_axes.max())
    _close(f"geom_quat[{prefix}{HULL}]", m.geom_quat[geom], [1.0, 0.0, 0.0, 0.0], scale=1.0)
    half = params.semi_axes
    for k, name in enumerate(SLIDER_JOINTS):
        j = _id(m, B.mjOBJ_JOINT, prefix + name)
        if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_SLIDE or m.jnt_bodyid[j] != mass:
            raise ValueError(f"model/params mismatch: joint {prefix + name!r} must slide body {prefix + MASS!r}")
        _close(f"jnt_axis[{prefix}{name}]", m.jnt_axis[j], np.eye(3)[k], scale=1.0)
        if slider_limits:
            if not m.jnt_limited[j]:
                raise ValueError(f"model/params mismatch: joint {prefix + name!r} must be limited")
            box = slider_ranges(params)[k]
            if slides is not None:
                _close(f"jnt_range[{prefix}{name}]", m.jnt_range[j], slides[k], scale=half.max())
            else:   # a model's own travel (models/slocum's battery) may be less than the hull's
                tol = CHECK_RTOL * half.max()
                lo, hi = m.jnt_range[j]
                if not (box[0] - tol <= lo < hi <= box[1] + tol):
                    raise ValueError(f"model/params mismatch: jnt_range[{prefix}{name}] {[float(lo), float(hi)]} "
                                     f"is not inside the hull box {box.tolist()} m")
        a = _id(m, B.mjOBJ_ACTUATOR, prefix + ACTUATORS[k])
        if (m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or m.actuator_trnid[a, 0] != j
                or m.actuator_gaintype[a] != mujoco.mjtGain.mjGAIN_FIXED
                or m.actuator_biastype[a] != mujoco.mjtBias.mjBIAS_NONE
                or m.actuator_dyntype[a] != mujoco.mjtDyn.mjDYN_NONE):
            raise ValueError(f"model/params mismatch: actuator {prefix + ACTUATORS[k]!r} must be a "
                             f"force (motor) actuator on joint {prefix + name!r}")
        _close(f"actuator_gear/gainprm[{prefix}{ACTUATORS[k]}]",
               [m.actuator_gear[a, 0], m.actuator_gainprm[a, 0]], [1.0, 1.0], scale=1.0)
    _check_hydro(m, params, hydro, prefix, geom)
    _check_surfaces(m, params, prefix, hull)


def _check_surfaces(m, params: VehicleParams, prefix: str, hull: int) -> None:
    """Each of params.surfaces is a surface body of the hull with its point, its (deflected) axes,
    coefficients and ranges. A model may carry more (a template's own, e.g. models/slocum's
    rudder): those are the template's, not the params'."""
    from movingmass.mujoco.hydro import COEFFICIENTS
    from movingmass.mujoco.surface import model_surfaces

    carried = {s.name: s for s in model_surfaces(m) if s.hull == hull}
    for i, sf in enumerate(getattr(params, "surfaces", ())):
        where = f"vehicle.surfaces[{i}] ({prefix + sf.name!r})"
        got = carried.get(prefix + sf.name)
        if got is None:
            raise ValueError(f"model/params mismatch: {where} is not a surface body of "
                             f"{prefix + HULL!r}")
        R = _quat_mat(m.body_quat[got.body])
        want_axes = sf.axes
        _close(f"{where} position (body_pos)", m.body_pos[got.body], sf.position,
               scale=params.semi_axes.max())
        _close(f"{where} forward_axis (body_quat, deflection)", R @ got.description.forward_axis,
               want_axes[0], scale=1.0)
        _close(f"{where} down_axis (body_quat, deflection)", R @ got.description.down_axis,
               want_axes[2], scale=1.0)
        _close(f"{where} coefficients", got.description.coefficients,
               [sf.coefficients.get(k, 0.0) for k in COEFFICIENTS])
        _close(f"{where} alpha_range, beta_range",
               np.r_[got.description.alpha_range, got.description.beta_range],
               np.r_[sf.alpha_range, sf.beta_range], scale=1.0)


# The VehicleParams fields that summarise a mechanism vehicle (mechanism.vehicle_params), with
# the length that scales each one's tolerance (None: its own largest entry).
_SUMMARY_FIELDS = ("hull_mass", "moving_mass", "hull_cg", "J_b", "hull_centre", "displaced_mass",
                   "fluid_density", "theta", "damping_linear", "damping_quadratic", "lift_axes",
                   "lift_coeffs", "lift_ranges")


def _check_mechanism(m, params: VehicleParams, hydro, prefix: str) -> None:
    """check_model for a vehicle read by its mechanism (models/seawing's eccentric battery,
    tests/fixtures/tandem): ``params`` against the one-mass summary of its MJCF
    (mechanism.vehicle_params: the hull with its fixed bodies, moving_mass the moving bodies'
    total; a moving body's own inertia is its own, not the hull's), field by field; each moving
    body's centre of mass (at zero joint displacement) inside the hull box; the hull's ellipsoid
    geom at the centre of buoyancy; and the backend's carrier with every number of the hull's
    hydrodynamics, the buoyancy engine and the water column included (as for today's vehicles);
    params' surfaces must be the MJCF's (its template's own may be more)."""
    from movingmass.mujoco.mechanism import _pose_in_hull, find_hull, read_mechanism, vehicle_params
    h = find_hull(m, prefix)
    name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, h)
    backend = hydro if hydro is not None else hydro_backend(m, name)
    _check_backend(backend)
    kind, _ = hull_carrier(m, h)
    want_kind = {"plugin": "plugin", "callback": "callback"}.get(backend)
    if backend == "mujoco_fluid" or kind != want_kind:
        have = {"plugin": "a plugin instance", "callback": f"the custom text {TEXT_PREFIX}{name}",
                None: "no hydrodynamics"}[kind]
        raise ValueError(f"model/params mismatch: hydro={backend!r} but body {name!r} carries {have}")
    if m.opt.density != 0.0 or m.opt.viscosity != 0.0:
        raise ValueError(f"model/params mismatch: hydro={backend!r} needs MuJoCo's fluid model off "
                         f"(density {m.opt.density}, viscosity {m.opt.viscosity})")
    if want_kind is None:
        return
    summary = vehicle_params(m, prefix)
    _close(f"semi_axes of {name!r}'s ellipsoid", summary.semi_axes, params.semi_axes)
    want, got = summary.arrays(), params.arrays()
    for field in _SUMMARY_FIELDS:
        _close(f"{field} of {name!r} and its internal bodies (mechanism.vehicle_params)",
               getattr(want, field), getattr(got, field))
    for body in read_mechanism(m, prefix).moving:
        R, p = _pose_in_hull(m, h, body.id)
        centre = p + R @ body.ipos
        if np.any(np.abs(centre) >= params.semi_axes):
            raise ValueError(f"model/params mismatch: the centre of mass of {body.name!r} "
                             f"{centre.tolist()} is outside the hull box {params.semi_axes.tolist()}")
    geoms = [g for g in range(m.body_geomadr[h], m.body_geomadr[h] + m.body_geomnum[h])
             if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_ELLIPSOID]
    if geoms:   # vehicle_params reads the semi-axes from the first one (checked above)
        _close(f"geom_pos[{mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, geoms[0])}] (hull_centre)",
               m.geom_pos[geoms[0]], params.hull_centre, scale=params.semi_axes.max())
    description = HydroDescription.from_model(m, h)
    engine = _check_engine(m, params, prefix, h, description.engine) if description.engine else ""
    if not engine and getattr(params, "buoyancy_engine", None) is not None:
        raise ValueError(f"model/params mismatch: VehicleParams have a buoyancy engine, body {name!r}'s "
                         f"hydrodynamics name none")
    _compare_hydro(description, HydroDescription.from_params(params, engine=engine),
                   f"hydrodynamics of {name!r} ({kind})", params)
    # build_model writes no params into such a model: a surface the params give and the MJCF
    # lacks would be flown by the reference only
    _check_surfaces(m, params, prefix, h)


def _check_engine(m, params: VehicleParams, prefix: str, body: int, name: str | None = None) -> str:
    """The engine actuator's name ("" if none) after checking it against params.buoyancy_engine:
    actuator ``name`` (None: today's ``prefix`` + ENGINE; a mechanism's hydrodynamics name their
    own) on a site of body ``body``, its site's position, act range and ctrl range."""
    engine = getattr(params, "buoyancy_engine", None)
    name = prefix + ENGINE if name is None else name
    hull = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body)
    a = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
    if engine is None:
        if a >= 0:
            raise ValueError(f"model/params mismatch: the model has a buoyancy engine {name!r}, "
                             f"VehicleParams none")
        return ""
    if a < 0:
        raise ValueError(f"model/params mismatch: VehicleParams have a buoyancy engine, the model has no "
                         f"actuator {name!r}")
    site = int(m.actuator_trnid[a, 0])
    if m.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_SITE or m.site_bodyid[site] != body:
        raise ValueError(f"model/params mismatch: actuator {name!r} must act on a site of {hull!r}")
    site_name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, site) or f"site {site}"
    _close(f"site_pos[{site_name}] (buoyancy_engine.position)", m.site_pos[site], engine.position,
           scale=params.semi_axes.max())
    _close(f"actuator_actrange[{name}] (buoyancy_engine.volume_range)", m.actuator_actrange[a],
           engine.volume_range)
    _close(f"actuator_ctrlrange[{name}] (buoyancy_engine.max_rate)", m.actuator_ctrlrange[a],
           [-engine.max_rate, engine.max_rate])
    return name


def _check_hydro(m, params: VehicleParams, hydro, prefix: str, geom: int) -> None:
    body = _id(m, mujoco.mjtObj.mjOBJ_BODY, prefix + HULL)
    backend = hydro if hydro is not None else hydro_backend(m, prefix + HULL)
    _check_backend(backend)
    kind, _ = hull_carrier(m, body)
    want_kind = {"plugin": "plugin", "callback": "callback", "mujoco_fluid": "callback"}.get(backend)
    if kind != want_kind:
        have = {"plugin": "a plugin instance", "callback": f"the custom text {TEXT_PREFIX}{prefix}{HULL}",
                None: "no hydrodynamics"}[kind]
        raise ValueError(f"model/params mismatch: hydro={backend!r} but body {prefix + HULL!r} carries {have}")
    engine = _check_engine(m, params, prefix, body)
    if want_kind is not None:
        want = HydroDescription.from_params(params, engine=engine)
        if backend == "mujoco_fluid":
            want = dataclasses.replace(want, added_inertia=np.zeros((6, 6)))
        _compare_hydro(HydroDescription.from_model(m, body), want,
                       f"hydrodynamics of {prefix + HULL!r} ({kind})", params)
    if backend == "mujoco_fluid":
        _close("opt.density (rho)", m.opt.density, params.fluid_density)
        _close("opt.viscosity", m.opt.viscosity, 0.0, scale=1.0)
        fluid = m.geom_fluid[geom]
        if fluid[0] != 1.0:
            raise ValueError(f"model/params mismatch: geom {prefix + HULL!r} must use fluidshape='ellipsoid'")
        _close(f"geom_fluid[{prefix}{HULL}] drag/lift coefficients", fluid[1:6], np.zeros(5), scale=1.0)
        mass_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, prefix + MASS)
        if mass_geom < 0 or m.geom_fluid[mass_geom, 0] != 1.0 or np.any(m.geom_fluid[mass_geom, 1:]):
            raise ValueError(f"model/params mismatch: hydro='mujoco_fluid' needs geom {prefix + MASS!r} in the "
                             f"ellipsoid fluid model with all coefficients and virtual mass 0 (use build_model)")
    elif m.opt.density != 0.0 or m.opt.viscosity != 0.0:
        raise ValueError(f"model/params mismatch: hydro={backend!r} needs MuJoCo's fluid model off "
                         f"(density {m.opt.density}, viscosity {m.opt.viscosity})")


def _compare_hydro(got: HydroDescription, want: HydroDescription, where: str, params: VehicleParams) -> None:
    """ValueError naming the first field of the model's hydrodynamics ``got`` that differs from
    ``want`` (the params'); ``where`` names the hull and its carrier."""
    for field in dataclasses.fields(HydroDescription):
        a, b = getattr(got, field.name), getattr(want, field.name)
        if field.name == "engine":
            if a != b:
                raise ValueError(f"model/params mismatch: {where} engine is {a!r}, VehicleParams give {b!r}")
            continue
        if field.name == "density_profile" and (a is None or b is None):
            if (a is None) != (b is None):
                raise ValueError(f"model/params mismatch: {where} density_profile is "
                                 f"{'absent' if a is None else 'given'}, VehicleParams "
                                 f"{'give none' if b is None else 'give one'}")
            continue
        scale = {"centre": params.semi_axes.max(), "added_inertia": np.abs(params.theta).max()}.get(field.name)
        _close(f"{where} {field.name}", a, b, scale=scale)


def load_model(path=MODEL_XML, params: VehicleParams | None = None, hydro: str | None = None) -> mujoco.MjModel:
    """Load an MJCF file and check it against ``params`` (default VehicleParams())."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"model file not found: {path}")
    with compiling():
        model = mujoco.MjModel.from_xml_path(str(path))
    check_model(model, params, hydro=hydro)
    return model
