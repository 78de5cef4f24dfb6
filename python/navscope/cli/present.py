"""What the command line prints: every table and summary navscope shows a person, in one place.

The library returns data (dicts, dataclasses, paths) and never prints; :mod:`navscope.cli` calls these
functions to show it. Each takes an optional rich ``console`` (tests pass one that records). The library's
progress callbacks (:mod:`navscope.base.progress`) become bars here too: :class:`ProgressBars`, :class:`CampaignBar`.
"""

from __future__ import annotations

import math
import time
from typing import Any

from navscope.base.numbers import fixed, segment_lengths_text
from navscope.evaluate import ALIGN_ROTATION_LIMIT_DEG, RELATIONS_COVERAGE_HINT, short_path_note
from navscope.singularity.records import Singularities

__all__ = [
    "CampaignBar",
    "ProgressBars",
    "info_renderables",
    "print_analysis",
    "print_incidents",
    "print_info",
    "print_singularities",
    "print_spec",
    "print_summary",
]


def _fmt(v, unit: str = "", scale: float = 1.0) -> str:
    """A value with its unit's decimals (:mod:`navscope.base.numbers`, the rule of the page and the figures too)."""
    if v is None or isinstance(v, bool):
        return "-"
    try:
        x = float(v) * scale
    except (TypeError, ValueError):
        return "-"
    return fixed(x, unit, none="-")


def _get(d, *keys):
    for k in keys:
        if not isinstance(d, dict):
            return None
        d = d.get(k)
    return d


def print_summary(result: dict, console=None) -> None:
    """Print the evaluation as tables: against ground truth (ATE, RPE per second, KITTI, completeness) and
    against relations (local and all: mean translational and rotational error, matched relations)."""
    from rich.console import Console

    if console is None:
        console = Console(markup=False)  # names and paths are printed as they are
        if not console.is_terminal:
            console = Console(width=150, markup=False)  # a log file or a pipe: do not squeeze the columns to 80
    sols = result.get("solutions", {})
    failed = {n: s for n, s in sols.items() if isinstance(s, dict) and s.get("status") == "failed"}
    gt_rows = {n: s for n, s in sols.items() if _get(s, "ate_m")}
    rel_rows = {n: s for n, s in sols.items() if _get(s, "relations")}
    if gt_rows:
        _print_ground_truth(result, gt_rows, console)
    if rel_rows:
        _print_relations(rel_rows, console)
    if not gt_rows and not rel_rows:
        console.print("no solution could be evaluated")
    for name, s in failed.items():
        console.print(f"{name}: failed ({s.get('failure')}): no accuracy of its own", highlight=False)


