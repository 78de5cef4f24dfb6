"""Figures of a run directory."""

from __future__ import annotations

import json

import matplotlib.image as mpimg
import numpy as np
import pytest

from navscope.nav import run_solutions
from navscope.nav.synthetic import ROOM_WALLS, room_dataset
from navscope.rundir import load_run
from navscope.viz.figures import make_figures, scan_points_world, world_geometry


def _dist_to_walls(pts, walls):
    best = np.full(pts.shape[0], np.inf)
    for line in walls:
        p = np.asarray(line, float)
        for a, b in zip(p[:-1], p[1:]):
            e = b - a
            u = np.clip(((pts - a) @ e) / (e @ e), 0.0, 1.0)
            d = np.linalg.norm(pts - (a + u[:, None] * e), axis=1)
            best = np.minimum(best, d)
    return best


@pytest.fixture(scope="module")
def room():
    return room_dataset(duration=30.0, seed=5)


def _colours(img: np.ndarray) -> int:
    """How many distinct colours an image has (each RGB triple packed into one integer: a 1-D unique)."""
    rgb = (img[..., :3] * 255).astype(np.uint32)
    return int(np.unique((rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]).size)


def test_scans_at_true_poses_lie_on_the_walls(room, tmp_path):
    run = run_solutions(room, tmp_path / "r", solutions="ground-truth,encoder")
    r = load_run(run)
    gt = r.trajectories["ground-truth"]
    from navscope.nav.solutions import poses_at

    pts = scan_points_world(r.scans, poses_at(gt.t, gt.poses, r.scans["t"]), r.laser_mount)
    d = _dist_to_walls(pts, ROOM_WALLS)
    assert pts.shape[0] > 0.9 * room.scans.ranges.size
    assert np.percentile(d, 99) < 0.02  # noise 3 mm + 1 cm quantisation
    # without the mount the map would be smeared by its lever arm
    bad = scan_points_world(r.scans, poses_at(gt.t, gt.poses, r.scans["t"]), [0, 0, 0])
    assert np.median(_dist_to_walls(bad, ROOM_WALLS)) > 0.03


def test_world_geometry_reads_walls_and_obstacles():
    text = (
        "name: w\nwalls:\n  - [[0, 0], [4, 0], [4, 3]]\nobstacles:\n"
        "  - {box: {center: [1, 1], size: [0.4, 0.2], yaw: 0.0}}\n  - {cylinder: {center: [2, 2], radius: 0.5}}\n"
    )
    g = world_geometry(text)
    assert len(g["walls"]) == 1 and g["walls"][0].shape == (3, 2)
    box, cyl = g["obstacles"]
    assert box[:, 0].min() == pytest.approx(0.8) and box[:, 1].max() == pytest.approx(1.1)
    assert np.hypot(cyl[:, 0] - 2, cyl[:, 1] - 2) == pytest.approx(0.5)
    assert world_geometry(None) is None and world_geometry("no walls here") is None


def test_make_figures_with_ground_truth(room, tmp_path):
    run = run_solutions(room, tmp_path / "r", solutions="ground-truth,encoder,ins")
    from navscope.evaluate import evaluate_run

    evaluate_run(run)
    assert (run / "errors" / "encoder.parquet").is_file()
    paths = make_figures(run)
    assert [p.name for p in paths] == ["maps.png", "errors.png", "trajectories.png"]
    for p in paths:
        img = mpimg.imread(p)
        assert img.shape[0] > 300 and img.shape[1] > 500
        # a real drawing: many distinct colours, not a blank canvas
        assert _colours(img) > 20


def test_make_figures_without_ground_truth_and_world(tmp_path):
    ds = room_dataset(duration=10.0, seed=1)
    ds.ground_truth = None
    ds.meta.pop("world")
    run = run_solutions(ds, tmp_path / "r", solutions="encoder,ins")
    paths = make_figures(run)
    assert [p.name for p in paths] == ["maps.png", "trajectories.png"]  # no error series without a reference
    meta = json.loads((run / "run.json").read_text())
    assert meta["has_ground_truth"] is False


def test_figures_refuse_a_non_run(tmp_path):
    from navscope.errors import InputError

    with pytest.raises(InputError, match="not a run directory"):
        make_figures(tmp_path)


# ------------------------------------------------------------------------------------------ formats, real logs
def test_figures_in_every_format_asked_and_the_dpi_asked(room, tmp_path):
    from navscope.errors import ConfigError
    from navscope.evaluate import evaluate_run
    from navscope.viz.output import figure_output

    run = run_solutions(room, tmp_path / "r", solutions="ground-truth,encoder")
    evaluate_run(run)
    paths = make_figures(run, figure_output("png,svg", 60))
    assert [p.name for p in paths] == ["maps.png", "errors.png", "trajectories.png"]
    for p in paths:
        assert p.with_suffix(".svg").read_bytes().lstrip().startswith(b"<?xml")
    small = mpimg.imread(run / "figures" / "errors.png").shape
    make_figures(run, figure_output("png", 120))
    assert mpimg.imread(run / "figures" / "errors.png").shape[0] == pytest.approx(2 * small[0], rel=0.02)
    for bad, dpi in (("gif", 100), ("", 100), ("png", 5), ("png", 5000)):
        with pytest.raises(ConfigError):
            figure_output(bad, dpi)


def test_every_figure_works_on_a_real_log_with_relations(intel_excerpt):
    """Intel: the error figures show the local relations' errors (no ground truth), the trajectory figure each
    solution's own path; nothing is an empty panel."""
    from navscope.viz.figures import relation_errors
    from navscope.viz.singularities import make_singularity_figures

    rd = load_run(intel_excerpt)
    ev = json.loads((intel_excerpt / "evaluation.json").read_text())
    rel = relation_errors(rd, ev)
    assert set(rel) == {"encoder", "vo-nn-at", "vo-plicp-at"} and all(r["t"].size > 10 for r in rel.values())
    paths = make_figures(intel_excerpt) + make_singularity_figures(intel_excerpt)
    names = [p.name for p in paths]
    assert names[:3] == ["maps.png", "errors.png", "trajectories.png"]
    assert "singularities_errors.png" in names and "singularities_trajectory.png" in names
    for p in paths:
        img = mpimg.imread(p)
        assert _colours(img) > 20
