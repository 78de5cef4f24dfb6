"""The one road through the pipeline: stages in order, stopped where asked, each reading what the one before wrote."""

from __future__ import annotations

import json

import pytest

from navscope.errors import ConfigError
from navscope.nav.synthetic import room_dataset
from navscope.run.pipeline import STAGES, run_pipeline
from navscope.singularity.records import read_singularities


@pytest.fixture(scope="module")
def room():
    return room_dataset(duration=8.0)


def test_the_road_runs_every_stage_in_order(room, tmp_path):
    seen: list[tuple[str, int, int]] = []
    res = run_pipeline(
        room,
        tmp_path / "run",
        solutions=["ground-truth", "encoder", "vo-plicp-at"],
        on_stage=lambda s, i, n: seen.append((s, i, n)),
    )
    assert [s for s, _, _ in seen] == list(STAGES)
    assert [(i, n) for _, i, n in seen] == [(k + 1, len(STAGES)) for k in range(len(STAGES))]
    assert list(res.timings) == list(STAGES) and all(v >= 0 for v in res.timings.values())
    run = res.run_dir
    assert json.loads((run / "evaluation.json").read_text())["reference"] == "ground-truth"
    assert res.evaluation is not None and set(res.evaluation["solutions"]) >= {"encoder", "vo-plicp-at"}
    assert res.singularities == read_singularities(run)  # the document written, in memory as on disk
    names = {p.name for p in res.figures}
    assert {"maps.png", "errors.png", "trajectories.png"} <= names
    assert all(p.parent == run / "figures" and p.is_file() for p in res.figures)
    assert res.report == run / "report.html" and res.report.is_file()


def test_the_road_stops_where_asked(room, tmp_path):
    res = run_pipeline(room, tmp_path / "run", solutions=["ground-truth", "encoder"], until="evaluate")
    assert list(res.timings) == ["run", "evaluate"]
    assert (res.run_dir / "evaluation.json").is_file()
    assert not (res.run_dir / "singularities.json").exists() and not (res.run_dir / "report.html").exists()
    assert res.singularities is None and res.figures == [] and res.report is None


def test_an_unknown_stage_is_refused_before_anything_runs(room, tmp_path):
    with pytest.raises(ConfigError, match="until='reprot'.*run, evaluate, singularities, figures, report"):
        run_pipeline(room, tmp_path / "run", until="reprot")
    assert not (tmp_path / "run").exists()
