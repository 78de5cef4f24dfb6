"""Every number defensible: the heading ATE after an se2 alignment says when that alignment turned a lost path;
relations coverage is the matched share, with a hint below 90 %; lengths carry `_m`, angles `_deg`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rich.console import Console

from navscope.evaluate import ALIGN_ROTATION_LIMIT_DEG, evaluate_run
from navscope.present import print_summary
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
    assert al["rotation_deg"] == pytest.approx(120.0, abs=1e-6) and al["exceeds_limit"] is True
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
