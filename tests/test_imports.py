"""Start-up: what `import movingmass` and `import movingmass.envs` load (docs/benchmarks.md, imports).

scipy (~0.5 s) is loaded where it is used, not at import; the tasks derive from
dm_control.rl.control, not dm_control.suite (whose import loads every suite domain, ~0.8 s). A
fresh interpreter each: the test process has long imported both.
"""

import subprocess
import sys

import pytest


@pytest.mark.parametrize("module", ["movingmass", "movingmass.envs"])
def test_import_loads_neither_scipy_nor_the_suite(module):
    code = (f"import sys, {module}; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy' or m.startswith('dm_control.suite')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out