def _print_ground_truth(result: dict, gt_rows: dict, console) -> None:
    """The table against ground truth (or a trajectory file): ATE, heading, RPE per second, KITTI, completeness."""
    from rich.table import Table

    against = "ground truth"
    if result.get("reference") == "file":
        against = (
            f"{result.get('reference_file')} (nearest stamps within {result.get('t_max_diff_s')} s, "
            f"offset {result.get('t_offset_s')} s)"
        )
    motion = result.get("reference_motion")
    short = isinstance(motion, dict) and motion.get("short") is True and result.get("align") == "se2"
    align = "first-pose (the ground truth barely moved)" if short else result.get("align")
    table = Table(
        title=f"against {against} (ATE rmse, heading and max after {align} alignment; RPE "
        "and KITTI on relative motion, no alignment)"
    )
    table.add_column("solution", style="bold", no_wrap=True)
    for c in (
        "ATE rmse m",
        "heading deg",
        "ATE max m",
        "RPE 1s m",
        "RPE 1s deg",
        "KITTI %",
        "KITTI deg/m",
        "completeness %",
    ):
        table.add_column(c, justify="right")
    flagged = []
    for name, s in gt_rows.items():
        al = _get(s, "alignment") or {}
        mark = " *" if al.get("exceeds_limit") else ""
        if mark:
            flagged.append(f"{name} ({abs(al.get('rotation_deg') or 0.0):.0f} deg)")
        table.add_row(
            name,
            _fmt(_get(s, "ate_m", "rmse"), "m") + mark,
            _fmt(_get(s, "ate_heading_deg", "rmse"), "deg") + mark,
            _fmt(_get(s, "ate_m", "max"), "m"),
            _fmt(_get(s, "rpe", "seconds", "trans_m", "rmse"), "m"),
            _fmt(_get(s, "rpe", "seconds", "rot_deg", "rmse"), "deg"),
            _fmt(_get(s, "kitti", "t_err_pct"), "%"),
            _fmt(_get(s, "kitti", "r_err_deg_per_m"), "deg/m"),
            _fmt(_get(s, "completeness"), "%", 100.0),
        )
    console.print(table)
    kitti = next((_get(s, "kitti") for s in gt_rows.values() if isinstance(_get(s, "kitti"), dict)), None)
    if kitti:
        console.print(
            "KITTI: " + segment_lengths_text(kitti.get("lengths_m"), kitti.get("path_length_m")),
            highlight=False,
        )
    if short and isinstance(motion, dict):
        console.print(short_path_note(motion), highlight=False)
    if flagged:
        console.print(
            f"* the se2 alignment rotates {', '.join(flagged)}, more than "
            f"{ALIGN_ROTATION_LIMIT_DEG:g} deg: that path's shape is lost, and its ATE is the best fit "
            "of a wrong shape",
            highlight=False,
        )


def _print_relations(rel_rows: dict, console) -> None:
    """The table against relations: local and all, mean translational and rotational error, matched share."""
    from rich.table import Table

    span = next(iter(rel_rows.values()))["relations"].get("local_span_s", 10.0)
    nrel = next(iter(rel_rows.values()))["relations"].get("n_relations")
    table = Table(title=f"relations: mean error ({nrel} relations; local: span <= {span:g} s)")
    table.add_column("solution", style="bold", no_wrap=True)
    for c in ("local m", "local deg", "n local", "all m", "all deg", "matched", "matched %"):
        table.add_column(c, justify="right")
    for name, s in rel_rows.items():
        r = s["relations"]
        table.add_row(
            name,
            _fmt(_get(r, "local", "trans_m", "mean"), "m"),
            _fmt(_get(r, "local", "rot_deg", "mean"), "deg"),
            str(_get(r, "local", "n")),
            _fmt(_get(r, "all", "trans_m", "mean"), "m"),
            _fmt(_get(r, "all", "rot_deg", "mean"), "deg"),
            f"{r.get('matched')}/{r.get('n_relations')}",
            _fmt(r.get("matched_fraction"), "%", 100.0),
        )
    console.print(table)
    few = [
        n
        for n, s in rel_rows.items()
        if s["relations"].get("n_relations") and s["relations"]["matched_fraction"] < RELATIONS_COVERAGE_HINT
    ]
    if few:
        r0 = next(iter(rel_rows.values()))["relations"]
        tol, match = r0.get("tolerance_s"), r0.get("match")
        try_ = (
            "a larger --relations-tol, e.g. 0.05"
            if match == "interpolate"
            else "--relations-match interpolate, or a larger --relations-tol"
        )
        console.print(
            f"fewer than {100 * RELATIONS_COVERAGE_HINT:.0f} % of the relations matched a pose within "
            f"{tol:g} s for {', '.join(few)}: the relations' stamps may not fall on the log's scans or "
            f"their clock differ (try {try_})",
            highlight=False,
        )


