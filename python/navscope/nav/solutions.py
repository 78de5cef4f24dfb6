"""Navigation solutions: the built-in ones, the plug-in interface and the registry that finds them.

Every solution, built-in or plug-in, follows one protocol (:class:`Solution`):

- ``name`` (str): the name in the run directory (letters, digits, ``.``, ``_``, ``-``);
- ``applies(dataset) -> bool``: whether it can run on a dataset (e.g. it needs scans);
- ``run(dataset, config, progress) -> SolutionOutput``: its estimate of the robot's body pose over time, in any
  world frame (the run anchors every solution at the ground-truth pose at its first stamp), with optional
  per-step ``diagnostics`` and per-iteration ``iterations`` (mappings of equal-length columns with ``t``),
  ``meta`` (into run.json) and ``warnings``. ``config`` is the solution's section of the run's configuration;
  ``progress(n)`` (or None) says that ``n`` more of its ``steps(dataset)`` are done.

Optional attributes: ``steps(dataset) -> int`` (the progress total, default 1), ``why_not(dataset) -> str`` (why
it does not apply), ``config_keys`` (the keys its section may have; None: not checked) and
``takes_icp_params`` (its section is IcpParams overrides, as the VO solutions'). A plug-in's ``run`` may still
take ``(dataset, config)`` only and return a ``Trajectory`` or a ``(Trajectory, diagnostics)`` tuple.

Plug-ins are found through the entry-point group ``navscope.solutions`` (each entry point loads a class, a
factory function or an instance) or registered in-process with :func:`register_solution`.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from navscope import _core
from navscope.base.safepath import check_name as _check_name
from navscope.dataset import Dataset, PoseStream, Scans
from navscope.errors import InputError, NavscopeError
from navscope.icp.interlace import estimate_interlace
from navscope.icp.matching import EXTRA_VARIANTS, VARIANTS, odometry
from navscope.icp.params import IcpParams
from navscope.trajectory import Trajectory, compose, inverse, poses_at, relative

__all__ = [
    "Solution",
    "SolutionOutput",
    "run_solution",
    "ENTRY_POINT_GROUP",
    "VO_VARIANTS",
    "DEFAULT_VO",
    "MAP_VO",
    "register_solution",
    "unregister_solution",
    "available_solutions",
    "builtin_solutions",
    "poses_at",
    "GroundTruthSolution",
    "PoseStreamSolution",
    "VoSolution",
]

ENTRY_POINT_GROUP = "navscope.solutions"
# The VO variants the core offers (`navscope.odometry(variant=...)`), and the default set of a run.
VO_VARIANTS = VARIANTS
DEFAULT_VO = tuple(f"vo-{v}" for v in VO_VARIANTS)
# Further variants the core offers, run only when asked for by name.
EXTRA_VO_VARIANTS = EXTRA_VARIANTS
# VO solutions matched against a local map of keyframes (IcpParams.map = "local"), run only when asked for by
# name: solution name -> (variant, parameter defaults on top of the variant's). Any VO solution takes the same
# policy with ``map: local`` in its configuration (``navscope run --map local``).
MAP_VO: dict[str, tuple[str, dict[str, Any]]] = {
    "vo-plicp-map": ("plicp-at", {"map": "local"}),
}


#: what a solution's ``run`` is told as it goes: ``progress(n)``, n more of its steps done
StepProgress = Callable[[int], None]


@runtime_checkable
class Solution(Protocol):
    """What a navigation solution provides (built-in or plug-in); the module doc lists the optional parts."""

    name: str

    def applies(self, dataset: Dataset) -> bool: ...

    def run(self, dataset: Dataset, config: Mapping[str, Any], progress: StepProgress | None) -> SolutionOutput: ...


@dataclass
class SolutionOutput:
    """A solution's result: its trajectory, and optionally per-step diagnostics and per-iteration tables.

    ``diagnostics`` and ``iterations`` are mappings of equal-length columns (numpy arrays or lists) and should
    carry a ``t`` column (seconds); ``meta`` goes into run.json under the solution's name, ``warnings`` (what a
    user of the run should know, e.g. that every scan match failed) into its warnings.
    """

    trajectory: Trajectory
    diagnostics: Mapping[str, Any] | None = None
    iterations: Mapping[str, Any] | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)

    @classmethod
    def coerce(cls, value: Any, name: str) -> SolutionOutput:
        if isinstance(value, SolutionOutput):
            return value
        if isinstance(value, Trajectory):
            return cls(value)
        if isinstance(value, tuple) and 1 <= len(value) <= 3 and isinstance(value[0], Trajectory):
            return cls(*value)
        raise NavscopeError(
            f"solution {name!r}: run() returned {type(value).__name__}; expected a Trajectory, "
            "a SolutionOutput or a (Trajectory, diagnostics) tuple"
        )


def _takes_progress(run: Any) -> bool:
    """Whether a solution's ``run`` takes the third argument ``progress`` (a plug-in may take two)."""
    try:
        params = list(inspect.signature(run).parameters.values())
    except (TypeError, ValueError):
        return True
    if any(p.kind in (p.VAR_POSITIONAL,) for p in params):
        return True
    return len([p for p in params if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]) >= 3


