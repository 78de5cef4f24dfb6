"""Generated worlds: valid for the testbed's schema, repeatable, with a collision-free route."""

from __future__ import annotations

import subprocess
import sys

import pytest
import yaml

from navscope.errors import ConfigError
from navscope.sim.generate import FEATURES, KINDS, ROBOT_HALF_WIDTH, generate_world, route_clearance, write_world
from navscope.sim.world import load_world


@pytest.mark.parametrize("kind", KINDS)
def test_every_kind_is_valid_repeatable_and_clear(kind):
    for seed in range(6):
        g = generate_world(seed, kind)
        assert g.world.name == f"gen-{kind}-{seed}"
        # the written text is what the testbed loads, and the same seed gives the same text
        assert load_world(g.text).model_dump() == g.world.model_dump()
        assert generate_world(seed, kind).text == g.text
        skip = {g.wall_hit, g.wall_hit + 1} if g.wall_hit is not None else None
        cl, what = route_clearance(g.world, skip)
        assert cl == pytest.approx(g.clearance) and cl >= ROBOT_HALF_WIDTH + 0.25, what
        assert g.world.duration is not None and g.world.duration <= 90.0
        assert len(g.world.route.waypoints) >= 3 and g.world.walls
    assert len({generate_world(s, kind).text for s in range(6)}) == 6


def test_benign_worlds_have_no_contact_and_no_faults():
    for kind in KINDS:
        for seed in range(4):
            g = generate_world(seed, kind, benign=True)
            w = g.world
            assert g.wall_hit is None and not w.faults and not w.movers and not w.floor
            assert "wall hit" not in g.text
            assert route_clearance(w)[0] >= ROBOT_HALF_WIDTH + 0.25


def test_eventful_worlds_carry_their_features():
    seen = set()
    for kind in KINDS:
        for seed in range(6):
            g = generate_world(seed, kind)
            w = g.world
            assert g.wall_hit is not None  # every eventful world has its wall hit ...
            # ... whose waypoint lies behind a wall: the segments the clearance check leaves out cross one
            cl, what = route_clearance(w)
            assert cl < 0.0 and f"route segment {g.wall_hit}" in what
            seen.update(["faults"] if w.faults else [])
            seen.update(["mover"] if w.movers else [])
            seen.update(["bumps"] if any(f.bump for f in w.floor) else [])
            seen.update(["slippery"] if any(f.friction for f in w.floor) else [])
    assert seen == set(FEATURES) - {"contact"}
    only = generate_world(1, "maze", features=("faults",))
    assert only.world.faults and not only.world.movers and not only.world.floor and only.wall_hit is None


def test_clearance_sees_a_route_through_an_obstacle():
    g = generate_world(0, "office", benign=True)
    data = yaml.safe_load(g.text)
    a = data["route"]["start"]
    b = data["route"]["waypoints"][0]
    mid = [(a[0] + b[0]) / 2, (a[1] + b[1]) / 2]
    data.setdefault("obstacles", []).append({"cylinder": {"center": mid, "radius": 0.2}})
    w = load_world(yaml.safe_dump(data))
    cl, what = route_clearance(w)
    assert cl < 0 and "route segment 0" in what and "obstacles" in what


def test_bad_options_are_refused():
    with pytest.raises(ConfigError, match="unknown kind 'castle'"):
        generate_world(0, "castle")
    with pytest.raises(ConfigError, match="unknown feature"):
        generate_world(0, "maze", features=("lava",))


def test_a_generated_benign_world_drives_without_contact():
    from navscope.sim import simulate

    g = generate_world(2, "maze", benign=True)
    ds = simulate(g.text, seed=0, duration=25.0)
    kinds = {e.kind for e in ds.events}
    assert "contact" not in kinds and "laser_fault" not in kinds
    assert len(ds.ground_truth) > 100


def test_cli_world_generate(tmp_path):
    out = tmp_path / "w.yaml"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "navscope.cli",
            "world",
            "generate",
            "--seed",
            "3",
            "--kind",
            "warehouse",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(out)
    assert load_world(out).name == "gen-warehouse-3"
    assert out.read_text() == generate_world(3, "warehouse").text
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "navscope.cli",
            "world",
            "generate",
            "--seed",
            "3",
            "--kind",
            "castle",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2 and "unknown kind" in r.stderr
    assert write_world(tmp_path / "x.yaml", 0, "maze").is_file()
