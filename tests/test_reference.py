"""The per-pair reference built from the scans (navscope.reference): against the truth in simulation, the pairs
it must not score (a frozen laser, a corridor's axis), planted contradictions in a relations file, who judges
whom, and its use by evaluate and singularities --score on a run without ground truth."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from navscope.cli import app
from navscope.errors import InputError
from navscope.evaluate import evaluate_run
from navscope.io.relations import Relations, write_relations
from navscope.nav import run_solutions
from navscope.reference import (
    FORMAT_VERSION,
    ReferenceOptions,
    ReferenceSummary,
    build_reference,
    judge_of,
    read_reference,
)
from navscope.run.pipeline import simulate_dataset
from navscope.rundir import load_run
from navscope.singularity import detect_run
from navscope.singularity.pairs import abnormal_spans, pair_ratio
from navscope.trajectory import compose, relative

SOLUTIONS = "ground-truth,encoder,vo-plicp-at,vo-interp-at,vo-nn-at"

FROZEN_WORLD = """
name: box-room-frozen
walls:
  - [[0, 0], [8, 0], [8, 6], [0, 6], [0, 0]]
obstacles:
  - {box: {center: [4.0, 3.0], size: [0.8, 0.5], yaw: 0.3}}
  - {cylinder: {center: [6.0, 1.5], radius: 0.2}}
route:
  start: [1.0, 1.0, 0.0]
  waypoints: [[4.5, 1.2], [6.8, 3.0], [5.5, 5.0], [2.0, 4.8], [1.2, 2.0]]
  speed: 0.5
faults:
  - {sensor: laser, at: 8.0, duration: 1.0, kind: freeze}
"""


def _run(tmp: Path, world: str, duration: float | None, name: str) -> Path:
    ds = simulate_dataset(world, seed=1, duration=duration)
    return run_solutions(ds, tmp / name, solutions=SOLUTIONS)


@pytest.fixture(scope="module")
def box_run(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("reference")
    rd = _run(tmp, "box-room", 25.0, "RUN-box")
    build_reference(rd)
    return rd


def _truth_errors(rd: Path) -> tuple[np.ndarray, np.ndarray]:
    """Per pair: the reference's translational error against the truth (m) and whether it is scored."""
    ref = read_reference(rd)
    assert ref is not None
    gt = load_run(rd).poses_at_stamps("ground-truth", ref.trajectory.t)
    e = relative(relative(gt[:-1], gt[1:]), ref.relative("primary"))
    return np.hypot(e[:, 0], e[:, 1]), np.asarray(ref.pairs["scored"], bool)


def test_the_reference_agrees_with_the_truth_in_simulation(box_run):
    err, scored = _truth_errors(box_run)
    ref = read_reference(box_run)
    assert ref is not None
    # one pose per scan at the scan's own stamp
    assert len(ref.trajectory) == len(load_run(box_run).scans["t"])
    np.testing.assert_allclose(ref.trajectory.t, load_run(box_run).scans["t"], rtol=0, atol=1e-9)  # TUM: 9 decimals
    assert scored.mean() >= 0.95
    assert np.percentile(err[scored], 50) < 0.002
    assert np.percentile(err[scored], 90) < 0.004
    s = ref.summary
    assert s.format_version == FORMAT_VERSION
    assert s.twin_mm.p50 < 1.0 and s.twin_mm.p50 <= s.twin_mm.p90 <= s.twin_mm.p99
    assert s.floor_m >= 0.01 and s.floor_deg >= 0.5
    assert s.edges["plicp-at"]["kept"] > 5 * s.n_pairs
    # the reference starts where the run's solutions start (the ground truth at the first scan)
    gt0 = load_run(box_run).poses_at_stamps("ground-truth", ref.trajectory.t[:1])[0]
    np.testing.assert_allclose(ref.trajectory.poses[0], gt0, atol=1e-6)


def test_a_frozen_laser_is_not_scored(tmp_path):
    rd = _run(tmp_path, FROZEN_WORLD, 14.0, "RUN-frozen")
    s = build_reference(rd)
    ref = read_reference(rd)
    assert ref is not None
    why = np.asarray(ref.pairs["why_not"])
    t = np.asarray(ref.pairs["t_s"])
    frozen = why == "frozen-scan"
    assert s.why_not["frozen-scan"] == int(frozen.sum()) >= 8
    # every pair inside the freeze, and the first one after it (it spans all the motion since the frozen scan)
    assert np.all(frozen[(t > 8.15) & (t < 8.95)])
    first_after = int(np.flatnonzero(frozen)[-1])
    assert t[first_after] > 8.95
    err, scored = _truth_errors(rd)
    assert not np.any(scored & (err > 0.01))


