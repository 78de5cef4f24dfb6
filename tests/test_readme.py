"""Every code block of the README runs as written: the Python ones here, the shell ones in a directory laid
out like a fresh clone (the project's .venv and examples/ beside the commands), with the real logs linked in
when /work/shared/data (or NAVSCOPE_DATA) has them."""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DATA = Path(os.environ.get("NAVSCOPE_DATA", "/work/shared/data"))
#: the real-log and campaign blocks take minutes (the whole Intel log; a Dask cluster): NAVSCOPE_SLOW_TESTS=1
SLOW = pytest.mark.skipif(
    os.environ.get("NAVSCOPE_SLOW_TESTS") != "1",
    reason="minutes long: NAVSCOPE_SLOW_TESTS=1 runs the README's real-log and campaign blocks",
)


def blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


def shell_block(first_command: str) -> str:
    found = [b for b in blocks("bash") if first_command in b.splitlines()[0] or first_command in b]
    assert len(found) == 1, f"one README shell block with {first_command!r}"
    return found[0]


def run_block(block: str, cwd: Path, timeout: float = 900) -> subprocess.CompletedProcess:
    """Run a README shell block with bash, stopping at the first failing command."""
    (cwd / ".venv").exists() or (cwd / ".venv").symlink_to(ROOT / ".venv")
    (cwd / "examples").exists() or (cwd / "examples").symlink_to(ROOT / "examples")
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV",)}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep) if ".venv" not in p)
    if "source .venv/bin/activate" not in block:
        # the later blocks continue the reader's shell, where the first one activated the venv
        block = "source .venv/bin/activate\n" + block
    res = subprocess.run(
        ["bash", "-e", "-o", "pipefail", "-c", block], cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env
    )
    assert res.returncode == 0, f"README block failed:\n{block}\n--- stderr ---\n{res.stderr[-3000:]}"
    return res


def test_python_api_example_runs_and_recovers_the_motion():
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## Python API") :]
    code = re.search(r"```python\n(.*?)```", section, flags=re.S).group(1)
    env: dict = {}
    exec(compile(code, str(README), "exec"), env)  # our own documentation
    import navscope

    r = navscope.match(env["data_xy"], env["model_xy"], variant="plicp-at")
    np.testing.assert_allclose(r.pose, (0.10, 0.03, np.deg2rad(2.0)), atol=1e-4)
    assert env["o"].poses.shape == (2, 3)
    # the API says when it cannot estimate interlacing, and estimates it as `navscope run` from stamped scans
    assert "without stamps" in env["o"].interlace["note"]
    log = env["log"]
    assert log.interlace["note"] is None and log.interlace["interlaced"] is False and log.params.sweeps == 1
    np.testing.assert_allclose(log.poses[-1], env["poses"][-1] - env["poses"][0], atol=1e-3)


def test_plugin_example_runs_and_calibration_helps(tmp_path, monkeypatch):
    """The plug-in class and the in-process registration, run one after the other as a reader would."""
    plugin, register = [b for b in blocks("python") if "CalibratedEncoder" in b]
    monkeypatch.chdir(tmp_path)
    env: dict = {}
    exec(compile(plugin + "\n" + register, str(README), "exec"), env)
    ate = {n: env["ev"]["solutions"][n]["ate_m"]["rmse"] for n in ("encoder", "encoder-calibrated")}
    assert ate["encoder-calibrated"] < 0.5 * ate["encoder"]


