"""Catalogue, "silently wrong" and "unclear" of the second campaign (issue 26, item 1): inputs that were taken
with a wrong meaning, or refused with a traceback, now give a clear error naming the file, the line or
record and the field (S5-S7, S10-S16, S18, U1, U3, U8, U10)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from navscope.errors import ConfigError, InputError
from navscope.io import load, save
from navscope.sim import parse_world, world_text

WORLD = """\
name: t
walls:
  - [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]]
route:
  start: [1.0, 1.0, 0.0]
  waypoints: [[5.0, 1.0]]
  speed: 0.5
"""


# ------------------------------------------------------------------ S11, S12, S5: world files
@pytest.mark.parametrize(
    "extra,what",
    [
        ("friction: true\n", "friction: expected a number, got the boolean True"),
        ("obstacles:\n  - box: {center: [3, true], size: [0.5, 0.5]}\n", "expected numbers, got a boolean"),
        (
            "movers:\n  - cylinder: {radius: 0.3, size: [1, 1]}\n    path: [[3, 2], [4, 2]]\n    speed: 0.3\n",
            "a cylinder mover has a 'radius', not a 'size'",
        ),
        (
            "movers:\n  - box: {size: [0.5, 0.5], radius: 1}\n    path: [[3, 2], [4, 2]]\n    speed: 0.3\n",
            "a box mover has a 'size' [sx, sy], not a 'radius'",
        ),
        (
            "movers:\n  - box: {size: [0.5, 0.5], height: 0}\n    path: [[3, 2], [4, 2]]\n    speed: 0.3\n",
            "height must be in (0, 10] m",
        ),
        (
            "movers:\n  - cylinder: {radius: 1.5}\n    path: [[1.5, 1.2], [4, 2]]\n    speed: 0.3\n",
            "movers[0]: starts at (1.5, 1.2) on the robot",
        ),
    ],
)
def test_world_values_of_the_wrong_kind_are_refused(extra, what):
    with pytest.raises(ConfigError) as exc:
        parse_world(WORLD + extra, origin="w.yaml")
    assert "w.yaml" in str(exc.value) and what in str(exc.value), str(exc.value)


def test_a_fault_after_the_simulated_duration_is_said(tmp_path):
    """An excerpt of a world (a short --duration) is valid, but that its fault does not happen is said: in the
    dataset's warnings (a file keeps them as its source_warnings) and in the run made of it."""
    from navscope.nav import run_solutions
    from navscope.rundir import read_run_json
    from navscope.sim import simulate, simulate_to_file

    w = WORLD + "faults:\n  - {sensor: laser, at: 30.0, kind: dropout, duration: 1.0}\n"
    ds = simulate(w, seed=0, duration=2.0)
    assert any("faults[0] at 30 s is after the simulated 2 s" in x for x in ds.meta["warnings"])
    run = run_solutions(ds, tmp_path / "R", solutions="encoder")
    assert any("faults[0] at 30 s" in x for x in read_run_json(run)["warnings"])
    f = simulate_to_file(w, seed=0, duration=2.0, out=tmp_path / "x.mcap")
    assert any("faults[0] at 30 s" in x for x in load(f).meta["source_warnings"])  # the file keeps it


def test_the_simulated_duration_is_bounded(cli, tmp_path):
    from navscope.sim.engine import MAX_DURATION_S

    msg = cli.fails("simulate", "--world", "box-room", "--duration", "1e7", "--out", tmp_path / "x.mcap")
    assert f"1e+07 s is longer than one simulation may record ({MAX_DURATION_S:g} s" in msg
    assert not (tmp_path / "x.mcap").exists()


# ------------------------------------------------------------------ S13: overrides
def test_a_laser_noise_that_leaves_no_valid_range_is_refused(cli, tmp_path):
    msg = cli.fails("simulate", "--world", "box-room", "--set", "laser.noise=1e9", "--out", tmp_path / "x.mcap")
    assert "laser.noise must be in [0, 1] m" in msg


# ------------------------------------------------------------------ S10, U10: campaigns
@pytest.mark.parametrize(
    "extra,what",
    [
        ("thresholds: {ate_m.rmse: .nan}\n", "is not a finite number"),
        ("duration: 1.0e+9\n", "longer than one simulation may record"),
        ("seeds: [-1]\n", "seeds must be whole numbers >= 0"),
        ("seeds: [1, 1]\n", "seeds repeat"),
    ],
)
def test_campaign_values_every_trial_would_fail_on_are_refused_up_front(tmp_path, extra, what):
    from navscope.campaign import load_spec

    base = {"worlds": ["box-room"], "seeds": [1], "duration": 2.0, "solutions": ["encoder"], "metrics": ["ate_m.rmse"]}
    doc = yaml.safe_load(extra)
    c = tmp_path / "c.yaml"
    c.write_text(yaml.safe_dump({**base, **doc}))
    with pytest.raises(ConfigError, match="c.yaml") as exc:
        load_spec(c)
    assert what in str(exc.value)


