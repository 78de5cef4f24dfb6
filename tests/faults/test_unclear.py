"""Catalogue, "unclear": a clear message (file, line or record, field, what to do), exit code 2, no traceback
(issue 15, items 8, 9 and 10)."""

from __future__ import annotations

import os
import struct
from pathlib import Path

import numpy as np
import pytest
from faultkit import HOKUYO, INTEL, clf_lines, flaser_index, write_lines, write_ros1_bag

from navscope.errors import ConfigError, InputError
from navscope.io import load

HOKUYO_BAG = HOKUYO / "hokuyo-demo.bag"

ROOT = os.geteuid() == 0 if hasattr(os, "geteuid") else False


# ------------------------------------------------------------------ item 8: square brackets are text
def test_brackets_in_a_path_are_printed_as_text(small_clf, tmp_path, cli):
    d = tmp_path / "d["
    d.mkdir()
    f = d / "]x.clf"
    f.write_bytes(small_clf.read_bytes())
    code, out = cli.run("info", tmp_path / "d[/]x.clf")
    assert code == 0, out
    assert "d[/]x.clf" in out.replace("\n", "")
    red = tmp_path / "in" / "[red]x"
    red.mkdir(parents=True)
    (red / "d.clf").write_text("FLASER 2 1.0\n")
    msg = cli.fails("info", red / "d.clf")
    assert "in/[red]x/d.clf" in msg


def test_brackets_in_a_message_are_printed_as_text(tmp_path, cli):
    w = tmp_path / "w.yaml"
    w.write_text("name: x\nwalls:\n  - [3, [1, 2]]\nroute: {start: [1, 1, 0], waypoints: [[2, 2]]}\n")
    msg = cli.fails("simulate", "--world", w, "--out", tmp_path / "o.mcap")
    assert "walls[0][0]: a point is [x, y], got 3" in msg


# ------------------------------------------------------------------ item 9: the operating system's errors
def test_out_is_an_existing_file_or_below_one(small_clf, tmp_path, cli):
    f = tmp_path / "file"
    f.write_text("x")
    msg = cli.fails("run", small_clf, "--out", f, "--solutions", "encoder")
    assert f"{f}: exists and is not a folder" in msg
    msg = cli.fails("run", small_clf, "--out", f / "R", "--solutions", "encoder")
    assert f"{f} is a file" in msg
    msg = cli.fails("convert", small_clf, f / "out.mcap")
    assert str(f) in msg
    msg = cli.fails("simulate", "--world", "box-room", "--duration", "0.5", "--out", f / "o.mcap")
    assert str(f) in msg
    assert f.read_text() == "x"


def test_outputs_that_cannot_be_written(small_clf, tmp_path, cli):
    """A stage whose output folder is taken by a file: a message naming the path, exit 2."""
    run = tmp_path / "R"
    code, _ = cli.run("run", small_clf, "--out", run, "--solutions", "encoder,ground-truth")
    assert code == 0
    (run / "errors").write_text("in the way")
    msg = cli.fails("evaluate", run)
    assert str(run / "errors") in msg
    (run / "errors").unlink()
    assert cli.run("evaluate", run)[0] == 0
    (run / "figures").write_text("in the way")
    msg = cli.fails("singularities", run)
    assert str(run / "figures") in msg


def _unwritable_folder(tmp_path: Path) -> Path | None:
    """A folder this process cannot write into: a read-only one, or (root ignores permissions) /sys."""
    if not ROOT:
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        return ro
    sys_dir = Path("/sys")
    try:
        (sys_dir / "navscope-probe").mkdir()
    except PermissionError:
        return sys_dir
    except OSError:
        return None
    (sys_dir / "navscope-probe").rmdir()
    return None


def test_permission_denied_is_a_message(small_clf, tmp_path, cli):
    ro = _unwritable_folder(tmp_path)
    if ro is None:
        pytest.skip("no unwritable folder on this machine")
    try:
        for args in (
            ("run", small_clf, "--out", ro / "navscope-R", "--solutions", "encoder"),
            ("convert", small_clf, ro / "navscope-x.mcap"),
            ("simulate", "--world", "box-room", "--duration", "0.5", "--out", ro / "navscope-o.mcap"),
        ):
            msg = cli.fails(*args)
            assert str(ro) in msg and ("ermission" in msg or "not permitted" in msg), msg
    finally:
        if ro != Path("/sys"):
            ro.chmod(0o700)


