"""Sweeps: identical tables in this process, in a pool of 2 and on a local Ray; bad specs; failed
rows; the stability map through the sweep equals the map computed in one batch."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from movingmass.analysis.stability.linear import energy_casimir, setting, spectrum, theorem51_closed_form
from movingmass.analysis.stability.map import CSV_COLUMNS, MapSpec, compute_map
from movingmass.analysis.stability.nonlinear import simulate_tilts, verdict_label
from movingmass.analysis.sweep import load_spec, parse_spec, run_sweep, write_table
from movingmass.cli import main
from movingmass.params import VehicleParams

ROOT = Path(__file__).resolve().parent.parent
GLIDER = str(ROOT / "renders" / "scenarios" / "rogue_glide.json")

# 3 x 2 stability points, 1 s nonlinear runs at each row's own RK4 step; the last gamma puts the
# mass outside the hull (gamma = 5.5 gamma_crit = 0.85 m > a3 = 0.75 m): an "invalid" row.
GRID = {"kind": "stability", "options": {"horizon": 1.0, "speed": 0.5},
        "grid": {"stability.gamma_over_crit": [0.8, 2.0, 5.5], "stability.k_over_k3": [0.7, 3.0]}}
# Steady glides of the ROGUE glider at drawn angles and speeds; shallow draws have no glide.
MONTE_CARLO = {"base": GLIDER, "kind": "glide",
               "monte_carlo": {"n": 7, "seed": 11, "parameters": {
                   "glide.glide_angle_deg": {"uniform": [-50.0, -10.0]},
                   "glide.speed": {"normal": [0.3, 0.05]}}}}


@pytest.fixture(scope="module")
def local_ray():
    import ray
    # Ray nices its workers to 15 (RAY_worker_niceness); on a shared CI machine they then wait
    # behind every other job (measured: 50 s to import movingmass). Identity, not priority, is
    # tested here, so they run at the test's own priority.
    previous = os.environ.get("RAY_worker_niceness")
    os.environ["RAY_worker_niceness"] = "0"
    try:
        ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING", log_to_driver=False)
    finally:
        if previous is None:
            del os.environ["RAY_worker_niceness"]
        else:
            os.environ["RAY_worker_niceness"] = previous
    yield ray
    ray.shutdown()


def _tables(spec, tmp_path):
    """The CSV bytes of the sweep with 1 worker, 2 workers and on Ray, and the first's rows."""
    out, rows = {}, None
    for name, where in (("1", {"workers": 1}), ("2", {"workers": 2}), ("ray", {"ray": "auto"})):
        path = tmp_path / f"{name}.csv"
        table = run_sweep(spec, **where)
        rows = rows or table.rows
        write_table(table, path)
        out[name] = path.read_bytes()
    return out, rows


@pytest.mark.slow
@pytest.mark.parametrize("data", [GRID, MONTE_CARLO], ids=["grid", "monte_carlo"])
def test_identical_tables_on_every_executor(data, tmp_path, local_ray):
    spec = parse_spec(data)
    tables, rows = _tables(spec, tmp_path)   # local_ray: the Ray "auto" finds in this process
    assert tables["1"] == tables["2"] == tables["ray"]
    assert [r["index"] for r in rows] == list(range(spec.n_rows))
    statuses = {r["status"] for r in rows}
    if data is GRID:
        assert [r["status"] for r in rows] == ["ok"] * 4 + ["invalid"] * 2
        assert all("hull" in r["error"] and r["nonlinear"] is None for r in rows[4:])
        assert {r["nonlinear"] for r in rows[:4]} <= {"bounded", "departed", "inconclusive"}
    else:
        assert "ok" in statuses and statuses <= {"ok", "no_glide"}


def test_monte_carlo_rows_are_functions_of_the_index():
    # Row i draws from SeedSequence(seed).spawn(n)[i], whatever the other rows: a set of 3 is
    # the start of the set of 7, and row 5 is SeedSequence's 6th child's first draws.
    spec7 = parse_spec(MONTE_CARLO)
    spec3 = parse_spec({**MONTE_CARLO, "monte_carlo": {**MONTE_CARLO["monte_carlo"], "n": 3}})
    assert [spec3.inputs(i) for i in range(3)] == [spec7.inputs(i) for i in range(3)]
    rng = np.random.default_rng(np.random.SeedSequence(11).spawn(7)[5])
    assert spec7.inputs(5) == {"glide.glide_angle_deg": rng.uniform(-50.0, -10.0),
                               "glide.speed": rng.normal(0.3, 0.05)}