def print_singularities(result: Singularities, console=None, details: bool = False) -> None:
    """The incidents (times relative to the first scan), the per-solution singularities when ``details``, and
    the score when present, as rich tables."""
    from rich.console import Console
    from rich.table import Table

    con = console or Console()
    if console is None and not con.is_terminal:
        con = Console(width=170)  # a log file or a pipe: do not squeeze the columns to 80
    t0 = result.t0_s
    inc, evs = result.incidents, result.events
    tab = Table(title=f"incidents ({len(inc)}, from {len(evs)} per-solution singularities; times from the first scan)")
    for c in ("id", "t [s]", "dur [s]", "x, y [m]", "level", "sev", "cause", "solutions", "detectors", "stressors"):
        tab.add_column(c, justify="right" if c in ("t [s]", "dur [s]", "sev") else "left")
    for e in inc:
        cause = e.cause
        if cause == "degenerate-geometry" and e.axis:
            cause += f" ({e.axis})"
        xy = f"{_fmt(e.x_m, 'm')}, {_fmt(e.y_m, 'm')}" if e.x_m is not None else "-"
        tab.add_row(
            e.id,
            _fmt(e.t_start_rel_s, "s"),
            _fmt(e.t_end_s - e.t_start_s, "s"),
            xy,
            e.level,
            _fmt(e.severity, "severity"),
            cause,
            ", ".join(e.solutions),
            "+".join(e.detectors),
            ", ".join(e.stressors),
        )
    con.print(tab)
    if details:
        dt = Table(title=f"per-solution singularities ({len(evs)})")
        for c in ("id", "solution", "t_start", "t_end", "level", "sev", "cause", "detectors", "indicators"):
            dt.add_column(c)
        for d in evs:
            dt.add_row(
                d.id,
                d.solution,
                _fmt(d.t_start_s - t0, "s"),
                _fmt(d.t_end_s - t0, "s"),
                d.level,
                _fmt(d.severity, "severity"),
                d.cause,
                "+".join(d.detectors),
                ", ".join(d.indicators),
            )
        con.print(dt)
    if result.score:
        print_score(dict(result.score), con)


def print_incidents(
    incidents: list[dict[str, Any]], console: Any = None, score: dict | None = None, limit: int = 25
) -> None:
    """The incidents as a table (times in seconds since the first scan, positions in metres), the most
    severe ``limit`` of them in time order, and the score against the testbed's event log when given."""
    from rich.console import Console
    from rich.table import Table

    con = console
    if con is None:
        con = Console()
        if not con.is_terminal:
            con = Console(width=150)  # a log file or a pipe: do not squeeze the columns to 80
    shown = sorted(sorted(incidents, key=lambda i: -(i["severity"] or 0.0))[:limit], key=lambda i: i["t_start_rel"])
    levels = {lv: sum(i["level"] == lv for i in incidents) for lv in ("high", "medium", "low")}
    title = f"{len(incidents)} incidents ({levels['high']} high, {levels['medium']} medium, {levels['low']} low)" + (
        f"; the {len(shown)} most severe" if len(shown) < len(incidents) else ""
    )
    tab = Table(title=title)
    for c in ("id", "when s", "where x, y m", "level", "severity", "cause", "solutions"):
        tab.add_column(c, justify="right" if c in ("when s", "severity") else "left")
    for i in shown:
        when = f"{_fmt(i['t_start_rel'], 's')}-{_fmt(i['t_end_rel'], 's')}"
        where = "-" if i["x_m"] is None or i["y_m"] is None else f"{_fmt(i['x_m'], 'm')}, {_fmt(i['y_m'], 'm')}"
        sev = _fmt(i["severity"], "severity")
        tab.add_row(i["id"], when, where, i["level"], sev, i["cause"], ", ".join(i["solutions"]))
    con.print(tab)
    if score:
        print_score(score, con, pooled_only=True)


def _num(v: Any, fmt: str = ".3f") -> str:
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return format(v, fmt)


