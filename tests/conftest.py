"""Test-suite settings shared by every test module."""

import fcntl
import os
import subprocess
from pathlib import Path

import pytest
from hypothesis import settings

# CI runs the property tests derandomised, so that a run is repeatable; locally they explore new examples.
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


def _once_per_session(tmp_path_factory, name, build):
    """A folder built once for the whole test session, shared by the parallel workers (pytest-xdist): the
    first worker to ask builds it under a lock, the others wait for it and read it. ``build(folder)`` fills
    the folder; the tests that use it only read it."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # the workers' base folders share this parent
    folder, done = root / name, root / f"{name}.done"
    with open(root / f"{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not done.exists():
            folder.mkdir(exist_ok=True)
            build(folder)
            done.write_text("")
    return folder


@pytest.fixture(scope="session")
def readme_run(tmp_path_factory):
    """The README's step-by-step block, run as written in a directory laid out like the clone; its RUN
    directory (the CLI's path to the demo's results) is shared by every test of the session that needs a real
    run (built once for all workers). The commands' output is kept in RUN/readme-stdout.txt and
    RUN/readme-stderr.txt."""
    import test_readme

    def build(cwd):
        res = test_readme.run_block(test_readme.shell_block("navscope simulate --world dm-mapping"), cwd)
        (cwd / "RUN" / "readme-stderr.txt").write_text(res.stderr, encoding="utf-8")
        (cwd / "RUN" / "readme-stdout.txt").write_text(res.stdout, encoding="utf-8")

    return _once_per_session(tmp_path_factory, "readme", build) / "RUN"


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


@pytest.fixture
def full_disk(tmp_path):
    """A real full disk: ``full_disk("4k")`` mounts a tmpfs of that size and gives its path (the test is
    skipped where mounting is not allowed); every mount is unmounted after the test."""
    mounts: list[Path] = []

    def make(size: str) -> Path:
        mnt = tmp_path / f"full-{len(mounts)}"
        mnt.mkdir()
        ok = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)], capture_output=True)
        if ok.returncode != 0:
            pytest.skip("cannot mount a tmpfs here")
        mounts.append(mnt)
        return mnt

    yield make
    for m in mounts:
        subprocess.run(["umount", str(m)], check=False)
