"""The campaign file (YAML): the grid of trials, and its expansion into trials described by value.

A campaign names worlds (built-in names or world files), seeds, the simulated duration, the solutions every
trial runs, parameter sweeps (the cartesian product of the listed values) and the metrics to keep::

    worlds: [box-room, corridor]
    seeds: [1, 2, 3]
    duration: 30
    solutions: [encoder, ins, vo-nn-at, vo-interp-at]
    sweep:
      vo.dmax: [0.3, 1.0]          # a field of navscope.icp.params.IcpParams -> the VO configuration
      laser.noise: [0.005, 0.02]   # a simulator override (navscope.sim.OVERRIDE_KEYS) -> the simulator
    metrics: [ate_m.rmse, rpe.seconds.trans_m.rmse, completeness]   # paths into evaluation.json

World files are read on the client (relative paths from the campaign file's folder). Further keys:
``name``, ``thresholds`` (metric -> the value above which a solution counts as broken in the report, e.g.
``{ate_m.rmse: 0.5}``), ``timeout`` (seconds a trial may take before it is recorded as failed), ``keep_runs``
(keep each trial's run directory in DIR/runs when the worker shares the filesystem; default true) and
``trial`` (the function each trial runs, ``module:function``; default the whole pipeline). Any other key is
refused. A metric path of evaluation.json from before its fields carried their units (``ate.rmse``, now
``ate_m.rmse``) is refused with its new name (:func:`navscope.evaluate.renamed_metric`).

A trial is one world x seed x sweep point. It is described by value (the world's YAML text, the seed, the
duration and the parameters), so that a worker needs nothing but the installed package, and it is named by a
hash of that content (``trial_id``): the same trial has the same id in every campaign directory, which is what
resuming relies on. The solutions are not part of the id: adding a solution to a campaign and running it
again runs only the new solution on the existing trials.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from navscope.base import yamlsafe
from navscope.errors import ConfigError
from navscope.evaluate import _evaluate_against_gt, metrics, renamed_metric
from navscope.icp.params import IcpParams
from navscope.nav.config import _validate_params
from navscope.nav.solutions import available_solutions
from navscope.rundir import RunDir
from navscope.trajectory import Trajectory

__all__ = [
    "CampaignSpec",
    "Trial",
    "load_spec",
    "expand",
    "trial_id",
    "metric_column",
    "DEFAULT_METRICS",
    "DEFAULT_TRIAL",
]

#: the prefix of a sweep key that sets an IcpParams field; every other key is a simulator override
#: (navscope.sim.OVERRIDE_KEYS, docs/architecture.md 3.3), checked with the simulator's own bounds
#: (``navscope.sim.engine.check_overrides``) when the file is read
VO_PREFIX = "vo."

DEFAULT_METRICS = (
    "ate_m.rmse",
    "ate_m.max",
    "ate_heading_deg.rmse",
    "rpe.seconds.trans_m.rmse",
    "rpe.seconds.rot_deg.rmse",
    "kitti.t_err_pct",
    "final_error.pos_m",
    "completeness",
)
#: the function each trial runs, as ``module:function`` (or ``module.function``)
DEFAULT_TRIAL = "navscope.campaign.trial:pipeline_trial"

_METRIC_RE = re.compile(r"^[a-z][a-z0-9_]*(\.[a-z0-9_]+)*$")
_SOLUTION_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")

Scalar = bool | int | float | str


class CampaignSpec(BaseModel):
    """A campaign file. Unknown keys are refused (a typo must not silently change a campaign)."""

    model_config = ConfigDict(extra="forbid")

    name: str | None = Field(None, description="A label for the campaign (reports).")
    worlds: list[str] = Field(..., min_length=1, description="Built-in world names or world YAML files.")
    seeds: list[int] = Field(..., min_length=1, description="Random seeds; each world x seed x sweep point is a trial.")
    duration: float | None = Field(None, gt=0, description="Simulated seconds per trial (default: the whole route).")
    solutions: list[str] = Field(..., min_length=1, description="The solutions every trial runs.")
    sweep: dict[str, list[Scalar]] = Field(default_factory=dict, description="Parameter -> values (cartesian product).")
    metrics: list[str] = Field(list(DEFAULT_METRICS), min_length=1, description="Evaluation metrics to keep (dotted).")
    thresholds: dict[str, float] = Field(
        default_factory=dict,
        description="Kept metric -> the value above which a solution counts as "
        "broken in the report (e.g. ate_m.rmse: 0.5).",
    )
    timeout: float | None = Field(None, gt=0, description="Seconds a trial may take before it is recorded as failed.")
    keep_runs: bool = Field(True, description="Keep each trial's run directory in DIR/runs (shared filesystem only).")
    trial: str = Field(DEFAULT_TRIAL, description="The trial function, module:function (advanced; tests, plug-ins).")

    @field_validator("seeds")
    @classmethod
    def _unique_seeds(cls, v: list[int]) -> list[int]:
        if len(set(v)) != len(v):
            raise ValueError(f"seeds repeat: {v}")
        return v

    @field_validator("solutions")
    @classmethod
    def _solutions(cls, v: list[str]) -> list[str]:
        for s in v:
            if not _SOLUTION_RE.match(s):
                raise ValueError(f"not a solution name: {s!r}")
        if len(set(v)) != len(v):
            raise ValueError(f"solutions repeat: {v}")
        return v

    @field_validator("metrics")
    @classmethod
    def _metrics(cls, v: list[str]) -> list[str]:
        for m in v:
            _refuse_old_name(m)
            if not _METRIC_RE.match(m):
                raise ValueError(f"not a metric path (e.g. ate_m.rmse, rpe.seconds.trans_m.rmse, completeness): {m!r}")
        if len({metric_column(m) for m in v}) != len(v):
            raise ValueError(f"metrics repeat: {v}")
        for m in v:
            _check_metric_path(m)
        return v

    @field_validator("sweep")
    @classmethod
    def _sweep(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        for key, values in v.items():
            if not values:
                raise ValueError(f"sweep {key!r} has no values")
            if len({json.dumps(x) for x in values}) != len(values):
                raise ValueError(f"sweep {key!r} repeats a value: {values}")
            _check_sweep_key(key)
            if key.startswith(VO_PREFIX):
                _check_vo_values(key, values)
            else:
                _check_sim_values(key, values)
        return v

    @field_validator("duration")
    @classmethod
    def _duration(cls, v: float | None) -> float | None:
        from navscope.sim.engine import MAX_DURATION_S

        if v is not None and not (math.isfinite(v) and v <= MAX_DURATION_S):
            raise ValueError(f"{v:g} s is longer than one simulation may record ({MAX_DURATION_S:g} s)")
        return v

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v: list[int]) -> list[int]:
        bad = [s for s in v if s < 0 or s >= 2**63]
        if bad:
            raise ValueError(f"seeds must be whole numbers >= 0 (got {bad[0]})")
        return v

    @model_validator(mode="after")
    def _thresholds(self) -> CampaignSpec:
        for m, value in self.thresholds.items():
            if not math.isfinite(value):
                raise ValueError(f"thresholds: {m}: {value} is not a finite number")
        for m in self.thresholds:
            _refuse_old_name(m, "thresholds: ")
            if m not in self.metrics:
                raise ValueError(f"thresholds: {m!r} is not a kept metric (metrics: {', '.join(self.metrics)})")
        return self

    @field_validator("trial")
    @classmethod
    def _trial(cls, v: str) -> str:
        if not re.match(r"^[A-Za-z_][\w.]*([:.][A-Za-z_]\w*)$", v) and not re.match(r"^[A-Za-z_][\w.-]*$", v):
            raise ValueError(f"not a trial function name (module:function or a registered name): {v!r}")
        try:
            trial_target(v)  # only navscope's own trial functions or registered entry points: nothing imported
        except ImportError as exc:
            raise ValueError(str(exc)) from None
        return v


#: the entry-point group under which a package registers its own trial functions (``name = module:function``)
TRIAL_ENTRY_POINT_GROUP = "navscope.trials"
#: navscope's own trial functions, by name
BUILTIN_TRIALS = {"pipeline": "navscope.campaign.trial:pipeline_trial"}


def _dotted(target: str) -> str:
    return target.replace(":", ".")


def allowed_trials() -> dict[str, str]:
    """The trial functions a campaign may run: navscope's own (:data:`BUILTIN_TRIALS`) and those installed
    packages register as entry points of :data:`TRIAL_ENTRY_POINT_GROUP`; name -> ``module:function``."""
    from importlib.metadata import entry_points

    out = dict(BUILTIN_TRIALS)
    for ep in entry_points(group=TRIAL_ENTRY_POINT_GROUP):
        out.setdefault(ep.name, ep.value)
    return out


def trial_target(name: str) -> str:
    """The ``module:function`` of the trial function ``name`` (a name of :func:`allowed_trials`, or the
    ``module:function`` / ``module.function`` of one of them). Anything else raises ImportError before any
    import: a campaign file cannot make a worker import or call an arbitrary callable."""
    table = allowed_trials()
    if name in table:
        return table[name]
    for target in table.values():
        if _dotted(target) == _dotted(name):
            return target
    raise ImportError(
        f"trial function {name!r} is neither one of navscope's own ({', '.join(BUILTIN_TRIALS)}) nor an entry "
        f"point of the group {TRIAL_ENTRY_POINT_GROUP!r} (known: {', '.join(sorted(table))}); a package "
        f"registers its trial functions under [project.entry-points.{TRIAL_ENTRY_POINT_GROUP!r}]"
    )


def _icp_fields() -> set[str]:

    return set(IcpParams.model_fields)


def _sim_keys() -> tuple[str, ...]:
    """The simulator's override keys (their one list: navscope.sim.OVERRIDE_KEYS)."""
    from navscope.sim import OVERRIDE_KEYS

    return tuple(OVERRIDE_KEYS)


