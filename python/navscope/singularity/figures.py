"""Figures of the singularities of a run (written to ``RUN/figures/``).

* ``singularities_errors.png``: each solution's position and heading error (``RUN/errors/``, else computed from
  the trajectories) over time since the first scan, with its singularity windows shaded, coloured by cause;
* ``singularities_trajectory.png``: the (ground-truth) path coloured by the highest severity of the events
  covering each point, event poses marked;
* ``singularities_degeneracy.png``: the weak direction of each VO solution's geometry drawn along the path,
  as a segment through each scan position whose length grows with log10 of the condition number (highlighted
  where the monitor calls the geometry degenerate).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navscope.atomic import savefig
from navscope.rundir import events_of_document, read_errors, read_evaluation, read_singularities
from navscope.singularity._rundir import load_run
from navscope.singularity.monitor import MonitorParams
from navscope.viz.palette import CAUSE_COLOURS

__all__ = ["make_singularity_figures", "CAUSE_COLORS"]

#: the colour of each cause: the one palette (navscope.viz.palette)
CAUSE_COLORS = CAUSE_COLOURS


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def make_singularity_figures(run_dir, result: dict | None = None, out: Path | None = None) -> list[Path]:
    run_dir = Path(run_dir)
    if result is None:
        result = read_singularities(run_dir)
    if result is None:
        from navscope.singularity.detect import detect_run

        result = detect_run(run_dir)
    rd = load_run(run_dir)
    out = Path(out) if out is not None else run_dir / "figures"
    out.mkdir(parents=True, exist_ok=True)
    events = events_of_document(result, run_dir / "singularities.json")
    paths = [
        _errors(rd, events, out / "singularities_errors.png"),
        _trajectory(rd, events, out / "singularities_trajectory.png"),
    ]
    if rd.diagnostics:
        paths.append(_degeneracy(rd, out / "singularities_degeneracy.png"))
    return [p for p in paths if p is not None]


def _error_series(rd, sol, errors):
    tab = errors.get(sol)
    if tab is not None:
        return tab["t"], tab["err_pos_m"], np.abs(tab["err_heading_deg"])
    gt, tr = rd.ground_truth, rd.trajectories.get(sol)
    if gt is None or tr is None:
        return None
    from navscope.trajectory import compose, inverse, relative

    g = gt.interpolate(tr.t)
    al = compose(compose(g[0], inverse(tr.poses[0])), tr.poses)
    e = relative(g, al)
    return tr.t, np.hypot(e[:, 0], e[:, 1]), np.degrees(np.abs(e[:, 2]))


def _errors(rd, events, path: Path):
    plt = _plt()
    sols = [s for s in rd.solutions if s != "ground-truth"]
    with_ev = {e["solution"] for e in events}
    sols = [s for s in sols if s in with_ev or rd.ground_truth is not None][:8]
    if not sols:
        return None
    errors = read_errors(rd.path, read_evaluation(rd.path))
    t0 = _t0(rd)
    fig, axes = plt.subplots(len(sols), 1, figsize=(10, 1.9 * len(sols) + 0.6), sharex=True, squeeze=False)
    for ax, sol in zip(axes[:, 0], sols):
        ser = _error_series(rd, sol, errors)
        if ser is not None:
            t, ep, eh = ser
            t = np.asarray(t, dtype=float) - t0
            ax.plot(t, ep, color="k", lw=1.0, label="position error [m]")
            ax2 = ax.twinx()
            ax2.plot(t, eh, color="k", ls=":", lw=0.8, alpha=0.7)
            ax2.set_ylabel("heading [deg] (dotted)", fontsize=7)
            ax2.tick_params(labelsize=7)
        spans: dict[str, list[tuple[float, float]]] = {}
        for e in events:
            if e["solution"] == sol:
                spans.setdefault(e["cause"], []).append((e["t_start"] - t0, max(e["t_end"] - e["t_start"], 1e-3)))
        seen = set(spans)
        for c, sp in spans.items():  # one collection per cause: a long log has hundreds of windows
            ax.broken_barh(
                sp, (0, 1), transform=ax.get_xaxis_transform(), color=CAUSE_COLORS.get(c, "#7f7f7f"), alpha=0.3, label=c
            )
        ax.set_ylabel(sol, fontsize=8)
        ax.tick_params(labelsize=7)
        if seen:
            ax.legend(loc="upper left", fontsize=6, ncol=4)
    axes[-1, 0].set_xlabel(f"time since first scan [s]  (t0 = {t0:.3f} s)")
    fig.suptitle("errors with singularity windows (shaded by cause)", fontsize=10)
    fig.tight_layout()
    savefig(fig, path, dpi=110)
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


def _trajectory(rd, events, path: Path):
    plt = _plt()
    tr = _path_of(rd)
    if tr is None:
        return None
    sev = np.zeros(len(tr))
    for e in events:
        m = (tr.t >= e["t_start"]) & (tr.t <= e["t_end"])
        sev[m] = np.maximum(sev[m], float(e["severity"]))
    fig, ax = plt.subplots(figsize=(7, 6))
    ax.plot(tr.xy[:, 0], tr.xy[:, 1], color="0.8", lw=2, zorder=1)
    m = sev > 0
    if m.any():
        sc = ax.scatter(tr.xy[m, 0], tr.xy[m, 1], c=np.log10(1 + sev[m]), cmap="inferno_r", s=6, zorder=2)
        cb = fig.colorbar(sc, ax=ax)
        cb.set_label("log10(1 + severity)")
    by_cause: dict[str, list] = {}
    for e in events:
        by_cause.setdefault(e["cause"], []).append(e["pose"][:2])
    seen = set(by_cause)
    for c, pts in by_cause.items():
        a = np.asarray(pts, dtype=float)
        ax.scatter(a[:, 0], a[:, 1], s=36, facecolors="none", edgecolors=CAUSE_COLORS.get(c, "k"), zorder=3, label=c)
    # label only the most severe few, so that the path stays readable
    placed: dict = {}
    for e in sorted(events, key=lambda e: -float(e["severity"])):
        x, y, _ = e["pose"]
        key = (e["cause"], round(x), round(y))
        if key in placed:
            placed[key].append(e["solution"])
            continue
        if len(placed) >= 8:
            continue
        placed[key] = [e["solution"]]
    for (cause, _, _), sols in placed.items():
        e = next(ev for ev in events if ev["cause"] == cause and ev["solution"] == sols[0])
        x, y, _ = e["pose"]
        who = sols[0] if len(sols) == 1 else f"{sols[0]} +{len(sols) - 1}"
        ax.annotate(
            f"{cause} ({who})",
            (x, y),
            fontsize=6,
            xytext=(4, 4),
            textcoords="offset points",
            bbox={"boxstyle": "round,pad=0.2", "fc": "white", "alpha": 0.7, "lw": 0},
        )
    if seen:
        ax.legend(fontsize=6, loc="best", title="cause", title_fontsize=7)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{tr.name or 'path'} coloured by singularity severity")
    fig.tight_layout()
    savefig(fig, path, dpi=110)
    plt.close(fig)
    return path


def _degeneracy(rd, path: Path):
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
            ax.scatter(xy[rot, 0], xy[rot, 1], s=12, facecolors="none", edgecolors="#9467bd", label="rotation weak")
            ax.legend(fontsize=6)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"{sol}: weak direction ({int(deg.sum())}/{len(t)} degenerate)", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    savefig(fig, path, dpi=110)
    plt.close(fig)
    return path