def run_solution(
    solution: Any, dataset: Dataset, config: Mapping[str, Any], progress: StepProgress | None = None
) -> SolutionOutput:
    """``solution.run(dataset, config, progress)`` (or ``(dataset, config)`` for a plug-in that takes two), its
    result as a :class:`SolutionOutput`."""
    run = solution.run
    out = run(dataset, config, progress) if _takes_progress(run) else run(dataset, config)
    return SolutionOutput.coerce(out, solution.name)


def steps_of(solution: Any, dataset: Dataset) -> int:
    """The progress total of a solution on a dataset: its ``steps(dataset)``, else 1."""
    f = getattr(solution, "steps", None)
    return max(int(f(dataset)), 1) if callable(f) else 1


def check_name(name: str, what: str = "solution") -> str:
    """A solution name given on the command line or by a plug-in (:func:`navscope.base.safepath.check_name`)."""
    return _check_name(name, what)


# ------------------------------------------------------------------------------------------ pose helpers
# ------------------------------------------------------------------------------------------ built-ins
class PoseStreamSolution:
    """A solution that is a pose stream of the dataset: ``encoder`` (odom), ``ins``, ``ground-truth``."""

    config_keys: ClassVar[tuple[str, ...]] = ()

    def __init__(self, name: str, stream: str, what: str):
        self.name = name
        self.stream = stream
        self.what = what

    def applies(self, dataset: Dataset) -> bool:
        s = getattr(dataset, self.stream)
        return s is not None and len(s) > 0

    def why_not(self, dataset: Dataset) -> str:
        return f"the dataset has no {self.what} stream"

    def run(self, dataset: Dataset, config: Mapping[str, Any], progress: StepProgress | None = None) -> SolutionOutput:
        s: PoseStream = getattr(dataset, self.stream)
        return SolutionOutput(
            Trajectory(s.t.copy(), s.poses.copy(), name=self.name), meta={"stream": self.stream, "frame_id": s.frame_id}
        )


class GroundTruthSolution(PoseStreamSolution):
    def __init__(self) -> None:
        super().__init__("ground-truth", "ground_truth", "ground-truth")


def _mount_conj(mount: np.ndarray, inc_body: np.ndarray) -> np.ndarray:
    """Body increments -> laser increments: inverse(M) * dB * M."""
    return compose(compose(inverse(mount), inc_body), mount)


_INTERLACE_CACHE: dict[int, tuple[Any, dict[str, Any]]] = {}


