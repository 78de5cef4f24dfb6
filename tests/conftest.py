"""Test-suite settings shared by every test module."""

import os

import pytest
from hypothesis import settings

# CI runs the property tests derandomised, so that a run is repeatable; locally they explore new examples.
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


@pytest.fixture(scope="session")
def readme_run(tmp_path_factory):
    """The README's step-by-step block, run as written in a directory laid out like the clone; its RUN
    directory (the CLI's path to the demo's results) is shared by every test of the session that needs a real
    run. The commands' output is kept in RUN/readme-stdout.txt and RUN/readme-stderr.txt."""
    import test_readme

    cwd = tmp_path_factory.mktemp("readme")
    res = test_readme.run_block(test_readme.shell_block("navscope simulate --world dm-mapping"), cwd)
    (cwd / "RUN" / "readme-stderr.txt").write_text(res.stderr, encoding="utf-8")
    (cwd / "RUN" / "readme-stdout.txt").write_text(res.stdout, encoding="utf-8")
    return cwd / "RUN"


@pytest.fixture(scope="session")
def simulated_run(readme_run):
    """A short simulated run through the whole pipeline: the README's step-by-step run."""
    return readme_run


@pytest.fixture(scope="session")
def intel_excerpt(tmp_path_factory):
    """The first 400 scans of the Intel log (no ground truth), the encoder and two VO variants, evaluated with
    its relations and with its singularities; skipped where the real logs are absent."""
    from pathlib import Path

    data = Path(__file__).resolve().parents[2] / "shared" / "data" / "intel-lab"
    clf, rel = data / "intel.clf", data / "intel.relations"
    if not clf.is_file() or not rel.is_file():
        pytest.skip(f"real data not available: {data} is absent")
    from navscope.evaluate import evaluate_run
    from navscope.nav import run_solutions
    from navscope.singularity import detect_run

    tmp = tmp_path_factory.mktemp("intel-excerpt")
    lines, n = [], 0
    with clf.open(encoding="utf-8", errors="replace") as f:
        for line in f:
            lines.append(line)
            n += line.startswith("FLASER")
            if n >= 400:
                break
    (tmp / "intel.clf").write_text("".join(lines), encoding="utf-8")
    run = Path(run_solutions(tmp / "intel.clf", tmp / "run", solutions=["encoder", "vo-nn-at", "vo-plicp-at"]))
    evaluate_run(run, relations=rel)
    detect_run(run, relations=rel)
    return run
