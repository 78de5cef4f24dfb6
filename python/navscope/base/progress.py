"""The one progress signature of the package: ``progress(stage, done, total)``.

A library function that takes long accepts ``progress: Progress | None`` and calls it as its work advances:
``stage`` names the unit of work (``"simulate"``, a solution's name, ``"meta-data"``, ``"trials"`` ...), ``done``
and ``total`` count that stage's steps in the stage's own unit (simulated seconds, scan pairs, trials), and
the last call of a stage that finished has ``done == total``. Nothing in the library draws or prints: the
command line turns these calls into progress bars (``navscope.cli.present.ProgressBars``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from navscope.errors import ConfigError

__all__ = ["Progress", "checked_progress"]

#: ``progress(stage, done, total)``
Progress = Callable[[str, int, int], None]


def checked_progress(progress: Any, where: str) -> Progress | None:
    """``progress`` as a callback, or None for no progress (``None`` or ``False``); a ConfigError otherwise
    (``True`` among them: the library draws no bars of its own)."""
    if progress is None or progress is False:
        return None
    if not callable(progress):
        raise ConfigError(
            f"{where}: progress={progress!r}: expected a callback progress(stage, done, total) or None "
            "(the library draws no progress bars; the command line builds them from the callback)"
        )
    return progress
