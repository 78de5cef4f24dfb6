"""evaluate_run on run directories built here per the contract: evaluation.json and errors/*.parquet schemas,
closed-form values, relations, error messages, the CLI command, and the relations figure on the Intel log."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from navscope.cli.present import print_summary
from navscope.errors import InputError
from navscope.evaluate import ERROR_COLUMNS, evaluate_run
from navscope.rundir import RUN_FORMAT_VERSION
from navscope.trajectory import Trajectory, compose, relative, wrap_angle, write_tum

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def _gt(t0=100.0, duration=60.0, rate=50.0):
    t = t0 + np.arange(0.0, duration + 1e-9, 1.0 / rate)
    s = t - t0
    th = 0.15 * s
    v = 0.5
    x = v / 0.15 * np.sin(th)
    y = v / 0.15 * (1 - np.cos(th))
    return Trajectory(t, np.column_stack([x, y, wrap_angle(th)]), name="ground-truth")


def _run_json(solutions, has_gt=True, t0=100.0):
    return {
        "format_version": RUN_FORMAT_VERSION,
        "dataset": None,
        "dataset_format": "synthetic",
        "world_name": "test",
        "seed": 0,
        "has_ground_truth": has_gt,
        "solutions": solutions,
        "config": {},
        "versions": {"navscope": "test"},
        "timings_s": dict.fromkeys(solutions, 0.0),
        "laser_mount": {"x_m": 0.0, "y_m": 0.0, "yaw_deg": 0.0},
        "events": [],
        "t0_s": t0,
    }


def make_run(root: Path, with_gt: bool = True) -> tuple[Path, dict[str, Trajectory]]:
    """ground-truth at 50 Hz; 'offset' (10 Hz) = exact until t = 110 s, then a lateral offset of 0.25 m (a jump
    sideways); 'drift' (10 Hz) = heading error growing 0.002 rad/s; 'gappy' = 'offset' with 6 s missing.
    Every solution starts at the ground-truth pose, as `navscope run` anchors them."""
    run = root / "run"
    gt = _gt()
    t10 = gt.t[::5]
    p10 = gt.poses[::5]
    offset = Trajectory(t10, np.where((t10 >= 110.0)[:, None], compose(p10, (0.0, 0.25, 0.0)), p10), name="offset")
    drift_inc = relative(p10[:-1], p10[1:])
    drift_inc[:, 2] += 0.002 * 0.1
    drift = Trajectory.from_increments(t10, drift_inc, start=p10[0], name="drift")
    keep = (t10 < 120.0) | (t10 > 126.0)
    gappy = Trajectory(t10[keep], offset.poses[keep], name="gappy")
    trajs = {"offset": offset, "drift": drift, "gappy": gappy}
    if with_gt:
        trajs = {"ground-truth": gt, **trajs}
    for name, tr in trajs.items():
        write_tum(tr, run / "trajectories" / f"{name}.tum")
    (run / "run.json").write_text(json.dumps(_run_json(list(trajs), has_gt=with_gt)), encoding="utf-8")
    return run, trajs


def write_relations(path: Path, traj: Trajectory, pairs) -> Path:
    lines = []
    for i, j in pairs:
        r = relative(traj.poses[i], traj.poses[j])
        lines.append(f"{traj.t[i]:.6f} {traj.t[j]:.6f} {r[0]:.9f} {r[1]:.9f} 0 0 0 {r[2]:.9f}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_evaluation_json_and_errors_parquet_schemas(tmp_path):
    run, trajs = make_run(tmp_path)
    res = evaluate_run(run)
    on_disk = json.loads((run / "evaluation.json").read_text())
    assert on_disk == res
    assert res["reference"] == "ground-truth" and res["align"] == "se2"
    assert set(res["solutions"]) == {"offset", "drift", "gappy"}  # the reference is not evaluated against itself
    for name, s in res["solutions"].items():
        assert set(s["ate_m"]) == {"rmse", "mean", "median", "std", "min", "max"}
        assert {"frames", "seconds", "metres"} <= set(s["rpe"])
        assert {"t_err_pct", "r_err_deg_per_m", "n_segments", "lengths_m"} <= set(s["kitti"])
        assert s["relations"] is None
        assert 0.0 <= s["completeness"] <= 1.0
        assert s["errors"] == f"errors/{name}.parquet"
        table = pq.read_table(run / s["errors"])
        assert table.column_names == list(ERROR_COLUMNS)
        assert all(str(table.schema.field(c).type) == "double" for c in ERROR_COLUMNS)
        assert table.num_rows == s["n_associated"] == len(trajs[name])
    # closed form: lateral offset of 0.25 m in the robot frame from t = 110 s on, nothing before
    e = {k: np.asarray(v) for k, v in pq.read_table(run / "errors" / "offset.parquet").to_pydict().items()}
    after = e["t"] >= 110.0 - 1e-9
    np.testing.assert_allclose(e["err_lat_m"], np.where(after, 0.25, 0.0), atol=1e-6)
    np.testing.assert_allclose(e["err_long_m"], 0.0, atol=1e-6)
    np.testing.assert_allclose(e["err_pos_m"], np.where(after, 0.25, 0.0), atol=1e-6)
    np.testing.assert_allclose(e["err_heading_deg"], 0.0, atol=1e-6)
    np.testing.assert_allclose(np.hypot(e["err_x_m"], e["err_y_m"]), e["err_pos_m"], atol=1e-9)
    np.testing.assert_allclose(e["t"], trajs["offset"].t, atol=1e-9)
    share = after.mean()
    ate = evaluate_run(run, align="none")["solutions"]["offset"]["ate_m"]
    assert ate["rmse"] == pytest.approx(0.25 * np.sqrt(share), abs=1e-6)
    assert ate["max"] == pytest.approx(0.25, abs=1e-6) and ate["min"] == pytest.approx(0.0, abs=1e-6)
    # least-squares alignment spreads the jump over the whole run: a lower rmse, a non-zero min
    assert res["solutions"]["offset"]["ate_m"]["rmse"] < ate["rmse"]
    # heading error of the drifting solution grows 0.002 rad/s
    d = pq.read_table(run / "errors" / "drift.parquet").to_pydict()
    np.testing.assert_allclose(d["err_heading_deg"], np.degrees(0.002 * (np.asarray(d["t"]) - 100.0)), atol=1e-6)
    r = res["solutions"]["drift"]["rpe"]["frames"]
    assert r["rot_deg"]["mean"] == pytest.approx(np.degrees(0.0002), rel=1e-3)
    # completeness: 6 s missing out of 60 s
    assert res["solutions"]["offset"]["completeness"] == pytest.approx(1.0, abs=1e-6)
    assert res["solutions"]["gappy"]["completeness"] == pytest.approx(1 - 6.1 / 60.0, abs=0.002)
    # with the scans' times (RUN/scans.npz), the span is where both ground truth and input data exist
    np.savez(run / "scans.npz", t=trajs["offset"].t[50:-50])
    res = evaluate_run(run)
    assert res["span_s"] == pytest.approx([trajs["offset"].t[50], trajs["offset"].t[-51]])
    assert res["solutions"]["offset"]["completeness"] == pytest.approx(1.0)
    assert res["solutions"]["gappy"]["completeness"] == pytest.approx(1 - 6.1 / 50.0, abs=0.002)


def test_relations_with_and_without_ground_truth(tmp_path):
    run, trajs = make_run(tmp_path)
    gt10 = Trajectory(trajs["offset"].t, trajs["ground-truth"].poses[::5])
    pairs = [(i, i + k) for i in range(0, 550, 7) for k in (1, 5, 30)] + [(0, 300), (10, 590)]
    rel = write_relations(tmp_path / "run.relations", gt10, pairs)
    res = evaluate_run(run, relations=rel)
    assert res["reference"] == "ground-truth"
    g = res["solutions"]["ground-truth"]["relations"]  # with relations the reference is evaluated too
    assert g["matched"] == g["n_relations"] == len(pairs)
    assert g["all"]["trans_m"]["max"] < 1e-5 and g["all"]["rot_deg"]["max"] < 1e-4
    assert g["local"]["n"] == 3 * len(range(0, 550, 7))  # spans 0.1, 0.5, 3 s are local; 30 s and 58 s are not
    o = res["solutions"]["offset"]["relations"]
    assert o["matched"] == len(pairs) and o["all"]["trans_m"]["mean"] > 0.001
    # only relations that straddle the jump at 110 s see it; their error is the 0.25 m sideways step
    assert o["all"]["trans_m"]["max"] == pytest.approx(0.25, abs=1e-3) and o["all"]["rot_deg"]["max"] < 1e-4
    gp = res["solutions"]["gappy"]["relations"]
    assert gp["matched"] < len(pairs)  # relations touching the 6 s hole find no pose

    run2, _ = make_run(tmp_path / "nogt", with_gt=False)
    res2 = evaluate_run(run2, relations=rel)
    assert res2["reference"] == "relations"
    for s in res2["solutions"].values():
        assert s["ate_m"] is None and s["errors"] is None and s["relations"]["matched"] > 0
    assert not (run2 / "errors").exists()
    # without ground truth, completeness counts the scans' instants (RUN/scans.npz), gaps of the data aside
    n_all, n_missing = len(trajs["offset"]), len(trajs["offset"]) - len(trajs["gappy"])
    assert n_missing > 55
    assert res2["solutions"]["gappy"]["completeness"] == pytest.approx(1 - n_missing / n_all, abs=1e-9)
    t_scans = trajs["offset"].t
    np.savez(run2 / "scans.npz", t=t_scans[(t_scans < 119.0) | (t_scans > 127.0)])
    res3 = evaluate_run(run2, relations=rel)
    assert res3["solutions"]["gappy"]["completeness"] == pytest.approx(1.0)
    assert res3["solutions"]["offset"]["completeness"] == pytest.approx(1.0)
    print_summary(res2)


def test_bad_inputs_raise_input_error_naming_the_file(tmp_path):
    with pytest.raises(InputError, match="run.json"):
        evaluate_run(tmp_path)
    run, _ = make_run(tmp_path / "a", with_gt=False)
    with pytest.raises(InputError, match="relations"):
        evaluate_run(run)  # no reference at all
    run, _ = make_run(tmp_path / "b")
    with pytest.raises(InputError, match="align"):
        evaluate_run(run, align="sim3")
    with pytest.raises(InputError, match="tolerance"):
        evaluate_run(run, relations_tol=-1.0)
    with pytest.raises(InputError, match="no.such.relations"):
        evaluate_run(run, relations=tmp_path / "no-such.relations")
    bad = tmp_path / "bad.relations"
    bad.write_text("1 2 3\n")
    with pytest.raises(InputError, match="bad.relations"):
        evaluate_run(run, relations=bad)
    (run / "trajectories" / "drift.tum").write_text("0 1 2\n")
    with pytest.raises(InputError, match="drift.tum"):
        evaluate_run(run)
    (run / "trajectories" / "drift.tum").unlink()
    with pytest.raises(InputError, match="drift.tum"):
        evaluate_run(run)  # listed in run.json but missing
    empty_gt, _ = make_run(tmp_path / "c")
    (empty_gt / "trajectories" / "ground-truth.tum").write_text("# nothing\n")
    with pytest.raises(InputError, match="ground-truth.tum"):
        evaluate_run(empty_gt)
    (run / "run.json").write_text("{not json")
    with pytest.raises(InputError, match="run.json"):
        evaluate_run(run)


def test_cli_evaluate(tmp_path):
    from navscope.cli import app

    run, _ = make_run(tmp_path)
    rel = write_relations(tmp_path / "r.relations", _gt(), [(0, 10), (10, 20)])
    out = CliRunner().invoke(app, ["evaluate", str(run), "--align", "first", "--relations", str(rel)])
    assert out.exit_code == 0, out.output
    assert "offset" in out.output and "drift" in out.output
    assert json.loads((run / "evaluation.json").read_text())["align"] == "first"
    out = CliRunner().invoke(app, ["evaluate", str(tmp_path / "nothing")])
    assert out.exit_code == 2


def test_intel_raw_odometry_relations_figure(tmp_path):
    """The data README's figure: raw odometry on Intel in file order, relations matched within 1 ms: 975 local
    relations, 2.24 cm / 1.49 deg; with 10 ms, about 0.028 m / 1.6 deg locally and 6.57 m / 41 deg over all."""
    clf = DATA / "intel-lab" / "intel.clf"
    relf = DATA / "intel-lab" / "intel.relations"
    if not clf.is_file() or not relf.is_file():
        pytest.skip(f"{DATA / 'intel-lab'} not present (real datasets live beside the repository)")
    from navscope import io
    from navscope.evaluate import metrics as M
    from navscope.evaluate import read_relations_file

    ds = io.load(clf)
    odo = ds.odom if ds.odom is not None else None
    assert odo is not None, "the CARMEN reader gives the raw odometry as ds.odom"
    traj = odo.trajectory("odometry")
    assert len(traj) == 8132
    rel = read_relations_file(relf)
    m = M.relations_metric(traj, rel.t1, rel.t2, rel.rel, tol=1e-3)
    assert m["local"]["n"] == 975
    assert m["local"]["trans_m"]["mean"] == pytest.approx(0.0224, abs=0.0005)
    assert m["local"]["rot_deg"]["mean"] == pytest.approx(1.49, abs=0.01)
    # the same through a run directory (TUM files in file order, as `navscope run` writes them)
    run = tmp_path / "intel-run"
    write_tum(traj, run / "trajectories" / "encoder.tum")
    (run / "run.json").write_text(json.dumps(_run_json(["encoder"], has_gt=False, t0=float(traj.t[0]))))
    res = evaluate_run(run, relations=relf)
    r = res["solutions"]["encoder"]["relations"]
    assert res["reference"] == "relations" and r["local"]["n"] == 975
    assert r["local"]["trans_m"]["mean"] == pytest.approx(m["local"]["trans_m"]["mean"], rel=1e-6)
    assert r["local"]["rot_deg"]["mean"] == pytest.approx(m["local"]["rot_deg"]["mean"], rel=1e-6)
    m10 = M.relations_metric(traj, rel.t1, rel.t2, rel.rel, tol=1e-2)
    assert m10["local"]["trans_m"]["mean"] == pytest.approx(0.028, abs=0.001)
    assert m10["local"]["rot_deg"]["mean"] == pytest.approx(1.6, abs=0.1)
    assert m10["all"]["trans_m"]["mean"] == pytest.approx(6.57, abs=0.05)
    assert m10["all"]["rot_deg"]["mean"] == pytest.approx(41.0, abs=1.0)


def test_fr079_raw_odometry_relations_figure():
    """The data README's FR079 figure with raw odometry, relations matched to the nearest scan within 0.1 s
    (the folder's PROVENANCE): 0.063 m / 2.4 deg locally, 6.64 m / 31 deg over all relations."""
    clf = DATA / "fr079" / "fr079.clf"
    relf = DATA / "fr079" / "fr079.relations"
    if not clf.is_file() or not relf.is_file():
        pytest.skip(f"{DATA / 'fr079'} not present (real datasets live beside the repository)")
    from navscope import io

    ds = io.load(clf)
    from navscope.evaluate import metrics as M
    from navscope.evaluate import read_relations_file

    assert ds.odom is not None
    rel = read_relations_file(relf)
    m = M.relations_metric(ds.odom.trajectory("odometry"), rel.t1, rel.t2, rel.rel, tol=0.1)
    assert m["matched"] >= 1600
    assert m["local"]["trans_m"]["mean"] == pytest.approx(0.063, abs=0.002)
    assert m["local"]["rot_deg"]["mean"] == pytest.approx(2.4, abs=0.1)
    assert m["all"]["trans_m"]["mean"] == pytest.approx(6.64, abs=0.05)
    assert m["all"]["rot_deg"]["mean"] == pytest.approx(31.0, abs=1.0)


def test_a_solution_without_any_pose_is_evaluated_as_empty(tmp_path):
    run, trajs = make_run(tmp_path)
    (run / "trajectories" / "dead.tum").write_text("# timestamp x y z qx qy qz qw\n")
    meta = json.loads((run / "run.json").read_text())
    meta["solutions"].append("dead")
    (run / "run.json").write_text(json.dumps(meta))
    gt10 = Trajectory(trajs["offset"].t, trajs["ground-truth"].poses[::5])
    rels = write_relations(tmp_path / "x.relations", gt10, [(0, 3), (5, 9)])
    res = evaluate_run(run, relations=rels)
    d = res["solutions"]["dead"]
    assert d["completeness"] == 0.0 and d["n_associated"] == 0
    assert d["ate_m"]["rmse"] is None and d["relations"]["matched"] == 0
    assert pq.read_table(run / d["errors"]).num_rows == 0
    assert res["solutions"]["offset"]["relations"]["matched"] == 2
