"""Names and paths that come from data: never trusted.

A name read from a file (a solution in run.json, a scenario in a test spec, a trial's run folder) is checked
like a name given on the command line (:func:`check_name`: letters, digits, ``.``, ``_``, ``-``; no path
separator, no ``..``, no absolute path), and every path built from a file's content is resolved and must lie
inside the folder it belongs to (:func:`inside`). Either failure is an :class:`~navscope.errors.InputError`
naming the file the name came from, so that a crafted run.json or results database cannot make navscope read
or write outside its folder.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from navscope.errors import InputError

__all__ = ["NAME_RE", "check_name", "inside"]

#: a name navscope uses as (part of) a file name: letters, digits, '.', '_' and '-', not starting with '.' or '-'
NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
_MAX_NAME = 200


def check_name(name: object, what: str = "solution", source: str | os.PathLike[str] | None = None) -> str:
    """``name`` when it is a safe file-name component, else an InputError naming ``source`` (the file it was
    read from) and ``what`` it names."""
    if isinstance(name, str) and NAME_RE.match(name) and len(name) <= _MAX_NAME:
        return name
    where = f"{source}: " if source is not None else ""
    raise InputError(
        f"{where}{what} name {name!r} is not allowed: use letters, digits, '.', '_' and '-' only "
        f"(at most {_MAX_NAME} characters, not starting with '.' or '-')"
    )


def inside(base: str | os.PathLike[str], rel: str | os.PathLike[str], source: object, what: str = "path") -> Path:
    """``base / rel`` when, resolved (symbolic links followed), it lies inside ``base`` resolved; else an
    InputError naming ``source`` (the file ``rel`` was read from). An absolute ``rel`` is refused too."""
    base_r = Path(base).resolve()
    if not isinstance(rel, (str, os.PathLike)) or not str(rel) or Path(rel).is_absolute():
        raise InputError(f"{source}: {what} {rel!r} must be a relative path inside {base}")
    target = (base_r / rel).resolve()
    if target != base_r and base_r not in target.parents:
        raise InputError(f"{source}: {what} {str(rel)!r} lies outside {base}; refused")
    return Path(base) / rel
