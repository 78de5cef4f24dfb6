"""Navigation solutions and the run directory, on a ray-cast room whose ground truth is exact."""

from __future__ import annotations

import json
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

from navscope.errors import ConfigError, InputError
from navscope.icp.matching import DIAGNOSTIC_COLUMNS, ITERATION_COLUMNS
from navscope.nav import anchor_pose, register_solution, run_solutions, unregister_solution
from navscope.nav.imports import parse_import
from navscope.nav.solutions import DEFAULT_VO, VoSolution, poses_at
from navscope.nav.synthetic import room_dataset
from navscope.trajectory import Trajectory, compose, read_tum, relative, wrap_angle, write_kitti, write_tum

# the core's own column lists: a run's tables must carry every column the core exports
DIAG_CORE = list(DIAGNOSTIC_COLUMNS)
ITER_CORE = list(ITERATION_COLUMNS)


@pytest.fixture(scope="module")
def room():
    return room_dataset(duration=24.0, seed=3)


@pytest.fixture(scope="module")
def full_run(room, tmp_path_factory):
    return run_solutions(room, tmp_path_factory.mktemp("run") / "RUN")


def gt_at(ds, t):
    return poses_at(ds.ground_truth.t, ds.ground_truth.poses, np.atleast_1d(t))


# ------------------------------------------------------------------------------------------ no core needed
def test_pose_streams_anchored_and_run_json(room, tmp_path):
    run = run_solutions(room, tmp_path / "r", solutions="ground-truth,encoder,ins")
    meta = json.loads((run / "run.json").read_text())
    assert meta["solutions"] == ["ground-truth", "encoder", "ins"]
    for key in (
        "dataset",
        "dataset_format",
        "world_name",
        "seed",
        "has_ground_truth",
        "solutions",
        "config",
        "versions",
        "timings_s",
        "laser_mount",
        "events",
        "t0_s",
    ):
        assert key in meta, key
    assert meta["has_ground_truth"] is True
    assert meta["world_name"] == "synthetic-room" and meta["seed"] == 3
    # every field names its unit: the mount's yaw in degrees, the first scan's stamp and the timings in seconds
    assert meta["laser_mount"] == pytest.approx({"x_m": 0.12, "y_m": -0.03, "yaw_deg": np.degrees(0.05)})
    assert meta["t0_s"] == pytest.approx(room.scans.t[0])
    assert set(meta["timings_s"]) == {"ground-truth", "encoder", "ins"}
    assert not {"t0", "timings"} & set(meta)
    assert {"navscope", "python"} <= set(meta["versions"])
    for name in ("encoder", "ins"):
        tr = read_tum(run / "trajectories" / f"{name}.tum")
        # anchored: the first pose is the ground truth's at the first stamp
        np.testing.assert_allclose(tr.poses[0], gt_at(room, tr.t[0])[0], atol=1e-6)
        # and the shape of the path is the stream's own (a rigid change of frame only)
        src = getattr(room, "odom" if name == "encoder" else "ins")
        inc_src = relative(src.poses[:-1], src.poses[1:])
        inc_out = relative(tr.poses[:-1], tr.poses[1:])
        np.testing.assert_allclose(inc_out, inc_src, atol=2e-6)
    gt = read_tum(run / "trajectories" / "ground-truth.tum")
    np.testing.assert_allclose(gt.poses, room.ground_truth.poses, atol=1e-6)
    with np.load(run / "scans.npz") as z:
        assert z["ranges"].dtype == np.float32 and z["ranges"].shape == room.scans.ranges.shape
        np.testing.assert_allclose(z["t"], room.scans.t)
        assert float(z["angle_increment"]) == pytest.approx(room.scans.angle_increment)
        for k in ("angle_min", "range_min", "range_max"):
            assert z[k].shape == ()


