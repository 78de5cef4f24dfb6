"""The campaign report: tables and figures across trials, from ``DIR/results.duckdb``.

Writes ``DIR/report.html`` and ``DIR/figures/*.png``:
- a summary (trials planned / done / failed) and, per solution, the count, failure rate, median and mean of
  every kept metric and the singularities per trial;
- box plots of each metric's distribution per solution (``box_<metric>.png``);
- the performance envelope: failure rate, singularities per trial and the median of the first metric against
  each swept parameter, one line per solution (``envelope_<parameter>.png``), with the same figures as tables;
- singularity counts by cause per solution;
- the worst trials (by the first metric) and the failed ones, linked to their run directories.
"""

from __future__ import annotations

import html
import json
import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navscope.base.atomic import savefig, write_text
from navscope.base.safepath import check_name, inside
from navscope.campaign.db import DB_NAME, SING_COLUMNS, ResultsDB, timing_column
from navscope.campaign.spec import metric_column
from navscope.errors import InputError
from navscope.rundir import RunDir
from navscope.viz.palette import colour_of

__all__ = ["build_campaign_report", "load_results"]

N_WORST = 10


def load_results(out: str | Path) -> tuple[list[dict[str, Any]], dict[str, Any], int]:
    """(rows of ``results`` as dicts, the campaign spec as recorded, number of trials planned)."""
    out = Path(out)
    path = out / DB_NAME
    if not path.is_file():
        raise InputError(f"{out}: not a campaign directory (no {DB_NAME})")
    try:
        db = ResultsDB(path, read_only=True)
    except InputError as exc:
        if "lock" not in str(exc).lower():
            raise
        db = _snapshot(path)  # a campaign is running: report on a copy of what it has committed so far
    try:
        cur = db.con.execute("SELECT * FROM results ORDER BY trial_id, solution")
        cols = [d[0] for d in cur.description]
        rows = [dict(zip(cols, r)) for r in cur.fetchall()]
        meta = dict(db.con.execute("SELECT key, value FROM campaign").fetchall())
        spec = json.loads(meta.get("spec", "{}"))
        planned = db.scalar("SELECT count(*) FROM trials")
    finally:
        db.con.close()
        snap = db.snapshot_dir
        if snap is not None:
            import shutil

            shutil.rmtree(snap, ignore_errors=True)
    for r in rows:  # the report reads and writes in each kept run folder: only the campaign's own
        rd = r.get("run_dir")
        if rd is not None:
            where = f"{path}: trial {r.get('trial_id')!r} ({r.get('solution')})"
            parts = Path(str(rd)).parts
            if len(parts) != 2 or parts[0] != "runs":
                raise InputError(f"{where}: run_dir {rd!r} is not runs/<trial> of the campaign folder; refused")
            check_name(parts[1], "run_dir: trial folder", where)
            inside(out, str(rd), where, "run_dir")
    return rows, spec, planned


def _snapshot(path: Path) -> ResultsDB:
    """A private copy of a database that a running campaign holds (DuckDB admits one writing process)."""
    import shutil
    import tempfile

    last: Exception | None = None
    for _ in range(3):  # a copy taken during a commit may be torn: take another
        tmp = Path(tempfile.mkdtemp(prefix="navscope-campaign-report-"))
        try:
            shutil.copy2(path, tmp / path.name)
            wal = path.with_name(path.name + ".wal")
            if wal.exists():
                shutil.copy2(wal, tmp / wal.name)
            db = ResultsDB(tmp / path.name)
            db.snapshot_dir = tmp
            return db
        except Exception as exc:
            shutil.rmtree(tmp, ignore_errors=True)
            last = exc
    raise InputError(f"{path}: cannot read the results of the running campaign: {last}")


def _num(v: Any) -> float | None:
    if v is None:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def _fmt(v: Any, digits: int = 4) -> str:
    f = _num(v)
    if f is None:
        return "–" if v is None else html.escape(str(v))
    if f == int(f) and abs(f) < 1e9 and isinstance(v, int):
        return str(int(f))
    return f"{f:.{digits}g}"


