"""IcpParams: every parameter documented with a default and bounds; bad values refused by name; the
per-variant defaults; what the core receives."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import BaseModel

import navscope
from navscope.config import VARIANT_DEFAULTS, IcpParams
from navscope.errors import ConfigError


def test_every_parameter_has_a_doc_a_default_and_bounds():
    for name, f in IcpParams.model_fields.items():
        assert f.description and len(f.description) > 20, name
        assert f.default is not None, name
        if f.annotation in (int, float):
            kinds = {type(m).__name__ for m in f.metadata}
            assert kinds & {"Ge", "Gt"} and kinds & {"Le", "Lt"}, (name, kinds)


def test_defaults_pass_the_cores_own_checks():
    # the core validates again: defaults and every variant's defaults are accepted end to end
    xy = np.column_stack([np.linspace(-2, 2, 50), np.full(50, 1.5)])
    for v in navscope.VARIANTS:
        p = IcpParams.for_variant(v)
        assert isinstance(p, BaseModel)
        navscope.match(xy, xy, v, params=p)


@pytest.mark.parametrize(
    "name,value",
    [("max_iterations", 0), ("max_iterations", 1.5), ("eps_t", 0.0), ("eps_theta", -1e-3), ("dmax", 0.0),
     ("dmax0_factor", -20), ("xi_bins", 1), ("xi_valley_ratio", 1.5), ("gap_min", -0.1), ("gap_ratio", 1e9),
     ("normal_window", 0), ("min_pairs", 2), ("max_correction_t", float("nan")), ("max_correction_theta", 0),
     ("nn_search", "octree"), ("dmax", "far")],
)  # fmt: skip
def test_bad_values_are_refused_naming_the_parameter(name, value):
    with pytest.raises(ConfigError, match=name):
        IcpParams.make(**{name: value})
    with pytest.raises(ConfigError, match=name):
        IcpParams.for_variant("nn-at", **{name: value})


def test_unknown_parameter_and_variant():
    with pytest.raises(ConfigError, match="tolerance: unknown parameter"):
        IcpParams.make(tolerance=1e-3)
    with pytest.raises(ConfigError, match="variant"):
        IcpParams.for_variant("icp")


def test_per_variant_defaults():
    assert set(VARIANT_DEFAULTS) == set(navscope.VARIANTS)
    # one iteration cap and epsilon for every variant (chosen by measurement); the static threshold differs
    pl, nn = IcpParams.for_variant("plicp-at"), IcpParams.for_variant("nn-dist")
    assert (pl.eps_t, pl.max_iterations) == (nn.eps_t, nn.max_iterations)
    assert IcpParams.for_variant("interp-dist").dmax == 0.1 and nn.dmax == 0.5
    assert IcpParams.for_variant("nn-dist", dmax=0.3).dmax == 0.3
    # a params object and keyword overrides combine
    xy = np.column_stack([np.linspace(-2, 2, 50), np.full(50, 1.5)])
    r = navscope.match(xy, xy, "nn-dist", params=IcpParams(max_iterations=3), dmax=0.2)
    assert r.trace["dmax"][0] == 0.2


def test_frozen_and_round_trip():
    p = IcpParams()
    with pytest.raises(Exception):
        p.dmax = 3.0  # type: ignore[misc]
    assert IcpParams(**p.to_core()) == p
