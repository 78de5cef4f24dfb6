"""Parity with evo (a GPL test-only dependency, never imported by navscope): APE and RPE (translation) on TUM
files written here must equal evo's within 1e-9 relative."""

from __future__ import annotations

import numpy as np
import pytest

from navscope.evaluate import metrics as M
from navscope.trajectory import Trajectory, compose, read_tum, write_tum

evo_metrics = pytest.importorskip("evo.core.metrics", reason="evo is not installed (test-only dependency)")
from evo.core import sync  # noqa: E402
from evo.tools import file_interface  # noqa: E402

REL = 1e-9


def _close(a: float, b: float) -> None:
    # relative 1e-9; values at rounding level (e.g. the min error right after first-pose alignment) within 1e-12
    assert abs(a - b) <= REL * max(abs(a), abs(b)) + 1e-12, (a, b)


def _make_pair(tmp_path, n=400, seed=3):
    """A curvy reference and an estimate with drift, noise and a rigid offset of its world frame."""
    rng = np.random.default_rng(seed)
    t = 1000.0 + 0.1 * np.arange(n)
    inc = np.column_stack(
        [
            0.08 + 0.02 * np.sin(0.05 * np.arange(n - 1)),
            0.003 * np.cos(0.03 * np.arange(n - 1)),
            0.02 * np.sin(0.02 * np.arange(n - 1)),
        ]
    )
    ref = Trajectory.from_increments(t, inc, start=(1.0, -2.0, 0.4), name="ref")
    noisy = inc * (1.03, 1.0, 0.97) + rng.normal(0, [0.004, 0.002, 0.003], inc.shape)
    est = Trajectory.from_increments(t, noisy, start=(1.0, -2.0, 0.4), name="est")
    est = est.transformed((0.7, -0.3, 0.25))
    pr, pe = tmp_path / "ref.tum", tmp_path / "est.tum"
    write_tum(ref, pr)
    write_tum(est, pe)
    return pr, pe


def _ours(pr, pe):
    ref, est = read_tum(pr), read_tum(pe)
    return M.associate(est, ref, method="nearest", max_diff=0.01)


def _evo(pr, pe):
    ref = file_interface.read_tum_trajectory_file(str(pr))
    est = file_interface.read_tum_trajectory_file(str(pe))
    ref, est = sync.associate_trajectories(ref, est, max_diff=0.01)
    return ref, est


@pytest.mark.parametrize("align", ["none", "se2", "first"])
def test_ape_translation_equals_evo(tmp_path, align):
    pr, pe = _make_pair(tmp_path)
    ref, est = _evo(pr, pe)
    if align == "se2":
        est.align(ref, correct_scale=False)
    elif align == "first":
        est.align_origin(ref)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    theirs = ape.get_all_statistics()

    a = _ours(pr, pe)
    assert len(a) == ref.num_poses
    ours = M.ate(a, align)["trans_m"]
    for k in ("rmse", "mean", "median", "std", "min", "max"):
        _close(ours[k], theirs[k])
    if align != "none":
        assert ours["rmse"] < 0.6 * M.ate(a, "none")["trans_m"]["rmse"]


@pytest.mark.parametrize(
    "delta,unit,all_pairs",
    [(1, "frames", False), (7, "frames", False), (5, "frames", True), (2.0, "metres", False), (2.0, "metres", True)],
)
def test_rpe_translation_and_rotation_equal_evo(tmp_path, delta, unit, all_pairs):
    pr, pe = _make_pair(tmp_path, n=300)
    ref, est = _evo(pr, pe)
    evo_unit = evo_metrics.Unit.frames if unit == "frames" else evo_metrics.Unit.meters
    a = _ours(pr, pe)
    for relation, key, scale in (
        (evo_metrics.PoseRelation.translation_part, "trans_m", 1.0),
        (evo_metrics.PoseRelation.rotation_angle_deg, "rot_deg", 1.0),
    ):
        rpe = evo_metrics.RPE(relation, delta=delta, delta_unit=evo_unit, all_pairs=all_pairs)
        rpe.process_data((ref, est))
        theirs = rpe.get_all_statistics()
        ours = M.rpe(a.est, a.ref, a.t, delta=delta, unit=unit, all_pairs=all_pairs)
        assert ours["n"] == len(rpe.error)
        for k in ("rmse", "mean", "median", "std", "max"):
            _close(ours[key][k] * scale, theirs[k])


