"""Figures the docs print that a test can recompute cheaply (issue 18, item 25).

The heavy figures (the 20 s validation tables) are regenerated from the command each doc shows;
the ones here are checked on every run.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MEDIA = (".mp4", ".gif", ".png")


def test_renders_readme_states_the_media_size():
    text = (ROOT / "renders" / "README.md").read_text(encoding="utf-8")
    m = re.search(r"All committed media together \([^)]*\): ([0-9.]+) MB", " ".join(text.split()))
    assert m, "renders/README.md must state the size of its media"
    files = subprocess.run(["git", "ls-files", "renders"], cwd=ROOT, capture_output=True,
                           text=True, check=True).stdout.split()
    total = sum((ROOT / f).stat().st_size for f in files if f.endswith(MEDIA)) / 1e6
    # The figure is printed to 0.1 MB: it is right when it is the total rounded to that digit.
    assert abs(float(m.group(1)) - total) <= 0.05 + 1e-9, (
        f"renders/README.md says {m.group(1)} MB of media; the tracked files hold {total:.2f} MB")