def _check_sweep_key(key: str) -> None:
    if key.startswith(VO_PREFIX):
        name = key[len(VO_PREFIX) :]
        fields = _icp_fields()
        if name not in fields:
            raise ValueError(
                f"sweep key {key!r}: IcpParams has no field {name!r} (fields: {', '.join(sorted(fields))})"
            )
        if not name.isidentifier():
            raise ValueError(f"sweep key {key!r}: not a parameter name")
        if name == "variant":
            raise ValueError(f"sweep key {key!r}: the variant is chosen by the solution name (vo-<variant>)")
        return
    keys = _sim_keys()
    if key in keys:
        return
    if key.startswith(tuple({k.split(".")[0] + "." for k in keys})):
        raise ValueError(f"sweep key {key!r}: the simulator overrides are {', '.join(keys)}")
    raise ValueError(f"sweep key {key!r}: expected vo.<IcpParams field> or one of {', '.join(keys)}")


def _check_vo_values(key: str, values: list[Any]) -> None:
    """Each value of a ``vo.*`` sweep must be a valid IcpParams value, as a run's configuration file would take
    it (no boolean for a number, no NaN; checked here, not on the workers)."""

    name = key[len(VO_PREFIX) :]
    for value in values:
        try:
            _validate_params({name: value}, f"sweep key {key!r}")
            IcpParams(**{name: value})
        except ConfigError as exc:
            raise ValueError(f"value {value!r}: {exc}") from None
        except ValidationError as exc:
            msg = "; ".join(e["msg"] for e in exc.errors())
            raise ValueError(f"sweep key {key!r}: value {value!r}: {msg}") from None