def interlace_of(dataset: Dataset) -> dict[str, Any]:
    """The interlace estimate of a dataset (:func:`navscope.icp.interlace.estimate_interlace`), computed once
    per dataset object (every VO variant of a run uses the same)."""
    hit = _INTERLACE_CACHE.get(id(dataset))
    if hit is not None and hit[0] is dataset.scans:
        return hit[1]
    est = estimate_interlace(dataset)
    if len(_INTERLACE_CACHE) > 8:
        _INTERLACE_CACHE.clear()
    _INTERLACE_CACHE[id(dataset)] = (dataset.scans, est)
    return est


class VoSolution:
    """Laser scan-matching odometry through the Rust core (``navscope.odometry``) in one ICP variant.

    The core estimates the laser's motion; the body pose is ``B_k = B_0 * M * L_k * inverse(M)`` with ``M``
    the laser mount. Its ``config`` is IcpParams overrides on top of the variant's defaults (the core's
    ``VARIANT_DEFAULTS``). The first guess per scan pair (in the earlier laser frame) is, by ``guess_policy``:
    ``robust`` (default) the encoder increment, and where it disagrees with the constant-velocity prediction
    also that and zero motion, the best match kept; ``encoder`` the odometry increment between the scan times
    (interpolated, converted to the laser frame); ``constant-velocity`` the previous VO increment (per step, not
    per second: scaling it by the ratio of the scan intervals made Intel far worse, its stamps being
    unreliable); ``none`` zero. Without encoder odometry, ``robust`` and ``encoder`` fall back to
    ``constant-velocity`` and ``none``.

    The log's interlace estimate (:mod:`navscope.icp.interlace`) sets ``sweeps`` unless the configuration
    does; it is written to run.json with the effective parameters and the count of each stop reason. A run
    whose matches all failed says so (``meta["status"]`` ``failed`` or ``degenerate``, and a warning): its
    trajectory is its first guess.
    """

    takes_icp_params: ClassVar[bool] = True

    def __init__(self, variant: str, name: str | None = None, defaults: Mapping[str, Any] | None = None):
        self.variant = variant
        self.name = name or f"vo-{variant}"
        # parameters of this solution on top of the variant's defaults (a local-map solution's map policy)
        self.defaults = dict(defaults or {})

    def applies(self, dataset: Dataset) -> bool:
        return dataset.scans is not None and len(dataset.scans) >= 2

    def why_not(self, dataset: Dataset) -> str:
        return "the dataset has fewer than two laser scans"

    def steps(self, dataset: Dataset) -> int:
        """Progress in scan pairs."""
        return max(len(dataset.scans) - 1, 1) if dataset.scans is not None else 1

    def encoder_guesses(self, dataset: Dataset) -> np.ndarray:
        scans = dataset.scans
        assert scans is not None and dataset.odom is not None  # applies() and run() checked them
        mount = np.asarray(dataset.laser_mount, dtype=float)
        odo = poses_at(dataset.odom.t, dataset.odom.poses, scans.t)
        return _mount_conj(mount, relative(odo[:-1], odo[1:]))

    def _policy(self, dataset: Dataset, wanted: str) -> tuple[str, np.ndarray | None]:
        """The guess policy the matcher runs and the encoder guesses it takes (without odometry, ``robust``
        falls back to ``constant-velocity`` and ``encoder`` to ``none``)."""
        has_odom = dataset.odom is not None and len(dataset.odom) > 0
        if wanted in ("robust", "encoder") and has_odom:
            return wanted, self.encoder_guesses(dataset)
        return {"robust": "constant-velocity", "encoder": "none"}.get(wanted, wanted), None

    def run(self, dataset: Dataset, config: Mapping[str, Any], progress: StepProgress | None = None) -> SolutionOutput:
        t_start = time.perf_counter()
        scans = dataset.scans
        if scans is None:
            raise InputError(f"{self.name}: {self.why_not(dataset)}")
        overrides = {**self.defaults, **config}
        asked = IcpParams.for_variant(self.variant, **overrides)  # the one validation of the configuration
        used, guesses = self._policy(dataset, asked.guess_policy)
        overrides["guess_policy"] = used
        interlace = interlace_of(dataset)
        if "sweeps" not in overrides:
            overrides["sweeps"] = int(interlace["sweeps"])
        # what the solution sets is one of the names and counts of the table: no second validation
        params = asked.model_copy(update={"guess_policy": used, "sweeps": overrides["sweeps"]})
        local_map: dict[str, Any] | None = None
        if params.map == "local":
            laser, diag, iters, local_map = self._mapped(scans, guesses, params, progress)
        else:
            laser, diag, iters = self._chunked(scans, guesses, params, progress)
        mount = np.asarray(dataset.laser_mount, dtype=float)
        # laser poses L_k (first = identity) -> body poses in the first body frame: M * L_k * inverse(M)
        body = compose(compose(mount, laser), inverse(mount))
        traj = Trajectory(scans.t.copy(), body, name=self.name)
        diag["t"] = scans.t[1:].copy()
        diag["t_prev"] = scans.t[:-1].copy()
        if "pair" in iters and len(iters["pair"]):
            iters["t"] = scans.t[np.asarray(iters["pair"], dtype=int) + 1]
        else:
            iters["t"] = np.zeros(0)
        meta = self._meta(params, overrides, interlace, diag)
        if local_map is not None:
            meta["local_map"] = local_map
        warnings = _quality(meta, diag, self.name)
        meta["time_per_pair_ms"] = 1000.0 * (time.perf_counter() - t_start) / max(len(scans) - 1, 1)
        return SolutionOutput(traj, diag, iters, meta=meta, warnings=warnings)

    def _meta(
        self, params: IcpParams, overrides: dict[str, Any], interlace: dict[str, Any], diag: Mapping[str, Any]
    ) -> dict[str, Any]:
        """What run.json says of the run: effective parameters, overrides, interlace, counts of stop reasons."""
        reasons = {
            str(k): int(v) for k, v in zip(*np.unique(np.asarray(diag["reason"], dtype=str), return_counts=True))
        }
        hyp = {
            str(k): int(v) for k, v in zip(*np.unique(np.asarray(diag["hypothesis"], dtype=str), return_counts=True))
        }
        return {
            "variant": self.variant,
            "params": params.model_dump(),
            "overrides": overrides,
            "interlace": interlace,
            "reasons": reasons,
            "max_iterations_pairs": reasons.get("max_iterations", 0),
            "failed_pairs": int(np.sum(~np.asarray(diag["converged"], dtype=bool))),
            "hypotheses": {
                "winners": hyp,
                "pairs_matched_more_than_once": int(np.sum(np.asarray(diag["hypotheses"]) > 1)),
            },
        }

    def _mapped(self, scans, guesses, params, progress, chunk: int = 400):
        """Odometry against a local map (``navscope._core.MapOdometry``), in blocks of scans so that the
        progress bar moves; the map carries over from block to block (the result of one call)."""
        n = len(scans)
        m = _core.MapOdometry(self.variant, params.to_core())
        laser = np.zeros((n, 3))
        diag_parts: dict[str, list] = {}
        iter_parts: dict[str, list] = {}
        rows = None
        if guesses is not None:
            # one row per scan: the increment into it from the scan before (the first scan's row unused)
            rows = np.vstack([np.zeros((1, 3)), np.asarray(guesses, dtype=float)])
        for a in range(0, n, chunk):
            b = min(a + chunk, n)
            ranges = np.ascontiguousarray(scans.ranges[a:b], dtype=float)
            g = None if rows is None else np.ascontiguousarray(rows[a:b])
            poses, d, it = m.extend_polar(
                ranges, scans.angle_min, scans.angle_increment, scans.range_min, scans.range_max, g
            )
            laser[a:b] = np.asarray(poses, dtype=float)
            base = max(a - 1, 0)  # this block's first match is pair a - 1 (scan a - 1 -> a), pair 0 in the first
            for key, v in d.items():
                v = np.asarray(v)
                diag_parts.setdefault(key, []).append(v + base if key == "pair" else v)
            for key, v in it.items():
                v = np.asarray(v)
                iter_parts.setdefault(key, []).append(v + base if key == "pair" else v)
            if progress:
                progress(b - a - (1 if a == 0 else 0))
        diag = {k: np.concatenate(v) for k, v in diag_parts.items()}
        iters = {k: np.concatenate(v) for k, v in iter_parts.items()}
        stored, active = m.keyframes
        info = {"keyframes_stored": len(stored), "keyframes_in_model_at_end": len(active)}
        return laser, diag, iters, info

    def _chunked(self, scans, guesses, params, progress, chunk: int = 400):
        """``navscope.odometry`` over consecutive blocks of scans (sharing their boundary scan), so that the
        progress bar moves; the result is the same as one call over the whole log."""
        n = len(scans)
        laser = np.zeros((n, 3))
        diag_parts: dict[str, list] = {}
        iter_parts: dict[str, list] = {}
        previous = None
        for a in range(0, n - 1, chunk):
            b = min(a + chunk, n - 1)  # pairs a .. b-1, scans a .. b
            block = Scans(
                scans.t[a : b + 1],
                scans.ranges[a : b + 1],
                scans.angle_min,
                scans.angle_increment,
                scans.range_min,
                scans.range_max,
            )
            res = odometry(
                block,
                variant=self.variant,
                guesses=None if guesses is None else guesses[a:b],
                previous=previous,
                params=params,
            )
            if len(res.relative):
                previous = tuple(float(v) for v in res.relative[-1])
            p = np.asarray(res.poses, dtype=float)
            laser[a : b + 1] = compose(laser[a], p)
            for key, v in res.diagnostics.items():
                v = np.asarray(v)
                diag_parts.setdefault(key, []).append(v + a if key == "pair" else v)
            for key, v in res.iterations.items():
                v = np.asarray(v)
                iter_parts.setdefault(key, []).append(v + a if key == "pair" else v)
            if progress:
                progress(b - a)
        diag = {k: np.concatenate(v) for k, v in diag_parts.items()}
        iters = {k: np.concatenate(v) for k, v in iter_parts.items()}
        return laser, diag, iters


