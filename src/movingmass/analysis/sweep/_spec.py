"""SPEC.json: a base scenario, a kind of evaluation and a grid or a Monte-Carlo set of rows.

Schema (docs/sweeps.md; every field checked, unknown fields are errors)::

    {
      "base": null (the default scenario) | "path/to/scenario.json" | {inline scenario},
      "set": {"PATH": value, ...} (fixed changes to the base for every row, e.g. a shorter t_final),
      "kind": "stability" | "glide" | "mission",
      "options": {the kind's settings and fixed inputs},
      "grid": {"PATH": [values] | {"linspace": [lo, hi, n]} | {"geomspace": [lo, hi, n]}, ...}
        or
      "monte_carlo": {"n": rows, "seed": integer,
                      "parameters": {"PATH": {"uniform": [lo, hi]} | {"normal": [mean, sd]}, ...}},
      "output": null | "table.csv",
      "chunk_size": null | rows per task
    }

PATH is a scenario field ("vehicle.moving_mass", "controller.K[0]", "t_final") or an input of
the kind ("stability.gamma_over_crit", "glide.speed"). Paths in the file (base, output) are
relative to the spec file's folder. Row i of a grid is the i-th point of the cartesian product
(the last parameter varying fastest); row i of a Monte-Carlo set draws its values, in the order
the parameters are listed, from numpy's default_rng(SeedSequence(seed, spawn_key=(i,))) -- the
i-th child of SeedSequence(seed).spawn(n) -- so a row depends on the spec and its index only.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np

from movingmass._json import check_object, read_json_file
from movingmass.analysis.sweep._kinds import KINDS, kind_of
from movingmass.errors import short
from movingmass.scenario import Scenario, default_scenario, load_scenario, parse_scenario

__all__ = ["SweepSpec", "parse_spec", "load_spec", "MAX_ROWS", "DISTRIBUTIONS"]

MAX_ROWS = 1_000_000   # one table in memory (a row is ~1 KB): a larger sweep is a typo
DISTRIBUTIONS = ("uniform", "normal")
_FIELDS = ("base", "set", "kind", "options", "grid", "monte_carlo", "output", "chunk_size")
_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


@dataclasses.dataclass(frozen=True, eq=False)
class SweepSpec:
    """A parsed sweep. base: the Scenario every row starts from; kind: its evaluation; options:
    the kind's settings (defaults filled in); parameters: the swept paths in column order;
    grid: per parameter a tuple of values (or None); monte_carlo: (n, seed, ((distribution, a, b),
    ...)) (or None); output: the table's path (or None); chunk_size: rows per task (or None)."""

    base: Scenario
    kind: str
    options: dict
    parameters: tuple
    grid: tuple | None = None
    monte_carlo: tuple | None = None
    output: Path | None = None
    chunk_size: int | None = None

    @property
    def n_rows(self) -> int:
        if self.grid is not None:
            return math.prod(len(v) for v in self.grid)
        return self.monte_carlo[0]

    def inputs(self, index: int) -> dict:
        """{parameter: value} of row ``index`` (a function of the spec and the index only)."""
        if not 0 <= index < self.n_rows:
            raise IndexError(f"row {index} out of range (0 .. {self.n_rows - 1})")
        if self.grid is not None:
            where = np.unravel_index(index, [len(v) for v in self.grid])
            return {p: values[int(i)] for p, values, i in zip(self.parameters, self.grid, where)}
        n, seed, dists = self.monte_carlo
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(index,)))
        out = {}
        for p, (dist, a, b) in zip(self.parameters, dists):
            out[p] = float(rng.uniform(a, b) if dist == "uniform" else rng.normal(a, b))
        return out

    def row(self, index: int):
        """(inputs, scenario or the ValueError that refused it, the kind's options for the row)."""
        inputs = self.inputs(index)
        prefix = f"{self.kind}."
        options = dict(self.options)
        changes = {}
        for p, v in inputs.items():
            if p.startswith(prefix):
                options[p[len(prefix):]] = v
            else:
                changes[p] = v
        if not changes:
            return inputs, self.base, options
        data = self.base.to_dict()
        for p, v in changes.items():
            _assign(data, p, v)
        try:
            return inputs, parse_scenario(data), options
        except ValueError as exc:   # this row's values make no valid scenario: the row says so
            return inputs, exc, options