def _table(header: list[str], body: list[list[str]], cls: str = "") -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    rows = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in body)
    return f'<table class="{cls}"><thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>'


def _value_key(v: Any):
    f = _num(v)
    return (0, f, "") if f is not None else (1, 0.0, str(v))


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "._-" else "_" for c in name)


def _run_reports(out: Path, run_dirs: list[str]) -> list[str]:
    """Build the run report (RUN/report.html) of these run directories where it is missing; returns problems."""
    from navscope.report import build_report

    problems = []
    for rd in dict.fromkeys(run_dirs):
        path = out / rd
        if not path.is_dir() or RunDir(path).report_path.exists():
            continue
        try:
            build_report(path)
        except Exception as exc:  # a broken run directory must not stop the campaign report
            problems.append(f"{rd}: {type(exc).__name__}: {exc}")
    return problems


@dataclass
class _Campaign:
    """What every section of the campaign report is built on: the rows, the spec, the kept metrics (and their
    columns), the swept parameters, the solutions in order and the thresholds of "broken"."""

    out: Path
    rows: list[dict[str, Any]]
    spec: dict[str, Any]
    planned: int
    metrics: list[str]
    params: list[str]
    solutions: list[str]
    thresholds: dict[str, float]  # metric column -> the value above which a solution counts as broken
    by_sol: dict[str, list[dict[str, Any]]]

    @property
    def mcols(self) -> list[str]:
        return [metric_column(m) for m in self.metrics]

    @property
    def first(self) -> str | None:
        """The column of the first kept metric (the envelope's and the worst trials' measure)."""
        return self.mcols[0] if self.metrics else None

    def broken(self, r: dict[str, Any]) -> bool:
        """Failed, or past a threshold of the campaign (where the solution breaks)."""
        if r["status"] != "ok":
            return True
        return any((x := _num(r.get(c))) is not None and x > v for c, v in self.thresholds.items())

    def ok_values(self, solution: str, col: str) -> list[float]:
        return [v for v in (_num(r.get(col)) for r in self.by_sol[solution] if r["status"] == "ok") if v is not None]


def _campaign(out: Path) -> _Campaign:
    rows, spec, planned = load_results(out)
    metrics = [m for m in spec.get("metrics", []) if rows and metric_column(m) in rows[0]]
    params = [k for k in (spec.get("sweep") or {}) if rows and k in rows[0]]
    if len({r["world"] for r in rows}) > 1:
        params = ["world", *params]  # the scenarios are one more axis of the envelope
    solutions = list(dict.fromkeys(list(spec.get("solutions", [])) + [r["solution"] for r in rows]))
    by_sol: dict[str, list[dict]] = defaultdict(list)
    for r in rows:
        by_sol[r["solution"]].append(r)
    return _Campaign(
        out=out,
        rows=rows,
        spec=spec,
        planned=planned,
        metrics=metrics,
        params=params,
        solutions=[s for s in solutions if by_sol.get(s)],
        thresholds={metric_column(m): float(v) for m, v in (spec.get("thresholds") or {}).items()},
        by_sol=by_sol,
    )


def _summary_html(c: _Campaign) -> str:
    """What ran: trials recorded and failed, trial time, worlds, seeds, sweep; the rule of "broken"."""
    rows, spec = c.rows, c.spec
    done = len({r["trial_id"] for r in rows})
    failed = len({r["trial_id"] for r in rows if r["status"] != "ok"})
    cpu = sum(_num(r.get(timing_column("trial"))) or 0.0 for r in {r["trial_id"]: r for r in rows}.values())
    rule = ""
    if c.thresholds:
        rule = (
            "<p>Broken = failed, or "
            + html.escape(", ".join(f"{m} > {v:g}" for m, v in (spec.get("thresholds") or {}).items()))
            + ".</p>"
        )
    return rule + (
        f"<p>{done} of {c.planned} trials recorded ({c.planned - done} missing), "
        f"{failed} with a failed solution; {len(rows)} rows; {cpu:.1f} s of trial time. "
        f"Worlds: {html.escape(', '.join(spec.get('worlds', [])))}; seeds: {html.escape(str(spec.get('seeds', [])))}; "
        f"sweep: {html.escape(json.dumps(spec.get('sweep', {})))}.</p>"
    )