#: what each termination reason of the scan matcher means, for a failure's sentence
_REASON_WORDS = {
    "max_iterations": "stopped at the iteration cap (max_iterations {max_iterations})",
    "too_few_correspondences": "kept too few correspondences (scans that overlap too little, or a dmax too tight)",
    "oscillation": "oscillated between poses",
    "diverged": "diverged",
    "degenerate": "met a geometry that does not fix the pose (condition above max_condition)",
}


def failure_text(n: int, reasons: Any, params: Any) -> str:
    """Why a VO's scan matches all failed, from its termination reasons (most frequent first): 'all 50 scan
    matches failed: 50 stopped at the iteration cap (max_iterations 1)'."""
    counts = {str(k): int(v) for k, v in (reasons or {}).items() if k != "converged" and int(v) > 0}
    values = params if isinstance(params, dict) else {}
    parts = []
    for k, v in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0])):
        words = _REASON_WORDS.get(k, k.replace("_", " "))
        try:
            words = words.format(**values)
        except (KeyError, IndexError, ValueError):
            words = words.split(" (")[0]
        parts.append(f"{v} {words}")
    return f"all {n} scan matches failed" + (": " + ", ".join(parts) if parts else "")


def _quality(meta: dict[str, Any], diag: Mapping[str, Any], name: str) -> list[str]:
    """A VO's share of converged matches into ``meta``; when none converged, its status (``degenerate``: settled
    on a scene that does not fix the pose; ``failed``: its trajectory is its first guess) and the warning."""
    conv = np.asarray(diag.get("converged", []), dtype=bool)
    if not conv.size:
        return []
    meta["converged_ratio"] = float(conv.mean())
    if conv.any():
        return []
    degenerate = np.asarray(diag.get("reason", []), dtype=str) == "degenerate"
    if degenerate.size == conv.size and degenerate.any():
        meta["status"] = "degenerate"
        return [
            f"{name}: {int(degenerate.sum())} of its {conv.size} scan matches settled on a geometry "
            "that does not fix the pose (degenerate: a rotation or translation the scans do not "
            "observe) and none converged"
        ]
    meta["status"] = "failed"
    meta["failure"] = failure_text(int(conv.size), meta.get("reasons"), meta.get("params"))
    policy = (meta.get("params") or {}).get("guess_policy", "none")
    return [
        f"{name}: {meta['failure']}; its trajectory is its first guess ({policy}) and says nothing of the VO's accuracy"
    ]


