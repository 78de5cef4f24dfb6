"""Fuzzers (issue 15) over CARMEN lines, MCAP bytes and world YAML: every input gives a clear error (an
InputError / ConfigError naming the input) or a correct result; never another exception, never a silent wrong
answer (a NaN pose, a negative range, a record dropped without a word)."""

from __future__ import annotations

import math
import re
import tempfile
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from navscope.errors import ConfigError, InputError
from navscope.io import load, save
from navscope.io.synthetic import synthetic_dataset
from navscope.sim import parse_world, world_text

FUZZ = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)


def _sound(ds, lenient: bool) -> None:
    """What every dataset a reader returns satisfies."""
    assert ds.streams(), "a dataset with no stream is an error, not a result"
    for name, s in ds.streams().items():
        assert np.isfinite(s.t).all(), name
        if hasattr(s, "poses"):
            assert np.isfinite(s.poses).all(), name
    if ds.scans is not None:
        sc = ds.scans
        assert sc.ranges.ndim == 2 and sc.ranges.shape[0] == len(sc.t)
        with np.errstate(invalid="ignore"):
            assert not ((sc.ranges < 0) & np.isfinite(sc.ranges)).any()
        assert math.isfinite(sc.angle_min) and math.isfinite(sc.angle_increment)
        assert 0 <= sc.range_min < sc.range_max
    if not lenient:
        assert not ds.meta.get("quirks", {}).get("bad_records"), "strict reading skipped records"


# ------------------------------------------------------------------ CARMEN lines
_BASE = synthetic_dataset(n_scans=6, n_beams=8, seed=1)
_TOKENS = st.one_of(
    st.sampled_from(
        [
            "nan",
            "-nan",
            "inf",
            "-inf",
            "-1",
            "-0",
            "0",
            "1e400",
            "1e-400",
            "",
            "x",
            "0x1p3",
            "1_000",
            "FLASER",
            "ODOM",
            "#",
            "\t",
            "8",
            "9",
            "\x00",
            "é",
        ]
    ),
    st.text(max_size=6),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)


@st.composite
def mutated_carmen(draw):
    with tempfile.TemporaryDirectory() as d:
        text = save(_BASE, Path(d) / "b.clf").read_text(encoding="latin-1")
    lines = text.splitlines()
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(lines) - 1))
        parts = lines[i].split(" ")
        what = draw(st.sampled_from(["token", "drop", "cut", "insert", "dup"]))
        if what == "token":
            parts[draw(st.integers(0, len(parts) - 1))] = draw(_TOKENS)
            lines[i] = " ".join(parts)
        elif what == "drop":
            del parts[draw(st.integers(0, len(parts) - 1))]
            lines[i] = " ".join(parts)
        elif what == "cut":
            lines[i] = lines[i][: draw(st.integers(0, len(lines[i])))]
        elif what == "insert":
            lines.insert(i, " ".join(draw(st.lists(_TOKENS, max_size=12))))
        else:
            lines.insert(i, lines[i])
    return "\n".join(lines) + "\n"


@FUZZ
@given(mutated_carmen(), st.booleans())
def test_fuzz_carmen_lines(tmp_path_factory, text, lenient):
    f = tmp_path_factory.mktemp("fz") / "f.clf"
    f.write_bytes(text.encode("latin-1", "replace"))
    try:
        ds = load(f, lenient=lenient)
    except InputError as exc:
        assert str(f) in str(exc)
        return
    _sound(ds, lenient)
    if not lenient and ds.meta["carmen"]["laser_message"] == "FLASER":
        # nothing dropped without a word: every FLASER line is a scan
        n_lines = sum(1 for ln in text.splitlines() if ln.split(" ")[:1] == ["FLASER"])
        assert len(ds.scans) == n_lines


# ------------------------------------------------------------------ MCAP bytes
def _mcap_bytes(compression: str) -> bytes:
    from navscope.io.mcap_io import write_mcap

    with tempfile.TemporaryDirectory() as d:
        return write_mcap(
            synthetic_dataset(n_scans=5, n_beams=6, seed=2, imu_per_scan=1), Path(d) / "m.mcap", compression=compression
        ).read_bytes()


_MCAP = {c: _mcap_bytes(c) for c in ("none", "zstd")}


