"""``run_solutions``: every navigation solution on one dataset, written as a run directory.

The run directory's layout, its writer (``RunWriter``) and its atomic installation (``install_run``) belong to
:mod:`navscope.rundir`; this module chooses and runs the solutions and hands their results to that writer.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow

from navscope import __version__, _core
from navscope.base.atomic import temp_sibling
from navscope.base.names import canonical_solution
from navscope.base.progress import Progress, checked_progress
from navscope.dataset import Dataset
from navscope.errors import InputError, NavscopeError
from navscope.icp.params import GUESS_POLICIES, MAP_POLICIES
from navscope.io import load
from navscope.io._common import check_streams
from navscope.nav.config import RunConfig, load_config
from navscope.nav.imports import ImportedSolution, parse_import
from navscope.nav.solutions import (
    DEFAULT_VO,
    available_solutions,
    builtin_solutions,
    failure_text,
    poses_at,
    run_solution,
    steps_of,
)
from navscope.rundir import (
    RunWriter,
    check_run_target,
    install_run,
    mount_document,
    recover_install,
    remove_tree,
    run_lock,
    write_table,
)
from navscope.trajectory import Trajectory, compose, inverse

# write_table: navscope.rundir's, failure_text: navscope.nav.solutions', kept here too
__all__ = ["run_solutions", "anchor_pose", "write_table", "failure_text"]


def _versions() -> dict[str, str]:
    return {
        "navscope": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "platform": platform.platform(),
        "core": str(_core.__version__),
        "pyarrow": pyarrow.__version__,
    }


def anchor_pose(dataset: Dataset, t: float) -> np.ndarray:
    """Where a solution whose first stamp is ``t`` starts: ground truth at t, else the encoder's, else origin."""
    for stream in (dataset.ground_truth, dataset.odom):
        if stream is not None and len(stream) > 0:
            return poses_at(stream.t, stream.poses, np.array([t]))[0]
    return np.zeros(3)


def _load(dataset_or_path, lenient: bool = False, topics=None) -> tuple[Dataset, str | None]:
    if isinstance(dataset_or_path, Dataset):
        src = dataset_or_path.meta.get("source")
        check_streams(dataset_or_path, str(src or "the dataset"))
        p = Path(src) if isinstance(src, str) and src not in ("sim", "synthetic") else None
        return dataset_or_path, (str(p.resolve()) if p is not None and p.exists() else None)
    path = Path(dataset_or_path)
    if not path.exists():
        raise InputError(f"{path}: no such dataset file or folder")
    return load(path, lenient=lenient, topics=topics), str(path.resolve())


def _select(requested, dataset: Dataset, imported: Sequence[ImportedSolution]) -> tuple[list[Any], dict[str, str]]:
    sols = available_solutions()
    for imp in imported:
        if imp.name in sols:
            raise InputError(f"--import {imp.spec}: the name {imp.name!r} is taken by a solution; choose another")
        sols[imp.name] = imp
    skipped: dict[str, str] = {}
    if requested is None:
        # by default every solution that applies, but of the built-in VO solutions only the default variants
        extra = set(builtin_solutions()) - set(DEFAULT_VO)
        names = [n for n in sols if not (n in extra and getattr(sols[n], "takes_icp_params", False))]
        chosen = []
        for n in names:
            s = sols[n]
            if s.applies(dataset):
                chosen.append(s)
            else:
                skipped[n] = _why_not(s, dataset)
        return chosen, skipped
    if isinstance(requested, str):
        requested = [r.strip() for r in requested.split(",") if r.strip()]
    requested = list(requested) + [imp.name for imp in imported if imp.name not in requested]
    chosen = []
    for given in requested:
        n = canonical_solution(given, sols)  # one name per solution: aliases accepted, "did you mean" on a typo
        s = sols[n]
        if s.applies(dataset):
            if s not in chosen:
                chosen.append(s)
        else:
            skipped[n] = _why_not(s, dataset)
    if not chosen:
        raise InputError(
            f"none of the solutions {', '.join(requested)} applies to this dataset: "
            + "; ".join(f"{k}: {v}" for k, v in skipped.items())
        )
    return chosen, skipped


