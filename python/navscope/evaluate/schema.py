"""The evaluate stage's files in the run directory, and their one reader (docs/architecture.md 3.4.7, 3.4.8):
``evaluation.json`` and the error series ``errors/<solution>.parquet``. The stage that writes them owns their
schema; :class:`navscope.rundir.RunDir` knows their names and hands their reading to this module
(``RunDir.evaluation``, ``RunDir.errors``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navscope.base.safepath import check_name, inside
from navscope.errors import InputError
from navscope.rundir import ERRORS, RunDir, read_json_file, read_table, register_reader

__all__ = ["ERROR_COLUMNS", "read_evaluation", "read_errors"]

#: columns of errors/<solution>.parquet (docs/architecture.md 3.4.8): ``t`` in data stamps, lengths in metres,
#: the heading in degrees
ERROR_COLUMNS = ("t", "err_long_m", "err_lat_m", "err_x_m", "err_y_m", "err_pos_m", "err_heading_deg")


def read_evaluation(run: str | Path | RunDir) -> dict | None:
    """``RUN/evaluation.json`` (docs/architecture.md 3.4.7), or None when the run has not been evaluated. An
    evaluation of an older navscope, whose field names do not carry their units (``span``, ``ate``), is refused
    with the command that writes it again: its numbers would otherwise be silently missing from every table."""
    rd = RunDir.of(run)
    path = rd.evaluation_path
    doc = read_json_file(path, "evaluation (`navscope evaluate`)")
    if doc is not None and "span" in doc and "span_s" not in doc:
        raise InputError(
            f"{path}: an evaluation of an older navscope (fields such as 'span' and 'ate', now 'span_s' and "
            f"'ate_m'); evaluate the run again (`navscope evaluate {rd.path}`)"
        )
    return doc


def read_errors(run: str | Path | RunDir, evaluation: dict | None = None) -> dict[str, dict[str, np.ndarray]]:
    """The error series ``RUN/errors/<solution>.parquet`` (docs/architecture.md 3.4.8), per solution: every
    file ``evaluation`` (evaluation.json) lists (an InputError when one is missing), then any other file of the
    folder.

    Each table must have the columns :data:`ERROR_COLUMNS` as numbers (``t`` in data stamps,
    lengths ``_m``, the heading ``_deg``); a table written before the units were in the column names
    (``err_pos``, ``err_heading`` in radians) is refused with the command that writes it again."""
    rd = RunDir.of(run)
    files: list[tuple[str, Path, bool]] = []
    sols = evaluation.get("solutions") if isinstance(evaluation, dict) else None
    for name, m in (sols or {}).items():
        if isinstance(m, dict) and isinstance(m.get("errors"), str):
            check_name(name, "'solutions': solution", rd.evaluation_path)
            where = f"{rd.evaluation_path}: solution {name!r}"
            if Path(m["errors"]).parent != Path(ERRORS):
                raise InputError(f"{where}: 'errors' {m['errors']!r} must be errors/<solution>.parquet of the run")
            files.append((str(name), inside(rd.path, m["errors"], where, "'errors'"), True))
    if rd.errors_dir.is_dir():
        known = {p for _, p, _ in files}
        files += [(p.stem, p, False) for p in sorted(rd.errors_dir.glob("*.parquet")) if p not in known]
    out: dict[str, dict[str, np.ndarray]] = {}
    for name, p, listed in files:
        if not p.is_file():
            if listed:
                raise InputError(
                    f"{p}: missing, but evaluation.json lists it; evaluate the run again "
                    f"(`navscope evaluate {rd.path}`)"
                )
            continue
        _refuse_old_errors(p, rd.path)
        out[name] = read_table(p, required=ERROR_COLUMNS, numeric="all")
    return out


def _refuse_old_errors(p: Path, run_dir: Path) -> None:
    import pyarrow.parquet as pq  # heavy: only when a run has error series

    try:
        cols = pq.read_schema(p).names
    except Exception:  # read_table gives the file's own error
        cols = []
    if "err_pos" in cols and "err_pos_m" not in cols:
        raise InputError(
            f"{p}: an error table of an older navscope (columns {', '.join(cols)}; now "
            f"{', '.join(ERROR_COLUMNS)}, heading in degrees); evaluate the run again "
            f"(`navscope evaluate {run_dir}`)"
        )


register_reader("evaluation", read_evaluation)
register_reader("errors", lambda rd: read_errors(rd, rd.evaluation))