def test_encoder_guess_is_the_laser_increment(room):
    """With perfect odometry the encoder guess equals the true laser motion: the mount conversion is right."""
    perfect = room_dataset(duration=10.0, seed=3, odom_scale=(1.0, 1.0))
    perfect.odom.poses[:] = perfect.ground_truth.poses  # no noise at all
    g = VoSolution("nn-at").encoder_guesses(perfect)
    laser = compose(gt_at(perfect, perfect.scans.t), np.asarray(perfect.laser_mount))
    true_inc = relative(laser[:-1], laser[1:])
    np.testing.assert_allclose(g[:, :2], true_inc[:, :2], atol=2e-4)  # interpolation of a curved path
    np.testing.assert_allclose(wrap_angle(g[:, 2] - true_inc[:, 2]), 0.0, atol=2e-5)
    # ignoring the mount would be wrong by the lever arm of the rotation
    body_inc = relative(gt_at(perfect, perfect.scans.t)[:-1], gt_at(perfect, perfect.scans.t)[1:])
    assert np.abs(body_inc[:, 1] - true_inc[:, 1]).max() > 1e-3


def test_poses_at_keeps_file_order_when_stamps_match_scans():
    t = np.array([0.0, 1.0, 0.5, 2.0])  # a log whose clock steps back
    p = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], float)
    np.testing.assert_array_equal(poses_at(t, p, t), p)
    q = poses_at(np.array([0.0, 2.0]), np.array([[0, 0, 0], [2, 0, 0]], float), np.array([0.5, 3.0]))
    np.testing.assert_allclose(q[:, 0], [0.5, 2.0])


def test_anchor_without_ground_truth(room):
    ds = room_dataset(duration=5.0)
    ds.ground_truth = None
    np.testing.assert_allclose(anchor_pose(ds, ds.odom.t[3]), ds.odom.poses[3])
    ds.odom = None
    np.testing.assert_allclose(anchor_pose(ds, 1.0), [0, 0, 0])


def test_solution_selection_errors(room, tmp_path):
    with pytest.raises(InputError, match="unknown solution 'vo-bogus'"):
        run_solutions(room, tmp_path / "r", solutions="encoder,vo-bogus")
    with pytest.raises(InputError, match="guess"):
        run_solutions(room, tmp_path / "r", solutions="encoder", guess_policy="magic")
    no_ins = room_dataset(duration=5.0)
    no_ins.ins = None
    run = run_solutions(no_ins, tmp_path / "r2", solutions="encoder,ins")
    meta = json.loads((run / "run.json").read_text())
    assert meta["solutions"] == ["encoder"] and "INS" in meta["skipped"]["ins"]
    with pytest.raises(InputError, match="no such dataset"):
        run_solutions(tmp_path / "missing.mcap", tmp_path / "r3")


# ------------------------------------------------------------------------------------------ imports
def test_import_tum_and_kitti(room, tmp_path):
    truth = Trajectory(room.ground_truth.t, room.ground_truth.poses)
    # an external estimate in its own frame (starts at the origin), with a small constant offset in heading
    ext = Trajectory(truth.t[::5], relative(truth.poses[0], truth.poses[::5]))
    write_tum(ext, tmp_path / "ext.tum")
    write_kitti(ext, tmp_path / "ext.txt", tmp_path / "ext_times.txt")
    run = run_solutions(
        room,
        tmp_path / "r",
        solutions="ground-truth,encoder",
        imports=[f"csm={tmp_path / 'ext.tum'}", f"carto={tmp_path / 'ext.txt'}:{tmp_path / 'ext_times.txt'}"],
    )
    meta = json.loads((run / "run.json").read_text())
    assert meta["solutions"] == ["ground-truth", "encoder", "csm", "carto"]
    assert meta["solution_meta"]["carto"]["imported"]["kind"] == "kitti"
    for name in ("csm", "carto"):
        tr = read_tum(run / "trajectories" / f"{name}.tum")
        np.testing.assert_allclose(tr.t, ext.t, atol=1e-9)
        # anchored into the ground truth's frame: it now coincides with the truth
        np.testing.assert_allclose(tr.poses[:, :2], truth.poses[::5, :2], atol=1e-5)