def _why_not(sol: Any, dataset: Dataset) -> str:
    f = getattr(sol, "why_not", None)
    return f(dataset) if callable(f) else "applies() is false for this dataset"


def _checked(traj: Trajectory, name: str) -> Trajectory:
    """A solution's trajectory as the run writes it: finite stamps required, non-finite poses invalid."""
    t = np.asarray(traj.t, dtype=float)
    if t.size == 0:
        raise NavscopeError(f"solution {name!r} returned an empty trajectory")
    if not np.all(np.isfinite(t)):
        raise NavscopeError(f"solution {name!r}: {int((~np.isfinite(t)).sum())} non-finite timestamps")
    valid = np.asarray(traj.valid, dtype=bool) & np.all(np.isfinite(traj.poses), axis=1)
    if not valid.any():
        raise NavscopeError(f"solution {name!r}: no finite pose in its trajectory")
    return Trajectory(t, traj.poses, valid, name)


def _anchor(traj: Trajectory, dataset: Dataset) -> Trajectory:
    if len(traj) == 0:
        return traj
    first = int(np.flatnonzero(traj.valid)[0]) if traj.valid.any() else 0
    a = anchor_pose(dataset, float(traj.t[first]))
    change = compose(a, inverse(traj.poses[first]))
    out = traj.transformed(change)
    out.name = traj.name
    return out


def _world_columns(diagnostics: Any, traj: Trajectory, mount: np.ndarray) -> dict[str, Any]:
    """A scan matcher's diagnostics with its weak direction in the world frame too: ``weak_x``, ``weak_y`` (in
    the earlier scan's laser frame, one row per scan pair) give ``weak_world_x``, ``weak_world_y``."""
    diag = dict(diagnostics or {})
    if diag and "weak_x" in diag:
        # the weak direction is in the model (earlier) scan's laser frame: rotate by that laser's world heading
        heading = traj.poses[:-1, 2] + mount[2]
        wx = np.asarray(diag["weak_x"], dtype=float)
        wy = np.asarray(diag["weak_y"], dtype=float)
        c, s = np.cos(heading), np.sin(heading)
        diag["weak_world_x"] = c * wx - s * wy
        diag["weak_world_y"] = s * wx + c * wy
    return diag


def run_solutions(
    dataset_or_path,
    out,
    solutions=None,
    config=None,
    guess_policy: str | None = None,
    imports: Iterable[str] = (),
    progress: Progress | None = None,
    lenient: bool = False,
    topics=None,
    map_policy: str | None = None,
) -> Path:
    """Run navigation solutions on a dataset and write the run directory ``out``; returns its path.

    ``solutions``: names (a list or a comma-separated string); default all that apply: ``ground-truth``,
    ``encoder``, ``ins``, the default VO variants and every installed or registered plug-in. ``config``: a
    YAML file (or mapping) of IcpParams overrides per VO variant and plug-in sections (see
    :mod:`navscope.nav.config`). ``guess_policy``: every VO's first guess per step (IcpParams.guess_policy, over
    the configuration's), ``robust`` (the default: the encoder, checked against the constant-velocity
    prediction), ``encoder``, ``constant-velocity`` or ``none``; None keeps the configured one.
    ``imports``: ``NAME=FILE`` external trajectories. ``lenient``: read the dataset with
    ``navscope.io.load(..., lenient=True)`` (bad records skipped and counted in the warnings); ``topics``: the
    dataset's topics, as ``navscope.io.load`` takes them (``navscope run --topic``). ``map_policy``:
    what every VO solution matches each scan against, ``none`` (the scan before it) or ``local`` (a local map of
    keyframes, :mod:`navscope.nav.solutions` ``MAP_VO``); None keeps each solution's own.
    ``progress(solution, done, total)`` (:mod:`navscope.base.progress`): each solution is a stage, counted in scan
    pairs for a VO solution and as one step for any other; a solution that finished ends with ``done == total``.

    A solution that fails (it raises, or returns no usable trajectory) is recorded in run.json's
    ``solution_status`` as ``{"status": "failed", "error": ...}`` (the others ``{"status": "ok"}``) and in its
    warnings, and the run keeps the other solutions; when every solution fails, nothing is written and the error
    is raised (an :class:`InputError` when every failure is one).

    The run is written into a temporary folder next to ``out`` and put in place only when it is complete: a
    run that fails leaves an earlier run in ``out`` as it was.
    """
    if guess_policy is not None and guess_policy not in GUESS_POLICIES:
        raise InputError(f"unknown guess policy {guess_policy!r}; use one of: {', '.join(GUESS_POLICIES)}")
    if map_policy is not None and map_policy not in MAP_POLICIES:
        raise InputError(f"unknown map {map_policy!r}; use one of: {', '.join(MAP_POLICIES)}")
    report = checked_progress(progress, "run_solutions")
    target = Path(out)
    real = Path(os.path.realpath(target))  # a symbolic link to a run: the run it points to is replaced
    check_run_target(real)
    with ExitStack() as held:
        with _writing(target):
            held.enter_context(run_lock(real))  # held until the run is installed (or has failed)
            recovered = recover_install(real)  # an interrupted earlier run: its state finished or undone first
        check_run_target(real)
        _run_locked(
            dataset_or_path,
            real,
            solutions,
            config,
            guess_policy,
            imports,
            report,
            lenient,
            recovered,
            topics,
            map_policy,
        )
    return target


