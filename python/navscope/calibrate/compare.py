"""``navscope compare-model``: is the testbed as hard as the robot it stands for? Every statistic of
:mod:`navscope.calibrate.stats`, a real log against simulated ones, each with a named distance set against the
same distance between two real references (the real log's two halves, and another real log of the same
scanner family when one is given), and a verdict per row.

Distances: a statistic with a distribution (the range noise, the speed, the encoder's heading error per span,
the straight share per scan, ...) by the Kolmogorov-Smirnov distance D of the samples; a positive scalar (a
rate, a share) by the log ratio |ln(sim / real)|; a signed scalar (a scale error, a drift, a time offset) by the
absolute difference in its unit. The verdict: ``agrees`` when the distance is within 1.5 times the real-vs-real
spread (or a floor: D 0.05, 10 %, or the signed statistic's own floor), ``off`` beyond it (with the factor),
``missing`` when the real log shows it and the simulated ones do not at all, ``-`` when either cannot measure it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from navscope.base.atomic import savefig
from navscope.base.atomic import write_text as write_text_atomic
from navscope.base.jsonsafe import json_safe
from navscope.calibrate.fit import load_log, split_halves
from navscope.calibrate.stats import LogStatistics, Statistic, measure
from navscope.calibrate.truth import truth_of
from navscope.calibrate.vo import is_run, run_dataset, vo_pair_errors
from navscope.dataset import Dataset
from navscope.errors import InputError
from navscope.reference.read import read_reference
from navscope.rundir import RunDir

__all__ = ["ComparisonRow", "ModelComparison", "compare_model", "COMPARISON_FORMAT_VERSION"]

COMPARISON_FORMAT_VERSION = 1
#: signed statistics, compared by difference; the floor below which a difference does not matter
SIGNED_FLOOR = {
    "odometry.distance_scale": 0.5,  # %
    "odometry.drift_deg_per_m": 0.1,
    "odometry.turn_error": 1.0,  # %
    "odometry.time_offset_s": 0.02,
}
#: geometry facts, compared by equality of value, not by spread
EXACT = ("laser.beams", "laser.fov_deg", "laser.quantization_m")
KS_FLOOR = 0.05
RATIO_FLOOR = math.log(1.1)
TOLERANCE = 1.5


@dataclass(frozen=True)
class ComparisonRow:
    name: str
    label: str
    unit: str
    real: float | None
    simulated: float | None
    distance_kind: str  #: "KS D", "log ratio", "difference", "equal"
    distance: float | None
    spread: float | None  #: the same distance between real references
    verdict: str  #: agrees, off, missing, -
    factor: float | None  #: distance / allowed

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


@dataclass(frozen=True)
class VoRow:
    """One VO solution's per-pair errors, real (against the reference) and simulated (against the truth)."""

    name: str
    real_p50_mm: float
    real_p90_mm: float
    sim_p50_mm: float
    sim_p90_mm: float
    real_p50_deg: float
    real_p90_deg: float
    sim_p50_deg: float
    sim_p90_deg: float
    real_abnormal: float  #: share of pairs beyond the floor
    sim_abnormal: float
    verdict: str  #: agrees when every p50 / p90 ratio is within VO_TOLERANCE and the abnormal share within x1.5

    def to_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}

    def ratios(self) -> dict[str, float]:
        def r(a: float, b: float) -> float:
            return b / a if a > 0 else math.inf

        return {
            "p50_mm": r(self.real_p50_mm, self.sim_p50_mm),
            "p90_mm": r(self.real_p90_mm, self.sim_p90_mm),
            "p50_deg": r(self.real_p50_deg, self.sim_p50_deg),
            "p90_deg": r(self.real_p90_deg, self.sim_p90_deg),
            "abnormal": r(self.real_abnormal, self.sim_abnormal),
        }


VO_TOLERANCE = 1.3
ABNORMAL_TOLERANCE = 1.5


@dataclass
class ModelComparison:
    format_version: int
    real: str
    simulated: list[str]
    truth: str
    rows: list[ComparisonRow] = field(default_factory=list)
    #: the statistics compared (the real log's, the simulated ones'), for the figures
    inputs: tuple[LogStatistics, list[LogStatistics]] | None = None
    #: the VO solutions' per-pair errors (when runs were given), and whether they rank alike
    vo_rows: list[VoRow] = field(default_factory=list)
    vo_floor: tuple[float, float] | None = None  #: (m, deg) beyond which a pair is abnormal
    vo_judge: str = ""  #: what judged the VO errors on either side
    ranking_real: list[str] = field(default_factory=list)
    ranking_sim: list[str] = field(default_factory=list)

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for r in self.rows:
            out[r.verdict] = out.get(r.verdict, 0) + 1
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "format_version": self.format_version,
            "real": self.real,
            "simulated": self.simulated,
            "truth": self.truth,
            "verdicts": self.counts(),
            "rows": [r.to_dict() for r in self.rows],
            "vo": {
                "floor_m_deg": list(self.vo_floor) if self.vo_floor else None,
                "judge": self.vo_judge,
                "rows": [{**r.to_dict(), "ratios": r.ratios()} for r in self.vo_rows],
                "ranking_real": self.ranking_real,
                "ranking_sim": self.ranking_sim,
                "ranking_same": self.ranking_real == self.ranking_sim if self.vo_rows else None,
            },
        }