def test_import_errors(room, tmp_path):
    write_kitti(Trajectory([0.0, 1.0], [[0, 0, 0], [1, 0, 0]]), tmp_path / "k.txt")
    (tmp_path / "bad.tum").write_text("1 2 3\n")
    (tmp_path / "e.tum").write_text("0 0 0 0 0 0 0 1\n")
    with pytest.raises(InputError, match="timestamps file"):
        parse_import(f"x={tmp_path / 'k.txt'}")
    with pytest.raises(InputError, match="no such file"):
        parse_import(f"x={tmp_path / 'nope.tum'}")
    with pytest.raises(InputError, match="NAME=FILE"):
        parse_import("just-a-file.tum")
    with pytest.raises(InputError, match="not a TUM"):
        parse_import(f"x={tmp_path / 'bad.tum'}")
    with pytest.raises(InputError, match="not allowed"):
        parse_import(f"a/b={tmp_path / 'e.tum'}")
    with pytest.raises(InputError, match="taken"):
        run_solutions(room, tmp_path / "r", solutions="encoder", imports=[f"encoder={tmp_path / 'e.tum'}"])


# ------------------------------------------------------------------------------------------ plug-ins
PLUGIN_SRC = '''
import numpy as np
from navscope.trajectory import Trajectory, compose

class SmoothedEncoder:
    """A user's solution: the encoder odometry resampled at the scan times."""
    name = "smooth-encoder"

    def applies(self, dataset):
        return dataset.odom is not None and dataset.scans is not None

    def run(self, dataset, config):
        from navscope.nav.solutions import poses_at
        t = dataset.scans.t
        p = poses_at(dataset.odom.t, dataset.odom.poses, t)
        # in its own frame, 1 m away from the origin: the run must anchor it like any other solution
        p = compose(np.array([1.0, -2.0, 0.3]), p)
        diag = {"t": t, "step": np.arange(len(t)), "gain": np.full(len(t), float(config.get("gain", 1.0)))}
        return Trajectory(t, p), diag
'''