def info_renderables(s: dict[str, Any]) -> list[Any]:
    """The tables and lines that show a dataset's summary (:func:`navscope.io.info.describe`), in order."""
    from rich import box
    from rich.table import Table
    from rich.text import Text

    parts: list[Any] = []
    head = Table.grid(padding=(0, 2))
    head.add_column(style="bold")
    head.add_column()
    head.add_row("dataset", str(s.get("path", s.get("source"))))
    head.add_row("format", str(s["format"]) + (f" ({s['reader']})" if s.get("reader") else ""))
    head.add_row("duration", f"{s['duration_s']:.3f} s")
    starts = [st["start_s"] for st in s["streams"].values() if st["start_s"] is not None]
    ends = [st["end_s"] for st in s["streams"].values() if st["end_s"] is not None]
    if starts:
        head.add_row("stamps", f"{min(starts):.6f} .. {max(ends):.6f} s")
    for k in ("world_name", "seed", "version"):
        if k in s:
            head.add_row(k.replace("_", " "), str(s[k]))
    lm = s["laser_mount"]
    if any(lm.values()):
        head.add_row("laser mount", f"x {lm['x_m']:.3f} m, y {lm['y_m']:.3f} m, yaw {lm['yaw_deg']:.2f} deg")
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
            _num(st["span_s"], ".2f"),
            _num(st["median_rate_hz"], ".2f"),
            str(st["backward_stamps"]),
            str(st["duplicate_stamps"]),
            str(st["gaps"]),
            _num(st["max_gap_s"], ".3f"),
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
            f"{_num(sc['range_min_m'])} .. {_num(sc['range_max_m'])}",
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
        first = s.get("events_first_s") or {}
        for k, c in sorted(s["events"].items()):
            e.add_row(k, str(c), _num(first.get(k)))
        parts.append(e)
    else:
        parts.append("events: none")
    for w in s["warnings"]:
        parts.append(Text.assemble(("warning:", "yellow"), " ", str(w)))
    return parts


def print_info(summary: dict[str, Any], console: Any = None) -> None:
    """Show a dataset's summary (:func:`navscope.io.info.describe`) as tables on standard output."""
    from rich.console import Console

    # markup off: paths, topics and warnings are printed as they are (square brackets are text)
    con = console
    if con is None:
        con = Console(highlight=False, markup=False)
        if not con.is_terminal:
            con = Console(highlight=False, markup=False, width=max(con.width, 120))
    for p in info_renderables(summary):
        con.print(p)


class ProgressBars:
    """rich progress bars driven by the package's ``progress(stage, done, total)`` callbacks
    (:mod:`navscope.base.progress`): one bar per stage, added when the stage first reports, moved to ``done`` of
    ``total`` at each call (so a stage that finished ends full). Use as a context manager and pass the object
    as the ``progress`` argument.

    ``units`` maps a stage to the unit shown after its counts (``{"simulate": "s"}``); ``prefix`` is put before
    the stages' names. :meth:`section` closes the bars shown so far and starts a new group (a pipeline's next
    stage, whose own stages may be named like earlier ones: the detectors' ``ground-truth``).
    """

    def __init__(
        self, console: Any = None, *, units: dict[str, str] | None = None, prefix: str = "", transient: bool = False
    ) -> None:
        self.console = console
        self.units = dict(units or {})
        self.prefix = prefix
        self.transient = transient
        self._tasks: dict[str, Any] = {}
        self.bars = self._new()
        self._live = False

    def _new(self) -> Any:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        return Progress(
            TextColumn("[bold]{task.description:<16}"),
            BarColumn(),
            TextColumn("{task.completed:.0f}/{task.total:.0f}{task.fields[unit]}"),
            TimeElapsedColumn(),
            console=self.console,
            transient=self.transient,
        )

    def __enter__(self) -> ProgressBars:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._live:  # the display starts with the first bar: a group without bars prints nothing
            self.bars.stop()
            self._live = False

    def section(self, prefix: str = "") -> None:
        """End the bars shown so far (they stay on screen unless transient) and start an empty group."""
        self.__exit__()
        self.prefix = prefix
        self._tasks = {}
        self.bars = self._new()

    def __call__(self, stage: str, done: int, total: int) -> None:
        key = f"{self.prefix}{stage}"
        task = self._tasks.get(key)
        if task is None:
            if not self._live:
                self.bars.start()
                self._live = True
            unit = self.units.get(stage, "")
            task = self._tasks[key] = self.bars.add_task(key, total=total, unit=f" {unit}" if unit else "")
        self.bars.update(task, completed=done, total=total)


