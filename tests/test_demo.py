"""The demo end to end on a short stretch of dm-mapping: simulate, run, evaluate, figures (and what else exists)."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import numpy as np
import pytest


@pytest.fixture(scope="module")
def demo_cli(tmp_path_factory):
    """`navscope demo --out D --duration 12` as a user runs it (the demo's own code path: run_demo)."""
    d = tmp_path_factory.mktemp("demo") / "d"
    out = subprocess.run(
        [sys.executable, "-m", "navscope.cli", "demo", "--out", str(d), "--duration", "12"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    return d, out


def test_demo_end_to_end(demo_cli):
    d, out = demo_cli
    assert out.returncode == 0, out.stderr[-2000:]
    run = d / "run"
    meta = json.loads((run / "run.json").read_text())
    assert meta["world_name"] == "dm-mapping" and meta["seed"] == 1 and meta["has_ground_truth"]
    assert meta["dataset"] == str((d / "dm-mapping.mcap").resolve())
    for name in ("ground-truth", "encoder", "vo-nn-at", "vo-interp-at", "vo-plicp-at"):
        assert name in meta["solutions"]
        assert (run / "trajectories" / f"{name}.tum").is_file()
    ev = json.loads((run / "evaluation.json").read_text())
    assert ev["reference"] == "ground-truth"
    for name in meta["solutions"]:
        if name != "ground-truth":
            assert (run / ev["solutions"][name]["errors"]).is_file()
            assert np.isfinite(ev["solutions"][name]["ate_m"]["rmse"])
    for name in ("encoder", "vo-interp-at", "vo-plicp-at"):  # 12 s of driving: these are not lost yet
        assert ev["solutions"][name]["ate_m"]["rmse"] < 1.0, name
    figures = sorted((run / "figures").glob("*.png"))
    names = sorted(p.name for p in figures)
    expected = ["errors.png", "maps.png", "trajectories.png"]
    assert (run / "singularities.json").is_file()
    # the singularity figures are in RUN/figures too (and so in the report)
    expected += ["singularities_degeneracy.png", "singularities_errors.png", "singularities_trajectory.png"]
    assert names == sorted(expected)
    for p in figures:
        assert p.stat().st_size > 1000
    # the IMU is in the run directory, for the tilt without the dataset
    with np.load(run / "imu.npz") as z:
        assert z["gyro"].shape == (z["t"].shape[0], 3) and z["t"].shape[0] > 500
    assert meta["imu"] == "imu.npz"
    assert (run / "report.html").is_file()


def test_demo_cli_prints_where_results_are(demo_cli):
    d, out = demo_cli
    assert out.returncode == 0, out.stderr[-2000:]
    assert str((d / "run").resolve()) in out.stdout
    assert "maps.png" in out.stdout and "report.html" in out.stdout
    assert "incidents" in out.stdout  # the incidents, times relative to the first scan
    assert re.search(r"done in [0-9.]+ s", out.stderr)
