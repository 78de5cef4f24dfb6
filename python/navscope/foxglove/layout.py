"""The Foxglove layout written beside an export: ``OUT.layout.json``, for the app's "Import from file...".

The file is a layout as the app exports it (``configById``, ``globalVariables``, ``userNodes``,
``playbackConfig``, ``layout``); each panel's configuration is built with the SDK's typed layout classes
(``foxglove.layouts``). Panels:

- 3D (left): the maps, ``/scan``, every solution's path, the incidents and the testbed's events, seen from
  above and following the reference robot (ground truth, else the encoder); one map is shown, the others
  and the per-solution scans can be switched on in the panel's topic list;
- Plot (top right): the error series along track and across track in metres (with ground truth), else the
  solutions' positions;
- Plot (middle right): the heading error in degrees (with ground truth), else nothing;
- Log (bottom right): the incidents' log lines (else the testbed's events').

The names of the frames and topics that both the export and the layout use (``frame_of``, ``laser_frame_of``,
``map_topic``) are defined here, below the export, which imports them: the layout reads a scene and its
streams only through the small protocols ``SceneLike`` and ``StreamLike``.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

from navscope.base.atomic import write_text
from navscope.errors import InputError

__all__ = [
    "frame_of",
    "laser_frame_of",
    "map_topic",
    "build_layout",
    "write_layout",
    "layout_path",
    "layout_topics",
    "solution_colours",
    "message_path",
    "path_topic",
]

GT = "ground-truth"


def frame_of(solution: str) -> str:
    """The base frame of a solution in ``/tf``."""
    return f"{solution}/base_link"


def laser_frame_of(solution: str) -> str:
    """The laser frame of a solution in ``/tf`` (its base frame composed with the laser mount)."""
    return f"{solution}/laser"


def map_topic(solution: str) -> str:
    """The topic of a solution's cumulative sensor map."""
    return "/map/ground_truth" if solution == GT else f"/map/{solution}"


class SceneLike(Protocol):
    """What the layout reads of a run's scene (a :class:`navscope.foxglove.export.Scene`)."""

    @property
    def solutions(self) -> list[str]: ...
    @property
    def reference(self) -> str: ...
    @property
    def evaluation(self) -> dict[str, Any] | None: ...


class StreamLike(Protocol):
    """What the layout reads of a topic (a :class:`navscope.foxglove.export.Stream`)."""

    @property
    def topic(self) -> str: ...


_FIXED = {"ground-truth": "#2ca02c", "encoder": "#d62728", "ins": "#ff7f0e"}
_PALETTE = ["#1f77b4", "#9467bd", "#8c564b", "#e377c2", "#bcbd22", "#17becf", "#7f7f7f", "#aec7e8", "#98df8a"]


def layout_path(mcap: str | Path) -> Path:
    """``OUT.layout.json`` beside ``OUT.mcap``."""
    p = Path(mcap)
    return p.with_name(p.stem + ".layout.json")


def solution_colours(names: list[str]) -> dict[str, str]:
    """A colour per solution, the same hues as the figures (encoder red, INS orange, ground truth green)."""
    out, k = {}, 0
    for n in names:
        if n in _FIXED:
            out[n] = _FIXED[n]
        else:
            out[n] = _PALETTE[k % len(_PALETTE)]
            k += 1
    return out


def message_path(topic: str, fields: str) -> str:
    """A Foxglove message path: the topic (quoted when it has characters beyond ``[A-Za-z0-9_/-]``, as the
    app's message-path grammar asks) and the field path."""
    if not re.fullmatch(r"[A-Za-z0-9_/-]+", topic):
        topic = '"' + topic.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return f"{topic}.{fields}"


def path_topic(path: str) -> str:
    """The topic of a message path (inverse of the quoting in :func:`message_path`)."""
    if path.startswith('"'):
        m = re.match(r'"((?:[^"\\]|\\.)*)"', path)
        return re.sub(r"\\(.)", r"\1", m.group(1)) if m else path
    return path.split(".", 1)[0]


def _cfg(obj: Any, title: str) -> dict[str, Any]:
    d = json.loads(obj.to_json())
    d["foxglovePanelTitle"] = title
    return d


def _best(scene: SceneLike) -> str | None:
    """The most accurate non-reference solution by ATE (else the first VO solution, else the first other)."""
    ev = (scene.evaluation or {}).get("solutions") or {}
    others = [n for n in scene.solutions if n != scene.reference]
    scored = []
    for n in others:
        v = ((ev.get(n) or {}).get("ate_m") or {}).get("rmse")
        if isinstance(v, (int, float)):
            scored.append((float(v), n))
    if scored:
        return min(scored)[1]
    vo = [n for n in others if n.startswith("vo-")]
    return (vo or others)[0] if (vo or others) else None


def build_layout(scene: SceneLike, stream_list: Sequence[StreamLike]) -> dict[str, Any]:
    """The layout (a dict) for the topics of ``stream_list``; every topic it names is one of them."""
    import foxglove.layouts as fl

    topics = {s.topic for s in stream_list}
    colours = solution_colours(scene.solutions)
    pos, head, pos_title, head_title = _plot_series(fl, scene, topics, colours)
    log_topic = next((t for t in ("/incidents/log", "/events/log") if t in topics), None)
    log = fl.LogConfig(
        search_terms=[], min_log_level=1, topic_to_render=log_topic, show_level=True, show_name=True, show_time=True
    )
    config = {
        "3D!navscope": _cfg(_three_dee(fl, scene, topics, colours), "map, scan, paths, incidents"),
        "Plot!navscope-position": _cfg(_plot(fl, pos), pos_title),
        "Plot!navscope-heading": _cfg(_plot(fl, head), head_title),
        "RosOut!navscope-log": _cfg(log, "incidents" if log_topic == "/incidents/log" else "events"),
    }
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": {
            "direction": "row",
            "first": "3D!navscope",
            "second": {
                "direction": "column",
                "first": "Plot!navscope-position",
                "second": {
                    "direction": "column",
                    "first": "Plot!navscope-heading",
                    "second": "RosOut!navscope-log",
                    "splitPercentage": 50,
                },
                "splitPercentage": 36,
            },
            "splitPercentage": 58,
        },
    }