def _check_sim_values(key: str, values: list[Any]) -> None:
    """Each value of a simulator sweep must be one the simulator takes (its own checks, run here on throw-away
    models, so that a campaign whose every trial would fail is refused before any trial runs)."""
    from navscope.sim.engine import check_overrides

    for value in values:
        if isinstance(value, bool):
            raise ValueError(f"sweep key {key!r}: value {value!r} is a boolean; expected a number")
        try:
            check_overrides({key: value})
        except ConfigError as exc:
            raise ValueError(f"sweep key {key!r}: value {value!r}: {str(exc).removeprefix('overrides: ')}") from None


_METRIC_PATHS: tuple[str, ...] | None = None


def metric_paths() -> tuple[str, ...]:
    """Every numeric path of a solution's entry in evaluation.json (``kitti.per_length.*`` for any segment
    length), read off the evaluation of a small synthetic trajectory pair, so that the list follows the
    evaluation's own code."""
    global _METRIC_PATHS
    if _METRIC_PATHS is not None:
        return _METRIC_PATHS
    import numpy as np

    t = np.arange(0.0, 20.0, 0.1)
    ref = np.column_stack([t, 0.1 * np.sin(t), 0.05 * t])
    est = ref + np.column_stack([0.01 * t, 0.002 * t, 0.001 * t])
    gt, tr = Trajectory(t, ref), Trajectory(t, est)
    entry, _ = _evaluate_against_gt(tr, gt, "se2", (float(t[0]), float(t[-1])), t)
    entry["errors"] = RunDir.errors_entry("x")
    entry["relations"] = metrics.relations_metric(tr, t[:-10], t[10:], np.zeros((t.size - 10, 3)))
    paths: list[str] = []

    def walk(d: Any, prefix: str) -> None:
        if isinstance(d, dict):
            for k, v in d.items():
                key = "*" if prefix == "kitti.per_length" else str(k)
                walk(v, f"{prefix}.{key}" if prefix else key)
        elif isinstance(d, (bool, int, float)) and prefix not in paths:
            paths.append(prefix)

    walk(entry, "")
    _METRIC_PATHS = tuple(paths)
    return _METRIC_PATHS