def test_a_corridor_axis_is_degenerate(tmp_path):
    rd = _run(tmp_path, "corridor", 25.0, "RUN-corridor")
    build_reference(rd)
    err, scored = _truth_errors(rd)
    ref = read_reference(rd)
    assert ref is not None
    why = np.asarray(ref.pairs["why_not"])
    assert (why == "degenerate").mean() > 0.3
    bad = err > 0.005
    assert bad.sum() > 10
    assert (~scored[bad]).mean() >= 0.8
    # each component judged on its own: the heading stays judged where the axis is not, and is right there
    st, sr = (np.asarray(ref.pairs[c], bool) for c in ("scored_t", "scored_r"))
    assert np.array_equal(scored, st & sr)
    assert (~st[bad]).mean() >= 0.8 and sr.mean() > 0.8 and st.mean() < 0.7
    gt = load_run(rd).poses_at_stamps("ground-truth", ref.trajectory.t)
    e = relative(relative(gt[:-1], gt[1:]), ref.relative("primary"))
    assert np.percentile(np.degrees(np.abs(e[sr, 2])), 99) < 0.1
    s = ref.summary
    assert (s.n_scored_t, s.n_scored_r) == (int(st.sum()), int(sr.sum()))
    assert s.n_judged_nothing == int((~st & ~sr).sum()) and s.share_judged_nothing < 0.2
    assert "in translation" in s.headline() and "in heading" in s.headline()
    # the evaluation and the singularity scoring judge each component where the reference does
    result = evaluate_run(rd)
    pairs = result["solutions"]["vo-plicp-at"]["pairs"]
    assert pairs["n_scored_r"] > pairs["n_scored"] and pairs["n_scored_t"] >= pairs["n_scored"]


def _relations_from_truth(rd: Path, planted: list[int], path: Path) -> tuple[Relations, np.ndarray]:
    """Relations between scans 3 apart from the truth (body frame), with a 6 cm error planted in some."""
    run = load_run(rd)
    t = run.scans["t"]
    gt = run.poses_at_stamps("ground-truth", t)
    i = np.arange(0, len(t) - 3, 2)
    rel = relative(gt[i], gt[i + 3])
    rel[planted] = compose(rel[planted], np.array([0.06, 0.0, 0.0]))
    r = Relations(t[i], t[i + 3], rel)
    write_relations(r, path)
    return r, i


def test_planted_contradictions_are_found(tmp_path, box_run):
    rd = tmp_path / "RUN"
    shutil.copytree(box_run, rd)
    planted = [5, 17, 40, 63, 90]
    rel, _ = _relations_from_truth(rd, planted, tmp_path / "box.relations")
    s = build_reference(rd, relations=tmp_path / "box.relations")
    assert s.relations is not None
    found = {(round(a, 4), round(b, 4)) for a, b in s.relations.contradicted}
    want = {(round(float(rel.t1[k]), 4), round(float(rel.t2[k]), 4)) for k in planted}
    assert want <= found
    assert len(found - want) <= 1
    assert s.relations.floor_median_mm < 5.0  # the unplanted relations are the truth: the floor is the scans'
    assert s.held_out is not None and s.held_out.folds == 5
    table = load_run(rd)  # the run itself is untouched
    assert "ground-truth" in table.trajectories
    assert (rd / "reference" / "relations.parquet").is_file()


def test_a_solution_is_never_judged_by_its_own_matcher(box_run):
    ref = read_reference(box_run)
    assert ref is not None
    sm = ref.summary
    assert judge_of("vo-plicp-at", "plicp-at", sm) == "twin"
    assert judge_of("vo-interp-at", "interp-at", sm) == "primary"  # the twin's variant: the primary judges it
    assert judge_of("encoder", None, sm) == "primary"
    assert ref.matcher("twin") == "interp-at" and ref.matcher("primary") == "plicp-at"
    result = evaluate_run(box_run)
    sols = result["solutions"]
    assert sols["vo-plicp-at"]["pairs"]["judged_by_matcher"] == "interp-at"
    assert sols["vo-interp-at"]["pairs"]["judged_by_matcher"] == "plicp-at"
    assert sols["encoder"]["pairs"]["judged_by_matcher"] == "plicp-at"


@pytest.fixture(scope="module")
def real_like_run(tmp_path_factory, box_run) -> Path:
    """The box-room run without its ground truth: what a real log's run looks like, with its reference."""
    rd = tmp_path_factory.mktemp("noground") / "RUN"
    shutil.copytree(box_run, rd)
    (rd / "trajectories" / "ground-truth.tum").unlink()
    meta = json.loads((rd / "run.json").read_text())
    meta["solutions"] = [s for s in meta["solutions"] if s != "ground-truth"]
    meta["has_ground_truth"] = False
    meta["events"] = []
    meta["world_name"] = None
    (rd / "run.json").write_text(json.dumps(meta))
    return rd


def test_evaluate_judges_per_pair_without_ground_truth(real_like_run):
    result = evaluate_run(real_like_run)
    assert result["reference"] == "scans" and result["errors_kind"] == "per-pair"
    assert "reference: built from the scans" in result["scan_reference"]["headline"]
    vo = result["solutions"]["vo-plicp-at"]
    enc = result["solutions"]["encoder"]
    # the VO is far better per pair than the encoder, and both figures are in millimetres to centimetres
    assert vo["pairs"]["trans_m"]["median"] < enc["pairs"]["trans_m"]["median"]
    assert vo["pairs"]["trans_m"]["median"] < 0.005
    assert vo["rpe"]["frames"]["n"] > 100
    import pyarrow.parquet as pq

    tab = pq.read_table(real_like_run / vo["errors"]).to_pydict()
    assert "scored" in tab and len(tab["t"]) == vo["pairs"]["n_pairs"]