def builtin_solutions() -> dict[str, Any]:
    sols: dict[str, Any] = {
        "ground-truth": GroundTruthSolution(),
        "encoder": PoseStreamSolution("encoder", "odom", "encoder odometry"),
        "ins": PoseStreamSolution("ins", "ins", "INS"),
    }
    for v in VO_VARIANTS + EXTRA_VO_VARIANTS:
        sols[f"vo-{v}"] = VoSolution(v)
    for name, (v, defaults) in MAP_VO.items():
        sols[name] = VoSolution(v, name, defaults)
    return sols


# ------------------------------------------------------------------------------------------ registry
_REGISTERED: dict[str, Any] = {}


def _instantiate(obj: Any, origin: str) -> Any:
    """An entry point may load an instance, a class or a factory: make an instance of it."""
    inst = obj
    if isinstance(obj, type) or (callable(obj) and not hasattr(obj, "run")):
        try:
            inst = obj()
        except Exception as exc:  # a broken plug-in must say so, not vanish
            raise NavscopeError(f"plug-in {origin}: creating it failed: {type(exc).__name__}: {exc}") from exc
    for attr in ("name", "applies", "run"):
        if not hasattr(inst, attr):
            raise NavscopeError(f"plug-in {origin}: has no {attr!r} (a solution needs name, applies and run)")
    check_name(inst.name, f"plug-in {origin}: solution")
    return inst


