"""One colour per solution, the same in every figure, the run report and the campaign report."""

from __future__ import annotations

from navscope.viz.palette import EXTRA, SOLUTION_COLOURS, colour_of, colours_for


def test_built_in_solutions_have_distinct_fixed_colours_and_others_a_stable_one():
    assert len(set(SOLUTION_COLOURS.values())) == len(SOLUTION_COLOURS)
    assert colour_of("vo-plicp-at") == SOLUTION_COLOURS["vo-plicp-at"]
    # a plug-in keeps its colour whatever else takes part, from one run (or process) to the next
    assert colour_of("encoder-calibrated") in EXTRA
    alone = colours_for(["encoder-calibrated"])["encoder-calibrated"]
    assert alone == colours_for(["vo-nn-at", "encoder-calibrated", "csm"])["encoder-calibrated"]


def test_the_figures_and_the_report_take_their_colours_from_the_palette(tmp_path):
    from navscope.report import collect_report_data
    from navscope.viz.figures import _colours
    from test_report import make_run

    run = make_run(tmp_path / "run", n_scans=60, figures=False, singularities=False)
    data = collect_report_data(run)
    assert data["colours"] == {n: colour_of(n) for n in data["colours"]}
    assert set(data["solutions"]) <= set(data["colours"])
    assert _colours(data["solutions"]) == colours_for(data["solutions"])
