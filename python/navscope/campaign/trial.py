"""What a worker does with one trial: run the trial function in a work folder, under a timeout, and turn its
result into small rows (one per solution). The dataset and the run directory never travel back to the client.

The default trial function, :func:`pipeline_trial`, is the whole pipeline: simulate the world (seed, duration,
simulator overrides) -> run the solutions (VO parameters from the sweep) -> evaluate -> singularities.
A trial function is ``fn(trial: Trial, workdir: Path) -> list[dict]``; each dict is one solution's result::

    {"solution": "vo-nn-at", "status": "ok", "error": None,
     "metrics": {"ate_m.rmse": 0.12, ...},          # dotted metric paths (those not given are NULL)
     "singularities": {"wall-contact": 2, ...},   # event counts by cause
     "timings": {"simulate": 0.8, "run": 0.3, "solution": 0.1, "evaluate": 0.05, "singularities": 0.02}}
"""

from __future__ import annotations

import ctypes
import importlib
import os
import shutil
import socket
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

from navscope.campaign.spec import (
    TRIAL_ENTRY_POINT_GROUP,
    Trial,
    _dotted,
    allowed_trials,
    trial_target,
)
from navscope.run.pipeline import run_pipeline, simulate_dataset
from navscope.rundir import failed_solutions
from navscope.singularity._common import CAUSES as SINGULARITY_CAUSES

__all__ = [
    "pipeline_trial",
    "execute_trial",
    "resolve_function",
    "allowed_trials",
    "trial_target",
    "TRIAL_ENTRY_POINT_GROUP",
    "CAUSES",
    "TIMING_STAGES",
    "TOKEN_FILE",
]

#: the singularity causes counted per trial (their one list, docs/architecture.md 3.1); others count as ``other``
CAUSES = SINGULARITY_CAUSES
TIMING_STAGES = ("simulate", "run", "solution", "evaluate", "singularities")
#: a file the client writes into the campaign folder; a worker that reads the same token shares the filesystem
TOKEN_FILE = ".campaign-token"
_TIMEOUT_GRACE = 5.0


def resolve_function(name: str) -> Callable[..., Any]:
    """The trial function ``name`` (see :func:`trial_target`), imported on the worker."""
    target = trial_target(name)
    if ":" in target:
        mod, _, attr = target.partition(":")
    else:
        mod, _, attr = target.rpartition(".")
    try:
        module = importlib.import_module(mod)
    except ImportError as exc:
        raise ImportError(f"trial function {name!r}: cannot import {mod!r}: {exc}") from exc
    fn = getattr(module, attr, None)
    if not callable(fn):
        raise ImportError(f"trial function {name!r}: {mod!r} has no function {attr!r}")
    return fn


_PIPELINE_MODULES = ("navscope.sim", "navscope.nav", "navscope.evaluate", "navscope.singularity")


def warm_up(name: str) -> str:
    """Import the trial function (and, for the default pipeline, its stages) on a worker before the first
    trial, so that start-up costs are not charged to the trials. Raises when the worker cannot import it."""
    resolve_function(name)
    if _dotted(trial_target(name)) == "navscope.campaign.trial.pipeline_trial":
        for mod in _PIPELINE_MODULES:
            importlib.import_module(mod)
    return f"{socket.gethostname()}:{os.getpid()}"


# --------------------------------------------------------------------------------------------- the pipeline


def _dig(d: Any, path: str) -> float | None:
    for part in path.split("."):
        if not isinstance(d, dict) or part not in d:
            return None
        d = d[part]
    if isinstance(d, bool):
        return float(d)
    if isinstance(d, (int, float)):
        return float(d)
    return None


def _nav_config(vo_params: dict[str, Any]) -> Any:
    """The run's configuration with the swept VO parameters (None when nothing is swept)."""
    if not vo_params:
        return None
    return {"vo": dict(vo_params)}


