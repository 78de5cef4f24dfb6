"""Figures of the singularities of a run (written to ``RUN/figures/``, in the formats of
:class:`navscope.viz.output.FigureOutput`).

* ``singularities_errors.png``: each solution's position and heading error (``RUN/errors/``, else computed from
  the trajectories; on a real log with relations only, its local relations' errors) over time since the first
  scan, one panel and scale per solution, with its singularity windows shaded, coloured by cause;
* ``singularities_trajectory.png``: each solution's own path (ground truth dashed beneath), coloured by the
  severity of its own windows, its singularities marked where it was, by cause;
* ``singularities_degeneracy.png``: the weak direction of each VO solution's geometry drawn along the path,
  as a segment through each scan position whose length grows with log10 of the condition number (highlighted
  where the monitor calls the geometry degenerate).
"""

from __future__ import annotations

import sys
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path

import numpy as np

from navscope.errors import InputError
from navscope.rundir import (
    RunData,
    RunDir,
    load_run,
)
from navscope.singularity.monitor import MonitorParams
from navscope.singularity.records import Singularities
from navscope.trajectory import compose, inverse, relative
from navscope.viz.figures import relation_errors
from navscope.viz.output import FigureOutput
from navscope.viz.palette import CAUSE_COLOURS

__all__ = ["make_singularity_figures", "CAUSE_COLORS"]

#: the colour of each cause: the one palette (navscope.viz.palette)
CAUSE_COLORS = CAUSE_COLOURS


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def make_singularity_figures(
    run_dir: str | Path | RunDir,
    result: Singularities | None = None,
    out: Path | None = None,
    output: FigureOutput | None = None,
    rd: RunData | None = None,
    workers: int | None = None,
) -> list[Path]:
    """Write the singularity figures of a run (a path or a :class:`navscope.rundir.RunDir`; ``output``: formats
    and dpi, PNG at 110 dpi by default) and return their paths (the first format's); ``result``: the
    singularities (``RunDir.singularities`` by default: a run without them is refused with the command that
    identifies them, ``navscope singularities RUN``); ``rd``: the run already loaded (by
    :func:`navscope.singularity.detect.detect_run_data`), else ``run_dir`` read through a RunDir;
    ``workers``: processes to draw them in, one figure each (default 1: in this process; 0: the cores, on
    Linux)."""
    rd = load_run(rd if rd is not None else run_dir)
    if result is None:
        result = rd.singularities
    if result is None:
        raise InputError(
            f"{rd.singularities_path}: missing; identify the singularities first (`navscope singularities {rd.path}`)"
        )
    with SingularityFigures(rd, out, output, workers) as figures:
        return figures.finish(result)