def _refuse_old_name(m: str, where: str = "") -> None:
    """A metric path from before evaluation.json's fields carried their units is refused with its new name
    (never accepted beside it: one name per quantity)."""

    new = renamed_metric(m)
    if new is not None:
        raise ValueError(f"{where}{m!r} is the old name of {new!r} (evaluation.json's fields carry their units)")


def _check_metric_path(m: str) -> None:
    known = metric_paths()
    parts = m.split(".")
    for p in known:
        q = p.split(".")
        if len(q) == len(parts) and all(
            a == b or (a == "*" and b.replace("_", "").isalnum()) for a, b in zip(q, parts)
        ):
            return
    near = [p for p in known if p.split(".")[0] == parts[0]] or list(known)
    raise ValueError(f"not a metric of evaluation.json: {m!r}; known paths: {', '.join(near)}")


def metric_column(metric: str) -> str:
    """The results column of a dotted metric path: ``ate_m.rmse`` -> ``ate_m_rmse``."""
    return metric.replace(".", "_")


# --------------------------------------------------------------------------------------------- loading


def _key_lines(text: str) -> dict[str, int]:
    """Line numbers (1-based) of the top-level keys and of the sweep's keys (``sweep.<key>``)."""
    lines: dict[str, int] = {}
    try:
        node = yaml.compose(text)
    except yaml.YAMLError:
        return lines
    if isinstance(node, yaml.MappingNode):
        for k, val in node.value:
            lines[str(k.value)] = k.start_mark.line + 1
            if k.value == "sweep" and isinstance(val, yaml.MappingNode):
                for sk, _ in val.value:
                    lines[f"sweep.{sk.value}"] = sk.start_mark.line + 1
    return lines


