"""World files: the schema of docs/architecture.md 3.3, the built-in worlds, and a clear message for every error."""

from __future__ import annotations

import textwrap

import pytest

from navscope.errors import ConfigError
from navscope.sim import BUILTIN_WORLDS, World, load_world, simulate, world_text
from navscope.sim.world import parse_world

GOOD = textwrap.dedent(
    """\
    name: corridor-and-room
    walls:
      - [[0, 0], [30, 0]]
      - [[0, 2], [30, 2], [30, 12]]
    obstacles:
      - {box: {center: [5, 1], size: [0.3, 0.3], yaw: 0.0}}
      - {cylinder: {center: [8, 1.5], radius: 0.15}}
    floor:
      - {polygon: [[10, 0], [12, 0], [12, 2], [10, 2]], friction: 0.1}
      - {bump: {center: [20, 1.0], radius: 0.3, height: 0.04}}
    movers:
      - {cylinder: {radius: 0.2}, path: [[25, 0.5], [25, 1.5]], speed: 0.3}
    route:
      start: [1.0, 1.0, 0.0]
      waypoints: [[28, 1], [29, 10]]
      speed: 0.5
    faults:
      - {sensor: laser, at: 40.0, duration: 1.0, kind: dropout}
    """
)


def _bad(text: str) -> str:
    with pytest.raises(ConfigError) as exc:
        parse_world(text, origin="w.yaml")
    return str(exc.value)


def test_design_example_parses_with_every_key():
    w = parse_world(GOOD)
    assert w.name == "corridor-and-room"
    assert len(w.wall_segments()) == 3
    assert w.obstacles[0].box.size == (0.3, 0.3) and w.obstacles[1].cylinder.radius == 0.15
    assert w.floor[0].friction == 0.1 and w.floor[1].bump.height == 0.04
    assert w.movers[0].speed == 0.3 and w.faults[0].kind == "dropout"
    assert w.route.waypoints[-1] == (29.0, 10.0)
    assert w.source == GOOD


@pytest.mark.parametrize("name", BUILTIN_WORLDS)
def test_builtin_worlds_load(name):
    w = load_world(name)
    assert isinstance(w, World) and w.name == name
    assert w.source == world_text(name)
    assert len(w.route.waypoints) >= 1 and w.walls


def test_load_world_from_path_text_and_object(tmp_path):
    p = tmp_path / "my.yaml"
    p.write_text(GOOD)
    a = load_world(p)
    b = load_world(str(p))
    c = load_world(GOOD)
    assert a.model_dump() == b.model_dump() == c.model_dump()
    assert load_world(a) is a


def test_unknown_key_top_level_is_named():
    msg = _bad(GOOD + "colour: red\n")
    assert "w.yaml" in msg and "unknown key 'colour'" in msg


def test_unknown_nested_key_is_named_with_its_path():
    msg = _bad(GOOD.replace("speed: 0.5", "speed: 0.5\n  velocity: 2"))
    assert "unknown key 'velocity'" in msg and "route" in msg
    msg = _bad(GOOD.replace("radius: 0.15}", "radius: 0.15, colour: 1}"))
    assert "obstacles[1].cylinder" in msg and "unknown key 'colour'" in msg


def test_polyline_with_one_point():
    msg = _bad(GOOD.replace("- [[0, 0], [30, 0]]", "- [[0, 0]]"))
    assert "walls[0]" in msg and "at least 2 points" in msg


def test_polyline_with_a_bad_point_and_a_zero_length_segment():
    assert "walls[0][1]" in _bad(GOOD.replace("- [[0, 0], [30, 0]]", "- [[0, 0], [30]]"))
    msg = _bad(GOOD.replace("- [[0, 0], [30, 0]]", "- [[0, 0], [0, 0], [30, 0]]"))
    assert "walls[0]" in msg and "zero length" in msg


def test_route_starting_inside_a_wall():
    msg = _bad(GOOD.replace("start: [1.0, 1.0, 0.0]", "start: [3.0, 0.05, 0.0]"))
    assert "route.start" in msg and "walls[0]" in msg


def test_route_starting_inside_an_obstacle():
    msg = _bad(GOOD.replace("start: [1.0, 1.0, 0.0]", "start: [5.0, 1.0, 0.0]"))
    assert "route.start" in msg and "obstacles[0]" in msg


