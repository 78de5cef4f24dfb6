"""``navscope info``: what a dataset holds, as rich tables (and as a dict for programs).

The tables' text is plain (printed with markup off), so a path or topic with square brackets prints as it is."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from navscope.dataset import Dataset
from navscope.io._common import stamp_quirks

__all__ = ["summarize", "info_table"]


def summarize(ds: Dataset) -> dict[str, Any]:
    """Counts, spans, rates and quirks of every stream, the scan geometry and the events of a dataset."""
    out: dict[str, Any] = {
        "format": ds.meta.get("format"),
        "source": ds.meta.get("path") or ds.meta.get("source"),
        "duration": ds.duration(),
        "streams": {},
        "events": dict(Counter(e.kind for e in ds.events)),
        "warnings": list(ds.meta.get("warnings", [])),
    }
    topics = ds.meta.get("topics", {})
    for name, s in ds.streams().items():
        q = stamp_quirks(s.t)
        t = s.t[np.isfinite(s.t)]
        span = float(t.max() - t.min()) if t.size else 0.0
        med = q.get("median_dt")
        out["streams"][name] = {
            "topic": topics.get(name, ds.meta.get("carmen", {}).get("laser_message") if name == "scans" else None),
            "count": len(s),
            "start": float(t.min()) if t.size else None,
            "end": float(t.max()) if t.size else None,
            "span": span,
            "rate": (len(s) - 1) / span if span > 0 else None,
            "median_rate": 1.0 / med if med else None,
            "backward_stamps": q["backward_stamps"],
            "duplicate_stamps": q["duplicate_stamps"],
            "gaps": q["gaps"],
            "max_gap": q["max_gap"],
        }
    if ds.scans is not None:
        sc = ds.scans
        valid = sc.valid_mask()
        out["scans"] = {
            "beams": sc.n_beams,
            "fov_deg": math.degrees(sc.fov),
            "angle_min_deg": math.degrees(sc.angle_min),
            "angle_max_deg": math.degrees(sc.angle_min + sc.fov),
            "increment_deg": math.degrees(sc.angle_increment),
            "range_min": sc.range_min,
            "range_max": sc.range_max,
            "range_max_source": ds.meta.get("carmen", {}).get("range_max_source"),
            "valid_fraction": float(valid.mean()) if valid.size else 0.0,
            "max_valid_range": float(sc.ranges[valid].max()) if valid.any() else None,
            "frame_id": sc.frame_id,
            "intensities": sc.intensities is not None,
        }
        from navscope.nav.interlace import estimate_interlace

        out["scans"]["interlace"] = estimate_interlace(ds)
    q = ds.meta.get("quirks", {})
    out["bad_records"] = int(q.get("bad_records", 0))
    out["skipped_records"] = int(q.get("skipped_records", 0))
    for k in ("world_name", "seed", "version"):
        if k in ds.meta:
            out[k] = ds.meta[k]
    out["laser_mount"] = list(ds.laser_mount)
    return out


def _f(v: Any, fmt: str = ".3f") -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return format(v, fmt)


def info_table(path: str | Path, lenient: bool = False, topics: Any = None):
    """(summary dict, list of rich renderables) for the dataset at ``path``."""
    from rich import box
    from rich.table import Table

    from navscope.io import load

    ds = load(path, lenient=lenient, topics=topics)
    s = summarize(ds)
    parts: list[Any] = []
    head = Table.grid(padding=(0, 2))
    head.add_column(style="bold")
    head.add_column()
    head.add_row("dataset", str(path))
    head.add_row("format", str(s["format"]) + (f" ({ds.meta['bag']['reader']})" if "bag" in ds.meta else ""))
    head.add_row("duration", f"{s['duration']:.3f} s")
    starts = [st["start"] for st in s["streams"].values() if st["start"] is not None]
    ends = [st["end"] for st in s["streams"].values() if st["end"] is not None]
    if starts:
        head.add_row("stamps", f"{min(starts):.6f} .. {max(ends):.6f}")
    for k in ("world_name", "seed", "version"):
        if k in s:
            head.add_row(k.replace("_", " "), str(s[k]))
    if any(s["laser_mount"]):
        head.add_row(
            "laser mount",
            "x {:.3f} m, y {:.3f} m, yaw {:.2f} deg".format(
                s["laser_mount"][0], s["laser_mount"][1], math.degrees(s["laser_mount"][2])
            ),
        )
    if s["bad_records"] or s["skipped_records"]:
        head.add_row("records", f"{s['bad_records']} bad (skipped), {s['skipped_records']} of unread types")
    parts.append(head)

    t = Table(title="streams", title_justify="left", box=box.SIMPLE_HEAD)
    for col, just in (
        ("stream", "left"),
        ("topic", "left"),
        ("count", "right"),
        ("span s", "right"),
        ("rate Hz", "right"),
        ("backward", "right"),
        ("duplicate", "right"),
        ("gaps", "right"),
        ("max gap s", "right"),
    ):
        t.add_column(col, justify=just, no_wrap=True)  # type: ignore[arg-type]
    for name, st in s["streams"].items():
        t.add_row(
            name,
            str(st["topic"] or "-"),
            str(st["count"]),
            _f(st["span"], ".2f"),
            _f(st["median_rate"], ".2f"),
            str(st["backward_stamps"]),
            str(st["duplicate_stamps"]),
            str(st["gaps"]),
            _f(st["max_gap"], ".3f"),
        )
    parts.append(t)

    if "scans" in s:
        sc = s["scans"]
        g = Table(title="laser", title_justify="left", box=box.SIMPLE_HEAD)
        g.add_column("beams", justify="right")
        g.add_column("field of view", justify="right")
        g.add_column("angles deg", justify="right")
        g.add_column("increment deg", justify="right")
        g.add_column("range limits m", justify="right")
        g.add_column("valid", justify="right")
        g.add_column("frame")
        g.add_row(
            str(sc["beams"]),
            f"{sc['fov_deg']:.2f} deg",
            f"{sc['angle_min_deg']:.3f} .. {sc['angle_max_deg']:.3f}",
            f"{sc['increment_deg']:.4f}",
            f"{_f(sc['range_min'])} .. {_f(sc['range_max'])}",
            f"{100 * sc['valid_fraction']:.1f} %",
            sc["frame_id"],
        )
        parts.append(g)
        if sc.get("range_max_source"):
            parts.append(f"range_max from {sc['range_max_source']}")
        il = sc["interlace"]
        if il["offset_s"] is None:
            parts.append(f"interlace: not estimated ({il['note']})")
        else:
            parts.append(
                f"interlace: {'yes, 2 sweeps' if il['interlaced'] else 'no'} (sweep offset "
                f"{1000 * il['offset_s']:.2f} +- {1000 * il['offset_std_s']:.2f} ms from {il['n_scans']} "
                "turning scans)"
            )

    if s["events"]:
        e = Table(title="events", title_justify="left", box=box.SIMPLE_HEAD)
        e.add_column("kind")
        e.add_column("count", justify="right")
        e.add_column("first at s", justify="right")
        first: dict[str, float] = {}
        for ev in ds.events:
            first.setdefault(ev.kind, ev.t_start)
        for k, c in sorted(s["events"].items()):
            e.add_row(k, str(c), f"{first[k]:.3f}")
        parts.append(e)
    else:
        parts.append("events: none")
    from rich.text import Text

    for w in s["warnings"]:
        parts.append(Text.assemble(("warning:", "yellow"), " ", str(w)))
    return s, parts