# ------------------------------------------------------------------ U1: a damaged results database
def test_a_truncated_results_database_is_a_clear_error(tmp_path, cli):
    from navscope.campaign import run_campaign

    tests = Path(__file__).resolve().parents[1]
    if str(tests) not in sys.path:
        sys.path.insert(0, str(tests))
    from test_campaign import small_spec

    spec = small_spec(tmp_path, trial="test_campaign:workdir_trial", sweep={}, seeds=[1])
    out = tmp_path / "camp"
    run_campaign(spec, out, workers=0)
    db = out / "results.duckdb"
    data = db.read_bytes()
    for n in (100, len(data) // 2):
        cut = tmp_path / f"cut{n}"
        cut.mkdir()
        (cut / "results.duckdb").write_bytes(data[:n])
        msg = cli.fails("campaign-report", cut)
        assert str(cut / "results.duckdb") in msg and ("damaged or cut short" in msg or "cannot open" in msg), msg


# ------------------------------------------------------------------ S6, S7: specs and analyze
def test_spec_values_of_the_wrong_kind_are_refused(tmp_path):
    from navscope.run.spec import load_spec

    for bad, what in [
        ("present: maybe", "'present' must be true or false"),
        ("min_count: -1", "'min_count' must be a whole number >= 0"),
        ("min_severity: .nan", "'min_severity' must be a number"),
        ("solution: 3", "'solution' must be a name"),
    ]:
        s = tmp_path / "s.yaml"
        s.write_text(f"world: box-room\nexpect:\n  - {{cause: wall-contact, {bad}}}\n")
        with pytest.raises(ConfigError, match="s.yaml") as exc:
            load_spec(s)
        assert what in str(exc.value), str(exc.value)


def test_a_solution_pattern_matching_no_solution_fails_the_expectation():
    from navscope.run.spec import check_expectation

    ok, found = check_expectation({"solution": "vo-nosuch*", "present": False}, [], ["encoder", "vo-nn-at"])
    assert not ok and "matches none of the run's solutions" in found
    assert check_expectation({"solution": "vo-*", "present": False}, [], ["encoder", "vo-nn-at"])[0]


def test_analyze_refuses_an_unknown_variant(small_clf, cli, tmp_path):
    msg = cli.fails("analyze", small_clf, "--variants", "foo", "--out", tmp_path / "a")
    assert "unknown VO variant" in msg and "'foo'" in msg


# ------------------------------------------------------------------ S14: CARMEN coordinates
def test_carmen_coordinates_a_float_cannot_resolve_are_refused(small_clf, tmp_path):
    lines = small_clf.read_text(encoding="latin-1").splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("ODOM"))
    parts = lines[i].split()
    parts[1] = "1e15"
    lines[i] = " ".join(parts)
    bad = tmp_path / "big.clf"
    bad.write_text("\n".join(lines) + "\n", encoding="latin-1")
    with pytest.raises(InputError, match=rf"big.clf:{i + 1}: ODOM: x is 1e\+15, beyond \+-1e\+07"):
        load(bad)


# ------------------------------------------------------------------ S15: no ROS 1 bag is written
def test_convert_to_a_bag_name_is_refused(small_clf, tmp_path, cli):
    msg = cli.fails("convert", small_clf, tmp_path / "x.bag")
    assert "does not write" in msg and not (tmp_path / "x.bag").exists()


# ------------------------------------------------------------------ S16, U8: events
@pytest.mark.parametrize(
    "change,what",
    [({"t_end_s": 0.5}, "before it starts"), ({"t_start_s": float("nan")}, "times must be finite")],
)
def test_an_event_that_ends_before_it_starts_is_refused(small, tmp_path, change, what):
    f = save(small, tmp_path / "s.mcap")
    ds = load(f)
    assert ds.events, "the synthetic dataset has events"
    run_dir = tmp_path / "R"
    from navscope.nav import run_solutions

    run_solutions(f, run_dir, solutions="encoder")
    doc = json.loads((run_dir / "run.json").read_text())
    doc["events"][0].update({"t_start_s": 1.0, **change})
    (run_dir / "run.json").write_text(json.dumps(doc))
    from navscope.rundir import load_run

    with pytest.raises(InputError, match=r"run.json: events\[0\] is malformed") as exc:
        load_run(run_dir)
    assert what in str(exc.value)


# ------------------------------------------------------------------ S18: TUM with zero quaternions
def test_a_tum_pose_without_orientation_is_refused(tmp_path, small_clf):
    from navscope.trajectory import TrajectoryFormatError, read_tum

    p = tmp_path / "x.tum"
    p.write_text("# t x y z qx qy qz qw\n0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 0\n")
    with pytest.raises(TrajectoryFormatError, match=r"x.tum:3: qx qy qz qw are all zero"):
        read_tum(p)