def _format_error(source: str, err: ValidationError, lines: dict[str, int]) -> str:
    parts = []
    for e in err.errors():
        loc = [str(x) for x in e["loc"]]
        where = ".".join(loc) if loc else "(top level)"
        line = None
        if len(loc) >= 2 and loc[0] == "sweep":
            line = lines.get(f"sweep.{loc[1]}")
        msg_key = re.search(r"sweep (?:key )?'([^']+)'", e["msg"])
        if line is None and loc == ["sweep"] and msg_key:
            line = lines.get(f"sweep.{msg_key.group(1)}")
            where = f"sweep.{msg_key.group(1)}"
        if line is None and loc:
            line = lines.get(loc[0])
        at = f" (line {line})" if line else ""
        if e["type"] == "extra_forbidden":
            allowed = ", ".join(CampaignSpec.model_fields)
            parts.append(f"unknown key {where!r}{at}; allowed keys: {allowed}")
        else:
            msg = e["msg"].removeprefix("Value error, ")
            parts.append(f"{where}{at}: {msg}")
    return f"{source}: " + "; ".join(parts)


def load_spec(spec: CampaignSpec | dict | str | Path) -> tuple[CampaignSpec, Path]:
    """Read a campaign (a path, YAML text, a dict or a spec) -> (spec, base folder for relative world files)."""
    if isinstance(spec, CampaignSpec):
        return spec, Path.cwd()
    base = Path.cwd()
    source = "campaign"
    text: str | None = None
    if isinstance(spec, dict):
        data = spec
    else:
        if isinstance(spec, Path) or (isinstance(spec, str) and "\n" not in spec and spec.endswith((".yaml", ".yml"))):
            path = Path(spec)
            if not path.is_file():
                raise ConfigError(f"{path}: campaign file not found")
            text = path.read_text(encoding="utf-8")
            base = path.resolve().parent
            source = str(path)
        else:
            text = str(spec)
        try:
            data = yamlsafe.safe_load(text)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            line = f" line {mark.line + 1}" if mark is not None else ""
            raise ConfigError(f"{source}:{line} not valid YAML: {getattr(exc, 'problem', exc)}") from None
        if not isinstance(data, dict):
            raise ConfigError(
                f"{source}: a campaign file is a mapping (worlds, seeds, solutions, ...), got {type(data).__name__}"
            )
    try:
        parsed = CampaignSpec.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_format_error(source, exc, _key_lines(text) if text else {})) from None
    return parsed, base


# --------------------------------------------------------------------------------------------- trials


