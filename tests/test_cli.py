import subprocess
import sys

import navscope


def test_version_and_help():
    out = subprocess.run(
        [sys.executable, "-m", "navscope.cli", "--version"], capture_output=True, text=True, check=True
    )
    assert out.stdout.strip() == f"navscope {navscope.__version__}"
    out = subprocess.run([sys.executable, "-m", "navscope.cli", "--help"], capture_output=True, text=True, check=True)
    for cmd in [
        "simulate",
        "run",
        "evaluate",
        "singularities",
        "analyze",
        "report",
        "demo",
        "convert",
        "campaign",
        "info",
        "test",
    ]:
        assert cmd in out.stdout


def _help(*args: str) -> str:
    from typer.testing import CliRunner

    from navscope.cli import app

    res = CliRunner().invoke(app, [*args, "--help"], env={"COLUMNS": "160"})
    assert res.exit_code == 0, res.output
    return res.output


def test_help_shows_no_type_on_flags():
    """An on/off flag takes no value: its help line shows no `<bool>` (typer >= 0.29 would print one)."""
    assert "<bool>" not in _help()
    for cmd in (
        "simulate",
        "info",
        "run",
        "evaluate",
        "singularities",
        "analyze",
        "report",
        "demo",
        "campaign",
        "campaign-report",
    ):
        text = _help(cmd)
        assert "<bool>" not in text, cmd
        assert "--help" in text
    assert "--lenient" in _help("info") and "--figures" in _help("report")


def test_guess_names_are_those_of_run(tmp_path):
    """analyze takes run's names for the guess: none works as zero motion, constant-velocity is refused with why."""
    assert "none" in _help("analyze") and "encoder" in _help("analyze")
    from typer.testing import CliRunner

    from navscope.cli import app

    res = CliRunner().invoke(app, ["analyze", str(tmp_path), "--at", "1", "--guess", "constant-velocity"])
    text = " ".join(res.output.split())
    assert res.exit_code == 2 and "constant-velocity" in text and "previous match" in text
    res = CliRunner().invoke(app, ["analyze", str(tmp_path), "--at", "1", "--guess", "sideways"])
    assert res.exit_code == 2 and "encoder, none or truth" in " ".join(res.output.split())


def test_run_keeps_the_reference_when_solutions_are_chosen(tmp_path):
    """`--solutions encoder,vo-interp-dist` on a simulated dataset keeps ground-truth: evaluate then works."""
    from typer.testing import CliRunner

    from navscope.cli import app
    from navscope.io import save
    from navscope.nav.synthetic import room_dataset

    ds = save(room_dataset(duration=6.0), tmp_path / "room.mcap")
    runner = CliRunner()
    res = runner.invoke(app, ["run", str(ds), "--out", str(tmp_path / "RUN"), "--solutions", "encoder,vo-interp-dist"])
    assert res.exit_code == 0, res.output
    import json

    meta = json.loads((tmp_path / "RUN" / "run.json").read_text())
    assert meta["solutions"][0] == "ground-truth" and set(meta["solutions"]) == {
        "ground-truth",
        "encoder",
        "vo-interp-dist",
    }
    res = runner.invoke(app, ["evaluate", str(tmp_path / "RUN")])
    assert res.exit_code == 0, res.output
    assert "wrote" in res.output and "evaluation.json" in res.output
