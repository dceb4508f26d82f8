"""Scenarios: every parameter of a run in one JSON file (SI units).

Schema (all keys optional; missing ones take the defaults of :func:`default_scenario`, the
paper's Section 5 example; unknown keys are errors, to catch typos)::

    {
      "name": "section5",
      "model": "movingmass" (the folder of models/ whose MJCF the MuJoCo side builds from),
      "vehicle": {"semi_axes": [a1, a2, a3], "fluid_density": rho, "gravity": g,
                  "moving_mass": mbar, "hull_cg": [3], "hull_centre": [3],
                  "hull_inertia": null | 3x3 (about the body origin),
                  "added_inertia": null | 6x6 ((Omega, v) ordering, about the body origin),
                  "displaced_volume": null (the ellipsoid's) | V (m^3),
                  "hull_mass": null (neutral buoyancy) | m_b (kg),
                  "damping": null | {"linear": [6], "quadratic": [6]} ((Omega, v) order, >= 0),
                  "lift_drag": null | {"forward_axis": [3], "down_axis": [3], "K_D0", "K_D",
                               "K_beta", "K_L0", "K_L", "K_MR", "K_p", "K_M0", "K_M", "K_q",
                               "K_MY", "K_r"} (Leonard & Graver's names and units; missing: 0),
                  "surfaces": [] | [{"name": identifier, "position": [3] (body, m),
                               "forward_axis": [3], "down_axis": [3], "K_D0", "K_D", "K_beta",
                               "K_L0", "K_L", "alpha_range", "beta_range", "deflection": null |
                               {"axis": [3] (unit, body), "angle": rad}}, ...] (control surfaces,
                               docs/hydrodynamics.md section 12; missing coefficients: 0; or
                               "area" (m^2) with "lift_slope", "lift_zero", "drag_zero",
                               "drag_slope", "side_slope" instead of the K_: K = rho A C / 2),
                  "buoyancy_engine": null | {"position": [3] (body, m), "volume_range":
                               [dV_min, dV_max] (m^3), "max_rate": r (m^3/s)},
                  "compressibility": eps (1/Pa, in [0, 1e-8]; 0: incompressible): the hull's
                               volume is V0 (1 - eps p), p the gauge hydrostatic pressure at the
                               centre of buoyancy; the engine's dV is added unchanged},
      "controller": {"type": "potential_shaping" | "damped_potential_shaping" | "hold" | "none",
                     "K": [k1, k2, k3] (N/m), "D": [d1, d2, d3] (N s/m),
                     "setpoint": [3] (body, m), "feedforward": [3] (N) (type "hold" only:
                                 u = feedforward - K (r - setpoint) - D r-dot; else [0, 0, 0]),
                     "pump_rate": [[t, rate], ...] (s, m^3/s: the engine's pump, linear between
                                  breakpoints, held outside them; [] = no pumping),
                     "setpoint_schedule": [[t, x, y, z], ...] (s, m; type "hold": a recorded
                                  set-point, linear between rows; [] = the constant setpoint),
                     "engine_volume_schedule": [[t, dV], ...] (s, m^3: a recorded engine volume
                                  the pump follows, control.volume_servo; not with pump_rate),
                     "setpoints": {actuator or body name: value | [v_1 .. v_k] | [[t, value(s)],
                                  ...]} (a vehicle with a mechanism only: its actuators' ctrl,
                                  a servo's target m or rad, a motor's N or N m; a schedule is
                                  linear between rows and held outside them)},
      "initial": {"position": [3] (world, m), "quaternion": [w, x, y, z] (body to world),
                  "velocity": [3] (body, m/s), "angular_velocity": [3] (body, rad/s),
                  "mass_position": [3] (body, m), "mass_velocity": [3] (body, m/s),
                  "engine_volume": dV (m^3, the buoyancy engine's volume change, within its
                                   volume_range; 0 without an engine),
                  "masses": {body name: {"joints": [k] (m or rad), "joint_velocities": [k]
                             (m/s or rad/s)}} (a vehicle with a mechanism only: its internal
                             bodies' joints, in model order; bodies not named start at 0)},
      "t_final": seconds, "dt": seconds (the fixed-step models' step),
      "output_interval": null | seconds (the spacing of the output samples; null: dt; a whole
                         multiple of dt that divides t_final),
      "environment": {"current": [3] (uniform current, world frame, m/s; [0, 0, 0]),
                      "density_profile": null (constant vehicle.fluid_density) |
                          [[depth, density], ...] (m, kg/m^3; depth = -z, the sea surface is
                          z = 0; 2 to 256 rows, depths strictly increasing; linear between
                          rows, the end densities held beyond them and above the surface)}
    }

"model" may also be the path of a vehicle folder ``<dir>/<name>/`` holding ``<name>.xml`` (or of
an .xml file), relative to the scenario file's folder. A model without today's fixed names (body
``mass`` on slides ``mass_x/y/z``, motors ``u_x/y/z``), when the scenario leaves ``vehicle`` out,
is read by its mechanism (docs/model.md, "Internal mechanisms in MJCF"): its MJCF carries its
physics (the Scenario's ``vehicle`` is the MJCF's one-mass summary, mechanism.vehicle_params),
``initial.masses`` and ``controller.setpoints`` replace ``initial.mass_position``/
``mass_velocity`` and the mass laws (``controller.type`` is "none"), and the unknown names are
refused naming the field.

The density profile and the compressibility change the buoyancy only (the hull's and the
engine's, docs/hydrodynamics.md, "The water column"); the added inertia, lift/drag and a neutral
hull_mass keep vehicle.fluid_density.

Every number must be a JSON number (not a string such as "1.5", not true/false). The initial
mass must lie strictly inside the hull ellipsoid, sum ((r - c)_i / a_i)^2 < 1 (c: hull_centre; a
mass on the surface is refused), and inside the MuJoCo model's slide ranges (``slide_ranges_of``:
the box c +- a_i / sqrt(3), ``VehicleParams.slider_box``, for models/movingmass; another model's
MJCF travel within that box, models/slocum's +-2.159 cm battery), or MuJoCo would start with its
limits violated.

Limits: t_final / dt <= MAX_STEPS (1e7) physics steps, and t_final / output_interval + 1 <=
MAX_SAMPLES (1e6) output samples. Memory is kept per output sample, not per step: measured peak
1.45 KB a sample for MuJoCo, 0.64 KB for the reference (docs/reliability.md), so a run needs at
most ~1.6 GB (1e6 samples plus the ~115 MB interpreter) whatever its number of steps.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from movingmass._json import check_object, read_json_file
from movingmass.control.laws import DOWN_QUATERNION, volume_servo
from movingmass.control.registry import CONTROLLERS, build_controller
from movingmass._paths import data_dir, model_names
from movingmass.errors import short
from movingmass.params import VehicleParams, _positive, _vector
from movingmass.reference.equations import state_to_case1
from movingmass.reference.step_limit import largest_stable_step
from movingmass.state import State

__all__ = ["Scenario", "ControllerSpec", "default_scenario", "load_scenario", "parse_scenario",
           "CONTROLLER_TYPES", "DEFAULT_SPEED", "DEFAULT_GAMMA", "MAX_STEPS", "MAX_SAMPLES"]

CONTROLLER_TYPES = tuple(CONTROLLERS)  # the laws a scenario can name (movingmass.control.registry)
# Section 5 example: descent at 0.5 m/s (a typical glider speed) with the mass 0.3 m below the
# centre of buoyancy, about twice Theorem 5.1's gamma_crit = 0.154 m (docs/model.md).
DEFAULT_SPEED = 0.5
DEFAULT_GAMMA = 0.3
DEFAULT_K12 = 1500.0  # N/m, about 2.2x Theorem 5.1's k_crit = 673 N/m
MAX_STEPS = 10_000_000  # t_final / dt: a run of hours (and its arrays) is a typo, not a scenario
# Output samples kept in memory: measured peak 1.45 KB each (MuJoCo; 0.64 KB the reference) over
# 1e5 samples (docs/reliability.md), so 1e6 samples is ~1.6 GB with the interpreter: within a
# 4 GB CI machine. A longer run at fine dt keeps fewer samples with output_interval.
MAX_SAMPLES = 1_000_000


@dataclasses.dataclass(frozen=True, eq=False)
class ControllerSpec:
    """Controller of a scenario: type, K (3,) [N/m], D (3,) [N s/m], the buoyancy engine's
    pump_rate schedule: ((t_0, rate_0), (t_1, rate_1), ...) [s, m^3/s], linear between the
    breakpoints, rate_0 before t_0 and the last rate after the last (empty: no pumping), and the
    "hold" servo's setpoint (3,) [m] and feedforward (3,) [N] (:func:`movingmass.control.laws.hold_mass`)."""

    type: str = "potential_shaping"
    K: tuple = (0.0, 0.0, 0.0)
    D: tuple = (0.0, 0.0, 0.0)
    pump_rate: tuple = ()
    setpoint: tuple = (0.0, 0.0, 0.0)
    feedforward: tuple = (0.0, 0.0, 0.0)
    # Recorded schedules (a replay of real data, docs/model.md "Schedules"): the "hold" servo's
    # set-point ((t, x, y, z), ...) [s, m] and the engine's volume ((t, dV), ...) [s, m^3], both
    # linear between rows and held outside them; empty: none. pump_max_rate: the engine's
    # max_rate [m^3/s], the servo's bound (set by parse_scenario).
    setpoint_schedule: tuple = ()
    engine_volume_schedule: tuple = ()
    pump_max_rate: float = 0.0
    # A mechanism's actuators by name (scenario.controller.setpoints, Mechanism.setpoint_table).
    setpoints: dict = dataclasses.field(default_factory=dict)

    def build(self):
        """The control callable u(t, State) -> (3,) [N] (:func:`movingmass.control.build_controller`)."""
        return build_controller(self.type, self.K, self.D, self.setpoint, self.feedforward,
                                self.setpoint_schedule)

    def build_pump(self):
        """The pump callable rate(t, State) -> [m^3/s], or None without a schedule."""
        if self.engine_volume_schedule:
            return volume_servo(self.engine_volume_schedule, self.pump_max_rate)
        if not self.pump_rate:
            return None
        times, rates = (np.array(col, dtype=float) for col in zip(*self.pump_rate))

        def pump(t, state):
            return np.interp(t, times, rates)

        return pump

    def to_dict(self) -> dict:
        out = {"type": self.type, "K": list(self.K), "D": list(self.D),
               "pump_rate": [list(bp) for bp in self.pump_rate], "setpoint": list(self.setpoint),
               "feedforward": list(self.feedforward)}
        # The schedules only where given: every other scenario's JSON stays as it was.
        if self.setpoint_schedule:
            out["setpoint_schedule"] = [list(r) for r in self.setpoint_schedule]
        if self.engine_volume_schedule:
            out["engine_volume_schedule"] = [list(r) for r in self.engine_volume_schedule]
        if self.setpoints:
            out["setpoints"] = _plain(self.setpoints)
        return out