@pytest.fixture
def plugin_dist(tmp_path, monkeypatch):
    """A fake installed distribution with an entry point in group navscope.solutions."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "user_nav_plugin.py").write_text(PLUGIN_SRC)
    info = site / "user_nav_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: user-nav-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[navscope.solutions]\nsmooth = user_nav_plugin:SmoothedEncoder\n")
    monkeypatch.syspath_prepend(str(site))
    yield site
    sys.modules.pop("user_nav_plugin", None)


def test_entry_point_plugin_runs_like_a_builtin(room, tmp_path, plugin_dist):
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text("smooth-encoder:\n  gain: 2.5\n")
    run = run_solutions(room, tmp_path / "r", solutions="ground-truth,encoder,smooth-encoder", config=cfg)
    meta = json.loads((run / "run.json").read_text())
    assert meta["solutions"] == ["ground-truth", "encoder", "smooth-encoder"]
    assert "smooth-encoder" in meta["timings_s"]
    assert meta["solution_meta"]["smooth-encoder"]["plugin"].endswith("SmoothedEncoder")
    tr = read_tum(run / "trajectories" / "smooth-encoder.tum")
    enc = read_tum(run / "trajectories" / "encoder.tum")
    # anchored like a built-in, and the same motion as the encoder's at the scan times
    np.testing.assert_allclose(tr.t, room.scans.t, atol=1e-9)
    np.testing.assert_allclose(tr.poses[0], gt_at(room, room.scans.t[0])[0], atol=1e-6)
    e = poses_at(enc.t, enc.poses, tr.t)
    np.testing.assert_allclose(relative(tr.poses[:-1], tr.poses[1:]), relative(e[:-1], e[1:]), atol=1e-6)
    d = pq.read_table(run / "diagnostics" / "smooth-encoder.parquet").to_pydict()
    assert d["gain"][0] == 2.5 and len(d["t"]) == len(room.scans)
    # found by default too, on every dataset where it applies
    run2 = run_solutions(room, tmp_path / "r2", solutions=None)
    assert "smooth-encoder" in json.loads((run2 / "run.json").read_text())["solutions"]


def test_registered_plugin_and_bad_plugins(room, tmp_path):
    class Shifted:
        name = "shifted-gt"

        def applies(self, dataset):
            return dataset.ground_truth is not None

        def run(self, dataset, config):
            gt = dataset.ground_truth
            return Trajectory(gt.t, compose(np.array([5.0, 5.0, 1.0]), gt.poses))

    register_solution(Shifted)
    try:
        run = run_solutions(room, tmp_path / "r", solutions=["ground-truth", "shifted-gt"])
        tr = read_tum(run / "trajectories" / "shifted-gt.tum")
        np.testing.assert_allclose(tr.poses, room.ground_truth.poses, atol=1e-6)  # anchoring undoes the shift
        with pytest.raises(ConfigError, match="unknown key 'shifted'"):
            run_solutions(room, tmp_path / "r", solutions=["shifted-gt"], config={"shifted": {}})
    finally:
        unregister_solution("shifted-gt")

    class NoRun:
        name = "x"

    with pytest.raises(Exception, match="has no 'applies'"):
        register_solution(NoRun)

    class Taken(Shifted):
        name = "encoder"

    with pytest.raises(InputError, match="built-in"):
        register_solution(Taken)

    class Broken(Shifted):
        name = "broken"

        def run(self, dataset, config):
            return 42

    register_solution(Broken)
    try:
        with pytest.raises(Exception, match="returned int"):
            run_solutions(room, tmp_path / "r3", solutions=["broken"])
    finally:
        unregister_solution("broken")

    class Gappy(Shifted):
        name = "gappy"

        def run(self, dataset, config):
            gt = dataset.ground_truth
            p = gt.poses.copy()
            p[10:20] = np.nan  # a solution that lost track for a while
            return Trajectory(gt.t, p)

    register_solution(Gappy)
    try:
        run = run_solutions(room, tmp_path / "r4", solutions=["gappy"])
        tr = read_tum(run / "trajectories" / "gappy.tum")
        assert len(tr) == len(room.ground_truth) - 10
        np.testing.assert_allclose(tr.t, np.delete(room.ground_truth.t, np.s_[10:20]))
    finally:
        unregister_solution("gappy")


# ------------------------------------------------------------------------------------------ with the core
def test_config_validation(room, tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text("vo:\n  max_iterations: 30\n")
    run_solutions(room, tmp_path / "r", solutions="vo-nn-at", config=good)
    meta = json.loads((tmp_path / "r" / "run.json").read_text())
    assert meta["config"]["vo_params"]["vo-nn-at"]["max_iterations"] == 30
    bad_key = tmp_path / "bad_key.yaml"
    bad_key.write_text("vo-nn-at:\n  max_iteration: 30\n")
    with pytest.raises(ConfigError, match=r"bad_key.yaml: vo-nn-at: unknown parameter 'max_iteration'"):
        run_solutions(room, tmp_path / "r", solutions="vo-nn-at", config=bad_key)
    bad_top = tmp_path / "bad_top.yaml"
    bad_top.write_text("vo-nn-xx:\n  max_iterations: 3\n")
    with pytest.raises(ConfigError, match="unknown VO variant 'vo-nn-xx'"):
        run_solutions(room, tmp_path / "r", solutions="vo-nn-at", config=bad_top)
    bad_val = tmp_path / "bad_val.yaml"
    bad_val.write_text("vo:\n  max_iterations: lots\n")
    with pytest.raises(ConfigError, match=r"bad_val.yaml: vo\.max_iterations"):
        run_solutions(room, tmp_path / "r", solutions="vo-nn-at", config=bad_val)
    bad_yaml = tmp_path / "bad_yaml.yaml"
    bad_yaml.write_text("vo:\n  a: [1, 2\n")
    with pytest.raises(ConfigError, match=r"bad_yaml.yaml:\d+: not valid YAML"):
        run_solutions(room, tmp_path / "r", solutions="vo-nn-at", config=bad_yaml)


def test_full_run_directory(full_run, room):
    meta = json.loads((full_run / "run.json").read_text())
    assert meta["solutions"] == ["ground-truth", "encoder", "ins", *DEFAULT_VO]
    assert set(meta["timings_s"]) == set(meta["solutions"])
    n = len(room.scans)
    for name in DEFAULT_VO:
        tr = read_tum(full_run / "trajectories" / f"{name}.tum")
        np.testing.assert_allclose(tr.t, room.scans.t, atol=1e-9)
        np.testing.assert_allclose(tr.poses[0], gt_at(room, room.scans.t[0])[0], atol=1e-6)
        d = pq.read_table(full_run / "diagnostics" / f"{name}.parquet")
        assert d.num_rows == n - 1
        for c in DIAG_CORE + ["t", "t_prev", "weak_world_x", "weak_world_y"]:
            assert c in d.column_names, (name, c)
        dd = d.to_pydict()
        np.testing.assert_allclose(dd["t"], room.scans.t[1:])
        np.testing.assert_allclose(dd["t_prev"], room.scans.t[:-1])
        np.testing.assert_allclose(
            np.hypot(dd["weak_world_x"], dd["weak_world_y"]), np.hypot(dd["weak_x"], dd["weak_y"]), atol=1e-9
        )
        it = pq.read_table(full_run / "iterations" / f"{name}.parquet")
        for c in ITER_CORE + ["t"]:
            assert c in it.column_names, (name, c)
        assert it.num_rows >= n - 1
        assert meta["solution_meta"][name]["params"]["guess_policy"] == "robust"


def test_vo_beats_drifting_encoder(full_run, room):
    """In a room with walls in every direction, the line-based VO variants must follow the truth far better
    than the encoder, whose increments carry a 3 % distance and 6 % rotation scale error. Point-to-point
    (nn) matching of 1-degree scans snaps points onto the model's samples and under-estimates each step; it is
    held to a per-step bound only."""
    gt = Trajectory(room.ground_truth.t, room.ground_truth.poses)
    enc = read_tum(full_run / "trajectories" / "encoder.tum")
    err_enc = np.hypot(*(enc.poses[-1, :2] - gt.interpolate(enc.t[-1])[:2]))
    assert err_enc > 0.3
    laser_true = compose(gt.interpolate(room.scans.t), np.asarray(room.laser_mount))
    step_true = relative(laser_true[:-1], laser_true[1:])
    for name in DEFAULT_VO:
        tr = read_tum(full_run / "trajectories" / f"{name}.tum")
        d = pq.read_table(full_run / "diagnostics" / f"{name}.parquet").to_pydict()
        step = np.column_stack([d["dx"], d["dy"], d["dtheta"]])
        # the trajectory is the chain of the core's laser increments, converted to the body
        body_from_steps = Trajectory.from_increments(
            tr.t, relative(compose(tr.poses[:-1], room.laser_mount), compose(tr.poses[1:], room.laser_mount))
        )
        np.testing.assert_allclose(body_from_steps.increments()[:, 2], step[:, 2], atol=1e-6)
        np.testing.assert_allclose(
            relative(compose(tr.poses[:-1], room.laser_mount), compose(tr.poses[1:], room.laser_mount)), step, atol=1e-6
        )
        e_step = step - step_true
        g = gt.interpolate(tr.t)
        pos = np.hypot(tr.poses[:, 0] - g[:, 0], tr.poses[:, 1] - g[:, 1])
        head = np.abs(wrap_angle(tr.poses[:, 2] - g[:, 2]))
        if name.startswith("vo-nn"):
            assert np.abs(e_step[:, :2]).max() < 0.04 and np.degrees(np.abs(e_step[:, 2]).max()) < 1.0, name
        else:
            assert np.degrees(np.abs(e_step[:, 2]).mean()) < 0.03, name
            assert pos.max() < 0.3, (name, pos.max())
            assert np.degrees(head.max()) < 4.0, (name, np.degrees(head.max()))
            assert pos[-1] < 0.5 * err_enc, name


@pytest.mark.parametrize("guess", ["constant-velocity", "none"])
def test_other_guesses(room, tmp_path, guess):
    short = room_dataset(duration=6.0, seed=3)
    run = run_solutions(short, tmp_path / "r", solutions=["ground-truth", "vo-interp-at"], guess_policy=guess)
    meta = json.loads((run / "run.json").read_text())
    assert meta["config"]["guess_policy"] == guess
    assert meta["solution_meta"]["vo-interp-at"]["params"]["guess_policy"] == guess
    d = pq.read_table(run / "diagnostics" / "vo-interp-at.parquet").to_pydict()
    g = np.column_stack([d["guess_dx"], d["guess_dy"], d["guess_dtheta"]])
    if guess == "none":
        np.testing.assert_allclose(g, 0.0, atol=1e-12)
    else:  # the previous VO increment
        est = np.column_stack([d["dx"], d["dy"], d["dtheta"]])
        np.testing.assert_allclose(g[0], 0.0, atol=1e-12)
        np.testing.assert_allclose(g[1:], est[:-1], atol=1e-9)
    tr = read_tum(run / "trajectories" / "vo-interp-at.tum")
    g = Trajectory(short.ground_truth.t, short.ground_truth.poses).interpolate(tr.t)
    assert np.hypot(tr.poses[:, 0] - g[:, 0], tr.poses[:, 1] - g[:, 1]).max() < 0.1


def test_import_odometry_topic_of_a_bag(room, tmp_path):
    """An MCAP recording's Odometry topic as a solution (the same reader serves ROS 1 and ROS 2 bags)."""
    from navscope.io import save

    save(room, tmp_path / "other.mcap")
    imp = parse_import(f"ins-from-bag={tmp_path / 'other.mcap'}:/ins")
    assert imp.kind == "bag" and imp.topic == "/ins"
    run = run_solutions(room, tmp_path / "r", solutions="ground-truth,ins", imports=[imp.spec])
    a = read_tum(run / "trajectories" / "ins.tum")
    b = read_tum(run / "trajectories" / "ins-from-bag.tum")
    np.testing.assert_allclose(b.t, a.t, atol=1e-6)
    np.testing.assert_allclose(b.poses, a.poses, atol=1e-6)
    with pytest.raises(InputError, match="no such file"):
        parse_import(f"x={tmp_path / 'missing.mcap'}:/odom")