def _per_solution_html(c: _Campaign) -> str:
    """One line per solution: rows, failure (and broken) rate, each metric's median (mean), singularities."""
    header = (
        ["solution", "rows", "failed"]
        + (["broken"] if c.thresholds else [])
        + [f"{m} median (mean)" for m in c.metrics]
        + ["singularities / trial"]
    )
    body = []
    for s in c.solutions:
        rs = c.by_sol[s]
        ok = [r for r in rs if r["status"] == "ok"]
        swatch = f'<span class="swatch" style="background:{colour_of(s)}"></span>'
        line = [swatch + html.escape(s), str(len(rs)), f"{100.0 * (len(rs) - len(ok)) / len(rs):.0f} %"]
        if c.thresholds:
            line.append(f"{100.0 * sum(c.broken(r) for r in rs) / len(rs):.0f} %")
        for col in c.mcols:
            vals = c.ok_values(s, col)
            line.append(f"{_fmt(float(np.median(vals)))} ({_fmt(float(np.mean(vals)))})" if vals else "–")
        sing = [_num(r.get("sing_total")) or 0.0 for r in ok]
        body.append(line + [_fmt(float(np.mean(sing))) if sing else "–"])
    return "<h2>Per solution</h2>" + _table(header, body)


def _box_plot(c: _Campaign, metric: str, col: str, fig_dir: Path) -> str | None:
    """figures/box_<metric>.png: the metric's distribution per solution, each in its colour."""
    import matplotlib.pyplot as plt

    keep = [(s, d) for s in c.solutions if (d := c.ok_values(s, col))]
    if not keep:
        return None
    fig, ax = plt.subplots(figsize=(min(6.0, max(4.0, 0.9 * len(c.solutions) + 1.5)), 3.4))
    box = ax.boxplot([d for _, d in keep], showmeans=True, patch_artist=True)
    for patch, (s, _) in zip(box["boxes"], keep):  # each solution in its colour, as in every run figure
        patch.set_facecolor(colour_of(s))
        patch.set_alpha(0.45)
        patch.set_edgecolor(colour_of(s))
    flat = [v for _, d in keep for v in d]
    if min(flat) > 0 and max(flat) / min(flat) > 100:
        ax.set_yscale("log")  # solutions orders of magnitude apart
    ax.set_xticks(range(1, len(keep) + 1), [s for s, _ in keep], rotation=20)
    ax.set_ylabel(metric)
    ax.set_title(f"{metric} across trials")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fname = f"box_{_safe(col)}.png"
    savefig(fig, fig_dir / fname, dpi=90)
    plt.close(fig)
    return f'<figure><img src="figures/{fname}" alt="{html.escape(metric)}"></figure>'


def _distributions_html(c: _Campaign, fig_dir: Path) -> str:
    boxes = [b for m, col in zip(c.metrics, c.mcols) if (b := _box_plot(c, m, col, fig_dir)) is not None]
    return "<h2>Metric distributions</h2>" + ("".join(boxes) or "<p>No metric values.</p>")