@contextmanager
def _writing(target: Path) -> Iterator[None]:
    """An OSError of writing the run directory as an InputError naming the path."""
    try:
        yield
    except OSError as exc:
        raise InputError(
            f"{exc.filename or target}: cannot write the run directory: {exc.strerror or exc}; "
            "check the path and its permissions"
        ) from None


def _run_locked(
    dataset_or_path,
    real,
    solutions,
    config,
    guess_policy,
    imports,
    report,
    lenient,
    recovered,
    topics=None,
    map_policy: str | None = None,
) -> None:
    imported = [parse_import(s) for s in (imports or ())]
    dataset, dataset_path = _load(dataset_or_path, lenient=lenient, topics=topics)
    chosen, skipped = _select(solutions, dataset, imported)
    sols_all = {**available_solutions(), **{imp.name: imp for imp in imported}}
    vo_names = {n for n, s in sols_all.items() if getattr(s, "takes_icp_params", False)}
    cfg: RunConfig = load_config(config, known=set(sols_all), vo_names=vo_names, solutions=sols_all)
    run_level = {k: v for k, v in (("guess_policy", guess_policy), ("map", map_policy)) if v is not None}
    warnings: list[str] = list(dataset.meta.get("warnings", []) or [])
    policies = {
        {**cfg.for_solution(s), **run_level}.get("guess_policy", "robust")
        for s in chosen
        if getattr(s, "takes_icp_params", False)
    }
    if policies & {"encoder", "robust"} and dataset.odom is None:
        warnings.append(
            "no encoder odometry in the dataset: the VO starts each step from its constant-velocity "
            "prediction (robust) or from zero motion (encoder)"
        )

    warnings += recovered
    stage = temp_sibling(real, "new")
    with _writing(real):
        try:
            stage.mkdir(parents=True)
            _write_run(dataset, dataset_path, stage, chosen, skipped, cfg, run_level, warnings, report)
            install_run(stage, real)
        except BaseException:
            remove_tree(stage)
            raise


