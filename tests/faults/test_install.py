"""Catalogue, "data loss" (issue 26, item 3): a run is installed with a constant number of renames and an
interrupted install is finished or undone by the next run (D3), --out is locked against a concurrent run (D4),
a folder that is not a run is refused (D1), and the Foxglove export is written under a temporary name (D2)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from faultkit import fail_at_message

from navscope.errors import InputError
from navscope.nav import run_solutions
from navscope.rundir import read_run_json, run_lock


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


# ------------------------------------------------------------------ D1: a folder that is not a run
def test_a_folder_that_is_not_a_run_is_refused_and_untouched(small_clf, tmp_path, cli):
    p = tmp_path / "P"
    (p / "figures").mkdir(parents=True)
    (p / "figures" / "plot.png").write_bytes(b"my figure")
    (p / "errors").mkdir()
    (p / "errors" / "log.txt").write_text("my notes")
    (p / "report.html").write_text("<p>my report</p>")
    before = _tree(p)
    msg = cli.fails("run", small_clf, "--out", p, "--solutions", "encoder")
    assert f"{p}: a folder that is not a navscope run" in msg and "errors, figures, report.html" in msg
    assert _tree(p) == before
    assert sorted(x.name for x in tmp_path.iterdir()) == ["P"]  # no staging folder, no lock left


def test_an_empty_folder_becomes_the_run(small_clf, tmp_path):
    p = tmp_path / "P"
    p.mkdir()
    run_solutions(small_clf, p, solutions="encoder")
    assert read_run_json(p)["solutions"] == ["encoder"]
    assert sorted(x.name for x in tmp_path.iterdir()) == ["P"]


def test_a_symbolic_link_to_a_run_replaces_the_run_it_points_to(small_clf, tmp_path):
    real = tmp_path / "real"
    run_solutions(small_clf, real, solutions="encoder")
    link = tmp_path / "link"
    link.symlink_to(real)
    run_solutions(small_clf, link, solutions="ground-truth")
    assert link.is_symlink() and read_run_json(real)["solutions"] == ["ground-truth"]


# ------------------------------------------------------------------ D4: two runs into one --out
def test_a_second_run_into_the_same_out_is_refused_while_the_first_holds_it(small_clf, tmp_path, cli):
    out = tmp_path / "R"
    run_solutions(small_clf, out, solutions="encoder,ground-truth")
    before = _tree(out)
    with run_lock(out):
        msg = cli.fails("run", small_clf, "--out", out, "--solutions", "encoder")
        assert "another `navscope run` is writing this run directory" in msg
    assert _tree(out) == before
    assert not (tmp_path / ".R.lock").exists()  # released and removed
    run_solutions(small_clf, out, solutions="encoder")  # free again
    assert read_run_json(out)["solutions"] == ["encoder"]


def test_a_run_in_another_process_holds_the_lock(small_clf, tmp_path):
    out = tmp_path / "R"
    out.mkdir()
    code = (
        "import sys, time\nfrom pathlib import Path\nfrom navscope.rundir import run_lock\n"
        "with run_lock(Path(sys.argv[1])):\n    print('held', flush=True)\n    time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
        with pytest.raises(InputError, match="another `navscope run`"):
            run_solutions(small_clf, out, solutions="encoder")
        assert list(out.iterdir()) == []
    finally:
        proc.kill()
        proc.wait()
    run_solutions(small_clf, out, solutions="encoder")  # a killed holder's lock is gone with its process


# ------------------------------------------------------------------ D3: a kill during the install
_KILLER = textwrap.dedent(
    """
    import os, sys
    import navscope.nav.run as nr
    import navscope.rundir as rd

    clf, out, k, when = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    real_rename, count, active = os.rename, [0], [False]

    def rename(a, b, *args, **kw):
        if not active[0]:
            return real_rename(a, b, *args, **kw)
        count[0] += 1
        if count[0] == k and when == "before":
            os.kill(os.getpid(), 9)
        real_rename(a, b, *args, **kw)
        if count[0] == k:
            os.kill(os.getpid(), 9)

    def install(stage, target):
        active[0] = True
        rd.install_run(stage, target)

    rd.os.rename = rename
    nr.install_run = install
    nr.run_solutions(clf, out, solutions="encoder")
    print(count[0])
    """
)


def test_a_kill_at_any_rename_of_the_install_loses_nothing(small_clf, tmp_path):
    """The earlier run (ground-truth) with the folder's own notes.txt and analysis/ is replaced by a run of
    the encoder; a kill -9 before each rename of the install, and after the last (a kill after rename k is
    the state before rename k + 1), leaves a state that the next run finishes or undoes: one whole run, the
    folder's own files, no hidden leftovers. The install has 4 renames whatever the run holds: notes.txt and
    analysis/ into the new run, the earlier run aside, the new one in."""
    script = tmp_path / "killer.py"
    script.write_text(_KILLER)

    def attempt(k: int, when: str) -> tuple[Path, Path, subprocess.CompletedProcess]:
        base = tmp_path / f"k{k}{when}"
        out = base / "R"
        run_solutions(small_clf, out, solutions="ground-truth")
        (out / "notes.txt").write_text("mine")
        (out / "analysis").mkdir()
        (out / "analysis" / "a.json").write_text("{}")
        res = subprocess.run(
            [sys.executable, str(script), str(small_clf), str(out), str(k), when],
            capture_output=True,
            text=True,
            timeout=120,
        )
        return base, out, res

    _, _, done = attempt(5, "before")  # more renames than the install makes: it finishes and counts them
    assert done.returncode == 0, done.stderr
    assert int(done.stdout.strip()) == 4
    for k, when in [(1, "before"), (2, "before"), (3, "before"), (4, "before"), (4, "after")]:
        base, out, res = attempt(k, when)
        assert res.returncode == -signal.SIGKILL, res.stderr
        # the state the kill left: the earlier run or the new one is whole, or aside and restorable
        if (out / "run.json").exists():
            assert read_run_json(out)["solutions"] in (["ground-truth"], ["encoder"])
        else:
            assert any(p.name.startswith(".R.old-") for p in base.iterdir())
        # the next run finishes or undoes it, and loses nothing of the folder's own
        run_solutions(small_clf, out, solutions="ground-truth,encoder")
        assert read_run_json(out)["solutions"] == ["ground-truth", "encoder"]
        assert (out / "notes.txt").read_text() == "mine"
        assert (out / "analysis" / "a.json").read_text() == "{}"
        assert sorted(p.name for p in base.iterdir()) == ["R"], f"kill {when} rename {k}"
        assert sorted(p.name for p in (out / "trajectories").iterdir()) == ["encoder.tum", "ground-truth.tum"]


def test_an_interrupted_install_is_restored_with_a_warning(small_clf, tmp_path):
    """Killed between the two renames: the earlier run sits aside and RUN is missing; the next run puts it
    back before anything else and says so in its warnings."""
    out = tmp_path / "R"
    run_solutions(small_clf, out, solutions="ground-truth")
    os.rename(out, tmp_path / ".R.old-0123abcd")
    (tmp_path / ".R.new-89abcdef").mkdir()  # an unfinished stage
    run_solutions(small_clf, out, solutions="encoder")
    warnings = read_run_json(out)["warnings"]
    assert any("restored the earlier run" in w for w in warnings)
    assert any("removed .R.new-89abcdef" in w for w in warnings)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["R"]


# ------------------------------------------------------------------ D2: the Foxglove export
@pytest.fixture()
def exported(small_clf, tmp_path):
    run = run_solutions(small_clf, tmp_path / "R", solutions="encoder,ground-truth")
    from navscope.foxglove import export_foxglove

    out = tmp_path / "x.mcap"
    export_foxglove(run, out)
    return run, out


_EXPORT_KILLER = textwrap.dedent(
    f"""
    import os, sys
    sys.path.insert(0, {str(Path(__file__).resolve().parent)!r})
    import navscope.foxglove.export as ex
    from faultkit import fail_at_message

    # every message as it is made: killed at the 40th
    ex.streams = fail_at_message(ex.streams, 40, lambda: os.kill(os.getpid(), 9))
    ex.export_foxglove(sys.argv[1], sys.argv[2])
    """
)


def test_a_killed_export_leaves_the_earlier_one_whole(exported, tmp_path):
    run, out = exported
    before = out.read_bytes()
    script = tmp_path / "kill_export.py"
    script.write_text(_EXPORT_KILLER)
    res = subprocess.run([sys.executable, str(script), str(run), str(out)], capture_output=True, timeout=120)
    assert res.returncode == -signal.SIGKILL
    assert out.read_bytes() == before
    # the kill leaves its temporary (no handler runs on SIGKILL); it is hidden and never read as the export
    left = [p.name for p in tmp_path.iterdir() if p.name.startswith(".x.mcap.tmp-")]
    assert len(left) <= 1


def test_a_failing_export_leaves_the_earlier_one_and_no_temporary(exported, tmp_path, monkeypatch, cli):
    import navscope.foxglove.export as ex

    run, out = exported
    before = out.read_bytes()

    def full() -> None:  # the 30th message fails as a full disk would
        raise OSError(28, "No space left on device", str(out))

    monkeypatch.setattr(ex, "streams", fail_at_message(ex.streams, 30, full))
    msg = cli.fails("export", run, "--foxglove", out)
    assert f"{out}: cannot write the export: No space left on device" in msg
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["R", "x.layout.json", "x.mcap"]


def test_export_onto_a_full_disk_is_a_clear_error(exported, full_disk, cli):
    """A real full disk: a 4 KiB tmpfs (needs the right to mount; skipped otherwise)."""
    run, _ = exported
    mnt = full_disk("4k")
    msg = cli.fails("export", run, "--foxglove", mnt / "x.mcap")
    assert f"{mnt / 'x.mcap'}: cannot write the export" in msg and "No space left on device" in msg
    assert list(mnt.iterdir()) == []