def test_truncated_results_database(tmp_path, cli):
    import duckdb

    out = tmp_path / "camp"
    out.mkdir()
    con = duckdb.connect(str(out / "results.duckdb"))
    con.execute("CREATE TABLE t AS SELECT range AS a FROM range(10000)")
    con.close()
    data = (out / "results.duckdb").read_bytes()
    (out / "results.duckdb").write_bytes(data[: len(data) // 3])
    msg = cli.fails("campaign-report", out)
    assert "results.duckdb" in msg


# ------------------------------------------------------------------ item 10: refused up front, naming the record
def _edit_flaser(src: Path, dst: Path, field: int, value: str, k: int = 3) -> tuple[Path, int]:
    lines = clf_lines(src)
    i = flaser_index(lines, k)
    parts = lines[i].split()
    parts[field if field >= 0 else int(parts[1]) + 2 + (-field - 1)] = value
    lines[i] = " ".join(parts)
    return write_lines(dst, lines), i + 1


def test_info_refuses_nan_odometry_naming_the_line(small_clf, tmp_path, cli):
    lines = clf_lines(small_clf)
    n = int(lines[flaser_index(lines)].split()[1])
    bad, lineno = _edit_flaser(small_clf, tmp_path / "bad.clf", n + 6, "nan")  # odom_y
    msg = cli.fails("info", bad)
    assert f"{bad}:{lineno}: FLASER: odom_y is nan, not a finite number" in msg and "--lenient" in msg
    ds = load(bad, lenient=True)
    assert len(ds.scans) == 29 and len(ds.odom) == 29
    msg = cli.fails("run", bad, "--out", tmp_path / "R", "--solutions", "encoder")
    assert f"{bad}:{lineno}" in msg


def test_info_refuses_negative_ranges_naming_the_line(small_clf, tmp_path, cli):
    bad, lineno = _edit_flaser(small_clf, tmp_path / "neg.clf", 5, "-1.5")  # range of beam 3
    msg = cli.fails("info", bad)
    assert f"{bad}:{lineno}: FLASER: range of beam 3 is -1.5" in msg


def test_odom_line_with_nan_is_named(small_clf, tmp_path):
    lines = clf_lines(small_clf)
    i = next(k for k, ln in enumerate(lines) if ln.startswith("ODOM"))
    parts = lines[i].split()
    parts[3] = "inf"
    lines[i] = " ".join(parts)
    with pytest.raises(InputError, match=rf":{i + 1}: ODOM: theta is inf"):
        load(write_lines(tmp_path / "o.clf", lines))


CAMPAIGN = """
worlds: [box-room]
seeds: [1]
duration: 2
solutions: [encoder]
{extra}
"""


@pytest.mark.parametrize(
    "extra, expect",
    [
        ("sweep: {drive.speed: [0.3, 1.0]}", r"sweep\.drive\.speed.*value 1\.0: drive\.speed must be in \(0, 0\.7\]"),
        ("sweep: {floor.friction: [0.0]}", r"floor\.friction must be in \(0, 5\]"),
        ("sweep: {laser.rate: [.nan]}", r"laser\.rate must be finite"),
        ("sweep: {vo.dmax: [.nan]}", r"vo\.dmax.*not a finite number"),
        ("sweep: {vo.max_iterations: [true]}", r"vo\.max_iterations.*boolean"),
        ("metrics: [ate_m.rmse, ate_m.rsme]", r"not a metric of evaluation\.json: 'ate_m\.rsme'.*ate_m\.rmse"),
        ("metrics: [rpe.second.trans_m.rmse]", r"not a metric of evaluation\.json"),
        ("metrics: [ate.rmse]", r"c\.yaml: metrics \(line \d+\): 'ate\.rmse' is the old name of 'ate_m\.rmse'"),
    ],
)
def test_campaign_values_refused_before_any_trial(extra, expect, tmp_path, cli):
    from navscope.campaign.spec import load_spec

    spec = tmp_path / "c.yaml"
    spec.write_text(CAMPAIGN.format(extra=extra))
    with pytest.raises(ConfigError, match=expect):
        load_spec(spec)
    msg = cli.fails("campaign", spec, "--out", tmp_path / "out", "--workers", "0")
    assert str(spec) in msg
    assert not (tmp_path / "out" / "results.duckdb").exists()


def test_campaign_metric_paths_that_exist_are_taken():
    from navscope.campaign.spec import load_spec

    spec, _ = load_spec(
        {
            "worlds": ["box-room"],
            "seeds": [1],
            "solutions": ["encoder"],
            "metrics": [
                "ate_m.rmse",
                "kitti.per_length.100.t_err_pct",
                "relations.local.trans_m.mean",
                "completeness",
            ],
        }
    )
    assert len(spec.metrics) == 4


def test_shipped_campaigns_are_valid():
    from navscope.campaign.spec import expand

    root = Path(__file__).resolve().parents[2] / "examples" / "campaigns"
    for f in sorted(root.glob("*.yaml")):
        assert expand(f), f


@pytest.mark.parametrize(
    "text, expect",
    [
        ("vo-interp-dist:\n  dmax: .nan\n", r"vo-interp-dist\.dmax: nan is not a finite number"),
        ("vo:\n  max_iterations: true\n", r"vo\.max_iterations: true is a boolean; expected a number"),
        ("vo:\n  max_iterations: 2.5\n", r"vo\.max_iterations: 2\.5 is not an integer"),
        ("encoder:\n  window: 3\n", r"encoder: unknown key 'window'; the solution 'encoder' takes no configuration"),
        ("\ufeffvo:\n  dmax: 0.3\n", r"UTF-8 byte order mark"),
    ],
)
def test_run_config_refused_naming_the_key(small_clf, tmp_path, cli, text, expect):
    cfg = tmp_path / "cfg.yaml"
    cfg.write_text(text, encoding="utf-8")
    from navscope.nav.config import load_config

    with pytest.raises(ConfigError, match=expect):
        load_config(cfg, known={"encoder", "vo-interp-dist"}, vo_names={"vo-interp-dist"})
    msg = cli.fails("run", small_clf, "--out", tmp_path / "R", "--solutions", "encoder", "--config", cfg)
    assert str(cfg) in msg


def test_plugin_declared_config_keys_are_checked():
    from navscope.nav.config import load_config

    class P:
        name = "p"
        config_keys = ("window",)

    cfg = load_config({"p": {"window": 3}}, known={"p"}, vo_names=set(), solutions={"p": P()})
    assert cfg.section("p") == {"window": 3}
    with pytest.raises(ConfigError, match=r"p: unknown key 'windwo'; the solution 'p' takes: window"):
        load_config({"p": {"windwo": 3}}, known={"p"}, vo_names=set(), solutions={"p": P()})


def test_eight_byte_mcap_is_corrupt(tmp_path, cli):
    f = tmp_path / "x.mcap"
    f.write_bytes(b"\x89MCAP0\r\n")
    msg = cli.fails("info", f)
    assert f"{f}: corrupt MCAP file" in msg
    assert "corrupt MCAP" in cli.fails("info", f, "--lenient")


def _data_end(data: bytes) -> int:
    """Byte offset of the DataEnd record (opcode 0x0f): the end of an MCAP file's data section."""
    pos = 8
    while pos < len(data):
        op, length = struct.unpack_from("<BQ", data, pos)
        if op == 0x0F:
            return pos
        pos += 9 + length
    raise AssertionError("no DataEnd record")


def test_run_on_an_mcap_cut_at_99_percent(sim_mcap, tmp_path, cli):
    """Cut at 99 %: the summary is lost, every data record is intact: read whole, with or without --lenient."""
    import numpy as np

    data = sim_mcap.read_bytes()
    cut = int(0.99 * len(data))
    assert cut > _data_end(data)
    f = tmp_path / "cut99.mcap"
    f.write_bytes(data[:cut])
    full = load(sim_mcap)
    for extra in ((), ("--lenient",)):
        code, out = cli.run("run", f, "--out", tmp_path / "R", "--solutions", "encoder,ground-truth", *extra)
        assert code == 0, out
        with np.load(tmp_path / "R" / "scans.npz") as z:
            np.testing.assert_array_equal(z["t"], full.scans.t)


def test_run_lenient_on_an_mcap_cut_in_its_data_section(sim_mcap, tmp_path, cli):
    """Cut inside the data section, after the last scan: refused without --lenient, run with it."""
    import numpy as np

    data = sim_mcap.read_bytes()
    f = tmp_path / "cut.mcap"
    f.write_bytes(data[: _data_end(data)])
    full = load(sim_mcap)
    msg = cli.fails("run", f, "--out", tmp_path / "R", "--solutions", "encoder")
    assert str(f) in msg and "--lenient" in msg
    code, out = cli.run("run", f, "--out", tmp_path / "R", "--solutions", "encoder,ground-truth", "--lenient")
    assert code == 0, out
    with np.load(tmp_path / "R" / "scans.npz") as z:
        assert z["t"].size == len(full.scans)  # every scan intact
    assert any("ends without its DataEnd" in w for w in load(f, lenient=True).meta["warnings"])


def test_broken_bag_header_is_corrupt(tmp_path, cli):
    good = write_ros1_bag(tmp_path / "good.bag")
    data = bytearray(good.read_bytes())
    struct.pack_into("<I", data, 13, 0xFFFFFF)  # the bag header record's header length
    bad = tmp_path / "bad.bag"
    bad.write_bytes(bytes(data))
    msg = cli.fails("info", bad)
    assert f"{bad}: corrupt ROS 1 bag" in msg
    data = bytearray(good.read_bytes())
    data[13 + 4 + 4 : 13 + 4 + 7] = b"xx="  # "op=" of the bag header: rosbags fails, the record walk recovers
    bad.write_bytes(bytes(data))
    ds = load(bad)
    assert len(ds.scans) == 5 and any("rosbags could not read this bag" in w for w in ds.meta["warnings"])


# ------------------------------------------------------------------ the same cases on the real logs
@pytest.mark.skipif(not INTEL.exists(), reason=f"real data not available: {INTEL} is absent")
def test_real_intel_log_with_a_nan_odometry_row(tmp_path, cli):
    """The catalogue's case on real data: row 69 of the Intel log's odometry NaN -> named by file and line."""
    with open(INTEL, encoding="latin-1") as fh:
        lines = [next(fh).rstrip("\n") for _ in range(400)]
    i = flaser_index(lines, 69)
    parts = lines[i].split()
    parts[int(parts[1]) + 5] = "nan"  # odom_x
    lines[i] = " ".join(parts)
    bad = write_lines(tmp_path / "intel-head.clf", lines)
    msg = cli.fails("info", bad)
    assert f"{bad}:{i + 1}: FLASER: odom_x is nan" in msg
    ds = load(bad, lenient=True)
    assert len(ds.scans) == sum(1 for ln in lines if ln.startswith("FLASER")) - 1
    assert ds.meta["quirks"]["bad_records"] == 1


@pytest.mark.skipif(not HOKUYO_BAG.exists(), reason=f"real data not available: {HOKUYO_BAG} is absent")
def test_real_bag_with_a_broken_header(tmp_path, cli):
    data = bytearray(HOKUYO_BAG.read_bytes()[:200_000])
    struct.pack_into("<I", data, 13, 0xFFFFFF)
    bad = tmp_path / "hokuyo-broken.bag"
    bad.write_bytes(bytes(data))
    msg = cli.fails("info", bad)
    assert f"{bad}: corrupt ROS 1 bag" in msg


def test_mcap_negative_range_named_but_rep117_readings_taken(small, tmp_path, cli):
    """A finite negative range is refused naming the topic, message and beam; -inf (closer than range_min in
    REP 117), +inf and NaN are readings a LaserScan may hold."""
    import copy

    from navscope.io import save

    ds = copy.deepcopy(small)
    ds.scans.ranges[2, 5] = -np.inf
    ok = save(ds, tmp_path / "ok.mcap")
    assert not load(ok).scans.valid_mask()[2, 5]
    ds.scans.ranges[4, 7] = -0.5
    bad = save(ds, tmp_path / "bad.mcap")
    msg = cli.fails("info", bad)
    assert f"{bad}: topic /scan message 4: range of beam 7 is -0.5" in msg
    assert len(load(bad, lenient=True).scans) == len(ds.scans) - 1
