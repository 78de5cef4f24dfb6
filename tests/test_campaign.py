"""Campaigns: the campaign file, expansion into trials, the engine (serial, local cluster, external scheduler),
the results database (failed trials, resume after a kill) and the campaign report."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import duckdb
import pytest

from navscope.campaign import expand, load_spec, run_campaign
from navscope.campaign.report import build_campaign_report
from navscope.errors import ConfigError

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:  # the trial functions below are found by name (test_campaign:...) in the workers
    sys.path.insert(0, str(HERE))
VENV_BIN = Path(sys.executable).parent
LOG_ENV = "NAVSCOPE_TEST_TRIAL_LOG"

WORLD = """\
name: tiny-room
walls:
  - [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]]
  - [[2.5, 1.5], [3.0, 1.5], [3.0, 2.0], [2.5, 2.0], [2.5, 1.5]]
route:
  start: [1.0, 1.0, 0.0]
  waypoints: [[5.0, 1.0], [5.0, 3.0]]
  speed: 0.5
"""

# ----------------------------------------------------------------------------------- trial functions (by name)


def flaky_trial(trial, workdir):
    """Raises for laser.noise == 0.02; otherwise a result that depends on the trial's values."""
    time.sleep(0.05)
    if trial.params.get("laser.noise") == 0.02:
        raise RuntimeError(f"laser too noisy for seed {trial.seed}")
    return [{"solution": s, "metrics": {"ate_m.rmse": trial.seed + 0.5 * i}} for i, s in enumerate(trial.solutions)]


def slow_trial(trial, workdir):
    """Takes a while and logs every invocation (to count re-executions after a kill)."""
    log = os.environ.get(LOG_ENV)
    if log:
        with open(log, "a") as fh:
            fh.write(f"{trial.trial_id}\n")
    time.sleep(0.4)
    return [{"solution": s, "metrics": {"ate_m.rmse": float(trial.seed)}} for s in trial.solutions]


def crash_trial(trial, workdir):
    """Kills its own process (as a crash in compiled code would) when seed == 2."""
    if trial.seed == 2:
        os._exit(3)
    time.sleep(0.2)
    return [{"solution": s, "metrics": {"ate_m.rmse": float(trial.seed)}} for s in trial.solutions]


def workdir_trial(trial, workdir):
    """Writes into its work folder and logs where that was."""
    (Path(workdir) / "scratch.txt").write_text("x")
    with open(os.environ[LOG_ENV], "a") as fh:
        fh.write(f"{workdir}\n")
    return [{"solution": s, "metrics": {"ate_m.rmse": 0.0}} for s in trial.solutions]


def hang_trial(trial, workdir):
    """Hangs when seed == 2 (in Python: the timeout can stop it) or seed == 3 (in one long call: it cannot)."""
    if trial.seed == 3:
        time.sleep(60.0)
    end = time.monotonic() + (60.0 if trial.seed == 2 else 0.0)
    while time.monotonic() < end:
        time.sleep(0.01)
    return [{"solution": s, "metrics": {"ate_m.rmse": 1.0}} for s in trial.solutions]


# ----------------------------------------------------------------------------------- helpers

EXCLUDE = ("worker", "finished_at", "traceback")


def rows_of(out: Path) -> list[tuple]:
    con = duckdb.connect(str(out / "results.duckdb"), read_only=True)
    try:
        cols = [r[0] for r in con.execute("DESCRIBE results").fetchall()]
        keep = [c for c in cols if not c.startswith("time_") and c not in EXCLUDE]
        sel = ", ".join(f'"{c}"' for c in keep)
        return con.execute(f"SELECT {sel} FROM results ORDER BY trial_id, solution").fetchall()
    finally:
        con.close()


def query(out: Path, sql: str):
    con = duckdb.connect(str(out / "results.duckdb"), read_only=True)
    try:
        return con.execute(sql).fetchall()
    finally:
        con.close()


