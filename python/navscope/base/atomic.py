"""Atomic output: every file navscope writes is written to a temporary name next to it, then renamed.

A reader (or a later stage) therefore sees either the previous complete file or the new complete one, never a
half-written file; a write that fails (full disk, a bad value half way, an interrupt) leaves the previous file
as it was and removes its temporary. The temporary keeps the target's suffix (``.name.tmp-XXXXXX.parquet``),
so libraries that choose a format by the file name (matplotlib, numpy's ``savez``) write the right one.

- :func:`atomic_path` gives the temporary path to write, and renames it over the target on success;
- :func:`write_text` / :func:`write_bytes` are the one-call forms;
- :func:`atomic_dir` does the same for a folder that is written as a whole (a ROS 2 bag, a run directory's
  new content): it is built under a temporary name next to the target and renamed into place on success.

``OSError`` (no permission, a path below a file, a full disk) propagates with its ``filename``; the CLI turns it
into a message naming the path.
"""

from __future__ import annotations

import os
import secrets
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Protocol

__all__ = ["atomic_path", "atomic_dir", "write_text", "write_bytes", "temp_sibling", "savefig"]


def temp_sibling(path: str | Path, tag: str = "tmp") -> Path:
    """A fresh, unused name in ``path``'s folder: ``.<name>.<tag>-<random><suffix>``."""
    path = Path(path)
    suffix = "".join(path.suffixes[-2:]) if path.name.endswith(".gz") else path.suffix
    while True:
        cand = path.with_name(f".{path.name}.{tag}-{secrets.token_hex(4)}{suffix}")
        if not os.path.lexists(cand):
            return cand


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on a clean exit it replaces ``path``, on an error it is removed.

    The parent folder is created when missing. The target's permissions are those of a new file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_sibling(path)
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(2, "the writer did not create its file", str(tmp))
        os.replace(tmp, path)
    except OSError as exc:
        _remove(tmp)
        raise _named(exc, tmp, path) from exc
    except BaseException:
        _remove(tmp)
        raise


def _named(exc: OSError, tmp: Path, path: Path) -> OSError:
    """``exc`` naming the target: a full disk or a read-only folder raises without a file name from most
    writers (numpy, pyarrow, matplotlib), or with the temporary's, which the user never sees."""
    if exc.filename is not None and str(exc.filename) != str(tmp):
        return exc
    why = exc.strerror or str(exc) or type(exc).__name__
    try:
        return type(exc)(exc.errno, why, str(path))
    except Exception:  # a subclass with another signature
        return OSError(exc.errno, why, str(path))


def write_text(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically; returns ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding=encoding)
    return path


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return path


@contextmanager
def atomic_dir(path: str | Path, create: bool = True, keep_name: bool = False) -> Iterator[Path]:
    """Yield a temporary folder next to ``path`` (created when ``create``, else only named, for writers that
    create their folder themselves); on a clean exit it is renamed to ``path``, which must not exist then or
    be an empty folder. On an error the temporary folder is removed and ``path`` is untouched.

    ``keep_name``: the temporary folder has ``path``'s own name, inside a hidden staging folder next to it (for
    writers that name their files after their folder, such as a ROS 2 bag's storage file).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stage = temp_sibling(path)
    if keep_name:
        stage.mkdir()
        tmp = stage / path.name
    else:
        tmp = stage
    if create:
        tmp.mkdir()
    try:
        yield tmp
        if path.is_dir() and not path.is_symlink() and not any(path.iterdir()):
            path.rmdir()
        os.rename(tmp, path)
    except BaseException:
        _remove(stage)
        raise
    if keep_name:
        _remove(stage)


def _remove(p: Path) -> None:
    try:
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        elif os.path.lexists(p):
            p.unlink()
    except OSError:
        pass


class _Figure(Protocol):
    """What :func:`savefig` needs of a figure (a matplotlib ``Figure``)."""

    def savefig(self, fname: Any, **kwargs: Any) -> Any: ...


def savefig(fig: _Figure, path: str | Path, **kwargs: object) -> Path:
    """``fig.savefig(path, **kwargs)`` (matplotlib) written atomically; the format follows ``path``'s suffix."""
    path = Path(path)
    kwargs.setdefault("format", path.suffix.lstrip(".") or "png")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, **kwargs)
    return path
