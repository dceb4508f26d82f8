"""Every file that a tracked file names is in the repository (issue 18, item 19).

Docs, comments and docstrings cite files ("docs/glider.md", "mujoco/wrench.py", "model.md"); when
a file moves or was never committed (reading notes kept outside the repository), the citation
silently points nowhere. This test reads every tracked text file (`git ls-files`), finds the names
that end in a documentation or source extension, and resolves each one the ways a reader would.
"""

from __future__ import annotations

import io
import posixpath
import re
import subprocess
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SELF = "tests/test_doc_references.py"

# A file name: path segments of word characters, dots and dashes, optionally led by ./ or ../,
# ending in one of the extensions of item 19. The look-behind keeps out the tails of longer tokens
# (URLs are removed first), globs (`test_*.py`) and templates (`<name>.xml`, `{name}.json`); the
# look-ahead keeps out `.html`, `.pyc`, `.json5`, `.h5` and the like.
NAME = re.compile(
    r"(?<![\w./*{}<>$~\\-])((?:\.\.?/)*[\w-]+(?:[./][\w-]+)*\.(?:md|py|xml|json|c|h))(?![\w*])")
URL = re.compile(r"[a-z][a-z0-9+.-]*://\S+")
GENERATED = ("out/", "runs/")          # outputs the commands write, exempt by the issue
PLACEHOLDER = ("path/to/",)             # the usual "path/to/scenario.json" of a usage line
# A data file the user supplies, written as an upper-case metavariable, as the CLIs' usage lines
# do (`movingmass sweep SPEC.json`, `calibrate ... -o FITTED.json`).
METAVARIABLE = re.compile(r"(?:^|/)[A-Z][A-Z0-9_]*\.json$")
# "any one of these" in an example: `pytest tests/test_x.py`, `python benchmarks/bench_x.py`.
EXAMPLE = re.compile(r"(?:^|/)[a-z]+_x\.py$")

# Names that are truly not ours, each with the reason. Keep this short: a name belongs here only
# when it cannot be written as a repository path or a metavariable.
NOT_OURS = {
    "mjplugin.h": "MuJoCo's plugin header (include/mujoco/mjplugin.h of the MuJoCo install)",
    "examples/steady_state_example.py": "a file of gliderflight's repository, cited as the source",
    "create_data_file.py": "a file of gliderflight's repository, cited as the source",
    "model.xml": "a user's file in mjplugin/README.md's examples of loading any MJCF",
    "vehicle.xml": "a user's file in mjplugin/README.md's C loading example",
    "train.json": "written into a run folder by `movingmass train` (docs/tasks.md)",
    "comet_fitted.json": "written by the `movingmass calibrate -o` command of docs/realdata.md",
}


def _tracked() -> list[str]:
    out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True)
    return [f for f in out.stdout.splitlines() if (ROOT / f).is_file()]


def _prose(path: str, text: str) -> str:
    """The parts of a file that cite files: everything, except in Python only the comments and the
    strings with whitespace (docstrings, messages). A bare string literal such as
    `tmp_path / "spec.json"` is the name of a file the code writes, not a citation."""
    if not path.endswith(".py"):
        return text
    parts = []
    try:
        for tok in tokenize.generate_tokens(io.StringIO(text).readline):
            if tok.type == tokenize.COMMENT or (tok.type == tokenize.STRING
                                                 and re.search(r"\s", tok.string)):
                parts.append(tok.string)
    except (tokenize.TokenError, SyntaxError):
        return text
    return "\n".join(parts)


def _resolves(name: str, here: str, tracked: set[str], basenames: set[str],
              dirs: set[str]) -> bool:
    """A name resolves if it is a tracked file (or folder) relative to the citing file's folder or
    any folder above it (the repository root included), or to the package (`movingmass/x.py`,
    `mujoco/wrench.py`); a bare name also resolves when some tracked file has it ("model.md" in a
    docs page, "wrench.py" in a comment of the package)."""
    known = tracked | dirs
    folder = posixpath.dirname(here)
    bases = [folder]
    while folder:
        folder = posixpath.dirname(folder)
        bases.append(folder)
    bases += ["src", "src/movingmass"]
    for base in bases:
        if posixpath.normpath(posixpath.join(base, name)) in known:
            return True
    if "/" not in name:
        return name in basenames
    if name.startswith("../"):
        # A path relative to another file that the citing one quotes (a sweep spec's "base"):
        # accept it if it resolves from some tracked folder.
        return any(posixpath.normpath(posixpath.join(d, name)) in known for d in dirs)
    return False


def _missing() -> list[str]:
    files = _tracked()
    tracked = set(files)
    basenames = {posixpath.basename(f) for f in files}
    dirs = {posixpath.dirname(f) for f in files}
    for d in list(dirs):
        while d:
            d = posixpath.dirname(d)
            dirs.add(d)
    dirs.discard("")
    bad = []
    for f in files:
        if f == SELF:
            continue                                   # its own examples of missing names
        try:
            text = (ROOT / f).read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue                                   # images, videos, binaries
        text = URL.sub(" ", _prose(f, text))
        for m in NAME.finditer(text):
            name = m.group(1)
            if (name.startswith(GENERATED + PLACEHOLDER) or name in NOT_OURS or METAVARIABLE.search(name)
                    or EXAMPLE.search(name)
                    or _resolves(name, f, tracked, basenames, dirs)):
                continue
            bad.append(f"{f}: {name}")
    return bad


def test_every_cited_file_is_in_the_repository():
    missing = _missing()
    assert not missing, "files named but not in the repository:\n  " + "\n  ".join(missing)


def test_no_citation_of_notes_outside_the_repository():
    # The reading notes live outside the repository; what the code cites belongs in docs/.
    # (The names are spelled in pieces so that this file does not cite them itself.)
    forbidden = ["GLIDER" + ".md", "NOTES" + ".md", ".." + "/shared", "/work" + "/shared"]
    out = subprocess.run(["git", "grep", "-n", "-I", "-F"] + sum((["-e", s] for s in forbidden), [])
                         + ["--", "."], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode in (0, 1), out.stderr
    assert out.stdout == "", out.stdout


@pytest.mark.parametrize("text, name", [
    ("see docs/nowhere.md for the proof", "docs/nowhere.md"),
    ("the old `_stability_sim.py` module", "_stability_sim.py"),
    ("module-style movingmass/gone.py", "movingmass/gone.py"),
])
def test_a_missing_name_is_found(text, name):
    # The scanner must be able to fail: names that are not in the repository are reported.
    files = _tracked()
    assert posixpath.basename(name) not in {posixpath.basename(f) for f in files}
    found = [m.group(1) for m in NAME.finditer(text)]
    assert found == [name]
    dirs = {posixpath.dirname(f) for f in files}
    assert not _resolves(name, "docs/page.md", set(files),
                         {posixpath.basename(f) for f in files}, dirs)