def _finite(v: float | None) -> bool:
    return v is not None and math.isfinite(v)


def _ks(a: np.ndarray, b: np.ndarray) -> float:
    from scipy.stats import ks_2samp

    return float(ks_2samp(a, b).statistic)


def _pooled(stats: list[LogStatistics], name: str) -> Statistic | None:
    got = [
        s.stats[name] for s in stats if name in s.stats and s.stats[name].n > 0 and math.isfinite(s.stats[name].value)
    ]
    if not got:
        return None
    samples = [g.samples for g in got if g.samples is not None]
    if samples and len(samples) == len(got):
        x = np.concatenate(samples)
        first = got[0]
        return Statistic(name, first.label, first.unit, float(np.median([g.value for g in got])), int(x.size), x)
    return Statistic(name, got[0].label, got[0].unit, float(np.median([g.value for g in got])), sum(g.n for g in got))


def _distance(name: str, a: Statistic, b: Statistic) -> tuple[str, float]:
    if name in EXACT:
        return "equal", 0.0 if abs(a.value - b.value) <= 1e-9 * max(1.0, abs(a.value)) else 1.0
    if a.samples is not None and b.samples is not None and a.samples.size >= 5 and b.samples.size >= 5:
        return "KS D", _ks(a.samples, b.samples)
    if name in SIGNED_FLOOR:
        return "difference", abs(a.value - b.value)
    if a.value > 0 and b.value > 0:
        return "log ratio", abs(math.log(b.value / a.value))
    return "log ratio", math.inf if (a.value > 0) != (b.value > 0) else 0.0


def _floor(kind: str, name: str) -> float:
    return {"KS D": KS_FLOOR, "log ratio": RATIO_FLOOR, "difference": SIGNED_FLOOR.get(name, 0.0), "equal": 0.0}[kind]


def _measure_log(
    log: str | Path | Dataset, reference: str | Path | None, topics: Any = None
) -> tuple[Dataset, Any, LogStatistics, str]:

    own_reference = None
    if not isinstance(log, Dataset) and is_run(log):  # a run folder: its dataset, and its reference
        if reference is None and RunDir(log).reference_dir.is_dir():
            own_reference = log
        log = run_dataset(log)
    ds, source = load_log(log, topics=topics)
    # a run's own reference stands for the truth only where its dataset has none (a simulated run keeps its
    # ground truth for the statistics; its reference judges its VO alike, _compare_vo)
    if reference is None and own_reference is not None and ds.ground_truth is None:
        reference = own_reference
    truth = truth_of(ds, reference)
    return ds, truth, measure(ds, truth, source), source


def compare_model(
    real: str | Path | Dataset,
    simulated: list[str | Path | Dataset],
    reference: str | Path | None = None,
    peer: str | Path | Dataset | None = None,
    peer_reference: str | Path | None = None,
    topics: Any = None,
) -> ModelComparison:
    """Compare the statistics of ``simulated`` logs (pooled) with those of the ``real`` one (``reference``: the
    run folder with the per-pair reference built on it). ``peer``: another real log of the same scanner family
    (with ``peer_reference``), whose distance to ``real`` joins the halves' in the spread."""
    if not simulated:
        raise InputError("compare-model: give at least one simulated log to compare with the real one")
    ds, truth, real_st, real_src = _measure_log(real, reference, topics)
    halves = [measure(d, t, f"{real_src} (half {i + 1})") for i, (d, t) in enumerate(split_halves(ds, truth))]
    peer_st = _measure_log(peer, peer_reference, topics)[2] if peer is not None else None
    sims = []
    names = []
    for s in simulated:
        _, _, st, src = _measure_log(s, None, topics)
        sims.append(st)
        names.append(src)
    out = ModelComparison(COMPARISON_FORMAT_VERSION, real_src, names, real_st.truth_kind, inputs=(real_st, sims))
    for name, a in real_st.stats.items():
        b = _pooled(sims, name)
        row_real = a.value if math.isfinite(a.value) else None
        row_sim = b.value if b is not None else None
        if b is None or not math.isfinite(a.value) or a.n == 0:
            out.rows.append(ComparisonRow(name, a.label, a.unit, row_real, row_sim, "-", None, None, "-", None))
            continue
        kind, dist = _distance(name, a, b)
        spreads = []
        h0, h1 = halves[0].stats.get(name), halves[1].stats.get(name)
        if h0 is not None and h1 is not None and h0.n and h1.n and math.isfinite(h0.value) and math.isfinite(h1.value):
            spreads.append(_distance(name, h0, h1)[1])
        if peer_st is not None and name in peer_st.stats and peer_st.stats[name].n:
            spreads.append(_distance(name, a, peer_st.stats[name])[1])
        spread = max(spreads) if spreads else None
        allowed = max(TOLERANCE * (spread if spread is not None and math.isfinite(spread) else 0.0), _floor(kind, name))
        if kind == "equal":
            verdict, factor = ("agrees" if dist == 0 else "off"), None
        elif a.value > 0 and b.value == 0 and kind == "log ratio":
            verdict, factor = "missing", None
        else:
            factor = dist / allowed if allowed > 0 else (0.0 if dist == 0 else math.inf)
            verdict = "agrees" if factor <= 1.0 else "off"
        out.rows.append(
            ComparisonRow(
                name,
                a.label,
                a.unit,
                row_real,
                row_sim,
                kind,
                dist if math.isfinite(dist) else None,
                spread,
                verdict,
                factor if factor is not None and math.isfinite(factor) else None,
            )
        )

    if not isinstance(real, Dataset) and is_run(real):
        sim_runs = [s for s in simulated if not isinstance(s, Dataset) and is_run(s)]
        if sim_runs:
            _compare_vo(out, Path(real), [Path(s) for s in sim_runs])
    return out


