"""Catalogue, "data lost": nothing already written is lost when a later step fails (issue 15, items 1 and 2)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from faultkit import clf_lines, flaser_index

from navscope.base.atomic import atomic_dir, atomic_path, write_text
from navscope.errors import InputError, NavscopeError
from navscope.io import convert, load
from navscope.nav import run_solutions
from navscope.nav.solutions import register_solution, unregister_solution
from navscope.rundir import read_run_json


def _nan_odometry_copy(src: Path, dst: Path) -> Path:
    lines = clf_lines(src)
    i = flaser_index(lines, 5)
    parts = lines[i].split()
    n = int(parts[1])
    parts[n + 5] = "nan"  # odom_x of the sixth scan
    lines[i] = " ".join(parts)
    dst.write_text("\n".join(lines) + "\n", encoding="latin-1")
    return dst


def test_failing_rerun_keeps_the_previous_run(small_clf, tmp_path, cli):
    """Item 1: `run bad.clf --out R` after a good run into R fails and leaves R a complete run."""
    out = tmp_path / "R"
    run_solutions(small_clf, out, solutions="encoder,ground-truth")
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    bad = _nan_odometry_copy(small_clf, tmp_path / "bad.clf")
    msg = cli.fails("run", bad, "--out", out, "--solutions", "encoder")
    assert "bad.clf:" in msg and "odom_x is nan" in msg
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before
    assert read_run_json(out)["solutions"] == ["encoder", "ground-truth"]
    code, _ = cli.run("evaluate", out)
    assert code == 0


class _Boom:
    """A solution that fails after the others have written their trajectories (a plug-in of the older,
    two-argument form)."""

    name = "boom-after-encoder"

    def applies(self, dataset):
        return True

    def run(self, dataset, config):
        raise RuntimeError("disk on fire")


def test_run_failing_midway_leaves_no_partial_run(small_clf, tmp_path):
    """Every solution failing after the run wrote its scans: the earlier run is whole, no staging folder is left;
    a solution failing beside others fails alone (run.json says so) and the run is written with the others."""
    out = tmp_path / "R"
    run_solutions(small_clf, out, solutions="ground-truth")
    (out / "notes.txt").write_text("mine")  # a file of the user's own is kept
    register_solution(_Boom())
    try:
        with pytest.raises(NavscopeError, match="disk on fire"):
            run_solutions(small_clf, out, solutions="boom-after-encoder")
        assert read_run_json(out)["solutions"] == ["ground-truth"]
        assert not (out / "trajectories" / "encoder.tum").exists()
        assert (out / "notes.txt").read_text() == "mine"
        assert sorted(p.name for p in tmp_path.iterdir()) == ["R"]
        run_solutions(small_clf, out, solutions="encoder,boom-after-encoder")
    finally:
        unregister_solution("boom-after-encoder")
    meta = read_run_json(out)
    assert meta["solutions"] == ["encoder"]
    assert meta["solution_status"]["boom-after-encoder"] == {"status": "failed", "error": "RuntimeError: disk on fire"}
    # the run replaced the earlier one (its stale files go), and kept the user's file
    assert sorted(p.name for p in (out / "trajectories").iterdir()) == ["encoder.tum"]
    assert (out / "notes.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["R"]


def test_convert_refuses_to_overwrite_its_input(small_clf, tmp_path, cli):
    """Item 2: `convert in.clf in.clf` is refused and the input stays byte for byte."""
    src = tmp_path / "in.clf"
    src.write_bytes(small_clf.read_bytes())
    before = src.read_bytes()
    msg = cli.fails("convert", src, src)
    assert "the output is the input" in msg
    with pytest.raises(InputError, match="is the input"):
        convert(src, tmp_path / "." / "in.clf")
    os.symlink(src, tmp_path / "link.clf")
    with pytest.raises(InputError, match="is the input"):
        convert(src, tmp_path / "link.clf")
    assert src.read_bytes() == before


def test_convert_refuses_a_destination_inside_its_input_bag(small, tmp_path):
    bag = tmp_path / "bag"
    convert_src = tmp_path / "s.mcap"
    from navscope.io import save

    save(small, convert_src)
    convert(convert_src, bag)
    with pytest.raises(InputError, match="inside the input"):
        convert(bag, bag / "x.mcap")
    assert load(bag).scans is not None


def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path):
    """The one atomic writer: a failure half way leaves the old content and no temporary behind."""
    target = tmp_path / "x.json"
    write_text(target, "old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]
    with pytest.raises(RuntimeError), atomic_dir(tmp_path / "bag", keep_name=True) as d:
        (d / "f").write_text("x")
        raise RuntimeError("interrupted")
    assert [p.name for p in tmp_path.iterdir()] == ["x.json"]


def test_dataset_writers_replace_atomically(small, tmp_path):
    """A writer that fails (here: stamps that cannot be written) leaves the earlier file as it was."""
    from navscope.io import save

    for name in ("d.mcap", "d.clf"):
        good = save(small, tmp_path / name)
        before = good.read_bytes()
        broken = synthetic_dataset_with_nan_stamp(small)
        with pytest.raises((InputError, ValueError)):
            save(broken, good)
        assert good.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.clf", "d.mcap"]


def synthetic_dataset_with_nan_stamp(ds):
    import copy

    bad = copy.deepcopy(ds)
    bad.scans.t = bad.scans.t.copy()
    bad.scans.t[3] = np.nan
    return bad
