"""IcpParams: every parameter documented with a default and bounds; bad values refused by name; the
per-variant defaults; what the core receives."""

from __future__ import annotations

from typing import Literal, get_args, get_origin

import numpy as np
import pytest
from pydantic import BaseModel, ValidationError

import navscope
from navscope import _core
from navscope.errors import ConfigError
from navscope.icp.params import GUESS_POLICIES, NN_METHODS, VARIANT_DEFAULTS, VARIANT_REASONS, IcpParams


def test_every_parameter_has_a_doc_a_default_and_bounds():
    for name, f in IcpParams.model_fields.items():
        assert f.description and len(f.description) > 20, name
        assert f.default is not None, name
        if f.annotation in (int, float):
            kinds = {type(m).__name__ for m in f.metadata}
            assert kinds & {"Ge", "Gt"} and kinds & {"Le", "Lt"}, (name, kinds)


def test_fields_are_the_cores_parameter_table():
    # the core's table is the one source: the same names in the same order, of the declared kind, with its
    # default, bounds and doc
    table = {p["name"]: p for p in _core.PARAMETERS}
    assert list(IcpParams.model_fields) == [p["name"] for p in _core.PARAMETERS]
    for name, f in IcpParams.model_fields.items():
        spec = table[name]
        assert f.default == spec["default"] and type(f.default) is type(spec["default"]), name
        assert f.description == spec["doc"], name
        bounds = {type(m).__name__: getattr(m, type(m).__name__.lower()) for m in f.metadata}
        if spec["kind"] == "enum":
            assert get_origin(f.annotation) is Literal and get_args(f.annotation) == spec["choices"], name
            assert bounds == {}, name
        else:
            assert f.annotation is {"int": int, "float": float}[spec["kind"]], name
            low = "Gt" if spec["min_exclusive"] else "Ge"
            assert bounds == {low: spec["min"], "Le": spec["max"]}, name
    assert table["nn_search"]["choices"] == NN_METHODS and table["guess_policy"]["choices"] == GUESS_POLICIES
    assert IcpParams().to_core() == {p["name"]: p["default"] for p in _core.PARAMETERS}


def test_each_bound_is_the_cores():
    # a value at each bound is accepted by pydantic and by the core, one just beyond is refused by both
    xy = np.column_stack([np.linspace(-2, 2, 50), np.full(50, 1.5)])
    for spec in _core.PARAMETERS:
        name = spec["name"]
        if spec["kind"] == "enum":
            continue
        lo, hi = spec["min"], spec["max"]
        step = 1 if spec["kind"] == "int" else max(abs(hi), 1.0) * 1e-9
        inside = [hi] + ([] if spec["min_exclusive"] else [lo])
        outside = [hi + step] + ([lo] if spec["min_exclusive"] else [lo - (1 if spec["kind"] == "int" else 1e-9)])
        for v in inside:
            IcpParams.make(**{name: v})
            _core.match_xy(
                xy,
                xy,
                "nn-at",
                (0.0, 0.0, 0.0),
                {name: v, "max_iterations": 2} if name != "max_iterations" else {name: v},
            )
        for v in outside:
            with pytest.raises(ConfigError, match=name):
                IcpParams.make(**{name: v})
            if not (spec["kind"] == "int" and v < 0):
                with pytest.raises(ValueError, match=name):
                    _core.match_xy(xy, xy, "nn-at", (0.0, 0.0, 0.0), {name: v})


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
    assert list(VARIANT_DEFAULTS) == [*navscope.VARIANTS, *_core.EXTRA_VARIANTS]
    # the core's table, each entry with its reason: Python and a Rust user of the core get the same defaults
    assert sum(len(d) for d in VARIANT_DEFAULTS.values()) == len(_core.VARIANT_DEFAULTS) > 0
    for d in _core.VARIANT_DEFAULTS:
        assert VARIANT_DEFAULTS[d["variant"]][d["name"]] == d["value"]
        assert len(VARIANT_REASONS[d["variant"]][d["name"]]) > 40
        assert getattr(IcpParams.for_variant(d["variant"]), d["name"]) == d["value"]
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
    with pytest.raises(ValidationError, match="frozen"):
        p.dmax = 3.0  # type: ignore[misc]
    assert IcpParams(**p.to_core()) == p
