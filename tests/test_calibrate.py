"""Calibration: each fitted parameter recovered from a simulated log whose profile is known, the profile file's
contract, the shipped profiles, and compare-model's verdicts (a log against itself agrees on every row)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import navscope
from navscope.calibrate import Profile, builtin_profiles, calibrate, load_profile
from navscope.calibrate.compare import compare_model
from navscope.calibrate.stats import noise_pmf
from navscope.errors import ConfigError, InputError
from navscope.sim.profile import Estimate

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def _known() -> Profile:
    e = Estimate
    return Profile.model_validate(
        {
            "name": "known",
            "laser": {
                "noise_core_m": e(value=0.003).model_dump(),
                "noise_tail_m": e(value=0.012).model_dump(),
                "noise_tail_share": e(value=0.15).model_dump(),
                "outlier_share": e(value=0.004).model_dump(),
                "mixed_pixel_share": e(value=0.05).model_dump(),
                "sweep_time_s": e(value=0.05).model_dump(),
                "no_return_share": e(value=0.04).model_dump(),
                "dropout_share_overall": e(value=0.01).model_dump(),
                "dropout_incidence_bands_deg": [0.0, 50.0, 70.0, 90.0],
                "dropout_range_bands_m": [0.0, 2.0, 5.0, 10.0, None],
                "dropout_share": [[0.003] * 4, [0.01] * 4, [0.04] * 4],
            },
            "odometry": {
                "distance_scale": e(value=0.02).model_dump(),
                "drift_rad_per_m": e(value=math.radians(-1.0)).model_dump(),
                "time_offset_s": e(value=-0.1).model_dump(),
            },
            "operator": {"stop_share": e(value=0.25).model_dump()},
        }
    )


@pytest.fixture(scope="module")
def simulated():
    return navscope.simulate("box-room", seed=3, duration=45.0, profile=_known())


@pytest.fixture(scope="module")
def fitted(simulated):
    return calibrate(simulated, name="refit", refine=False)


def test_the_truth_of_a_simulated_log_is_its_ground_truth(fitted):
    assert fitted.profile.truth == "ground truth"


def test_range_noise_mixture_recovered(fitted):
    lp = fitted.profile.laser
    assert lp.noise_core_m.value == pytest.approx(0.003, abs=0.001)
    assert lp.noise_tail_m.value == pytest.approx(0.012, abs=0.004)
    assert lp.noise_tail_share.value == pytest.approx(0.15, abs=0.08)
    assert lp.outlier_share.value == pytest.approx(0.004, abs=0.003)
    assert lp.quantization_m.value == pytest.approx(0.01)


def test_dropouts_by_incidence_and_dark_surfaces_recovered(fitted, simulated):
    lp = fitted.profile.laser
    table = np.array([[np.nan if v is None else v for v in row] for row in lp.dropout_share])
    # the head-on band near its 0.003 (tens of thousands of candidates); a box room has few grazing beams
    # between two returns on one surface (a few hundred), so the grazing band shows only as a rise
    assert table[0, :2] == pytest.approx([0.003, 0.003], abs=0.0015)
    assert table[1, :2] == pytest.approx([0.01, 0.01], abs=0.005)
    assert fitted.whole.value("laser.dropout_rise") > 2.0
    # 3 % of the surface (0.04 - 0.01) returns nothing, in patches: the no-return share rises by about that
    assert 0.015 < lp.no_return_share.value < 0.08


def test_mixed_pixels_recovered(fitted):
    # the estimator sees p / (2 - p) of the edge beams move; the profile states that share
    assert fitted.profile.laser.mixed_pixel_share.value == pytest.approx(0.05, abs=0.03)


def test_odometry_systematic_errors_and_lead_recovered(fitted):
    od = fitted.profile.odometry
    assert od.distance_scale.value == pytest.approx(0.02, abs=0.008)
    assert math.degrees(od.drift_rad_per_m.value) == pytest.approx(-1.0, abs=0.4)
    assert od.time_offset_s.value == pytest.approx(-0.1, abs=0.03)


def test_a_sweeping_scanner_casts_its_beams_over_the_sweep(fitted, simulated):
    assert fitted.profile.laser.sweep_time_s.value == pytest.approx(0.05, rel=1e-6)
    assert simulated.scans.time_increment == pytest.approx(0.05 / 180)
    # the same drive with the beams cast at once: the first beams see the same, the last ones (cast 48 ms
    # later, from where the robot then is) do not
    at_once = navscope.simulate("box-room", seed=3, duration=45.0, profile=_without_sweep())
    a, b = simulated.scans.ranges, at_once.scans.ranges
    moving = np.flatnonzero(np.abs(np.diff(simulated.ground_truth.poses[:, 2])) > 1e-3)
    k = np.searchsorted(simulated.scans.t, simulated.ground_truth.t[moving[len(moving) // 2]])
    first, last = slice(0, 10), slice(-10, None)
    assert np.median(np.abs(a[k, first] - b[k, first])) < 0.02
    assert np.median(np.abs(a[k - 5 : k + 5, last] - b[k - 5 : k + 5, last])) > np.median(
        np.abs(a[k - 5 : k + 5, first] - b[k - 5 : k + 5, first])
    )


def _without_sweep() -> Profile:
    p = _known()
    return p.model_copy(update={"laser": p.laser.model_copy(update={"sweep_time_s": Estimate(value=0.0)})})


def test_operator_and_geometry(fitted, simulated):
    assert fitted.profile.operator.stop_share.value == pytest.approx(0.25, abs=0.12)
    assert fitted.profile.laser.beams.value == simulated.scans.n_beams
    assert fitted.profile.laser.rate_hz.value == pytest.approx(10.0, rel=0.01)


def test_every_estimate_has_a_spread_or_says_why_not(fitted):
    for section in ("laser", "odometry", "operator", "scene"):
        for key, est in getattr(fitted.profile, section):
            if isinstance(est, Estimate) and est.value is None:
                assert est.note, f"{section}.{key} is unknown without a reason"


def test_profile_round_trip_and_refusals(tmp_path, fitted):
    p = tmp_path / "p.yaml"
    p.write_text(fitted.profile.to_yaml(), encoding="utf-8")
    assert load_profile(p) == fitted.profile
    bad = tmp_path / "bad.yaml"
    bad.write_text(fitted.profile.to_yaml().replace("format_version: 1", "format_version: 9"), encoding="utf-8")
    with pytest.raises(ConfigError, match="format_version"):
        load_profile(bad)
    bad.write_text("name: x\nlaser:\n  beams: {value: .nan}\n", encoding="utf-8")
    with pytest.raises(ConfigError, match="laser.beams.value"):
        load_profile(bad)
    with pytest.raises(InputError, match="shipped|ship"):
        load_profile(tmp_path / "missing.yaml")


def test_a_log_against_itself_agrees_on_every_row(simulated):
    c = compare_model(simulated, [simulated])
    verdicts = {r.name: r.verdict for r in c.rows}
    assert set(verdicts.values()) <= {"agrees", "-"}, verdicts
    assert sum(v == "agrees" for v in verdicts.values()) >= 15


def test_a_plain_simulation_is_off_where_the_profile_differs(simulated):
    plain = navscope.simulate("box-room", seed=3, duration=25.0)
    c = compare_model(simulated, [plain])
    rows = {r.name: r for r in c.rows}
    assert rows["odometry.distance_scale"].verdict == "off"
    assert rows["odometry.time_offset_s"].verdict == "off"


def test_noise_pmf_is_a_distribution():
    k = np.arange(-30, 31)
    p = noise_pmf(k, 0.01, (0.003, 0.02), 0.2)
    assert p.sum() == pytest.approx(1.0, abs=1e-3)
    assert np.all(p >= 0) and p[30] == p.max()


def test_shipped_profiles_load_and_simulate():
    shipped = builtin_profiles()
    assert {"intel", "fr079"} <= set(shipped)
    for name in shipped:
        prof = load_profile(name)
        assert prof.laser.beams.value and prof.truth
    ds = navscope.simulate("box-room", seed=1, duration=3.0, profile="intel")
    assert ds.scans.n_beams == 180
    assert ds.meta["profile"]["profile"] == "intel"


@pytest.mark.skipif(not (DATA / "intel-lab" / "intel.clf").is_file(), reason="../shared/data/intel-lab is absent")
def test_intel_statistics_as_measured():
    from navscope.calibrate.stats import measure
    from navscope.calibrate.truth import Truth

    ds = navscope.load(DATA / "intel-lab" / "intel.clf")
    # the relations-free truth: the shipped profile's figures come from the per-pair reference; here the
    # laser's own statistics, which need no truth beyond standing still (the odometry says when)
    n = len(ds.scans)
    from navscope.calibrate.truth import relative_motions
    from navscope.trajectory import poses_at

    rel = relative_motions(poses_at(ds.odom.t, ds.odom.poses, ds.scans.t))
    st = measure(ds, Truth(rel, np.ones(n - 1, dtype=bool), "odometry (test)", "test"))
    assert st.value("laser.rate_hz") == pytest.approx(4.85, abs=0.1)
    assert st.value("laser.quantization_m") == pytest.approx(0.01)
    assert 3.0 < st.value("laser.noise.sigma_mm") < 6.0
    assert 0.02 < st.value("laser.no_return_share") < 0.06
    assert st.stats["odometry.time_offset_s"].n == 0  # Intel's stamps step backwards: not measured


def test_compare_model_on_runs_reaches_the_report(tmp_path, simulated):
    """Runs bring their VO variants' per-pair errors; written into RUN/model, the comparison is a section of
    that run's report."""
    from navscope.calibrate.compare import write_comparison
    from navscope.nav import run_solutions
    from navscope.report.build import collect_report_data

    path = navscope.save(simulated, tmp_path / "sim.mcap")
    run = run_solutions(path, tmp_path / "RUN", solutions="ground-truth,vo-plicp-at,vo-nn-at")
    c = compare_model(run, [run])
    assert [r.name for r in c.vo_rows] == ["vo-nn-at", "vo-plicp-at"]
    assert all(r.verdict == "agrees" for r in c.vo_rows) and c.ranking_real == c.ranking_sim
    write_comparison(c, run / "model")
    assert (run / "model" / "figures").is_dir()
    data = collect_report_data(run)
    assert data["model"]["vo"]["ranking_same"] is True
    assert {r["name"] for r in data["model"]["rows"]} >= {"laser.noise.sigma_mm", "odometry.distance_scale"}
    (run / "model" / "comparison.json").write_text("{}", encoding="utf-8")
    with pytest.raises(InputError, match="comparison.json"):
        collect_report_data(run)


