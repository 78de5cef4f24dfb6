"""Test specifications: repeatable expectations about where solutions break, run as ``navscope test SPEC``.

A spec file (YAML) holds one scenario at the top level or a list under ``scenarios``::

    name: corridor                       # scenario name (default: the world's)
    world: corridor                      # a built-in world, a YAML file (relative to the spec) or a mapping
    seed: 0
    duration: 20                         # simulated seconds (short keeps CI fast)
    solutions: [ground-truth, encoder, ins, vo-interp-at]   # default: all that apply
    config: {...}                        # optional run configuration (navscope run --config)
    detect: {monitor: {...}, ground_truth: {...}}          # optional detector parameters
    expect:
      - description: vo-interp-at flags degenerate geometry along the corridor axis
        solution: vo-interp-at           # a name, a list, or "*" / "vo-*" (glob)
        cause: degenerate-geometry       # optional: the event's cause (or a list of causes)
        axis: x                          # optional: details.axis of a degenerate geometry
        detector: meta-data              # optional: ground-truth | meta-data (must be among the detectors)
        indicator: low-valid-ratio       # optional: must have fired
        between: [2, 18]                 # optional: the event overlaps this time window
        min_severity: 1.0                # optional
        present: true                    # true: at least min_count (1) such events; false: none
        max_count: 3                     # optional upper bound
      - description: vo-plicp-at stays accurate   # an accuracy expectation, against evaluation.json
        solution: vo-plicp-at            # one name
        metric: ate_m.rmse               # a dotted path of the solution's evaluation (units as named: _m, _deg)
        max: 0.25                        # and/or min

``run_spec(path, out=None)`` simulates each scenario, runs the solutions, identifies the singularities and
returns a :class:`SpecResult` (``ok`` when every expectation holds, one row per expectation; ``navscope test``
prints it). Runs are kept under ``out``
(default: a temporary folder that is removed afterwards). A ``metric`` from before evaluation.json's fields
carried their units (``ate.rmse``, now ``ate_m.rmse``) is refused with its new name.
"""

from __future__ import annotations

import fnmatch
import math
import re
import shutil
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from navscope.base import yamlsafe
from navscope.base.safepath import NAME_RE, check_name
from navscope.dataset import Dataset
from navscope.errors import ConfigError
from navscope.evaluate import renamed_metric
from navscope.run.pipeline import run_pipeline, simulate_dataset
from navscope.singularity._common import CAUSES
from navscope.singularity.records import Singularity

__all__ = ["SpecResult", "load_spec", "run_spec", "check_expectation", "check_metric"]

SCENARIO_KEYS = {
    "name",
    "world",
    "seed",
    "duration",
    "solutions",
    "config",
    "detect",
    "expect",
    "rate_laser",
    "guess_policy",
}
EXPECT_KEYS = {
    "description",
    "solution",
    "cause",
    "axis",
    "detector",
    "indicator",
    "between",
    "min_severity",
    "present",
    "min_count",
    "max_count",
    "metric",
    "max",
    "min",
}
#: the keys an accuracy expectation (one with ``metric``) may have
METRIC_KEYS = {"description", "solution", "metric", "max", "min"}


def _err(path, msg):
    return ConfigError(f"test spec {path}: {msg}")


def load_spec(path: str | Path) -> list[dict[str, Any]]:
    """The validated scenarios of a spec file."""
    path = Path(path)
    data = _read_spec(path)
    scen = data.get("scenarios", [data])
    if not isinstance(scen, list) or not scen:
        raise _err(path, "'scenarios' must be a non-empty list")
    out = []
    for i, sc in enumerate(scen):
        where = f"scenarios[{i}]" if "scenarios" in data else "scenario"
        out.append(_scenario(path, where, i, sc))
    return out


