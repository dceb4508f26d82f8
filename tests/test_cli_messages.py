"""Issue 18, the commands: one line of stderr per refusal, nothing left behind, SIGTERM from the
first moment of ``main``, MuJoCo's warnings in our message, bars on a terminal only, ``render
--compare`` without a traceback, ``validate``'s default and its progress in a log.

Each test failed on the code before the fix (docs/reliability.md, "Commands").
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from movingmass.cli import main

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "renders" / "scenarios"


def _cli(*args, cwd=None, timeout=120):
    """``python -m movingmass ARGS`` in a subprocess (stderr a pipe, not a terminal)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "MUJOCO_GL": "egl"}
    p = subprocess.run([sys.executable, "-m", "movingmass", *map(str, args)], capture_output=True,
                       text=True, timeout=timeout, env=env, cwd=cwd)
    return p.returncode, p.stdout, p.stderr


def _one_line(stderr: str, *words) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


# ----- item 7: one line of stderr ---------------------------------------------------------------
def test_overflowing_input_is_one_line_without_runtime_warnings(tmp_path):
    """numpy's RuntimeWarnings (overflow in the checks' arithmetic, up to 21 lines) used to come
    before the message: a refusal is held to our one line."""
    scen = tmp_path / "s.json"
    scen.write_text(json.dumps({"initial": {"mass_position": [0.0, 0.0, 1e300]}, "t_final": 0.02}))
    rc, _, err = _cli("simulate", "--scenario", scen, "--out", tmp_path / "o.npz", cwd=tmp_path)
    assert rc == 2
    _one_line(err, "movingmass simulate: error:", "initial.mass_position")
    rc, _, err = _cli("glide", "--scenario", SCENARIOS / "rogue_glide.json", "--glide-angle", "-30",
                      "--speed", "0.3", "--mass-z", "1e308", cwd=tmp_path)
    assert rc == 2
    _one_line(err, "movingmass glide: error:")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json"]


@pytest.mark.parametrize("args, option", [
    (["render-sawtooth", "--seconds", "abc"], "--seconds"),
    (["render-sawtooth", "--seed", "1.5"], "--seed"),
    (["sweep", "spec.json", "--workers", "abc"], "--workers"),
    (["simulate", "--model", "magic", "--out", "o.npz"], "--model"),
    (["render", "s.json"], "-o/--out"),
])
def test_argparse_errors_are_one_line_naming_the_option(args, option, capsys):
    with pytest.raises(SystemExit) as exc:
        main(args)
    assert exc.value.code == 2
    line = _one_line(capsys.readouterr().err, f"movingmass {args[0]}: error:", option, "--help")
    assert "usage:" not in line


def test_a_successful_run_still_shows_its_warnings(monkeypatch):
    """Warnings are held, not lost: after a run that worked they are shown."""
    import warnings

    from movingmass.cli import simulate as cmd

    def run(args):
        warnings.warn("something to see", RuntimeWarning)
        return 0
    shown = []
    monkeypatch.setattr(cmd, "run", run)
    monkeypatch.setattr(warnings, "showwarning", lambda message, category, *a, **k: shown.append(
        (category, str(message))))   # what prints it (pytest holds the default one)
    assert main(["simulate", "--out", "x.npz"]) == 0
    assert shown == [(RuntimeWarning, "something to see")]


# ----- item 8: no MUJOCO_LOG.TXT --------------------------------------------------------------
@pytest.mark.slow   # two CLI runs in subprocesses, one spawning a sweep worker (~6 s alone)
def test_mujoco_warnings_go_into_our_message_and_leave_no_log_file(tmp_path):
    # A run that the scenario's step rule lets through (its fastest mode at rest is slow: the
    # drag's rate 2 K_D0 V / m is 0 at V = 0) and that MuJoCo's RK4 then blows up within a step:
    # a 10 kg heavy hull with K_D0 = 1e10 kg/m released at rest is past the step's limit once it
    # moves at ~1e-5 m/s. (Gains of 1e8 N/m, which this test used first, are refused when read.)
    diverging = {"vehicle": {"hull_mass": 72.45, "lift_drag": {"K_D0": 1e10}}, "t_final": 0.02,
                 "initial": {"velocity": [0, 0, 0], "angular_velocity": [0, 0, 0],
                             "mass_velocity": [0, 0, 0]}}
    scen = tmp_path / "s.json"
    scen.write_text(json.dumps(diverging))
    rc, out, err = _cli("simulate", "--model", "mujoco", "--scenario", scen, "--out", tmp_path / "o.npz",
                        cwd=tmp_path)
    assert rc == 3
    # MuJoCo's own words, inside our one line (it printed a WARNING line of its own before)
    _one_line(err, "simulation diverged", "mjWARN_BADQACC", "Nan, Inf or huge value in QACC")
    assert "WARNING" not in out
    # a sweep whose rows diverge exits 0 with the rows' status; its workers warned too
    spec = tmp_path / "sweep.json"
    spec.write_text(json.dumps({"kind": "mission", "options": {"model": "mujoco"},
                                "set": diverging,
                                "grid": {"initial.mass_position[2]": [0.3, 0.31]}, "output": "t.csv"}))
    rc, out, err = _cli("sweep", spec, "--workers", "1", "--json", cwd=tmp_path)
    assert rc == 0, err
    assert json.loads(out)["status_diverged"] == 2
    assert "Nan, Inf or huge value" in (tmp_path / "t.csv").read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.json", "sweep.json", "t.csv"]   # no MUJOCO_LOG.TXT