def test_cli_calibrate_simulate_compare(tmp_path, simulated):
    """The three commands as a user runs them: a profile written (and not overwritten without --force), a
    simulation with it, the comparison's table and JSON; bad input is one error line and exit 2."""
    import json

    from typer.testing import CliRunner

    from navscope.cli import app

    log = navscope.save(simulated, tmp_path / "real.mcap")
    prof = tmp_path / "p.yaml"
    r = CliRunner().invoke(app, ["calibrate", str(log), "--out", str(prof), "--name", "box", "--no-refine"])
    assert r.exit_code == 0, r.output
    assert "noise_core_m" in r.output and load_profile(prof).name == "box"
    # the time between beams survives the dataset file
    assert load_profile(prof).laser.sweep_time_s.value == pytest.approx(0.05, rel=1e-5)
    r = CliRunner().invoke(app, ["calibrate", str(log), "--out", str(prof), "--no-refine"])
    assert r.exit_code == 2 and "--force" in r.output
    sim = tmp_path / "sim.mcap"
    r = CliRunner().invoke(
        app, ["simulate", "--world", "box-room", "--profile", str(prof), "--duration", "20", "--out", str(sim)]
    )
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(app, ["compare-model", str(log), str(sim), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["format_version"] == 1 and len(doc["rows"]) >= 20
    r = CliRunner().invoke(
        app, ["simulate", "--world", "box-room", "--profile", "nope", "--out", str(tmp_path / "x.mcap")]
    )
    assert r.exit_code == 2 and "nope" in r.output and "intel" in r.output
    r = CliRunner().invoke(app, ["compare-model", str(tmp_path / "missing.clf"), str(sim)])
    assert r.exit_code == 2 and "missing.clf" in r.output


def test_refinement_brings_the_simulated_odometry_to_the_profile(fitted):
    """The simulator's own physics adds to the odometry's turn error; the refined settings take it out: the
    last iteration's residual is smaller than the first drive's error."""
    from navscope.calibrate.fit import refine_simulator

    once = refine_simulator(fitted.profile, iterations=1, duration=60.0)
    twice = refine_simulator(fitted.profile, iterations=2, duration=60.0)
    r1, r2 = once.simulator.residual, twice.simulator.residual
    assert set(r1) >= {"turn_error", "distance_scale", "speed_p50_mps"}
    assert abs(r2["turn_error"]) < abs(r1["turn_error"])
    assert twice.simulator.turn_error is not None and twice.simulator.refined_on.startswith("gen-office-1")
