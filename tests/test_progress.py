"""Progress: the library reports ``progress(stage, done, total)`` and never draws; the CLI's bars end full."""

from __future__ import annotations

import io

import pytest
from rich.console import Console

from navscope.cli.present import CampaignBar, ProgressBars
from navscope.errors import ConfigError
from navscope.nav import run_solutions
from navscope.sim import simulate

# a route that ends well before any time cap: 4 m + 2 m at 0.5 m/s
TINY = """\
name: tiny-room
walls:
  - [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]]
route:
  start: [1.0, 1.0, 0.0]
  waypoints: [[5.0, 1.0], [5.0, 3.0]]
  speed: 0.5
"""


def _by_stage(calls: list[tuple[str, int, int]]) -> dict[str, list[tuple[int, int]]]:
    out: dict[str, list[tuple[int, int]]] = {}
    for stage, done, total in calls:
        out.setdefault(stage, []).append((done, total))
    return out


def test_simulate_reports_whole_seconds_and_ends_full_at_the_routes_end():
    calls: list[tuple[str, int, int]] = []
    ds = simulate(TINY, seed=0, progress=lambda *a: calls.append(a))
    seen = _by_stage(calls)
    assert set(seen) == {"simulate"}
    done = [d for d, _ in seen["simulate"]]
    assert done == sorted(done) and done[0] == 0 and len(done) > 5
    end = round(float(ds.ground_truth.t[-1]))
    # the route ends before the time cap: the last call says the run is complete, at its end
    assert seen["simulate"][-1] == (end, end)
    assert seen["simulate"][0][1] > end  # the cap the run started with


def test_simulate_with_a_fixed_duration_ends_at_it():
    calls: list[tuple[str, int, int]] = []
    simulate("box-room", seed=1, duration=3.0, progress=lambda *a: calls.append(a))
    assert calls[-1] == ("simulate", 3, 3) and calls[0] == ("simulate", 0, 3)


def test_progress_true_is_refused_with_what_to_pass():
    with pytest.raises(ConfigError, match="expected a callback progress"):
        simulate("box-room", duration=1.0, progress=True)


def test_run_solutions_reports_each_solution_and_each_ends_full(tmp_path):
    ds = simulate("box-room", seed=2, duration=4.0)
    calls: list[tuple[str, int, int]] = []
    run_solutions(
        ds, tmp_path / "RUN", solutions=["ground-truth", "encoder", "vo-plicp-at"], progress=lambda *a: calls.append(a)
    )
    seen = _by_stage(calls)
    assert list(seen) == ["ground-truth", "encoder", "vo-plicp-at"]
    assert seen["ground-truth"] == [(0, 1), (1, 1)] and seen["encoder"] == [(0, 1), (1, 1)]
    pairs = len(ds.scans) - 1
    vo = seen["vo-plicp-at"]
    assert vo[0] == (0, pairs) and vo[-1] == (pairs, pairs)
    assert [d for d, _ in vo] == sorted(d for d, _ in vo)


def _console() -> Console:
    return Console(file=io.StringIO(), width=100, force_terminal=False)


def test_progress_bars_one_per_stage_and_full_when_done():
    con = _console()
    with ProgressBars(con, units={"simulate": "s"}) as bars:
        bars("simulate", 0, 30)
        bars("simulate", 12, 30)
        bars("simulate", 21, 21)  # the route ended before the cap: the bar ends full at 21 s
        first = bars.bars
        bars.section("singularities: ")
        bars("ground-truth", 1, 2)
        bars("ground-truth", 2, 2)
    (sim,) = first.tasks
    assert (sim.completed, sim.total, sim.description) == (21, 21, "simulate") and sim.finished
    (gt,) = bars.bars.tasks
    assert gt.description == "singularities: ground-truth" and gt.finished
    text = con.file.getvalue()  # type: ignore[attr-defined]
    assert "21/21 s" in text and "2/2" in text


def test_campaign_bar_counts_trials_and_failures():
    con = _console()
    with CampaignBar(con) as bar:
        bar("trials", 0, 4)
        bar("failed", 0, 4)
        bar("trials", 1, 4)
        bar("failed", 1, 4)
        bar("trials", 2, 4)
        bar("trials", 3, 4)
        bar("trials", 4, 4)
    (task,) = bar.bars.tasks
    assert task.completed == 4 and task.finished and task.fields["failed"] == 1
    assert "4/4" in con.file.getvalue()  # type: ignore[attr-defined]
