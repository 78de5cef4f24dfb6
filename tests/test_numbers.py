"""One rule for numbers: fixed decimals per unit, the same in the terminal, the page and the figures."""

from __future__ import annotations

import math
import re
from pathlib import Path

from hypothesis import given
from hypothesis import strategies as st

from navscope.base.numbers import DECIMALS, fixed, segment_lengths_text, with_unit


def test_fixed_decimals_per_unit():
    assert with_unit(0.06671, "m") == "0.067 m"
    assert with_unit(-0.005505, "m") == "-0.006 m"
    assert with_unit(3.42e-4, "deg") == "0.00°"  # never an exponent
    assert with_unit(2.881, "severity") == "2.9"
    assert with_unit(63.44, "s") == "63.4 s"
    assert with_unit(5.5, "cm") == "5.5 cm"
    assert with_unit(100.0, "%") == "100.0 %"
    assert with_unit(1.08, "m", signed=True) == "+1.080 m" and with_unit(-4.3, "deg", signed=True) == "-4.30°"
    assert with_unit(-0.0001, "m") == "0.000 m"  # never -0
    assert with_unit(None, "m") == "–" and with_unit(math.nan, "m") == "–" and fixed(math.inf, "m") == "–"
    assert with_unit(4.3, "deg", ascii_only=True) == "4.30 deg"


@given(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e9, max_value=1e9), st.sampled_from(list(DECIMALS)))
def test_every_value_has_exactly_its_units_decimals(v, unit):
    text = fixed(v, unit)
    d = DECIMALS[unit]
    assert re.fullmatch(r"-?\d+" + (rf"\.\d{{{d}}}" if d else ""), text), text
    assert abs(float(text) - v) <= 0.5 * 10**-d + 1e-9 * max(1.0, abs(v))


def test_kitti_segments_are_labelled_with_the_lengths_used():
    assert segment_lengths_text([100.0, 200.0, 800.0], 1200.0) == "KITTI's 100-800 m segments"
    short = segment_lengths_text([1.0, 2.1, 3.1, 4.2, 5.2], 10.4)
    assert short == "1-5.2 m segments: the path is 10.400 m, KITTI's are 100-800 m"
    assert segment_lengths_text([], 0.2) == "no segment fits the path"


def test_the_page_reads_the_same_table():
    """report.js formats by the DECIMALS the page's data carries, and keeps no significant-digit rule."""
    js = (Path(__file__).resolve().parents[1] / "python/navscope/report/assets/report.js").read_text()
    assert "D.decimals" in js and "toPrecision" not in js
    assert "function fmt(" not in js  # the old 4-significant-digit formatter is gone
