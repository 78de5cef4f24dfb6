"""The run directory's writer (navscope.rundir): what RunWriter writes, load_run reads back; install_run replaces
an earlier run's files and keeps the folder's own."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navscope import rundir
from navscope.dataset import Imu, Scans
from navscope.errors import InputError, NavscopeError
from navscope.rundir import RunWriter, install_run, load_run
from navscope.trajectory import Trajectory


def _write(root, n: int = 6) -> dict:
    t = np.arange(n) * 0.1
    w = RunWriter(root)
    w.scans(Scans(t, np.full((n, 5), 2.0), -1.0, 0.5, 0.1, 20.0))
    imu_name = w.imu(Imu(t, np.zeros((n, 3)), np.ones((n, 3))))
    w.trajectory(Trajectory(t, np.column_stack([t, 0 * t, 0 * t])), "ground-truth")
    w.trajectory(Trajectory(t, np.column_stack([t, t, 0 * t])), "vo-x")
    w.diagnostics("vo-x", {"t": t[1:], "n_valid": np.arange(n - 1), "reason": ["converged"] * (n - 1)})
    w.iterations("vo-x", {"t": np.repeat(t[1:], 2), "iteration": np.tile([0, 1], n - 1)})
    run = {"solutions": ["ground-truth", "vo-x"], "imu": imu_name, "t0_s": 0.0, "events": [], "note": np.float32(1.5)}
    w.run_json(run)
    return run


def test_what_the_writer_writes_the_reader_reads(tmp_path):
    _write(tmp_path / "RUN")
    rd = load_run(tmp_path / "RUN")
    assert rd.solutions == ["ground-truth", "vo-x"] and rd.run["imu"] == rundir.IMU and rd.run["note"] == 1.5
    assert np.allclose(rd.trajectories["vo-x"].poses[:, 1], np.arange(6) * 0.1)
    assert list(rd.diagnostics["vo-x"]["reason"]) == ["converged"] * 5
    assert rd.scans is not None and rd.scans["ranges"].dtype == np.float32 and float(rd.scans["range_max"]) == 20.0
    assert rd.imu is not None and rd.imu.accel.shape == (6, 3)
    assert (tmp_path / "RUN" / rundir.ITERATIONS / "vo-x.parquet").is_file()
    for name in (rundir.RUN_JSON, rundir.SCANS, rundir.IMU):
        assert name in rundir.RUN_FILES
    for name in (rundir.TRAJECTORIES, rundir.DIAGNOSTICS, rundir.ITERATIONS):
        assert name in rundir.RUN_DIRS


def test_write_table_refuses_ragged_columns(tmp_path):
    with pytest.raises(NavscopeError, match="column 'b' has 2 rows, others 3"):
        rundir.write_table({"a": [1, 2, 3], "b": [1, 2]}, tmp_path / "x.parquet")
    assert not (tmp_path / "x.parquet").exists()


def test_install_replaces_the_earlier_run_and_keeps_the_folders_own_files(tmp_path):
    out = tmp_path / "RUN"
    _write(out)
    (out / "evaluation.json").write_text("{}")  # a later stage's result of the earlier run
    (out / "notes.txt").write_text("mine")
    stage = tmp_path / "stage"
    RunWriter(stage).run_json({"solutions": []})
    install_run(stage, out)
    assert sorted(p.name for p in out.iterdir()) == [
        "diagnostics",
        "iterations",
        "notes.txt",
        "run.json",
        "trajectories",
    ]
    assert load_run(out).solutions == [] and not stage.exists()


def test_run_json_names_its_units_and_an_older_one_is_refused_with_the_command(tmp_path):
    out = tmp_path / "RUN"
    _write(out)
    meta = json.loads((out / rundir.RUN_JSON).read_text())
    meta["laser_mount"] = rundir.mount_document((0.1, -0.2, np.pi / 2))
    assert meta["laser_mount"] == pytest.approx({"x_m": 0.1, "y_m": -0.2, "yaw_deg": 90.0})
    (out / rundir.RUN_JSON).write_text(json.dumps(meta))
    assert load_run(out).laser_mount == pytest.approx((0.1, -0.2, np.pi / 2))
    meta["dataset"] = "dm.mcap"
    old_event = {"kind": "slip", "t_start": 1.0, "t_end": 1.5, "pose": [0.0, 0.0, 0.1], "magnitude": 0.3, "detail": {}}
    for old in ({"t0": 0.0}, {"timings": {}}, {"laser_mount": [0.1, -0.2, 1.5]}, {"events": [old_event]}):
        bad = {k: v for k, v in meta.items() if k not in ("t0_s", "timings_s")} | old
        (out / rundir.RUN_JSON).write_text(json.dumps(bad))
        with pytest.raises(InputError, match=r"run\.json: a run of an older navscope.*`navscope run dm\.mcap --out "):
            load_run(out)
    meta["laser_mount"] = {"x_m": 0.1, "y_m": "far"}
    (out / rundir.RUN_JSON).write_text(json.dumps(meta))
    with pytest.raises(InputError, match=r"run\.json: 'laser_mount' must be \{x_m, y_m, yaw_deg\}"):
        _ = load_run(out).laser_mount
