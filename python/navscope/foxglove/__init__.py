"""A run in Foxglove: one MCAP file of Foxglove messages with a layout, or the same messages served live.

``export_foxglove(RUN, OUT.mcap)`` (``navscope export RUN --foxglove OUT.mcap``) writes, through the Foxglove
SDK's MCAP writer on channels carrying the SDK's own schemas (protobuf-encoded ``foxglove.*``, so that the app
needs no extension; the most frequent messages encoded by :mod:`navscope.foxglove.wire` as the SDK encodes
them), and ``OUT.layout.json`` beside it (:mod:`navscope.foxglove.layout`).
``serve_run(RUN)`` (``navscope view RUN``) plays the same topics through the SDK's WebSocket server
(:mod:`navscope.foxglove.live`). Topics:

====================== ======================== =========================================================
topic                  schema                   what
====================== ======================== =========================================================
``/tf``                foxglove.FrameTransforms at each scan: ``world`` -> ``<solution>/base_link`` (the
                                                solution's pose, ground truth's too) -> ``<solution>/laser``
                                                (the laser mount)
``/scan``              foxglove.LaserScan       each scan in the reference's laser frame (ground truth,
                                                else the encoder)
``/<solution>/scan``   foxglove.LaserScan       the same scan in that solution's laser frame, so that it is
                                                drawn at the solution's pose
``/<solution>/path``   foxglove.PosesInFrame    the path so far, once per second of data
``/<solution>/odometry`` foxglove.Odometry      every pose of the solution at its own stamps
``/<solution>/error``  JSON navscope.PoseError  with ground truth: along_track_m, cross_track_m,
                                                heading_deg, position_m, x_m, y_m (first pose aligned)
``/map/ground_truth``, foxglove.PointCloud      the cumulative sensor map: every return placed at the
``/map/<solution>``                             solution's pose, one point per 5 cm cell (field ``hits``)
``/incidents``         foxglove.SceneUpdate     an entity at each incident's place, coloured by cause,
                                                labelled with id, cause, severity and solutions, alive for
                                                its window (at least 1 s)
``/incidents/log``     foxglove.Log             a line at each incident's start
``/events``,           foxglove.SceneUpdate,    the testbed's physical events (simulated runs) the same way
``/events/log``        foxglove.Log
====================== ======================== =========================================================

Times are the data's own stamps: message timestamps are the stamps as recorded; log times are the same,
made strictly increasing per topic where a real log's clock stepped back. Topics without a message (no ground
truth, no incident) are left out; a run without ground truth shows the paths and maps that exist.
"""

from __future__ import annotations

from navscope.foxglove.export import ExportResult, export_foxglove, load_scene, streams
from navscope.foxglove.incidents import read_incidents
from navscope.foxglove.layout import build_layout, layout_path
from navscope.foxglove.live import LiveServer, serve_run

__all__ = [
    "export_foxglove",
    "ExportResult",
    "load_scene",
    "streams",
    "read_incidents",
    "build_layout",
    "layout_path",
    "LiveServer",
    "serve_run",
]