@dataclasses.dataclass(frozen=True, eq=False)
class Scenario:
    """A complete run: vehicle, controller, initial State, horizon t_final [s], step dt [s]."""

    vehicle: VehicleParams
    controller: ControllerSpec
    initial: State
    t_final: float
    dt: float
    name: str = "scenario"
    output_interval: float | None = None
    current: np.ndarray = (0.0, 0.0, 0.0)
    model: str = "movingmass"
    # initial.masses of a vehicle read by its mechanism ({} for today's one-mass vehicles).
    masses: dict = dataclasses.field(default_factory=dict)
    # True when the MJCF carries the vehicle (a model without the fixed names and no scenario
    # vehicle: docs/model.md "Internal mechanisms in MJCF"); vehicle is then its summary.
    mechanism: bool = False
    # (3, 2) [m] the MuJoCo model's slide ranges for today's layout (slide_ranges_of: the MJCF's
    # travel within the hull box); None: vehicle.slider_box.
    slides: np.ndarray | None = None

    @property
    def slide_box(self) -> np.ndarray:
        """(3, 2) [m]: where the moving mass may be, the MuJoCo model's slide ranges
        (:func:`slide_ranges_of`); for a mechanism, vehicle.slider_box (its joints are its walls)."""
        return self.vehicle.slider_box if self.slides is None else self.slides

    @property
    def output_step(self) -> float:
        """The spacing of the output samples [s] (output_interval, or dt if None)."""
        return self.dt if self.output_interval is None else self.output_interval

    @property
    def times(self) -> np.ndarray:
        """Output sample times 0, output_step, ..., t_final (a whole number of output steps)."""
        return np.arange(self.samples) * self.output_step

    @property
    def samples(self) -> int:
        """Number of output samples, t_final / output_step + 1."""
        return int(round(self.t_final / self.output_step)) + 1

    @property
    def steps(self) -> int:
        """Number of physics steps dt of the fixed-step models."""
        return int(round(self.t_final / self.dt))

    def with_(self, **changes) -> "Scenario":
        """A copy with some fields replaced (validated again)."""
        return parse_scenario({**self.to_dict(), **changes})

    def to_dict(self) -> dict:
        """The JSON-ready dictionary (every default filled in)."""
        vehicle = self.vehicle.to_dict()   # its density_profile is the scenario's environment's
        out = {
            "name": self.name,
            "model": self.model,
            "vehicle": vehicle,
            "controller": self.controller.to_dict(),
            "initial": {k: np.asarray(v).tolist() for k, v in self.initial._asdict().items()},
            "t_final": self.t_final,
            "dt": self.dt,
            # null when it is dt, so that with_(dt=...) keeps "every step" rather than failing
            "output_interval": None if self.output_step == self.dt else self.output_interval,
            "environment": {"current": np.asarray(self.current).tolist(),
                            "density_profile": vehicle.pop("density_profile")},
        }
        if self.mechanism:   # the MJCF carries the vehicle; the mass's state is its bodies'
            del out["vehicle"], out["initial"]["mass_position"], out["initial"]["mass_velocity"]
            out["initial"]["masses"] = _plain(self.masses)
        return out

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)