def _read_spec(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise ConfigError(f"test spec {path}: does not exist")
    try:
        data = yamlsafe.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        raise _err(path, f"not valid YAML{where}: {getattr(exc, 'problem', None) or exc}") from None
    if not isinstance(data, dict):
        raise _err(path, "the top level must be a mapping (a scenario, or 'scenarios: [...]')")
    return data


def _scenario(path: Path, where: str, i: int, sc: Any) -> dict[str, Any]:
    """One scenario checked (its keys, expectations, seed, duration and name), with its world resolved: a
    mapping as YAML text, a file relative to the spec's folder, else a built-in world's name."""
    if not isinstance(sc, dict):
        raise _err(path, f"{where} must be a mapping")
    bad = set(sc) - SCENARIO_KEYS
    if bad:
        raise _err(
            path, f"{where}: unknown key(s) {', '.join(sorted(bad))} (known: {', '.join(sorted(SCENARIO_KEYS))})"
        )
    if "world" not in sc:
        raise _err(path, f"{where}: 'world' is required")
    exps = sc.get("expect") or []
    if not isinstance(exps, list) or not exps:
        raise _err(path, f"{where}: 'expect' must be a non-empty list of expectations")
    for j, ex in enumerate(exps):
        _expectation(path, f"{where}.expect[{j}]", ex)
    for key in ("seed",):
        if key in sc and not (isinstance(sc[key], int) and not isinstance(sc[key], bool) and sc[key] >= 0):
            raise _err(path, f"{where}: '{key}' must be a whole number >= 0")
    d = sc.get("duration")
    if d is not None and not (isinstance(d, (int, float)) and not isinstance(d, bool) and math.isfinite(d) and d > 0):
        raise _err(path, f"{where}: 'duration' must be a positive number of seconds")
    if "name" in sc:  # the scenario's run folder is named after it: a name, never a path
        check_name(sc["name"], "'name': scenario", f"{path}: {where}")
    sc = dict(sc)
    w = sc["world"]
    if not isinstance(w, (str, dict)) or not w:
        raise _err(path, f"{where}: 'world' must be a built-in world's name, a YAML file or a world mapping")
    if isinstance(w, dict):
        sc["world"] = yaml.safe_dump(w, sort_keys=False)
        sc.setdefault("name", w.get("name", f"scenario-{i}"))
    elif isinstance(w, str) and "\n" not in w and (w.endswith((".yaml", ".yml")) or (path.parent / w).exists()):
        sc["world"] = str((path.parent / w).resolve()) if not Path(w).is_absolute() else w
        sc.setdefault("name", Path(w).stem)
    else:
        sc.setdefault("name", str(w) if "\n" not in str(w) else f"scenario-{i}")
    if not NAME_RE.match(str(sc["name"])):  # a name taken from the world: made a safe folder name
        safe = re.sub(r"[^A-Za-z0-9._-]", "_", str(sc["name"])).lstrip("._-")[:100]
        sc["name"] = safe if NAME_RE.match(safe) else f"scenario-{i}"
    return sc


def _expectation(path: Path, w: str, ex: Any) -> None:
    """One expectation checked: an accuracy bound (``metric``) or an incident to find (or not)."""
    if not isinstance(ex, dict):
        raise _err(path, f"{w} must be a mapping")
    bad = set(ex) - EXPECT_KEYS
    if bad:
        raise _err(path, f"{w}: unknown key(s) {', '.join(sorted(bad))} (known: {', '.join(sorted(EXPECT_KEYS))})")
    if "metric" in ex:
        _metric_expectation(path, w, ex)
        return
    if "present" in ex and not isinstance(ex["present"], bool):
        raise _err(path, f"{w}: 'present' must be true or false, not {ex['present']!r}")
    for key in ("min_count", "max_count"):
        v = ex.get(key)
        if v is not None and not (isinstance(v, int) and not isinstance(v, bool) and v >= 0):
            raise _err(path, f"{w}: '{key}' must be a whole number >= 0, not {v!r}")
    v = ex.get("min_severity")
    if v is not None and not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)):
        raise _err(path, f"{w}: 'min_severity' must be a number, not {v!r}")
    sol = ex.get("solution")
    if sol is not None and not (
        isinstance(sol, str) or (isinstance(sol, list) and sol and all(isinstance(x, str) for x in sol))
    ):
        raise _err(path, f"{w}: 'solution' must be a name, a glob or a list of them, not {sol!r}")
    causes = ex.get("cause")
    if causes is not None and not (
        isinstance(causes, str) or (isinstance(causes, list) and all(isinstance(c, str) for c in causes))
    ):
        raise _err(path, f"{w}: 'cause' must be a cause or a list of causes, not {causes!r}")
    for key in ("axis", "indicator", "description"):
        if ex.get(key) is not None and not isinstance(ex[key], str):
            raise _err(path, f"{w}: '{key}' must be text, not {ex[key]!r}")
    for c in [causes] if isinstance(causes, str) else (causes or []):
        if c not in CAUSES:
            raise _err(path, f"{w}: unknown cause {c!r} (causes: {', '.join(CAUSES)})")
    if ex.get("detector") not in (None, "ground-truth", "meta-data"):
        raise _err(path, f"{w}: detector must be 'ground-truth' or 'meta-data', not {ex['detector']!r}")
    b = ex.get("between")
    if b is not None and (
        not isinstance(b, list)
        or len(b) != 2
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in b)
    ):
        raise _err(path, f"{w}: 'between' must be [t0, t1] in seconds")
    if b is not None and b[1] < b[0]:
        raise _err(path, f"{w}: 'between' [{b[0]:g}, {b[1]:g}] ends before it starts")


