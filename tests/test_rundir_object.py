"""The one run object (docs/architecture.md 1.4, 3.4): ``navscope.rundir.RunDir`` knows the layout and its format
version, reads each artifact once and hands it from stage to stage; no stage runs an earlier one."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

import navscope.rundir as rundir
from navscope.errors import InputError
from navscope.evaluate import evaluate_run, schema
from navscope.io.synthetic import synthetic_dataset
from navscope.nav import run_solutions
from navscope.report import collect_report_data
from navscope.rundir import RUN_FORMAT_VERSION, RunDir, load_run, register_reader
from navscope.singularity import detect_run
from navscope.singularity.analyze import analyze
from navscope.viz.singularities import make_singularity_figures


@pytest.fixture(scope="module")
def dataset():
    return synthetic_dataset(n_scans=40, n_beams=90, seed=3)


@pytest.fixture
def run(dataset, tmp_path) -> Path:
    return Path(run_solutions(dataset, tmp_path / "RUN", solutions="ground-truth,encoder,vo-plicp-at"))


def test_run_json_carries_the_format_version_first(run):
    doc = json.loads((run / rundir.RUN_JSON).read_text())
    assert next(iter(doc)) == "format_version" and doc["format_version"] == RUN_FORMAT_VERSION
    assert RunDir(run).run["format_version"] == RUN_FORMAT_VERSION


@pytest.mark.parametrize("version", [None, 0, "1"])
def test_a_run_without_the_version_or_of_an_older_one_is_refused_with_the_command(run, version):
    doc = json.loads((run / rundir.RUN_JSON).read_text())
    doc.pop("format_version")
    if version is not None:
        doc["format_version"] = version
    doc["dataset"] = "ds.mcap"
    (run / rundir.RUN_JSON).write_text(json.dumps(doc))
    with pytest.raises(
        InputError, match=rf"run\.json: a run of an older navscope .*`navscope run ds\.mcap --out {run}`"
    ):
        _ = RunDir(run).run
    with pytest.raises(InputError, match=r"older navscope"):
        evaluate_run(run)  # every stage refuses it alike


def test_a_run_of_a_newer_layout_is_refused(run):
    doc = json.loads((run / rundir.RUN_JSON).read_text())
    doc["format_version"] = RUN_FORMAT_VERSION + 1
    (run / rundir.RUN_JSON).write_text(json.dumps(doc))
    with pytest.raises(InputError, match=rf"a run of a newer navscope \(run format {RUN_FORMAT_VERSION + 1}"):
        load_run(run)


def test_the_layout_is_named_once(run):
    rd = RunDir(run)
    assert rd.run_json_path == run / "run.json"
    assert rd.trajectory_path("encoder") == run / "trajectories" / "encoder.tum"
    assert rd.diagnostics_path("vo-plicp-at") == run / "diagnostics" / "vo-plicp-at.parquet"
    assert rd.evaluation_path == run / "evaluation.json" and rd.singularities_path == run / "singularities.json"
    assert rd.errors_path("encoder") == run / RunDir.errors_entry("encoder")
    assert {rd.figures_dir.name, rd.reference_dir.name, rd.analysis_dir.name} == {"figures", "reference", "analysis"}
    assert RunDir.of(rd) is rd and Path(rd) == run
    with pytest.raises(ValueError, match="unknown run artifact"):
        register_reader("nonsense", lambda rd: None)


def test_each_artifact_is_read_once_and_what_a_stage_writes_is_handed_on(run, monkeypatch):
    reads: dict[str, int] = {}
    real_tum, real_json, real_table = rundir.read_tum, rundir.read_run_json, rundir.read_table

    def count(key, fn):
        def wrapped(*a, **k):
            reads[key] = reads.get(key, 0) + 1
            return fn(*a, **k)

        return wrapped

    monkeypatch.setattr(rundir, "read_tum", count("tum", real_tum))
    monkeypatch.setattr(rundir, "read_run_json", count("run.json", real_json))
    monkeypatch.setattr(rundir, "read_table", count("table", real_table))
    monkeypatch.setattr(schema, "read_table", count("table", real_table))  # the evaluate stage's own reader
    rd = RunDir(run)
    evaluation = evaluate_run(rd)
    assert rd.evaluation is evaluation  # handed over, not read back
    detect_run(rd, score=True)
    data = collect_report_data(rd)
    assert data["solutions"]
    assert reads["run.json"] == 1 and reads["tum"] == 3  # run.json once, each trajectory once
    # diagnostics and iterations of the VO, the two error series: each table once
    assert reads["table"] == 1 + 1 + 2
    rd.forget()
    assert rd.run["solutions"] and reads["run.json"] == 2  # forget() reads again


def test_detect_run_runs_no_evaluation(run):
    detect_run(run)
    rd = RunDir(run)
    assert rd.singularities is not None and not rd.evaluation_path.exists()


def test_navscope_singularities_evaluates_a_ground_truth_run_first_and_says_so(run):
    from navscope.cli import app

    res = CliRunner().invoke(app, ["singularities", str(run), "--no-figures"])
    assert res.exit_code == 0, res.output
    assert "no evaluation: evaluating it first" in " ".join(res.output.split())
    assert RunDir(run).evaluation is not None and RunDir(run).singularities is not None


def test_figures_and_analyze_refuse_a_run_without_singularities(run):
    with pytest.raises(InputError, match=r"singularities\.json: missing; identify the singularities first"):
        make_singularity_figures(run)
    with pytest.raises(InputError, match=r"singularities\.json: missing; .*`navscope singularities "):
        analyze(run)
    assert not RunDir(run).singularities_path.exists()  # neither ran the detectors itself
