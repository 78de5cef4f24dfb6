"""The shipped test specifications hold, and ``navscope test`` reports pass/fail with its exit code."""

from __future__ import annotations

import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest

from navscope.errors import ConfigError
from navscope.run.spec import check_expectation, load_spec, run_spec

SPECS = sorted(p.name for p in resources.files("navscope.run").joinpath("specs").iterdir() if p.name.endswith(".yaml"))


def _spec_path(name: str) -> Path:
    return Path(str(resources.files("navscope.run").joinpath("specs", name)))


def test_specs_shipped_for_the_builtin_worlds():
    from navscope.sim import BUILTIN_WORLDS

    worlds = {load_spec(_spec_path(n))[0]["world"] for n in SPECS}
    assert set(BUILTIN_WORLDS) <= worlds


@pytest.mark.parametrize("name", SPECS)
def test_shipped_spec_holds(name, tmp_path):
    outcome = run_spec(_spec_path(name), out=tmp_path)
    assert outcome.ok is True, [r for r in outcome.rows if not r[2]]
    assert outcome.rows and all(r[2] for r in outcome.rows)
    assert list(tmp_path.glob("*/singularities.json"))


def test_cli_test_exit_codes(tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text(
        "world: box-room\nseed: 0\nduration: 8\nsolutions: [ground-truth, encoder, vo-interp-at]\n"
        "expect:\n  - {solution: vo-interp-at, cause: degenerate-geometry, present: false}\n"
    )
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "world: box-room\nseed: 0\nduration: 8\nsolutions: [ground-truth, encoder, vo-interp-at]\n"
        "expect:\n  - {description: a wall contact that never happens, solution: encoder, cause: wall-contact}\n"
    )
    r = subprocess.run([sys.executable, "-m", "navscope.cli", "test", str(good)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "pass" in r.stdout
    r = subprocess.run([sys.executable, "-m", "navscope.cli", "test", str(bad)], capture_output=True, text=True)
    assert r.returncode == 1 and "FAIL" in r.stdout and "a wall contact that never happens" in r.stdout
    broken = tmp_path / "broken.yaml"
    broken.write_text("world: box-room\nexpect:\n  - {solution: encoder, cause: hit-by-a-bus}\n")
    r = subprocess.run([sys.executable, "-m", "navscope.cli", "test", str(broken)], capture_output=True, text=True)
    assert r.returncode == 2 and "hit-by-a-bus" in r.stderr and "broken.yaml" in r.stderr


def test_bad_specs_are_named(tmp_path):
    p = tmp_path / "s.yaml"
    for text, words in [
        ("world: box-room\n", "expect"),
        ("expect: [{cause: wheel-slip}]\n", "'world' is required"),
        ("world: box-room\nexpect: [{cause: wheel-slip, colour: red}]\n", "colour"),
        ("world: box-room\nexpect: [{between: [1]}]\n", "between"),
        ("world: [unclosed\n", "not valid YAML"),
    ]:
        p.write_text(text)
        with pytest.raises(ConfigError, match=words):
            load_spec(p)


def test_check_expectation_filters():
    from navscope.singularity.records import Singularity

    evs = [
        Singularity(
            id="S001",
            solution="vo-interp-at",
            t_start_s=5.0,
            t_end_s=9.0,
            t_peak_s=7.0,
            pose=None,
            cause="degenerate-geometry",
            detectors=("meta-data",),
            indicators=("degenerate-geometry",),
            severity=3.0,
            details={"axis": "x"},
        )
    ]
    assert check_expectation({"solution": "vo-*", "cause": "degenerate-geometry", "axis": "x"}, evs)[0]
    assert not check_expectation({"solution": "vo-*", "cause": "degenerate-geometry", "axis": "y"}, evs)[0]
    assert not check_expectation({"solution": "vo-interp-at", "between": [10, 20]}, evs)[0]
    assert not check_expectation({"solution": "*", "detector": "ground-truth"}, evs)[0]
    assert check_expectation({"solution": "encoder", "present": False}, evs)[0]
    assert not check_expectation({"solution": "*", "min_severity": 4}, evs)[0]
    assert not check_expectation({"solution": "*", "max_count": 0}, evs)[0]