class SingularityFigures:
    """The singularity figures of a loaded run, started before its singularities are known: the figure that
    needs none of them (the geometry's weak direction) is drawn at once, and the processes that draw the
    others import matplotlib meanwhile, so that drawing overlaps the detectors on a second core
    (``navscope singularities``: the detectors run in one process). ``finish(result)`` draws the rest and
    returns the paths (the first format's), in the order of :func:`make_singularity_figures`. ``workers`` as
    there (1 or None: everything in this process, in ``finish``). The run's evaluation and error tables are read
    before any fork, so that the workers inherit them."""

    def __init__(
        self, rd: RunData, out: Path | None = None, output: FigureOutput | None = None, workers: int | None = None
    ) -> None:
        self.rd = rd
        self.output = output or FigureOutput()
        self.out = Path(out) if out is not None else rd.figures_dir
        self.out.mkdir(parents=True, exist_ok=True)
        self.evaluation = rd.evaluation
        self.errors = rd.errors
        self.rel = relation_errors(rd, self.evaluation) if not self.errors else {}
        self.nproc = _processes(workers, 3 if rd.diagnostics else 2)
        self._pool: ProcessPoolExecutor | None = None
        self._degeneracy: Future | None = None

    def __enter__(self) -> SingularityFigures:
        if self.nproc > 1:
            import multiprocessing

            global _FORK_FIGURES
            _FORK_FIGURES = self
            pool = self._pool = ProcessPoolExecutor(
                self.nproc, mp_context=multiprocessing.get_context("fork"), initializer=_import_matplotlib
            )
            try:
                # the first job forks every worker (fork context): each inherits the run and imports matplotlib
                # while the caller works
                if self.rd.diagnostics:
                    self._degeneracy = pool.submit(_figure, "degeneracy", None)
                else:
                    pool.submit(_import_matplotlib)
            except BaseException:
                self.__exit__(*sys.exc_info())
                raise
        return self

    def __exit__(self, *exc) -> None:
        global _FORK_FIGURES
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=exc[0] is not None)
            self._pool = None
        _FORK_FIGURES = None

    def draw(self, which: str, events: list | None) -> Path | None:
        """One figure, in this process."""
        rd, out, output = self.rd, self.out, self.output
        if which == "errors":
            return _errors(rd, events, out / "singularities_errors.png", output, self.evaluation, self.errors, self.rel)
        if which == "trajectory":
            return _trajectory(rd, events, out / "singularities_trajectory.png", output)
        return _degeneracy(rd, out / "singularities_degeneracy.png", output)

    def finish(self, result: Singularities) -> list[Path]:
        events = list(result.events)
        if self._pool is None:
            paths = [self.draw("errors", events), self.draw("trajectory", events)]
            if self.rd.diagnostics:
                paths.append(self.draw("degeneracy", None))
        else:
            jobs = [self._pool.submit(_figure, w, events) for w in ("errors", "trajectory")]
            if self._degeneracy is not None:
                jobs.append(self._degeneracy)
            paths = [j.result() for j in jobs]
        return [p for p in paths if p is not None]


# the figures being drawn, inherited by forked workers (never pickled: only the events are)
_FORK_FIGURES: SingularityFigures | None = None


def _import_matplotlib() -> None:
    _plt()


def _figure(which: str, events: list | None) -> Path | None:
    assert _FORK_FIGURES is not None
    return _FORK_FIGURES.draw(which, events)


def _processes(workers: int | None, n: int) -> int:
    """How many processes draw ``n`` figures: 1 for None (in this process) and off Linux (fork), else
    ``workers`` (0: the cores), at most one per figure."""
    import os

    if workers is not None and int(workers) <= 0:
        workers = os.cpu_count() or 1
    return 1 if workers is None or sys.platform != "linux" else max(1, min(int(workers), n))


def _error_series(rd, sol, errors):
    tab = errors.get(sol)
    if tab is not None:
        return tab["t"], tab["err_pos_m"], np.abs(tab["err_heading_deg"])
    gt, tr = rd.ground_truth, rd.trajectories.get(sol)
    if gt is None or tr is None:
        return None
    g = gt.interpolate(tr.t)
    al = compose(compose(g[0], inverse(tr.poses[0])), tr.poses)
    e = relative(g, al)
    return tr.t, np.hypot(e[:, 0], e[:, 1]), np.degrees(np.abs(e[:, 2]))


