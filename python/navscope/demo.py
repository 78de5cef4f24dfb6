"""The end-to-end demo on the built-in world ``dm-mapping``: simulate, run every solution, evaluate, draw the
figures, identify the singularities and write the report; then say where everything is.

``navscope demo --out DIR`` (the README's main job) calls :func:`run_demo`.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import time
from pathlib import Path
from typing import Any

__all__ = ["run_demo", "WORLD"]

WORLD = "dm-mapping"


def _present(module: str) -> bool:
    """Whether a part of navscope is installed. Only absence is tolerated: once a module exists, its import
    errors and failures propagate like any other."""
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


def run_demo(out, duration: float | None = None, seed: int = 1, progress: bool = True) -> dict[str, Any]:
    """Run the whole pipeline on ``dm-mapping`` into ``out``; returns the paths and summaries it made.

    ``out/dm-mapping.mcap`` is the simulated dataset, ``out/run/`` the run directory (trajectories,
    diagnostics, imu.npz, evaluation.json, errors/, singularities.json, figures/ and report.html). The figures
    and the page come from :func:`navscope.report.build_report`, as with ``navscope report RUN``.
    """
    from rich.console import Console

    from navscope.nav import run_solutions
    from navscope.sim import simulate_to_file

    console = Console(stderr=True)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    steps: dict[str, float] = {}
    result: dict[str, Any] = {"out": out}

    t = time.perf_counter()
    console.print(
        f"[bold]1/5[/] simulating [cyan]{WORLD}[/] (seed {seed}"
        + (f", {duration:g} s" if duration is not None else ", the whole route")
        + ")"
    )
    dataset = simulate_to_file(
        WORLD, seed=seed, out=out / f"{WORLD}.mcap", duration=duration, rate_laser=10.0, progress=progress
    )
    steps["simulate"] = time.perf_counter() - t
    result["dataset"] = Path(dataset)

    t = time.perf_counter()
    console.print("[bold]2/5[/] running the navigation solutions")
    run_dir = run_solutions(dataset, out / "run", progress=progress)
    steps["run"] = time.perf_counter() - t
    result["run"] = run_dir

    t = time.perf_counter()
    console.print("[bold]3/5[/] evaluating against ground truth")
    from navscope.evaluate import evaluate_run, print_summary

    evaluation = evaluate_run(run_dir)
    print_summary(evaluation)
    steps["evaluate"] = time.perf_counter() - t
    result["evaluation"] = run_dir / "evaluation.json"

    if _present("navscope.singularity"):
        t = time.perf_counter()
        console.print("[bold]4/5[/] identifying performance singularities")
        singularity = importlib.import_module("navscope.singularity")
        with console.status("both detectors over every solution", spinner="dots"):
            found = singularity.detect_run(run_dir, score=True)
        from navscope.report.incidents import incidents_of, print_incidents

        t0 = json.loads((run_dir / "run.json").read_text(encoding="utf-8")).get("t0") or 0.0
        print_incidents(incidents_of(found, t0=float(t0)), score=found.get("score"))
        steps["singularities"] = time.perf_counter() - t
        result["singularities"] = run_dir / "singularities.json"
    else:
        console.print("[bold]4/5[/] singularities: [yellow]navscope.singularity is not installed; skipped[/]")

    # the figures and the page, by the same function as `navscope report RUN`
    t = time.perf_counter()
    console.print("[bold]5/5[/] drawing the figures and writing the report")
    from navscope.report import build_report

    with console.status("figures", spinner="dots") as status:
        result["report"] = Path(build_report(run_dir, progress=lambda what: status.update(what)))
    result["figures"] = sorted((run_dir / "figures").glob("*.png"))
    steps["report"] = time.perf_counter() - t

    result["timings"] = steps
    total = sum(steps.values())
    console.print(
        f"\n[bold green]done[/] in {total:.1f} s (" + ", ".join(f"{k} {v:.1f} s" for k, v in steps.items()) + ")"
    )
    lines = [("dataset", result["dataset"]), ("run directory", run_dir), ("evaluation", result["evaluation"])]
    lines += [("figure", p) for p in result["figures"]]
    if "singularities" in result:
        lines.append(("singularities", result["singularities"]))
    lines.append(("report (open in a browser)", result["report"]))
    for what, p in lines:
        print(f"{what:>28}: {Path(p).resolve()}")
    return result
