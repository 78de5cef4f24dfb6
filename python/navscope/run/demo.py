"""The end-to-end demo on the built-in world ``dm-mapping``: simulate, run every solution, evaluate, identify
the singularities, draw the figures and write the report (:mod:`navscope.run.pipeline`, the one road).

``navscope demo --out DIR`` (the README's main job) calls :func:`run_demo` and says where everything is.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from navscope.base.progress import Progress
from navscope.run.pipeline import run_pipeline, simulate_dataset

__all__ = ["DEMO_STAGES", "WORLD", "run_demo"]

WORLD = "dm-mapping"
#: the demo's stages: the testbed, then the pipeline's
DEMO_STAGES = ("simulate", "run", "evaluate", "singularities", "figures", "report")


def run_demo(
    out: str | Path,
    duration: float | None = None,
    seed: int = 1,
    progress: Progress | None = None,
    on_stage: Callable[[str, int, int], None] | None = None,
) -> dict[str, Any]:
    """Run the whole pipeline on ``dm-mapping`` into ``out``; returns the paths and summaries it made.

    ``out/dm-mapping.mcap`` is the simulated dataset, ``out/run/`` the run directory (trajectories,
    diagnostics, imu.npz, evaluation.json, errors/, singularities.json scored against the testbed's event log,
    figures/ and report.html), as the step-by-step CLI path makes it. ``on_stage(stage, index, total)`` is
    called as each of :data:`DEMO_STAGES` starts; ``progress(stage, done, total)`` (:mod:`navscope.base.progress`)
    is handed to the stages that report their progress (simulate, the solutions, the singularity detectors).
    Returns ``out``, ``dataset``, ``run`` (the run directory's path), ``rundir`` (the
    :class:`navscope.rundir.RunDir` the stages read), ``evaluation`` (the dict), ``singularities`` (the dict),
    ``figures``, ``report`` and ``timings`` (seconds per stage).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    n = len(DEMO_STAGES)
    if on_stage is not None:
        on_stage("simulate", 1, n)
    t = time.perf_counter()
    dataset = simulate_dataset(WORLD, seed=seed, duration=duration, out=out / f"{WORLD}.mcap", progress=progress)
    simulate_s = time.perf_counter() - t

    def stage(name: str, _i: int, _n: int) -> None:
        if on_stage is not None:
            on_stage(name, DEMO_STAGES.index(name) + 1, n)

    done = run_pipeline(dataset, out / "run", score=True, on_stage=stage, progress=progress)
    return {
        "out": out,
        "dataset": dataset,
        "run": done.run_dir,
        "rundir": done.run,
        "evaluation": done.evaluation,
        "singularities": done.singularities,
        "figures": done.figures,
        "report": done.report,
        "timings": {"simulate": simulate_s, **done.timings},
    }
