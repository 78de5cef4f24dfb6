"""Shared inputs of the fault catalogue: small datasets made here (never committed binaries), and a CLI runner
that fails a test on any traceback."""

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
def small() -> "object":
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

