"""``navscope info``: what a dataset holds, as data: :func:`describe` (a file) and :func:`summarize` (a dataset).

Both return plain dicts and print nothing; ``navscope.cli.present.print_info`` shows them as tables. Every field
with a unit names it (``_s`` seconds, ``_hz``, ``_m``, ``_deg``): ``duration_s``; per stream ``start_s`` and
``end_s`` (data stamps), ``span_s`` (last stamp minus first), ``rate_hz`` (stamps per second over the span),
``median_rate_hz``, ``max_gap_s``; the scans' ``range_min_m``, ``range_max_m``, ``max_valid_range_m`` and
angles ``*_deg``; ``laser_mount`` as ``{x_m, y_m, yaw_deg}``; ``events_first_s`` (data stamps)."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from navscope.dataset import Dataset
from navscope.icp.interlace import estimate_interlace
from navscope.io import load
from navscope.io._common import stamp_quirks

__all__ = ["describe", "summarize"]


def summarize(ds: Dataset) -> dict[str, Any]:
    """Counts, spans, rates and quirks of every stream, the scan geometry and the events of a dataset."""
    out: dict[str, Any] = {
        "format": ds.meta.get("format"),
        "source": ds.meta.get("path") or ds.meta.get("source"),
        "duration_s": ds.duration(),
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
            "start_s": float(t.min()) if t.size else None,
            "end_s": float(t.max()) if t.size else None,
            "span_s": span,
            "rate_hz": (len(s) - 1) / span if span > 0 else None,
            "median_rate_hz": 1.0 / med if med else None,
            "backward_stamps": q["backward_stamps"],
            "duplicate_stamps": q["duplicate_stamps"],
            "gaps": q["gaps"],
            "max_gap_s": q["max_gap"],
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
            "range_min_m": sc.range_min,
            "range_max_m": sc.range_max,
            "range_max_source": ds.meta.get("carmen", {}).get("range_max_source"),
            "valid_fraction": float(valid.mean()) if valid.size else 0.0,
            "max_valid_range_m": float(sc.ranges[valid].max()) if valid.any() else None,
            "frame_id": sc.frame_id,
            "intensities": sc.intensities is not None,
        }

        out["scans"]["interlace"] = estimate_interlace(ds)
    q = ds.meta.get("quirks", {})
    out["bad_records"] = int(q.get("bad_records", 0))
    out["skipped_records"] = int(q.get("skipped_records", 0))
    for k in ("world_name", "seed", "version"):
        if k in ds.meta:
            out[k] = ds.meta[k]
    mx, my, myaw = (float(v) for v in ds.laser_mount)
    out["laser_mount"] = {"x_m": mx, "y_m": my, "yaw_deg": math.degrees(myaw)}
    return out


def describe(path: str | Path, lenient: bool = False, topics: Any = None) -> dict[str, Any]:
    """What the dataset at ``path`` holds: :func:`summarize` of it, and ``path`` (as given), ``reader`` (the
    bag reader that read it, else None) and ``events_first_s`` (the first start time of each event kind, a data
    stamp)."""

    ds = load(path, lenient=lenient, topics=topics)
    s = summarize(ds)
    s["path"] = str(path)
    s["reader"] = ds.meta["bag"]["reader"] if "bag" in ds.meta else None
    first: dict[str, float] = {}
    for ev in ds.events:
        first.setdefault(ev.kind, float(ev.t_start))
    s["events_first_s"] = first
    return s