def _envelope_stats(c: _Campaign, p: str, vals: list[Any]) -> tuple[dict[str, dict[str, list]], list[list[str]]]:
    """Per solution and value of ``p``: the broken (or failure) rate, singularities per trial and the first
    metric's median; and the same as table rows."""
    stats: dict[str, dict[str, list[float | None]]] = {}
    body = []
    for s in c.solutions:
        fr, sr, mr = [], [], []
        for v in vals:
            rs = [r for r in c.by_sol[s] if r.get(p) == v]
            ok = [r for r in rs if r["status"] == "ok"]
            n_bad = sum(c.broken(r) for r in rs) if c.thresholds else len(rs) - len(ok)
            fr.append(100.0 * n_bad / len(rs) if rs else None)
            sr.append(float(np.mean([_num(r.get("sing_total")) or 0.0 for r in ok])) if ok else None)
            mv = [x for x in (_num(r.get(c.first)) for r in ok) if x is not None] if c.first else []
            mr.append(float(np.median(mv)) if mv else None)
            body.append(
                [
                    html.escape(s),
                    _fmt(v),
                    _fmt(fr[-1], 3) + (" %" if fr[-1] is not None else ""),
                    _fmt(sr[-1], 3),
                    _fmt(mr[-1]),
                ]
            )
        stats[s] = {"fail": fr, "sing": sr, "metric": mr}
    return stats, body


def _envelope_figure(c: _Campaign, p: str, vals: list[Any], stats: dict[str, dict[str, list]], fig_dir: Path) -> str:
    """figures/envelope_<p>.png: the envelope's panels against the values of ``p``; returns the file name."""
    import matplotlib.pyplot as plt

    panels = [
        ("fail", "broken: failed or past a threshold (%)" if c.thresholds else "failure rate (%)"),
        ("sing", "singularities per trial"),
    ]
    if c.first:
        panels.append(("metric", f"median {c.metrics[0]}"))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4), squeeze=False)
    xs = np.arange(len(vals))
    for ax, (key, label) in zip(axes[0], panels):
        for s in c.solutions:
            y = np.array([np.nan if v is None else v for v in stats[s][key]], dtype=float)
            ax.plot(xs, y, marker="o", label=s, color=colour_of(s))
        ax.set_xticks(xs, [_fmt(v) for v in vals])
        ax.set_xlabel(p)
        ax.set_ylabel(label)
        if key == "fail":
            ax.set_ylim(-3, 103)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.suptitle(f"performance envelope against {p}")
    fig.tight_layout()
    fname = f"envelope_{_safe(p)}.png"
    savefig(fig, fig_dir / fname, dpi=90)
    plt.close(fig)
    return fname


def _envelope_html(c: _Campaign, fig_dir: Path) -> str:
    """Per swept parameter (and the world, with several): where each solution breaks, figure and table."""
    parts = []
    for p in c.params:
        keys = sorted(
            {json.dumps(r.get(p)) for r in c.rows if r.get(p) is not None}, key=lambda x: _value_key(json.loads(x))
        )
        vals = [json.loads(v) for v in keys]
        if not vals:
            continue
        stats, body = _envelope_stats(c, p, vals)
        fname = _envelope_figure(c, p, vals, stats, fig_dir)
        header = [
            "solution",
            p,
            "broken" if c.thresholds else "failed",
            "singularities / trial",
            f"median {c.metrics[0] if c.metrics else ''}",
        ]
        parts.append(
            f'<h3>{html.escape(p)}</h3><figure><img src="figures/{fname}" alt="envelope {html.escape(p)}"></figure>'
            + _table(header, body)
        )
    return "<h2>Performance envelope</h2>" + ("".join(parts) or "<p>Nothing swept.</p>")


def _causes_html(c: _Campaign) -> str:
    causes = [col for col in SING_COLUMNS[1:] if any((_num(r.get(col)) or 0) > 0 for r in c.rows)]
    if not causes:
        return ""
    body = [
        [html.escape(s)] + [_fmt(sum(_num(r.get(col)) or 0 for r in c.by_sol[s]), 3) for col in causes]
        for s in c.solutions
    ]
    return "<h2>Singularities by cause</h2>" + _table(
        ["solution"] + [col[5:].replace("_", "-") for col in causes], body
    )


def _link(c: _Campaign, r: dict[str, Any]) -> str:
    """The trial's id, linked to its run report (else its run directory) when the campaign kept it."""
    rd = r.get("run_dir")
    tid = html.escape(r["trial_id"])
    if not rd or not (c.out / rd).exists():
        return tid
    report = RunDir(c.out / rd).report_path
    target = f"{rd}/{report.name}" if report.exists() else f"{rd}/"
    return f'<a href="{html.escape(target)}">{tid}</a>'