def _metric_expectation(path: Path, w: str, ex: dict[str, Any]) -> None:
    """An accuracy bound: one solution, a dotted path of evaluation.json, a numeric min and/or max."""
    bad = set(ex) - METRIC_KEYS
    if bad:
        raise _err(
            path, f"{w}: an accuracy expectation takes {', '.join(sorted(METRIC_KEYS))}, not {', '.join(sorted(bad))}"
        )
    if not isinstance(ex.get("solution"), str) or any(ch in ex["solution"] for ch in "*?["):
        raise _err(path, f"{w}: an accuracy expectation names one solution")
    if not isinstance(ex["metric"], str) or not ex["metric"]:
        raise _err(path, f"{w}: 'metric' must be a dotted path of evaluation.json, e.g. ate_m.rmse")
    new = renamed_metric(ex["metric"])
    if new is not None:
        raise _err(
            path,
            f"{w}: metric {ex['metric']!r} is the old name of {new!r} (evaluation.json's fields carry their units)",
        )
    bounds = [ex.get(k) for k in ("min", "max") if k in ex]
    if not bounds or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in bounds):
        raise _err(path, f"{w}: an accuracy expectation needs a numeric 'max' and/or 'min'")


def _sol_match(pattern, sol: str) -> bool:
    pats = pattern if isinstance(pattern, list) else [pattern]
    return any(fnmatch.fnmatchcase(sol, str(p)) for p in pats)


def check_expectation(
    ex: dict[str, Any], events: Sequence[Singularity], solutions: list[str] | None = None
) -> tuple[bool, str]:
    """Whether the expectation holds over the events; and what was found, in words. With the run's
    ``solutions``, a ``solution`` pattern that matches none of them fails (it would hold vacuously)."""
    if solutions is not None and "solution" in ex and not any(_sol_match(ex["solution"], s) for s in solutions):
        return False, f"solution {ex['solution']!r} matches none of the run's solutions ({', '.join(solutions)})"
    causes = ex.get("cause")
    causes = [causes] if isinstance(causes, str) else causes
    sel = []
    for e in events:
        if not _sol_match(ex.get("solution", "*"), e.solution):
            continue
        if causes and e.cause not in causes:
            continue
        if ex.get("axis") is not None and str(e.axis) != str(ex["axis"]):
            continue
        if ex.get("detector") and ex["detector"] not in e.detectors:
            continue
        if ex.get("indicator") and ex["indicator"] not in e.indicators:
            continue
        if ex.get("between") and not (e.t_start_s <= ex["between"][1] and e.t_end_s >= ex["between"][0]):
            continue
        if ex.get("min_severity") is not None and e.severity < float(ex["min_severity"]):
            continue
        sel.append(e)
    present = bool(ex.get("present", True))
    n = len(sel)
    if present:
        ok = n >= int(ex.get("min_count", 1))
    else:
        ok = n == 0
    if ex.get("max_count") is not None:
        ok = ok and n <= int(ex["max_count"])
    found = ", ".join(
        f"{e.id} {e.solution} {e.cause}" + (f"({e.axis})" if e.axis else "") + f" {e.t_start_s:.1f}-{e.t_end_s:.1f}s"
        for e in sel[:4]
    )
    if n > 4:
        found += f" ... ({n} in all)"
    return ok, (found or "none")


