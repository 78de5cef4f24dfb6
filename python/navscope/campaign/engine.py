"""Run a campaign on Dask: a local cluster by default, any cluster by its scheduler address, or serially.

``run_campaign(spec, out)`` expands the campaign into trials, skips those whose rows are already in
``DIR/results.duckdb`` (resume), submits one task per remaining trial and writes each trial's rows as soon as
it completes (``as_completed``). A trial that raises or times out is recorded as failed with its message; a
worker that dies is recorded likewise once Dask gives up on the task. The campaign's progress (done, failed,
rate, ETA) is kept in ``DIR/progress.json`` and reported to the optional ``progress`` callback
(:mod:`navscope.base.progress`): ``progress("trials", done, todo)`` after each trial (the last call has
``done == todo``) and ``progress("failed", failed, todo)`` when a trial fails.
The returned summary names the trials that failed (``failures``; ``failed_earlier``: recorded as failed by an
earlier call and not run again), after every finished trial's rows are in the database; ``navscope campaign``
then exits with code 1.

The campaign folder DIR::

    DIR/results.duckdb     the results (tables results, trials, campaign; see navscope.campaign.db)
    DIR/campaign.json      the campaign as last run
    DIR/progress.json      total, todo, done, failed, rate_per_min, eta_s (rewritten after each trial)
    DIR/runs/<trial_id>/   each trial's run directory (when its worker shares DIR and keep_runs is true)
    DIR/report.html, DIR/figures/*.png   navscope campaign-report DIR
    DIR/.campaign-token    how a worker tells that it sees this DIR (not another folder of the same path)

Modes
- ``scheduler=None``: a ``distributed.LocalCluster`` of ``workers`` processes (default: the number of cores),
  one thread each.
- ``scheduler="tcp://host:8786"``: a ``distributed.Client`` on that scheduler (its workers need only the
  installed package; they keep run directories in DIR/runs when they see the same DIR, else in a temporary
  folder they delete).
- ``scheduler="serial"`` or ``workers=0``: every trial in this process, one after the other (no Dask); the
  rows are the same as on a cluster.
"""

from __future__ import annotations

import json
import logging
import os
import time
import uuid
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from navscope.base.atomic import write_text
from navscope.base.progress import Progress, checked_progress
from navscope.campaign.db import DB_NAME, ResultsDB
from navscope.campaign.spec import CampaignSpec, Trial, expand, load_spec
from navscope.campaign.trial import TOKEN_FILE, _error_text, execute_trial, failed_rows, warm_up
from navscope.errors import ConfigError

__all__ = ["run_campaign", "CampaignSummary", "SERIAL"]

SERIAL = "serial"
PROGRESS_FILE = "progress.json"


@dataclass
class CampaignSummary:
    """What a call of :func:`run_campaign` did."""

    out: Path
    database: Path
    trials: int  # in the campaign
    skipped: int  # already complete in the database
    run: int  # run by this call
    ok: int
    failed: int
    elapsed: float  # seconds from the first submission to the last result
    startup: float  # seconds to start the cluster / connect
    mode: str
    n_workers: int
    warnings: list = field(default_factory=list)  # e.g. a kept metric that no trial has (a typo?)
    #: the trials of this call that failed: trial_id, world, seed, params, the failed solutions and the error
    failures: list[dict[str, Any]] = field(default_factory=list)
    #: trials recorded as failed by an earlier call and not run again (no ``retry_failed``): trial_id, solutions
    failed_earlier: list[dict[str, Any]] = field(default_factory=list)

    @property
    def ok_overall(self) -> bool:
        """Every trial of the campaign that has rows has them all ``ok`` (none failed now or earlier)."""
        return not self.failures and not self.failed_earlier

    @property
    def trials_per_minute(self) -> float:
        return 60.0 * self.run / self.elapsed if self.elapsed > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["out"], d["database"] = str(self.out), str(self.database)
        d["trials_per_minute"] = self.trials_per_minute
        return d


def _version() -> str:
    from navscope import __version__

    return __version__


class _Progress:
    """Counts, rate and ETA, written to DIR/progress.json and reported to the ``progress`` callback."""

    def __init__(self, out: Path, total: int, todo: int, report: Progress | None):
        self.path = out / PROGRESS_FILE
        self.total, self.todo = total, todo
        self.done = self.failed = 0
        self.t0 = time.perf_counter()
        self.report = report
        if report is not None:
            report("trials", 0, todo)
            report("failed", 0, todo)
        self.write()

    def rate(self) -> float:
        dt = time.perf_counter() - self.t0
        return 60.0 * self.done / dt if dt > 0 and self.done else 0.0

    def eta(self) -> float | None:
        r = self.rate()
        return (self.todo - self.done) / r * 60.0 if r > 0 else None

    def step(self, failed: bool) -> None:
        self.done += 1
        self.failed += int(failed)
        if self.report is not None:
            if failed:
                self.report("failed", self.failed, self.todo)
            self.report("trials", self.done, self.todo)
        self.write()

    def write(self) -> None:
        state = {
            "total": self.total,
            "todo": self.todo,
            "done": self.done,
            "failed": self.failed,
            "elapsed": time.perf_counter() - self.t0,
            "rate_per_min": self.rate(),
            "eta_s": self.eta(),
            "updated": time.time(),
        }
        write_text(self.path, json.dumps(state))