def _default_dict() -> dict:
    vehicle = VehicleParams()
    k3 = vehicle.moving_mass * vehicle.gravity / DEFAULT_GAMMA
    # The paper's example run: equilibrium (9) perturbed in attitude (about 6 deg about body 1),
    # rates, and the mass's position and velocity.
    tilt = math.radians(6.0)
    q_tilt = np.array([math.cos(tilt / 2), math.sin(tilt / 2), 0.0, 0.0])
    from movingmass._linalg import quat_mul
    quat = quat_mul(DOWN_QUATERNION, q_tilt)
    vehicle_dict = vehicle.to_dict()
    profile = vehicle_dict.pop("density_profile")   # environment.density_profile in a scenario
    return {
        "name": "section5",
        "model": "movingmass",
        "vehicle": vehicle_dict,
        "controller": {"type": "potential_shaping", "K": [DEFAULT_K12, DEFAULT_K12, k3],
                       "D": [0.0, 0.0, 0.0], "pump_rate": [], "setpoint": [0.0, 0.0, 0.0],
                       "feedforward": [0.0, 0.0, 0.0], "setpoint_schedule": [],
                       "engine_volume_schedule": [], "setpoints": {}},
        "initial": {"position": [0.0, 0.0, 0.0], "quaternion": quat.tolist(),
                    "velocity": [0.0, 0.0, DEFAULT_SPEED], "angular_velocity": [0.02, -0.01, 0.03],
                    "mass_position": [0.01, -0.005, DEFAULT_GAMMA], "mass_velocity": [0.0, 0.005, 0.0],
                    "engine_volume": 0.0, "masses": {}},
        "t_final": 20.0,
        "dt": 0.001,
        "output_interval": None,
        "environment": {"current": [0.0, 0.0, 0.0], "density_profile": profile},
    }