def _split(path: str) -> list:
    """'controller.K[0]' -> ['controller', 'K', 0]."""
    out = []
    for part in path.split("."):
        m = _SEGMENT.match(part)
        if m is None:
            raise ValueError(f"bad path segment {part!r} (want name or name[i])")
        out.append(m.group(1))
        out.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return out


def _resolve(data, path: str):
    """The container and key of ``path`` in the scenario dict; ValueError if it names nothing."""
    keys = _split(path)
    node = data
    for depth, key in enumerate(keys):
        last = depth == len(keys) - 1
        if isinstance(key, int):
            if not isinstance(node, list) or key >= len(node):
                raise ValueError(f"index [{key}] out of range (the field has "
                                 f"{len(node) if isinstance(node, list) else 'no'} elements)")
        elif not isinstance(node, dict) or key not in node:
            known = sorted(node) if isinstance(node, dict) else []
            raise ValueError(f"no scenario field {key!r}" + (f"; known: {known}" if known else ""))
        if last:
            return node, key
        node = node[key]


def _assign(data: dict, path: str, value) -> None:
    node, key = _resolve(data, path)
    node[key] = value


def _number(where: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where} must be a finite number, got {short(value)}")
    try:
        finite = math.isfinite(value)
    except OverflowError:   # a JSON integer of 400 digits: math.isfinite raised, unnamed
        raise ValueError(f"{where} must be a number within float range, got an integer of "
                         f"{len(str(abs(value)))} digits") from None
    if not finite:
        raise ValueError(f"{where} must be a finite number, got {short(value)}")
    return value


def _check_path(where: str, path, base: dict, kind) -> None:
    if not isinstance(path, str) or not path:
        raise ValueError(f"{where}: a parameter must be a path string, got {short(path)}")
    prefix, _, name = path.partition(".")
    if prefix in KINDS:
        if prefix != kind.name:
            raise ValueError(f"{where}.{path}: an input of kind {prefix!r}, but the spec's kind is {kind.name!r}")
        if name not in kind.inputs:
            raise ValueError(f"{where}.{path}: kind {kind.name!r} has no numeric input {name!r}; "
                             f"known: {sorted(kind.inputs)}")
        return
    try:
        node, key = _resolve(base, path)
    except ValueError as exc:
        raise ValueError(f"{where}.{path}: {exc}") from None
    if isinstance(node[key], (dict, list, str, bool)):
        raise ValueError(f"{where}.{path}: the scenario field is not a number "
                         f"(it holds {short(node[key])}); name one element, e.g. {path}[0]")


def _values(where: str, given) -> tuple:
    if isinstance(given, dict):
        if len(given) != 1 or next(iter(given)) not in ("linspace", "geomspace"):
            raise ValueError(f"{where} must be a list of numbers, {{\"linspace\": [lo, hi, n]}} or "
                             f"{{\"geomspace\": [lo, hi, n]}}, got {short(given)}")
        (name, args), = given.items()
        if not isinstance(args, list) or len(args) != 3:
            raise ValueError(f"{where}.{name} must be [lo, hi, n], got {short(args)}")
        lo, hi = (_number(f"{where}.{name}", a) for a in args[:2])
        n = args[2]
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_ROWS:
            raise ValueError(f"{where}.{name}: n must be an integer in [1, {MAX_ROWS}], got {short(n)}")
        if name == "geomspace" and not (lo > 0 and hi > 0):
            raise ValueError(f"{where}.geomspace needs lo, hi > 0, got {lo}, {hi}")
        space = np.linspace if name == "linspace" else np.geomspace
        return tuple(float(x) for x in space(lo, hi, n))
    if not isinstance(given, list) or not given:
        raise ValueError(f"{where} must be a non-empty list of numbers (or linspace/geomspace), got {short(given)}")
    return tuple(_number(f"{where}[{i}]", v) for i, v in enumerate(given))


def _distribution(where: str, given) -> tuple:
    if not isinstance(given, dict) or len(given) != 1 or next(iter(given)) not in DISTRIBUTIONS:
        raise ValueError(f"{where} must be {{\"uniform\": [lo, hi]}} or {{\"normal\": [mean, sd]}}, got {short(given)}")
    (dist, args), = given.items()
    if not isinstance(args, list) or len(args) != 2:
        raise ValueError(f"{where}.{dist} must be two numbers, got {short(args)}")
    a, b = (float(_number(f"{where}.{dist}", v)) for v in args)
    if dist == "uniform" and not a < b:
        raise ValueError(f"{where}.uniform needs lo < hi, got [{a}, {b}]")
    if dist == "normal" and not b > 0:
        raise ValueError(f"{where}.normal needs sd > 0, got {b}")
    return dist, a, b


