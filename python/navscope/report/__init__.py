"""The run report: one self-contained HTML page (figures, metrics, singularities, an interactive timeline).

``build_report(run_dir)`` reads the run directory (DESIGN 3.4) and writes ``RUN/report.html``. Everything the
page needs is inside it: images as base64 data URIs, the data as embedded JSON (large arrays as base64-packed
typed arrays, laser ranges quantised to centimetres), and plain JavaScript and CSS shipped with the package.
"""

from __future__ import annotations

from navscope.report.build import build_report, collect_report_data

__all__ = ["build_report", "collect_report_data"]
