"""JSON-safe copies of results: the one conversion every stage uses before writing its JSON files."""

from __future__ import annotations

import json
import math
from pathlib import PurePath
from typing import Any

import numpy as np

__all__ = ["json_safe", "loads", "MAX_JSON_DEPTH"]


def json_safe(x: Any) -> Any:
    """A copy of ``x`` that ``json.dumps`` writes as strict JSON: numpy arrays become lists, numpy scalars
    Python numbers, NaN and inf ``null``, paths strings, tuples lists, and dict keys strings."""
    if isinstance(x, dict):
        return {str(k): json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_safe(x.tolist())
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, PurePath):
        return str(x)
    return x


#: the deepest nesting of objects and arrays a JSON file of navscope's may have
MAX_JSON_DEPTH = 100


def loads(text: str | bytes) -> Any:
    """``json.loads`` that refuses nesting deeper than :data:`MAX_JSON_DEPTH` with a ValueError (Python's
    decoder would end in a RecursionError, and a later walk of a document just under its limit too)."""
    try:
        doc = json.loads(text)
    except RecursionError:
        raise ValueError(f"nested deeper than {MAX_JSON_DEPTH} levels") from None
    stack = [(doc, 0)]
    while stack:
        obj, depth = stack.pop()
        if isinstance(obj, (dict, list)):
            if depth >= MAX_JSON_DEPTH:
                raise ValueError(f"nested deeper than {MAX_JSON_DEPTH} levels")
            stack.extend((v, depth + 1) for v in (obj.values() if isinstance(obj, dict) else obj))
    return doc