def register_solution(solution: Any) -> Any:
    """Register a solution in-process (an instance, a class or a factory); returns the instance.

    It then runs like the built-in ones: ``run_solutions(..., solutions=[..., solution.name])``, and by
    default on every dataset where ``applies`` is true. Built-in names cannot be taken.
    """
    inst = _instantiate(solution, repr(solution))
    if inst.name in builtin_solutions():
        raise InputError(f"solution name {inst.name!r} is a built-in solution's; choose another")
    _REGISTERED[inst.name] = inst
    return inst


def unregister_solution(name: str) -> None:
    _REGISTERED.pop(name, None)


def _entry_point_solutions() -> dict[str, Any]:
    found: dict[str, Any] = {}
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        origin = f"{ep.name} = {ep.value}"
        try:
            obj = ep.load()
        except Exception as exc:
            raise NavscopeError(
                f"plug-in {origin} (entry point group {ENTRY_POINT_GROUP}): "
                f"cannot be loaded: {type(exc).__name__}: {exc}"
            ) from exc
        inst = _instantiate(obj, origin)
        if inst.name in builtin_solutions():
            raise NavscopeError(f"plug-in {origin}: name {inst.name!r} is a built-in solution's")
        found[inst.name] = inst
    return found


def available_solutions() -> dict[str, Any]:
    """Every solution by name: built-in, then entry-point plug-ins, then those registered in-process."""
    sols = builtin_solutions()
    sols.update(_entry_point_solutions())
    sols.update(_REGISTERED)
    return sols
