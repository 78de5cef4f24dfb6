"""Per-iteration analysis of scan pairs: correspondence counts and convergence to the true relative pose."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import pytest

from navscope.errors import InputError
from navscope.nav import run_solutions
from navscope.sim import simulate
from navscope.singularity import detect_run
from navscope.singularity.analyze import analyze


@pytest.fixture(scope="module")
def room():
    return simulate("box-room", seed=0, duration=16.0)


def test_tables_figures_and_convergence(room, tmp_path):
    out = analyze(
        room,
        at=[6.0, 13.9],
        variants="vo-interp-at,nn-at,nn-dist,interp-dist",
        out=tmp_path / "a",
        guess="zero",
        params={"dmax": 0.05},
    )
    s = json.loads((out / "summary.json").read_text())
    assert len(s["pairs"]) == 2 and s["variants"] == ["interp-at", "nn-at", "nn-dist", "interp-dist"]
    for p in s["pairs"]:
        d = out / f"pair-{p['t_s']:.2f}"
        assert (d / "correspondences.png").stat().st_size > 5000 and (d / "convergence.png").stat().st_size > 5000
        with open(d / "iterations.csv", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
        assert {r["variant"] for r in rows} == set(s["variants"])
        # the correspondences the core made: as many per iteration as it says it kept, and a final set
        with open(d / "correspondences.csv", encoding="utf-8") as fh:
            corr = list(csv.DictReader(fh))
        for r in rows:
            mine = [c for c in corr if c["variant"] == r["variant"] and c["iteration"] == r["iteration"]]
            assert len(mine) == int(r["n_valid"])
            assert all(float(c["dist_m"]) <= float(r["dmax_m"]) + 1e-12 for c in mine)
        assert {c["variant"] for c in corr if c["iteration"] == "0"} == set(s["variants"])
        assert "correspondences.csv" in " ".join(p["files"])
        for v, r in p["variants"].items():
            mine = [x for x in rows if x["variant"] == v]
            assert len(mine) == r["iterations"] >= 1
            assert [int(x["iteration"]) for x in mine] == list(range(1, len(mine) + 1))
            assert float(mine[-1]["n_valid"]) == r["n_valid_last"]
            # the estimate converges towards the ground-truth relative pose of the laser
            assert r["error_final"]["t_m"] < 0.05
            assert float(mine[-1]["err_t_m"]) == pytest.approx(r["error_final"]["t_m"], abs=1e-6)
            # headings in degrees, in the table and in the summary alike
            assert float(mine[-1]["err_r_deg"]) == pytest.approx(r["error_final"]["r_deg"], abs=1e-6)
            assert float(mine[-1]["theta_deg"]) == pytest.approx(r["pose"]["theta_deg"], abs=1e-6)
            assert set(r["pose"]) == {"x_m", "y_m", "theta_deg"} and "err_r" not in mine[-1]
        assert p["variants"]["interp-at"]["error_final"]["t_m"] < p["variants"]["interp-at"]["error_initial"]["t_m"]
    # the study's observation: adaptive threshold -> the count falls; a static one -> it rises
    o = s["observation"]
    assert o["at"]["falls"] > o["at"]["rises"] and o["dist"]["rises"] > o["dist"]["falls"] and o["holds"]


def test_run_directory_at_its_singularities(tmp_path):
    ds = simulate("corridor", seed=0, duration=6.0)
    run = run_solutions(ds, tmp_path / "run", solutions=["ground-truth", "encoder", "vo-interp-at"])
    res = detect_run(run, dataset=ds)
    assert res.events
    out = analyze(run, at=None, variants=["interp-at", "plicp-at"])
    assert out == run / "analysis"
    s = json.loads((out / "summary.json").read_text())
    assert [p["at_s"] for p in s["pairs"]] == sorted(
        {round(e.t_peak_s, 6) for e in res.events if e.solution.startswith("vo-")}
    )


def test_bad_times_and_inputs(room, tmp_path):
    with pytest.raises(InputError, match="outside the scans"):
        analyze(room, at=[999.0], variants="interp-at", out=tmp_path / "x")
    with pytest.raises(InputError, match="--at"):
        analyze(room, at=None, variants="interp-at", out=tmp_path / "x")
    with pytest.raises(InputError, match="no such dataset"):
        analyze(tmp_path / "nothing.mcap", at=[1.0])


def test_cli_analyze(tmp_path):
    from navscope.sim import simulate_to_file

    p = simulate_to_file("box-room", seed=0, out=tmp_path / "room.mcap", duration=8.0, rate_laser=10.0, progress=False)
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "navscope.cli",
            "analyze",
            str(p),
            "--at",
            "4.0",
            "--variants",
            "interp-at,interp-dist",
            "--guess",
            "zero",
            "--dmax",
            "0.05",
            "--out",
            str(tmp_path / "an"),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "an" / "summary.json").read_text())
    assert s["guess"] == "zero" and len(s["pairs"]) == 1
    assert s["pairs"][0]["variants"]["interp-dist"]["trend"] == "rises"