def _todo(trials: list[Trial], db: ResultsDB, retry_failed: bool) -> list[Trial]:
    done = db.done(("ok",) if retry_failed else ("ok", "failed"))
    todo = []
    for t in trials:
        missing = [s for s in t.solutions if (t.trial_id, s) not in done]
        if missing:
            todo.append(t.with_solutions(missing))
    return todo


def _start_dask(scheduler: str | None, workers: int | None):
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise ConfigError(f"scheduler {scheduler}: cannot connect: {exc}") from None
        return client, None
    n = workers or os.cpu_count() or 1
    import dask

    # A trial that kills its worker (a crash in compiled code) is tried once more, not three times; and each
    # worker holds only the trial it runs, so that no waiting trial is blamed for a crash that is not its own.
    with dask.config.set({"distributed.scheduler.allowed-failures": 1, "distributed.scheduler.worker-saturation": 1.0}):
        # dashboard on a free port: the default one may be taken by another cluster on this machine
        cluster = LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=logging.ERROR
        )
    return Client(cluster), cluster


#: what makes a campaign another one; seeds, solutions, sweep values, metrics, thresholds, timeout and
#: keep_runs may grow or change between runs of one campaign (a resume runs only what is new)
SPEC_IDENTITY = ("name", "worlds", "duration", "trial", "sweep parameters")


def _identity(spec: dict[str, Any]) -> dict[str, Any]:
    out = {k: spec.get(k) for k in SPEC_IDENTITY[:-1]}
    out["sweep parameters"] = sorted((spec.get("sweep") or {}).keys())
    return out


def _check_same_spec(db: ResultsDB, parsed: CampaignSpec, out: Path) -> None:
    """A campaign folder holds one campaign: a campaign file that extends it (more seeds, solutions or sweep
    values) resumes it; another campaign (other worlds, duration, trial function, sweep parameters or name) is
    refused, or its results would mix with the folder's ("26 of 26 trials" of two campaigns)."""
    stored = db.get_meta("spec")
    if not isinstance(stored, dict):
        return
    was = _identity(stored)
    now = _identity(json.loads(json.dumps(parsed.model_dump(), default=str)))
    keys = [k for k in SPEC_IDENTITY if was.get(k) != now.get(k)]
    if keys:
        diff = "; ".join(f"{k}: {was.get(k)!r} there, {now.get(k)!r} here" for k in keys)
        raise ConfigError(
            f"{out}: holds the results of another campaign ({diff}); give a new --out, or a campaign file that "
            "only adds seeds, solutions or sweep values to resume this one"
        )


def run_campaign(
    spec: CampaignSpec | dict | str | Path,
    out: str | Path,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: Progress | None = None,
    *,
    retry_failed: bool = False,
) -> CampaignSummary:
    """Run (or resume) a campaign into ``out``; see the module doc. Returns what this call did."""
    report = checked_progress(progress, "run_campaign")
    parsed, base = load_spec(spec)
    trials = expand(parsed, base)
    if workers is not None and workers < 0:
        raise ConfigError(f"workers: must be >= 0, got {workers}")
    serial = scheduler == SERIAL or (scheduler is None and workers == 0)
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    db = ResultsDB(out / DB_NAME)  # first: it refuses a folder where another campaign is running
    try:
        todo, earlier = _prepare(db, parsed, trials, out, retry_failed)
        token = uuid.uuid4().hex
        write_text(out / TOKEN_FILE, token)
        ctx = {
            "out": str(out),
            "token": token,
            "keep_runs": parsed.keep_runs,
            "timeout": parsed.timeout,
            "trial_function": parsed.trial,
        }
        summary = CampaignSummary(
            out,
            out / DB_NAME,
            len(trials),
            len(trials) - len(todo),
            0,
            0,
            0,
            0.0,
            0.0,
            SERIAL if serial else (scheduler or "local"),
            1 if serial else 0,
            failed_earlier=[{"trial_id": tid, "solutions": sols} for tid, sols in earlier.items()],
        )
        if not todo:
            return summary
        rec = _Recorder(db, summary, _Progress(out, len(trials), len(todo), report), _version())
        if serial:
            _run_serial(parsed.trial, todo, ctx, rec)
        else:
            _run_on_dask(parsed.trial, todo, ctx, rec, scheduler, workers)
        summary.warnings = db.empty_metrics(parsed.metrics)
        return summary
    finally:
        db.close()