# ------------------------------------------------------------------ U3: operating-system errors name the path
def test_a_full_disk_names_the_file_being_written(full_disk):
    from navscope.base.atomic import write_text
    from navscope.rundir import savez

    mnt = full_disk("4k")
    with pytest.raises(OSError) as exc:
        write_text(mnt / "big.json", "x" * 100_000)
    assert exc.value.filename == str(mnt / "big.json")
    with pytest.raises(OSError) as exc:
        savez(mnt / "a.npz", a=np.random.default_rng(0).random(100_000))
    assert exc.value.filename == str(mnt / "a.npz")
    assert list(mnt.iterdir()) == []


def test_world_text_round_trips_through_the_safe_reader():
    """The built-in worlds read through the safe YAML reader as before (no duplicate key among them)."""
    from navscope.sim import BUILTIN_WORLDS

    for name in BUILTIN_WORLDS:
        parse_world(world_text(name), origin=name)


# ------------------------------------------------------------------ U4: deeply nested JSON
def test_deeply_nested_json_is_a_clear_error(small_clf, tmp_path, cli):
    from navscope.nav import run_solutions

    run = run_solutions(small_clf, tmp_path / "R", solutions="encoder")
    doc = json.loads((run / "run.json").read_text())
    for depth in (150, 5000):
        text = json.dumps(doc)[:-1] + ', "junk": ' + "[" * depth + "]" * depth + "}"
        (run / "run.json").write_text(text)
        msg = cli.fails("evaluate", run)
        assert "run.json" in msg and "nested deeper than 100 levels" in msg


# ------------------------------------------------------------------ U9: names MuJoCo would refuse
def test_a_world_name_with_control_characters_is_refused():
    with pytest.raises(ConfigError, match="name: must be 1 to 200 printable characters"):
        parse_world(WORLD.replace("name: t", 'name: "a\\x07b"'), origin="w.yaml")


# ------------------------------------------------------------------ U5-U7: malformed dataset metadata
@pytest.mark.parametrize(
    "key,value,what",
    [
        ("seed", "abc", "metadata 'seed' must be a whole number >= 0"),
        ("seed", -1, "metadata 'seed' must be a whole number >= 0"),
        ("models", 5, "metadata 'models' must map each sensor"),
        ("models", {"laser": 3}, "metadata 'models' must map each sensor"),
        ("world", 5, "metadata 'world' must be text"),
    ],
)
def test_malformed_dataset_metadata_is_refused_at_the_reader(small, tmp_path, key, value, what):
    import copy

    from navscope.nav import run_solutions

    ds = copy.copy(small)
    ds.meta = {**small.meta, key: value}
    with pytest.raises(InputError, match=what):
        run_solutions(ds, tmp_path / "R", solutions="encoder")
    with pytest.raises(InputError, match=what):
        save(ds, tmp_path / "x.clf")
    # a file whose metadata says so: the reader names the file
    ok = save(small, tmp_path / "ok.mcap")
    import navscope.io as io_api

    real = io_api.check_meta
    io_api.check_meta = lambda meta, source: None  # save's check skipped: the bad metadata as another tool writes it
    try:
        bad = save(ds, tmp_path / "bad.mcap")
    finally:
        io_api.check_meta = real
    with pytest.raises(InputError, match=what) as exc:
        load(bad)
    assert str(bad) in str(exc.value)
    assert load(ok).meta.get("seed") == small.meta.get("seed")


# ------------------------------------------------------------------ S8: a VO whose matches all failed
def test_a_vo_whose_matches_all_failed_is_marked_failed(small, tmp_path):
    import copy

    from navscope.nav import run_solutions
    from navscope.rundir import read_run_json

    ds = copy.deepcopy(small)
    ds.scans.ranges[:] = np.random.default_rng(0).uniform(0.5, 8.0, ds.scans.ranges.shape)  # nothing to match
    run = run_solutions(ds, tmp_path / "R", solutions="encoder,vo-nn-at", config={"vo-nn-at": {"max_iterations": 1}})
    doc = read_run_json(run)
    assert doc["solution_meta"]["vo-nn-at"]["status"] == "failed"
    assert any("vo-nn-at: all 29 scan matches failed" in w for w in doc["warnings"])
    assert "status" not in doc["solution_meta"]["encoder"]


# ------------------------------------------------------------------ S4: a relations tolerance that matches anything
def test_a_relations_tolerance_wider_than_a_scan_period_is_refused(small_clf, tmp_path):
    from typer.testing import CliRunner

    from navscope.cli import app
    from navscope.nav import run_solutions

    run = run_solutions(small_clf, tmp_path / "R", solutions="encoder")
    rel = tmp_path / "r.relations"
    rel.write_text("0.0 0.1 0 0 0 0 0 0\n")
    res = CliRunner().invoke(app, ["evaluate", str(run), "--relations", str(rel), "--relations-tol", "1e9"])
    assert res.exit_code == 2 and "--relations-tol" in res.output and "0.1" in res.output
