"""The control/ package: the registry builds the laws a scenario names, the old module name
still answers, and the low part of control/ imports nothing above it (docs/architecture.md)."""

import ast
from pathlib import Path

import numpy as np
import pytest

import movingmass.control as control
from movingmass.control import laws, registry
from movingmass.scenario import CONTROLLER_TYPES, default_scenario
from movingmass.state import State

CONTROL_DIR = Path(control.__file__).parent


def _state(r, rdot):
    return State(position=np.zeros(3), quaternion=np.array([1.0, 0, 0, 0]), angular_velocity=np.zeros(3),
                 velocity=np.zeros(3), mass_position=np.asarray(r, float), mass_velocity=np.asarray(rdot, float))


def test_scenario_names_are_the_registry():
    assert CONTROLLER_TYPES == tuple(registry.CONTROLLERS)
    assert set(CONTROLLER_TYPES) == {"potential_shaping", "damped_potential_shaping", "hold", "none"}


@pytest.mark.parametrize("name", sorted(registry.CONTROLLERS))
def test_registry_builds_the_law(name):
    # Each name's law, evaluated by hand from its definition in docs/model.md (u = u_ff - K (r -
    # r_set) - D r-dot with the fields the law uses), on a state where every term is nonzero.
    K, D, r_set, u_ff = np.array([1.0, 2, 3]), np.array([0.5, 0.25, 4]), np.array([0.1, -0.2, 0.3]), np.array([7.0, 8, 9])
    r, rdot = np.array([0.3, 0.1, -0.2]), np.array([-1.0, 2, 0.5])
    expected = {"none": np.zeros(3), "potential_shaping": -K * r, "damped_potential_shaping": -K * r - D * rdot,
                "hold": u_ff - K * (r - r_set) - D * rdot}[name]
    u = registry.build_controller(name, K, D, r_set, u_ff)(0.0, _state(r, rdot))
    np.testing.assert_array_equal(u, expected)


def test_scenario_builds_through_the_registry():
    sc = default_scenario()
    s = sc.initial
    np.testing.assert_array_equal(sc.controller.build()(0.0, s), -np.asarray(sc.controller.K) * s.mass_position)


def test_unknown_name_is_refused():
    with pytest.raises(ValueError, match="controller.type must be one of"):
        registry.build_controller("pid")


def test_old_module_name_is_the_same_code():
    import movingmass.glide_control as old
    from movingmass.control import glide
    for name in glide.__all__:
        assert getattr(old, name) is getattr(glide, name)
    assert control.GlideLQR is glide.GlideLQR


def _imports(path: Path) -> set[str]:
    """The movingmass modules ``path`` imports when it is imported (its top-level statements; a
    function's own imports, such as control/__init__.py's lazy glide regulators, run later)."""
    out = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {m for m in out if m.startswith("movingmass")}


@pytest.mark.parametrize("module", ["__init__.py", "laws.py", "registry.py"])
def test_low_control_imports_only_below_it(module):
    # The rows below control/ in docs/architecture.md: params, state and the private helpers.
    allowed = {"movingmass.params", "movingmass.state", "movingmass._linalg", "movingmass.control.laws",
               "movingmass.control.registry"}
    assert _imports(CONTROL_DIR / module) <= allowed
