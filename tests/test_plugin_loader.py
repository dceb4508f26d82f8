"""movingmass._plugin: loading the native plugin, and the callback fallback that says so once.

Each fallback case runs in a fresh interpreter (the loader caches its result per process and
MuJoCo cannot unregister a plugin).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from movingmass import _plugin

SRC = str(Path(__file__).resolve().parents[1] / "src")

PROBE = """
import warnings
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    import movingmass._plugin as p
    {patch}
    first, second = p.load(), p.load()
print(first, second, p.AVAILABLE, p.default_backend(), len(caught))
print(p.REASON)
print(caught[0].message if caught else "")
"""


def run_probe(patch: str = "", **env) -> list[str]:
    environ = dict(os.environ, **env)
    environ["PYTHONPATH"] = os.pathsep.join([SRC, environ.get("PYTHONPATH", "")])
    out = subprocess.run([sys.executable, "-c", PROBE.format(patch=patch)], env=environ,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


def test_disabled_by_environment_falls_back_and_warns_once():
    lines = run_probe(**{_plugin.DISABLE_ENV: "1"})
    assert lines[0] == "False False False callback 1"
    assert _plugin.DISABLE_ENV in lines[1]
    assert "using the Python callback backend" in lines[2]


def test_missing_library_falls_back_and_warns_once():
    patch = "from pathlib import Path; p.library_path = lambda: Path('/nonexistent/libx.so')"
    lines = run_probe(patch=patch, **{_plugin.DISABLE_ENV: "0"})
    assert lines[0] == "False False False callback 1"
    assert "/nonexistent/libx.so was not built" in lines[1]


def test_library_that_fails_to_load_falls_back(tmp_path):
    bogus = tmp_path / "libbogus.so"
    bogus.write_text("not a shared library")
    patch = f"from pathlib import Path; p.library_path = lambda: Path({str(bogus)!r})"
    lines = run_probe(patch=patch, **{_plugin.DISABLE_ENV: "0"})
    assert lines[0] == "False False False callback 1"
    assert "loading" in lines[1] and "failed" in lines[1]


def test_built_library_loads_and_registers():
    if os.environ.get(_plugin.DISABLE_ENV, "").strip() not in ("", "0"):
        pytest.skip(f"{_plugin.DISABLE_ENV} is set")
    lines = run_probe(**{_plugin.DISABLE_ENV: "0"})
    assert lines[0] == "True True True plugin 0", (
        f"the plugin did not load ({lines[1]}); build it with `pip install -e .`")