def test_nearest_association_equals_evo_with_offset_stamps(tmp_path):
    """Different rates and stamp offsets: the same pairs as evo's nearest-time association."""
    t_ref = np.arange(0.0, 20.0, 0.01)
    ref = Trajectory(t_ref, np.column_stack([t_ref, np.sin(t_ref), 0.1 * t_ref]))
    t_est = np.arange(0.003, 20.0, 0.1) + np.random.default_rng(0).uniform(-0.006, 0.006, 200)
    est = Trajectory(t_est, compose(np.column_stack([t_est, np.sin(t_est), 0.1 * t_est]), (0.02, 0.01, 0.01)))
    write_tum(ref, tmp_path / "r.tum")
    write_tum(est, tmp_path / "e.tum")
    ref_e, est_e = _evo(tmp_path / "r.tum", tmp_path / "e.tum")
    a = _ours(tmp_path / "r.tum", tmp_path / "e.tum")
    assert len(a) == ref_e.num_poses
    np.testing.assert_allclose(a.ref[:, :2], ref_e.positions_xyz[:, :2], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.est[:, :2], est_e.positions_xyz[:, :2], rtol=0, atol=1e-12)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref_e, est_e))
    _close(M.ate(a, "none")["trans_m"]["rmse"], ape.get_statistic(evo_metrics.StatisticsType.rmse))


def test_interpolated_association_equals_evo_interpolation(tmp_path):
    """Reference at 100 Hz, estimate at 10 Hz off the reference's stamps: our interpolating association gives
    the same APE (se2-aligned) and RPE as evo's SyncMethod.interpolation (linear positions, slerp)."""
    rng = np.random.default_rng(5)
    t_ref = 10.0 + np.arange(0.0, 30.0, 0.01)
    th = 0.3 * np.sin(0.2 * (t_ref - 10.0)) + 0.05 * (t_ref - 10.0)
    ref = Trajectory(t_ref, np.column_stack([np.cumsum(0.01 * np.cos(th)), np.cumsum(0.01 * np.sin(th)), th]))
    t_est = 10.0 + np.arange(0.0, 30.0, 0.1) + 0.0037
    t_est = t_est[t_est <= t_ref[-1]]
    est = Trajectory(
        t_est,
        compose(
            M.interpolate_poses(ref.t, ref.poses, t_est) * (1.02, 0.98, 1.0),
            np.column_stack([rng.normal(0, 0.01, (t_est.size, 2)), rng.normal(0, 0.01, t_est.size)]),
        ),
    )
    write_tum(ref, tmp_path / "r.tum")
    write_tum(est, tmp_path / "e.tum")
    r = file_interface.read_tum_trajectory_file(str(tmp_path / "r.tum"))
    e = file_interface.read_tum_trajectory_file(str(tmp_path / "e.tum"))
    r, e = sync.associate_trajectories(r, e, sync_method=sync.SyncMethod.interpolation, max_diff=0.01)
    a = M.associate(read_tum(tmp_path / "e.tum"), read_tum(tmp_path / "r.tum"), method="interpolate")
    assert len(a) == r.num_poses == t_est.size
    rpe = evo_metrics.RPE(evo_metrics.PoseRelation.translation_part, delta=1, delta_unit=evo_metrics.Unit.frames)
    rpe.process_data((r, e))
    ours_rpe = M.rpe(a.est, a.ref, a.t, delta=1, unit="frames")["trans_m"]
    e.align(r, correct_scale=False)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((r, e))
    ours_ape = M.ate(a, "se2")["trans_m"]
    for k in ("rmse", "mean", "median", "std", "max"):
        _close(ours_ape[k], ape.get_all_statistics()[k])
        _close(ours_rpe[k], rpe.get_all_statistics()[k])