def _write_run(
    dataset: Dataset,
    dataset_path: str | None,
    out: Path,
    chosen: list[Any],
    skipped: dict[str, str],
    cfg: RunConfig,
    run_level: dict[str, Any],
    warnings: list[str],
    progress: Progress | None,
) -> None:
    """Write a whole run into the (new, empty) folder ``out``; ``run_level``: the run's own IcpParams overrides
    of every solution that takes them (``guess_policy``, ``map``)."""
    writer = RunWriter(out)
    mount = np.asarray(dataset.laser_mount, dtype=float)

    if dataset.scans is not None and len(dataset.scans):
        writer.scans(dataset.scans)
    imu_file = writer.imu(dataset.imu) if dataset.imu is not None and len(dataset.imu) else None

    timings: dict[str, float] = {}
    sol_meta: dict[str, Any] = {}
    status: dict[str, dict[str, str]] = {}
    errors: list[BaseException] = []
    for sol in chosen:
        sconf = cfg.for_solution(sol)
        if getattr(sol, "takes_icp_params", False):
            sconf = {**sconf, **run_level}
        try:
            sol_meta[sol.name], more = _write_solution(writer, sol, dataset, sconf, mount, timings, progress)
        except Exception as exc:  # the solution failed: recorded, and the run keeps the others
            errors.append(exc)
            status[sol.name] = {"status": "failed", "error": _error_text(sol.name, exc)}
            warnings.append(f"{sol.name}: failed: {status[sol.name]['error']}")
            continue
        status[sol.name] = {"status": "ok"}
        warnings += more
    written = list(sol_meta)
    if not written:
        _raise_all_failed(errors, status)

    fmt = dataset.meta.get("format")
    if fmt is None and dataset_path is not None:
        fmt = Path(dataset_path).suffix.lstrip(".") or "folder"
    run = {
        "dataset": dataset_path,
        "dataset_format": str(fmt or "memory"),
        "world_name": dataset.meta.get("world_name"),
        "seed": (int(dataset.meta["seed"]) if dataset.meta.get("seed") is not None else None),
        "has_ground_truth": dataset.ground_truth is not None and len(dataset.ground_truth) > 0,
        "solutions": written,
        "solution_status": status,
        "config": {
            "guess_policy": run_level.get("guess_policy"),
            **cfg.to_dict(),
            "vo_params": {n: m.get("params", {}) for n, m in sol_meta.items() if "variant" in m},
        },
        "versions": _versions(),
        "timings_s": timings,
        "laser_mount": mount_document(mount),
        "events": [e.to_dict() for e in dataset.events],
        "t0_s": float(dataset.scans.t[0]) if dataset.scans is not None and len(dataset.scans) else None,
        "imu": imu_file,
        "world": dataset.meta.get("world"),
        "solution_meta": sol_meta,
        "skipped": skipped,
        "warnings": warnings,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    writer.run_json(run)


def _write_solution(
    writer: RunWriter,
    sol: Any,
    dataset: Dataset,
    config: dict[str, Any],
    mount: np.ndarray,
    timings: dict[str, float],
    progress: Progress | None,
) -> tuple[dict[str, Any], list[str]]:
    """Run one solution and write its trajectory and tables; its run.json entry and its warnings."""
    name = sol.name
    steps = steps_of(sol, dataset)
    if progress is not None:
        progress(name, 0, steps)
    t_start = time.perf_counter()
    res = run_solution(sol, dataset, config, _pair_counter(progress, name, steps) if progress is not None else None)
    timings[name] = round(time.perf_counter() - t_start, 6)
    traj = _anchor(_checked(res.trajectory, name), dataset)
    diag = _world_columns(res.diagnostics, traj, mount)
    writer.trajectory(traj, name)
    if diag:
        writer.diagnostics(name, diag)
    if res.iterations:
        writer.iterations(name, res.iterations)
    meta = dict(res.meta)
    if not type(sol).__module__.startswith("navscope."):  # a plug-in: where it comes from
        meta["plugin"] = f"{type(sol).__module__}.{type(sol).__qualname__}"
    meta["n_poses"] = int(len(traj))
    if progress is not None:
        progress(name, steps, steps)
    return meta, list(res.warnings)


def _error_text(name: str, exc: BaseException) -> str:
    """A failed solution's error as run.json and the CLI say it (the class named when it is not ours)."""
    if isinstance(exc, NavscopeError):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


def _raise_all_failed(errors: list[BaseException], status: dict[str, dict[str, str]]) -> None:
    """Every solution failed: nothing to write; the one error as it was, or all of them named."""
    if len(errors) == 1 and isinstance(errors[0], NavscopeError):
        raise errors[0]
    text = "; ".join(f"{n}: {s.get('error')}" for n, s in status.items())
    if errors and all(isinstance(e, InputError) for e in errors):
        raise InputError(f"every solution failed: {text}")
    raise NavscopeError(f"every solution failed: {text}") from (errors[0] if errors else None)


def _pair_counter(progress: Progress, name: str, total: int) -> Callable[[int], None]:
    """The VO's ``progress(n)`` (n more scan pairs matched) as calls of ``progress(name, done, total)``."""
    done = [0]

    def advance(n: int) -> None:
        done[0] = min(done[0] + int(n), total)
        progress(name, done[0], total)

    return advance
