"""Performance singularities: where, when and why each navigation solution stops being well behaved.

Detectors, fused per solution (:mod:`navscope.singularity.fuse`), then grouped into incidents
(:mod:`navscope.singularity.incidents`):

* ``ground-truth`` (:mod:`navscope.singularity.gt`): spikes, steps and drift-rate changes in the per-step
  relative-motion error, each judged against the solution's own sliding baseline;
* ``relations`` (the same detector over a relations file, Kuemmerle et al.): the reference of a real log
  without ground truth; each local relation's error is judged against the solution's own distribution;
* ``meta-data`` (:mod:`navscope.singularity.monitor`): the matcher's real-time meta-data and the
  disagreement of VO, encoder and INS increments, each indicator against the solution's own running
  baseline; online (:class:`SingularityMonitor`) and offline (the same baselines and rules over the whole
  recorded table at once, vectorised, with the same events: :mod:`navscope.singularity.meta`).

``detect_run(run_dir, score=False, relations=None, progress=None)`` writes ``RUN/singularities.json``::

    {
      "incidents": [ {id, t_start_s, t_end_s, t_start_rel_s, t_end_rel_s, x_m, y_m, cause, severity, level,
                      solutions, detectors, evidence, stressors, detail}, ... ],
      "events":    [ the per-solution singularities (the incidents' detail), with "S001"... ids ],
      "t0_s":      the first scan's stamp (the origin of every *_rel time),
      "score":     null, or the score against the event log / the relations (navscope.singularity.score)
    }

An incident is one singularity at one time and place with one cause: the solutions affected, the
detectors that agree, the cause's evidence (indicator -> {value, baseline, scale, unit}: the value against the
solution's own baseline median and sigma), its severity and the stressors present. Times ``t_start_s``,
``t_end_s`` are data stamps (the trajectories' clock), ``*_rel_s`` relative to the first scan; ``x_m, y_m`` the
reference pose (ground truth, else the run's best trajectory) at ``t_start_s``.

Severity, on one scale for every detector: the peak strength of the indicators, in multiples of the
detection threshold (1 = at the threshold; for the self-calibrated indicators the threshold is ``k`` = 5
sigmas of the solution's own baseline, or the absolute bar where that is higher), capped at 10. Level: low
below 2, medium from 2, high from 4.

Causes (:data:`CAUSES`): wall-contact, wheel-slip, degenerate-geometry, low-overlap, outliers,
dynamic-obstacle, sensor-dropout, scan-plane-tilt, odometry-stall, unexplained. Stressors
(:data:`navscope.singularity.monitor.STRESSORS`): fast-turn, large-guess, low-overlap, mover-in-view; a
stressor is context and never an incident on its own (a fast turn the solution survives is no failure).

Each per-solution record (``events``) has ``id, solution, t_start_s, t_end_s, t_start_rel_s, t_end_rel_s,
t_peak_s, pose {x_m, y_m, theta_deg}, severity, level, indicators, cause, detectors, stressors, details``
(``details`` holds each detector's own details, the fused cause votes and the ``evidence``); the report and
``navscope test`` specifications read them. The records are typed (:mod:`navscope.singularity.records`:
:class:`Singularity`, :class:`Incident`, :class:`Evidence`, the document :class:`Singularities` with its
``format_version``), in memory exactly as in the file (docs/architecture.md 3.4.9).

Scoring against the testbed's event log is in :mod:`navscope.singularity.score`; test specifications in
:mod:`navscope.run.spec`; per-iteration analysis in :mod:`navscope.singularity.analyze`; figures in
:mod:`navscope.viz.singularities`.
"""

from __future__ import annotations

from typing import Any

from navscope.singularity._common import CAUSES

__all__ = ["CAUSES", "STRESSORS", "detect_run", "SingularityMonitor", "MonitorParams"]


def __getattr__(name: str) -> Any:
    # the detectors load on first use: their records (navscope.singularity.records) sit below the run
    # directory's reader, which the detectors themselves read, and must load without pulling the detectors in
    if name == "detect_run":
        from navscope.singularity.detect import detect_run

        return detect_run
    if name in ("STRESSORS", "MonitorParams", "SingularityMonitor"):
        from navscope.singularity import monitor

        return getattr(monitor, name)
    raise AttributeError(f"module 'navscope.singularity' has no attribute {name!r}")