def test_singularities_score_against_the_reference(real_like_run):
    res = detect_run(real_like_run, score=True)
    sc = res.score
    assert sc["reference"] == "scans"
    assert "tail-aware robust sigma" in sc["abnormal"]
    per = sc["detectors"]["meta-data"]["solutions"]
    assert per["vo-plicp-at"]["judged_by_matcher"] == "interp-at"
    for r in per.values():
        assert r["cause_accuracy"] is None  # the reference names no causes
        if r["detections"] == 0:
            assert r["precision"] is None and r["chance_precision"] is None
        if r["spans"] == 0:
            assert r["recall"] is None


def test_a_pair_is_abnormal_only_in_a_component_the_reference_judges():
    # a corridor's pair: its translation not judged (a 5 cm slip along the axis counts for nothing), its heading
    # judged (a 1 deg error there makes it abnormal); a pair judged in neither is never abnormal
    err = {"err_pos_m": np.array([0.05, 0.05, 0.001, 0.05]), "err_heading_deg": np.array([0.01, 1.0, 0.01, 1.0])}
    st = np.array([False, False, True, False])
    sr = np.array([True, True, True, False])
    ratio = pair_ratio(err, st, sr, 0.01, 0.5)
    np.testing.assert_allclose(ratio, [0.02, 2.0, 0.1, 0.0])
    t = np.arange(1.0, 5.0)
    spans = abnormal_spans(t, t - 1.0, ratio, st | sr)
    assert [(s["t_start"], s["t_end"]) for s in spans] == [(1.0, 2.0)]


def test_the_cli_builds_and_refuses(tmp_path, box_run):
    rd = tmp_path / "RUN"
    shutil.copytree(box_run, rd)
    shutil.rmtree(rd / "reference")
    res = CliRunner().invoke(app, ["reference", str(rd), "--neighbours", "5", "--window", "2"])
    assert res.exit_code == 0, res.output
    assert "reference: built from the scans" in res.output
    s = read_reference(rd)
    assert s is not None and s.summary.options.neighbours == 5
    res = CliRunner().invoke(app, ["reference", str(rd), "--relations", str(tmp_path / "none.relations")])
    assert res.exit_code == 2 and "none.relations" in res.output
    assert read_reference(rd) is not None  # the earlier reference is kept
    res = CliRunner().invoke(app, ["run", "x.mcap", "--out", str(tmp_path / "R"), "--relations", "x.relations"])
    assert res.exit_code == 2 and "--reference" in res.output


def test_bad_input_is_named(tmp_path, box_run):
    rd = tmp_path / "RUN"
    shutil.copytree(box_run, rd)
    (rd / "scans.npz").unlink()
    with pytest.raises(InputError, match="no scans"):
        build_reference(rd)
    with pytest.raises(InputError, match="window_s"):
        ReferenceOptions(window_s=0.0)
    with pytest.raises(InputError, match="twin"):
        ReferenceOptions(twin="plicp-at")
    doc = json.loads((rd / "reference" / "reference.json").read_text())
    doc["format_version"] = 0
    (rd / "reference" / "reference.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match="navscope reference"):
        read_reference(rd)


def test_the_summary_round_trips(box_run):
    ref = read_reference(box_run)
    assert ref is not None
    d = ref.summary.to_dict()
    again = ReferenceSummary.from_dict(json.loads(json.dumps(d)))
    assert again == ref.summary


INTEL = Path(__file__).resolve().parents[2] / "shared" / "data" / "intel-lab"


@pytest.mark.skipif(not (INTEL / "intel.clf").is_file(), reason="the shared real logs (../shared/data) are absent")
def test_intel_excerpt_against_its_relations(tmp_path):
    """The first 700 scans of the Intel log: the relations' own noise against their end scans is the 1 cm the
    whole log shows, and the graph without a fold's relations sits at that floor."""
    from navscope.io import load

    ds = load(INTEL / "intel.clf")
    n = 700
    ds.scans.t, ds.scans.ranges = ds.scans.t[:n], ds.scans.ranges[:n]
    rd = run_solutions(ds, tmp_path / "RUN", solutions="encoder,vo-plicp-at,vo-interp-at")
    s = build_reference(rd, relations=INTEL / "intel.relations")
    assert s.relations is not None and s.relations.n_local > 30
    assert 5.0 < s.relations.floor_median_mm < 20.0
    assert s.held_out is not None
    assert abs(s.held_out.median_mm - s.held_out.floor_median_mm) < 2.0
    assert s.twin_mm.p50 < 1.5


def test_a_new_run_leaves_no_reference_of_the_earlier_one(tmp_path, box_run):
    rd = tmp_path / "RUN"
    shutil.copytree(box_run, rd)
    assert read_reference(rd) is not None
    run_solutions(simulate_dataset("box-room", seed=2, duration=3.0), rd, solutions="ground-truth,encoder")
    assert not (rd / "reference").exists()