def _three_dee(fl: Any, scene: SceneLike, topics: set[str], colours: dict[str, str]) -> Any:
    """The 3D panel: the reference's map shown (else the best solution's), every solution's path, its own
    scan and map hidden until asked, the incidents."""
    best = _best(scene)
    shown_map = map_topic(scene.reference) if map_topic(scene.reference) in topics else None
    t3: dict[str, Any] = {}
    if "/scan" in topics:
        t3["/scan"] = fl.BaseRendererLaserScanTopicSettings(
            visible=True, color_mode="flat", flat_color="#ff2020", point_size=4.0
        )
    for n in scene.solutions:
        if f"/{n}/scan" in topics:
            t3[f"/{n}/scan"] = fl.BaseRendererLaserScanTopicSettings(
                visible=False, color_mode="flat", flat_color=colours[n], point_size=3.0
            )
        mt = map_topic(n)
        if mt in topics:
            t3[mt] = fl.BaseRendererPointCloudTopicSettings(
                visible=mt == shown_map or (shown_map is None and n == best),
                color_mode="flat",
                flat_color="#505050" if n == scene.reference else colours[n],
                point_size=2.0,
            )
        if f"/{n}/path" in topics:
            t3[f"/{n}/path"] = fl.BaseRendererPosesTopicSettings(
                visible=True, type="line", line_width=0.05, gradient=(colours[n], colours[n])
            )
    for topic in ("/incidents", "/events"):
        if topic in topics:
            t3[topic] = fl.BaseRendererSceneUpdateTopicSettings(visible=True)
    return fl.ThreeDeeConfig(
        camera_state=fl.ThreeDeeCameraState(
            distance=30.0,
            perspective=False,
            phi=0.0,
            theta_offset=0.0,
            target=(0.0, 0.0, 0.0),
            target_offset=(0.0, 0.0, 0.0),
            target_orientation=(0.0, 0.0, 0.0, 1.0),
            fovy=45.0,
            near=0.5,
            far=5000.0,
        ),
        follow_tf=frame_of(scene.reference),
        follow_mode="follow-position",
        topics=t3,
        # the frames' axes stay, small and unlabelled: two per solution would hide the paths
        scene=fl.BaseRendererSceneSettings(
            transforms=fl.BaseRendererTransforms(show_label=False, axis_size=0.3, enable_preloading=True)
        ),
    )


def _plot_series(
    fl: Any, scene: SceneLike, topics: set[str], colours: dict[str, str]
) -> tuple[list[Any], list[Any], str, str]:
    """The two plots' series and titles: the error along / across track and in heading of every solution that
    has an error series, else (no ground truth) the positions."""
    err = [n for n in scene.solutions if f"/{n}/error" in topics]
    if not err:
        pos = [
            fl.PlotSeries(
                value=message_path(f"/{n}/odometry", f"pose.position.{a}"),
                enabled=True,
                color=colours[n],
                label=f"{n} {a}",
                timestamp_method="receiveTime",
                line_style="solid" if a == "x" else "dashed",
            )
            for n in scene.solutions
            if f"/{n}/odometry" in topics
            for a in ("x", "y")
        ]
        return pos, [], "position [m] (no ground truth: no error series)", "heading error (no ground truth)"
    pos = [
        fl.PlotSeries(
            value=message_path(f"/{n}/error", f),
            enabled=True,
            color=colours[n],
            label=f"{n} {lab}",
            timestamp_method="receiveTime",
            line_style="solid" if f == "along_track_m" else "dashed",
        )
        for n in err
        for f, lab in (("along_track_m", "along track"), ("cross_track_m", "cross track"))
    ]
    head = [
        fl.PlotSeries(
            value=message_path(f"/{n}/error", "heading_deg"),
            enabled=True,
            color=colours[n],
            label=n,
            timestamp_method="receiveTime",
        )
        for n in err
    ]
    return pos, head, "error along / across track [m]", "heading error [deg]"


def _plot(fl: Any, series: list[Any]) -> Any:
    return fl.PlotConfig(
        paths=series,
        show_legend=True,
        legend_display="top",
        show_x_axis_labels=True,
        show_y_axis_labels=True,
        is_synced=True,
        x_axis_val="timestamp",
    )


def layout_topics(layout: dict[str, Any]) -> set[str]:
    """Every topic a layout names: the 3D panel's topics, the plots' series (the part before the field path)
    and the Log panel's topic."""
    out: set[str] = set()
    for cfg in layout["configById"].values():
        out.update((cfg.get("topics") or {}).keys())
        for p in cfg.get("paths") or []:
            out.add(path_topic(p.get("value", "")))
        if cfg.get("topicToRender"):
            out.add(cfg["topicToRender"])
    return out


def write_layout(path: str | Path, scene: SceneLike, stream_list: Sequence[StreamLike]) -> Path:
    """Write :func:`build_layout` to ``path`` and return it."""
    path = Path(path)
    try:
        write_text(path, json.dumps(build_layout(scene, stream_list), indent=1))
    except OSError as exc:
        raise InputError(f"{path}: cannot write the layout ({exc.strerror or exc})") from None
    return path
