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


def test_every_cause_and_event_kind_has_its_colour():
    """One palette for causes and event kinds too: the singularity figures, the report and the Foxglove export
    colour a cause alike, and a new cause or event kind cannot go without a colour."""
    from navscope.foxglove.export import CAUSE_COLOURS as FOX_CAUSES
    from navscope.singularity import CAUSES
    from navscope.viz.palette import CAUSE_COLOURS, EVENT_COLOURS, rgb
    from navscope.viz.singularities import CAUSE_COLORS

    assert set(CAUSE_COLOURS) == set(CAUSES)
    assert CAUSE_COLORS == CAUSE_COLOURS
    assert {k: rgb(v) for k, v in CAUSE_COLOURS.items()} == FOX_CAUSES
    assert rgb("#ff8000") == (1.0, 128 / 255, 0.0)
    kinds = {"contact", "slip", "bump", "tilt", "laser_fault", "mover_in_view", "degenerate_view", "odom_stall"}
    assert kinds <= set(EVENT_COLOURS)


def test_every_cause_has_its_sentence():
    from navscope.report.incidents import CAUSE_SENTENCES
    from navscope.singularity import CAUSES

    assert set(CAUSE_SENTENCES) == set(CAUSES)
