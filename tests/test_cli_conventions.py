"""The command line behaves like the tools its users know: one name per solution (aliases, "did you mean"),
the same defaults for the same option everywhere, --json for scripts, no output overwritten without --force,
formats from the extension or refused, a relations file that matches nothing is an error that keeps the
earlier result, a campaign folder holds one campaign."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import typer

from navscope.base.names import canonical_solution, canonical_variant
from navscope.errors import ConfigError
from navscope.nav import run_solutions
from navscope.nav.synthetic import room_dataset


def _cli(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "navscope.cli", *args], capture_output=True, text=True, cwd=cwd)


@pytest.fixture(scope="module")
def room_run(tmp_path_factory) -> Path:
    from navscope.evaluate import evaluate_run

    tmp = tmp_path_factory.mktemp("conv")
    run = run_solutions(room_dataset(duration=8.0, seed=2), tmp / "run", solutions="gt,odom,plicp-at")
    evaluate_run(run)
    return Path(run)


# ------------------------------------------------------------------------------------------ names
def test_one_name_per_solution_and_its_aliases(room_run):
    meta = json.loads((room_run / "run.json").read_text())
    assert meta["solutions"] == ["ground-truth", "encoder", "vo-plicp-at"]  # the aliases, written by their names
    known = ["ground-truth", "encoder", "ins", "vo-plicp-at", "vo-nn-at"]
    assert canonical_solution("PLICP_AT", known) == "vo-plicp-at"
    assert canonical_solution("truth", known) == "ground-truth"
    with pytest.raises(ConfigError, match=r"unknown solution 'vo-plcip-at'; did you mean vo-plicp-at\?"):
        canonical_solution("vo-plcip-at", known)
    variants = ["nn-at", "plicp-at", "plicp-dist"]
    assert canonical_variant("vo-plicp-at", variants) == canonical_variant("plicp-at", variants) == "plicp-at"
    with pytest.raises(ConfigError, match="did you mean vo-plicp-at"):
        canonical_variant("plicp-atx", variants)


def test_run_and_analyze_take_the_same_names(room_run, tmp_path):
    a = _cli(
        "analyze", str(room_run), "--at", "103.0", "--solutions", "vo-plicp-at", "--json", "--out", str(tmp_path / "a")
    )
    assert a.returncode == 0, a.stderr
    assert json.loads(a.stdout)["variants"] == ["plicp-at"]
    bad = _cli("analyze", str(room_run), "--at", "103.0", "--variants", "plicp-atx")
    assert bad.returncode == 2 and "did you mean vo-plicp-at" in bad.stderr
    r = _cli("run", "nowhere.mcap", "--out", str(tmp_path / "r"), "--solutions", "vo-plcip-at")
    assert r.returncode == 2  # the dataset is missing; the name is checked by the same function as analyze's


def test_the_same_option_has_the_same_default_in_every_command():
    from navscope.cli import app

    root = typer.main.get_command(app)
    defaults: dict[str, set] = {}

    def walk(cmd, path=()):
        for name, sub in getattr(cmd, "commands", {}).items():
            walk(sub, (*path, name))
        for p in getattr(cmd, "params", []):
            for opt in getattr(p, "opts", []):
                if opt in ("--seed", "--guess", "--duration", "--out", "--relations"):
                    defaults.setdefault(opt, set()).add((repr(p.default), " ".join(path)))

    walk(root)
    for opt in ("--seed", "--guess"):
        values = {d for d, _ in defaults[opt]}
        assert len(values) == 1, f"{opt}: {sorted(defaults[opt])}"
    assert {c for _, c in defaults["--seed"]} >= {"simulate", "demo", "world generate"}
    help_text = subprocess.run(
        [sys.executable, "-m", "navscope.cli", "run", "--help"], capture_output=True, text=True, env={"COLUMNS": "200"}
    ).stdout
    assert "<list" not in help_text and "NAME=FILE" in help_text and "--topic" in help_text


# ------------------------------------------------------------------------------------------ --json
def test_json_on_the_commands_that_print_results(room_run):
    ev = _cli("evaluate", str(room_run), "--json")
    assert ev.returncode == 0, ev.stderr
    doc = json.loads(ev.stdout)
    assert set(doc["solutions"]) == {"encoder", "vo-plicp-at"} and doc["solutions"]["encoder"]["ate_m"]["rmse"] > 0
    sg = _cli("singularities", str(room_run), "--json", "--no-figures")
    assert sg.returncode == 0, sg.stderr
    assert "incidents" in json.loads(sg.stdout)


# ------------------------------------------------------------------------------------------ outputs
def test_outputs_are_not_overwritten_without_force(room_run, tmp_path):
    w = tmp_path / "w.yaml"
    w.write_text("mine\n")
    r = _cli("world", "generate", "--kind", "maze", "--out", str(w))
    assert r.returncode == 2 and "exists already" in r.stderr and "--force" in r.stderr
    assert w.read_text() == "mine\n"
    assert _cli("world", "generate", "--kind", "maze", "--out", str(w), "--force").returncode == 0
    assert w.read_text() != "mine\n"
    d = tmp_path / "d.mcap"
    d.write_bytes(b"keep")
    r = _cli("simulate", "--world", "box-room", "--duration", "1", "--out", str(d))
    assert r.returncode == 2 and d.read_bytes() == b"keep"
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    r = _cli("run", str(d), "--out", str(mine))  # a folder that is not a run directory is never replaced
    assert r.returncode == 2 and "not a navscope run" in r.stderr and (mine / "notes.txt").read_text() == "keep"


def test_the_output_format_follows_the_extension_or_is_refused(tmp_path):
    r = _cli("simulate", "--world", "box-room", "--duration", "1", "--out", str(tmp_path / "x.bag"))
    assert r.returncode == 2 and "ROS 1 bag" in r.stderr and not (tmp_path / "x.bag").exists()
    r = _cli("simulate", "--world", "box-room", "--duration", "1", "--out", str(tmp_path / "x.weird"))
    assert r.returncode == 2 and "unknown output format" in r.stderr


def test_relations_that_match_nothing_are_an_error_that_keeps_the_evaluation(room_run, tmp_path):
    before = (room_run / "evaluation.json").read_bytes()
    rel = tmp_path / "other.relations"
    rel.write_text("5000.0 5001.0 0.1 0 0 0 0 0\n5001.0 5002.0 0.1 0 0 0 0 0\n")
    r = _cli("evaluate", str(room_run), "--relations", str(rel))
    assert r.returncode == 2 and "none of its 2 relations matched" in r.stderr
    assert (room_run / "evaluation.json").read_bytes() == before


def test_a_campaign_folder_holds_one_campaign(tmp_path):
    from navscope.campaign import run_campaign
    from test_campaign import small_spec

    spec = small_spec(tmp_path, trial="test_campaign:workdir_trial", sweep={}, seeds=[1])
    run_campaign(spec, tmp_path / "out", workers=0)
    other = dict(spec, duration=5.0)
    with pytest.raises(ConfigError, match=r"holds the results of another campaign \(duration: 3\.0 there, 5\.0 here"):
        run_campaign(other, tmp_path / "out", workers=0)
    more = run_campaign(dict(spec, seeds=[1, 2]), tmp_path / "out", workers=0)  # an extension resumes it
    assert more.run == 1 and more.skipped == 1
