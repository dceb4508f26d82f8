"""The one simulation entry point: a Scenario through either model, with the backend it used.

    >>> import movingmass
    >>> run = movingmass.simulate(movingmass.default_scenario(), model="mujoco")
    >>> run.backend, run.t.shape, run.states.position.shape
    ('plugin', (20001,), (20001, 3))
"""

from __future__ import annotations

import dataclasses

import numpy as np

from movingmass._progress import Progress
from movingmass.scenario import Scenario
from movingmass.state import State

__all__ = ["MODELS", "Trajectory", "simulate", "check_mass_in_box"]

MODELS = ("reference", "mujoco")


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectory:
    """A simulated run: sample times t (T,) [s], states (State of (T, ...) arrays), the model
    ("reference" or "mujoco"), the backend that computed it ("DOP853" for the reference; "plugin",
    "callback" or "mujoco_fluid" for MuJoCo), the scenario, and for a vehicle read by its
    mechanism ``internal``: one array (T, ...) per internal body by its name
    (``internal/<name>/position``, ..., VehicleLayout.internal; {} for today's vehicles)."""

    t: np.ndarray
    states: State
    model: str
    backend: str
    scenario: Scenario
    internal: dict = dataclasses.field(default_factory=dict)


def simulate(scenario: Scenario, model: str = "reference", hydro: str = "auto",
             progress: Progress | None = None, **options) -> Trajectory:
    """Run ``scenario`` with ``model`` and return its Trajectory at ``scenario.times``.

    model: "reference" (DOP853 at 1e-12 on the paper's equations (1)-(2)) or "mujoco" (the
    MuJoCo model, RK4 at scenario.dt, controllers at every integrator stage); hydro: MuJoCo's
    backend ("auto": the native plugin if it loads, else the Python callback; "plugin",
    "callback", "mujoco_fluid"); progress: a tqdm-compatible meter, counted in output samples
    (reference) or physics steps (MuJoCo); options: passed to
    :func:`movingmass.mujoco.simulate.simulate_mujoco` (integrator, control_mode, ...).

    Raises ValueError for a bad model or option; :class:`movingmass.errors.SimulationDiverged`
    where the moving mass reaches the hull's wall (:func:`check_mass_in_box`; ``at_wall="ignore"``
    returns such a run); the models' own errors otherwise. A scenario whose model is read by its
    mechanism has no wall check (its joints' limits are MuJoCo's walls); its reference is the
    several-mass one (movingmass.mechanism_reference: servo-held bodies at their set-points).
    """
    at_wall = options.pop("at_wall", "raise")
    if at_wall not in ("raise", "ignore"):
        raise ValueError(f"at_wall must be 'raise' or 'ignore', got {at_wall!r}")
    run = _simulate(scenario, model, hydro, progress, **options)
    if at_wall == "raise" and not scenario.mechanism:
        check_mass_in_box(run)
    return run


def check_mass_in_box(run: Trajectory) -> None:
    """SimulationDiverged if the moving mass is outside the MuJoCo model's slide ranges
    (Scenario.slide_box: the box c +- a/sqrt(3), or a model's own travel within it) at any sample.

    That box is where the two models part: the reference has no walls, MuJoCo's slide limits
    stop the mass. Up to it they agree (to 1e-13..1e-6 m in the runs of docs/reliability.md,
    "Where the models part"); past it they differed by 4e-3 m to 12 m within 0.05 s with exit 0.
    Checked at the output samples (a touch between two samples goes unseen).
    """
    from movingmass.errors import SimulationDiverged
    box = run.scenario.slide_box
    r = run.states.mass_position
    outside = np.any((r < box[:, 0]) | (r > box[:, 1]), axis=-1)
    if np.any(outside):
        k = int(np.argmax(outside))
        raise SimulationDiverged(
            f"the moving mass reached the hull's wall (the slide ranges {np.round(box, 6).tolist()} m "
            f"of MuJoCo's limits) at t = {run.t[k]:.6g} s, at {np.round(r[k], 6).tolist()} m ({model_name(run)}): "
            f"past it the reference (no walls) and MuJoCo (slide limits) are different models; "
            f"lower the speeds, rates or gains that throw the mass, or shorten t_final")


def model_name(run: Trajectory) -> str:
    return run.model if run.model == "reference" else f"{run.model}, {run.backend}"


def _may_carry_surfaces(model: str) -> bool:
    """Whether the MJCF of template ``model`` may carry a control surface: False only for a
    models/ folder whose text names neither the surface plugin nor the callback's surface text
    and includes no file, so that such a vehicle's reference runs without importing MuJoCo."""
    from movingmass._paths import data_dir, model_names
    if model not in model_names():
        return True
    text = (data_dir("models") / model / f"{model}.xml").read_text()
    return any(key in text for key in ("movingmass.surface", "movingmass_surface:", "<include"))


def _with_model_surfaces(scenario: Scenario) -> Scenario:
    """``scenario`` with the surfaces of its model's MJCF that its vehicle does not list, held
    straight: MuJoCo flies them (a hinged one held straight by its servo at ctrl 0), so the
    one-mass reference must too (movingmass.mujoco.mechanism.with_model_surfaces; it refuses a
    surface MuJoCo would not hold straight, ValueError naming it)."""
    if not _may_carry_surfaces(scenario.model):
        return scenario
    from movingmass.mujoco.mechanism import with_model_surfaces
    vehicle, added = with_model_surfaces(scenario.vehicle, scenario.model)
    if not added:
        return scenario
    return scenario.with_(vehicle={**scenario.to_dict()["vehicle"],
                                   "surfaces": [sf.to_dict() for sf in vehicle.surfaces]})


def _simulate(scenario: Scenario, model: str, hydro: str, progress, **options) -> Trajectory:
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    if model == "reference":
        if hydro not in ("auto", None) or options:
            raise ValueError("the reference model takes no hydro backend or MuJoCo options")
    if model == "reference" and scenario.mechanism:   # the several-mass reference of its MJCF
        if scenario.vehicle.density_profile is not None:   # MuJoCo's plugin and callback carry it
            raise ValueError("scenario.environment.density_profile: the several-mass reference has no "
                             "water column yet (use --model mujoco)")
        from movingmass.mechanism_reference import simulate_mechanism_reference
        from movingmass.scenario import _mechanism_model
        states, internal = simulate_mechanism_reference(scenario, _mechanism_model(scenario.model)[0])
        return Trajectory(scenario.times, states, model, "DOP853", scenario, internal)
    if model == "reference":
        from movingmass.reference.run import simulate_reference
        states = simulate_reference(_with_model_surfaces(scenario), progress=progress)
        return Trajectory(scenario.times, states, model, "DOP853", scenario)
    from movingmass.mujoco.plugin import default_backend
    from movingmass.mujoco.simulate import simulate_mujoco_run
    backend = default_backend() if hydro == "auto" else hydro
    if scenario.mechanism:
        options = {"masses": scenario.masses, "setpoints": scenario.controller.setpoints, **options}
    run = simulate_mujoco_run(scenario.vehicle, scenario.initial, scenario.times,
                              scenario.controller.build(), pump=scenario.controller.build_pump(),
                              current=scenario.current, template=scenario.model, dt=scenario.dt, hydro=backend,
                              progress=progress, **options)
    return Trajectory(scenario.times, run.states, model, backend, scenario, run.internal())
