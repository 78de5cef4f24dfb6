"""Helpers of the fault catalogue's tests (inputs are made by the tests, never committed)."""

from __future__ import annotations

from pathlib import Path

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
INTEL = DATA / "intel-lab" / "intel.clf"
HOKUYO = DATA / "ccny-hokuyo"


def clf_lines(path: Path) -> list[str]:
    return path.read_text(encoding="latin-1").splitlines()


def flaser_index(lines: list[str], k: int = 0) -> int:
    """Index of the k-th FLASER line."""
    return [i for i, ln in enumerate(lines) if ln.startswith("FLASER")][k]


def write_lines(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n", encoding="latin-1")
    return path