def test_cli_run_writes_the_run_directory(room, tmp_path):
    import subprocess

    from navscope.io import save

    save(room, tmp_path / "room.mcap")
    (tmp_path / "bad.yaml").write_text("vo:\n  not_a_parameter: 1\n")
    base = [sys.executable, "-m", "navscope.cli", "run", str(tmp_path / "room.mcap")]
    out = subprocess.run(
        base + ["--out", str(tmp_path / "RUN"), "--solutions", "ground-truth,encoder"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().endswith(str(tmp_path / "RUN"))
    meta = json.loads((tmp_path / "RUN" / "run.json").read_text())
    assert meta["dataset"] == str((tmp_path / "room.mcap").resolve()) and meta["dataset_format"] == "mcap"
    assert meta["solutions"] == ["ground-truth", "encoder"]
    out = subprocess.run(
        base + ["--out", str(tmp_path / "RUN2"), "--config", str(tmp_path / "bad.yaml")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2 and "not_a_parameter" in out.stderr
    out = subprocess.run(
        base + ["--out", str(tmp_path / "RUN3"), "--solutions", "nope"], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 2 and "unknown solution 'nope'" in out.stderr


def test_rewriting_a_run_leaves_nothing_stale(room, tmp_path):
    run = run_solutions(room, tmp_path / "r", solutions="ground-truth,encoder,ins")
    (run / "evaluation.json").write_text("{}")
    (run / "notes.txt").write_text("mine")  # not part of a run: kept
    run_solutions(room, run, solutions="ground-truth,encoder")
    assert sorted(p.name for p in (run / "trajectories").iterdir()) == ["encoder.tum", "ground-truth.tum"]
    assert not (run / "evaluation.json").exists() and (run / "notes.txt").read_text() == "mine"


def test_a_failing_solution_fails_alone(room, tmp_path):
    class Broken:
        name = "broken"

        def applies(self, dataset):
            return True

        def run(self, dataset, config, progress):
            raise RuntimeError("lost on purpose")

    register_solution(Broken)
    try:
        run = run_solutions(room, tmp_path / "r", solutions=["ground-truth", "broken", "encoder"])
    finally:
        unregister_solution("broken")
    meta = json.loads((run / "run.json").read_text())
    assert meta["solutions"] == ["ground-truth", "encoder"]
    assert meta["solution_status"] == {
        "ground-truth": {"status": "ok"},
        "broken": {"status": "failed", "error": "RuntimeError: lost on purpose"},
        "encoder": {"status": "ok"},
    }
    assert any(w.startswith("broken: failed: RuntimeError: lost on purpose") for w in meta["warnings"])
    assert sorted(p.name for p in (run / "trajectories").iterdir()) == ["encoder.tum", "ground-truth.tum"]


def test_the_protocol_progress_and_output(room, tmp_path):
    """A solution of the protocol: its steps count the progress, its output's meta and warnings reach run.json."""
    from navscope.nav import SolutionOutput

    class Stepped:
        name = "stepped"

        def applies(self, dataset):
            return True

        def steps(self, dataset):
            return 4

        def run(self, dataset, config, progress):
            for _ in range(4):
                progress(1)
            gt = dataset.ground_truth
            return SolutionOutput(Trajectory(gt.t, gt.poses), meta={"k": 1}, warnings=["stepped: a note"])

    calls = []
    register_solution(Stepped)
    try:
        run = run_solutions(room, tmp_path / "r", solutions=["stepped"], progress=lambda *a: calls.append(a))
    finally:
        unregister_solution("stepped")
    assert [c for c in calls if c[0] == "stepped"] == [("stepped", d, 4) for d in (0, 1, 2, 3, 4, 4)]
    meta = json.loads((run / "run.json").read_text())
    assert meta["solution_meta"]["stepped"]["k"] == 1 and "stepped: a note" in meta["warnings"]


def test_the_configured_guess_policy_is_the_run_s_unless_given(room, tmp_path):
    cfg = {"vo": {"guess_policy": "none"}}
    run = run_solutions(room, tmp_path / "r", solutions="vo-nn-at", config=cfg)
    vo = json.loads((run / "run.json").read_text())["solution_meta"]["vo-nn-at"]
    assert vo["params"]["guess_policy"] == "none"  # the configuration's, not a default over it
    run = run_solutions(room, tmp_path / "r", solutions="vo-nn-at", config=cfg, guess_policy="encoder")
    meta = json.loads((run / "run.json").read_text())
    assert meta["solution_meta"]["vo-nn-at"]["params"]["guess_policy"] == "encoder"
    assert meta["config"]["guess_policy"] == "encoder"
    with pytest.raises(ConfigError, match=r"vo\.sweeps: true is a boolean"):
        run_solutions(room, tmp_path / "r", solutions="vo-nn-at", config={"vo": {"sweeps": True}})


def test_cli_run_exits_1_when_a_solution_fails(room, tmp_path):
    import subprocess

    from navscope.io import save

    save(room, tmp_path / "room.mcap")
    (tmp_path / "bad.tum").write_text("".join(f"{k} nan 0 0 0 0 0 1\n" for k in range(5)))
    out = subprocess.run(
        [sys.executable, "-m", "navscope.cli", "run", str(tmp_path / "room.mcap"), "--out", str(tmp_path / "RUN")]
        + ["--solutions", "encoder", "--import", f"bad={tmp_path / 'bad.tum'}"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 1, out.stderr
    assert "error: solution bad failed:" in out.stdout + out.stderr and "non-finite" in out.stdout + out.stderr
    meta = json.loads((tmp_path / "RUN" / "run.json").read_text())
    assert meta["solutions"] == ["ground-truth", "encoder"] and meta["solution_status"]["bad"]["status"] == "failed"