# --------------------------------------------------------------- any trajectory as the reference (evo's CLI)
def test_two_files_equal_evo_with_an_offset(tmp_path):
    """``navscope evaluate EST --reference REF --t-offset S``: evo's association with an offset of the
    estimate's clock, then APE after se2 alignment, equal to evo's."""
    from navscope.evaluate import evaluate_files

    pr, pe = _make_pair(tmp_path)
    est = read_tum(pe)
    shifted = Trajectory(est.t - 0.25, est.poses, name="est")  # its clock 0.25 s behind
    ps = tmp_path / "est-late.tum"
    write_tum(shifted, ps)
    res = evaluate_files(pr, ps, align="se2", t_offset=0.25, t_max_diff=0.01)
    ours = res["solutions"]["est-late"]["ate_m"]["rmse"]
    ref = file_interface.read_tum_trajectory_file(str(pr))
    e = file_interface.read_tum_trajectory_file(str(ps))
    ref, e = sync.associate_trajectories(ref, e, max_diff=0.01, offset_2=0.25)
    e.align(ref, correct_scale=False)
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref, e))
    _close(ours, ape.get_statistic(evo_metrics.StatisticsType.rmse))
    assert res["solutions"]["est-late"]["n_associated"] == ref.num_poses
    # without the offset the clocks do not meet within 0.01 s: a clear error, not an empty result
    from navscope.errors import InputError

    with pytest.raises(InputError, match="--t-offset"):
        evaluate_files(pr, ps, t_offset=0.0, t_max_diff=0.01)


def test_a_run_takes_a_trajectory_file_as_its_reference(tmp_path):
    """A run without ground truth evaluated against a mocap-like TUM file: every solution gets its ATE, with
    the file named as the reference; the same numbers as the two-file form."""
    import json

    from navscope.evaluate import evaluate_files, evaluate_run
    from navscope.nav import run_solutions
    from navscope.run.pipeline import simulate_dataset

    ds = simulate_dataset("box-room", seed=1, duration=8.0)
    rd = run_solutions(ds, tmp_path / "RUN", solutions="ground-truth,encoder,vo-plicp-at")
    ref_file = tmp_path / "mocap.tum"
    (rd / "trajectories" / "ground-truth.tum").rename(ref_file)
    meta = json.loads((rd / "run.json").read_text())
    meta["solutions"] = [s for s in meta["solutions"] if s != "ground-truth"]
    (rd / "run.json").write_text(json.dumps(meta))
    ev = evaluate_run(rd, reference=ref_file)
    assert ev["reference"] == "file" and ev["reference_file"] == str(ref_file)
    vo = ev["solutions"]["vo-plicp-at"]["ate_m"]["rmse"]
    assert 0 < vo < 0.2 and 0 < ev["solutions"]["encoder"]["ate_m"]["rmse"] < 0.2
    two = evaluate_files(ref_file, rd / "trajectories" / "vo-plicp-at.tum")
    _close(two["solutions"]["vo-plicp-at"]["ate_m"]["rmse"], vo)
    # the command line's two-file form prints the same, writes nothing
    from typer.testing import CliRunner

    from navscope.cli import app

    out = CliRunner().invoke(
        app, ["evaluate", str(rd / "trajectories" / "vo-plicp-at.tum"), "--reference", str(ref_file), "--json"]
    )
    assert out.exit_code == 0, out.output
    assert abs(json.loads(out.output)["solutions"]["vo-plicp-at"]["ate_m"]["rmse"] - vo) < 1e-12