class CampaignBar:
    """The campaign's bar, driven by ``run_campaign``'s progress callback: trials done of those to run (stage
    ``trials``), the failed ones (stage ``failed``), the rate and the estimated time left."""

    def __init__(self, console: Any = None) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.bars = Progress(
            TextColumn("[bold]campaign[/]"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("failed [red]{task.fields[failed]}[/]"),
            TextColumn("{task.fields[rate]}"),
            TextColumn("ETA {task.fields[eta]}"),
            TimeElapsedColumn(),
            console=console,
            transient=False,
        )
        self._task: Any = None
        self._failed = 0

    def __enter__(self) -> CampaignBar:
        self.bars.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.bars.stop()

    def __call__(self, stage: str, done: int, total: int) -> None:

        if self._task is None:
            self._task = self.bars.add_task("trials", total=total, failed=0, rate="-", eta="-")
        if stage == "failed":
            self._failed = done
            self.bars.update(self._task, failed=done)
            return
        task = self.bars.tasks[0]
        elapsed = task.elapsed or 0.0
        rate = 60.0 * done / elapsed if elapsed > 0 and done else 0.0
        eta = (total - done) / rate * 60.0 if rate > 0 else None
        self.bars.update(
            self._task,
            completed=done,
            total=total,
            failed=self._failed,
            rate=f"{rate:.1f} trials/min" if rate > 0 else "-",
            eta="-" if eta is None else time.strftime("%H:%M:%S", time.gmtime(eta)),
        )


def print_analysis(summary: dict, console=None) -> None:
    from rich.console import Console
    from rich.table import Table

    con = console or Console()
    tab = Table(title=f"per-iteration analysis of {len(summary['pairs'])} scan pair(s) (guess: {summary['guess']})")
    for c in ("t [s]", "variant", "iters", "reason", "n_valid first->last", "trend", "err_t [m]", "err_r [deg]"):
        tab.add_column(c)
    for p in summary["pairs"]:
        for v, r in p["variants"].items():
            ef = r["error_final"]
            tab.add_row(
                f"{p['t_s']:.2f}",
                v,
                str(r["iterations"]),
                r["reason"],
                f"{r['n_valid_first']:.0f}->{r['n_valid_last']:.0f}" if r["n_valid_first"] is not None else "-",
                r["trend"],
                _fmt(ef["t_m"], "m") if ef else "-",
                _fmt(ef["r_deg"], "deg") if ef else "-",
            )
    con.print(tab)
    o = summary["observation"]
    con.print(
        f"adaptive threshold: count falls in {o['at']['falls']}/{o['at']['pairs']}; "
        f"static threshold: count rises in {o['dist']['rises']}/{o['dist']['pairs']} "
        f"-> the study's observation {'holds' if o['holds'] else 'does not hold'} here"
    )


def print_spec(result: Any, console: Any = None) -> None:
    """A spec's outcome (:class:`navscope.run.spec.SpecResult`) as a pass/fail table."""
    from rich.console import Console
    from rich.table import Table

    con = console or Console()
    if console is None and not con.is_terminal:
        con = Console(width=170)
    table = Table(title=f"navscope test {result.name}")
    for c in ("scenario", "expectation", "result", "found"):
        table.add_column(c)
    for scenario, expectation, ok, found in result.rows:
        table.add_row(scenario, expectation, "[green]pass[/]" if ok else "[bold red]FAIL[/]", found)
    con.print(table)
    con.print("[green]all expectations hold[/]" if result.ok else "[bold red]some expectations failed[/]")


def print_reference(summary, console=None) -> None:
    """The reference built from the scans (:class:`navscope.reference.ReferenceSummary`): its headline, why
    pairs are not scored, the relations check and the held-out relations against their floor."""
    from rich.console import Console
    from rich.table import Table

    if console is None:
        console = Console(markup=False)
    console.print(summary.headline(), highlight=False, markup=False, soft_wrap=True)
    table = Table(
        title=f"pairs not wholly scored ({summary.n_pairs - summary.n_scored} of {summary.n_pairs}; translation "
        f"not judged on {summary.n_pairs - summary.n_scored_t}, heading on {summary.n_pairs - summary.n_scored_r}, "
        f"neither on {summary.n_judged_nothing})"
    )
    table.add_column("why not", style="bold")
    table.add_column("pairs", justify="right")
    table.add_column("%", justify="right")
    for why, n in summary.why_not.items():
        table.add_row(why, str(n), f"{100.0 * n / max(summary.n_pairs, 1):.1f}")
    console.print(table)
    r = summary.relations
    if r is not None:
        console.print(
            f"relations: {r.n_checked} of {r.n_local} local relations matched directly on their end scans; "
            f"relation vs match median {r.floor_median_mm:.1f} mm / {r.floor_median_deg:.2f} deg; points within "
            f"{1000 * summary.options.fit_radius_m:.0f} mm: {r.fit_at_relation_median:.2f} at the relation, "
            f"{r.fit_at_match_median:.2f} at the match; {r.n_contradicted} contradicted by their own scans",
            highlight=False,
            markup=False,
            soft_wrap=True,
        )
    h = summary.held_out
    if h is not None:
        console.print(
            f"held-out relations ({h.folds}-fold, {h.n_relations}): the graph without them is "
            f"{h.median_mm:.1f} mm / {h.median_deg:.2f} deg from them (median); their direct-match floor "
            f"{h.floor_median_mm:.1f} mm / {h.floor_median_deg:.2f} deg",
            highlight=False,
            markup=False,
            soft_wrap=True,
        )
    console.print(
        f"built in {summary.time_s.get('total', float('nan')):.1f} s; abnormal-pair floor "
        f"{100 * summary.floor_m:.1f} cm / {summary.floor_deg:.2f} deg",
        highlight=False,
        markup=False,
    )


def print_score(sc: dict, console: Any = None, pooled_only: bool = False) -> None:
    """A singularity score (:mod:`navscope.singularity.score`, :mod:`navscope.singularity.pairs`): what the
    reference is, what counts as abnormal and what the chance precision is, then per detector and solution
    (only the pooled rows with ``pooled_only``) precision beside its chance level, recall (and on gross spans
    when the reference has them), the median onset latency in seconds and the cause accuracy; "-" where a
    figure has no meaning (no detections, no reference spans, a reference that names no causes)."""
    from rich.console import Console
    from rich.table import Table

    con = console or Console(markup=False)

    def f(v: Any) -> str:
        return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.2f}"

    for key, lead in (("reference_headline", ""), ("abnormal", "abnormal: "), ("chance", "")):
        if sc.get(key):
            con.print(lead + str(sc[key]), highlight=False, markup=False, soft_wrap=True)
    scans = sc.get("reference") == "scans"
    tol = sc.get("tolerance", {})
    what = {"scans": "the reference built from the scans", "event log": "the testbed's event log"}.get(
        str(sc.get("reference")), f"the {sc.get('reference', 'event log')}"
    )
    st = Table(
        title=f"score against {what} (tolerance -{tol.get('before_s', 0):g} / +{tol.get('after_s', 0):g} s)"
        + (
            "; cause accuracy: - (the reference names no causes)"
            if sc.get("reference") != "event log"
            else "; cause accuracy: the share of the events found whose detection names an accepted cause"
        )
    )
    cols = ["detector", "solution"] + (["judged by"] if scans else [])
    cols += ["precision", "chance", "recall"] + (["gross recall"] if scans else [])
    cols += ["median latency (s)", "cause acc.", "detections", "spans" if scans else "expected"]
    cols += ["gross"] if scans else []
    for c in cols:
        st.add_column(c, justify="left" if c in ("detector", "solution", "judged by") else "right")
    for det, d in (sc.get("detectors") or {}).items():
        rows = ([] if pooled_only else list((d.get("solutions") or {}).items())) + [("(all)", d.get("overall") or {})]
        for sol, r in rows:
            n_ref = r.get("spans", 0) if scans else r.get("expected_events", 0)
            if not scans and sol != "(all)" and not r.get("detections") and not n_ref:
                continue
            row = [det, sol] + ([r.get("judged_by_matcher", "-") if sol != "(all)" else "-"] if scans else [])
            row += [f(r.get("precision")), f(r.get("chance_precision")), f(r.get("recall"))]
            row += [f(r.get("gross_recall"))] if scans else []
            row += [f(r.get("latency_median_s")), f(r.get("cause_accuracy")), str(r.get("detections", 0)), str(n_ref)]
            row += [str(r.get("gross_spans", 0))] if scans else []
            st.add_row(*row)
    con.print(st)


