"""The results database: DuckDB file ``DIR/results.duckdb``.

Tables
- ``results``: one row per trial and solution, primary key ``(trial_id, solution)``. Columns: trial_id,
  solution, world, seed, duration_s (the simulated seconds), params (JSON of the swept values), one column per swept key named as in the
  campaign file (e.g. ``"vo.dmax"``, quote it in SQL), status (``ok`` / ``failed``), error, traceback, one
  column per kept metric (``ate_m.rmse`` -> ``ate_m_rmse``), singularity counts (``sing_total`` and one
  ``sing_<cause>`` per cause, dashes as underscores, plus ``sing_other``), timings in seconds (``time_simulate_s``,
  ``time_run_s``, ``time_solution_s``, ``time_evaluate_s``, ``time_singularities_s``, ``time_work_s`` = the trial
  function, ``time_trial_s`` = the whole task on the worker), worker, run_dir (relative to DIR, or NULL when the worker kept no files), finished_at (UTC),
  navscope_version.
- ``trials``: every trial of the campaign by value (trial_id, world, seed, duration_s, params, world_text).
- ``campaign``: key/value (the spec as JSON, ...).

Each trial's rows are written in one transaction as soon as the trial finishes, so a killed campaign loses at
most the trials that were running.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import duckdb

from navscope.campaign.spec import Trial, metric_column
from navscope.campaign.trial import CAUSES, TIMING_STAGES
from navscope.errors import ConfigError, InputError
from navscope.evaluate import renamed_metric

__all__ = ["ResultsDB", "DB_NAME", "cause_column", "timing_column", "TIMING_COLUMNS", "SING_COLUMNS"]

DB_NAME = "results.duckdb"


def cause_column(cause: str) -> str:
    return "sing_" + cause.replace("-", "_")


def timing_column(stage: str) -> str:
    """The results column of a stage's wall time: ``run`` -> ``time_run_s``."""
    return f"time_{stage}_s"


SING_COLUMNS = ["sing_total"] + [cause_column(c) for c in CAUSES] + ["sing_other"]
TIMING_COLUMNS = [timing_column(s) for s in (*TIMING_STAGES, "work", "trial")]

_BASE = [
    ("trial_id", "VARCHAR NOT NULL"),
    ("solution", "VARCHAR NOT NULL"),
    ("world", "VARCHAR"),
    ("seed", "BIGINT"),
    ("duration_s", "DOUBLE"),
    ("params", "VARCHAR"),
    ("status", "VARCHAR NOT NULL"),
    ("error", "VARCHAR"),
    ("traceback", "VARCHAR"),
    *[(c, "INTEGER") for c in SING_COLUMNS],
    *[(c, "DOUBLE") for c in TIMING_COLUMNS],
    ("worker", "VARCHAR"),
    ("run_dir", "VARCHAR"),
    ("finished_at", "TIMESTAMP"),
    ("navscope_version", "VARCHAR"),
]
BASE_COLUMNS = [c for c, _ in _BASE]


def _q(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def _param_type(values: Iterable[Any]) -> str:
    vals = list(values)
    if vals and all(isinstance(v, bool) for v in vals):
        return "BOOLEAN"
    if vals and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return "DOUBLE"
    return "VARCHAR"


class _Checked:
    """A DuckDB connection (or a query's result) whose errors name the database file: a damaged or truncated
    file fails on the first query that reads the missing pages, as an InputError saying what to do."""

    def __init__(self, inner: Any, path: Path) -> None:
        self._inner = inner
        self._path = path

    def _fail(self, exc: Exception) -> InputError:
        return InputError(
            f"{self._path}: the results database is damaged or cut short ({type(exc).__name__}: {exc}); restore it "
            "or move it away and run the campaign again (its trials are run anew)"
        )

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._inner, name)
        if not callable(attr):
            return attr

        def call(*args: Any, **kwargs: Any) -> Any:
            try:
                out = attr(*args, **kwargs)
            except duckdb.Error as exc:
                if isinstance(exc, (duckdb.ConstraintException, duckdb.CatalogException)):
                    raise
                if "lock" in str(exc).lower():
                    raise
                raise self._fail(exc) from None
            return _Checked(out, self._path) if isinstance(out, duckdb.DuckDBPyConnection) else out

        return call