def small_spec(tmp: Path, trial: str | None = None, **kw) -> dict:
    (tmp / "tiny.yaml").write_text(WORLD)
    spec = {
        "worlds": [str(tmp / "tiny.yaml")],
        "seeds": [1, 2],
        "duration": 3.0,
        "solutions": ["encoder", "ins"],
        "sweep": {"laser.noise": [0.003, 0.02]},
        "metrics": ["ate_m.rmse", "rpe.seconds.trans_m.rmse", "completeness"],
    }
    if trial:
        spec["trial"] = trial
    spec.update(kw)
    return spec


def real_spec(tmp: Path) -> dict:
    """The real pipeline: the testbed, the encoder, the INS and a VO variant."""
    return small_spec(tmp, duration=2.0, solutions=["encoder", "ins", "vo-nn-at"])


# ----------------------------------------------------------------------------------- the campaign file


def test_unknown_key_is_refused_with_its_name_and_line(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("worlds: [a.yaml]\nseeds: [1]\nsolutions: [encoder]\nsedes: [2]\n")
    with pytest.raises(ConfigError, match=r"c\.yaml.*unknown key 'sedes' \(line 4\)"):
        load_spec(f)
    f.write_text("worlds: [a.yaml]\nseeds: [1]\nsolutions: [encoder]\nsweep:\n  lazer.noise: [1]\n")
    with pytest.raises(ConfigError, match=r"lazer\.noise.*line 5"):
        load_spec(f)
    f.write_text("worlds: [a.yaml]\nseeds: [1]\nsolutions: [encoder]\nsweep:\n  laser.noise: []\n")
    with pytest.raises(ConfigError, match="no values"):
        load_spec(f)
    # the VO parameters are checked against navscope.icp.params.IcpParams
    f.write_text("worlds: [a.yaml]\nseeds: [1]\nsolutions: [encoder]\nsweep:\n  vo.dmx: [1]\n")
    with pytest.raises(ConfigError, match=r"IcpParams has no field 'dmx'.*dmax"):
        load_spec(f)
    f.write_text("worlds: [a.yaml]\nseeds: [1]\nsolutions: [encoder]\nsweep:\n  vo.dmax: [0.5, -1]\n")
    with pytest.raises(ConfigError, match=r"vo\.dmax.*value -1"):
        load_spec(f)
    f.write_text("worlds: [box-room]\nseeds: [1]\nsolutions: [encoder, vo-nn-atx]\n")
    with pytest.raises(ConfigError, match=r"unknown solution\(s\) vo-nn-atx; known: .*vo-nn-at"):
        expand(f)
    f.write_text("worlds: [nowhere.yaml]\nseeds: [1]\nsolutions: [encoder]\n")
    with pytest.raises(ConfigError, match="nowhere.yaml"):
        expand(f)


def test_trials_are_by_value_with_stable_ids(tmp_path):
    spec = small_spec(tmp_path, sweep={"vo.dmax": [0.3, 1.0], "laser.noise": [0.005, 0.02], "drive.speed": [0.4]})
    trials = expand(spec)
    assert len(trials) == 1 * 2 * 2 * 2 * 1
    assert len({t.trial_id for t in trials}) == len(trials)
    t = trials[0]
    assert t.world == "tiny" and t.world_text == WORLD
    assert t.vo_params == {"dmax": 0.3}
    assert t.sim_overrides == {"laser.noise": 0.005, "drive.speed": 0.4}
    assert str(tmp_path) not in json.dumps(t.to_dict())  # nothing a worker would have to find on disk
    # the same content elsewhere (another folder, another file name, in a different order) -> the same ids
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / "copy.yaml").write_text(WORLD)
    spec2 = dict(
        spec,
        worlds=[str(other / "copy.yaml")],
        sweep={"drive.speed": [0.4], "laser.noise": [0.005, 0.02], "vo.dmax": [0.3, 1.0]},
    )
    assert {x.trial_id for x in expand(spec2)} == {x.trial_id for x in trials}
    assert expand(dict(spec, seeds=[1, 3]))[-1].trial_id not in {x.trial_id for x in trials}


# ----------------------------------------------------------------------------------- engine and database


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("serial")
    spec = real_spec(tmp)
    summary = run_campaign(spec, tmp / "out", workers=0)
    return spec, tmp / "out", summary