@dataclass(frozen=True)
class Trial:
    """One world x seed x sweep point, by value. ``params`` holds the swept keys (dotted)."""

    trial_id: str
    world: str  # a label: the built-in name or the file's stem
    world_text: str
    seed: int
    duration: float | None
    params: dict[str, Any] = field(default_factory=dict)
    solutions: tuple[str, ...] = ()
    metrics: tuple[str, ...] = DEFAULT_METRICS
    #: the run directory's name below DIR/runs: the trial id, or the id and a hash of the solutions when a
    #: resumed campaign runs only some of them (so that the first run directory stays whole)
    run_name: str | None = None

    @property
    def sim_overrides(self) -> dict[str, Any]:
        """Every swept key but ``vo.*``: the simulator's overrides (laser.*, drive.*, floor.*, ...)."""
        return {k: v for k, v in self.params.items() if not k.startswith(VO_PREFIX)}

    @property
    def vo_params(self) -> dict[str, Any]:
        return {k[len(VO_PREFIX) :]: v for k, v in self.params.items() if k.startswith(VO_PREFIX)}

    def to_dict(self) -> dict[str, Any]:
        return {
            "trial_id": self.trial_id,
            "world": self.world,
            "world_text": self.world_text,
            "seed": self.seed,
            "duration": self.duration,
            "params": dict(self.params),
            "solutions": list(self.solutions),
            "metrics": list(self.metrics),
            "run_name": self.run_name,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Trial:
        return cls(
            trial_id=d["trial_id"],
            world=d["world"],
            world_text=d["world_text"],
            seed=int(d["seed"]),
            duration=d.get("duration"),
            params=dict(d.get("params") or {}),
            solutions=tuple(d.get("solutions") or ()),
            metrics=tuple(d.get("metrics") or DEFAULT_METRICS),
            run_name=d.get("run_name"),
        )

    def with_solutions(self, solutions) -> Trial:
        """The same trial running only ``solutions`` (a part of its own: its run directory gets its own name)."""
        solutions = tuple(solutions)
        run_name = self.run_name
        if set(solutions) != set(self.solutions):
            run_name = self.trial_id + "-" + hashlib.sha256(",".join(sorted(solutions)).encode()).hexdigest()[:6]
        return Trial(
            self.trial_id,
            self.world,
            self.world_text,
            self.seed,
            self.duration,
            dict(self.params),
            solutions,
            self.metrics,
            run_name,
        )


def trial_id(world_text: str, seed: int, duration: float | None, params: dict[str, Any]) -> str:
    """A stable id from the trial's content (not from where its files are, nor from the solutions it runs)."""
    content = json.dumps(
        {
            "world": world_text,
            "seed": int(seed),
            "duration": None if duration is None else float(duration),
            "params": {k: params[k] for k in sorted(params)},
        },
        sort_keys=True,
        separators=(",", ":"),
    )
    return hashlib.sha256(content.encode("utf-8")).hexdigest()[:16]


def _resolve_world(name: str, base: Path) -> tuple[str, str]:
    """(label, YAML text) of a world given by built-in name or file (read here, on the client)."""
    import navscope.sim as sim

    builtin = tuple(sim.BUILTIN_WORLDS)
    if name in builtin:
        try:
            return name, sim.world_text(name)
        except OSError as exc:
            raise ConfigError(f"world {name!r}: the built-in world cannot be read: {exc}") from None
    path = Path(name)
    if not path.is_absolute():
        path = base / path
    if path.is_file():
        return path.stem, path.read_text(encoding="utf-8")
    known = f"; built-in worlds: {', '.join(builtin)}" if builtin else ""
    raise ConfigError(f"world {name!r}: neither a built-in world nor a file ({path} not found){known}")


def _check_solutions(parsed: CampaignSpec) -> None:
    """Solutions must be known here (built-in, plug-in or registered) when the default pipeline runs them."""
    if trial_target(parsed.trial).replace(":", ".") != DEFAULT_TRIAL.replace(":", "."):
        return  # another trial function decides what a solution name means

    known = available_solutions()
    unknown = [s for s in parsed.solutions if s not in known]
    if unknown:
        raise ConfigError(f"campaign: unknown solution(s) {', '.join(unknown)}; known: {', '.join(known)}")


def expand(spec: CampaignSpec | dict | str | Path, base: Path | None = None) -> list[Trial]:
    """The trials of a campaign, in a stable order (world, seed, then sweep points in the file's order)."""
    parsed, spec_base = load_spec(spec)
    base = base or spec_base
    _check_solutions(parsed)
    worlds = [_resolve_world(w, base) for w in parsed.worlds]
    keys = list(parsed.sweep)
    points = [dict(zip(keys, combo)) for combo in itertools.product(*(parsed.sweep[k] for k in keys))] if keys else [{}]
    trials: list[Trial] = []
    seen: set[str] = set()
    for label, text in worlds:
        for seed in parsed.seeds:
            for point in points:
                tid = trial_id(text, seed, parsed.duration, point)
                if tid in seen:
                    raise ConfigError(
                        f"campaign: trial {label} seed {seed} {point} is listed twice (same world twice?)"
                    )
                seen.add(tid)
                trials.append(
                    Trial(
                        tid,
                        label,
                        text,
                        int(seed),
                        parsed.duration,
                        point,
                        tuple(parsed.solutions),
                        tuple(parsed.metrics),
                    )
                )
    return trials