def _prepare(
    db: ResultsDB, parsed: CampaignSpec, trials: list[Trial], out: Path, retry_failed: bool
) -> tuple[list[Trial], dict[str, list[str]]]:
    """The campaign's file and its trials registered (the same campaign as before in ``out``, or a new one);
    returns the trials still to run and, per trial left as it is, the solutions that failed in an earlier
    call."""
    _check_same_spec(db, parsed, out)
    write_text(out / "campaign.json", json.dumps(parsed.model_dump(), indent=2))
    db.ensure_columns(parsed.metrics, parsed.sweep)
    db.register_trials(trials)
    db.set_meta("spec", parsed.model_dump())
    todo = _todo(trials, db, retry_failed)
    rerun = {(t.trial_id, s) for t in todo for s in t.solutions}
    campaign_ids = {t.trial_id for t in trials}
    earlier: dict[str, list[str]] = {}
    for tid, sol in sorted(db.done(("failed",))):
        if tid in campaign_ids and (tid, sol) not in rerun:
            earlier.setdefault(tid, []).append(sol)
    return todo, earlier


@dataclass
class _Recorder:
    """Each trial's result into the database, the summary and the progress, as it comes."""

    db: ResultsDB
    summary: CampaignSummary
    tally: _Progress
    version: str

    def __call__(self, trial: Trial, result: dict[str, Any]) -> None:
        self.db.record(trial, result, self.version)
        bad = [r for r in result["rows"] if r.get("status") != "ok"]
        failed = bool(bad)
        if failed:
            self.summary.failures.append(
                {
                    "trial_id": trial.trial_id,
                    "world": trial.world,
                    "seed": trial.seed,
                    "params": dict(trial.params),
                    "solutions": [r.get("solution") for r in bad],
                    "error": bad[0].get("error"),
                }
            )
        self.summary.run += 1
        self.summary.failed += int(failed)
        self.summary.ok += int(not failed)
        self.tally.step(failed)


def _run_serial(trial_function: str, todo: list[Trial], ctx: dict[str, Any], rec: _Recorder) -> None:
    try:
        warm_up(trial_function)
    except ImportError as exc:
        raise ConfigError(f"trial function {trial_function!r}: {exc}") from None
    t0 = time.perf_counter()
    for t in todo:
        rec(t, execute_trial(t.to_dict(), ctx))
    rec.summary.elapsed = time.perf_counter() - t0


def _run_on_dask(
    trial_function: str,
    todo: list[Trial],
    ctx: dict[str, Any],
    rec: _Recorder,
    scheduler: str | None,
    workers: int | None,
) -> None:
    """The trials on a Dask cluster (a local one, or the scheduler's), recorded as they complete; a worker
    whose trial overran its timeout and could not be stopped is restarted."""
    from distributed import as_completed

    summary = rec.summary
    t_start = time.perf_counter()
    client, cluster = _start_dask(scheduler, workers)
    try:
        try:
            client.run(warm_up, trial_function)
        except Exception as exc:  # the workers lack the trial function: say so once
            raise ConfigError(
                f"trial function {trial_function!r}: the workers cannot load it: {_error_text(exc)}"
            ) from None
        summary.startup = time.perf_counter() - t_start
        summary.n_workers = len(client.scheduler_info().get("workers", {}))
        t0 = time.perf_counter()
        rec.tally.t0 = t0
        run_key = uuid.uuid4().hex[:8]
        by_id = {t.trial_id: t for t in todo}
        futures = [
            client.submit(
                execute_trial, t.to_dict(), ctx, key=f"navscope-trial-{t.trial_id}-{run_key}", pure=False, retries=0
            )
            for t in todo
        ]
        ids = {f.key: t.trial_id for f, t in zip(futures, todo)}
        completed = as_completed(futures)
        del futures  # as_completed holds them; each is dropped once it is recorded
        for fut in completed:
            trial = by_id[ids[fut.key]]
            result = _result_of(fut, trial)
            del fut
            rec(trial, result)
            if result.get("stuck") and result.get("worker_address"):
                _restart_worker(client, result["worker_address"])
        summary.elapsed = time.perf_counter() - t0
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _result_of(fut: Any, trial: Trial) -> dict[str, Any]:
    """A finished future's result, or failed rows that say why it has none."""
    if fut.status == "finished":
        try:
            return dict(fut.result())
        except Exception as exc:  # e.g. a result that cannot be deserialised
            return {"rows": failed_rows(trial, _error_text(exc)), "worker": None}
    why: BaseException | None
    try:
        why = fut.exception()
    except BaseException as cancelled:  # e.g. cancelled by the scheduler
        if isinstance(cancelled, KeyboardInterrupt):
            raise
        why = cancelled
    return {"rows": failed_rows(trial, _error_text(why)), "worker": None}


def _restart_worker(client, address: str) -> None:
    """A trial past its timeout that could not be stopped keeps its worker busy: restart that worker (its
    nanny starts a fresh process). Workers without a nanny are left as they are."""
    try:
        client.restart_workers([address], timeout=60)
    except Exception as exc:  # best effort; the trial is already recorded as failed
        logging.getLogger("navscope.campaign").warning("could not restart worker %s: %s", address, exc)
