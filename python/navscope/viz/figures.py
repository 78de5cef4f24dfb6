"""Figures of a run directory (matplotlib, Agg; PNG, SVG or PDF through :mod:`navscope.viz.output`): maps, errors over time, trajectories coloured by error.

``make_figures(run_dir)`` reads the run through :class:`navscope.rundir.RunDir` (its trajectories, scans,
evaluation and error series) and writes RUN/figures/:

- ``maps.png``: the ground-truth map (the world's walls when the dataset was simulated, else the scans placed
  at the ground-truth poses) beside the cumulative sensor map of each solution: every raw scan placed at the
  solution's estimated pose composed with the laser mount, no filtering, drawn as a hit-density image;
- ``errors.png``: position error (m) and heading error (deg) against time, one line per solution (with ground
  truth, or any reference whose error series the run has), the testbed's events shaded, a legend of the
  solutions beside one of the event kinds, a symlog axis when one solution's error dwarfs the others'; on a
  real log with relations only, the error of each local relation at its later stamp;
- ``trajectories.png``: each solution's path over the map, coloured by its position error (with ground truth);
  without ground truth, all paths over the map of the first VO solution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navscope.evaluate import metrics
from navscope.evaluate.cost import RelationErrors, cost_sources
from navscope.nav.solutions import poses_at
from navscope.rundir import RunData, RunDir, load_run
from navscope.trajectory import Trajectory, compose
from navscope.viz.output import FigureOutput
from navscope.viz.palette import EVENT_COLOURS, colour_of, colours_for

__all__ = ["ScanPoints", "make_figures", "run_errors", "world_geometry", "scan_points_world"]

GT = "ground-truth"
_EVENT_COLOURS = EVENT_COLOURS


# ------------------------------------------------------------------------------------------ reading a run
def run_errors(rd: RunData) -> dict[str, dict[str, np.ndarray]]:
    """The error series of a run: ``RUN/errors/*.parquet`` (``RunDir.errors``), else, for a run with ground
    truth that has not been evaluated yet, the same series computed from its trajectories."""
    errors = rd.errors
    if not errors and GT in rd.trajectories:
        errors = _errors_from_trajectories(rd.trajectories)
    return errors


def _errors_from_trajectories(trajs: dict[str, Trajectory]) -> dict[str, dict[str, np.ndarray]]:
    """The same error series as evaluate_run writes (first-pose aligned, ground truth interpolated at the
    estimate's stamps), for a run that has not been evaluated yet."""
    gt = trajs[GT]
    out = {}
    for name, tr in trajs.items():
        if name == GT:
            continue
        assoc = metrics.associate(tr, gt, method="interpolate")
        if len(assoc) == 0:
            continue
        first, _ = metrics.align(assoc, "first")
        err = metrics.error_series(first.est, first.ref)
        out[name] = {"t": np.asarray(assoc.t), **err}
    return out


def world_geometry(world_text: str | None) -> dict[str, list] | None:
    """Walls (polylines) and obstacle outlines of a world file's text, or None."""
    if not world_text:
        return None
    import yaml

    try:
        w = yaml.safe_load(world_text)
    except yaml.YAMLError:
        return None
    if not isinstance(w, dict) or not w.get("walls"):
        return None
    lines = [np.asarray(p, dtype=float).reshape(-1, 2) for p in w.get("walls", []) if len(p) >= 2]
    shapes = []
    for ob in w.get("obstacles", []) or []:
        if not isinstance(ob, dict):
            continue
        if "box" in ob:
            b = ob["box"]
            cx, cy = b.get("center", [0, 0])[:2]
            sx, sy = b.get("size", [0.1, 0.1])[:2]
            yaw = float(b.get("yaw", 0.0))
            c, s = math.cos(yaw), math.sin(yaw)
            corners = np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy], [-sx, -sy]]) / 2.0
            shapes.append(
                np.column_stack(
                    [cx + c * corners[:, 0] - s * corners[:, 1], cy + s * corners[:, 0] + c * corners[:, 1]]
                )
            )
        elif "cylinder" in ob:
            cy_ = ob["cylinder"]
            cx, cy = cy_.get("center", [0, 0])[:2]
            r = float(cy_.get("radius", 0.1))
            a = np.linspace(0, 2 * np.pi, 33)
            shapes.append(np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)]))
    return {"walls": lines, "obstacles": shapes}


def _poses_at(traj: Trajectory, t: np.ndarray) -> np.ndarray:
    return poses_at(traj.t, traj.poses, t)


class ScanPoints:
    """The valid returns of a run's scans in their own laser frames, kept to be placed at the poses of one
    solution after another (a long log has millions of returns: the validity mask, the beams' cosines and the
    gathers are made once, and each placement is a few multiply-adds per return)."""

    def __init__(self, scans: dict[str, np.ndarray]) -> None:
        r = np.asarray(scans["ranges"], dtype=float)
        a = float(scans["angle_min"]) + float(scans["angle_increment"]) * np.arange(r.shape[1])
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(r) & (r > float(scans["range_min"])) & (r < float(scans["range_max"]))
        rows, cols = np.nonzero(ok)
        rr = r[rows, cols]
        self.rows = rows.astype(np.int32) if r.shape[0] < 2**31 else rows
        self.px, self.py = rr * np.cos(a)[cols], rr * np.sin(a)[cols]

    def world(self, body_poses: np.ndarray, mount, scans: np.ndarray | None = None) -> np.ndarray:
        """The returns (M, 2) with each scan at its body pose (N, 3) composed with the laser mount; with
        ``scans`` (a mask over the scans), the returns of those scans only, ``body_poses`` one per scan kept."""
        laser = compose(np.asarray(body_poses, dtype=float), np.asarray(mount, dtype=float))
        k, px, py = self.rows, self.px, self.py
        if scans is not None:
            sel = np.asarray(scans, dtype=bool)
            keep = sel[k]
            k, px, py = (np.cumsum(sel) - 1)[k[keep]], px[keep], py[keep]
        cth, sth = np.cos(laser[:, 2]), np.sin(laser[:, 2])
        # x = lx + c px - s py and y = ly + s px + c py, in that order of operations, in place: an hour's
        # returns are millions, and each temporary of them tens of MB
        out = np.empty((k.size, 2))
        x, y = out[:, 0], out[:, 1]
        x[:] = laser[k, 0]
        x += cth[k] * px
        x -= sth[k] * py
        y[:] = laser[k, 1]
        y += sth[k] * px
        y += cth[k] * py
        return out


def scan_points_world(scans: dict[str, np.ndarray], body_poses: np.ndarray, mount) -> np.ndarray:
    """All valid returns of all scans, placed at ``body_poses`` (N, 3) composed with the laser mount (M, 2)."""
    return ScanPoints(scans).world(body_poses, mount)


# ------------------------------------------------------------------------------------------ drawing
@dataclass(frozen=True)
class Density:
    """The log-density image of a point set (returns per cell), its extent and its colour scale's top."""

    img: np.ndarray
    extent: tuple[float, float, float, float]
    vmax: float


def density(pts: np.ndarray, extent=None) -> Density | None:
    """The density image of ``pts`` (None when there are none): cells of at least 2 cm, at most about 900
    across, over ``extent`` or the 0.2-99.8 % range of the points with a 5 % margin."""
    if pts.shape[0] == 0:
        return None
    if extent is None:
        lo, hi = np.percentile(pts, [0.2, 99.8], axis=0)
        pad = 0.05 * max(hi[0] - lo[0], hi[1] - lo[1], 1.0)
        extent = (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad)
    x0, x1, y0, y1 = extent
    res = max(0.02, max(x1 - x0, y1 - y0) / 900.0)
    nx = max(2, int(math.ceil((x1 - x0) / res)))
    ny = max(2, int(math.ceil((y1 - y0) / res)))
    h, _, _ = np.histogram2d(pts[:, 0], pts[:, 1], bins=[nx, ny], range=[[x0, x1], [y0, y1]])
    img = np.log1p(h.T)
    vmax = np.percentile(img[img > 0], 99) if np.any(img > 0) else 1.0
    return Density(img, (x0, x1, y0, y1), float(max(vmax, 1e-9)))


def _show_density(ax, d: Density | None, cmap="Greys") -> tuple[float, float, float, float] | None:
    if d is None:
        ax.text(0.5, 0.5, "no scans", ha="center", va="center", transform=ax.transAxes)
        return None
    ax.imshow(d.img, origin="lower", extent=d.extent, cmap=cmap, vmin=0, vmax=d.vmax, interpolation="nearest",
              aspect="equal")  # fmt: skip
    return d.extent


def _density(ax, pts: np.ndarray, extent=None, cmap="Greys") -> tuple[float, float, float, float] | None:
    return _show_density(ax, density(pts, extent), cmap)


def _draw_world(ax, geo, colour="black", lw=1.2, alpha=1.0) -> None:
    for line in geo["walls"]:
        ax.plot(line[:, 0], line[:, 1], color=colour, lw=lw, alpha=alpha, solid_capstyle="round")
    for shape in geo["obstacles"]:
        ax.fill(shape[:, 0], shape[:, 1], color=colour, alpha=0.5 * alpha, lw=0)


def _world_extent(geo) -> tuple[float, float, float, float]:
    pts = np.vstack(geo["walls"] + geo["obstacles"])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.05 * max(hi[0] - lo[0], hi[1] - lo[1], 1.0)
    return (lo[0] - pad, hi[0] + pad, lo[1] - pad, hi[1] + pad)


def _label_xy(ax) -> None:
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal")


def _grid(n: int) -> tuple[int, int]:
    cols = min(n, 3 if n <= 6 else 4)
    return int(math.ceil(n / cols)), cols


def _solutions(rd: RunData) -> list[str]:
    return [n for n in rd.run.get("solutions", []) if n in rd.trajectories and n != GT]


#: a path is drawn with at most this many segments (a panel is a few hundred pixels wide): an hour at 50 Hz
#: drew 180000 segments per panel; the run folder keeps every pose
MAX_DRAWN_POSES = 4000


def _thin(n: int, n_max: int = MAX_DRAWN_POSES) -> np.ndarray:
    """Indices of ``n`` poses to draw: all up to ``n_max``, else every s-th and the last."""
    if n <= n_max:
        return np.arange(n)
    return np.unique(np.append(np.arange(0, n, -(-n // n_max)), n - 1))


def _segment_values(v: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """Per drawn segment (keep[j] -> keep[j + 1]), the largest value along it (an error spike keeps its
    colour); ``v`` has one value per pose."""
    if keep.size == v.size:
        return 0.5 * (v[:-1] + v[1:])
    return np.fmax.reduceat(np.asarray(v, dtype=float), keep)[:-1]


def _drawn(rd: RunData, name: str) -> Trajectory:
    """A trajectory as a path is drawn: in file order (a real log's stamps may step back; sorted by time its
    poses would interleave)."""
    return rd.file_order.get(name) or rd.trajectories[name]


def _colours(names: list[str]) -> dict[str, Any]:
    """Each solution's colour from the one palette (:mod:`navscope.viz.palette`): the same as in the report."""
    return colours_for(names)


def _fig_maps(rd: RunData, path: Path, output: FigureOutput) -> Path | None:
    import matplotlib.pyplot as plt

    trajs, scans = rd.trajectories, rd.scans
    mount = rd.laser_mount
    geo = world_geometry(rd.run.get("world"))
    sols = _solutions(rd)
    panels: list[tuple[str, Any, str]] = []
    if geo is not None:
        panels.append(("ground truth: world walls" if GT in trajs else "the world's walls", ("world", None), GT))
    elif GT in trajs and scans is not None:
        panels.append(("ground truth: scans at true poses", ("scans", trajs[GT]), GT))
    if scans is not None:
        panels += [(f"{n}: cumulative scans", ("scans", trajs[n]), n) for n in sols]
    if not panels:
        return None
    rows, cols = _grid(len(panels))
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 4.2 * rows), squeeze=False)
    ref_extent = _world_extent(geo) if geo is not None else None
    returns: ScanPoints | None = None  # made once for every panel of scans
    for ax, (title, (kind, traj), who) in zip(axes.flat, panels):
        if kind == "world":
            assert geo is not None and ref_extent is not None  # the world panel exists only with a world
            _draw_world(ax, geo)
            ax.set_xlim(ref_extent[0], ref_extent[1])
            ax.set_ylim(ref_extent[2], ref_extent[3])
            if GT in trajs:
                g = _drawn(rd, GT).poses
                g = g[_thin(len(g))]
                ax.plot(g[:, 0], g[:, 1], color=colour_of(GT), lw=0.8, label="true path")
                ax.legend(loc="best", fontsize=7)
        else:
            assert scans is not None  # scan panels exist only with scans
            if returns is None:
                returns = ScanPoints(scans)
            ext = _density(ax, returns.world(_poses_at(traj, scans["t"]), mount))
            if ref_extent is None and traj.name == GT:
                ref_extent = ext
        ax.set_title(title, fontsize=10, color=colour_of(who))
        _label_xy(ax)
    for ax in list(axes.flat)[len(panels) :]:
        ax.axis("off")
    head = "Ground-truth map and each" if GT in trajs else "Each"
    fig.suptitle(f"{head} solution's map of raw scans (darker = more returns)", fontsize=11)
    fig.tight_layout()
    path = output.save(fig, path)
    plt.close(fig)
    return path


def _shade_events(ax, rd: RunData, t0: float) -> None:
    seen = set()
    for ev in rd.events:  # the event log as navscope.rundir.load_run read it (in memory: seconds)
        kind = ev.kind
        c = _EVENT_COLOURS.get(kind, "#7f7f7f")
        a, b = float(ev.t_start) - t0, float(ev.t_end) - t0
        if b - a < 0.2:
            a, b = a - 0.1, b + 0.1
        ax.axvspan(a, b, color=c, alpha=0.12, lw=0, label=kind if kind not in seen else None)
        seen.add(kind)


def relation_errors(rd: RunData, evaluation: dict | None) -> dict[str, dict[str, np.ndarray]]:
    """On a run evaluated with relations: each solution's local relation errors (``t`` the later stamp,
    ``trans_m``, ``rot_deg``), matched as the evaluation matched them; empty when the relations file is gone."""

    if not isinstance(evaluation, dict) or not evaluation.get("relations_file"):
        return {}
    names = _solutions(rd)
    ev = {k: v for k, v in evaluation.items() if k != "solutions"} | {
        "solutions": {n: m for n, m in (evaluation.get("solutions") or {}).items() if not (m or {}).get("errors")}
    }
    out = {}
    for n, src in cost_sources(rd, ev, rd.trajectories, names).items():
        if isinstance(src, RelationErrors) and src.t2.size:
            order = np.argsort(src.t2, kind="stable")
            out[n] = {"t": src.t2[order], "trans_m": src.trans[order], "rot_deg": src.rot[order]}
    return out


def _symlog_if_spread(ax, series: list[np.ndarray], lin: float, unit: str) -> str | None:
    """One solution lost by tens of metres would flatten the others onto zero: a linear scale near zero and a
    logarithmic one beyond when the solutions' peaks differ by more than 20x. Returns the note to show."""
    peaks = np.array([float(np.nanmax(np.abs(v))) if v.size and np.isfinite(v).any() else 0.0 for v in series])
    if peaks.size > 1 and peaks.max() > 20.0 * max(peaks.min(), lin):
        from matplotlib.ticker import FuncFormatter

        ax.set_yscale("symlog", linthresh=lin, linscale=1.5)
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        return f"{unit}: linear within ±{lin:g}, logarithmic beyond"
    return None


def _fig_errors(
    rd: RunData,
    errors: dict[str, dict[str, np.ndarray]],
    path: Path,
    output: FigureOutput,
    evaluation: dict | None = None,
) -> Path | None:
    """Position and heading error against time, one line per solution (with ground truth or any reference
    whose error series the run has); on a real log with relations only, the local relations' errors."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    names = [n for n in _solutions(rd) if n in errors and len(errors[n]["t"])]
    rel = relation_errors(rd, evaluation) if not names else {}
    rel_names = [n for n in _solutions(rd) if n in rel]
    if not names and not rel_names:
        return None
    t0 = rd.run.get("t0_s")
    if not isinstance(t0, (int, float)):
        firsts = [float(errors[n]["t"].min()) for n in names] + [float(rel[n]["t"].min()) for n in rel_names]
        t0 = min(firsts)
    col = _colours(names or rel_names)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(13, 7.0), sharex=True)
    scaled = []
    if names:
        pos, head = [], []
        for n in names:
            e = errors[n]
            order = np.argsort(e["t"], kind="stable")
            t = e["t"][order] - t0
            a1.plot(t, e["err_pos_m"][order], color=col[n], lw=1.1)
            a2.plot(t, e["err_heading_deg"][order], color=col[n], lw=1.1)
            pos.append(e["err_pos_m"])
            head.append(e["err_heading_deg"])
        per_pair = any("scored" in errors[n] for n in names)  # a per-pair reference: each row one scan pair
        a1.set_ylabel("per-pair position error [m]" if per_pair else "position error [m]")
        a2.set_ylabel("per-pair heading error [deg]" if per_pair else "heading error [deg]")
        title = (
            "Error of each scan pair against the reference built from the scans"
            if per_pair
            else "Error against the reference over time (first pose aligned)"
        )
        shown = names
    else:
        pos, head = [], []
        for n in rel_names:
            r = rel[n]
            t = r["t"] - t0
            a1.plot(t, r["trans_m"], ".", ms=3, color=col[n])
            a2.plot(t, r["rot_deg"], ".", ms=3, color=col[n])
            pos.append(r["trans_m"])
            head.append(r["rot_deg"])
        a1.set_ylabel("local relation error,\ntranslation [m]")
        a2.set_ylabel("local relation error,\nrotation [deg]")
        title = "Error of each local relation (span ≤ 10 s) at its later stamp: no ground truth on this log"
        shown = rel_names
    for ax, series, lin, unit in ((a1, pos, 0.1, "m"), (a2, head, 2.0, "deg")):
        _shade_events(ax, rd, t0)
        ax.axhline(0.0, color="black", lw=0.6)
        ax.grid(alpha=0.3)
        note = _symlog_if_spread(ax, series, lin, unit)
        if note:
            scaled.append(note)
            ax.set_ylabel(ax.get_ylabel() + " (symlog)")
    a1.set_ylim(bottom=0.0)  # a position error is never negative
    a2.set_xlabel(f"time since first scan [s]  (t0 = {t0:.3f} s)")
    a1.set_title(title + ("; shaded: testbed events" if rd.events else ""), fontsize=10)
    if scaled:
        a2.set_title("symlog axes: " + "; ".join(scaled), fontsize=8, loc="right")
    # two legends: the solutions beside the plots, the testbed's event kinds inside the lower panel
    handles = [Line2D([], [], color=col[n], lw=1.6) for n in shown]
    fig.legend(
        handles, shown, loc="center left", bbox_to_anchor=(0.845, 0.5), fontsize=8, frameon=False, title="solution"
    )
    h, lab = a1.get_legend_handles_labels()
    if h:
        a2.legend(h, lab, loc="upper left", fontsize=7, title="testbed events", title_fontsize=7)
    fig.tight_layout(rect=(0, 0, 0.84, 1))
    path = output.save(fig, path)
    plt.close(fig)
    return path


def _best_solution(evaluation: dict | None, names: list[str]) -> str | None:
    """The most accurate of ``names`` by the run's evaluation (local relations, else ATE), else the first
    of the line-based VO variants, else the first name."""
    ev = evaluation or {}
    scored = []
    for n in names:
        e = (ev.get("solutions") or {}).get(n) or {}
        rel = ((e.get("relations") or {}).get("local") or {}).get("trans_m", {}).get("mean")
        ate = (e.get("ate_m") or {}).get("rmse")
        v = rel if isinstance(rel, (int, float)) else ate
        if isinstance(v, (int, float)) and math.isfinite(v):
            scored.append((v, n))
    if scored:
        return min(scored)[1]
    for pref in ("vo-plicp-at", "vo-interp-at", "vo-interp-dist"):
        if pref in names:
            return pref
    return names[0] if names else None


def _fig_trajectories(
    rd: RunData, errors: dict[str, dict[str, np.ndarray]], evaluation: dict | None, path: Path, output: FigureOutput
) -> Path | None:
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    trajs, scans = rd.trajectories, rd.scans
    sols = _solutions(rd)
    if not sols and GT not in trajs:
        return None
    geo = world_geometry(rd.run.get("world"))
    mount = rd.laser_mount
    background = None
    if geo is None and scans is not None:
        ref = trajs.get(GT)
        if ref is None:
            best = _best_solution(evaluation, [n for n in sols if n.startswith("vo-")] or sols)
            ref = trajs[best] if best is not None else None
        if ref is not None:
            # one density image for every panel
            background = (ref.name, density(scan_points_world(scans, _poses_at(ref, scans["t"]), mount)))

    def draw_map(ax):
        if geo is not None:
            _draw_world(ax, geo, colour="0.45", lw=1.0)
        elif background is not None:
            _show_density(ax, background[1], cmap="Greys")

    with_err = [n for n in sols if n in errors and len(errors[n]["t"]) > 1]
    if with_err:
        rows, cols = _grid(len(with_err))
        fig, axes = plt.subplots(rows, cols, figsize=(4.8 * cols, 4.3 * rows), squeeze=False)
        for ax, n in zip(axes.flat, with_err):
            # each panel its own colour scale: a solution lost by metres must not hide another's centimetres
            vmax = max(float(np.nanpercentile(errors[n]["err_pos_m"], 99)), 1e-3)
            draw_map(ax)
            if GT in trajs:
                g = _drawn(rd, GT).poses
                g = g[_thin(len(g))]
                ax.plot(g[:, 0], g[:, 1], color="black", lw=0.8, ls="--", label="ground truth")
            tr = trajs[n]
            e = errors[n]
            order = np.argsort(tr.t, kind="stable")
            keep = _thin(order.size)
            err = np.interp(tr.t[order], np.sort(e["t"]), e["err_pos_m"][np.argsort(e["t"], kind="stable")])
            xy = tr.poses[order[keep], :2]
            segs = np.stack([xy[:-1], xy[1:]], axis=1)
            lc = LineCollection(
                segs,  # type: ignore[arg-type]  # matplotlib takes an (N, 2, 2) array; its stub asks for a Sequence
                cmap="viridis",
                norm=plt.Normalize(0.0, vmax),
                linewidths=2.0,
            )
            lc.set_array(_segment_values(err, keep))
            ax.add_collection(lc)
            ax.autoscale_view()
            ax.set_title(f"{n}", fontsize=10, color=colour_of(n))
            ax.legend(loc="best", fontsize=7)
            _label_xy(ax)
            fig.colorbar(lc, ax=ax, fraction=0.046, pad=0.02, label="position error [m]")
        for ax in list(axes.flat)[len(with_err) :]:
            ax.axis("off")
        fig.suptitle(
            "Estimated paths over the map, coloured by position error (first pose aligned; each its own scale)",
            fontsize=11,
        )
    else:
        # no reference: each path alone over the best solution's map, coloured by time, so that one sees
        # where a path leaves the map and when
        names = ([GT] if GT in trajs else []) + sols
        rows, cols = _grid(len(names))
        fig, axes = plt.subplots(rows, cols, figsize=(4.8 * cols, 4.3 * rows), squeeze=False)
        t0 = rd.run.get("t0_s") if isinstance(rd.run.get("t0_s"), (int, float)) else None
        for ax, n in zip(axes.flat, names):
            draw_map(ax)
            tr = _drawn(rd, n)
            keep = _thin(len(tr.t))
            tt = tr.t[keep] - (t0 if t0 is not None else float(tr.t.min()))
            xy = tr.poses[keep, :2]
            segs = np.stack([xy[:-1], xy[1:]], axis=1)
            lc = LineCollection(
                segs,  # type: ignore[arg-type]  # an (N, 2, 2) array of segments, as above
                cmap="plasma",
                norm=plt.Normalize(float(tt.min()), float(tt.max())),
                linewidths=1.2,
            )
            lc.set_array(0.5 * (tt[:-1] + tt[1:]))
            ax.add_collection(lc)
            ax.autoscale_view()
            ax.set_title(n, fontsize=10, color=colour_of(n))
            _label_xy(ax)
            fig.colorbar(lc, ax=ax, fraction=0.046, pad=0.02, label="time since first scan [s]")
        for ax in list(axes.flat)[len(names) :]:
            ax.axis("off")
        bg = f" over the map of {background[0]}" if background is not None else ""
        fig.suptitle(f"Estimated paths{bg}, coloured by time (no ground truth: no error colouring)", fontsize=11)
    fig.tight_layout()
    path = output.save(fig, path)
    plt.close(fig)
    return path


def make_figures(run_dir: str | Path | RunDir, output: FigureOutput | None = None) -> list[Path]:
    """Write the figures of a run directory (a path or a :class:`navscope.rundir.RunDir`) into RUN/figures/ and
    return their paths (the first format's, when ``output`` asks for several:
    :class:`navscope.viz.output.FigureOutput`, PNG at 110 dpi by default)."""
    output = output or FigureOutput()
    import matplotlib

    matplotlib.use("Agg", force=True)
    rd = load_run(run_dir)
    evaluation = rd.evaluation
    errors = run_errors(rd)
    fig_dir = rd.figures_dir
    fig_dir.mkdir(exist_ok=True)
    drawn = (
        _fig_maps(rd, fig_dir / "maps.png", output),
        _fig_errors(rd, errors, fig_dir / "errors.png", output, evaluation),
        _fig_trajectories(rd, errors, evaluation, fig_dir / "trajectories.png", output),
    )
    return [p for p in drawn if p is not None]
