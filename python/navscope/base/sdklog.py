"""The write errors of the Foxglove SDK's MCAP writer, which it logs instead of raising: the one collector that
the dataset writer (:mod:`navscope.io.mcap_io`) and the Foxglove export (:mod:`navscope.foxglove.export`) use."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["sdk_write_errors"]


@contextmanager
def sdk_write_errors(got: list[str]) -> Iterator[None]:
    """The errors the SDK logs while writing (``foxglove.log_sink_set``: "error logging message: ... No space
    left on device"), collected into ``got`` rather than printed once per message."""
    import logging

    class _Collect(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            got.append(record.getMessage().removeprefix("error logging message: "))

    log = logging.getLogger("foxglove.log_sink_set")
    handler, propagate = _Collect(level=logging.WARNING), log.propagate
    log.addHandler(handler)
    log.propagate = False
    try:
        yield
    finally:
        log.removeHandler(handler)
        log.propagate = propagate