def test_local_cluster_gives_the_same_rows_as_serial(serial_run, tmp_path):
    spec, serial_out, serial = serial_run
    assert serial.mode == "serial" and serial.run == 4 and serial.failed == 0
    local = run_campaign(spec, tmp_path / "out", workers=2)
    assert local.mode == "local" and local.n_workers == 2 and local.run == 4 and local.failed == 0
    a, b = rows_of(serial_out), rows_of(tmp_path / "out")
    n = 4 * len(spec["solutions"])
    assert len(a) == n
    assert a == b, "rows differ:\n" + "\n".join(f"serial {x}\nlocal  {y}" for x, y in zip(a, b) if x != y)
    # real numbers, different per seed and noise; timings and workers recorded
    ate = query(
        tmp_path / "out",
        "SELECT count(DISTINCT ate_m_rmse), min(ate_m_rmse), count(*) FILTER (status = 'ok') FROM results",
    )
    assert ate[0][0] >= 4 and ate[0][1] > 0 and ate[0][2] == n
    workers = query(tmp_path / "out", "SELECT count(DISTINCT worker), min(time_trial_s) FROM results")
    assert workers[0][0] >= 1 and workers[0][1] > 0
    assert query(tmp_path / "out", "SELECT count(*) FROM results WHERE run_dir IS NOT NULL")[0][0] == n
    tid = query(tmp_path / "out", "SELECT trial_id FROM results LIMIT 1")[0][0]
    assert (tmp_path / "out" / "runs" / tid / "run.json").is_file()
    # running again redoes nothing
    again = run_campaign(spec, tmp_path / "out", workers=0)
    assert again.run == 0 and again.skipped == 4


def test_a_trial_that_raises_is_recorded_as_failed(tmp_path):
    spec = small_spec(tmp_path, trial="test_campaign:flaky_trial")
    summary = run_campaign(spec, tmp_path / "out", workers=0)
    assert summary.run == 4 and summary.failed == 2 and summary.ok == 2
    assert not summary.ok_overall and not summary.failed_earlier
    assert sorted((f["seed"], f["params"]["laser.noise"], tuple(f["solutions"])) for f in summary.failures) == [
        (1, 0.02, ("encoder", "ins")),
        (2, 0.02, ("encoder", "ins")),
    ]
    assert all(f["error"] == f"RuntimeError: laser too noisy for seed {f['seed']}" for f in summary.failures)
    failed = query(
        tmp_path / "out", "SELECT seed, solution, error, ate_m_rmse FROM results WHERE status = 'failed' ORDER BY 1, 2"
    )
    assert [(s, sol) for s, sol, _, _ in failed] == [(1, "encoder"), (1, "ins"), (2, "encoder"), (2, "ins")]
    assert all(err == f"RuntimeError: laser too noisy for seed {s}" and ate is None for s, _, err, ate in failed)
    ok = query(tmp_path / "out", "SELECT seed, solution, ate_m_rmse FROM results WHERE status = 'ok' ORDER BY 1, 2")
    assert ok == [(1, "encoder", 1.0), (1, "ins", 1.5), (2, "encoder", 2.0), (2, "ins", 2.5)]
    # the trial gives only ate_m.rmse: the other kept metrics are flagged (a typo in a metric path shows)
    assert [w.split("'")[1] for w in summary.warnings] == ["rpe.seconds.trans_m.rmse", "completeness"]
    # failed trials are not redone unless asked, and still count against the campaign
    again = run_campaign(spec, tmp_path / "out", workers=0)
    assert again.run == 0 and not again.ok_overall
    assert sorted(f["trial_id"] for f in again.failed_earlier) == sorted(f["trial_id"] for f in summary.failures)
    assert run_campaign(spec, tmp_path / "out", workers=0, retry_failed=True).run == 2
    assert query(tmp_path / "out", "SELECT count(*) FROM results")[0][0] == 8