def test_step_by_step_equals_the_demo(readme_run):
    """`navscope report RUN` after the step-by-step commands leaves every figure the demo draws."""
    run = readme_run
    names = sorted(p.name for p in (run / "figures").glob("*.png"))
    assert names == sorted(
        [
            "errors.png",
            "maps.png",
            "trajectories.png",
            "singularities_degeneracy.png",
            "singularities_errors.png",
            "singularities_trajectory.png",
        ]
    )
    for f in ("run.json", "evaluation.json", "singularities.json", "report.html"):
        assert (run / f).is_file(), f
    assert any((run / "analysis").glob("pair-*/iterations.csv"))
    out = (run / "readme-stderr.txt").read_text(encoding="utf-8")
    for wrote in (
        "wrote the dataset dm.mcap",
        "wrote the run directory RUN",
        "wrote RUN/evaluation.json",
        "wrote RUN/singularities.json",
        "wrote RUN/report.html",
    ):
        assert wrote in out, wrote
    both = out + (run / "readme-stdout.txt").read_text(encoding="utf-8")
    assert "20/20 s" in both  # the simulation's progress bar ends full


@pytest.mark.slow
@SLOW
@pytest.mark.skipif(not (DATA / "intel-lab" / "intel.clf").is_file(), reason=f"no Intel log under {DATA}")
def test_real_log_block_runs_as_written(tmp_path):
    (tmp_path / "intel.clf").symlink_to(DATA / "intel-lab" / "intel.clf")
    (tmp_path / "intel.relations").symlink_to(DATA / "intel-lab" / "intel.relations")
    res = run_block(shell_block("navscope run intel.clf"), tmp_path, timeout=1800)
    ev = json.loads((tmp_path / "RUN-intel" / "evaluation.json").read_text())
    assert ev["reference"] == "scans" and ev["solutions"]["vo-plicp-at"]["relations"]
    assert ev["solutions"]["vo-plicp-at"]["pairs"]["judged_by_matcher"] == "interp-at"
    page = (tmp_path / "RUN-intel" / "report.html").read_text(encoding="utf-8")
    assert '"kind":"scans"' in page and "Ground-truth map" not in res.stderr
    assert "relations contradicted by their scans" in page


@pytest.mark.slow
@SLOW
@pytest.mark.skipif(not (DATA / "intel-lab" / "intel.clf").is_file(), reason=f"no Intel log under {DATA}")
def test_calibrate_block_runs_as_written(tmp_path):
    (tmp_path / "intel.clf").symlink_to(DATA / "intel-lab" / "intel.clf")
    (tmp_path / "intel.relations").symlink_to(DATA / "intel-lab" / "intel.relations")
    run_block(shell_block("navscope run intel.clf"), tmp_path, timeout=1800)
    run_block(shell_block("navscope calibrate intel.clf"), tmp_path, timeout=900)
    doc = json.loads((tmp_path / "model-intel" / "comparison.json").read_text(encoding="utf-8"))
    assert doc["truth"].startswith("per-pair reference") and doc["vo"]["rows"]
    assert "agrees" in doc["verdicts"]


@pytest.mark.slow
@SLOW
def test_campaign_block_runs_as_written(tmp_path):
    run_block(shell_block("navscope campaign examples"), tmp_path, timeout=900)
    assert (tmp_path / "CAMPAIGN" / "report.html").is_file()


def test_config_and_plugin_files_are_valid(tmp_path):
    """The YAML configuration block is a valid `--config` file and the TOML block a valid entry-point table."""
    import tomllib
    import yaml

    from navscope.nav.config import load_config

    (vo_block,) = [b for b in blocks("yaml") if b.lstrip().startswith("vo:")]
    path = tmp_path / "config.yaml"
    path.write_text(vo_block, encoding="utf-8")
    cfg = load_config(path, known=["vo-interp-dist"], vo_names=["vo-interp-dist", "vo-nn-at"])
    assert cfg.vo["max_iterations"] == 50 and cfg.variants["vo-interp-dist"]["dmax"] == 0.3
    assert yaml.safe_load(vo_block)["vo"]["max_iterations"] == 50
    (toml_block,) = blocks("toml")
    eps = tomllib.loads(toml_block)["project"]["entry-points"]["navscope.solutions"]
    assert eps == {"encoder-calibrated": "my_nav.solution:CalibratedEncoder"}
