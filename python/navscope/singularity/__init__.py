"""Performance singularities: where, when and why each navigation solution stops being well behaved.

Two detectors, fused per solution (:mod:`navscope.singularity.fuse`):

* the ground-truth detector (:mod:`navscope.singularity.gt`): spikes, steps and drift-rate changes in the
  per-step relative-motion error, by median/MAD statistics over a sliding window, self-calibrated per run;
* the meta-data detector (:mod:`navscope.singularity.monitor`): the matcher's real-time meta-data and the
  disagreement of VO, encoder and INS increments, online (:class:`SingularityMonitor`) and offline (the
  same monitor over the recorded table, :mod:`navscope.singularity.meta`).

``detect_run(run_dir, score=False)`` writes ``RUN/singularities.json``; scoring against the testbed's event
log is in :mod:`navscope.singularity.score`; test specifications in :mod:`navscope.singularity.spec`;
per-iteration analysis in :mod:`navscope.singularity.analyze`; figures in :mod:`navscope.singularity.figures`.
"""

from __future__ import annotations

from navscope.singularity._common import CAUSES
from navscope.singularity.detect import detect, detect_run, print_table
from navscope.singularity.monitor import MonitorParams, SingularityMonitor

__all__ = ["CAUSES", "detect", "detect_run", "print_table", "SingularityMonitor", "MonitorParams"]