def _count(where: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise ValueError(f"{where} must be an integer in [{lo}, {hi}], got {short(value)}")
    return value


def _base(value, root: Path) -> Scenario:
    if value is None:
        return default_scenario()
    if isinstance(value, str):
        return load_scenario(root / value)
    if isinstance(value, dict):
        return parse_scenario(value)
    raise ValueError(f"spec.base must be null, a scenario file path or a scenario object, got {short(value)}")


def _with_set(scenario: Scenario, changes) -> Scenario:
    """The base with spec.set's fixed changes (checked like a scenario: ValueError names the field)."""
    if changes is None:
        return scenario
    if not isinstance(changes, dict):
        raise ValueError(f"spec.set must be an object {{path: value}}, got {short(changes)}")
    data = scenario.to_dict()
    for path, value in changes.items():
        if not isinstance(path, str) or path.partition(".")[0] in KINDS:
            raise ValueError(f"spec.set.{path}: only scenario fields can be set (a kind's inputs go in options)")
        try:
            _assign(data, path, value)
        except ValueError as exc:
            raise ValueError(f"spec.set.{path}: {exc}") from None
    return parse_scenario(data)


def parse_spec(data, root=".", base: Scenario | None = None) -> SweepSpec:
    """Validate a spec dictionary; ValueError names the bad field (``spec.grid.X``, ...).

    root: the folder relative paths are taken from (the spec file's); base: a Scenario object to
    use instead of data["base"] (for callers holding one, such as the stability map).
    """
    check_object(data, _FIELDS, "spec")
    root = Path(root)
    kind_name = data.get("kind")
    if kind_name not in KINDS:
        raise ValueError(f"spec.kind must be one of {KINDS}, got {short(kind_name)}")
    kind = kind_of(kind_name)
    options = kind.check_options(data.get("options", {}) or {})
    scenario = _with_set(base if base is not None else _base(data.get("base"), root), data.get("set"))
    grid, mc = data.get("grid"), data.get("monte_carlo")
    if (grid is None) == (mc is None):
        raise ValueError("spec: give exactly one of grid and monte_carlo")
    base_dict = scenario.to_dict()
    if grid is not None:
        if not isinstance(grid, dict) or not grid:
            raise ValueError(f"spec.grid must be an object {{path: values}} with at least one path, got {short(grid)}")
        for p in grid:
            _check_path("spec.grid", p, base_dict, kind)
        values = tuple(_values(f"spec.grid.{p}", v) for p, v in grid.items())
        n = math.prod(len(v) for v in values)
        if n > MAX_ROWS:
            raise ValueError(f"spec.grid has {n} rows, more than {MAX_ROWS} (MAX_ROWS)")
        parameters, mc_parsed = tuple(grid), None
    else:
        check_object(mc, ("n", "seed", "parameters"), "spec.monte_carlo")
        n = _count("spec.monte_carlo.n", mc.get("n"), 1, MAX_ROWS)
        seed = _count("spec.monte_carlo.seed", mc.get("seed"), 0, 2 ** 63 - 1)
        params = mc.get("parameters")
        if not isinstance(params, dict) or not params:
            raise ValueError(f"spec.monte_carlo.parameters must be an object {{path: distribution}}, got {short(params)}")
        for p in params:
            _check_path("spec.monte_carlo.parameters", p, base_dict, kind)
        dists = tuple(_distribution(f"spec.monte_carlo.parameters.{p}", v) for p, v in params.items())
        parameters, values, mc_parsed = tuple(params), None, (n, seed, dists)
    output = data.get("output")
    if output is not None:
        if not isinstance(output, str) or not output:
            raise ValueError(f"spec.output must be a file path, got {short(output)}")
        output = root / output
    kind.check_swept(options, tuple(p[len(kind_name) + 1:] for p in parameters
                                    if p.startswith(kind_name + ".")))
    chunk = data.get("chunk_size")
    if chunk is not None:
        chunk = _count("spec.chunk_size", chunk, 1, MAX_ROWS)
    return SweepSpec(scenario, kind_name, options, parameters, values, mc_parsed, output, chunk)


def load_spec(path) -> SweepSpec:
    """Read and validate SPEC.json (relative paths in it are taken from its folder)."""
    path = Path(path)
    data = read_json_file(path, "sweep spec")
    return parse_spec(data, root=path.parent)
