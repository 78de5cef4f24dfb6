"""Catalogue of the second campaign, values out of bounds (issue 26, item 1): a relations tolerance that
matches anything (S4, every entry point), world values that do not apply or cannot be (S12), and a time window
that ends before it starts, wherever one is read (S16)."""

from __future__ import annotations

import json

import pytest

from navscope.errors import ConfigError, InputError
from navscope.io import load, save
from navscope.sim import parse_world

WORLD = """\
name: t
walls:
  - [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]]
route:
  start: [1.0, 1.0, 0.0]
  waypoints: [[5.0, 1.0]]
  speed: 0.5
"""


# ------------------------------------------------------------------ S4: every entry point of the tolerance
@pytest.fixture(scope="module")
def small_run(small_clf, tmp_path_factory):
    from navscope.nav import run_solutions

    return run_solutions(small_clf, tmp_path_factory.mktemp("run") / "R", solutions="encoder")


@pytest.mark.parametrize("tol", [1e9, 0.5, -1.0, float("nan")])
def test_a_relations_tolerance_out_of_bounds_is_refused_by_the_library(small_run, tmp_path, tol):
    from navscope.evaluate import evaluate_run
    from navscope.reference import ReferenceOptions

    rel = tmp_path / "r.relations"
    rel.write_text("0.0 0.1 0 0 0 0 0 0\n")
    with pytest.raises(InputError, match="--relations-tol"):
        evaluate_run(small_run, relations=rel, relations_tol=tol)
    with pytest.raises(InputError, match=r"reference option relations_tol_s"):
        ReferenceOptions(relations_tol_s=tol)
    assert not (small_run / "evaluation.json").exists()


def test_reference_refuses_a_relations_tolerance_that_matches_anything(small_run, tmp_path, cli):
    rel = tmp_path / "r.relations"
    rel.write_text("0.0 0.1 0 0 0 0 0 0\n")
    msg = cli.fails("reference", small_run, "--relations", rel, "--relations-tol", "1e9")
    assert "at most 0.1 s" in msg
    assert not (small_run / "reference").exists()


# ------------------------------------------------------------------ S12: values that do not apply or cannot be
@pytest.mark.parametrize(
    "extra,what",
    [
        ("obstacles:\n  - cylinder: {center: [3, 2], radius: 0.3, size: [1, 1]}\n", "cylinder.size: unknown key"),
        ("obstacles:\n  - box: {center: [3, 2], size: [0.5, 0.5], radius: 1}\n", "box.radius: unknown key"),
        ("obstacles:\n  - cylinder: {center: [3, 2], radius: 0.3, yaw: 0.5}\n", "cylinder.yaw: unknown key"),
        ("faults:\n  - {sensor: laser, at: 1.0, duration: 1.0, sigma: 0.1}\n", "faults[0].sigma: unknown key"),
        ("obstacles:\n  - box: {center: [1000000, 2], size: [0.5, 0.5]}\n", "1e+06 m is outside the +-1000 m"),
        ("obstacles:\n  - box: {center: [3, 2], size: [1000000, 0.5]}\n", "size[0]: 1e+06 m is outside"),
        ("obstacles:\n  - cylinder: {center: [3, 2], radius: 1000000}\n", "radius[0]: 1e+06 m is outside"),
        (
            "movers:\n  - box: {size: [0.5, 0.5]}\n    path: [[3, 2], [1000000, 2]]\n    speed: 0.3\n",
            "movers[0].path[1]: 1e+06 m is outside",
        ),
    ],
)
def test_world_values_that_do_not_apply_or_cannot_be_are_refused(extra, what):
    with pytest.raises(ConfigError) as exc:
        parse_world(WORLD + extra, origin="w.yaml")
    assert "w.yaml" in str(exc.value) and what in str(exc.value), str(exc.value)


# ------------------------------------------------------------------ S16: a window that ends before it starts
def test_a_world_fault_that_ends_before_it_starts_is_refused():
    with pytest.raises(ConfigError, match=r"w.yaml.*faults\[0\].*'duration' must be positive"):
        parse_world(WORLD + "faults:\n  - {sensor: laser, at: 2.0, duration: -1.0}\n", origin="w.yaml")


def _reversed(small):
    import copy

    from navscope.dataset import Event

    ds = copy.copy(small)
    e = small.events[0]
    ds.events = [Event(e.kind, e.t_start + 1.0, e.t_start, e.pose, e.magnitude, e.detail), *small.events[1:]]
    return ds


@pytest.mark.parametrize("name", ["x.mcap", "x.clf", "bag"])
def test_a_dataset_event_that_ends_before_it_starts_is_never_written(small, tmp_path, name):
    with pytest.raises(InputError, match=r"events\[0\]: event 'contact': ends at .* before it starts"):
        save(_reversed(small), tmp_path / name)
    assert not (tmp_path / name).exists()


def test_a_carmen_event_comment_that_ends_before_it_starts_is_a_bad_line(small, tmp_path):
    good = save(small, tmp_path / "good.clf")
    lines = good.read_text(encoding="latin-1").splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("# navscope-event "))
    doc = json.loads(lines[i][len("# navscope-event ") :])
    doc["t_end_s"] = doc["t_start_s"] - 1.0
    lines[i] = "# navscope-event " + json.dumps(doc)
    bad = tmp_path / "bad.clf"
    bad.write_text("\n".join(lines) + "\n", encoding="latin-1")
    with pytest.raises(InputError, match=rf"bad.clf:{i + 1}: navscope-event: event .* before it starts"):
        load(bad)
    ds = load(bad, lenient=True)  # skipped and said, the rest read
    assert len(ds.events) == len(small.events) - 1
    assert len(load(good).events) == len(small.events)  # a good file loses none (it dropped the bad one before)


def test_a_singularity_that_ends_before_it_starts_is_refused(small_run):
    from navscope.singularity.records import FORMAT_VERSION, Singularities

    ev = {"t_start_s": 5.0, "t_end_s": 4.0, "solution": "encoder"}
    doc = {"format_version": FORMAT_VERSION, "events": [ev], "t0_s": 0.0, "score": None}
    with pytest.raises(InputError, match=r"s.json: event 0: 't_end_s' \(4.0\) is before 't_start_s' \(5.0\)"):
        Singularities.from_dict(doc, "s.json")
    with pytest.raises(InputError, match=r"s.json: incident 0: 't_end_s' \(4.0\) is before"):
        Singularities.from_dict({**doc, "events": [], "incidents": [ev]}, "s.json")
    (small_run / "singularities.json").write_text(json.dumps(doc))
    from navscope.report.build import collect_report_data

    try:  # the page's reader (report draws its figures first: slower, the same reader)
        with pytest.raises(InputError, match=r"singularities.json: event 0: 't_end_s' \(4.0\) is before"):
            collect_report_data(small_run)
    finally:
        (small_run / "singularities.json").unlink()


def test_a_spec_window_that_ends_before_it_starts_is_refused(tmp_path):
    from navscope.run.spec import load_spec

    s = tmp_path / "s.yaml"
    s.write_text("world: box-room\nexpect:\n  - {cause: wall-contact, between: [18, 2]}\n")
    with pytest.raises(ConfigError, match=r"s.yaml.*'between' \[18, 2\] ends before it starts"):
        load_spec(s)
