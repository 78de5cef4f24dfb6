"""CARMEN logs: the real Intel and FR079 files, every message type, quirks, bad input, writer round trip."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navscope.errors import InputError
from navscope.io import detect_format, load, save
from navscope.io.carmen import parse_carmen_text
from navscope.io.synthetic import synthetic_dataset

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
INTEL = DATA / "intel-lab" / "intel.clf"
FR079 = DATA / "fr079" / "fr079.clf"
needs_intel = pytest.mark.skipif(not INTEL.exists(), reason=f"real data not available: {INTEL} is absent")
needs_fr079 = pytest.mark.skipif(not FR079.exists(), reason=f"real data not available: {FR079} is absent")


@needs_intel
def test_intel_real_log():
    ds = load(INTEL)
    assert ds.meta["format"] == "carmen"
    assert len(ds.scans) == 8132 and ds.scans.n_beams == 180
    # file (acquisition) order kept: 420 backward steps, counted and warned about, not sorted
    assert ds.meta["quirks"]["backward_stamps"] == 420
    assert int((np.diff(ds.scans.t) < 0).sum()) == 420
    assert any("420 backward stamps" in w for w in ds.meta["warnings"])
    assert ds.scans.t[0] == pytest.approx(976052857.337530, abs=1e-6)  # ipc_timestamp of the first line
    # no-return readings (81.83 m) are invalid; everything else is valid
    assert ds.scans.range_max == pytest.approx(81.83)
    assert not ds.scans.valid_mask()[ds.scans.ranges >= 81.83].any()
    assert ds.scans.valid_mask()[(ds.scans.ranges > 0) & (ds.scans.ranges < 80)].all()
    assert ds.scans.angle_min == pytest.approx(-math.pi / 2)
    assert ds.scans.fov == pytest.approx(math.pi)
    # raw odometry from the FLASER lines at the scan stamps; no ground truth in this log
    assert ds.odom is not None and np.array_equal(ds.odom.t, ds.scans.t)
    assert ds.ground_truth is None and ds.imu is None and ds.wheels is None
    path_len = np.linalg.norm(np.diff(ds.odom.poses[:, :2], axis=0), axis=1).sum()
    assert 480 < path_len < 530  # README: about 507 m in file order (606 m when wrongly sorted)
    assert ds.meta["carmen"]["hostnames"] == {"mat": 5505, "flirt": 2245, "gfs": 382}
    assert ds.laser_mount == (0.0, 0.0, 0.0)


@needs_fr079
def test_fr079_real_log_and_gzip(tmp_path):
    ds = load(FR079)
    assert len(ds.scans) == 4799 and ds.scans.n_beams == 360
    assert ds.scans.range_max == pytest.approx(81.91)
    assert ds.meta["quirks"]["backward_stamps"] == 0
    gz = tmp_path / "fr079.log.gz"
    gz.write_bytes(gzip.compress(FR079.read_bytes(), compresslevel=1))
    assert detect_format(gz) == "carmen.gz"
    dz = load(gz)
    np.testing.assert_array_equal(dz.scans.ranges, ds.scans.ranges)
    np.testing.assert_array_equal(dz.scans.t, ds.scans.t)


LOG = """# a hand-written log with every message type
PARAM robot_frontlaser_offset 0.2 1.0 host 0.0
PARAM laser_front_laser_fov 180 1.0 host 0.0
ODOM 0.0 0.0 0.0 0.5 0.1 0.0 10.0 host 0.0
NMEA-GGA 1 2 3 4 5
RAWLASER1 0 -1.0 2.0 0.5 8.0 0.01 0 5 1.0 2.0 8.0 3.0 0.0 0 10.5 host 0.5
TRUEPOS 5.0 5.0 0.1 0.0 0.0 0.0 10.5 host 0.5
ODOM 1.0 0.0 0.2 0.5 0.1 0.0 11.0 host 1.0
ROBOTLASER1 0 -1.5 3.0 1.0 20.0 0.01 0 4 1.0 2.0 3.0 20.0 2 7 7 1.1 0.0 0.0 1.0 0.0 0.0 0.3 0.05 1 1 0 11.0 host 1.0
RAWLASER1 0 -1.0 2.0 0.5 8.0 0.01 0 5 1.5 2.5 8.5 3.5 0.0 2 9 9 11.5 host 1.5
SYNC 1 2 3
ROBOTLASER2 0 -1.0 2.0 1.0 10.0 0.01 0 3 4.0 5.0 6.0 0 0.0 0.0 3.14 0.0 0.0 0.0 0.0 0.0 1 1 0 11.6 host 1.6
ODOM 2.0 0.0 0.4 0.5 0.1 0.0 12.0 host 2.0
"""


def test_every_message_type(tmp_path):
    p = tmp_path / "mixed.log"
    p.write_text(LOG)
    ds = load(p)
    # ROBOTLASER1 comes first in the preference order; one line here
    assert ds.meta["carmen"]["laser_message"] == "ROBOTLASER1"
    assert len(ds.scans) == 1 and ds.scans.n_beams == 4
    assert ds.scans.angle_min == -1.5 and ds.scans.angle_increment == 1.0 and ds.scans.range_max == 20.0
    np.testing.assert_array_equal(ds.scans.valid_mask()[0], [True, True, True, False])  # 20.0 = no return
    np.testing.assert_allclose(ds.odom.poses[0], [1.0, 0.0, 0.0])
    assert ds.laser_mount == pytest.approx((0.1, 0.0, 0.0))  # laser pose - robot pose
    assert ds.odom.extra["vx"][0] == 0.3 and ds.odom.extra["wz"][0] == 0.05
    assert ds.meta["carmen"]["skipped_types"] == {"NMEA-GGA": 1, "SYNC": 1}
    assert any("RAWLASER1" in w and "not used" in w for w in ds.meta["warnings"])
    np.testing.assert_allclose(ds.ground_truth.poses, [[5.0, 5.0, 0.1]])
    # the raw laser chosen explicitly: no odometry in its lines, ODOM interpolated to its stamps
    raw = load(p, topics={"scans": "RAWLASER1"})
    assert len(raw.scans) == 2 and raw.scans.n_beams == 5
    np.testing.assert_allclose(raw.scans.t, [10.5, 11.5])
    np.testing.assert_allclose(raw.odom.poses, [[0.5, 0.0, 0.1], [1.5, 0.0, 0.3]])
    assert raw.scans.range_max == 8.0 and not raw.scans.valid_mask()[1, 2]
    assert raw.meta["carmen"]["odometry"] == "ODOM lines interpolated to the scan times"
    assert ds.meta["carmen"]["laser_counts"] == {"RAWLASER1": 2, "ROBOTLASER1": 1, "ROBOTLASER2": 1}
    rear = load(p, topics={"scans": "ROBOTLASER2"})
    assert rear.scans.n_beams == 3 and rear.laser_mount == pytest.approx((0.0, 0.0, 3.14))
    with pytest.raises(InputError, match="no RLASER lines"):
        load(p, topics={"scans": "RLASER"})


def _flaser(n=4, ranges=None, t=100.0, host="h"):
    r = ranges or [1.0 + i for i in range(n)]
    return f"FLASER {n} " + " ".join(f"{v:.2f}" for v in r) + f" 0.1 0.2 0.3 0.1 0.2 0.3 {t:.6f} {host} {t - 100:.6f}"


GOOD = "\n".join(_flaser(t=100.0 + 0.1 * k) for k in range(5)) + "\n"


@pytest.mark.parametrize(
    "bad_line, message",
    [
        (
            " ".join(_flaser().split()[:-4]),
            r"bad\.clf:3: FLASER: 4 beams need 15 fields, found 11 \(truncated line or wrong beam count\)",
        ),
        (_flaser().replace("FLASER 4", "FLASER 5"), r"bad\.clf:3: FLASER: 5 beams need 16 fields, found 15"),
        (_flaser().replace(" 2.00 ", " 2.0x "), r"bad\.clf:3: FLASER: field 3 \('2.0x'\) is not a number"),
        (_flaser().replace("FLASER 4", "FLASER four"), r"bad\.clf:3: FLASER: beam count 'four' is not an integer"),
        (_flaser(n=3), r"bad\.clf:3: FLASER: 3 beams, but the earlier FLASER lines have 4"),
        ("ODOM 1 2 3", r"bad\.clf:3: ODOM needs 10 fields, found 4 \(truncated line\)"),
        ("TRUEPOS 1 2 3 4 5 6 nope h 0", r"bad\.clf:3: TRUEPOS: field \d+ \('nope'\) is not a number"),
        (_flaser().replace("100.000000 h", "nan h"), r"bad\.clf:3: FLASER: the ipc timestamp is not finite"),
    ],
)
def test_bad_records_name_file_line_and_problem(tmp_path, bad_line, message):
    lines = GOOD.splitlines()
    lines.insert(2, bad_line)
    p = tmp_path / "bad.clf"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=message):
        load(p)
    ds = load(p, lenient=True)
    assert len(ds.scans) == 5
    assert ds.meta["quirks"]["bad_records"] == 1
    assert "1 bad records skipped" in ds.meta["warnings"][0] and "bad.clf:3" in ds.meta["warnings"][0]


def test_empty_binary_and_foreign_files(tmp_path):
    e = tmp_path / "empty.clf"
    e.write_text("")
    with pytest.raises(InputError, match=r"empty\.clf: empty file"):
        load(e)
    b = tmp_path / "binary.clf"
    b.write_bytes(bytes(range(256)) * 20)
    with pytest.raises(InputError, match=r"binary\.clf: binary file"):
        load(b)
    c = tmp_path / "only_comments.log"
    c.write_text("# CARMEN log\n# nothing else\n")
    with pytest.raises(InputError, match="no laser, ODOM or TRUEPOS records"):
        load(c)
    x = tmp_path / "notes.log"
    x.write_text("hello world\nthis is not a log\n")
    with pytest.raises(InputError, match=r"notes\.log: unknown dataset format"):
        load(x)
    odom_only = tmp_path / "odom_only.log"
    odom_only.write_text("ODOM 0 0 0 0 0 0 1.0 h 0\nODOM 1 0 0 0 0 0 2.0 h 1\n")
    with pytest.raises(InputError, match=r"odom_only\.log: no laser lines .* only 2 ODOM"):
        load(odom_only)
    assert len(load(odom_only, lenient=True).odom) == 2
    lenient_all_bad = tmp_path / "allbad.clf"
    lenient_all_bad.write_text("FLASER 3 1 2\nFLASER x\n")
    with pytest.raises(InputError, match=r"allbad\.clf: no laser, ODOM or TRUEPOS records.*2 bad records skipped"):
        load(lenient_all_bad, lenient=True)


def test_crlf_tabs_and_spaces_take_the_careful_path(tmp_path):
    p = tmp_path / "crlf.clf"
    lines = GOOD.splitlines()
    lines[1] = lines[1].replace(" ", "\t", 3)
    lines[2] = lines[2].replace(" ", "  ")
    p.write_bytes(("\r\n".join(lines) + "\r\n").encode())
    ds = load(p)
    assert len(ds.scans) == 5
    np.testing.assert_allclose(ds.scans.ranges, [[1, 2, 3, 4]] * 5)
    np.testing.assert_allclose(ds.scans.t, 100 + 0.1 * np.arange(5))


def test_writer_round_trip(tmp_path):
    ds = synthetic_dataset(60, 181, seed=5)
    ds.scans.angle_min = -math.pi / 2
    ds.scans.angle_increment = math.pi / 180
    p = save(ds, tmp_path / "sim.clf")
    assert detect_format(p) == "carmen"
    back = load(p)
    assert len(back.scans) == 60 and back.scans.n_beams == 181
    np.testing.assert_allclose(back.scans.t, ds.scans.t, atol=1e-6)
    np.testing.assert_array_equal(back.scans.valid_mask(), ds.scans.valid_mask())
    v = ds.scans.valid_mask()
    np.testing.assert_allclose(back.scans.ranges[v], ds.scans.ranges[v], atol=5e-4)
    assert back.scans.angle_min == pytest.approx(ds.scans.angle_min, abs=1e-9)
    assert back.scans.angle_increment == pytest.approx(ds.scans.angle_increment, rel=1e-8)
    assert back.scans.range_max == ds.scans.range_max
    np.testing.assert_allclose(back.odom.poses, ds.odom.poses, atol=2e-6)
    np.testing.assert_allclose(back.ground_truth.t, ds.ground_truth.t, atol=1e-6)
    np.testing.assert_allclose(back.ground_truth.poses, ds.ground_truth.poses, atol=2e-6)
    assert back.laser_mount == pytest.approx(ds.laser_mount)
    assert [e.kind for e in back.events] == [e.kind for e in ds.events]
    assert back.events[0].detail == ds.events[0].detail
    assert back.meta["world_name"] == "synthetic" and back.meta["seed"] == 5
    gz = save(ds, tmp_path / "sim.clf.gz")
    np.testing.assert_array_equal(load(gz).scans.ranges, back.scans.ranges)


# ------------------------------------------------------------------------------------------------ properties
_lines = st.sampled_from(GOOD.splitlines() + [LOG.splitlines()[i] for i in (2, 4, 5, 7, 8)])


@st.composite
def _mutated(draw):
    line = draw(_lines)
    op = draw(st.sampled_from(["keep", "cut", "drop", "replace", "insert", "garbage", "dup_space"]))
    toks = line.split(" ")
    if op == "cut":
        line = line[: draw(st.integers(0, len(line)))]
    elif op == "drop" and len(toks) > 1:
        i = draw(st.integers(0, len(toks) - 1))
        line = " ".join(toks[:i] + toks[i + 1 :])
    elif op == "replace":
        i = draw(st.integers(0, len(toks) - 1))
        toks[i] = draw(st.text(min_size=0, max_size=6))
        line = " ".join(toks)
    elif op == "insert":
        i = draw(st.integers(0, len(toks)))
        toks.insert(i, draw(st.sampled_from(["1e400", "-5", "nan", "inf", "0x10", "999999999", "", "FLASER"])))
        line = " ".join(toks)
    elif op == "garbage":
        line = draw(st.text(max_size=80))
    elif op == "dup_space":
        line = line.replace(" ", "  ", 1)
    return line


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_mutated(), min_size=0, max_size=12))
def test_random_and_mutilated_lines_give_clean_errors_or_clean_skips(lines):
    text = "\n".join(lines)
    path = Path("prop.clf")
    for lenient in (False, True):
        try:
            ds = parse_carmen_text(text, path, lenient=lenient)
        except InputError as exc:
            assert "prop.clf" in str(exc)
            continue
        # a result is always a consistent dataset
        if ds.scans is not None:
            assert ds.scans.ranges.shape == (len(ds.scans.t), ds.scans.n_beams)
            assert np.isfinite(ds.scans.t).all()
            assert len(ds.scans) <= len(lines)
        if ds.odom is not None:
            assert ds.odom.poses.shape == (len(ds.odom.t), 3)
        assert ds.meta["quirks"]["bad_records"] >= 0
        if not lenient:
            assert ds.meta["quirks"]["bad_records"] == 0


@needs_intel
def test_intel_to_mcap_keeps_file_order(tmp_path):
    from navscope.io import convert

    ds = load(INTEL)
    back = load(convert(INTEL, tmp_path / "intel.mcap"))
    assert len(back.scans) == 8132
    np.testing.assert_allclose(back.scans.t, ds.scans.t, rtol=0, atol=2e-7)  # ns stamps, float64 at 1e9 s
    np.testing.assert_array_equal(back.scans.ranges, ds.scans.ranges.astype(np.float32).astype(float))
    assert back.meta["quirks"]["backward_stamps"] == 420
    np.testing.assert_array_equal(back.scans.valid_mask(), ds.scans.valid_mask())
    np.testing.assert_allclose(back.odom.poses, ds.odom.poses, atol=1e-12)
    assert back.meta["carmen"]["hostnames"] == ds.meta["carmen"]["hostnames"]  # provenance of the stamps kept
    assert back.meta["source_format"] == "carmen" and back.meta["format"] == "mcap"
    assert back.meta["source_warnings"] == ds.meta["warnings"]
    assert sum("420 backward stamps" in w for w in back.meta["warnings"]) == 1  # found again, not repeated


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_mutated(), min_size=1, max_size=10))
def test_lenient_keeps_every_good_record_among_mutilated_ones(lines):
    text = GOOD + "\n".join(lines) + "\n"
    ds = parse_carmen_text(text, Path("anchor.clf"), lenient=True)  # never raises: the good lines are there
    assert ds.scans.n_beams == 4 and len(ds.scans) >= 5
    np.testing.assert_allclose(ds.scans.ranges[:5], [[1, 2, 3, 4]] * 5)
    np.testing.assert_allclose(ds.scans.t[:5], 100 + 0.1 * np.arange(5))
    q = ds.meta["quirks"]
    # a mutation may insert a newline: the reader counts records per physical line, as a CARMEN file has them
    n_records = sum(1 for ln in "\n".join(lines).split("\n") if ln.strip())
    assert len(ds.scans) - 5 + q["bad_records"] + q["skipped_records"] <= n_records
    strict_ok = True
    try:
        parse_carmen_text(text, Path("anchor.clf"), lenient=False)
    except InputError as exc:
        strict_ok = False
        assert str(exc).startswith("anchor.clf:") or "anchor.clf" in str(exc)
    assert strict_ok == (q["bad_records"] == 0)  # strict fails exactly when lenient had to skip something