@st.composite
def mutated_mcap(draw):
    data = bytearray(_MCAP[draw(st.sampled_from(sorted(_MCAP)))])
    for _ in range(draw(st.integers(1, 6))):
        what = draw(st.sampled_from(["flip", "byte", "cut", "delete", "insert"]))
        i = draw(st.integers(0, len(data) - 1))
        if what == "flip":
            data[i] ^= 1 << draw(st.integers(0, 7))
        elif what == "byte":
            data[i] = draw(st.integers(0, 255))
        elif what == "cut":
            del data[i:]
        elif what == "delete":
            del data[i : i + draw(st.integers(1, 16))]
        else:
            data[i:i] = draw(st.binary(min_size=1, max_size=16))
        if not data:
            data = bytearray(b"\x89")
    return bytes(data)


@FUZZ
@given(mutated_mcap(), st.booleans())
def test_fuzz_mcap_bytes(tmp_path_factory, data, lenient):
    f = tmp_path_factory.mktemp("fz") / "f.mcap"
    f.write_bytes(data)
    try:
        ds = load(f, lenient=lenient)
    except InputError as exc:
        assert str(f) in str(exc)
        return
    _sound(ds, lenient)


# ------------------------------------------------------------------ world YAML
_WORLD = yaml.safe_load(world_text("box-room"))
_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.sampled_from([1e300, -1e300, 0, -1, True, None, "x", [], {}, [1], [1, 2, 3]]),
    st.text(max_size=4),
)


def _leaves(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _leaves(v, path + (i,))
    yield path


@st.composite
def mutated_world(draw):
    import copy

    doc = copy.deepcopy(_WORLD)
    paths = [p for p in _leaves(doc) if p]
    for _ in range(draw(st.integers(1, 3))):
        p = draw(st.sampled_from(paths))
        node = doc
        try:
            for k in p[:-1]:
                node = node[k]
            if draw(st.integers(0, 5)) == 0 and isinstance(node, dict):
                node.pop(p[-1], None)
            else:
                node[p[-1]] = draw(_VALUES)
        except (KeyError, IndexError, TypeError):
            continue
    return yaml.safe_dump(doc, sort_keys=False)


@FUZZ
@given(mutated_world())
def test_fuzz_world_yaml(text):
    try:
        w = parse_world(text, origin="fuzz.yaml")
    except ConfigError as exc:
        assert str(exc).startswith("world fuzz.yaml")
        return

    # accepted: every number finite and in range, the start free; the physics model builds
    def numbers(x):
        if isinstance(x, dict):
            for v in x.values():
                yield from numbers(v)
        elif isinstance(x, (list, tuple)):
            for v in x:
                yield from numbers(v)
        elif isinstance(x, (int, float)) and not isinstance(x, bool):
            yield x

    assert all(math.isfinite(v) and abs(v) <= 1e6 for v in numbers(w.model_dump()))
    from navscope.sim.engine import TIMESTEP
    from navscope.sim.model import LaserModel, RobotModel, compile_model

    compile_model(w, RobotModel(), LaserModel(), w.friction, TIMESTEP)


def test_fuzzers_see_their_seeds():
    """The unmutated inputs are read as they are (the fuzzers start from valid files)."""
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "m.mcap"
        for data in _MCAP.values():
            f.write_bytes(data)
            _sound(load(f), lenient=False)
    parse_world(yaml.safe_dump(_WORLD), origin="seed")


# ------------------------------------------------------------------ configs, campaigns, specs, events (issue 26)
_ANY = st.recursive(
    st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(-(10**12), 10**12),
        st.booleans(),
        st.none(),
        st.text(max_size=6),
        st.sampled_from(["vo-nn-at", "encoder", "box-room", "ate_m.rmse", "*", "wall-contact", "1e999"]),
    ),
    lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=8), c, max_size=3),
    max_leaves=8,
)


def _mutated(base: dict, keys: list[str]):
    """``base`` with some of its keys (and some others) given arbitrary values, or removed."""
    return st.fixed_dictionaries(
        {},
        optional=dict.fromkeys(keys, _ANY),
    ).map(lambda extra: {**base, **extra}) | st.dictionaries(st.sampled_from(keys), _ANY, max_size=4)


_CONFIG_KEYS = ["vo-nn-at", "vo-plicp-at", "encoder", "vo-nn-at.max_iterations", "junk", "defaults"]


