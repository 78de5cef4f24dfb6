"""The run report: one self-contained HTML page that answers where, when and why each solution broke.

``build_report(run_dir)`` draws every figure of the run (as the demo does) and writes ``RUN/report.html``. The
page opens on the answer: the reference it judged against (ground truth, or the relations of a real log, with
their coverage), one line per solution (accuracy, verdict, worst incident: when, where, why) and a map of the
reference path, each solution's path and the incidents; a click on an incident opens its drill-down. Below:
the incidents, metrics, maps, errors, an interactive timeline, the testbed's events, the dataset and the
figures. Incidents come typed from ``RUN/singularities.json`` through the run directory's one reader
(:func:`navscope.singularity.records.read_singularities`), formatted by :func:`navscope.report.incidents.incidents_of`. Colours come from
:mod:`navscope.viz.palette`; lengths are metres, headings degrees, times seconds since the first scan.
Everything the page needs is inside it: images as base64 data URIs, the data as embedded JSON (large arrays as
base64-packed typed arrays, laser ranges quantised to centimetres), and plain JavaScript and CSS shipped with
the package.
"""

from __future__ import annotations

from navscope.report.build import build_report, collect_report_data, draw_figures
from navscope.report.incidents import incidents_of

__all__ = ["build_report", "collect_report_data", "draw_figures", "incidents_of"]