def pipeline_trial(trial: Trial, workdir: Path) -> list[dict[str, Any]]:
    """simulate -> run -> evaluate -> singularities (:mod:`navscope.run.pipeline`), in ``workdir``; one result per
    solution of the trial. A solution that fails is a failed row with the run's error for it (run.json's
    ``solution_status``); the others are still results."""

    t0 = time.perf_counter()
    dataset = simulate_dataset(
        trial.world_text, seed=trial.seed, duration=trial.duration, overrides=trial.sim_overrides
    )
    t1 = time.perf_counter()
    solutions = list(trial.solutions)
    run_list = list(solutions)
    if dataset.ground_truth is not None and "ground-truth" not in run_list:
        run_list.append("ground-truth")  # the reference of the evaluation
    config = _nav_config(trial.vo_params)
    # a failing solution fails alone: the run keeps the others and records why in run.json (solution_status)
    done = run_pipeline(dataset, workdir, solutions=run_list, config=config, until="singularities")
    del dataset
    evaluation, singular = done.evaluation, done.singularities
    run_meta = done.run.run  # the pipeline's run object: read once; a malformed file fails the trial, named
    failed = failed_solutions(done.run.path)
    per_solution_time = run_meta.get("timings_s", {}) or {}
    skipped = run_meta.get("skipped", {}) or {}

    evaluated = (evaluation or {}).get("solutions", {}) or {}
    counts: dict[str, dict[str, int]] = {}
    for ev in singular.events if singular is not None else ():
        c = counts.setdefault(ev.solution, {})
        c[ev.cause] = c.get(ev.cause, 0) + 1
    stage = {"simulate": t1 - t0, **done.timings}
    rows = []
    for s in solutions:
        res = evaluated.get(s)
        row: dict[str, Any] = {
            "solution": s,
            "metrics": {m: _dig(res, m) for m in trial.metrics} if res is not None else {},
            "singularities": counts.get(s, {}),
            "timings": {**stage, "solution": per_solution_time.get(s)},
            "status": "ok",
            "error": None,
        }
        if s in failed:
            row["status"], row["error"] = "failed", failed[s]
            row["metrics"] = {}
        elif res is not None and res.get("status") == "failed":  # every scan match failed: no accuracy
            row["status"], row["error"] = "failed", str(res.get("failure") or "all its scan matches failed")
        elif res is not None and res.get("n_samples") == 0:
            row["status"], row["error"] = "failed", "the solution produced no pose"
        elif res is None:
            row["status"] = "failed"
            if s in skipped:
                row["error"] = f"not run: {skipped[s]}"
            elif s in (run_meta.get("solutions") or []):
                row["error"] = "no evaluation for this solution"
            else:
                row["error"] = "the run did not produce this solution"
        rows.append(row)
    return rows


# --------------------------------------------------------------------------------------------- on the worker


def _raise_in_thread(thread: threading.Thread, exc_type: type[BaseException]) -> None:
    """Ask a thread to raise ``exc_type`` at its next Python instruction (long C calls finish first)."""
    if thread.ident is None:
        return
    ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(thread.ident), ctypes.py_object(exc_type))


class TrialTimeout(Exception):
    """Raised inside a trial that ran past the campaign's timeout."""

    def __init__(self, message: str, stuck: bool = False):
        super().__init__(message)
        self.stuck = stuck  # the trial's thread did not stop (a long call in compiled code)


def _call_with_timeout(fn: Callable[[], Any], timeout: float | None) -> Any:
    if timeout is None:
        return fn()
    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:  # handed back to the caller
            box["error"] = exc

    th = threading.Thread(target=target, name="navscope-trial", daemon=True)
    th.start()
    th.join(timeout)
    if th.is_alive():
        _raise_in_thread(th, TrialTimeout)
        th.join(min(_TIMEOUT_GRACE, max(0.5, 0.5 * timeout)))
        stuck = th.is_alive()
        raise TrialTimeout(
            f"timed out after {timeout:g} s" + (" (still running on the worker)" if stuck else ""), stuck
        )
    if "error" in box:
        raise box["error"]
    return box.get("value")


def _error_text(exc: BaseException) -> str:
    msg = str(exc).strip()
    name = type(exc).__name__
    return f"{name}: {msg}" if msg else name


def _shares_filesystem(out: str | None, token: str | None) -> bool:
    if not out or not token:
        return False
    try:
        return (Path(out) / TOKEN_FILE).read_text().strip() == token
    except OSError:
        return False