def test_progress_reports_trials_and_failures_and_ends_full(tmp_path):
    spec = small_spec(tmp_path, trial="test_campaign:flaky_trial")
    calls: list[tuple[str, int, int]] = []
    run_campaign(spec, tmp_path / "out", workers=0, progress=lambda *a: calls.append(a))
    trials = [(d, t) for s, d, t in calls if s == "trials"]
    failed = [(d, t) for s, d, t in calls if s == "failed"]
    assert trials == [(0, 4), (1, 4), (2, 4), (3, 4), (4, 4)]
    assert failed[0] == (0, 4) and failed[-1] == (2, 4)
    assert json.loads((tmp_path / "out" / "progress.json").read_text())["failed"] == 2


def test_work_folder_in_dir_when_shared_else_a_temporary_one(tmp_path, monkeypatch):
    from navscope.campaign.trial import TOKEN_FILE, execute_trial

    log = tmp_path / "where.log"
    monkeypatch.setenv(LOG_ENV, str(log))
    trial = expand(small_spec(tmp_path))[0]
    out = tmp_path / "out"
    out.mkdir()
    (out / TOKEN_FILE).write_text("token-of-the-client")
    ctx = {"out": str(out), "token": "token-of-the-client", "trial_function": "test_campaign:workdir_trial"}
    res = execute_trial(trial.to_dict(), ctx)
    assert [r["status"] for r in res["rows"]] == ["ok", "ok"], res["error"]
    assert {r["run_dir"] for r in res["rows"]} == {f"runs/{trial.trial_id}"}
    assert (out / "runs" / trial.trial_id / "scratch.txt").is_file()
    # a worker that sees another folder under the same path (another machine): a temporary folder, removed
    res = execute_trial(trial.to_dict(), dict(ctx, token="token-of-another-client"))
    assert {r["run_dir"] for r in res["rows"]} == {None} and res["time_work"] > 0
    elsewhere = Path(log.read_text().split()[-1])
    assert elsewhere != out / "runs" / trial.trial_id and not elsewhere.exists()


def test_resume_with_another_solution_runs_only_that_one(tmp_path, monkeypatch):
    log = tmp_path / "where.log"
    monkeypatch.setenv(LOG_ENV, str(log))
    spec = small_spec(tmp_path, trial="test_campaign:workdir_trial", sweep={})
    run_campaign(spec, tmp_path / "out", workers=0)
    first = query(tmp_path / "out", "SELECT trial_id, solution, run_dir, finished_at FROM results ORDER BY 1, 2")
    assert len(first) == 4 and all(r[2] == f"runs/{r[0]}" for r in first)
    summary = run_campaign(dict(spec, solutions=["encoder", "ins", "vo-nn-at"]), tmp_path / "out", workers=0)
    assert summary.run == 2 and summary.skipped == 0
    rows = query(tmp_path / "out", "SELECT trial_id, solution, run_dir, finished_at FROM results ORDER BY 1, 2")
    assert [r for r in rows if r[1] != "vo-nn-at"] == first  # untouched
    added = [r for r in rows if r[1] == "vo-nn-at"]
    assert len(added) == 2 and all(r[2].startswith(f"runs/{r[0]}-") for r in added)
    for _, _, run_dir, _ in first:
        assert (tmp_path / "out" / run_dir / "scratch.txt").is_file()  # the first run directories stay whole


def test_a_trial_that_kills_its_worker_is_failed_and_the_others_finish(tmp_path):
    spec = small_spec(tmp_path, trial="test_campaign:crash_trial", sweep={}, seeds=[1, 2, 3, 4])
    summary = run_campaign(spec, tmp_path / "out", workers=2)
    assert summary.run == 4 and summary.failed == 1
    rows = query(tmp_path / "out", "SELECT seed, status, error FROM results WHERE solution = 'ins' ORDER BY seed")
    assert [r[:2] for r in rows] == [(1, "ok"), (2, "failed"), (3, "ok"), (4, "ok")]
    assert rows[1][2].startswith("KilledWorker:")


class _BrokenSolution:
    name = "broken-plugin"

    def applies(self, dataset):
        return True

    def run(self, dataset, config):
        raise RuntimeError("diverged on purpose")


