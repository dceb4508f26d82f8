"""JSON input (a scenario, a sweep spec): reading the file, and checking an object's fields,
with one-line errors that name the file or the field."""

from __future__ import annotations

import json
from pathlib import Path

from movingmass.errors import short

__all__ = ["read_json_file", "check_object"]


def read_json_file(path, what: str):
    """The parsed JSON of ``path``; ``what`` names the file in the errors ("scenario file").

    Raises FileNotFoundError, IsADirectoryError, or ValueError (not UTF-8, nested too deeply for
    the parser, not valid JSON -- including an integer of more than 4300 digits --, or an object
    with the same key twice: json.loads would keep the last silently, :func:`_unique_keys`).
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} not found: {path}") from None
    except IsADirectoryError:
        raise IsADirectoryError(f"{what} is a directory: {path}") from None
    except UnicodeDecodeError as exc:
        raise ValueError(f"{what} {path} is not UTF-8 text (JSON): {exc}") from None
    try:
        return json.loads(text, object_pairs_hook=_unique_keys)
    except _DuplicateKey as exc:
        raise ValueError(f"{what} {path}: the key {short(exc.args[0])} appears twice in one object "
                         f"(JSON keeps only the last; give each field once)") from None
    except RecursionError:
        raise ValueError(f"{what} {path} is nested too deeply") from None
    except ValueError as exc:   # JSONDecodeError, or an integer of more than 4300 digits
        raise ValueError(f"{what} {path} is not valid JSON: {short(str(exc))}") from None


class _DuplicateKey(Exception):
    pass


def _unique_keys(pairs: list) -> dict:
    """json.loads' object hook: the object of ``pairs``, or _DuplicateKey(key) for a key given twice."""
    out = {}
    for key, value in pairs:
        if key in out:
            raise _DuplicateKey(key)
        out[key] = value
    return out


def check_object(value, known, where: str) -> dict:
    """``value`` itself if it is a JSON object whose keys are all in ``known``.

    ValueError naming ``where`` (the field's path, "scenario.vehicle") otherwise.
    """
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be a JSON object, got {short(value)}")
    unknown = sorted(set(value) - set(known))
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {short(unknown)}; known: {sorted(known)}")
    return value