def _errors(rd, events, path: Path, output: FigureOutput, evaluation, errors, rel):
    """One panel per solution (its own scale): its error against the reference (``errors``, as
    :func:`navscope.rundir.read_errors` reads them) with its singularity windows shaded by cause; on a real log
    with relations only, its local relations' errors (``rel``); without either, the windows alone on a time
    axis (said in the panel)."""
    plt = _plt()
    from matplotlib.patches import Patch

    sols = [s for s in rd.solutions if s != "ground-truth"]
    with_ev = {e.solution for e in events}
    has_ref = rd.ground_truth is not None or bool(errors) or bool(rel)
    sols = [s for s in sols if s in with_ev or has_ref][:8]
    if not sols:
        return None
    t0 = _t0(rd)
    fig, axes = plt.subplots(len(sols), 1, figsize=(10, 1.9 * len(sols) + 0.9), sharex=True, squeeze=False)
    causes_seen: set[str] = set()
    for ax, sol in zip(axes[:, 0], sols):
        ser = _error_series(rd, sol, errors)
        if ser is not None:
            t, ep, eh = ser
            t = np.asarray(t, dtype=float) - t0
            ax.plot(t, ep, color="k", lw=1.0)
            ax2 = ax.twinx()
            ax2.plot(t, eh, color="0.45", ls=":", lw=0.9)
            ax2.set_ylabel("heading [deg]", fontsize=7, color="0.35")
            ax2.tick_params(labelsize=7)
            per_pair = "scored" in (errors.get(sol) or {})
            ax.set_ylabel(f"{sol}\n{'per-pair error' if per_pair else 'position'} [m]", fontsize=8)
        elif sol in rel:
            r = rel[sol]
            ax.plot(r["t"] - t0, r["trans_m"], ".", ms=3, color="k")
            ax2 = ax.twinx()
            ax2.plot(r["t"] - t0, r["rot_deg"], ".", ms=2, color="0.5", alpha=0.8)
            ax2.set_ylabel("relation [deg]", fontsize=7, color="0.35")
            ax2.tick_params(labelsize=7)
            ax.set_ylabel(f"{sol}\nrelation [m]", fontsize=8)
        else:
            ax.set_yticks([])
            ax.set_ylabel(sol, fontsize=8)
            ax.text(0.99, 0.9, "no reference: windows only", ha="right", va="top", fontsize=7, transform=ax.transAxes)
        spans: dict[str, list[tuple[float, float]]] = {}
        for e in events:
            if e.solution == sol:
                spans.setdefault(e.cause, []).append((e.t_start_s - t0, max(e.t_end_s - e.t_start_s, 1e-3)))
        for c, sp in spans.items():  # one collection per cause: a long log has hundreds of windows
            ax.broken_barh(
                sp, (0, 1), transform=ax.get_xaxis_transform(), color=CAUSE_COLORS.get(c, "#7f7f7f"), alpha=0.3
            )
        causes_seen |= set(spans)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.25)
    axes[-1, 0].set_xlabel(f"time since first scan [s]  (t0 = {t0:.3f} s)")
    what = (
        "error against the reference (black: position, grey dotted: heading)"
        if (rd.ground_truth is not None or errors)
        else "local relation errors (black: translation, grey: rotation)"
        if rel
        else "singularity windows"
    )
    fig.suptitle(f"Each solution's {what}, its own scale; shaded: its singularity windows by cause", fontsize=10)
    handles = [Patch(color=CAUSE_COLORS.get(c, "#7f7f7f"), alpha=0.4, label=c) for c in sorted(causes_seen)]
    if handles:
        fig.legend(
            handles=handles, loc="lower center", ncol=min(5, len(handles)), fontsize=7, frameon=False, title="cause"
        )
    # fixed margins in inches (tight_layout measures every tick label: a third of the figure's time)
    W, H = fig.get_size_inches()
    fig.subplots_adjust(
        left=0.95 / W, right=1 - 0.6 / W, top=1 - 0.45 / H, bottom=(0.5 + (0.55 if handles else 0.0)) / H, hspace=0.18
    )
    path = output.save(fig, path)
    plt.close(fig)
    return path


def _t0(rd) -> float:
    """The first scan's stamp (the origin of the times shown), else the earliest pose's."""
    t0 = rd.run.get("t0_s")
    if isinstance(t0, (int, float)) and not isinstance(t0, bool):
        return float(t0)
    grid = rd.grid()
    if grid is not None and grid.size:
        return float(grid.min())
    starts = [float(tr.t.min()) for tr in rd.trajectories.values() if len(tr)]
    return min(starts) if starts else 0.0


