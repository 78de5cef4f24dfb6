"""A deterministic sequence of monitor inputs (no simulation): a robot driving with every kind of event the
meta-data monitor knows injected (low valid ratio, rejection spikes, iteration caps, oscillations, failed
matches, residual jumps, a degenerate stretch, dropouts, a frozen scan, a tilt, wheel slip, a wall contact, an
odometry stall, an INS fault). Shared by the monitor's regression test and the script that saved its
expectation."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def monitor_sequence(n: int = 600, seed: int = 7) -> list[dict[str, Any]]:
    rng = np.random.default_rng(seed)
    out: list[dict[str, Any]] = []
    for i in range(n):
        t = 0.1 * (i + 1)
        v = 0.05 + 0.01 * math.sin(0.05 * i)
        w = 0.02 * math.sin(0.03 * i)
        body = np.array([v, 0.0, w])
        vo = body + rng.normal(0, [0.001, 0.001, 0.0005])
        enc = body + rng.normal(0, [0.0015, 0.0015, 0.001])
        ins = body + rng.normal(0, [0.001, 0.001, 0.0005])
        meta: dict[str, Any] = {
            "t": t,
            "t_prev": t - 0.1,
            "n_points": float(360 - rng.integers(0, 10)),
            "n_valid": 0.0,
            "valid_ratio": float(0.9 + rng.normal(0, 0.02)),
            "rejection_ratio": float(abs(0.05 + rng.normal(0, 0.01))),
            "residual": float(abs(0.01 + rng.normal(0, 0.001))),
            "reason": "converged",
            "eig0": float(30 + rng.normal(0, 2)),
            "condition": float(8 + rng.normal(0, 1)),
            "weak_world_x": 1.0,
            "weak_world_y": 0.0,
            "weak_theta": 0.1,
            "dx": float(vo[0]),
            "dy": float(vo[1]),
            "dtheta": float(vo[2]),
            "guess_dx": float(enc[0]),
            "guess_dy": float(enc[1]),
            "guess_dtheta": float(enc[2]),
        }
        vf: float | None = float(0.95 + rng.normal(0, 0.01))
        tilt: float | None = float(rng.normal(0, 0.005))
        frozen = False
        if 60 <= i < 66:
            meta["valid_ratio"] = 0.15
        if 80 <= i < 85:
            meta["rejection_ratio"] = 0.45
        if i in (100, 130, 131, 132, 133):
            meta["reason"] = "max_iterations"
        if i in (150, 151, 152, 153):
            meta["reason"] = "oscillation"
        if i in (170, 171):
            meta["reason"] = "too_few_correspondences"
        if 190 <= i < 194:
            meta["residual"] = 0.08
        if 210 <= i < 240:
            meta["condition"] = 300.0 + 10 * (i - 210)
            meta["eig0"] = 0.5
            meta["weak_world_x"], meta["weak_world_y"] = 0.0, 1.0
        if 250 <= i < 254:
            vf = 0.05
        if 260 <= i < 265:
            meta["n_points"] = 90.0
        if i == 275:
            frozen = True
        if 290 <= i < 296:
            tilt = 0.12
        if 320 <= i < 328:
            enc = enc + np.array([0.08, 0.0, 0.0])  # wheel slip
        if 350 <= i < 356:
            enc = np.array([0.12, 0.0, 0.0])  # wall contact: the encoder counts, VO and the INS are still
            vo = rng.normal(0, [0.0005, 0.0005, 0.0002])
            ins = rng.normal(0, [0.0005, 0.0005, 0.0002])
        if 380 <= i < 386:
            enc = np.zeros(3)  # an odometry stall ...
        if i == 386:
            enc = body * 7  # ... and the jump that catches up
        if 420 <= i < 426:
            ins = ins + np.array([0.0, 0.1, 0.05])  # an INS fault
        if 450 <= i < 456:
            vo = vo + np.array([0.1, 0.05, 0.0])  # the VO is the odd one out
            meta["dx"], meta["dy"] = float(vo[0]), float(vo[1])
        if 480 <= i < 484:
            meta["valid_ratio"] = 0.1
            vf = 0.05
        meta["n_valid"] = round(meta["valid_ratio"] * meta["n_points"])
        out.append(
            {
                "meta": meta,
                "encoder_inc": None if 500 <= i < 510 else tuple(float(x) for x in enc),
                "ins_inc": None if 530 <= i < 540 else tuple(float(x) for x in ins),
                "vo_inc": tuple(float(x) for x in vo) if i % 2 else None,
                "valid_fraction": None if 560 <= i < 565 else vf,
                "tilt": None if 570 <= i < 575 else tilt,
                "pose": (0.1 * i, 0.0, 0.0),
                "frozen": frozen,
            }
        )
    return out


def run_monitor(monitor_cls: Any, seq: list[dict[str, Any]]) -> dict[str, Any]:
    """The events and, per step, the indicator strengths, votes, evidence, values and stressors (rounded)."""
    m = monitor_cls(solution="vo", mount=(0.1, 0.0, 0.0))
    events: list[dict[str, Any]] = []
    steps: list[Any] = []

    def r(x: float) -> float | None:
        return round(float(x), 9) if math.isfinite(x) else None

    for kw in seq:
        events += m.update(**kw)
        st = m.last
        steps.append(
            {
                "indicators": {s: {k: r(v) for k, v in d.items()} for s, d in st.indicators.items()},
                "votes": {s: {k: r(v) for k, v in d.items()} for s, d in st.votes.items()},
                "evidence": {k: [r(x) for x in v] for k, v in st.evidence.items()},
                "values": {k: r(v) for k, v in st.values.items()},
                "stressors": list(st.stressors),
            }
        )
    events += m.flush()
    return {"events": events, "steps": steps}
