"""The one road through navscope: dataset -> run -> evaluate -> singularities -> figures -> report.

The demo, the campaign trials and the test specifications all go through :func:`run_pipeline`; each stage reads
what the one before it wrote into the run directory (or, for the dataset, what is handed over in memory) and
never runs an earlier stage again. One :class:`navscope.rundir.RunDir` goes from stage to stage: every artifact
of the run is read from disk once per road, by the first stage that needs it, and what a stage writes (the
evaluation) it hands to the next in memory. A caller stops the road early with ``until`` (a campaign trial needs no
figures) and watches it with ``on_stage``, a callback ``(stage, index, total)`` called as each stage starts;
nothing here prints.

``simulate_dataset`` is the testbed's stage in front of the road: a world to a dataset in memory or in a file.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, overload

from navscope.base.progress import Progress, checked_progress
from navscope.dataset import Dataset
from navscope.errors import ConfigError
from navscope.evaluate import evaluate_run
from navscope.nav import run_solutions
from navscope.report import build_report
from navscope.report.build import draw_figures
from navscope.rundir import RunDir
from navscope.singularity import detect_run
from navscope.singularity.records import Singularities

__all__ = ["STAGES", "PipelineResult", "StageCallback", "run_pipeline", "simulate_dataset"]

#: the stages after the dataset, in the order they run
STAGES = ("run", "evaluate", "singularities", "figures", "report")

#: ``on_stage(stage, index, total)``: ``stage`` starts; ``index`` counts from 1 to ``total``
StageCallback = Callable[[str, int, int], None]


@dataclass
class PipelineResult:
    """What the road made: the run directory and what each stage that ran returned or wrote."""

    run_dir: Path
    #: the run as the stages read it (each artifact read once)
    run: RunDir
    evaluation: dict[str, Any] | None = None
    singularities: Singularities | None = None
    figures: list[Path] = field(default_factory=list)
    report: Path | None = None
    #: seconds spent in each stage that ran, in order
    timings: dict[str, float] = field(default_factory=dict)


@overload
def simulate_dataset(
    world: Any,
    seed: int = ...,
    duration: float | None = ...,
    overrides: Mapping[str, Any] | None = ...,
    out: None = ...,
    rate_laser: float = ...,
    progress: Progress | None = ...,
) -> Dataset: ...


@overload
def simulate_dataset(
    world: Any,
    seed: int = ...,
    duration: float | None = ...,
    overrides: Mapping[str, Any] | None = ...,
    *,
    out: str | Path,
    rate_laser: float = ...,
    progress: Progress | None = ...,
) -> Path: ...


def simulate_dataset(
    world: Any,
    seed: int = 0,
    duration: float | None = None,
    overrides: Mapping[str, Any] | None = None,
    out: str | Path | None = None,
    rate_laser: float = 10.0,
    progress: Progress | None = None,
) -> Dataset | Path:
    """The testbed: ``world`` (a built-in name, a YAML path or text, a World) to a reference dataset, in memory
    (``out`` None) or written to the ``.mcap`` file ``out`` (its path is returned). ``progress``: see
    :func:`navscope.sim.simulate`."""
    from navscope.sim import simulate, simulate_to_file

    ov = dict(overrides) if overrides else None
    if out is None:
        return simulate(world, seed=seed, duration=duration, rate_laser=rate_laser, overrides=ov, progress=progress)
    return Path(
        simulate_to_file(
            world, seed=seed, out=out, duration=duration, rate_laser=rate_laser, progress=progress, overrides=ov
        )
    )


def run_pipeline(
    dataset: Dataset | str | Path,
    run_dir: str | Path,
    *,
    solutions: Sequence[str] | None = None,
    config: Any = None,
    guess_policy: str | None = None,
    relations: str | Path | None = None,
    score: bool = False,
    detect_params: Mapping[str, Any] | None = None,
    until: str = "report",
    on_stage: StageCallback | None = None,
    progress: Progress | None = None,
) -> PipelineResult:
    """Run the stages from ``run`` to ``until`` (one of :data:`STAGES`) on ``dataset`` into ``run_dir``.

    ``solutions``, ``config`` and ``guess_policy`` go to the navigation solutions (``navscope.nav.run_solutions``;
    ``guess_policy`` None keeps the configured one); ``relations`` (a relations file) makes the relations the reference of
    the evaluation and the singularities; ``score`` scores the singularities against the testbed's event log;
    ``detect_params`` are the detectors' parameters (``navscope.singularity.detect``).
    ``progress(stage, done, total)`` (:mod:`navscope.base.progress`) is handed to the stages that report their
    progress: the solutions (one stage per solution), the singularity detectors (``meta-data``,
    ``ground-truth`` or ``relations``) and the report (``drill-downs``, ``page``); ``on_stage`` tells which pipeline stage the calls belong to.
    """
    if until not in STAGES:
        raise ConfigError(f"until={until!r}: expected one of {', '.join(STAGES)}")
    todo = STAGES[: STAGES.index(until) + 1]
    progress = checked_progress(progress, "run_pipeline")

    def stage(name: str) -> float:
        if on_stage is not None:
            on_stage(name, todo.index(name) + 1, len(todo))
        return time.perf_counter()

    t = stage("run")
    kw: dict[str, Any] = {"solutions": list(solutions) if solutions is not None else None, "config": config}
    if guess_policy is not None:
        kw["guess_policy"] = guess_policy
    # the one run object handed from stage to stage: each artifact is read from disk once, by the first stage
    # that needs it, and what a stage writes it hands over in memory
    rd = RunDir(run_solutions(dataset, run_dir, progress=progress, **kw))
    result = PipelineResult(run_dir=rd.path, run=rd)
    result.timings["run"] = time.perf_counter() - t

    if "evaluate" in todo:
        t = stage("evaluate")
        result.evaluation = evaluate_run(rd, relations=relations)
        result.timings["evaluate"] = time.perf_counter() - t

    if "singularities" in todo:
        t = stage("singularities")
        ds = dataset if isinstance(dataset, Dataset) else None
        result.singularities = detect_run(
            rd, score=score, params=detect_params, dataset=ds, relations=relations, progress=progress
        )
        result.timings["singularities"] = time.perf_counter() - t

    if "figures" in todo:
        t = stage("figures")
        result.figures = list(draw_figures(rd))
        result.timings["figures"] = time.perf_counter() - t

    if "report" in todo:
        t = stage("report")
        result.report = Path(build_report(rd, figures=False, progress=progress))
        result.timings["report"] = time.perf_counter() - t
    return result
