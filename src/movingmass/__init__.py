"""movingmass: an underwater vehicle steered by an internal moving mass, on MuJoCo.

Woolsey & Leonard, "Moving Mass Control for Underwater Vehicles" (ACC 2002). The public API is
this namespace; the layers below it (docs/architecture.md) are:

* ``movingmass.reference``: the paper's equations and their integrators (no MuJoCo);
* ``movingmass.mujoco``: the MuJoCo model, its hydrodynamics (plugin or callback), the state
  layout and simulation;
* ``movingmass.analysis`` (validation, stability), ``movingmass.viz`` (videos, plots),
  ``movingmass.tasks`` (dm_control), ``movingmass.cli`` (the ``movingmass`` command).
"""

import os as _os

# mujoco picks its OpenGL backend when first imported; EGL renders offscreen on CPU-only
# machines (Mesa) and on GPUs alike. An explicit MUJOCO_GL is respected.
_os.environ.setdefault("MUJOCO_GL", "egl")

from movingmass.added_inertia import ellipsoid_added_inertia, shift_added_inertia
from movingmass.control.laws import damped_potential_shaping, equilibrium, hold_mass, potential_shaping, theorem51
from movingmass.driver import Trajectory, simulate
from movingmass.params import VehicleParams
from movingmass.reference.equations import case1_rhs, case2_rhs
from movingmass.scenario import Scenario, default_scenario, load_scenario, parse_scenario
from movingmass.state import State

try:
    from movingmass.mujoco import plugin as _plugin
except RuntimeError as _exc:  # mujoco refuses to import with an unknown MUJOCO_GL
    if "MUJOCO_GL" not in str(_exc):
        raise
    # The reference model needs no MuJoCo: keep it usable; MuJoCo users get mujoco's error.
    PLUGIN_AVAILABLE = False
else:
    # Registers movingmass.hydrodynamics with MuJoCo; warns once and falls back to the
    # callback backend if the native library was not built.
    PLUGIN_AVAILABLE = _plugin.load()
    from movingmass.mujoco.hydro import HydroDescription
    from movingmass.mujoco.layout import VehicleLayout
    from movingmass.mujoco.model import build_model, build_spec, check_model, load_model

__version__ = "0.1.0"

# Loaded on first use (PEP 562): glide_control needs scipy.optimize and scipy.linalg (~0.5 s),
# which `import movingmass` and the commands that do not fly glides should not pay for.
_LAZY = {"GlideLQR": "movingmass.control.glide", "SawtoothPilot": "movingmass.control.glide"}


def __getattr__(name):
    if name in _LAZY:
        import importlib
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'movingmass' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))

__all__ = [
    "VehicleParams", "State", "Scenario", "default_scenario", "load_scenario", "parse_scenario",
    "simulate", "Trajectory", "case1_rhs", "case2_rhs", "ellipsoid_added_inertia",
    "shift_added_inertia", "potential_shaping", "damped_potential_shaping", "hold_mass", "equilibrium",
    "theorem51", "PLUGIN_AVAILABLE", "HydroDescription", "VehicleLayout", "build_model",
    "build_spec", "check_model", "load_model", "GlideLQR", "SawtoothPilot",
]