def _plain(value):
    """A JSON-ready copy of nested dicts/lists/arrays of numbers."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    return float(value) if isinstance(value, (np.floating, np.integer)) else value


# The fields whose keys are names the model gives (not a schema): taken whole by _merge.
_NAMED_FIELDS = ("scenario.initial.masses", "scenario.controller.setpoints")


def default_scenario() -> Scenario:
    """The paper's Section 5 example (stable descent, Theorem 5.1 holds with margin)."""
    return parse_scenario(_default_dict())


def _merge(defaults: dict, given: dict, where: str) -> dict:
    check_object(given, defaults, where)
    out = dict(defaults)
    for key, value in given.items():
        if isinstance(defaults[key], dict) and f"{where}.{key}" not in _NAMED_FIELDS:
            out[key] = _merge(defaults[key], value, f"{where}.{key}")
        else:
            out[key] = value
    return out


def _vec(where: str, value, shape=(3,)) -> np.ndarray:
    """Finite numbers (JSON numbers: not strings, not booleans) of ``shape``."""
    return np.array(_vector(where, value, shape))


def _time(where: str, value) -> float:
    """A positive number of seconds (VehicleParams' rule for positive numbers)."""
    return _positive(where, value)


# A current faster than 100 m/s is a unit error (the fastest ocean currents are ~3 m/s).
MAX_CURRENT = 100.0


def _model_name(value, base: Path | None = None) -> str:
    """scenario.model: the name of a folder of models/ holding <name>/<name>.xml, or the path of
    a vehicle folder <name>/ holding <name>.xml (or of an .xml file), relative to ``base`` (the
    scenario file's folder; None: the working directory); a path is returned absolute."""
    folders = model_names()
    if isinstance(value, str) and value in folders:
        return value
    if isinstance(value, str) and ("/" in value or value.endswith(".xml")):
        path = Path(value).expanduser()
        path = (path if path.is_absolute() or base is None else Path(base) / path).resolve()
        if (path.is_dir() and (path / f"{path.name}.xml").is_file()) or (path.is_file() and path.suffix == ".xml"):
            return str(path)
        raise ValueError(f"scenario.model: {str(path)!r} is neither a vehicle folder <name>/ holding "
                         f"<name>.xml nor an .xml file")
    raise ValueError(f"scenario.model must be one of the models/ folders {folders} or the path of a "
                     f"vehicle folder, got {short(value)}")


_MECHANISMS = {}   # (path, mtime) -> (MjModel, VehicleParams) or None


def _model_file(model: str) -> Path:
    """The MJCF file of scenario.model (a models/ folder's name or a path, _model_name)."""
    return Path(model) if Path(model).suffix == ".xml" else (
        Path(model) / f"{Path(model).name}.xml" if Path(model).is_absolute() else data_dir("models") / model / f"{model}.xml")


def template_slide_ranges(path) -> np.ndarray | None:
    """(3, 2) [m]: the ``range`` attributes of joints mass_x, mass_y, mass_z in the MJCF file
    ``path`` (the slides' travel as the model's author wrote it, models/slocum's battery), NaN
    for a joint without one; None when the file has no such joints or does not parse here. Read
    with ElementTree, so that a reference run imports no MuJoCo."""
    import xml.etree.ElementTree as ET
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return None
    out = np.full((3, 2), np.nan)
    found = False
    for k, name in enumerate(("mass_x", "mass_y", "mass_z")):
        joint = root.find(f".//joint[@name='{name}']")
        text = None if joint is None else joint.get("range")
        if text is not None:
            try:
                lo, hi = (float(x) for x in text.split())
            except ValueError:
                continue   # MuJoCo's compiler refuses it with its own message
            out[k], found = (lo, hi), True
    return out if found else None


