"""Catalogue, "security" (issue 26, item 2): paths from data are never trusted, a campaign runs only
navscope's own or registered trial functions, the report's embedded data cannot end its script element, and
the live view refuses web pages of other origins."""

from __future__ import annotations

import json
import re
import shutil
import sys
from pathlib import Path

import pytest

from navscope.errors import ConfigError, InputError
from navscope.nav import run_solutions
from navscope.rundir import read_run_json

HERE = Path(__file__).resolve().parents[1]
if str(HERE) not in sys.path:  # the registered test trial functions (tests/navscope_test_trials-0.dist-info)
    sys.path.insert(0, str(HERE))


@pytest.fixture()
def run(small_clf, tmp_path) -> Path:
    return run_solutions(small_clf, tmp_path / "deep" / "er" / "R", solutions="encoder,ground-truth")


def _edit_run_json(run: Path, **changes) -> None:
    doc = json.loads((run / "run.json").read_text())
    doc.update(changes)
    (run / "run.json").write_text(json.dumps(doc))


# ------------------------------------------------------------------ X1: names in run.json are not paths
@pytest.mark.parametrize("name", ["../../../secret/leak", "/tmp/leak", "a/b", "..", ".hidden", "-x", "a\x00b"])
def test_solution_names_from_run_json_are_not_paths(run, tmp_path, cli, name):
    secret = tmp_path / "secret"
    secret.mkdir()
    (secret / "leak.tum").write_text("0 0 0 0 0 0 0 1\n1 1 0 0 0 0 0 1\n")
    (secret / "leak.parquet").write_text("the user's own file")
    shutil.copy(run / "trajectories" / "encoder.tum", run / "trajectories" / "x.tum")
    _edit_run_json(run, solutions=["encoder", name])
    for cmd in (
        ("evaluate", run),
        ("singularities", run),
        ("report", run),
        ("export", run, "--foxglove", tmp_path / "o.mcap"),
    ):
        msg = cli.fails(*cmd)
        assert "run.json" in msg and "not allowed" in msg, msg
    with pytest.raises(InputError, match="not allowed"):
        read_run_json(run)
    assert (secret / "leak.parquet").read_text() == "the user's own file"
    assert sorted(p.name for p in secret.iterdir()) == ["leak.parquet", "leak.tum"]


def test_errors_path_in_evaluation_json_stays_in_the_run(run, tmp_path, cli):
    from navscope.evaluate import evaluate_run
    from navscope.evaluate.schema import read_errors

    evaluate_run(run)
    outside = tmp_path / "outside.parquet"
    shutil.copy(run / "errors" / "encoder.parquet", outside)
    doc = json.loads((run / "evaluation.json").read_text())
    for bad in (str(outside), "../../../../outside.parquet", "errors/../../../../../outside.parquet"):
        doc["solutions"]["encoder"]["errors"] = bad
        with pytest.raises(InputError, match="evaluation.json: solution 'encoder'"):
            read_errors(run, doc)


# ------------------------------------------------------------------ X2: campaign-report and run_dir
def test_campaign_report_refuses_a_run_dir_outside_the_campaign(tmp_path, cli):
    import duckdb

    from navscope.campaign import run_campaign
    from test_campaign import small_spec

    spec = small_spec(tmp_path, trial="test_campaign:workdir_trial", sweep={}, seeds=[1])
    out = tmp_path / "camp"
    run_campaign(spec, out, workers=0)
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "run.json").write_text("{}")
    for bad in (str(victim), "../victim", "runs/../../victim", "runs/x/../../../victim"):
        con = duckdb.connect(str(out / "results.duckdb"))
        con.execute("UPDATE results SET run_dir = ?", [bad])
        con.close()
        msg = cli.fails("campaign-report", out, "--run-reports", "3")
        assert "results.duckdb" in msg and "run_dir" in msg and "refused" in msg, msg
    assert sorted(p.name for p in victim.iterdir()) == ["run.json"]
    assert not (out / "report.html").exists()


# ------------------------------------------------------------------ X3: the report's embedded JSON
PAYLOADS = ["<!--<script>", "</script><script>alert(1)</script>", "a & b <b>", "]]>", "\u2028", "<\\/"]