def _compare_vo(out: ModelComparison, real_run: Path, sim_runs: list[Path]) -> None:

    ref = read_reference(real_run)
    floor = (ref.summary.floor_m, ref.summary.floor_deg) if ref is not None else (0.01, 0.5)
    out.vo_floor = floor
    real = vo_pair_errors(real_run)
    # judged as the real log is: against a reference built from the scans, where every simulated run has one
    # (its own noise then counts on both sides); else against the truth
    like = ref is not None and all(RunDir(r).reference_dir.is_dir() for r in sim_runs)
    out.vo_judge = "per-pair reference, both sides" if like else "reference (real) / ground truth (simulated)"
    sims: dict[str, list[Any]] = {}
    for r in sim_runs:
        for name, e in vo_pair_errors(r, judge="reference" if like else "truth").items():
            sims.setdefault(name, []).append(e)

    def abnormal(t: np.ndarray, r: np.ndarray) -> float:
        return float(np.mean((t > floor[0]) | (r > floor[1]))) if t.size else float("nan")

    for name in sorted(set(real) & set(sims)):
        a = real[name]
        bt = np.concatenate([e.trans_m for e in sims[name]])
        br = np.concatenate([e.rot_deg for e in sims[name]])
        if not a.trans_m.size or not bt.size:
            continue
        row = VoRow(
            name,
            1e3 * float(np.median(a.trans_m)),
            1e3 * float(np.percentile(a.trans_m, 90)),
            1e3 * float(np.median(bt)),
            1e3 * float(np.percentile(bt, 90)),
            float(np.median(a.rot_deg)),
            float(np.percentile(a.rot_deg, 90)),
            float(np.median(br)),
            float(np.percentile(br, 90)),
            abnormal(a.trans_m, a.rot_deg),
            abnormal(bt, br),
            "",
        )
        q = row.ratios()
        ok = all(1 / VO_TOLERANCE <= q[k] <= VO_TOLERANCE for k in ("p50_mm", "p90_mm", "p50_deg", "p90_deg"))
        both_clean = row.real_abnormal == 0 and row.sim_abnormal == 0
        ok_ab = both_clean or (1 / ABNORMAL_TOLERANCE <= q["abnormal"] <= ABNORMAL_TOLERANCE)
        out.vo_rows.append(VoRow(**{**row.to_dict(), "verdict": "agrees" if ok and ok_ab else "off"}))

    def rank(key: str) -> list[str]:
        return [r.name for r in sorted(out.vo_rows, key=lambda r: getattr(r, key))]

    out.ranking_real = rank("real_p50_mm")
    out.ranking_sim = rank("sim_p50_mm")


def write_comparison(result: ModelComparison, out_dir: str | Path) -> Path:
    """``out_dir``/comparison.json (written atomically); returns its path."""

    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    p = d / "comparison.json"
    write_text_atomic(p, json.dumps(json_safe(result.to_dict()), indent=2))
    if result.inputs is not None:
        write_figures(result.inputs, d / "figures")
    return p


def write_figures(comparison_inputs: tuple[LogStatistics, list[LogStatistics]], out_dir: Path) -> list[Path]:
    """A figure per distribution statistic: the real log's histogram over the simulated ones'."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    real, sims = comparison_inputs
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, a in real.stats.items():
        b = _pooled(sims, name)
        if a.samples is None or b is None or b.samples is None:
            continue
        fig, ax = plt.subplots(figsize=(5, 3.2))
        hi = float(np.percentile(np.concatenate([a.samples, b.samples]), 99))
        lo = float(min(a.samples.min(), b.samples.min()))
        bins = np.linspace(lo, hi if hi > lo else lo + 1, 40).tolist()
        ax.hist(a.samples, bins=bins, density=True, alpha=0.55, label="real")
        ax.hist(b.samples, bins=bins, density=True, alpha=0.55, label="simulated")
        ax.set_xlabel(f"{a.label} ({a.unit})" if a.unit else a.label)
        ax.legend()
        fig.tight_layout()
        p = out_dir / f"{name}.png"
        savefig(fig, p, dpi=100)
        plt.close(fig)
        paths.append(p)
    return paths