def _path_of(rd):
    for name in ("ground-truth", "encoder", "ins"):
        if name in rd.trajectories:
            return rd.trajectories[name]
    return next(iter(rd.trajectories.values()), None)


def _trajectory(rd, events, path: Path, output: FigureOutput):
    """One panel per solution with singularities: its own path (ground truth dashed beneath, where the run
    has it), coloured by the severity of its own windows, its singularities marked where it was, by cause."""
    plt = _plt()
    from matplotlib.lines import Line2D

    names = [s for s in rd.solutions if s != "ground-truth" and s in rd.trajectories]
    mine = {s: [e for e in events if e.solution == s] for s in names}
    names = [s for s in names if mine[s]][:8]
    if not names:
        tr = _path_of(rd)
        if tr is None:
            return None
        names = [tr.name or next(iter(rd.trajectories))]
        mine = {names[0]: []}
    cols = min(len(names), 3 if len(names) <= 6 else 4)
    rows = int(np.ceil(len(names) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.9 * cols, 4.4 * rows + 0.6), squeeze=False)
    gt = rd.ground_truth
    causes_seen: set[str] = set()
    sc = None
    vmax = max([float(e.severity) for e in events] + [1.0])
    for ax, sol in zip(axes.flat, names):
        tr = rd.file_order.get(sol) or rd.trajectories[sol]
        if gt is not None and sol != "ground-truth":
            ax.plot(gt.xy[:, 0], gt.xy[:, 1], color="0.55", lw=0.8, ls="--", zorder=1)
        ax.plot(tr.xy[:, 0], tr.xy[:, 1], color="0.8", lw=2, zorder=1)
        sev = np.zeros(len(tr))
        for e in mine[sol]:
            m = (tr.t >= e.t_start_s) & (tr.t <= e.t_end_s)
            sev[m] = np.maximum(sev[m], float(e.severity))
        m = sev > 0
        if m.any():
            sc = ax.scatter(tr.xy[m, 0], tr.xy[m, 1], c=sev[m], cmap="inferno_r", vmin=0.0, vmax=vmax, s=6, zorder=2)
        if mine[sol]:  # each singularity where this solution itself was at its peak (one collection)
            p = tr.interpolate(np.array([float(e.t_peak_s) for e in mine[sol]]))
            c = [CAUSE_COLORS.get(e.cause, "k") for e in mine[sol]]
            ax.scatter(p[:, 0], p[:, 1], s=40, facecolors="none", edgecolors=c, linewidths=1.2, zorder=3)
            causes_seen |= {e.cause for e in mine[sol]}
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]", fontsize=8)
        ax.set_ylabel("y [m]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_title(f"{sol}: {len(mine[sol])} singularities", fontsize=9)
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    handles = [Line2D([], [], color="0.8", lw=2, label="the solution's own path")]
    if gt is not None:
        handles.append(Line2D([], [], color="0.55", lw=0.8, ls="--", label="ground truth"))
    handles += [
        Line2D([], [], marker="o", ls="", markerfacecolor="none", markeredgecolor=CAUSE_COLORS.get(c, "k"), label=c)
        for c in sorted(causes_seen)
    ]
    bottom = 0.2 if rows == 1 else 0.12
    fig.subplots_adjust(left=0.06, right=0.87, top=0.9, bottom=bottom, hspace=0.35, wspace=0.3)
    fig.legend(
        handles=handles,
        loc="lower center",
        bbox_to_anchor=(0.46, 0.0),
        ncol=min(6, len(handles)),
        fontsize=7,
        frameon=False,
    )
    if sc is not None:  # the colour scale in its own column, beside the panels
        cax = fig.add_axes((0.9, bottom + 0.05, 0.012, 0.9 - bottom - 0.1))
        fig.colorbar(sc, cax=cax, label="severity (x the detection threshold)")
    fig.suptitle("Each solution's own path, coloured by the severity of its own singularities", fontsize=10)
    path = output.save(fig, path)
    plt.close(fig)
    return path


def _degeneracy(rd, path: Path, output: FigureOutput):
    plt = _plt()
    from matplotlib.collections import LineCollection

    sols = sorted(rd.diagnostics)[:6]
    base = _path_of(rd)
    p = MonitorParams()
    fig, axes = plt.subplots(1, len(sols), figsize=(4.2 * len(sols), 4.4), squeeze=False)
    for ax, sol in zip(axes[0], sols):
        tab = rd.diagnostics[sol]
        if "t" not in tab or "weak_world_x" not in tab:
            ax.set_title(f"{sol}: no weak direction")
            continue
        t = np.asarray(tab["t"], float)
        src = base if base is not None else rd.trajectories.get(sol)
        if src is None:
            continue
        xy = src.interpolate(t)[:, :2]
        ax.plot(src.xy[:, 0], src.xy[:, 1], color="0.85", lw=1.5)
        cond = np.asarray(tab.get("condition", np.ones_like(t)), float)
        wx, wy = np.asarray(tab["weak_world_x"], float), np.asarray(tab["weak_world_y"], float)
        wth = np.abs(np.asarray(tab.get("weak_theta", np.zeros_like(t)), float))
        e0 = np.asarray(tab.get("eig0", np.full_like(t, np.nan)), float) / np.maximum(
            np.asarray(tab.get("n_valid", np.ones_like(t)), float), 1
        )
        deg = (cond > p.condition_max) | (e0 < p.eig_min)
        span = max(np.ptp(src.xy[:, 0]), np.ptp(src.xy[:, 1]), 1.0)
        L = 0.02 * span * np.clip(np.log10(np.maximum(cond, 1.0)), 0.2, 6.0)
        step = max(1, len(t) // 250)
        idx = np.arange(0, len(t), step)
        idx = idx[np.isfinite(wx[idx]) & np.isfinite(wy[idx]) & (wth[idx] < 0.7)]
        nrm = np.hypot(wx[idx], wy[idx])
        nrm[nrm == 0] = 1.0
        d = np.column_stack([wx[idx], wy[idx]]) / nrm[:, None] * L[idx, None]
        segs = np.stack([xy[idx] - d, xy[idx] + d], axis=1)
        for mask, col, lw in ((~deg[idx], "0.55", 0.6), (deg[idx], "#9467bd", 1.6)):  # one collection each
            if mask.any():
                ax.add_collection(LineCollection(segs[mask], colors=col, linewidths=lw))
        rot = deg & (wth >= 0.7)
        if rot.any():
            ax.scatter(xy[rot, 0], xy[rot, 1], s=12, facecolors="none", edgecolors="#9467bd")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"{sol}: weak direction ({int(deg.sum())}/{len(t)} degenerate)", fontsize=8)
        ax.set_xlabel("x [m]", fontsize=8)
        ax.set_ylabel("y [m]", fontsize=8)
        ax.tick_params(labelsize=7)
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color="0.85", lw=1.5, label=f"path ({base.name if base is not None else 'the solution'})"),
        Line2D([], [], color="0.55", lw=0.6, label="weak direction; length ~ log10(condition number)"),
        Line2D([], [], color="#9467bd", lw=1.6, label="degenerate (the monitor's bar)"),
        Line2D([], [], marker="o", ls="", markerfacecolor="none", markeredgecolor="#9467bd", label="rotation weak"),
    ]
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=7, frameon=False)
    fig.suptitle("The scan geometry's weakest direction along the path, per VO solution", fontsize=10)
    W, H = fig.get_size_inches()  # fixed margins (see _errors)
    fig.subplots_adjust(left=0.6 / W, right=1 - 0.15 / W, top=1 - 0.6 / H, bottom=0.95 / H, wspace=0.9 / 4.2)
    path = output.save(fig, path)
    plt.close(fig)
    return path