def test_a_failing_solution_fails_alone(tmp_path):
    from navscope.nav import register_solution, unregister_solution

    register_solution(_BrokenSolution())
    try:
        spec = small_spec(tmp_path, solutions=["encoder", "broken-plugin"], seeds=[1], sweep={}, duration=2.0)
        summary = run_campaign(spec, tmp_path / "out", workers=0)  # in this process, where the plug-in is
    finally:
        unregister_solution("broken-plugin")
    assert summary.run == 1 and summary.failed == 1
    rows = query(tmp_path / "out", "SELECT solution, status, error, ate_m_rmse FROM results ORDER BY solution")
    assert rows[0][:2] == ("broken-plugin", "failed") and "diverged on purpose" in rows[0][2]
    assert rows[1][:3] == ("encoder", "ok", None) and rows[1][3] > 0


@pytest.mark.parametrize("workers", [0, 1])
def test_a_trial_function_that_cannot_be_loaded_is_refused_once(tmp_path, workers):
    spec = small_spec(tmp_path, trial="test_campaign:no_such_function")
    with pytest.raises(ConfigError, match="no_such_function"):
        run_campaign(spec, tmp_path / "out", workers=workers)


def test_a_trial_past_its_timeout_is_failed_and_the_others_finish(tmp_path):
    spec = small_spec(tmp_path, trial="test_campaign:hang_trial", timeout=1.0, sweep={}, seeds=[1, 2, 3, 4])
    t0 = time.perf_counter()
    summary = run_campaign(spec, tmp_path / "out", workers=2)
    assert time.perf_counter() - t0 < 40
    assert summary.failed == 2 and summary.ok == 2
    rows = query(tmp_path / "out", "SELECT seed, status, error FROM results WHERE solution = 'encoder' ORDER BY seed")
    assert [r[:2] for r in rows] == [(1, "ok"), (2, "failed"), (3, "failed"), (4, "ok")]
    assert rows[1][2] == "TrialTimeout: timed out after 1 s"
    # the one that could not be stopped: its worker was restarted, and the campaign went on
    assert rows[2][2] == "TrialTimeout: timed out after 1 s (still running on the worker)"