def check_metric(ex: dict[str, Any], evaluation: dict[str, Any] | None) -> tuple[bool, str]:
    """Whether an accuracy expectation (``metric`` within ``min``/``max``) holds; and the value, in words."""
    value: Any = ((evaluation or {}).get("solutions") or {}).get(ex["solution"])
    for part in str(ex["metric"]).split("."):
        value = value.get(part) if isinstance(value, dict) else None
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return False, f"{ex['solution']} has no {ex['metric']} in evaluation.json"
    ok = ("max" not in ex or value <= float(ex["max"])) and ("min" not in ex or value >= float(ex["min"]))
    return ok, f"{ex['solution']} {ex['metric']} = {value:.4g}"


def _describe(ex: dict[str, Any]) -> str:
    if ex.get("description"):
        return str(ex["description"])
    if "metric" in ex:
        lim = " and ".join(f"{'<=' if k == 'max' else '>='} {ex[k]:g}" for k in ("max", "min") if k in ex)
        return f"{ex['solution']} {ex['metric']} {lim}"
    parts = [
        f"{ex.get('solution', '*')}",
        "flags" if ex.get("present", True) else "never flags",
        str(ex.get("cause", "anything")),
    ]
    if ex.get("axis"):
        parts.append(f"along {ex['axis']}")
    if ex.get("between"):
        parts.append(f"in {ex['between'][0]}-{ex['between'][1]} s")
    return " ".join(parts)


@dataclass
class SpecResult:
    """The outcome of a spec: ``ok`` when every expectation holds; ``rows`` one per expectation:
    (scenario, expectation in words, holds, what was found)."""

    name: str
    ok: bool
    rows: list[tuple[str, str, bool, str]] = field(default_factory=list)


def run_spec(path: str | Path, out: str | Path | None = None) -> SpecResult:
    """Run every scenario of the spec (simulate, run, evaluate, detect: :mod:`navscope.run.pipeline`) and check its
    expectations. Runs are kept under ``out`` (default: a temporary folder that is removed afterwards)."""
    scenarios = load_spec(path)
    tmp = None
    if out is None:
        tmp = tempfile.mkdtemp(prefix="navscope-test-")
        base = Path(tmp)
    else:
        base = Path(out)
        base.mkdir(parents=True, exist_ok=True)
    result = SpecResult(name=Path(path).name, ok=True)
    try:
        for i, sc in enumerate(scenarios):
            name = str(sc["name"])
            run_dir = base / f"{i:02d}-{name}"
            ds = simulate_dataset(
                sc["world"],
                seed=int(sc.get("seed", 0)),
                duration=sc.get("duration"),
                rate_laser=float(sc.get("rate_laser", 10.0)),
            )
            assert isinstance(ds, Dataset)
            sols = sc.get("solutions")
            if sols is not None and ds.ground_truth is not None and "ground-truth" not in sols:
                sols = ["ground-truth", *sols]  # the reference of the evaluation and of the detectors
            done = run_pipeline(
                ds,
                run_dir,
                solutions=sols,
                config=sc.get("config"),
                guess_policy=sc.get("guess_policy", "encoder"),
                detect_params=sc.get("detect"),
                until="singularities",
            )
            events = done.singularities.events if done.singularities is not None else ()
            for ex in sc["expect"]:
                ran = [str(x) for x in done.run.run.get("solutions") or []]
                ok, found = check_metric(ex, done.evaluation) if "metric" in ex else check_expectation(ex, events, ran)
                result.ok &= ok
                result.rows.append((f"{name} (seed {sc.get('seed', 0)})", _describe(ex), ok, found))
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    return result