def print_profile(profile: Any, console: Any = None) -> None:
    """A fitted profile (:class:`navscope.calibrate.Profile`): one line per parameter, estimate and spread."""
    from rich.console import Console
    from rich.table import Table

    if console is None:
        console = Console(markup=False)
    console.print(
        f"profile {profile.name!r} from {profile.source} (truth: {profile.truth})", highlight=False, markup=False
    )
    table = Table()
    for col in ("parameter", "estimate", "spread", "note"):
        table.add_column(col, justify="right" if col in ("estimate", "spread") else "left")
    for section in ("laser", "odometry", "operator", "scene"):
        part = getattr(profile, section)
        for key, value in part:
            if not hasattr(value, "value"):
                continue
            table.add_row(f"{section}.{key}", _num(value.value, ".4g"), _num(value.spread, ".2g"), value.note)
    console.print(table)


def print_comparison(result: Any, console: Any = None) -> None:
    """A model comparison (:class:`navscope.calibrate.compare.ModelComparison`): a row per statistic."""
    from rich.console import Console
    from rich.table import Table

    if console is None:
        console = Console(markup=False)
    counts = result.counts()
    console.print(
        f"{result.real} against {len(result.simulated)} simulated log(s), truth: {result.truth}; "
        + ", ".join(f"{v} {k}" for k, v in sorted(counts.items())),
        highlight=False,
        markup=False,
        soft_wrap=True,
    )
    table = Table()
    for col in ("statistic", "unit", "real", "simulated", "distance", "real vs real", "verdict"):
        table.add_column(col, justify="right" if col in ("real", "simulated", "distance", "real vs real") else "left")
    for r in result.rows:
        dist = "-" if r.distance is None else f"{r.distance_kind} {r.distance:.3g}"
        verdict = r.verdict if r.factor is None or r.verdict != "off" else f"off x{r.factor:.1f}"
        table.add_row(
            r.label, r.unit, _num(r.real, ".4g"), _num(r.simulated, ".4g"), dist, _num(r.spread, ".3g"), verdict
        )
    console.print(table)
    if result.vo_rows:
        fm, fd = result.vo_floor
        vo = Table(
            title=f"VO per-pair errors, real / simulated, judged by {result.vo_judge}; abnormal beyond "
            f"{1000 * fm:.1f} mm or {fd:.2f} deg"
        )
        for col in ("solution", "p50 mm", "p90 mm", "p50 deg", "p90 deg", "abnormal %", "verdict"):
            vo.add_column(col, justify="left" if col in ("solution", "verdict") else "right")
        for r in result.vo_rows:
            vo.add_row(
                r.name,
                f"{r.real_p50_mm:.2f} / {r.sim_p50_mm:.2f}",
                f"{r.real_p90_mm:.2f} / {r.sim_p90_mm:.2f}",
                f"{r.real_p50_deg:.3f} / {r.sim_p50_deg:.3f}",
                f"{r.real_p90_deg:.3f} / {r.sim_p90_deg:.3f}",
                f"{100 * r.real_abnormal:.1f} / {100 * r.sim_abnormal:.1f}",
                r.verdict,
            )
        console.print(vo)
        same = "the same" if result.ranking_real == result.ranking_sim else "not the same"
        console.print(
            f"ranking by p50 (best first): real {', '.join(result.ranking_real)}; simulated "
            f"{', '.join(result.ranking_sim)} ({same})",
            highlight=False,
            markup=False,
            soft_wrap=True,
        )