def test_a_row_over_the_rk4_budget_is_recorded():
    spec = parse_spec({"kind": "stability", "options": {"horizon": 5.0, "speed": 0.5, "dt": 1e-7},
                       "grid": {"stability.gamma_over_crit": [2.0], "stability.k_over_k3": [3.0]}})
    row, = run_sweep(spec).rows
    assert row["status"] == "budget" and "RK4_MAX_WORK" in row["error"] and row["gamma_m"] is None


def _map_in_one_batch(params, speed, spec):
    """compute_map as it was before the sweep: every point in this process, one RK4 batch."""
    gc = theorem51_closed_form(setting(params, (1.0, 1.0, params.moving_mass * params.gravity
                                                / (0.5 * params.semi_axes[2])), speed)).gamma_crit
    mg = params.moving_mass * params.gravity
    rows, gains, omega = [], [], 0.0
    for gh in np.linspace(spec.gamma_lo, spec.gamma_hi, spec.n_gamma):
        gamma = gh * gc
        k3 = mg / gamma
        for kh in np.geomspace(spec.k_lo, spec.k_hi, spec.n_k):
            s = setting(params, (kh * k3, kh * k3, k3), speed)
            cf, cert, sp = theorem51_closed_form(s), energy_casimir(s), spectrum(s)
            omega = max(omega, float(np.abs(sp.leaf_eigenvalues).max()))
            gains.append(s.K)
            rows.append([gamma, kh * k3, k3, speed, gh, kh, int(cf.stable), int(cf.sharp_stable), cert.paper,
                         cert.level_set, cert.leaf, int(sp.stable), sp.max_real, sp.margin,
                         float(np.abs(sp.leaf_eigenvalues).min()), max(sp.max_real, 0.0) * spec.horizon])
    v = simulate_tilts(params, np.array(gains), speed, horizon=spec.horizon, omega_max=omega)
    for i, row in enumerate(rows):
        row += [verdict_label(bool(v.departed[i]), v.horizon, row[14]), v.max_tilt[i], v.growth[i],
                v.max_mass_radius[i], v.energy_drift[i]]
    return rows


def test_the_map_through_the_sweep_equals_the_map_in_one_batch():
    params, speed, spec = VehicleParams(), 0.5, MapSpec(n_gamma=3, n_k=4, horizon=2.0)
    expected = _map_in_one_batch(params, speed, spec)
    got = compute_map(params, speed, spec, workers=2).rows
    assert [list(r) for r in got] == [list(CSV_COLUMNS)] * len(got)
    # Exact equality: the same operations on the same numbers, only run elsewhere and batched
    # differently (batch RK4 is elementwise in the batch); nan (departed runs' drift) == nan.
    for e, g in zip(expected, got):
        assert all(a == b or (a != a and b != b) for a, b in zip(e, g.values())), (e, g)


def test_the_example_specs_parse():
    for path in sorted((ROOT / "renders" / "sweeps").glob("*.json")):
        spec = load_spec(path)
        assert spec.n_rows >= 1 and spec.output is not None and spec.output.suffix == ".csv"


