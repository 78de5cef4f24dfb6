"""The fault catalogue of issue 15, kept as tests: each case is a test whose input the test makes (from a small
synthetic or simulated dataset, or from the shared real logs, skipped when they are absent), never a committed
binary. Every case ends in the right result or a clear error (an InputError / ConfigError, exit code 2, a
message naming the file, the line or record and the field), never a traceback.

- data lost (items 1, 2): test_data_lost.py (a failing re-run keeps the earlier run; convert onto its input;
  the atomic writer);
- silently wrong (items 3, 5, 6): test_silently_wrong.py (the ROS 2 bag of a simulated MCAP; world files;
  report and analyze input);
- unclear (items 8, 9, 10): test_unclear.py (markup; the operating system's errors; logs, configs, campaigns,
  corrupt and cut MCAP files and bags refused up front; ``run --lenient``);
- round trips: test_roundtrip.py (MCAP -> ROS 2 bag -> MCAP, CARMEN -> each format, as properties);
- fuzzers: test_fuzz.py (CARMEN lines, MCAP bytes, world YAML).

The scan matcher's cases (items 4 and 7: dense scans, degenerate input) are the core's and are tested there.

This file holds the shared inputs and a CLI runner that fails a test on any traceback."""

from __future__ import annotations

import traceback
from pathlib import Path

import pytest
from typer.testing import CliRunner

from navscope.io import save
from navscope.io.synthetic import synthetic_dataset


class Cli:
    """``navscope ...`` in-process; ``run`` returns (exit code, everything printed)."""

    def __init__(self) -> None:
        self.runner = CliRunner()

    def run(self, *args: str) -> tuple[int, str]:
        from navscope.cli import app

        res = self.runner.invoke(app, [str(a) for a in args], catch_exceptions=True)
        if res.exception is not None and not isinstance(res.exception, SystemExit):
            tb = "".join(traceback.format_exception(res.exception))
            pytest.fail(f"navscope {' '.join(map(str, args))} raised instead of exiting with a message:\n{tb}")
        return res.exit_code, res.output

    def fails(self, *args: str) -> str:
        """Exit code 2 with a one-line ``error:`` message; the message (unwrapped) is returned."""
        code, out = self.run(*args)
        assert code == 2, f"exit code {code}, output:\n{out}"
        assert "error:" in out and "Traceback" not in out, out
        return out


@pytest.fixture(scope="session")
def cli() -> Cli:
    return Cli()


@pytest.fixture(scope="session")
def small() -> object:
    """A small synthetic dataset with every stream, metadata, world text and events."""
    return synthetic_dataset(n_scans=30, n_beams=61, seed=4)


@pytest.fixture(scope="session")
def small_clf(small, tmp_path_factory) -> Path:
    return save(small, tmp_path_factory.mktemp("clf") / "small.clf")


@pytest.fixture(scope="session")
def sim_mcap(tmp_path_factory) -> Path:
    """A short simulated dataset (box-room, 2 s) as the simulator writes it."""
    from navscope.sim import simulate_to_file

    return simulate_to_file("box-room", seed=2, duration=2.0, out=tmp_path_factory.mktemp("sim") / "sim.mcap")
