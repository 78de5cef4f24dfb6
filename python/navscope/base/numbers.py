"""The one rule for showing a number: a fixed count of decimals per unit, the same in the terminal
(:mod:`navscope.cli.present`), the report page (its data carries :data:`DECIMALS`, which ``report.js`` applies)
and the figures.

=========  ========  ==================================================
unit       decimals  shown as
=========  ========  ==================================================
m          3         ``0.055 m``
cm         1         ``5.5 cm``
deg        2         ``4.30°`` (``4.30 deg`` where only ASCII fits)
s          1         ``63.4 s``
ms         0         ``40 ms`` (a duration under a second inside a sentence)
severity   1         ``2.9`` (multiples of the detection threshold)
%          1         ``1.2 %``
deg/m      3         ``0.012 °/m``
m/s        2         ``0.50 m/s``
Hz         1         ``10.0 Hz``
N          1         ``12.0 N``
(none)     3         counts and ratios without a unit
=========  ========  ==================================================

Nothing here rounds to significant digits, and no value is printed in exponent form: a value too small for
its unit's decimals shows as ``0.000 m``, which is what it is at that resolution.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = [
    "DECIMALS",
    "SYMBOLS",
    "fixed",
    "with_unit",
    "metres",
    "centimetres",
    "degrees",
    "seconds",
    "severity",
    "segment_lengths_text",
]

#: decimals per unit
DECIMALS: dict[str, int] = {
    "m": 3,
    "cm": 1,
    "deg": 2,
    "s": 1,
    "ms": 0,
    "severity": 1,
    "%": 1,
    "deg/m": 3,
    "m/s": 2,
    "Hz": 1,
    "N": 1,
    "": 3,
}
#: how a unit is written after its number (degrees without a space: 4.30°)
SYMBOLS: dict[str, str] = {"deg": "°", "deg/m": " °/m", "severity": "", "": ""}
NONE = "–"


def _value(v: Any) -> float | None:
    if v is None or isinstance(v, bool):
        return None
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def fixed(v: Any, unit: str = "", signed: bool = False, none: str = NONE) -> str:
    """The number alone with its unit's decimals (``none`` for a missing or non-finite value); never ``-0``."""
    x = _value(v)
    if x is None:
        return none
    d = DECIMALS.get(unit, DECIMALS[""])
    text = f"{x:+.{d}f}" if signed else f"{x:.{d}f}"
    if float(text) == 0.0:  # -0.000 -> 0.000
        text = ("+" if signed else "") + f"{0.0:.{d}f}"
    return text


def with_unit(v: Any, unit: str, signed: bool = False, none: str = NONE, ascii_only: bool = False) -> str:
    """The number with its unit: ``0.055 m``, ``4.30°``, ``63.4 s``."""
    text = fixed(v, unit, signed=signed, none=none)
    if text == none:
        return text
    if ascii_only and unit in ("deg", "deg/m"):
        return f"{text} {unit}"
    sym = SYMBOLS.get(unit, f" {unit}")
    return text + sym


def metres(v: Any, signed: bool = False) -> str:
    return with_unit(v, "m", signed)


def centimetres(v_m: Any, signed: bool = False) -> str:
    """A length given in metres, shown in centimetres."""
    x = _value(v_m)
    return with_unit(None if x is None else 100.0 * x, "cm", signed)


def degrees(v: Any, signed: bool = False) -> str:
    return with_unit(v, "deg", signed)


def seconds(v: Any) -> str:
    return with_unit(v, "s")


def severity(v: Any) -> str:
    return fixed(v, "severity")


def segment_lengths_text(lengths_m: Any, path_length_m: Any = None) -> str:
    """The segment lengths a KITTI figure was computed over, as a label: "100-800 m" for the devkit's own,
    "2.1-10.4 m segments: the path is 20.812 m, KITTI's are 100-800 m" for a path shorter than KITTI's."""
    try:
        lens = sorted(float(x) for x in (lengths_m or []))
    except (TypeError, ValueError):
        lens = []
    if not lens:
        return "no segment fits the path"
    lo, hi = lens[0], lens[-1]
    span = f"{lo:g} m" if lo == hi else f"{lo:g}-{hi:g} m"
    if lo >= 100.0:
        return f"KITTI's {span} segments"
    path = _value(path_length_m)
    where = f"the path is {with_unit(path, 'm')}" if path is not None else "a short path"
    return f"{span} segments: {where}, KITTI's are 100-800 m"