def slide_ranges_of(model: str, vehicle: VehicleParams) -> np.ndarray:
    """(3, 2) [m] the slide ranges of the MuJoCo model of ``vehicle`` built on ``model``.

    The default model (models/movingmass: its hull is the scenario's) has the hull box
    c +- a_i/sqrt(3) (vehicle.slider_box). Any other model keeps the travel its MJCF gives its
    slides (the one source of that number: models/slocum's battery moves +-2.159 cm, not the
    hull's +-0.433 m), within that box; a slide without a range takes the box.
    """
    box = vehicle.slider_box
    if model == "movingmass":
        return box
    own = template_slide_ranges(_model_file(model))
    if own is None:
        return box
    own = np.where(np.isnan(own), box, own)
    return np.stack([np.maximum(own[:, 0], box[:, 0]), np.minimum(own[:, 1], box[:, 1])], axis=1)


def _mechanism_model(model: str):
    """(compiled MjModel, its one-mass VehicleParams summary) of a model read by its mechanism, or
    None for today's fixed-name layout; cached per file and modification time."""
    path = _model_file(model)
    key = (str(path), path.stat().st_mtime_ns)
    if key not in _MECHANISMS and _names_fixed_layout(path):
        _MECHANISMS[key] = None   # decided from the XML alone: the reference's runs import no MuJoCo
    if key not in _MECHANISMS:
        from movingmass.mujoco.model import compile_spec, read_template
        from movingmass.mujoco.layout import has_fixed_layout
        from movingmass.mujoco import plugin
        plugin.load()
        try:
            m = compile_spec(read_template(path))
        except ValueError as exc:
            raise ValueError(f"scenario.model: {path}: {exc}") from None
        if has_fixed_layout(m):
            _MECHANISMS[key] = None
        else:
            from movingmass.mujoco.mechanism import vehicle_params
            try:
                _MECHANISMS[key] = (m, vehicle_params(m))
            except ValueError as exc:
                raise ValueError(f"scenario.model: {path}: {exc}") from None
    return _MECHANISMS[key]


def _names_fixed_layout(path: Path) -> bool:
    """True when the MJCF file names a body ``mass`` and a joint ``mass_x`` (today's layout,
    VehicleLayout's fixed-name path; mujoco.layout.has_fixed_layout on the compiled model);
    False also when the file does not parse as XML here (the compiled model decides then)."""
    import xml.etree.ElementTree as ET
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError):
        return False   # MuJoCo's parser is more lenient ("--" in a comment): let it decide
    return (root.find(".//body[@name='mass']") is not None
            and root.find(".//joint[@name='mass_x']") is not None)


def _mechanism_fields(d: dict, given: dict, model: str, mechanism) -> tuple:
    """(VehicleParams, initial.masses, controller.setpoints, (r, r-dot) of the moving bodies'
    centre of mass) of a scenario whose model is read by its mechanism; ValueError naming the
    field for what such a scenario cannot carry or for a name the model does not have."""
    import mujoco
    from movingmass.mujoco.layout import VehicleLayout
    m, vehicle = mechanism
    where = f"scenario.model {model!r} is read by its mechanism (its MJCF carries the vehicle)"
    for key in ("mass_position", "mass_velocity"):
        if key in given.get("initial", {}):
            raise ValueError(f"scenario.initial.{key}: {where}: give its bodies' joints in "
                             f"scenario.initial.masses")
    if d["controller"]["type"] != "none":
        raise ValueError(f"scenario.controller.type: {where}: the laws {short(d['controller']['type'])} "
                         f"drive today's point mass on u_x/y/z; use 'none' and controller.setpoints")
    profile = d["environment"]["density_profile"]
    if profile is not None:   # the water's, not the vehicle's: build_model writes it into the hull
        try:
            vehicle = vehicle.with_(density_profile=profile)
        except ValueError as exc:
            raise ValueError(f"scenario.{exc}") from None
    lay = VehicleLayout(m)
    data = mujoco.MjData(m)
    masses, setpoints = d["initial"]["masses"], d["controller"]["setpoints"]
    if not isinstance(masses, dict):
        raise ValueError(f"scenario.initial.masses must be an object {{body name: {{\"joints\": "
                         f"[...], \"joint_velocities\": [...]}}}}, got {short(masses)}")
    lay.mechanism.set_bodies(data, masses, "scenario.initial.masses")
    lay.mechanism.setpoint_table(setpoints, "scenario.controller.setpoints")
    s = lay.state(data.qpos, data.qvel)
    return vehicle, _plain(masses), _plain(setpoints), (s.mass_position, s.mass_velocity)


