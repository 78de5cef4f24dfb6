"""Test-suite settings shared by every test module."""

import os

from hypothesis import settings

# CI runs the property tests derandomised, so that a run is repeatable; locally they explore new examples.
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def simulated_run(tmp_path_factory):
    """One short run of the whole demo pipeline (testbed, solutions, evaluation, singularities, figures, report)
    shared by every test of the session that needs a real run."""
    demo = pytest.importorskip("navscope.demo", reason="the demo pipeline is not installed")
    try:
        from navscope.sim import simulate_to_file  # noqa: F401
    except ImportError as exc:  # pragma: no cover - a partial build
        pytest.skip(f"the testbed is not available: {exc}")
    out = tmp_path_factory.mktemp("demo")
    result = demo.run_demo(out, duration=20.0, seed=1, progress=False)
    result["run"].joinpath("demo-result.txt").write_text(repr(result["timings"]), encoding="utf-8")
    return result["run"]