def test_missing_route_and_missing_name():
    text = GOOD[: GOOD.index("route:")] + GOOD[GOOD.index("faults:") :]
    assert "missing required key 'route'" in _bad(text)
    assert "missing required key 'name'" in _bad(GOOD.replace("name: corridor-and-room\n", ""))


def test_bad_values_are_named():
    msg = _bad(GOOD.replace("speed: 0.5", "speed: 3.0"))
    assert "route.speed" in msg and "0.7" in msg
    assert "route.waypoints" in _bad(GOOD.replace("waypoints: [[28, 1], [29, 10]]", "waypoints: []"))
    msg = _bad(
        GOOD.replace("{cylinder: {center: [8, 1.5], radius: 0.15}}", "{cylinder: {center: [8, 1.5], radius: -1}}")
    )
    assert "obstacles[1].cylinder.radius" in msg
    msg = _bad(GOOD.replace("kind: dropout", "kind: melt"))
    assert "faults[0].kind" in msg
    msg = _bad(GOOD.replace("sensor: laser", "sensor: sonar"))
    assert "faults[0].sensor" in msg
    msg = _bad(GOOD.replace("path: [[25, 0.5], [25, 1.5]]", "path: [[25, 0.5]]"))
    assert "movers[0]" in msg and "at least 2 points" in msg
    msg = _bad(GOOD.replace("height: 0.04", "height: 0.25"))
    assert "floor[1].bump" in msg and "climb" in msg
    msg = _bad(
        GOOD.replace(
            "{box: {center: [5, 1], size: [0.3, 0.3], yaw: 0.0}}",
            "{box: {center: [5, 1], size: [0.3, 0.3]}, cylinder: {center: [6, 1], radius: 0.1}}",
        )
    )
    assert "obstacles[0]" in msg and "exactly one" in msg


def test_floor_polygon_errors():
    msg = _bad(GOOD.replace("[[10, 0], [12, 0], [12, 2], [10, 2]]", "[[10, 0], [12, 0]]"))
    assert "floor[0]" in msg and "3 points" in msg
    msg = _bad(GOOD.replace("[[10, 0], [12, 0], [12, 2], [10, 2]]", "[[10, 0], [12, 0], [11, 0.5], [12, 2], [10, 2]]"))
    assert "floor[0].polygon" in msg and "convex" in msg
    msg = _bad(GOOD.replace(", friction: 0.1}", "}"))
    assert "floor[0]" in msg and "friction" in msg


def test_yaml_syntax_error_names_the_line():
    msg = _bad("name: x\nwalls: [[[0, 0], [1, 0]]\nroute: {start: [0, 0, 0]\n")
    assert "w.yaml" in msg and "line" in msg and "YAML" in msg


def test_not_a_mapping():
    assert "top level must be a mapping" in _bad("- 1\n- 2\n")


def test_unknown_name_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="neither a built-in world"):
        load_world("no-such-world")
    with pytest.raises(ConfigError, match="does not exist"):
        load_world(tmp_path / "nope.yaml")
    with pytest.raises(ConfigError, match="unknown built-in world"):
        world_text("atlantis")


def test_bad_overrides_and_arguments():
    with pytest.raises(ConfigError, match="unknown key 'laser.colour'"):
        simulate("box-room", duration=0.1, overrides={"laser.colour": 1})
    with pytest.raises(ConfigError, match="drive.speed"):
        simulate("box-room", duration=0.1, overrides={"drive.speed": 5.0})
    with pytest.raises(ConfigError, match="laser.noise"):
        simulate("box-room", duration=0.1, overrides={"laser.noise": "loud"})
    with pytest.raises(ConfigError, match="encoders.track_error"):
        simulate("box-room", duration=0.1, overrides={"encoders.track_error": 0.9})
    with pytest.raises(ConfigError, match="encoders.diameter_ratio"):
        simulate("box-room", duration=0.1, overrides={"encoders.diameter_ratio": 0.0})
    with pytest.raises(ConfigError, match="duration"):
        simulate("box-room", duration=-1.0)
    with pytest.raises(ConfigError, match="rate_laser"):
        simulate("box-room", duration=1.0, rate_laser=0.0)


def test_a_world_built_in_code_keeps_a_yaml_text():
    w = World.model_validate(
        {"name": "x", "walls": [[[0, 0], [5, 0]]], "route": {"start": [1, 1, 0], "waypoints": [[2, 2]]}}
    )
    assert load_world(w) is w
    assert parse_world(w.source).model_dump() == w.model_dump()
