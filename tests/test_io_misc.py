"""Relations files, trajectory writers, format detection, `navscope info` and `navscope convert`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from navscope.cli import app
from navscope.errors import InputError
from navscope.io import detect_format, load, read_relations, save
from navscope.io.relations import Relations, write_relations
from navscope.io.synthetic import synthetic_dataset
from navscope.trajectory import read_kitti, read_tum, relative

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
INTEL = DATA / "intel-lab"
needs_intel = pytest.mark.skipif(
    not (INTEL / "intel.clf").exists(), reason=f"real data not available: {INTEL} is absent"
)


@needs_intel
def test_intel_relations_convention_and_matching():
    rel = read_relations(INTEL / "intel.relations")
    assert len(rel) == 2984 and rel.rel.shape == (2984, 3)
    assert rel.t1[0] == pytest.approx(976052905.167303) and rel.t2[0] == pytest.approx(976052911.885496)
    np.testing.assert_allclose(rel.rel[0], [-0.056990, -0.128430, -1.682210])
    ds = load(INTEL / "intel.clf")
    i1, i2, ok = rel.match(ds.scans.t, tol=1e-3)
    # both ends within 1 ms of a scan stamp (nearest-stamp matching; the data README counts 1966 relations on
    # scans of this file with its own matching rule, which is looser: 1975 at 10 ms here)
    assert ok.sum() == 1639
    assert rel.match(ds.scans.t, tol=1e-2)[2].sum() == 1975
    # the convention: rel = inverse(P(t1)) * P(t2); raw odometry over short spans agrees to a few cm
    short = ok & (np.abs(rel.t2 - rel.t1) <= 10.0) & (i2 > i1)
    odo = relative(ds.odom.poses[i1[short]], ds.odom.poses[i2[short]])
    err = np.linalg.norm(relative(rel.rel[short], odo)[:, :2], axis=1)
    assert 0.005 < err.mean() < 0.06


def test_relations_round_trip_and_bad_lines(tmp_path):
    r = Relations(np.array([1.0, 2.0]), np.array([1.5, 3.0]), np.array([[0.1, 0.2, 0.3], [-1.0, 0.5, -3.0]]))
    p = write_relations(r, tmp_path / "x.relations")
    back = read_relations(p)
    np.testing.assert_allclose(back.rel, r.rel)
    np.testing.assert_allclose(back.t2, r.t2)
    bad = tmp_path / "bad.relations"
    bad.write_text("# comment\n1 2 0 0 0 0 0 0\n1 2 0 0 0 0 0\n")
    with pytest.raises(InputError, match=r"bad\.relations:3: a relation needs 8 fields"):
        read_relations(bad)
    bad.write_text("1 2 0 0 0 0 0 x\n")
    with pytest.raises(InputError, match=r"bad\.relations:1: relation field 'x' is not a number"):
        read_relations(bad)
    bad.write_text("# only a comment\n")
    with pytest.raises(InputError, match="no relations"):
        read_relations(bad)


def test_trajectory_writers(tmp_path):
    ds = synthetic_dataset(30, 10, seed=2)
    tum = save(ds, tmp_path / "gt.tum")
    tr = read_tum(tum)
    np.testing.assert_allclose(tr.poses, ds.ground_truth.poses, atol=1e-8)
    np.testing.assert_allclose(tr.t, ds.ground_truth.t, atol=1e-9)
    kitti = save(ds, tmp_path / "gt.kitti")
    kt = read_kitti(kitti, times_path=tmp_path / "gt.times.txt")
    np.testing.assert_allclose(kt.poses, ds.ground_truth.poses, atol=1e-8)
    ds.ground_truth = None
    ds.ins = None
    tr2 = read_tum(save(ds, tmp_path / "odom.tum"))  # falls back to the odometry
    np.testing.assert_allclose(tr2.poses, ds.odom.poses, atol=1e-8)
    ds.odom = None
    with pytest.raises(InputError, match="no pose stream"):
        save(ds, tmp_path / "none.tum")


def test_format_is_chosen_by_content_not_name(tmp_path):
    ds = synthetic_dataset(10, 20, seed=3)
    m = save(ds, tmp_path / "d.mcap")
    disguised = tmp_path / "looks_like.clf"
    disguised.write_bytes(m.read_bytes())
    assert detect_format(disguised) == "mcap"
    assert len(load(disguised).scans) == 10
    c = save(ds, tmp_path / "d.clf")
    renamed = tmp_path / "d.bin"
    renamed.write_bytes(c.read_bytes())
    assert detect_format(renamed) == "carmen"
    with pytest.raises(InputError, match="no such file"):
        load(tmp_path / "missing.mcap")
    folder = tmp_path / "folder"
    folder.mkdir()
    with pytest.raises(InputError, match="not a ROS 2 bag"):
        load(folder)


def test_cli_info_and_convert(tmp_path):
    runner = CliRunner()
    ds = synthetic_dataset(25, 181, seed=9)
    src = save(ds, tmp_path / "d.mcap")
    res = runner.invoke(app, ["info", str(src)])
    assert res.exit_code == 0, res.output
    for word in (
        "scans",
        "/scan",
        "ground_truth",
        "181",
        "270.00 deg",
        "contact",
        "laser_fault",
        "synthetic",
        "0.050 .. 30.000",
    ):
        assert word in res.output, word
    # the summary's fields name their units (seconds, hertz, metres, degrees), the values being those printed
    from navscope.io.info import describe

    s = describe(src)
    st = s["streams"]["scans"]
    assert st["span_s"] == pytest.approx(st["end_s"] - st["start_s"]) and st["span_s"] > 0
    assert st["rate_hz"] == pytest.approx((st["count"] - 1) / st["span_s"]) and st["max_gap_s"] >= 0
    assert not {"span", "rate", "start", "end", "max_gap", "median_rate"} & set(st)
    assert (s["scans"]["range_min_m"], s["scans"]["range_max_m"]) == (0.05, 30.0) and s["duration_s"] > 0
    assert set(s["laser_mount"]) == {"x_m", "y_m", "yaw_deg"}
    out = tmp_path / "d.clf"
    res = runner.invoke(app, ["convert", str(src), str(out)])
    assert res.exit_code == 0, res.output
    assert out.exists() and load(out).scans.n_beams == 181
    # bad input: exit code 2 and a message naming the file and line
    bad = tmp_path / "bad.clf"
    bad.write_text(
        "FLASER 3 1.0 2.0 3.0 0 0 0 0 0 0 1.0 h 0\nFLASER 3 1.0 2.0\nFLASER 3 1.0 2.0 3.0 0 0 0 0 0 0 2.0 h 0\n"
    )
    res = runner.invoke(app, ["info", str(bad)])
    assert res.exit_code == 2
    assert "bad.clf:2" in res.output and "truncated line" in res.output
    res = runner.invoke(app, ["info", str(bad), "--lenient"])
    assert res.exit_code == 0, res.output
    assert "1 bad (skipped)" in res.output
    res = runner.invoke(app, ["convert", str(bad), str(tmp_path / "ok.mcap"), "--lenient"])
    assert res.exit_code == 0 and "1 bad records skipped" in res.output
    assert len(load(tmp_path / "ok.mcap").scans) == 2
    res = runner.invoke(app, ["info", str(src), "--topic", "scans=/odom"])
    assert res.exit_code == 2 and "is nav_msgs/msg/Odometry" in res.output
