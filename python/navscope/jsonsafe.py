"""JSON-safe copies of results: the one conversion every stage uses before writing its JSON files."""

from __future__ import annotations

import math
from pathlib import PurePath
from typing import Any

import numpy as np

__all__ = ["json_safe"]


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
