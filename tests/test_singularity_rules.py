"""The meta-data monitor's rules (navscope.singularity.rules) are one code for one scan pair and for a whole table:
each rule over arrays equals the rule over each element's scalars, bit for bit, with NaN and edge values in them;
and each rule reads the parameters it says it does (a parameter change moves its strength)."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from navscope.singularity import rules as R
from navscope.singularity.monitor import MonitorParams

P = MonitorParams()
N = 8

_value = st.one_of(
    st.floats(-5.0, 5.0, allow_nan=False),
    st.floats(0.0, 2000.0, allow_nan=False),
    st.sampled_from([0.0, 1.0, math.nan, 1e-13, 0.2, 100.0]),
)
_count = st.integers(0, 30)
_flag = st.booleans()


def _cols(draw, kinds: str) -> list[np.ndarray]:
    out = []
    for k in kinds:
        strat = {"v": _value, "n": _count, "b": _flag}[k]
        xs = draw(st.lists(strat, min_size=N, max_size=N))
        out.append(np.asarray(xs, dtype=bool if k == "b" else float))
    return out


def _same(rule, cols: list[np.ndarray], *extra) -> None:
    whole = rule(*cols, *extra)
    whole = whole if isinstance(whole, tuple) else (whole,)
    for i in range(N):
        one = rule(*(c[i].item() for c in cols), *extra)
        one = one if isinstance(one, tuple) else (one,)
        for w, o in zip(whole, one):
            a, b = np.asarray(w)[i], np.asarray(o)
            assert (a == b) or (np.isnan(a) and np.isnan(b)), (rule.__name__, i, a, b)


RULES = {
    "valid_ratio": (R.valid_ratio, "vvv"),
    "low_valid_ratio": (R.low_valid_ratio, "vvn"),
    "low_overlap": (R.low_overlap, "vvnv"),
    "rejection_spike": (R.rejection_spike, "vvvn"),
    "residual_jump": (R.residual_jump, "vvvn"),
    "eig_per_pair": (R.eig_per_pair, "vv"),
    "self_made_degeneracy": (R.self_made_degeneracy, "v"),
    "degenerate_geometry": (R.degenerate_geometry, "vvvnvnbb"),
    "degenerate_keep_out": (R.degenerate_keep_out, "vbb"),
    "sensor_dropout": (R.sensor_dropout, "vvvnb"),
    "scan_plane_tilt": (R.scan_plane_tilt, "vvn"),
    "large_motion": (R.large_motion, "vvv"),
    "fast_turn": (R.fast_turn, "vv"),
    "disagreement": (R.disagreement, "vvvn"),
    "away_from_agreement": (R.away_from_agreement, "vv"),
    "rate_limited": (R.rate_limited, "bv"),
    "match_failed": (R.match_failed, "b"),
    "frozen_scan": (R.frozen_scan, "b"),
}
WITH_PARAMS = {
    "low_valid_ratio",
    "low_overlap",
    "rejection_spike",
    "residual_jump",
    "self_made_degeneracy",
    "degenerate_geometry",
    "sensor_dropout",
    "scan_plane_tilt",
    "large_motion",
    "fast_turn",
    "disagreement",
}


@pytest.mark.parametrize("name", sorted(RULES))
@settings(max_examples=30, deadline=None)
@given(data=st.data())
def test_each_rule_over_a_table_equals_the_rule_pair_by_pair(name, data):
    rule, kinds = RULES[name]
    cols = data.draw(st.composite(lambda draw: _cols(draw, kinds))())
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        _same(rule, cols, *((P,) if name in WITH_PARAMS else ()))


@settings(max_examples=40, deadline=None)
@given(st.data())
def test_increment_rules_over_a_table_equal_them_pair_by_pair(data):
    a = data.draw(st.composite(lambda draw: _cols(draw, "vvv"))())
    b = data.draw(st.composite(lambda draw: _cols(draw, "vvv"))())
    mount = (0.12, -0.03, 0.2)
    with np.errstate(invalid="ignore"):
        whole = (R.innovation(a, b, P), R.laser_to_body(*a, mount), (R.odometry_stalled(a, b, P),))
        for i in range(N):
            ai, bi = [c[i].item() for c in a], [c[i].item() for c in b]
            one = (R.innovation(ai, bi, P), R.laser_to_body(*ai, mount), (R.odometry_stalled(ai, bi, P),))
            for ws, os_ in zip(whole, one):
                for w, o in zip(ws, os_):
                    x, y = np.asarray(w)[i], np.asarray(o)
                    assert (x == y) or (np.isnan(x) and np.isnan(y)), (i, x, y)


EDGES = [0.0, -0.0, 1e-300, 5e-324, 0.3, -2.5, 3.0, 4.0, math.pi, -math.pi, 7.0, 1e154, 1e308, -1e308]
EDGES += [math.inf, -math.inf, math.nan, -math.nan]


def _bits(x) -> bytes:
    return struct.pack("<d", float(x))


def test_scalar_transcendentals_have_numpys_bits():
    # the rules' cos, sin, hypot and angle wrap on one pair's floats (remembered, complex abs, float remainder)
    # against numpy's over an array, bit for bit: signed zeros, NaNs, infinities, overflow, asked twice
    xs = np.asarray(EDGES)
    with np.errstate(all="ignore"):
        c, s = np.cos(xs), np.sin(xs)
        w = R._wrap(xs)
        for _ in range(2):
            for i, x in enumerate(EDGES):
                ci, si = R.cos_sin(x)
                assert (_bits(ci), _bits(si), _bits(R._wrap(x))) == (_bits(c[i]), _bits(s[i]), _bits(w[i])), x
        for a in EDGES:
            h = np.hypot(np.full(xs.size, a), xs)
            for i, b in enumerate(EDGES):
                assert type(R.hypot(a, b)) is float
                assert _bits(R.hypot(a, b)) == _bits(h[i]), (a, b)
    # and over the increments' ordinary range
    rng = np.random.default_rng(7)
    a, b = rng.normal(0.0, 0.1, 5000), rng.normal(0.0, 3.0, 5000)
    h, c, s, w = np.hypot(a, b), np.cos(b), np.sin(b), R._wrap(b)
    for i, (x, y) in enumerate(zip(a.tolist(), b.tolist())):
        assert R.hypot(x, y) == h[i] and R.cos_sin(y) == (c[i], s[i]) and R._wrap(y) == w[i]


def test_rules_read_their_parameters():
    strict = MonitorParams(k=2.0, rejection_excess=0.05, valid_ratio_min=0.6, condition_max=20.0, tilt_max=0.01)
    assert R.rejection_spike(0.3, 0.05, 0.03, 50, strict) > R.rejection_spike(0.3, 0.05, 0.03, 50, P)
    assert R.low_valid_ratio(0.5, 0.9, 50, strict) >= 1 > R.low_valid_ratio(0.5, 0.9, 50, P)
    deg = (50.0, 0.1, 10.0, 50, 0.1, 50, True, False)
    assert R.degenerate_geometry(*deg, strict) >= 1 > R.degenerate_geometry(*deg, P)
    assert R.scan_plane_tilt(0.02, 0.0, 50, strict)[0] >= 1 > R.scan_plane_tilt(0.02, 0.0, 50, P)[0]
    # before min_history values only the absolute bars apply
    assert R.rejection_spike(0.9, 0.05, 0.03, 5, P) == 0.0
    assert R.disagreement(40.0, 0.0, 0.1, 5, P) == 0.0 and R.disagreement(40.0, 0.0, 0.1, 50, P) > 1


def test_stall_counters_follow_a_stall_and_its_catch_up():
    run = after = 0
    seen = []
    for stalled in [True] * 4 + [False] * 5:
        run, after = R.stall_counters(run, after, stalled, P)
        seen.append((run, after))
    assert seen[:4] == [(1, 0), (2, 0), (3, 0), (4, 0)]
    assert seen[4] == (0, P.hold)  # the stall lasted stall_min pairs or more: watch the catch-up
    assert seen[5:] == [(0, P.hold - 1), (0, P.hold - 2), (0, 0), (0, 0)]


def test_every_rule_belongs_to_an_indicator_of_the_table():
    from navscope.singularity.monitor import INDICATORS

    used = {r.__name__ for i in INDICATORS for r in i.rules}
    assert used == set(R.__all__) - {"MonitorParams"}
    assert all(i.rules for i in INDICATORS)
