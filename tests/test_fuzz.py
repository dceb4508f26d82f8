"""Fuzzing the two inputs a user writes: scenario JSON and the plugin's MJCF config.

Scenario JSON: mutations of a valid scenario (wrong types, huge/tiny/non-finite numbers,
booleans, numeric strings, deep nesting, missing and unknown keys, wrong shapes) run through
``movingmass simulate`` with a 0.02 s horizon: the reference model in-process (pure Python: no
crash possible), the MuJoCo model in a subprocess per case (a crash is a failed case, not a
dead test run). Plugin configs: attribute strings (mjplugin/README.md's table) in a small MJCF,
compiled and stepped in a subprocess per case.

Asserted for every case: exit 0 with finite output, or exit 2/3 with one line of ours naming a
field, never a traceback, never a signal, never a leftover file; an input that is plainly
invalid (a boolean or a string for a number, a non-finite number, a wrong shape, an unknown
key) is never accepted (exit 0 would be a silently wrong run).

Bounded for CI (well under a minute on 2 cores); MOVINGMASS_FUZZ_EXAMPLES=N runs N cases per
test instead (docs/reliability.md: the long run and its counts), and MOVINGMASS_FUZZ_LOG=FILE
appends one JSON line per case (suite, exit status) for counting.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from movingmass.cli import main
from movingmass.scenario import default_scenario

ROOT = Path(__file__).resolve().parents[1]
N = int(os.environ.get("MOVINGMASS_FUZZ_EXAMPLES", "0"))
LOG = os.environ.get("MOVINGMASS_FUZZ_LOG")
DEEP = "__DEEP__"   # replaced by 100000-deep nesting in the JSON text (json.dumps would recurse)


def _settings(default: int):
    return settings(max_examples=N or default, deadline=None, derandomize=not N,
                    suppress_health_check=list(HealthCheck), database=None)


def _log(suite: str, rc: int, message: str) -> None:
    if LOG:
        with open(LOG, "a") as f:
            f.write(json.dumps({"suite": suite, "rc": rc, "message": message[:300]}) + "\n")


# ----- scenario mutations --------------------------------------------------------------------
BASE = default_scenario().with_(t_final=0.02).to_dict()


def _leaves(d, prefix=()):
    for k, v in d.items():
        yield prefix + (k,)
        if isinstance(v, dict):
            yield from _leaves(v, prefix + (k,))
        elif isinstance(v, list):
            for i, item in enumerate(v):
                yield prefix + (k, i)
                if isinstance(item, list):
                    for j in range(len(item)):
                        yield prefix + (k, i, j)


PATHS = sorted(set(_leaves(BASE)), key=str)
FIELDS = {str(p[-1]) for p in PATHS if isinstance(p[-1], str)} | {"scenario", "JSON", "nested"}

# (value, plainly invalid?) -- None is valid for hull_inertia/added_inertia/output_interval only
BAD = [(float("nan"), True), (float("inf"), True), (-float("inf"), True), (True, True), (False, True),
       ("1.5", True), ("true", True), ("", True), ({}, True), ([], True), (DEEP, True),
       ([1.0] * 7, True), ([[1.0, 2.0]], True), ([0.1] * 100_000, True)]
NUMBERS = [1e308, -1e308, 1e-160, -1e-160, 0, -1, 10**400, 1e300, 2**63, 1e-300, 0.5, 7]


@st.composite
def mutations(draw):
    """(scenario dict or JSON text, plainly invalid?)."""
    data = copy.deepcopy(BASE)
    kind = draw(st.sampled_from(["replace", "replace", "replace", "number", "delete", "unknown",
                                 "top"]))
    if kind == "top":
        value, _ = draw(st.sampled_from(BAD + [([1, 2], True), ("x", True), (None, True)]))
        return value, value != {}   # {} is every default: the 20 s Section 5 example, valid
    path = draw(st.sampled_from(PATHS))
    parent = data
    for key in path[:-1]:
        parent = parent[key]
    last = path[-1]
    if kind == "delete":
        if isinstance(parent, dict):
            del parent[last]        # a missing key takes its default: valid
            return data, False
        parent.pop(last)            # a vector one element short
        return data, True
    if kind == "unknown":
        target = parent if isinstance(parent, dict) else data
        target[draw(st.sampled_from(["typo", "K ", "T_final", "semi_axis"]))] = 1.0
        return data, True
    if kind == "number":
        # The horizon draws from the fixed list only: a random float such as 900 s is a valid
        # but minutes-long run (the budgets bound it; a CI fuzz should not wait for it).
        value = draw(st.sampled_from(NUMBERS) if path[0] == "t_final" else
                     st.one_of(st.sampled_from(NUMBERS), st.floats(allow_nan=False, allow_infinity=False),
                               st.integers(-10**30, 10**30)))
        orig = parent[last]
        # A number where a vector, an object or a string belongs is a wrong type; where null
        # belongs it is one for the matrices, a valid choice for output_interval.
        invalid = isinstance(orig, (list, dict, str)) or (orig is None and last != "output_interval")
        parent[last] = value
        return data, invalid
    value, invalid = draw(st.sampled_from(BAD))
    if isinstance(parent[last], dict) and value == {}:
        invalid = False             # an empty object: every default of that part
    if last == "name" and isinstance(value, str):
        invalid = False             # any short string is a name
    parent[last] = value
    return data, invalid


def _text(data) -> str:
    text = json.dumps(data)
    return text.replace(json.dumps(DEEP), "[" * 100_000 + "]" * 100_000)


def _check(suite: str, rc: int, err: str, out: Path, folder: Path, scenario: Path, invalid: bool):
    ours = [ln for ln in err.strip().splitlines() if ln.strip() and not ln.startswith("WARNING: ")]
    _log(suite, rc, ours[0] if ours else "")
    assert "Traceback" not in err, err
    assert rc in (0, 2, 3), (rc, err)        # never a signal (negative) or a traceback (1)
    if rc == 0:
        assert not invalid, f"plainly invalid input accepted: {scenario.read_text()[:300]}"
        data = np.load(out)
        for name in data.files:
            if name != "scenario":
                assert np.all(np.isfinite(data[name])), name
        assert sorted(p.name for p in folder.iterdir()) == sorted([scenario.name, out.name])
        return
    assert len(ours) == 1, err
    assert ours[0].startswith("movingmass simulate: "), ours[0]
    if rc == 2:
        assert any(f in ours[0] for f in FIELDS), ours[0]
    else:
        assert "simulation diverged" in ours[0], ours[0]
    assert sorted(p.name for p in folder.iterdir()) == [scenario.name]   # no partial output


@_settings(60)
@given(mutations())
def test_scenario_fuzz_reference(case):
    data, invalid = case
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        scen, out = folder / "s.json", folder / "o.npz"
        scen.write_text(_text(data))
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main(["simulate", "--model", "reference", "--scenario", str(scen), "--out", str(out)])
        _check("scenario/reference", rc, err.getvalue(), out, folder, scen, invalid)


def _subprocess(args, stdin=None, timeout=120):
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "MUJOCO_GL": "egl"}
    p = subprocess.run(args, input=stdin, capture_output=True, text=True, timeout=timeout, env=env)
    return p.returncode, p.stderr


@pytest.mark.slow
@_settings(10)
@given(mutations())
def test_scenario_fuzz_mujoco(case):
    data, invalid = case
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        scen, out = folder / "s.json", folder / "o.npz"
        scen.write_text(_text(data))
        rc, err = _subprocess([sys.executable, "-m", "movingmass", "simulate", "--model", "mujoco",
                               "--scenario", str(scen), "--out", str(out)])
        _check("scenario/mujoco", rc, err, out, folder, scen, invalid)


# ----- plugin config strings -----------------------------------------------------------------
# Compile the MJCF from stdin, step it 20 times: exit 2 (refused, first line of the message),
# 3 (a MuJoCo warning or a non-finite state), 0 (finite). A crash shows as a negative status.
CHILD = r"""
import sys
import numpy as np
import pytest
import mujoco
import movingmass  # registers the plugin
try:
    m = mujoco.MjModel.from_xml_string(sys.stdin.read())