class ResultsDB:
    """The campaign's DuckDB file, opened by the one process that runs the campaign."""

    def __init__(self, path: Path, read_only: bool = False):
        self.path = Path(path)
        try:
            self.con: Any = _Checked(duckdb.connect(str(self.path), read_only=read_only), self.path)
        except duckdb.Error as exc:
            hint = " (is another campaign running in this folder?)" if "lock" in str(exc).lower() else ""
            raise ConfigError(f"{self.path}: cannot open the results database{hint}: {exc}") from None
        self.columns: dict[str, str] = {}
        #: the folder of a private copy (campaign.report reads a running campaign from one), removed after reading
        self.snapshot_dir: Path | None = None
        if not read_only:
            self._create()
            self._rename_old_columns()
        self._load_columns()

    # ------------------------------------------------------------------ schema
    def _create(self) -> None:
        cols = ", ".join(f"{_q(c)} {t}" for c, t in _BASE)
        self.con.execute(f"CREATE TABLE IF NOT EXISTS results ({cols}, PRIMARY KEY (trial_id, solution))")
        self.con.execute(
            "CREATE TABLE IF NOT EXISTS trials (trial_id VARCHAR PRIMARY KEY, world VARCHAR, seed BIGINT, "
            "duration_s DOUBLE, params VARCHAR, world_text VARCHAR)"
        )
        self.con.execute("CREATE TABLE IF NOT EXISTS campaign (key VARCHAR PRIMARY KEY, value VARCHAR)")

    def _rename_old_columns(self) -> None:
        """A database of a navscope from before the units were in the names: its columns renamed in place
        (``duration`` -> ``duration_s``, ``time_run`` -> ``time_run_s``, ``ate_rmse`` -> ``ate_m_rmse`` for the
        metrics its recorded campaign kept), so that resuming it continues the same columns rather than leaving
        the earlier trials' values in columns the report no longer reads."""

        def columns(table: str) -> set[str]:
            rows = self.con.execute(
                "SELECT column_name FROM information_schema.columns WHERE table_name = ?", [table]
            ).fetchall()
            return {r[0] for r in rows}

        renames = {"duration": "duration_s"} | {
            f"time_{s}": timing_column(s) for s in (*TIMING_STAGES, "work", "trial")
        }
        row = self.con.execute("SELECT value FROM campaign WHERE key = 'spec'").fetchone()
        try:
            old_metrics = json.loads(row[0]).get("metrics") or [] if row else []
        except (ValueError, AttributeError):
            old_metrics = []
        for m in old_metrics:
            new = renamed_metric(str(m))
            if new is not None:
                renames[metric_column(str(m))] = metric_column(new)
        for table, names in (("results", renames), ("trials", {"duration": "duration_s"})):
            have = columns(table)
            for old, new in names.items():
                if old in have and new not in have:
                    self.con.execute(f"ALTER TABLE {table} RENAME COLUMN {_q(old)} TO {_q(new)}")

    def _load_columns(self) -> None:
        rows = self.con.execute(
            "SELECT column_name, data_type FROM information_schema.columns WHERE table_name = 'results' "
            "ORDER BY ordinal_position"
        ).fetchall()
        self.columns = dict(rows)

    def ensure_columns(self, metrics: Iterable[str], params: dict[str, list[Any]]) -> None:
        """Add the metric and parameter columns a campaign needs (resuming with more of them is fine)."""
        for col, typ in _BASE:  # a database written by an older navscope
            if col not in self.columns:
                self.con.execute(f"ALTER TABLE results ADD COLUMN {_q(col)} {typ.replace(' NOT NULL', '')}")
        for m in metrics:
            col = metric_column(m)
            if col in BASE_COLUMNS:
                raise ConfigError(f"metric {m!r}: its column {col!r} is a reserved results column")
            if col not in self.columns:
                self.con.execute(f"ALTER TABLE results ADD COLUMN {_q(col)} DOUBLE")
        for key, values in params.items():
            if key not in self.columns:
                self.con.execute(f"ALTER TABLE results ADD COLUMN {_q(key)} {_param_type(values)}")
        self._load_columns()

    # ------------------------------------------------------------------ reading
    def done(self, statuses: tuple[str, ...] = ("ok", "failed")) -> set[tuple[str, str]]:
        """(trial_id, solution) pairs already recorded with one of ``statuses``."""
        marks = ", ".join("?" for _ in statuses)
        rows = self.con.execute(
            f"SELECT trial_id, solution FROM results WHERE status IN ({marks})", list(statuses)
        ).fetchall()
        return {(a, b) for a, b in rows}

    def empty_metrics(self, metrics: Iterable[str]) -> list[str]:
        """Warnings for kept metrics that no successful row has (a path that evaluation.json lacks?)."""
        out: list[str] = []
        n_ok = self.scalar("SELECT count(*) FROM results WHERE status = 'ok'")
        if not n_ok:
            return out
        for m in metrics:
            col = metric_column(m)
            if col in self.columns and not self.scalar(f"SELECT count({_q(col)}) FROM results WHERE status = 'ok'"):
                out.append(
                    f"metric {m!r}: no value in any of {n_ok} successful rows "
                    "(is it a path of evaluation.json, e.g. ate_m.rmse, rpe.seconds.trans_m.rmse?)"
                )
        return out

    def count(self) -> int:
        return self.scalar("SELECT count(*) FROM results")

    def scalar(self, sql: str) -> int:
        """The integer a one-row, one-column query gives (a count)."""
        row = self.con.execute(sql).fetchone()
        return int(row[0]) if row is not None else 0

    def get_meta(self, key: str) -> Any:
        """A value :meth:`set_meta` stored (None when there is none)."""
        row = self.con.execute("SELECT value FROM campaign WHERE key = ?", [key]).fetchone()
        return json.loads(row[0]) if row is not None else None

    # ------------------------------------------------------------------ writing
    def set_meta(self, key: str, value: Any) -> None:
        self.con.execute("INSERT OR REPLACE INTO campaign VALUES (?, ?)", [key, json.dumps(value, default=str)])

    def register_trials(self, trials: list[Trial]) -> None:
        known = {r[0] for r in self.con.execute("SELECT trial_id FROM trials").fetchall()}
        new = [
            [t.trial_id, t.world, t.seed, t.duration, json.dumps(t.params, sort_keys=True), t.world_text]
            for t in trials
            if t.trial_id not in known
        ]
        self.con.execute("BEGIN TRANSACTION")
        try:
            for k in range(0, len(new), 500):
                chunk = new[k : k + 500]
                self.con.execute(
                    "INSERT INTO trials VALUES " + ", ".join(["(?, ?, ?, ?, ?, ?)"] * len(chunk)),
                    [v for row in chunk for v in row],
                )
            self.con.execute("COMMIT")
        except BaseException:
            self.con.execute("ROLLBACK")
            raise

    def _value(self, col: str, v: Any) -> Any:
        if v is None:
            return None
        typ = self.columns.get(col, "VARCHAR")
        if typ == "VARCHAR" and not isinstance(v, str):
            return json.dumps(v)
        if typ == "DOUBLE" and isinstance(v, (int, float)):
            return float(v)
        return v

    def record(self, trial: Trial, result: dict[str, Any], version: str) -> None:
        """Write one finished trial's rows (one transaction; replaces earlier rows of the same pairs)."""
        now = _dt.datetime.now(_dt.timezone.utc).replace(tzinfo=None)
        params_json = json.dumps(trial.params, sort_keys=True)
        records = []
        for r in result["rows"]:
            sing = r.get("singularities") or {}
            timings = r.get("timings") or {}
            row: dict[str, Any] = {
                "trial_id": trial.trial_id,
                "solution": r["solution"],
                "world": trial.world,
                "seed": trial.seed,
                "duration_s": trial.duration,
                "params": params_json,
                "status": r.get("status") or "ok",
                "error": r.get("error"),
                "traceback": r.get("traceback"),
                "worker": result.get("worker"),
                "run_dir": r.get("run_dir"),
                "finished_at": now,
                "navscope_version": version,
                timing_column("trial"): result.get("time_trial"),
                timing_column("work"): result.get("time_work"),
            }
            if row["status"] == "ok":
                row["sing_total"] = int(sum(sing.values()))
                for c in CAUSES:
                    row[cause_column(c)] = int(sing.get(c, 0))
                row["sing_other"] = int(sing.get("other", 0))
            for s in TIMING_STAGES:
                row[timing_column(s)] = timings.get(s)
            for m in trial.metrics:
                row[metric_column(m)] = r.get(m)
            for k, v in trial.params.items():
                row[k] = v
            records.append(row)
        if not records:
            return
        cols = list(records[0])
        one = "(" + ", ".join("?" for _ in cols) + ")"
        # one multi-row INSERT after a DELETE of the same pairs (a retried trial): several times faster in
        # DuckDB than executemany or INSERT OR REPLACE
        sql = f"INSERT INTO results ({', '.join(_q(c) for c in cols)}) VALUES " + ", ".join([one] * len(records))
        values = [self._value(c, rec.get(c)) for rec in records for c in cols]
        sols = [rec["solution"] for rec in records]
        self.con.execute("BEGIN TRANSACTION")
        try:
            self.con.execute(
                f"DELETE FROM results WHERE trial_id = ? AND solution IN ({', '.join('?' for _ in sols)})",
                [trial.trial_id, *sols],
            )
            self.con.execute(sql, values)
            self.con.execute("COMMIT")
        except BaseException:
            self.con.execute("ROLLBACK")
            raise

    def close(self) -> None:
        with contextlib.suppress(duckdb.Error):
            self.con.execute("CHECKPOINT")
        self.con.close()