def _pump_schedule(value, vehicle: VehicleParams) -> tuple:
    """((t, rate), ...) of scenario.controller.pump_rate: times >= 0 increasing, |rate| <=
    the engine's max_rate (MuJoCo and the reference would clip it silently otherwise)."""
    where = "scenario.controller.pump_rate"
    if not isinstance(value, list):
        raise ValueError(f"{where} must be a list of [t, rate] pairs [s, m^3/s], got {short(value)}")
    if not value:
        return ()
    if len(value) > 10_000:
        raise ValueError(f"{where} must have at most 10000 breakpoints, got {len(value)}")
    engine = vehicle.buoyancy_engine
    if engine is None:
        raise ValueError(f"{where} needs a vehicle.buoyancy_engine to pump")
    pairs = _vec(where, value, (len(value), 2))
    if np.any(pairs[:, 0] < 0) or np.any(np.diff(pairs[:, 0]) <= 0):
        raise ValueError(f"{where}: the times must be >= 0 and increasing, got {short(value)}")
    if np.any(np.abs(pairs[:, 1]) > engine.max_rate):
        raise ValueError(f"{where}: every rate must be within the engine's max_rate "
                         f"{engine.max_rate:g} m^3/s, got {short(value)}")
    return tuple((float(a), float(b)) for a, b in pairs)


MAX_SCHEDULE_ROWS = 100_000   # a day at one row a second: a replay, not a typo


def _schedule(where: str, value, width: int) -> np.ndarray:
    """Rows [t, v_1 .. v_width] with times >= 0 and strictly increasing; (n, 1 + width)."""
    if not isinstance(value, list):
        raise ValueError(f"{where} must be a list of rows [t, {width} value(s)], got {short(value)}")
    if len(value) > MAX_SCHEDULE_ROWS:
        raise ValueError(f"{where} must have at most {MAX_SCHEDULE_ROWS} rows, got {len(value)}")
    rows = _vec(where, value, (len(value), 1 + width))
    if np.any(rows[:, 0] < 0) or np.any(np.diff(rows[:, 0]) <= 0):
        k = int(np.argmax(np.diff(rows[:, 0]) <= 0)) + 1 if np.any(np.diff(rows[:, 0]) <= 0) else 0
        raise ValueError(f"{where}: the times must be >= 0 and strictly increasing (row {k}: "
                         f"t = {rows[k, 0]!r})")
    return rows


def _check_engine_volume(dv: float, vehicle: VehicleParams) -> None:
    engine = vehicle.buoyancy_engine
    if engine is None:
        if dv != 0.0:
            raise ValueError(f"scenario.initial.engine_volume is {dv!r} but the vehicle has no "
                             f"buoyancy_engine (it must be 0)")
        return
    lo, hi = engine.volume_range
    if not lo <= dv <= hi:
        raise ValueError(f"scenario.initial.engine_volume {dv!r} m^3 is outside the engine's "
                         f"volume_range [{lo:g}, {hi:g}] m^3")


def _check_mass_position(where: str, r: np.ndarray, vehicle: VehicleParams, box=None) -> None:
    """r strictly inside the hull ellipsoid and inside the MuJoCo model's slide ranges ``box``
    (3, 2) [m] (slide_ranges_of; None: the hull box)."""
    c, a = vehicle.hull_centre, vehicle.semi_axes
    # On the surface (radius exactly 1) is refused too: the mass would start touching the hull.
    radius2 = float(np.sum(((r - c) / a) ** 2))
    if not radius2 < 1.0:
        raise ValueError(f"{where} {r.tolist()} is not inside the hull "
                         f"ellipsoid (centre hull_centre {c.tolist()}, semi-axes {a.tolist()}): "
                         f"sum(((r - c)/a)^2) = {radius2:.6g}, must be < 1")
    hull_box = vehicle.slider_box
    box = hull_box if box is None else box
    if np.any(r < box[:, 0]) or np.any(r > box[:, 1]):
        what = ("slide box c +- a/sqrt(3) = {} [m] per axis (the largest box inside the hull)"
                if np.array_equal(box, hull_box) else "slide ranges {} [m] per axis (its MJCF's travel)")
        raise ValueError(f"{where} {r.tolist()} is outside the MuJoCo "
                         f"model's {what.format(np.round(box, 9).tolist())}: MuJoCo would start with "
                         f"its limits violated")


def _check_step(dt: float, vehicle: VehicleParams, controller: ControllerSpec, initial: State,
                current: np.ndarray) -> None:
    """scenario.dt within the largest stable RK4 step of the linearization at the initial state
    (movingmass.reference.step_limit; the rule is docs/reliability.md's "The step")."""
    control = controller.build()
    if np.any(current != 0):   # the equations hold in the water's frame
        from movingmass.reference.water import ground_frame_callable, to_water_frame
        initial, control = to_water_frame(initial, 0.0, current), ground_frame_callable(control, current)
    h_max, lam = largest_stable_step(vehicle.arrays(), initial, control)
    if np.isnan(h_max):
        raise ValueError("scenario.initial: the equations of motion at the initial state overflow "
                         "double precision (their linearization is not finite): the velocities, "
                         "angular velocities or gains are too large")
    if dt > h_max:
        raise ValueError(f"scenario.dt = {dt:g} s is larger than the largest stable RK4 step, "
                         f"{h_max:.3g} s, for the vehicle's fastest mode at the initial state "
                         f"(eigenvalue {lam.real:.3g}{lam.imag:+.3g}i 1/s; docs/reliability.md "
                         f"\"The step\"): set dt <= {h_max:.3g} s, or lower the gains, damping or "
                         f"speeds that make the mode fast")