def test_the_warning_handler_survives_dm_control():
    """dm_control installs its own handler (absl logging, a line on stderr) when imported."""
    import mujoco

    from movingmass import tasks   # noqa: F401 (imports dm_control)
    from movingmass.mujoco import log
    assert log.installed()
    m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><freejoint/><geom size='.1'/></body>"
                                       "</worldbody></mujoco>")
    d = mujoco.MjData(m)
    d.qpos[0] = float("nan")
    mujoco.mj_checkPos(m, d)
    assert "QPOS" in log.last()


# ----- item 12: SIGTERM from the first moment of main ---------------------------------------------
def test_sigterm_while_the_commands_are_imported_is_exit_130():
    """The handler used to be installed after build_parser() had imported every subcommand (and
    scipy, dm_control, matplotlib with them): a SIGTERM then killed the process (143)."""
    code = ("import os, signal, sys, time\n"
            "import movingmass.cli as cli\n"
            "def build_parser():\n"     # the signal arrives while the subcommands are imported
            "    os.kill(os.getpid(), signal.SIGTERM)\n"
            "    time.sleep(30)\n"
            "cli.build_parser = build_parser\n"
            "sys.exit(cli.main(['simulate', '--out', 'x.npz']))\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert p.returncode == 130, (p.returncode, p.stderr)
    assert p.stderr.strip() == "movingmass: interrupted"


# ----- items 21, 24: render --compare, bars only on a terminal ------------------------------------
@pytest.mark.slow   # a render in a subprocess: GL context, ffmpeg (~6 s alone)
def test_render_compare_exits_cleanly_and_draws_no_bars_into_a_log(tmp_path):
    """--compare left the second stream's generator suspended; the interpreter finalized it at
    exit, when its finally could no longer restore the signal handlers ("Exception ignored in:
    <generator object posed_frames>"). With stderr not a terminal, no tqdm bars either."""
    rc, out, err = _cli("render", SCENARIOS / "stable_descent.json", "--compare",
                        SCENARIOS / "unstable_descent.json", "-o", tmp_path / "c.mp4", "--seconds", "0.08",
                        "--size", "32x24", cwd=tmp_path)
    assert rc == 0, err
    assert err == "", err   # no "Exception ignored", no traceback, no bar
    assert (tmp_path / "c.mp4").stat().st_size > 0 and out.strip() == str(tmp_path / "c.mp4")


def test_baselines_draw_no_bar_into_a_log(capsys):
    from movingmass.tasks import baselines
    assert baselines.main(["--seeds", "1", "--tasks", "descent", "--time-limit", "0.04", "--json"]) == 0
    assert capsys.readouterr().err == ""


def test_bars_are_for_terminals_only(monkeypatch):
    from movingmass import _progress

    class Stream:
        def __init__(self, tty):
            self.tty = tty

        def isatty(self):
            return self.tty

        def write(self, s):
            pass

        def flush(self):
            pass
    for tty in (False, True):
        monkeypatch.setattr(sys, "stderr", Stream(tty))
        assert _progress.shown(None) is tty
        with _progress.bar("x") as b:
            assert b.disable is (not tty)
        assert isinstance(_progress.bar("x", lines=True), _progress.LogLines) is (not tty)
    assert _progress.shown(True) and not _progress.shown(False)


# ----- item 23: validate ------------------------------------------------------------------------
def _fake_validate(calls):
    from movingmass.analysis.validation import BOUNDS, QUANTITIES

    def validate(progress=None, hydro="callback"):
        calls.append(hydro)
        progress.reset(total=3)
        errs = {q: 1e-12 for q in QUANTITIES}
        cases = {}
        for name in ("a", "b"):
            cases[name] = {"max_errors": errs, "passed": True}
            progress.update()
        progress.update()
        return {"dt": 1e-3, "hydro": hydro, "t_final": 20.0, "cases": cases, "passed": True,
                "convergence": {"case": "a", "ratio": {k: 16.0 for k in BOUNDS}, "ratio_bounds": [12, 20],
                                "passed": True}}
    return validate


def test_validate_defaults_to_the_plugin_and_logs_a_line_per_case(monkeypatch, capsys):
    from movingmass.cli import validate as cmd
    calls = []
    monkeypatch.setattr(cmd, "validate", _fake_validate(calls))
    assert main(["validate"]) == 0
    assert calls == ["auto"]   # validation.validate: auto is the plugin when it loads
    err = capsys.readouterr().err.splitlines()   # stderr is not a terminal here: lines, not a bar
    assert len(err) == 3, err
    for k, line in enumerate(err, start=1):
        assert re.fullmatch(rf"movingmass validate: {k}/3 runs \(\d+ s\)", line), line
    assert main(["validate", "--hydro", "callback", "--json"]) == 0
    assert calls[-1] == "callback"