def test_report_json_escapes_markup_characters():
    from navscope.report.build import render_html

    data = {"meta": {"title": "t"}, "x": PAYLOADS, "nested": {"<!--": "-->"}}
    page = render_html(data)
    m = re.search(r'<script type="application/json" id="navscope-data">(.*?)</script>', page, re.S)
    assert m is not None
    block = m.group(1)
    assert not set("<>&") & set(block), "markup characters inside the data block"
    assert json.loads(block) == data


def test_report_of_a_run_with_markup_in_its_names(small, tmp_path):
    from navscope.io import save
    from navscope.report import build_report

    folder = tmp_path / "<!--<script>"
    folder.mkdir()
    clf = save(small, folder / "a&b<i>.clf")
    run = run_solutions(clf, folder / "</script>R", solutions="encoder,ground-truth")
    page = build_report(run, figures=False).read_text()
    m = re.search(r'<script type="application/json" id="navscope-data">(.*?)</script>', page, re.S)
    assert m is not None
    doc = json.loads(m.group(1))
    assert "a&b<i>.clf" in json.dumps(doc, ensure_ascii=False)
    assert page.count("<script") == page.count("</script>")


# ------------------------------------------------------------------ X4: campaign trial functions
@pytest.mark.parametrize("trial", ["builtins:print", "this:s", "os:system", "navscope.cli:main", "subprocess.run"])
def test_campaign_trial_runs_only_registered_functions(tmp_path, trial):
    from navscope.campaign import load_spec
    from test_campaign import small_spec

    before = set(sys.modules)
    spec = small_spec(tmp_path, trial=trial)
    (tmp_path / "c.yaml").write_text(json.dumps(spec))
    with pytest.raises(ConfigError, match="navscope.trials"):
        load_spec(tmp_path / "c.yaml")
    assert "this" not in set(sys.modules) - before


def test_registered_and_builtin_trials_resolve():
    from navscope.campaign.trial import pipeline_trial, resolve_function

    assert resolve_function("pipeline") is pipeline_trial
    assert resolve_function("navscope.campaign.trial:pipeline_trial") is pipeline_trial
    assert resolve_function("flaky").__name__ == "flaky_trial"  # an entry point of the test package
    assert resolve_function("test_campaign.flaky_trial").__name__ == "flaky_trial"


# ------------------------------------------------------------------ X5: the live view's Origin check
@pytest.mark.parametrize(
    "origin,ok",
    [
        (None, True),
        ("https://app.foxglove.dev", True),
        ("https://studio.foxglove.dev/", True),
        ("null", True),
        ("file://", True),
        ("http://localhost:3000", True),
        ("http://127.0.0.1", True),
        ("http://[::1]:8080", True),
        ("https://evil.example", False),
        ("https://app.foxglove.dev.evil.example", False),
        ("http://localhost.evil.example", False),
        ("http://127.0.0.1.nip.io", False),
        ("http://user@localhost", False),
        ("http://localhost:99999", False),
        ("", False),
    ],
)
def test_origin_rule(origin, ok):
    from navscope.foxglove.origin import origin_allowed

    assert origin_allowed(origin) is ok


def test_view_refuses_other_origins(run):
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    from navscope.foxglove import LiveServer

    protocols = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
    srv = LiveServer(run, port=0, rate=50.0, autostart=False)
    try:
        url = f"ws://127.0.0.1:{srv.port}"
        with pytest.raises(InvalidStatus) as exc:
            connect(url, origin="https://evil.example", subprotocols=protocols, open_timeout=5)
        assert exc.value.response.status_code == 403
        assert srv.gate.refused == 1
        for origin in (None, "https://app.foxglove.dev", "http://localhost:5173"):
            with connect(url, origin=origin, subprotocols=protocols, open_timeout=5) as ws:
                info = json.loads(ws.recv(timeout=5))
                assert info["op"] == "serverInfo"
    finally:
        srv.stop()


def test_view_listens_where_host_says(run):
    from websockets.sync.client import connect

    from navscope.foxglove import LiveServer

    srv = LiveServer(run, host="0.0.0.0", port=0, rate=50.0, autostart=False)
    try:
        with connect(f"ws://127.0.0.1:{srv.port}", subprotocols=["foxglove.sdk.v1"], open_timeout=5) as ws:
            assert json.loads(ws.recv(timeout=5))["op"] == "serverInfo"
    finally:
        srv.stop()
