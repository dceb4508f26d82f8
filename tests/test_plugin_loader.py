"""movingmass.mujoco.plugin: loading the native plugin, and the callback fallback that says so once.

Each case runs in a fresh interpreter (the loader caches its result per process and MuJoCo
cannot unregister a plugin) that loads mujoco/plugin.py on its own, without the package's __init__
(which calls load() at import).
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from movingmass.mujoco import plugin as _plugin

LOADER = Path(_plugin.__file__).resolve()

PROBE = """
import warnings
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    import importlib.util
    spec = importlib.util.spec_from_file_location("loader_under_test", {loader!r})
    p = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(p)
    from pathlib import Path
    p.library_path = lambda: Path({library!r})
    first, second = p.load(), p.load()
print(first, second, p.AVAILABLE, p.default_backend(), len(caught))
print(p.REASON)
print(caught[0].message if caught else "")
"""


def run_probe(library: Path | None = None, **env) -> list[str]:
    """Run load() twice in a fresh interpreter; library: where the plugin library is supposed to
    be (default: where the install put it, movingmass.mujoco.plugin.library_path())."""
    library = _plugin.library_path() if library is None else library
    environ = dict(os.environ, **env)
    code = PROBE.format(loader=str(LOADER), library=str(library))
    out = subprocess.run([sys.executable, "-c", code], env=environ,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.splitlines()


def test_disabled_by_environment_falls_back_and_warns_once():
    lines = run_probe(**{_plugin.DISABLE_ENV: "1"})
    assert lines[0] == "False False False callback 1"
    assert _plugin.DISABLE_ENV in lines[1]
    assert "using the Python callback backend" in lines[2]


def test_missing_library_falls_back_and_warns_once():
    lines = run_probe(Path("/nonexistent/libx.so"), **{_plugin.DISABLE_ENV: "0"})
    assert lines[0] == "False False False callback 1"
    assert "/nonexistent/libx.so was not built" in lines[1]


def test_library_that_fails_to_load_falls_back(tmp_path):
    bogus = tmp_path / "libbogus.so"
    bogus.write_text("not a shared library")
    lines = run_probe(bogus, **{_plugin.DISABLE_ENV: "0"})
    assert lines[0] == "False False False callback 1"
    assert "loading" in lines[1] and "failed" in lines[1]


def test_built_library_loads_and_registers():
    if os.environ.get(_plugin.DISABLE_ENV, "").strip() not in ("", "0"):
        pytest.skip(f"{_plugin.DISABLE_ENV} is set")
    lines = run_probe(**{_plugin.DISABLE_ENV: "0"})
    assert lines[0] == "True True True plugin 0", (
        f"the plugin did not load ({lines[1]}); build it with `pip install -e .`")