@pytest.mark.parametrize("change,field", [
    ({"kind": "glid"}, "spec.kind"),
    ({"grid": {"vehicle.moving_mas": [1.0]}}, "spec.grid.vehicle.moving_mas"),
    ({"grid": {"controller.K[3]": [1.0]}}, "spec.grid.controller.K[3]"),
    ({"grid": {"controller.K": [1.0]}}, "spec.grid.controller.K"),
    ({"grid": {"stability.gamma_over_crit": []}}, "spec.grid.stability.gamma_over_crit"),
    ({"grid": {"stability.gamma_over_crit": ["1"]}}, "spec.grid.stability.gamma_over_crit[0]"),
    ({"grid": {"glide.speed": [1.0]}}, "spec.grid.glide.speed"),
    ({"grid": {"stability.horizon": {"linspace": [1, 2]}}}, "spec.grid.stability.horizon.linspace"),
    ({"options": {"horizon": -1.0}}, "spec.options.horizon"),
    ({"options": {"simulat": True}}, "spec.options"),
    ({"grid": None, "monte_carlo": {"n": 0, "seed": 0, "parameters": {"t_final": {"uniform": [1.0, 2.0]}}}},
     "spec.monte_carlo.n"),
    ({"monte_carlo": {"n": 1, "seed": 0, "parameters": {"t_final": {"uniform": [1.0, 2.0]}}}},
     "exactly one of grid and monte_carlo"),
    ({"set": {"t_final": -1.0}}, "scenario.t_final"),
    ({"chunk_size": 0}, "spec.chunk_size"),
    ({"outptu": "x.csv"}, "spec: unknown field"),
])
def test_bad_specs_are_one_line_errors_naming_the_field(change, field):
    with pytest.raises(ValueError) as err:
        parse_spec({**GRID, **change})
    msg = str(err.value)
    assert field in msg and "\n" not in msg


def test_bad_monte_carlo_distribution_names_its_path():
    data = {**MONTE_CARLO, "monte_carlo": {"n": 3, "seed": 0, "parameters": {"glide.speed": {"uniform": [2.0, 1.0]}}}}
    with pytest.raises(ValueError, match=r"spec\.monte_carlo\.parameters\.glide\.speed\.uniform needs lo < hi"):
        parse_spec(data)


def test_cli_writes_the_table_and_refuses_bad_input(tmp_path, capsys):
    spec = tmp_path / "s.json"
    spec.write_text(json.dumps({**MONTE_CARLO, "output": "t.csv"}))
    assert main(["sweep", str(spec), "--workers", "1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["rows"] == 7 and (tmp_path / "t.csv").read_text().startswith("index,glide.glide_angle_deg,")
    spec.write_text(json.dumps({**MONTE_CARLO, "kind": "glid"}))
    for argv in ([str(spec), "-o", str(tmp_path / "u.csv")],
                 [str(tmp_path / "missing.json"), "-o", str(tmp_path / "u.csv")],
                 [str(spec)], ["--workers", "0", str(spec)]):
        assert main(["sweep", *argv]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and err.startswith("movingmass sweep: error:")
    assert not (tmp_path / "u.csv").exists()


def test_cli_ray_address_without_a_cluster_is_exit_2(tmp_path, capsys, monkeypatch):
    # A port nobody listens on: the probe fails at once (ray.init alone retries for minutes).
    # This process may hold the module's local Ray, which run_sweep would use: hide it.
    import ray
    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", lambda **kw: pytest.fail("ray.init reached"))
    spec = tmp_path / "s.json"
    spec.write_text(json.dumps({**MONTE_CARLO, "output": "t.csv"}))
    assert main(["sweep", str(spec), "--ray", "127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--ray 127.0.0.1:9: cannot connect to the Ray cluster" in err
    assert not (tmp_path / "t.csv").exists()


@pytest.mark.slow
def test_ctrl_c_stops_the_pool_and_writes_nothing(tmp_path):
    # Missions of ~2-8 s each (reference model, 20 s) on 2 workers: SIGINT arrives mid-sweep.
    spec = tmp_path / "s.json"
    spec.write_text(json.dumps({"kind": "mission", "grid": {"controller.K[0]": [500.0, 900.0, 1300.0, 1700.0]},
                                "output": "t.csv"}))
    proc = subprocess.Popen([sys.executable, "-m", "movingmass.cli", "sweep", str(spec), "--workers", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # Signal once the pool exists (the command has child processes), not during the imports.
    children = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
    deadline = time.monotonic() + 60
    while proc.poll() is None and not children.read_text().split() and time.monotonic() < deadline:
        time.sleep(0.2)
    time.sleep(1.0)
    assert proc.poll() is None, "the sweep ended before the signal: lengthen its rows"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "interrupted" in err
    assert not list(tmp_path.glob("*.csv")) and not list(tmp_path.glob(".t.partial-*"))
