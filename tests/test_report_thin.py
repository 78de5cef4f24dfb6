"""A long run's page shows a stride of its scans (report.build.MAX_PAGE_SCANS): the poses, lanes and scans at
the same indices, both scans of every drill-down and each incident's scan kept, the lanes' extremes kept."""

from __future__ import annotations

import base64

import numpy as np
import pytest


def _un(p):
    dt = {"f32": "<f4", "u16": "<u2", "u8": "u1"}[p["dtype"]]
    return np.frombuffer(base64.b64decode(p["b64"]), dtype=dt).reshape(p["shape"])


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    from navscope.io.synthetic import synthetic_dataset
    from navscope.nav import run_solutions
    from navscope.singularity import detect_run

    ds = synthetic_dataset(n_scans=80, n_beams=61, seed=4)
    out = run_solutions(ds, tmp_path_factory.mktemp("thin") / "R", solutions="ground-truth,encoder,vo-plicp-at")
    detect_run(out)
    return out


def test_page_index_keeps_a_stride_and_the_pairs_asked_for():
    from navscope.report.build import page_index

    assert page_index(50, [3], n_max=100).tolist() == list(range(50))
    k = page_index(1000, [7, 8, 501], n_max=100)
    assert k[0] == 0 and k[-1] == 999 and {7, 8, 501} <= set(k.tolist()) and len(k) <= 100 + 4


def test_a_long_run_page_is_thinned_consistently(run, monkeypatch):
    import navscope.report.build as build

    full = build.collect_report_data(run)
    assert full["thinned"] is None
    monkeypatch.setattr(build, "MAX_PAGE_SCANS", 25)
    thin = build.collect_report_data(run)
    T, Tt = _un(full["t"]), _un(thin["t"])
    n = thin["thinned"]["n_shown"]
    assert len(Tt) == n < len(T) and thin["thinned"]["n_scans"] == len(T) and thin["scans"]["n"] == n
    assert all(_un(p).shape == (n, 3) for p in thin["poses"].values())
    for lanes in thin["series"].values():
        assert all(_un(v).shape == (n,) for v in lanes.values())
    # a lane keeps each stride's extreme: the largest residual of the run is on the page
    lf, lt = _un(full["series"]["vo-plicp-at"]["residual"]), _un(thin["series"]["vo-plicp-at"]["residual"])
    assert np.nanmax(lt) == np.nanmax(lf)
    rf = _un(full["scans"]["ranges_cm"]).reshape(len(T), -1)
    rt = _un(thin["scans"]["ranges_cm"]).reshape(n, -1)
    for key, d in thin["drills"].items():
        kf = full["drills"][key]["k"]
        assert (Tt[d["k"] - 1], Tt[d["k"]]) == (T[kf - 1], T[kf])  # the pair's two scans, side by side
        assert (rt[d["k"] - 1] == rf[kf - 1]).all() and (rt[d["k"]] == rf[kf]).all()
    for s in thin["incidents"]:
        f = next(x for x in full["incidents"] if x["id"] == s["id"])
        assert Tt[s["k"]] == T[f["k"]]