def flat_row(trial: Trial, result: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """One database row from a solution's result (see the module doc)."""
    metrics = result.get("metrics") or {}
    sing = result.get("singularities") or {}
    timings = result.get("timings") or {}
    row: dict[str, Any] = {
        "trial_id": trial.trial_id,
        "solution": str(result["solution"]),
        "status": str(result.get("status") or "ok"),
        "error": result.get("error"),
    }
    for m in trial.metrics:
        v = metrics.get(m)
        row[m] = None if v is None else float(v)
    other = 0
    counts = dict.fromkeys(CAUSES, 0)
    for cause, n in sing.items():
        if cause in counts:
            counts[cause] += int(n)
        else:
            other += int(n)
    row["singularities"] = {**counts, "other": other}
    row["timings"] = {k: (None if timings.get(k) is None else float(timings[k])) for k in TIMING_STAGES}
    row.update(extra)
    return row


def failed_rows(trial: Trial, error: str, extra: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """Rows of a trial that did not finish: one per solution, status ``failed`` with the error."""
    return [flat_row(trial, {"solution": s, "status": "failed", "error": error}, extra or {}) for s in trial.solutions]


def _worker_address() -> str | None:
    if "distributed" not in sys.modules:
        return None  # serial mode
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return None  # not in a Dask worker (serial mode)


def execute_trial(trial_dict: dict[str, Any], ctx: dict[str, Any]) -> dict[str, Any]:
    """The Dask task: run one trial and return ``{"trial_id", "rows", "worker", "time_trial", "time_work"}``.

    ``time_work`` is the trial function's own time, ``time_trial`` the whole task (work folder, rows).
    """
    t_start = time.perf_counter()
    time_work = None
    stuck = False
    trial = Trial.from_dict(trial_dict)
    worker = f"{socket.gethostname()}:{os.getpid()}"
    shared = _shares_filesystem(ctx.get("out"), ctx.get("token"))
    keep = shared and bool(ctx.get("keep_runs", True))
    if keep:
        name = trial.run_name or trial.trial_id
        workdir = Path(ctx["out"]) / "runs" / name
        if workdir.exists():
            shutil.rmtree(workdir, ignore_errors=True)
        workdir.mkdir(parents=True, exist_ok=True)
        run_dir = f"runs/{name}"
    else:
        workdir = Path(tempfile.mkdtemp(prefix=f"navscope-trial-{trial.trial_id}-"))
        run_dir = None
    extra = {"run_dir": run_dir}
    try:
        fn = resolve_function(ctx.get("trial_function") or "navscope.campaign.trial:pipeline_trial")
        t_work = time.perf_counter()
        try:
            results = _call_with_timeout(lambda: fn(trial, workdir), ctx.get("timeout"))
        finally:
            time_work = time.perf_counter() - t_work
        if not isinstance(results, (list, tuple)):
            raise TypeError(f"the trial function returned {type(results).__name__}, not a list of rows")
        by_solution = {}
        for r in results:
            if not isinstance(r, dict) or "solution" not in r:
                raise TypeError(f"a trial row must be a dict with a 'solution' key, got {r!r:.200}")
            by_solution[str(r["solution"])] = r
        rows = []
        for s in trial.solutions:
            if s in by_solution:
                rows.append(flat_row(trial, by_solution[s], extra))
            else:
                rows.append(
                    flat_row(
                        trial,
                        {"solution": s, "status": "failed", "error": "the trial returned no result for this solution"},
                        extra,
                    )
                )
        error = None
    except BaseException as exc:  # a failing trial is a result, not a crash of the campaign
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        error = _error_text(exc)
        stuck = bool(getattr(exc, "stuck", False))
        rows = failed_rows(trial, error, extra)
        tb = traceback.format_exc(limit=8)
        for r in rows:
            r["traceback"] = tb
    finally:
        if not keep and not stuck:
            shutil.rmtree(workdir, ignore_errors=True)
    return {
        "stuck": stuck,
        "worker_address": _worker_address(),
        "trial_id": trial.trial_id,
        "rows": rows,
        "worker": worker,
        "time_trial": time.perf_counter() - t_start,
        "time_work": time_work,
        "error": error,
    }
