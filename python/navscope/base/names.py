"""One name per solution, whatever command it is given to.

A solution has one name (``ground-truth``, ``encoder``, ``ins``, ``vo-<association>-<threshold>``, a plug-in's
own). Every command accepts the same aliases for it and says "did you mean" on a typo:

* the VO variant alone, as the core names it (``plicp-at`` for ``vo-plicp-at``), and the solution's name
  where a command takes a variant (``analyze --variants vo-plicp-at``);
* any case, and ``_`` or spaces for ``-`` (``VO_PLICP_AT``);
* ``gt`` and ``truth`` for ``ground-truth``; ``odometry``, ``odom`` and ``wheels`` for ``encoder``.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

from navscope.errors import ConfigError

__all__ = ["ALIASES", "canonical_solution", "canonical_variant", "split_names"]

ALIASES = {
    "gt": "ground-truth",
    "truth": "ground-truth",
    "groundtruth": "ground-truth",
    "odometry": "encoder",
    "odom": "encoder",
    "wheels": "encoder",
}


def split_names(names: str | Iterable[str] | None) -> list[str] | None:
    """A comma-separated string or a sequence as a list of stripped, non-empty names (None stays None)."""
    if names is None:
        return None
    items = names.split(",") if isinstance(names, str) else [str(n) for n in names]
    return [n.strip() for n in items if n.strip()]


def _norm(name: str) -> str:
    return "-".join(name.strip().lower().replace("_", "-").split())


def _bare(name: str) -> str:
    return name[3:] if name.startswith("vo-") else name


def _suggest(name: str, known: Iterable[str]) -> str:
    """ "; did you mean X?" with the closest known names, compared without the shared ``vo-`` prefix."""
    known = list(known)
    by_bare: dict[str, str] = {}
    for k in known:
        by_bare.setdefault(_bare(k), k)
    close = difflib.get_close_matches(_bare(_norm(name)), list(by_bare), n=2, cutoff=0.7)
    return f"; did you mean {' or '.join(by_bare[c] for c in close)}?" if close else ""


def canonical_solution(name: str, known: Iterable[str], what: str = "solution") -> str:
    """The solution's one name among ``known`` for ``name`` or one of its aliases (see the module docstring);
    a ConfigError naming the known ones, with the closest ones suggested, for anything else."""
    known = list(known)
    if name in known:
        return name
    n = _norm(name)
    for cand in (n, ALIASES.get(n.replace("-", ""), ""), ALIASES.get(n, ""), f"vo-{n}"):
        if cand and cand in known:
            return cand
    raise ConfigError(f"unknown {what} {name!r}{_suggest(name, known)} (known: {', '.join(known)})")


def canonical_variant(name: str, variants: Iterable[str]) -> str:
    """The core's variant name (``plicp-at``) for ``name``, ``vo-plicp-at`` or an alias of either; a
    ConfigError with "did you mean" for anything else."""
    variants = list(variants)
    n = _norm(name)
    n = n[3:] if n.startswith("vo-") else n
    if n in variants:
        return n
    raise ConfigError(
        f"unknown VO variant {name!r}{_suggest(name, [f'vo-{v}' for v in variants])} (known: {', '.join(variants)}, "
        "with or without the vo- of the solution's name)"
    )
