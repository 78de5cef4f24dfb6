"""Every number defensible: the heading ATE after an se2 alignment says when that alignment turned a lost path;
relations coverage is the matched share, with a hint below 90 %; every field with a unit names it (`_m`, `_deg`,
`_s`, ...), and an old metric path is refused with its new name."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from navscope.cli.present import print_summary
from navscope.evaluate import ALIGN_ROTATION_LIMIT_DEG, evaluate_run
from navscope.trajectory import Trajectory, wrap_angle, write_tum
from test_evaluate_run import _gt, _run_json


def _write(run: Path, trajs: dict[str, Trajectory]) -> Path:
    for name, tr in trajs.items():
        write_tum(tr, run / "trajectories" / f"{name}.tum")
    (run / "run.json").write_text(json.dumps(_run_json(list(trajs))), encoding="utf-8")
    return run


def test_an_alignment_that_turns_a_lost_path_is_reported(tmp_path):
    gt = _gt(duration=30.0)
    # 'turned': the true path rotated by 120 deg about its start (a lost initial heading): se2 turns it back
    phi = np.radians(120.0)
    c, s = np.cos(phi), np.sin(phi)
    p = gt.poses.copy()
    xy = p[:, :2] - p[0, :2]
    turned = np.column_stack(
        [p[0, 0] + c * xy[:, 0] - s * xy[:, 1], p[0, 1] + s * xy[:, 0] + c * xy[:, 1], wrap_angle(p[:, 2] + phi)]
    )
    # 'good': the truth with a small position noise
    good = gt.poses + np.random.default_rng(0).normal(0, [0.01, 0.01, 0.0], gt.poses.shape)
    run = _write(
        tmp_path / "run",
        {
            "ground-truth": gt,
            "turned": Trajectory(gt.t, turned, name="turned"),
            "good": Trajectory(gt.t, good, name="good"),
        },
    )
    ev = evaluate_run(run)
    al = ev["solutions"]["turned"]["alignment"]
    # the alignment turns the path back: -120 deg (signed), about its start
    assert al["rotation_deg"] == pytest.approx(-120.0, abs=1e-6) and al["exceeds_limit"] is True
    assert len(al["translation_m"]) == 2
    assert al["rotation_limit_deg"] == ALIGN_ROTATION_LIMIT_DEG
    # the heading error after the alignment applied to the positions: 0 (the fit undid the rotation)
    assert ev["solutions"]["turned"]["ate_heading_deg"]["rmse"] == pytest.approx(0.0, abs=1e-6)
    assert ev["solutions"]["good"]["alignment"]["exceeds_limit"] is False
    # lengths carry _m
    assert set(ev["solutions"]["good"]["final_error"]) == {"pos_m", "heading_deg"}
    assert set(ev["solutions"]["good"]["max_error"]) == {"pos_m", "heading_deg"}
    con = Console(record=True, width=200)
    print_summary(ev, console=con)
    text = con.export_text()
    assert "turned (120 deg), more than 30 deg" in text


def test_relations_coverage_is_the_matched_share_with_a_hint(tmp_path):
    gt = _gt(duration=30.0)
    t10, p10 = gt.t[::5], gt.poses[::5]
    run = _write(tmp_path / "run", {"est": Trajectory(t10, p10, name="est")})
    # 10 relations between 10 Hz samples, 6 of them at stamps 3 ms away from any sample: 40 % matched
    t1 = t10[:-5:2][:10].copy()
    t2 = t1 + 0.5
    t1[4:] += 0.003
    from navscope.trajectory import relative

    lines = []
    for a, b in zip(t1, t2):
        pa, pb = gt.interpolate(np.array([a]))[0], gt.interpolate(np.array([b]))[0]
        r = relative(pa, pb)
        lines.append(f"{a:.6f} {b:.6f} {r[0]:.6f} {r[1]:.6f} 0 0 0 {r[2]:.6f}")
    (tmp_path / "r.relations").write_text("\n".join(lines) + "\n", encoding="utf-8")
    ev = evaluate_run(run, relations=tmp_path / "r.relations")
    r = ev["solutions"]["est"]["relations"]
    assert (r["matched"], r["n_relations"]) == (4, 10) and r["matched_fraction"] == pytest.approx(0.4)
    con = Console(record=True, width=200)
    print_summary(ev, console=con)
    text = con.export_text()
    assert "4/10" in text and "40.0" in text
    assert "fewer than 90 % of the relations matched" in text and "--relations-match interpolate" in text


#: the fields of evaluation.json that carry no unit: counts, fractions, flags, names, paths, settings
UNITLESS = {
    "reference", "align", "errors_align", "relations_file", "relations_match", "n_relations", "solutions",
    "n_samples", "n_associated", "completeness", "alignment", "mode", "exceeds_limit", "final_error", "max_error",
    "rpe", "frames", "seconds", "metres", "unit", "all_pairs", "n", "delta_frames", "kitti", "n_segments", "step",
    "per_length", "errors", "relations", "matched", "matched_fraction", "match", "local", "all", "note",
    "rmse", "mean", "median", "std", "min", "max",
    # the per-pair reference built from the scans (its figures name their units in their groups: trans_m ...)
    "errors_kind", "pairs", "scan_reference", "headline", "path", "primary", "twin", "judged_by",
    "judged_by_matcher", "n_pairs", "n_scored", "p90", "p99",
    # how far the ground truth moved (a standstill is neither aligned by se2 nor judged by a share of the path)
    "reference_motion", "short", "requested",
}  # fmt: skip
UNIT_SUFFIXES = ("_m", "_deg", "_s", "_m2", "_deg2", "_pct", "_deg_per_m")


def _keys(d, prefix=""):
    """(path, field name) of every field; the keys of ``solutions`` (names) and ``per_length`` (segment
    lengths, whose records hold ``length_m``) are names, not fields."""
    if isinstance(d, dict):
        for k, v in d.items():
            yield f"{prefix}{k}", str(k)
            if k in ("solutions", "per_length") and isinstance(v, dict):
                for name, sub in v.items():
                    yield from _keys(sub, f"{prefix}{k}.{name}.")
            else:
                yield from _keys(v, f"{prefix}{k}.")


def test_every_field_with_a_unit_names_it(tmp_path):
    gt = _gt(duration=30.0)
    est = Trajectory(gt.t, gt.poses + [0.05, -0.02, 0.01], name="est")
    run = _write(tmp_path / "run", {"ground-truth": gt, "est": est})
    rel = tmp_path / "r.relations"
    rel.write_text(f"{gt.t[0]:.6f} {gt.t[50]:.6f} 0 0 0 0 0 0\n", encoding="utf-8")
    ev = evaluate_run(run, relations=rel)
    seen = dict(_keys(ev))
    assert "solutions.est.ate_m.rmse" in seen and "solutions.est.relations.local.trans_m.mean" in seen
    # the ATE statistics live under a group that names the unit; the statistics' names need none
    bad = [p for p, k in seen.items() if k not in UNITLESS and not k.endswith(UNIT_SUFFIXES)]
    assert bad == []
    import pyarrow.parquet as pq

    from navscope.evaluate import ERROR_COLUMNS

    cols = pq.read_schema(run / "errors" / "est.parquet").names
    assert cols == list(ERROR_COLUMNS) and all(c == "t" or c.endswith(("_m", "_deg")) for c in cols)
    heading = pq.read_table(run / "errors" / "est.parquet").column("err_heading_deg").to_numpy()
    np.testing.assert_allclose(heading, 0.0, atol=1e-9)  # the first pose aligned: no heading error left


@pytest.mark.parametrize(
    ("old", "new"),
    [
        ("ate.rmse", "ate_m.rmse"),
        ("rpe.seconds.trans.rmse", "rpe.seconds.trans_m.rmse"),
        ("rpe.metres.delta", "rpe.metres.delta_m"),
        ("relations.local.trans.mean", "relations.local.trans_m.mean"),
        ("relations.all.trans_sq_mean", "relations.all.trans_sq_mean_m2"),
        ("relations.all.rot_deg_sq_mean", "relations.all.rot_sq_mean_deg2"),
        ("relations.tolerance", "relations.tolerance_s"),
        ("kitti.per_length.100.length", "kitti.per_length.100.length_m"),
        ("ate_m.rmse", None),
        ("completeness", None),
        ("rpe.seconds.rot_deg.rmse", None),
    ],
)
def test_old_metric_paths_have_one_new_name(old, new):
    from navscope.campaign.spec import metric_paths
    from navscope.evaluate import renamed_metric

    assert renamed_metric(old) == new
    if new is not None and ".100." not in new:
        assert new in metric_paths()


def test_campaign_and_test_spec_files_refuse_an_old_metric_path(tmp_path):
    from navscope.campaign.spec import load_spec as load_campaign
    from navscope.errors import ConfigError
    from navscope.run.spec import load_spec as load_test_spec

    f = tmp_path / "c.yaml"
    f.write_text("worlds: [box-room]\nseeds: [1]\nsolutions: [encoder]\nmetrics: [ate.rmse, completeness]\n")
    with pytest.raises(ConfigError, match=r"c\.yaml: metrics \(line 4\): 'ate\.rmse' is the old name of 'ate_m\.rmse'"):
        load_campaign(f)
    f.write_text(
        "worlds: [box-room]\nseeds: [1]\nsolutions: [encoder]\nmetrics: [ate_m.rmse]\nthresholds: {ate.rmse: 1}\n"
    )
    with pytest.raises(ConfigError, match=r"c\.yaml.*thresholds: 'ate\.rmse' is the old name of 'ate_m\.rmse'"):
        load_campaign(f)
    s = tmp_path / "s.yaml"
    s.write_text(
        "world: box-room\nexpect:\n  - {solution: encoder, metric: rpe.seconds.trans.rmse, max: 1}\n", encoding="utf-8"
    )
    with pytest.raises(
        ConfigError,
        match=r"test spec .*s\.yaml: scenario\.expect\[0\]: metric 'rpe\.seconds\.trans\.rmse' is the old name "
        r"of 'rpe\.seconds\.trans_m\.rmse'",
    ):
        load_test_spec(s)


def test_files_of_the_names_before_the_units_are_refused_with_the_command_that_rewrites_them(tmp_path):
    from navscope.errors import InputError
    from navscope.viz import make_figures

    gt = _gt(duration=10.0)
    run = _write(tmp_path / "run", {"ground-truth": gt, "est": Trajectory(gt.t, gt.poses + 0.01, name="est")})
    evaluate_run(run)
    ev = json.loads((run / "evaluation.json").read_text())
    ev["span"] = ev.pop("span_s")
    (run / "evaluation.json").write_text(json.dumps(ev))
    with pytest.raises(InputError, match=r"evaluation\.json: an evaluation of an older navscope.*navscope evaluate"):
        make_figures(run)  # the figures, the report and the Foxglove export read it through rundir.read_evaluation
    evaluate_run(run)  # the error table of an older navscope: heading in radians, no units in the names
    import pyarrow as pa
    import pyarrow.parquet as pq

    tab = pq.read_table(run / "errors" / "est.parquet").to_pydict()
    old = {"t": tab["t"], "err_pos": tab["err_pos_m"], "err_heading": np.radians(tab["err_heading_deg"])}
    pq.write_table(pa.table(old), run / "errors" / "est.parquet")
    with pytest.raises(InputError, match=r"est\.parquet: an error table of an older navscope.*navscope evaluate"):
        make_figures(run)