def _params_of(c: _Campaign, r: dict[str, Any]) -> str:
    return html.escape(", ".join(f"{k}={_fmt(r.get(k))}" for k in c.params if k != "world"))


def _trial_cells(c: _Campaign, r: dict[str, Any]) -> list[str]:
    return [_link(c, r), html.escape(r["solution"]), html.escape(str(r["world"])), str(r["seed"]), _params_of(c, r)]


def _worst_html(c: _Campaign, run_reports: int) -> str:
    """The worst trials by the first metric (their run reports built first when ``run_reports`` asks)."""
    first = c.first
    if not first:
        return ""
    ranked = sorted(
        (r for r in c.rows if r["status"] == "ok" and _num(r.get(first)) is not None),
        key=lambda r: -(_num(r.get(first)) or 0.0),
    )[:N_WORST]
    note = ""
    if run_reports > 0:
        problems = _run_reports(c.out, [r["run_dir"] for r in ranked[:run_reports] if r.get("run_dir")])
        if problems:
            note = "<p>Run reports not built: " + html.escape("; ".join(problems)) + "</p>"
    body = [_trial_cells(c, r) + [_fmt(r.get(first)), _fmt(r.get("sing_total"))] for r in ranked]
    m = c.metrics[0]
    return note + (
        f"<h2>Worst trials by {html.escape(m)}</h2>"
        + _table(["trial", "solution", "world", "seed", "parameters", m, "singularities"], body)
    )


def _failed_html(c: _Campaign) -> str:
    failed = [r for r in c.rows if r["status"] != "ok"]
    if not failed:
        return ""
    body = [_trial_cells(c, r) + [f"<code>{html.escape(str(r.get('error') or ''))[:400]}</code>"] for r in failed[:50]]
    return f"<h2>Failed ({len(failed)} rows)</h2>" + _table(
        ["trial", "solution", "world", "seed", "parameters", "error"], body
    )


_STYLE = (
    "body{font-family:system-ui,sans-serif;margin:2em;max-width:1200px}"
    "table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #ccc;padding:3px 8px;font-size:13px}"
    "th{background:#f2f2f2}figure{display:inline-block;margin:0.5em;vertical-align:top}img{max-width:100%}"
    "code{font-size:12px}"
    ".swatch{display:inline-block;width:11px;height:11px;border-radius:2px;margin-right:5px;vertical-align:-1px}"
)


def build_campaign_report(out: str | Path, run_reports: int = 0) -> Path:
    """Write ``out/report.html`` and ``out/figures/*.png`` for a campaign directory; returns the page.

    ``run_reports``: also build the run report of the worst ``run_reports`` trials (by the first metric), so
    that their links open a page rather than a folder.
    """
    import matplotlib

    matplotlib.use("Agg")
    out = Path(out)
    c = _campaign(out)
    fig_dir = out / "figures"
    fig_dir.mkdir(exist_ok=True)
    for old in fig_dir.glob("*.png"):
        if old.name.startswith(("box_", "envelope_")):
            old.unlink()
    # the worst trials' run reports are built before the page's links to them are written
    worst = _worst_html(c, run_reports)
    parts = [
        _summary_html(c),
        _per_solution_html(c),
        _distributions_html(c, fig_dir),
        _envelope_html(c, fig_dir),
        _causes_html(c),
        worst,
        _failed_html(c),
    ]
    name = c.spec.get("name") or out.name
    page = out / "report.html"
    write_text(
        page,
        '<!doctype html><html><head><meta charset="utf-8">'
        f"<title>navscope campaign {html.escape(name)}</title><style>{_STYLE}</style></head><body>"
        f"<h1>Campaign {html.escape(name)}</h1>" + "".join(parts) + "</body></html>",
        encoding="utf-8",
    )
    return page