def _whole(ratio: float) -> bool:
    return abs(ratio - round(ratio)) <= 1e-9 * max(1.0, ratio)


def parse_scenario(data: dict, base: Path | None = None) -> Scenario:
    """Validate a scenario dictionary (defaults filled in); ValueError names the bad field.
    ``base``: the folder a relative ``model`` path is relative to (load_scenario: the file's)."""
    defaults = _default_dict()
    check_object(data, defaults, "scenario")
    model = _model_name(data.get("model", defaults["model"]), base)
    # A scenario that gives a vehicle flies its one-mass model (models/seawing's spiral scenario:
    # the battery as a point mass, checked against the MJCF's summary); one that leaves it out on a
    # model without the fixed names flies the MJCF's mechanism.
    mechanism = None if isinstance(data, dict) and "vehicle" in data else _mechanism_model(model)
    if mechanism is not None:   # no mass laws: the mechanism's actuators are set by name
        defaults["controller"].update(type="none", K=[0.0] * 3, D=[0.0] * 3)
    d = _merge(defaults, data, "scenario")
    if mechanism is not None:
        vehicle, masses, setpoints, (r0, rdot0) = _mechanism_fields(d, data, model, mechanism)
    else:
        for key, where in (("initial", "masses"), ("controller", "setpoints")):
            if d[key][where]:
                why = ("the scenario gives a vehicle (its one-mass model): leave vehicle out to fly "
                       "the MJCF's mechanism" if "vehicle" in data else
                       f"model {model!r} is today's one-mass layout (initial.mass_position, controller.setpoint)")
                raise ValueError(f"scenario.{key}.{where} names the internal bodies of a vehicle read "
                                 f"by its mechanism; {why}")
        masses, setpoints = {}, {}
        v = d["vehicle"]
        try:
            vehicle = VehicleParams(**v, density_profile=d["environment"]["density_profile"])
        except ValueError as exc:
            raise ValueError(f"scenario.{exc}") from None
    slides = None if mechanism is not None else slide_ranges_of(model, vehicle)

    c = d["controller"]
    if not isinstance(c["type"], str) or c["type"] not in CONTROLLER_TYPES:
        raise ValueError(f"scenario.controller.type must be one of {CONTROLLER_TYPES}, got {short(c['type'])}")
    gains = {}
    for key, unit in (("K", "N/m"), ("D", "N s/m")):
        g = _vec(f"scenario.controller.{key}", c[key])
        # u = -K r - D r-dot: a negative spring pushes the mass out of the hull (the reference
        # model has no walls: 2 km away within 1 s at K = -1500 N/m, and DOP853 grinds to a
        # halt); negative damping pumps energy in. Neither is the paper's controller.
        if np.any(g < 0):
            raise ValueError(f"scenario.controller.{key} must be >= 0 [{unit}] per axis, got {g.tolist()}")
        gains[key] = tuple(g)
    hold = {key: _vec(f"scenario.controller.{key}", c[key]) for key in ("setpoint", "feedforward")}
    if c["type"] == "hold":
        _check_mass_position("scenario.controller.setpoint", hold["setpoint"], vehicle, slides)
    elif any(np.any(x != 0) for x in hold.values()):   # silently unused otherwise
        raise ValueError(f"scenario.controller.setpoint and feedforward are used by type 'hold' only "
                         f"(must be [0, 0, 0] for {c['type']!r}), got {hold['setpoint'].tolist()} and "
                         f"{hold['feedforward'].tolist()}")
    mech_setpoints = setpoints
    setpoints, volumes = (), ()
    if c["setpoint_schedule"]:
        where = "scenario.controller.setpoint_schedule"
        if c["type"] != "hold":
            raise ValueError(f"{where} is used by type 'hold' only, got type {c['type']!r}")
        rows = _schedule(where, c["setpoint_schedule"], 3)
        for k, row in enumerate(rows):
            _check_mass_position(f"{where}[{k}]", row[1:], vehicle, slides)
        setpoints = tuple(tuple(float(x) for x in r) for r in rows)
    if c["engine_volume_schedule"]:
        where = "scenario.controller.engine_volume_schedule"
        if vehicle.buoyancy_engine is None:
            raise ValueError(f"{where} needs a vehicle.buoyancy_engine")
        if c["pump_rate"]:
            raise ValueError(f"{where} and scenario.controller.pump_rate both drive the pump: give one")
        rows = _schedule(where, c["engine_volume_schedule"], 1)
        lo, hi = vehicle.buoyancy_engine.volume_range
        if np.any(rows[:, 1] < lo) or np.any(rows[:, 1] > hi):
            k = int(np.argmax((rows[:, 1] < lo) | (rows[:, 1] > hi)))
            raise ValueError(f"{where}[{k}]: dV = {rows[k, 1]!r} m^3 is outside the engine's volume_range "
                             f"[{lo:g}, {hi:g}] m^3")
        volumes = tuple((float(a), float(b)) for a, b in rows)
    controller = ControllerSpec(c["type"], gains["K"], gains["D"], _pump_schedule(c["pump_rate"], vehicle),
                                tuple(hold["setpoint"]), tuple(hold["feedforward"]), setpoints, volumes,
                                0.0 if vehicle.buoyancy_engine is None else vehicle.buoyancy_engine.max_rate,
                                mech_setpoints)

    i = d["initial"]
    quat = _vec("scenario.initial.quaternion", i["quaternion"], (4,))
    if abs(np.linalg.norm(quat) - 1.0) > 1e-6:
        raise ValueError(f"scenario.initial.quaternion must be a unit quaternion (w, x, y, z), "
                         f"got norm {np.linalg.norm(quat):.9g}: {short(i['quaternion'])}")
    if mechanism is None:
        mass_pos = _vec("scenario.initial.mass_position", i["mass_position"])
        _check_mass_position("scenario.initial.mass_position", mass_pos, vehicle, slides)
        mass_vel = _vec("scenario.initial.mass_velocity", i["mass_velocity"])
    else:   # the moving bodies' centre of mass at their initial joints (VehicleLayout)
        mass_pos, mass_vel = r0, rdot0
    initial = State(_vec("scenario.initial.position", i["position"]), quat / np.linalg.norm(quat),
                    _vec("scenario.initial.angular_velocity", i["angular_velocity"]),
                    _vec("scenario.initial.velocity", i["velocity"]), mass_pos, mass_vel,
                    float(_vec("scenario.initial.engine_volume", i["engine_volume"], ())))

    _check_engine_volume(initial.engine_volume, vehicle)
    current = _vec("scenario.environment.current", d["environment"]["current"])
    if np.abs(current).max() > MAX_CURRENT:
        raise ValueError(f"scenario.environment.current must be at most {MAX_CURRENT:g} m/s per "
                         f"axis, got {current.tolist()}")
    # Velocities of 1e308 are finite but their momenta are not (the reference integrates momenta).
    with np.errstate(all="ignore"):
        momenta = state_to_case1(initial, vehicle.arrays())
    if not np.all(np.isfinite(momenta)):
        raise ValueError(f"scenario.initial: the momenta of the initial state are not finite "
                         f"(velocity {short(i['velocity'])}, angular_velocity "
                         f"{short(i['angular_velocity'])}, mass_velocity {short(i['mass_velocity'])} "
                         f"are too large)")

    t_final = _time("scenario.t_final", d["t_final"])
    dt = _time("scenario.dt", d["dt"])
    steps = t_final / dt   # may overflow to inf (t_final 1e308): compare before rounding
    if not steps <= MAX_STEPS + 0.5:
        raise ValueError(f"scenario: t_final / dt = {steps:.3g} steps is more than 1e7 (MAX_STEPS)")
    if not _whole(steps):
        raise ValueError(f"scenario.t_final ({t_final}) must be a whole number of steps dt ({dt})")
    if round(steps) < 1:
        raise ValueError(f"scenario.t_final ({t_final}) must be at least one step dt ({dt})")
    interval = None
    if d["output_interval"] is not None:
        interval = _time("scenario.output_interval", d["output_interval"])
        per = interval / dt
        if not (per <= MAX_STEPS + 0.5 and _whole(per)):
            raise ValueError(f"scenario.output_interval ({interval}) must be a whole multiple of dt ({dt})")
        if round(per) < 1:   # 1e-300 "is" zero steps of dt
            raise ValueError(f"scenario.output_interval ({interval}) must be at least dt ({dt})")
        if not _whole(t_final / interval):
            raise ValueError(f"scenario.output_interval ({interval}) must divide t_final ({t_final})")
        interval = round(per) * dt   # exactly on the step grid
    samples = t_final / (dt if interval is None else interval) + 1
    if not samples <= MAX_SAMPLES + 0.5:
        raise ValueError(f"scenario: {samples:.3g} output samples (t_final / output_interval + 1) is "
                         f"more than {MAX_SAMPLES:.0e} (MAX_SAMPLES, ~1.5 KB each in memory): set "
                         f"scenario.output_interval to at least {t_final / (MAX_SAMPLES - 1):.3g} s")
    if mechanism is None:
        # The rule linearizes the one-mass equations; a mechanism's servos and springs are not in
        # them (its MuJoCo run raises on MuJoCo's warnings or a non-finite state instead).
        _check_step(dt, vehicle, controller, initial, current)
    if not isinstance(d["name"], str):
        raise ValueError(f"scenario.name must be a string, got {short(d['name'])}")
    if len(d["name"]) > 200:
        raise ValueError(f"scenario.name must be at most 200 characters, got {len(d['name'])}")
    return Scenario(vehicle, controller, initial, t_final, dt, d["name"], interval, current,
                    model, masses, mechanism is not None, slides)


def load_scenario(path) -> Scenario:
    """Read and validate a scenario JSON file."""
    path = Path(path)
    data = read_json_file(path, "scenario file")
    return parse_scenario(data, base=path.parent)
