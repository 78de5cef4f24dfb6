"""Catalogue, "silently wrong": each case gives the right result or a clear error (issue 15, items 3, 5, 6)."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml

from navscope.errors import ConfigError, InputError
from navscope.evaluate import ERROR_COLUMNS
from navscope.io import load
from navscope.nav import run_solutions
from navscope.sim import parse_world, world_text

BOX = world_text("box-room")


# ------------------------------------------------------------------ item 3: ROS 2 bag from a simulated MCAP
def test_ros2_bag_from_simulated_mcap_reads_back(sim_mcap, tmp_path, cli):
    code, out = cli.run("convert", sim_mcap, tmp_path / "out")
    assert code == 0, out
    code, out = cli.run("info", tmp_path / "out")
    assert code == 0 and "box-room" in out, out
    a, b = load(sim_mcap), load(tmp_path / "out")
    assert b.meta["world"] == a.meta["world"] and "walls" in b.meta["world"]
    assert [e.to_dict() for e in b.events] == [e.to_dict() for e in a.events]
    assert b.meta["models"] == a.meta["models"] and b.meta["seed"] == a.meta["seed"]
    for name, s in a.streams().items():
        np.testing.assert_array_equal(getattr(b, name).t, s.t)
    np.testing.assert_array_equal(b.scans.ranges, a.scans.ranges)


# ------------------------------------------------------------------ item 5: world files refused before MuJoCo
def _world(**changes) -> str:
    doc = yaml.safe_load(BOX)
    for dotted, value in changes.items():
        node = doc
        keys = dotted.split(".")
        for k in keys[:-1]:
            node = node[int(k)] if isinstance(node, list) else node.setdefault(k, {})
        node[int(keys[-1]) if isinstance(node, list) else keys[-1]] = value
    return yaml.safe_dump(doc, sort_keys=False)


@pytest.mark.parametrize(
    "changes, expect",
    [
        ({"route.start": [float("nan"), 1.0, 0.0]}, r"route\.start\[0\]: nan is not a finite number"),
        ({"route.start": [1.0, 1.0, float("inf")]}, r"route\.start\[2\]: inf is not a finite number"),
        ({"walls.0": [[0, 0], [1e300, 0], [8, 6]]}, r"walls\[0\]\[1\]\[0\]: 1e\+300 is out of range"),
        ({"route.waypoints": [[4.5, float("nan")]]}, r"route\.waypoints\[0\]\[1\]: nan is not a finite number"),
        ({"faults": [{"sensor": "laser", "at": 1.0, "duration": float("nan")}]}, r"faults\[0\]\.duration: nan"),
        # a pentagram: every turn has the same sign, so a turn-sign convexity check alone takes it
        (
            {
                "floor": [
                    {
                        "polygon": [[4.0, 4.0], [3.412, 2.191], [4.951, 3.309], [3.049, 3.309], [4.588, 2.191]],
                        "friction": 0.5,
                    }
                ]
            },
            r"floor\[0\]\.polygon: its edges cross",
        ),
        (
            {"floor": [{"polygon": [[0, 0], [2, 0], [1, 2], [0, 0.5], [2, 0.5]], "friction": 0.5}]},
            r"floor\[0\]\.polygon",
        ),
        ({"route.waypoints": [[4.0, 3.0]]}, r"route\.waypoints\[0\]: \(4, 3\) is inside obstacles\[0\]"),
        ({"route.waypoints": [[8.0, 3.0]]}, r"route\.waypoints\[0\]: \(8, 3\) is inside walls\[0\]"),
        ({"route.start": [1.0, 0.02, 0.0]}, r"route\.start: the robot .* starts inside or against walls\[0\]"),
        ({"route.start": [6.0, 1.5, 0.0]}, r"route\.start: .* starts inside obstacles\[1\]"),
        ({"walls.0": [[0, 0], [5000, 0], [8, 6]]}, r"walls\[0\]\[1\]: 5000 m is outside"),
    ],
)
def test_bad_world_refused_before_the_physics(changes, expect, tmp_path, cli):
    text = _world(**changes)
    with pytest.raises(ConfigError, match=expect):
        parse_world(text, origin="w.yaml")
    f = tmp_path / "w.yaml"
    f.write_text(text)
    msg = cli.fails("simulate", "--world", f, "--out", tmp_path / "o.mcap", "--duration", "1")
    assert str(f) in msg
    assert not (tmp_path / "o.mcap").exists()


def test_waypoint_behind_a_wall_is_still_allowed():
    """The operator pushing against a wall at a waypoint behind it is a feature of the testbed."""
    w = parse_world(_world(**{"route.waypoints": [[9.0, 3.0]]}))
    assert w.route.waypoints == [(9.0, 3.0)]


def test_builtin_worlds_pass_the_checks():
    from navscope.sim import BUILTIN_WORLDS

    for name in BUILTIN_WORLDS:
        parse_world(world_text(name), origin=name)


# ------------------------------------------------------------------ item 6: report and analyze input checks
@pytest.fixture(scope="module")
def vo_run(tmp_path_factory):
    """A tiny run with a VO solution (a few scans of the simulated room)."""
    from navscope.nav.synthetic import room_dataset

    ds = room_dataset(duration=2.0, seed=1)
    out = tmp_path_factory.mktemp("run") / "RUN"
    run_solutions(ds, out, solutions="ground-truth,encoder,vo-plicp-at")
    from navscope.evaluate import evaluate_run

    evaluate_run(out)
    return out


def _copy(run: Path, tmp_path: Path) -> Path:
    dst = tmp_path / "RUN"
    shutil.copytree(run, dst)
    return dst


def test_report_builds_on_a_whole_run(vo_run, tmp_path, cli):
    run = _copy(vo_run, tmp_path)
    code, out = cli.run("report", run)
    assert code == 0 and (run / "report.html").is_file(), out


@pytest.mark.parametrize(
    "damage, expect",
    [
        (lambda r: (r / "diagnostics" / "vo-plicp-at.parquet").unlink(), r"diagnostics/vo-plicp-at\.parquet: missing"),
        (lambda r: (r / "iterations" / "vo-plicp-at.parquet").unlink(), r"iterations/vo-plicp-at\.parquet: missing"),
        (lambda r: (r / "errors" / "encoder.parquet").unlink(), r"errors/encoder\.parquet: missing, but evaluation"),
        (lambda r: (r / "trajectories" / "encoder.tum").unlink(), r"trajectories/encoder\.tum: missing"),
        (lambda r: (r / "scans.npz").unlink(), r"scans\.npz: missing"),
        (lambda r: (r / "scans.npz").write_bytes(b"PK\x03\x04 not a zip"), r"scans\.npz: not a scans archive"),
        (
            lambda r: pq.write_table(pa.table({"x": [1.0]}), r / "diagnostics" / "vo-plicp-at.parquet"),
            r"vo-plicp-at\.parquet: column\(s\) t, n_valid",
        ),
        (
            lambda r: pq.write_table(
                pa.table({"t": ["a"], **{c: [1.0] for c in ERROR_COLUMNS[1:]}}),
                r / "errors" / "encoder.parquet",
            ),
            r"errors/encoder\.parquet: column 't' holds string",
        ),
        (lambda r: (r / "errors" / "encoder.parquet").write_bytes(b"PAR1garbage"), r"not a readable parquet file"),
    ],
)
def test_report_refuses_missing_or_malformed_files(vo_run, tmp_path, cli, damage, expect):
    run = _copy(vo_run, tmp_path)
    damage(run)
    from navscope.report import build_report

    with pytest.raises(InputError, match=expect):
        build_report(run)
    msg = cli.fails("report", run)
    assert str(run) in msg
    assert not (run / "report.html").exists()


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_analyze_refuses_a_non_finite_time(vo_run, cli, value):
    msg = cli.fails("analyze", vo_run, "--at", value)
    assert f"--at {value.replace('inf', 'inf')}" in msg and "not a finite number" in msg