def test_killed_campaign_resumes_without_duplicates(tmp_path):
    (tmp_path / "tiny.yaml").write_text(WORLD)
    spec = tmp_path / "campaign.yaml"
    spec.write_text(
        "worlds: [tiny.yaml]\nseeds: [1, 2, 3, 4, 5, 6]\nduration: 2\nsolutions: [encoder, ins]\n"
        "sweep:\n  laser.noise: [0.003, 0.01]\ntrial: test_campaign:slow_trial\nmetrics: [ate_m.rmse]\n"
    )
    out = tmp_path / "out"
    log = tmp_path / "calls.log"
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]), **{LOG_ENV: str(log)}
    )
    proc = subprocess.Popen(
        [sys.executable, "-m", "navscope.cli", "campaign", str(spec), "--out", str(out), "--workers", "2"],
        env=env,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        deadline = time.monotonic() + 60
        done = 0
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                done = json.loads((out / "progress.json").read_text())["done"]
            except (OSError, ValueError, KeyError):
                done = 0
            if done >= 4:
                break
            time.sleep(0.05)
        assert proc.poll() is None, f"the campaign ended before it was killed: {proc.stderr.read().decode()[-2000:]}"
        assert done >= 4
        # the report reads a running campaign's results (from a copy: the campaign holds the database)
        from navscope.campaign.report import load_results

        rows, _, planned = load_results(out)
        assert planned == 12 and len(rows) >= 2 * 4
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the campaign and its local workers, at once
        proc.wait(10)
    before = set(log.read_text().split())
    committed = {r[0] for r in query(out, "SELECT DISTINCT trial_id FROM results")}
    assert 4 <= len(committed) < 12
    os.environ[LOG_ENV] = str(log)
    try:
        summary = run_campaign(spec, out, workers=0)
    finally:
        del os.environ[LOG_ENV]
    assert summary.skipped == len(committed) and summary.run == 12 - len(committed)
    assert query(out, "SELECT count(*), count(DISTINCT (trial_id, solution)) FROM results")[0] == (24, 24)
    calls = log.read_text().split()
    assert all(calls.count(t) == 1 for t in committed)  # what was committed was not redone
    assert set(calls) == {t.trial_id for t in expand(spec)} and before <= set(calls)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_external_scheduler_and_worker_run_like_local(serial_run, tmp_path):
    spec, serial_out, _ = serial_run
    dask = VENV_BIN / "dask"
    if not dask.exists():
        pytest.skip(f"no dask command beside {sys.executable}")
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]))
    procs = []
    try:
        procs.append(
            subprocess.Popen(
                [str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
        )
        procs.append(
            subprocess.Popen(
                [
                    str(dask),
                    "worker",
                    addr,
                    "--nworkers",
                    "1",
                    "--nthreads",
                    "1",
                    "--no-dashboard",
                    "--host",
                    "127.0.0.1",
                ],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                start_new_session=True,
            )
        )
        from distributed import Client

        with Client(addr, timeout="30s") as c:
            c.wait_for_workers(1, timeout=60)
        summary = run_campaign(spec, tmp_path / "out", scheduler=addr)
        assert summary.mode == addr and summary.n_workers == 1 and summary.run == 4 and summary.failed == 0
        a, b = rows_of(serial_out), rows_of(tmp_path / "out")
        assert a == b, "rows differ:\n" + "\n".join(f"serial {x}\nremote {y}" for x, y in zip(a, b) if x != y)
    finally:
        for p in reversed(procs):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(5)


# ----------------------------------------------------------------------------------- report


def test_campaign_report(serial_run):
    _, out, _ = serial_run
    page = build_campaign_report(out)
    html = page.read_text()
    assert page.parent == out and page.suffix == ".html"
    pngs = sorted((out / "figures").glob("*.png"))
    names = {p.name for p in pngs}
    assert "box_ate_m_rmse.png" in names and "envelope_laser.noise.png" in names
    for p in pngs:
        assert p.stat().st_size > 1000 and f"figures/{p.name}" in html
    assert "encoder" in html and "ins" in html
    tid = query(out, "SELECT trial_id FROM results ORDER BY ate_m_rmse DESC LIMIT 1")[0][0]
    assert f'href="runs/{tid}' in html


def test_cli_campaign_report(serial_run):
    _, out, _ = serial_run
    # one run report is enough to test the option's road (each one draws every run figure)
    res = subprocess.run(
        [sys.executable, "-m", "navscope.cli", "campaign-report", str(out), "--run-reports", "1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    assert Path(res.stdout.strip()) == out / "report.html"
    assert len([p for p in out.rglob("report.html") if p != out / "report.html"]) == 1
    res = subprocess.run(
        [sys.executable, "-m", "navscope.cli", "campaign-report", str(out / "nothing")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2 and "not a campaign directory" in " ".join(res.stderr.split())


def test_report_counts_trials_past_a_threshold_as_broken(tmp_path):
    spec = small_spec(
        tmp_path,
        trial="test_campaign:flaky_trial",
        metrics=["ate_m.rmse"],
        thresholds={"ate_m.rmse": 1.2},
        sweep={"laser.noise": [0.003, 0.01, 0.02]},
    )
    run_campaign(spec, tmp_path / "out", workers=0)
    html = build_campaign_report(tmp_path / "out").read_text()
    # encoder: ate = seed (1, 2) -> broken for seed 2 at each noise, and every trial fails at noise 0.02
    assert "Broken = failed, or ate_m.rmse &gt; 1.2" in html
    from navscope.viz.palette import colour_of

    # each solution in its colour, the same as in every run figure and page
    swatch = f'<span class="swatch" style="background:{colour_of("encoder")}"></span>'
    assert f"<td>{swatch}encoder</td><td>6</td><td>33 %</td><td>67 %</td>" in html
    assert (
        "<td>encoder</td><td>0.003</td><td>50 %</td>" in html and "<td>encoder</td><td>0.02</td><td>100 %</td>" in html
    )
    with pytest.raises(ConfigError, match="thresholds: 'rpe.rmse' is not a kept metric"):
        load_spec(dict(spec, thresholds={"rpe.rmse": 1.0}))


def test_swept_vo_parameters_reach_the_vo_and_differ(tmp_path):
    spec = small_spec(tmp_path, solutions=["vo-nn-dist"], seeds=[1], duration=2.0, sweep={"vo.dmax": [0.05, 1.0]})
    run_campaign(spec, tmp_path / "out", workers=0)
    rows = query(tmp_path / "out", 'SELECT "vo.dmax", run_dir, status, ate_m_rmse FROM results ORDER BY 1')
    assert [r[2] for r in rows] == ["ok", "ok"]
    for dmax, run_dir, _, _ in rows:
        run = json.loads((tmp_path / "out" / run_dir / "run.json").read_text())
        assert run["config"]["vo"]["dmax"] == dmax
    assert rows[0][3] != rows[1][3]  # a 5 cm static threshold is not the same matcher as a 1 m one


def test_cli_campaign_exits_1_naming_the_failed_trials_and_keeps_the_others(tmp_path):
    from typer.testing import CliRunner

    from navscope.cli import app

    (tmp_path / "spec.yaml").write_text(json.dumps(small_spec(tmp_path, trial="test_campaign:flaky_trial")))
    args = ["campaign", str(tmp_path / "spec.yaml"), "--out", str(tmp_path / "out"), "--workers", "0"]
    res = CliRunner().invoke(app, args)
    text = " ".join(res.output.split())
    assert res.exit_code == 1, res.output
    assert "4 trial(s) run (2 ok, 2 failed)" in text and text.count("failed: trial ") == 2
    assert "laser.noise=0.02" in text and "RuntimeError: laser too noisy for seed 1" in text
    assert query(tmp_path / "out", "SELECT count(*) FROM results WHERE status = 'ok'")[0][0] == 4
    res = CliRunner().invoke(app, args)  # resumed: nothing to run, the earlier failures still fail it
    assert res.exit_code == 1 and "2 trial(s) recorded as failed earlier" in " ".join(res.output.split())


def test_cli_campaign_refuses_a_bad_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("worlds: [box-room]\nseeds: [1]\nsolutions: [encoder]\nsweeps: {}\n")
    res = subprocess.run(
        [sys.executable, "-m", "navscope.cli", "campaign", str(bad), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2 and "unknown key 'sweeps' (line 4)" in " ".join(res.stderr.split())


def test_a_database_of_the_names_before_the_units_is_renamed_in_place(tmp_path):
    """A results database written before the units were in the column names: opened for a campaign, its
    columns take the new names with their values (resuming continues the same columns)."""
    from navscope.campaign.db import ResultsDB

    path = tmp_path / "results.duckdb"
    db = ResultsDB(path)
    db.ensure_columns(["ate_m.rmse"], {})
    # what an older navscope wrote: the same table under the old names, its spec with the old metric path
    for new, old in (("duration_s", "duration"), ("time_trial_s", "time_trial"), ("ate_m_rmse", "ate_rmse")):
        db.con.execute(f'ALTER TABLE results RENAME COLUMN "{new}" TO "{old}"')
    db.con.execute('ALTER TABLE trials RENAME COLUMN "duration_s" TO "duration"')
    db.con.execute(
        "INSERT INTO results (trial_id, solution, status, duration, time_trial, ate_rmse) "
        "VALUES ('t1', 'encoder', 'ok', 3.0, 1.5, 0.25)"
    )
    db.set_meta("spec", {"metrics": ["ate.rmse", "completeness"]})
    db.close()
    db = ResultsDB(path)
    try:
        assert {"duration_s", "time_trial_s", "ate_m_rmse"} <= set(db.columns)
        assert not {"duration", "time_trial", "ate_rmse"} & set(db.columns)
        row = db.con.execute("SELECT duration_s, time_trial_s, ate_m_rmse FROM results").fetchone()
        assert row == (3.0, 1.5, 0.25)
        trial_cols = {r[0] for r in db.con.execute("DESCRIBE trials").fetchall()}
        assert "duration_s" in trial_cols and "duration" not in trial_cols
    finally:
        db.close()