@FUZZ
@given(
    st.dictionaries(
        st.sampled_from(_CONFIG_KEYS),
        _ANY
        | st.dictionaries(st.sampled_from(["max_iterations", "dmax", "min_points", "variant", "x"]), _ANY, max_size=3),
        max_size=3,
    )
)
def test_fuzz_run_configs(cfg):
    """A run configuration (YAML of IcpParams per VO variant and plug-in sections): a clear error or a
    configuration whose every VO parameter set the core accepts."""
    from navscope.nav.config import load_config
    from navscope.nav.solutions import available_solutions

    sols = available_solutions()
    vo_names = {n for n, s in sols.items() if getattr(s, "takes_icp_params", False)}
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "c.yaml"
        try:
            f.write_text(yaml.safe_dump(cfg))
        except yaml.YAMLError:
            return
        try:
            rc = load_config(f, known=set(sols), vo_names=vo_names, solutions=sols)
        except (ConfigError, InputError) as exc:
            assert "c.yaml" in str(exc)
            return
    for name in sorted(vo_names):
        params = rc.icp_params(name)
        assert all(not (isinstance(v, float) and not math.isfinite(v)) for v in params.values()), params


_CAMPAIGN = {"worlds": ["box-room"], "seeds": [1], "duration": 2.0, "solutions": ["encoder"], "metrics": ["ate_m.rmse"]}
_CAMPAIGN_KEYS = [*_CAMPAIGN, "sweep", "thresholds", "timeout", "keep_runs", "trial", "name", "junk"]


@FUZZ
@given(_mutated(_CAMPAIGN, _CAMPAIGN_KEYS))
def test_fuzz_campaign_files(doc):
    """A campaign file: a clear error up front, or a campaign whose trials are all well-formed."""
    from navscope.campaign import expand, load_spec

    try:
        parsed, _ = load_spec(doc)
        trials = expand(doc)
    except (ConfigError, InputError):
        return
    assert parsed.trial in ("navscope.campaign.trial:pipeline_trial",) or parsed.trial
    for t in trials:
        assert t.seed >= 0 and (t.duration is None or (math.isfinite(t.duration) and t.duration > 0))
    for v in parsed.thresholds.values():
        assert math.isfinite(v)


_SPEC = {"world": "box-room", "seed": 1, "duration": 5.0, "expect": [{"cause": "wall-contact", "present": False}]}
_SPEC_KEYS = [*_SPEC, "name", "solutions", "config", "detect", "rate_laser", "guess", "junk"]
_EXPECT_KEYS = [
    "cause",
    "present",
    "min_count",
    "max_count",
    "solution",
    "axis",
    "detector",
    "between",
    "min_severity",
    "metric",
    "max",
    "min",
]


@FUZZ
@given(
    _mutated(_SPEC, _SPEC_KEYS), st.lists(st.dictionaries(st.sampled_from(_EXPECT_KEYS), _ANY, max_size=4), max_size=2)
)
def test_fuzz_test_specs(doc, expects):
    """A `navscope test` spec: a clear error, or scenarios whose expectations are typed as the checker needs."""
    from navscope.run.spec import check_expectation, load_spec

    if expects:
        doc = {**doc, "expect": expects}
    with tempfile.TemporaryDirectory() as d:
        f = Path(d) / "s.yaml"
        f.write_text(yaml.safe_dump(doc))
        try:
            scenarios = load_spec(f)
        except (ConfigError, InputError) as exc:
            assert "s.yaml" in str(exc)
            return
    for sc in scenarios:
        assert re.match(r"^[A-Za-z0-9][A-Za-z0-9._-]*$", str(sc["name"])), sc["name"]
        for ex in sc["expect"]:
            if "metric" not in ex:
                ok, _ = check_expectation(ex, [], ["encoder"])  # typed: the checker runs without an exception
                assert isinstance(ok, bool)


_EVENT_KEYS = ["kind", "t_start_s", "t_end_s", "pose", "magnitude", "detail", "t_start", "t_end", "magnitude_unit"]


@FUZZ
@given(st.dictionaries(st.sampled_from(_EVENT_KEYS), _ANY, max_size=6), st.floats(0, 100), st.floats(-5, 5))
def test_fuzz_events(d, t0, dt):
    """An event record of a dataset or run.json: refused (KeyError, TypeError, ValueError, which each reader
    names), or an event with finite times that does not end before it starts."""
    from navscope.dataset import Event

    if st is None:  # pragma: no cover
        return
    d = {"kind": "slip", "t_start_s": t0, "t_end_s": t0 + dt, **d}
    try:
        e = Event.from_dict(d)
    except (KeyError, TypeError, ValueError, AttributeError):
        return
    assert math.isfinite(e.t_start) and math.isfinite(e.t_end) and e.t_end >= e.t_start


if __name__ == "__main__":  # pragma: no cover
    pytest.main([__file__, "-q"])