except ValueError as exc:
    # MuJoCo's lines: a generic one ("plugin->init failed"), the plugin's or the parser's own
    # message, the element: one line of all of them.
    lines = [ln for ln in str(exc).strip().splitlines() if ln.strip()] or ["ValueError"]
    print(" | ".join(dict.fromkeys(lines))[:1000], file=sys.stderr)
    sys.exit(2)
d = mujoco.MjData(m)
for _ in range(20):
    mujoco.mj_step(m, d)
ok = not d.warning.number.any() and all(np.all(np.isfinite(x)) for x in (d.qpos, d.qvel, d.qacc))
sys.exit(0 if ok else 3)
"""
ATTRIBUTES = ("density", "volume", "centre", "added_inertia")


def _tokens():
    good = st.floats(0.01, 100.0).map(repr)
    bad = st.sampled_from(["nan", "inf", "-inf", "1e400", "-1", "0", "abc", "1,5", "0x10", "1e-320",
                           "--1", "1e308", ""])
    return st.one_of(good, bad)


def _c_number(word: str):
    """The number the plugin reads from the whole word, or None: plain decimal numbers only
    (C's strtod would also take hexadecimal, "0x10" = 16; the plugin refuses it, as the Python
    reader of the same attributes does)."""
    import re
    if not re.fullmatch(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?", word):
        return None
    return float(word)


@st.composite
def plugin_configs(draw):
    """(config dict for the instance, plainly invalid?)."""
    from test_plugin_models import explicit_config
    from movingmass.params import VehicleParams
    cfg = explicit_config(VehicleParams())
    key = draw(st.sampled_from(ATTRIBUTES + ("unknown", "drop")))
    if key == "drop":
        drop = draw(st.sampled_from(ATTRIBUTES))
        cfg[drop] = None
        return cfg, drop == "density"            # density is required; the others default to auto
    if key == "unknown":
        cfg["viscosity"] = "1"
        return cfg, True
    count = {"density": 1, "volume": 1, "centre": 3, "added_inertia": 21}[key]
    n = draw(st.sampled_from([count, count, count, 0, 1, count - 1, count + 1, 36, 10_000]))
    # (Hypothesis draws lists of at most a few thousand: a 10000-token value repeats one token.)
    toks = draw(st.lists(_tokens(), min_size=n, max_size=n)) if n <= 100 else [draw(_tokens())] * n
    if draw(st.booleans()):
        toks = ["auto"] if draw(st.booleans()) else toks
    cfg[key] = " ".join(toks)
    words = cfg[key].split()
    if not words:   # an empty value is an absent one (MuJoCo's config): "auto", density required
        return cfg, key == "density"
    def bad_number(w):
        x = _c_number(w)
        return x is None or not math.isfinite(x)
    invalid = (words != ["auto"] and (any(bad_number(w) for w in words) or len(words) not in
                                      ({1} if count == 1 else {count, 36} if key == "added_inertia" else {count})))
    if key in ("density", "volume") and words != ["auto"] and not invalid and _c_number(words[0]) <= 0:
        invalid = True
    if key == "density" and words == ["auto"]:
        invalid = True
    return cfg, invalid


@pytest.mark.slow
@_settings(12)
@given(plugin_configs())
def test_plugin_config_fuzz(case):
    from test_plugin_models import model_xml, vehicle
    from movingmass.params import VehicleParams
    cfg, invalid = case
    xml = model_xml([vehicle(VehicleParams(), config=cfg)])
    with tempfile.TemporaryDirectory() as tmp:
        rc, err = _subprocess([sys.executable, "-c", CHILD], stdin=xml)
        ours = [ln for ln in err.strip().splitlines() if ln.strip() and not ln.startswith("WARNING: ")]
        _log("plugin", rc, ours[0] if ours else "")
        assert "Traceback" not in err, err
        assert rc in (0, 2, 3), (rc, err, cfg)
        if rc == 0:
            assert not invalid, f"plainly invalid config accepted: {cfg}"
        if rc == 2:
            assert len(ours) == 1 and any(a in ours[0] for a in ATTRIBUTES + ("attribute", "viscosity")), ours
        assert list(Path(tmp).iterdir()) == []


# ----- issue 18's classes: one sample of each (docs/reliability.md, "Issue 18's classes") ------
ENGINE = {"position": [0.0, 0.0, 0.3], "volume_range": [-0.005, 0.005], "max_rate": 1e-4}
# (class, scenario changes or JSON text, exit status, words the one line must hold)
CLASS_SAMPLES = [
    ("1 damping past the bound", {"vehicle": {"damping": {"linear": [1e13] * 6}}}, 2,
     "scenario.vehicle.damping.linear"),
    ("1 lift/drag past the bound", {"vehicle": {"lift_drag": {"K_r": 1e300}}}, 2, "scenario.vehicle.lift_drag.K_r"),
    ("1 damping the step cannot hold", {"vehicle": {"damping": {"linear": [1e12] * 6}}}, 2, "scenario.dt"),
    ("2 triangle inequality", {"vehicle": {"hull_inertia": [[1, 0, 0], [0, 1, 0], [0, 0, 5]]}}, 2,
     "scenario.vehicle.hull_inertia"),
    ("3 engine volume past -V", {"vehicle": {"buoyancy_engine": {**ENGINE, "volume_range": [-0.08, 0.02]}}}, 2,
     "buoyancy_engine.volume_range"),
    ("3 engine outside the hull", {"vehicle": {"buoyancy_engine": {**ENGINE, "position": [0, 0, 1.75]}}}, 2,
     "buoyancy_engine.position"),
    ("4 hopeless speed", {"initial": {"velocity": [1e20] * 3}}, 2, "scenario.dt"),
    ("4 hopeless gain", {"controller": {"K": [1e20] * 3}}, 2, "scenario.dt"),
    ("4 hopeless mass", {"vehicle": {"moving_mass": 1e-9}}, 2, "scenario.dt"),
    ("5 models part at the wall", {"vehicle": {"moving_mass": 72.4}, "t_final": 0.05}, 3, "hull's wall"),
    ("5 models part at the wall", {"initial": {"angular_velocity": [1e3, 0.0, 0.0]}, "t_final": 0.05}, 3,
     "hull's wall"),
    ("6 duplicate key", '{"vehicle": {"moving_mass": 5, "moving_mass": 6}}', 2, "'moving_mass'"),
]


def _one_line(rc, err, status, words):
    ours = [ln for ln in err.strip().splitlines() if ln.strip() and not ln.startswith("WARNING: ")]
    assert "Traceback" not in err, err
    assert rc == status and len(ours) == 1, (rc, err)
    for w in words:
        assert w in ours[0], ours[0]


def _samples(model):
    return [pytest.param(c, status, words, id=f"{model}-{name}") for name, c, status, words in CLASS_SAMPLES]


@pytest.mark.parametrize("change, status, words", _samples("reference"))
def test_issue18_classes_reference(change, status, words, tmp_path):
    scen, out = tmp_path / "s.json", tmp_path / "o.npz"
    scen.write_text(change if isinstance(change, str) else json.dumps({**change, "t_final": change.get("t_final", 0.02)}))
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["simulate", "--model", "reference", "--scenario", str(scen), "--out", str(out)])
    _one_line(rc, err.getvalue(), status, [words])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]


def test_issue18_models_part_at_the_wall_mujoco(tmp_path):
    # The same rule for MuJoCo (a subprocess: its C side may print a WARNING line).
    scen, out = tmp_path / "s.json", tmp_path / "o.npz"
    scen.write_text(json.dumps({"vehicle": {"moving_mass": 72.4}, "t_final": 0.05}))
    rc, err = _subprocess([sys.executable, "-m", "movingmass", "simulate", "--model", "mujoco",
                           "--scenario", str(scen), "--out", str(out)])
    _one_line(rc, err, 3, ["hull's wall", "mujoco"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]


@pytest.mark.parametrize("args, words", [
    (["--glide-angle", "-30", "--speed", "0.3", "--mass-z", "1"], ["mass_z"]),
    (["--glide-angle", "-89.999", "--speed", "0.3"], ["not inside the hull"]),
    (["--pitch", "-89.9", "--net-buoyancy", "0.5"], ["not inside the hull"]),
    (["--glide-angle", "-30", "--speed", "1e308"], ["speed"]),
    (["--glide-angle", "-30", "--speed", "1e6"], ["speed"]),
], ids=["mass-z", "glide-angle", "pitch", "speed-1e308", "speed-1e6"])
def test_issue18_glide_refusals(args, words):
    # Item 9: the glide modes refuse a mass outside the hull, as the spiral did; huge speeds
    # are refused naming the field (they printed "(34, 'Numerical result out of range')").
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["glide", "--scenario", str(ROOT / "renders" / "scenarios" / "rogue_glide.json"), *args])
    _one_line(rc, err.getvalue(), 2, words)


def test_issue18_sweep_rows_keep_their_status(tmp_path):
    # Item 10: a row with speed 1e308 (it stopped the sweep with an unnamed overflow) and a row
    # whose glide needs the mass outside the hull (reported "ok") stay rows with their status.
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps({"base": str(ROOT / "renders" / "scenarios" / "rogue_glide.json"),
                                "kind": "glide", "options": {"check_engine": False},
                                "grid": {"glide.glide_angle_deg": [-30.0, -89.999],
                                         "glide.speed": [0.3, 1e308]}}))
    out = tmp_path / "t.csv"
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["sweep", str(spec), "-o", str(out), "--workers", "1"])
    assert rc == 0
    import csv
    rows = list(csv.DictReader(out.open()))
    assert [r["status"] for r in rows] == ["ok", "invalid", "no_glide", "invalid"], rows
    assert "speed" in rows[1]["error"] and "not inside the hull" in rows[2]["error"]


@pytest.mark.parametrize("spec, words", [
    ({"kind": "glide", "options": {"glide_angle_deg": -30.0}, "grid": {"glide.speed": ["BIG"]}},
     ["spec.grid.glide.speed[0]", "401 digits"]),
    ({"kind": "stability", "grid": {"stability.dt": [100.0]}}, None),
], ids=["grid-10^400", "stability-dt-100"])
def test_issue18_sweep_spec_values(spec, words, tmp_path):
    # Item 10: a grid value of 10^400 is refused naming its path; dt = 100 in a stability sweep
    # (it ran at 0.05 s) is a row refused naming stability.dt.
    path, out = tmp_path / "spec.json", tmp_path / "t.csv"
    path.write_text(json.dumps(spec).replace('"BIG"', "1" + "0" * 400))
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["sweep", str(path), "-o", str(out), "--workers", "1"])
    if words is not None:
        _one_line(rc, err.getvalue(), 2, words)
        return
    import csv
    rows = list(csv.DictReader(out.open()))
    assert rc == 0 and rows[0]["status"] == "invalid" and "stability.dt" in rows[0]["error"], rows


@pytest.mark.parametrize("attr, value, words", [
    ("added_inertia", " ".join(["1e300" if r == c else "0" for r in range(6) for c in range(r, 6)]),
     ["added_inertia", "1e+36"]),
], ids=["added_inertia-1e300"])
def test_issue18_plugin_bounds(attr, value, words):
    # Item 1: the plugin takes the scenario's bound (it compiled 1e300).
    from test_plugin_models import explicit_config, model_xml, vehicle
    from movingmass.params import VehicleParams
    cfg = explicit_config(VehicleParams())
    cfg[attr] = value
    rc, err = _subprocess([sys.executable, "-c", CHILD], stdin=model_xml([vehicle(VehicleParams(), config=cfg)]))
    _one_line(rc, err, 2, words)
