"""Reading a run directory's run.json: the one reader every later stage uses (DESIGN 3.4)."""

from __future__ import annotations

import json
from pathlib import Path

from navscope.errors import InputError

__all__ = ["read_run_json"]


def read_run_json(run_dir: str | Path) -> dict:
    """``RUN/run.json`` as a dict; an InputError names the file and what is wrong (no such folder, no run.json,
    invalid JSON with its line, not an object, ``solutions`` not a list of names)."""
    run_dir = Path(run_dir)
    rj = run_dir / "run.json"
    if not rj.is_file():
        why = "write one with `navscope run`" if run_dir.is_dir() else "no such folder"
        raise InputError(f"{rj}: missing; {run_dir} is not a run directory ({why})")
    try:
        meta = json.loads(rj.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise InputError(f"{rj}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{rj}: not valid JSON (not UTF-8 text: {exc.reason})") from None
    if not isinstance(meta, dict):
        raise InputError(f"{rj}: expected a JSON object")
    sols = meta.get("solutions", [])
    if not isinstance(sols, list) or not all(isinstance(s, str) for s in sols):
        raise InputError(f"{rj}: 'solutions' must be a list of names")
    return meta
