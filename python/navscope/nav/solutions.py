"""Navigation solutions: the built-in ones, the plug-in interface and the registry that finds them.

A solution is any object with

- ``name`` (str): the name in the run directory (letters, digits, ``.``, ``_``, ``-``);
- ``applies(dataset) -> bool``: whether it can run on a dataset (e.g. it needs scans);
- ``run(dataset, config) -> Trajectory | SolutionOutput | (Trajectory, diagnostics)``: its estimate of the
  robot's body pose over time, in any world frame (the run anchors every solution at the ground-truth pose
  at its first stamp), and optionally per-step diagnostics (a mapping of equal-length columns with ``t``).

Plug-ins are found through the entry-point group ``navscope.solutions`` (each entry point loads a class, a
factory function or an instance) or registered in-process with :func:`register_solution`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from typing import Any, Protocol, runtime_checkable

import numpy as np

from navscope.dataset import Dataset, PoseStream
from navscope.errors import InputError, NavscopeError
from navscope.matching import EXTRA_VARIANTS, VARIANTS
from navscope.nav.interlace import estimate_interlace
from navscope.nav.poses import poses_at
from navscope.safepath import check_name as _check_name
from navscope.trajectory import Trajectory, compose, inverse, relative

__all__ = [
    "Solution",
    "SolutionOutput",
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


@runtime_checkable
class Solution(Protocol):
    """What a navigation solution provides (built-in or plug-in)."""

    name: str

    def applies(self, dataset: Dataset) -> bool: ...

    def run(self, dataset: Dataset, config: Mapping[str, Any]) -> Any: ...


@dataclass
class SolutionOutput:
    """A solution's result: its trajectory, and optionally per-step diagnostics and per-iteration tables.

    ``diagnostics`` and ``iterations`` are mappings of equal-length columns (numpy arrays or lists) and should
    carry a ``t`` column (seconds); ``meta`` goes into run.json under the solution's name.
    """

    trajectory: Trajectory
    diagnostics: Mapping[str, Any] | None = None
    iterations: Mapping[str, Any] | None = None
    meta: dict[str, Any] = field(default_factory=dict)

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


def check_name(name: str, what: str = "solution") -> str:
    """A solution name given on the command line or by a plug-in (:func:`navscope.safepath.check_name`)."""
    return _check_name(name, what)


# ------------------------------------------------------------------------------------------ pose helpers
# ------------------------------------------------------------------------------------------ built-ins
class PoseStreamSolution:
    """A solution that is a pose stream of the dataset: ``encoder`` (odom), ``ins``, ``ground-truth``."""

    def __init__(self, name: str, stream: str, what: str):
        self.name = name
        self.stream = stream
        self.what = what

    def applies(self, dataset: Dataset) -> bool:
        s = getattr(dataset, self.stream)
        return s is not None and len(s) > 0

    def why_not(self, dataset: Dataset) -> str:
        return f"the dataset has no {self.what} stream"

    def run(self, dataset: Dataset, config: Mapping[str, Any]) -> SolutionOutput:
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
    """The interlace estimate of a dataset (:func:`navscope.nav.interlace.estimate_interlace`), computed once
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
    the laser mount. The first guess per scan pair (in the earlier laser frame) is, by ``guess``: ``robust``
    (default) the encoder increment, and where it disagrees with the constant-velocity prediction also that
    and zero motion, the best match kept (``IcpParams.guess_policy``); ``encoder`` the odometry increment
    between the scan times (interpolated, converted to the laser frame); ``constant-velocity`` the previous
    VO increment (per step, not per second: scaling it by the ratio of the scan intervals made Intel far
    worse, its stamps being unreliable); ``none`` zero. Without encoder odometry, ``robust`` and ``encoder``
    fall back to ``constant-velocity`` and ``none``.

    The log's interlace estimate (:mod:`navscope.nav.interlace`) sets ``sweeps`` unless the configuration
    does; it is written to run.json with the effective parameters and the count of each stop reason.
    """

    def __init__(self, variant: str, name: str | None = None, defaults: Mapping[str, Any] | None = None):
        self.variant = variant
        self.name = name or f"vo-{variant}"
        # parameters of this solution on top of the variant's defaults (a local-map solution's map policy)
        self.defaults = dict(defaults or {})

    def applies(self, dataset: Dataset) -> bool:
        return dataset.scans is not None and len(dataset.scans) >= 2

    def why_not(self, dataset: Dataset) -> str:
        return "the dataset has fewer than two laser scans"

    def encoder_guesses(self, dataset: Dataset) -> np.ndarray:
        scans = dataset.scans
        assert scans is not None and dataset.odom is not None  # applies() and run() checked them
        mount = np.asarray(dataset.laser_mount, dtype=float)
        odo = poses_at(dataset.odom.t, dataset.odom.poses, scans.t)
        return _mount_conj(mount, relative(odo[:-1], odo[1:]))

    def run(self, dataset: Dataset, config: Mapping[str, Any]) -> SolutionOutput:
        scans = dataset.scans
        if scans is None:
            raise InputError(f"{self.name}: {self.why_not(dataset)}")
        params = {**self.defaults, **config.get("params", {})}
        if config.get("map") is not None:
            params["map"] = config["map"]
        guess = config.get("guess", "robust")
        progress: Callable[[int], None] | None = config.get("progress")
        mount = np.asarray(dataset.laser_mount, dtype=float)
        has_odom = dataset.odom is not None and len(dataset.odom) > 0
        if guess not in ("robust", "encoder", "constant-velocity", "none"):
            raise InputError(f"unknown guess {guess!r}; use robust, encoder, constant-velocity or none")
        guesses = None
        if guess in ("robust", "encoder") and has_odom:
            guesses = self.encoder_guesses(dataset)
            used = guess
        elif guess == "robust":
            used = "constant-velocity"
        elif guess == "encoder":
            used = "none"
        else:
            used = guess
        params["guess_policy"] = used
        interlace = interlace_of(dataset)
        if "sweeps" not in params:
            params["sweeps"] = int(interlace["sweeps"])
        local_map: dict[str, Any] | None = None
        if params.get("map", "none") == "local":
            laser, diag, iters, local_map = self._mapped(scans, guesses, params, progress)
        else:
            laser, diag, iters = self._chunked(scans, guesses, params, progress)
        # laser poses L_k (first = identity) -> body poses in the first body frame: M * L_k * inverse(M)
        body = compose(compose(mount, laser), inverse(mount))
        traj = Trajectory(scans.t.copy(), body, name=self.name)
        diag["t"] = scans.t[1:].copy()
        diag["t_prev"] = scans.t[:-1].copy()
        if "pair" in iters and len(iters["pair"]):
            iters["t"] = scans.t[np.asarray(iters["pair"], dtype=int) + 1]
        else:
            iters["t"] = np.zeros(0)
        from navscope.config import IcpParams

        effective = (
            IcpParams.for_variant(self.variant, **params).model_dump()
            if self.variant in _CORE_DEFAULTS()
            else IcpParams.make(**params).model_dump()
        )
        reasons = {
            str(k): int(v) for k, v in zip(*np.unique(np.asarray(diag["reason"], dtype=str), return_counts=True))
        }
        hyp = {
            str(k): int(v) for k, v in zip(*np.unique(np.asarray(diag["hypothesis"], dtype=str), return_counts=True))
        }
        meta = {
            "variant": self.variant,
            "guess": used,
            "params": effective,
            "overrides": params,
            "interlace": interlace,
            "reasons": reasons,
            "max_iterations_pairs": reasons.get("max_iterations", 0),
            "failed_pairs": int(np.sum(~np.asarray(diag["converged"], dtype=bool))),
            "hypotheses": {
                "winners": hyp,
                "pairs_matched_more_than_once": int(np.sum(np.asarray(diag["hypotheses"]) > 1)),
            },
        }
        if local_map is not None:
            meta["local_map"] = local_map
        return SolutionOutput(traj, diag, iters, meta=meta)

    def _mapped(self, scans, guesses, params, progress, chunk: int = 400):
        """Odometry against a local map (``navscope._core.MapOdometry``), in blocks of scans so that the
        progress bar moves; the map carries over from block to block (the result of one call)."""
        from navscope import _core
        from navscope.config import IcpParams

        n = len(scans)
        p = IcpParams.for_variant(self.variant, **params).to_core()
        m = _core.MapOdometry(self.variant, p)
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
        import navscope
        from navscope.dataset import Scans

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
            res = navscope.odometry(
                block,
                variant=self.variant,
                guesses=None if guesses is None else guesses[a:b],
                previous=previous,
                **params,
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


def _CORE_DEFAULTS() -> dict[str, Any]:
    from navscope.config import VARIANT_DEFAULTS

    return VARIANT_DEFAULTS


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
