"""The run report in a real browser: Debian's chromium driven by Playwright (never a downloaded browser).

The page must load from file:// with no console error and no network request, open on the answer (a summary
line per solution and the map of the incidents, in the first 1280x800 viewport, nothing wider than the window),
draw every figure, and its timeline must respond to the slider, the incident list, the play button and the arrow
keys. Screenshots are saved under test-artifacts/ for a person to look at (the first screen of a simulated run:
report-first-screen.png) and the load time is printed (not asserted).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest

from test_report import make_run

CHROMIUM = Path("/usr/bin/chromium")
ARTIFACTS = Path(__file__).resolve().parents[1] / "test-artifacts"
LAUNCH_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        not CHROMIUM.exists(),
        reason="Debian's chromium is not installed at /usr/bin/chromium "
        "(apt-get install chromium); the browser tests need it",
    ),
]


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api", reason="the playwright python package is not installed")
    pw = sync_api.sync_playwright().start()
    try:
        b = pw.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=LAUNCH_ARGS)
    except Exception as exc:  # a broken chromium install: say so rather than fail obscurely
        pw.stop()
        pytest.skip(f"chromium at {CHROMIUM} could not be launched by Playwright: {exc}")
    yield b
    b.close()
    pw.stop()


@pytest.fixture(scope="module")
def report(tmp_path_factory) -> Path:
    from navscope.report import build_report

    run = make_run(tmp_path_factory.mktemp("browser-run"), n_scans=400)
    return build_report(run, figures=False)


class Page:
    """A loaded report page with what went wrong on the way recorded."""

    def __init__(self, browser, path: Path, viewport=(1400, 1000)):
        self.console_errors: list[str] = []
        self.failed: list[str] = []
        self.remote: list[str] = []
        self.ctx = browser.new_context(viewport={"width": viewport[0], "height": viewport[1]})
        self.page = self.ctx.new_page()
        self.page.on("console", lambda m: self.console_errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.console_errors.append(f"page error: {e}"))
        self.page.on("requestfailed", lambda r: self.failed.append(f"{r.url} {r.failure}"))

        def route(r):
            url = r.request.url
            if url.startswith(("file:", "data:")):
                r.continue_()
            else:
                self.remote.append(url)
                r.abort()

        self.page.route("**/*", route)
        t0 = time.perf_counter()
        self.page.goto(path.resolve().as_uri())
        self.page.wait_for_selector("body[data-ready='1']", state="attached", timeout=30_000)
        self.wall_s = time.perf_counter() - t0

    def attr(self, sel: str, name: str) -> str | None:
        return self.page.get_attribute(sel, name)

    def index(self) -> int:
        return int(self.attr("#timeline-map", "data-index"))

    def close(self):
        self.ctx.close()


@pytest.fixture()
def page(browser, report):
    p = Page(browser, report)
    yield p
    p.close()


def _ink(page, selector: str) -> int:
    """Number of non-white pixels drawn on a canvas."""
    return page.page.evaluate(
        """sel => { const c = document.querySelector(sel); const d = c.getContext('2d')
               .getImageData(0, 0, c.width, c.height).data; let n = 0;
               for (let i = 0; i < d.length; i += 4) if (d[i+3] > 0 && (d[i] < 245 || d[i+1] < 245 || d[i+2] < 245)) n++;
               return n; }""",
        selector,
    )


def test_loads_from_disk_with_no_error_and_no_network(page):
    assert page.console_errors == []
    assert page.failed == []
    assert page.remote == []
    assert page.page.title().startswith("navscope report")
    script_ms = float(page.attr("body", "data-script-ms"))
    nav = page.page.evaluate(
        "() => { const e = performance.getEntriesByType('navigation')[0]; return e.loadEventEnd || e.duration; }"
    )
    print(
        f"\nreport load (400 scans): {page.wall_s * 1000:.0f} ms to ready, load event {nav:.0f} ms, script {script_ms:.0f} ms"
    )


def test_every_figure_is_present(page, report):
    pg = page.page
    figures = pg.eval_on_selector_all("canvas[data-figure]", "els => els.map(e => e.dataset.figure)")
    # maps: ground truth beside every solution's cumulative map
    maps = pg.eval_on_selector_all("#maps-grid canvas[data-map]", "els => els.map(e => e.dataset.map)")
    assert maps == [
        "ground-truth",
        "encoder",
        "vo-nn-at",
        "vo-nn-dist",
        "vo-interp-at",
        "vo-interp-dist",
        "vo-plicp-at",
    ]
    for name in (
        "summary-map",
        "errors-err_pos_m",
        "errors-err_heading_deg",
        "errors-err_lat_m",
        "errors-err_long_m",
        "timeline-map",
        "timeline-series",
    ):
        assert name in figures
    for fig in figures:
        if fig.startswith("drill-"):
            continue  # drawn when a singularity is chosen (next test)
        assert _ink(page, f"canvas[data-figure='{fig}']") > 200, fig
    imgs = pg.eval_on_selector_all(
        "img[data-figure]", "els => els.map(e => [e.dataset.figure, e.complete, e.naturalWidth])"
    )
    assert imgs == [["png-trajectories", True, 400]]
    pg.click("figure[data-png='trajectories']")  # enlarges to the page's width
    assert "wide" in pg.get_attribute("figure[data-png='trajectories']", "class")
    # tables
    assert pg.locator("#metrics-table tr[data-solution]").count() == 6
    assert pg.locator("#summary-table tr[data-solution]").count() == 6
    # the incidents: the low-level ones are behind a switch
    ids = pg.eval_on_selector_all("#incident-table tr[data-incident-id]", "els => els.map(e => e.dataset.incidentId)")
    assert ids == ["I1", "I2"]
    assert pg.locator("#events-table tr[data-event]").count() == 2
    assert pg.locator("#streams-table tr[data-stream]").count() >= 3
    assert "fixture-corridor" in pg.inner_text("#dataset-table")


def test_slider_moves_the_robot(page):
    pg = page.page
    x0, y0 = float(page.attr("#timeline-map", "data-robot-x")), float(page.attr("#timeline-map", "data-robot-y"))
    readout0 = pg.inner_text("#timeline-readout")
    pg.locator("#timeline-slider").fill("200")
    assert page.index() == 200
    x1, y1 = float(page.attr("#timeline-map", "data-robot-x")), float(page.attr("#timeline-map", "data-robot-y"))
    assert abs(x1 - x0) + abs(y1 - y0) > 20  # 10 m along the corridor
    readout1 = pg.inner_text("#timeline-readout")
    assert readout1 != readout0 and "t = 20.0 s" in readout1 and "scan 200" in readout1
    # the pose table follows
    assert pg.inner_text("#timeline-poses tr[data-solution='ground-truth'] td:nth-child(2)") != "–"
    # zoomed on the robot: the view follows it (the robot stays at the centre while the slider moves)
    pg.select_option("#timeline-zoom", "4")
    w = int(page.attr("#timeline-map", "width"))
    h = int(page.attr("#timeline-map", "height"))
    for k in ("100", "300"):
        pg.locator("#timeline-slider").fill(k)
        assert abs(float(page.attr("#timeline-map", "data-robot-x")) - w / 2) < 2
        assert abs(float(page.attr("#timeline-map", "data-robot-y")) - h / 2) < 2
    assert _ink(page, "#timeline-map") > 200
    pg.select_option("#timeline-zoom", "1")
    assert page.console_errors == []


def test_choosing_an_incident_jumps_there_and_opens_its_drilldown(page):
    pg = page.page
    row = pg.locator("#incident-table tr[data-incident-id='I2']")  # the wall hit, seen by four solutions
    t_peak = float(row.get_attribute("data-t-peak"))
    k = int(row.get_attribute("data-k"))
    row.click()
    assert page.index() == k
    assert abs(float(page.attr("#timeline-map", "data-t")) - t_peak) < 0.051
    assert pg.input_value("#timeline-slider") == str(k)
    # the meta-data at that scan: the match stopped at the iteration cap there
    assert pg.inner_text("#timeline-poses tr[data-solution='vo-nn-at'] td:nth-child(6)") == "max_iterations"
    assert pg.inner_text("#timeline-poses tr[data-solution='encoder'] td:nth-child(6)") == ""
    assert pg.is_visible("#drilldown")
    assert page.attr("#drilldown", "data-incident-id") == "I2"
    assert page.attr("#drilldown", "data-pair") == f"{k - 1},{k}"
    assert page.attr("#drilldown", "data-variant") == "interp-at"  # the solution it hit hardest
    assert pg.locator("#drill-solutions tr[data-solution]").count() == 4
    assert "pushed against a wall" in pg.inner_text("#drill-incident")
    for fig in ("drill-before", "drill-after", "drill-corr", "drill-conv", "drill-dmax"):
        assert _ink(page, f"#{fig}") > 200, fig
    assert pg.locator("#drill-table tr[data-variant]").count() == 5
    # another variant redraws the 'after' view
    before = pg.evaluate("() => document.getElementById('drill-after').toDataURL()")
    pg.click("#drill-variants button[data-variant='nn-at']")
    assert page.attr("#drilldown", "data-variant") == "nn-at"
    assert pg.evaluate("() => document.getElementById('drill-after').toDataURL()") != before
    # the strip under the slider: a click on an incident's peak chooses it
    pg.locator("#timeline-strip").scroll_into_view_if_needed()
    box = pg.locator("#timeline-strip").bounding_box()
    w = int(page.attr("#timeline-strip", "width"))
    tmax = pg.evaluate("() => { const t = window.navscopeReport.times; return t[t.length - 1]; }")
    x = box["x"] + (62 + 8.8 / tmax * (w - 72)) * box["width"] / w  # the corridor incident peaks at 8.8 s
    pg.mouse.click(x, box["y"] + 18)
    assert page.attr("#drilldown", "data-incident-id") == "I1"
    pg.click("#incident-table tr[data-incident-id='I2']")
    # the timeline's own chooser jumps as well
    pg.select_option("#timeline-incident", "I1")
    corr = pg.locator("#incident-table tr[data-incident-id='I1']")
    assert page.index() == int(corr.get_attribute("data-k"))
    assert page.attr("#drilldown", "data-incident-id") == "I1"
    assert page.console_errors == []


def test_focus_and_filters(page):
    pg = page.page
    before = pg.evaluate("() => document.getElementById('errors-err_pos_m').toDataURL()")
    pg.select_option("#errors-focus", "encoder")
    assert page.attr("body", "data-focus") == "encoder"
    assert pg.input_value("#timeline-focus") == "encoder"  # both choosers agree
    assert pg.evaluate("() => document.getElementById('errors-err_pos_m').toDataURL()") != before
    pg.select_option("#timeline-focus", "")
    assert page.attr("body", "data-focus") == ""
    # the incident list: by cause, by severity
    rows = "#incident-table tr[data-incident-id]"
    pg.select_option("#incident-filter-cause", "wall-contact")
    assert pg.eval_on_selector_all(rows, "els => els.map(e => e.dataset.incidentId)") == ["I2"]
    pg.select_option("#incident-filter-cause", "")
    pg.select_option("#incident-sort", "severity")
    sev = pg.eval_on_selector_all(rows, "els => els.map(e => parseFloat(e.children[6].textContent))")
    assert sev == sorted(sev, reverse=True) and len(sev) == 2
    assert page.console_errors == []


def test_arrow_keys_step_scan_by_scan_and_play_advances(page):
    pg = page.page
    pg.locator("#timeline-slider").fill("50")
    pg.click("#timeline-readout")  # focus off the slider: the page's own key handling
    pg.keyboard.press("ArrowRight")
    assert page.index() == 51
    pg.keyboard.press("ArrowRight")
    pg.keyboard.press("ArrowLeft")
    assert page.index() == 51
    pg.keyboard.press("Shift+ArrowRight")
    assert page.index() == 61
    pg.focus("#timeline-slider")  # on the slider itself, one step per key press too
    pg.keyboard.press("ArrowRight")
    assert page.index() == 62
    pg.click("#timeline-play")
    pg.wait_for_timeout(600)
    pg.click("#timeline-play")
    moved = page.index()
    assert moved > 62
    pg.wait_for_timeout(200)
    assert page.index() == moved  # paused
    assert page.console_errors == []


def test_screenshot_for_a_person_to_look_at(page):
    ARTIFACTS.mkdir(exist_ok=True)
    pg = page.page
    pg.click("#incident-table tr[data-incident-id='I2']")
    pg.screenshot(path=str(ARTIFACTS / "report-full.png"), full_page=True)
    pg.locator("#section-timeline").screenshot(path=str(ARTIFACTS / "report-timeline.png"))
    pg.locator("#section-incidents").screenshot(path=str(ARTIFACTS / "report-drilldown.png"))
    for name in ("report-full.png", "report-timeline.png", "report-drilldown.png"):
        assert (ARTIFACTS / name).stat().st_size > 20_000


def test_load_time_at_demo_scale(browser, tmp_path):
    """~2500 scans of 181 beams and 7 solutions (the demo's size); a real run via NAVSCOPE_REPORT_RUN."""
    from navscope.report import build_report

    run = os.environ.get("NAVSCOPE_REPORT_RUN")
    if run:
        path = build_report(Path(run))
        what = run
    else:
        sols = ["ground-truth", "encoder", "vo-nn-at", "vo-nn-dist", "vo-interp-at", "vo-interp-dist", "vo-plicp-at"]
        path = build_report(make_run(tmp_path / "demo-scale", n_scans=2500, solutions=sols), figures=False)
        what = "2500-scan fixture"
    p = Page(browser, path)
    try:
        assert p.console_errors == [] and p.failed == [] and p.remote == []
        script_ms = float(p.attr("body", "data-script-ms"))
        nav = p.page.evaluate(
            "() => { const e = performance.getEntriesByType('navigation')[0]; return e.loadEventEnd || e.duration; }"
        )
        print(
            f"\nreport load ({what}, {path.stat().st_size / 1e6:.2f} MB): {p.wall_s * 1000:.0f} ms to ready, "
            f"load event {nav:.0f} ms, script {script_ms:.0f} ms"
        )
        p.page.locator("#timeline-slider").fill("2000" if not run else "100")
        assert p.index() > 0
        if run:
            ARTIFACTS.mkdir(exist_ok=True)
            p.page.screenshot(path=str(ARTIFACTS / "report-demo.png"), full_page=True)
    finally:
        p.close()


def _first_screen_checks(p: Page, solutions: list[str]) -> None:
    """The answer at a glance: every solution's summary line inside the 1280x800 viewport, nothing wider
    than the window."""
    pg = p.page
    vw, vh = pg.viewport_size["width"], pg.viewport_size["height"]
    for s in solutions:
        box = pg.locator(f"#summary-table tr[data-solution='{s}']").bounding_box()
        assert box is not None and box["y"] >= 0 and box["y"] + box["height"] <= vh, (s, box)
        assert box["x"] + box["width"] <= vw, (s, box)
    mbox = pg.locator("#summary-map").bounding_box()
    assert mbox["y"] < vh and mbox["x"] + mbox["width"] <= vw
    assert "Reference:" in pg.inner_text("#summary-reference")
    overflow = pg.evaluate("() => [document.documentElement.scrollWidth, document.documentElement.clientWidth]")
    assert overflow[0] <= overflow[1], f"the page is wider than the window: {overflow}"
    # and nothing sticks out of the window further down either (wide tables scroll inside their own box)
    wide = pg.evaluate("""() => Array.from(document.querySelectorAll('section > *, section .cols > *, figure'))
        .filter(e => e.getBoundingClientRect().right > document.documentElement.clientWidth + 1)
        .map(e => e.tagName + '#' + e.id)""")
    assert wide == []


def _click_map_incident(p: Page, incident_id: str | None = None) -> str:
    """Click an incident's marker on the summary map; returns the incident's id."""
    pg = p.page
    markers = json.loads(pg.get_attribute("#summary-map", "data-markers"))
    assert markers, "incidents marked on the map"
    m = next(m for m in markers if m["id"] == incident_id) if incident_id else markers[-1]  # the most severe
    box = pg.locator("#summary-map").bounding_box()
    w = int(pg.get_attribute("#summary-map", "width"))
    h = int(pg.get_attribute("#summary-map", "height"))
    pg.mouse.click(box["x"] + m["x"] * box["width"] / w, box["y"] + m["y"] * box["height"] / h)
    return m["id"]


def test_the_first_screen_answers(browser, report):
    p = Page(browser, report, viewport=(1280, 800))
    try:
        assert p.console_errors == [] and p.failed == [] and p.remote == []
        _first_screen_checks(p, ["encoder", "vo-nn-at", "vo-nn-dist", "vo-interp-at", "vo-interp-dist", "vo-plicp-at"])
        pg = p.page
        line = pg.inner_text("#summary-table tr[data-solution='vo-nn-at']")
        assert "ATE" in line and "I2" in line and "pushed against a wall" in line and "m" in line
        verdict = pg.get_attribute("#summary-table tr[data-solution='encoder']", "data-verdict")
        assert verdict in ("good", "degraded", "lost")
        assert "ground truth" in pg.inner_text("#summary-reference")
        iid = _click_map_incident(p, "I2")
        assert pg.is_visible("#drilldown") and p.attr("#drilldown", "data-incident-id") == iid
        assert pg.locator("#drilldown").bounding_box()["y"] < 200  # scrolled to it
        assert p.console_errors == []
    finally:
        p.close()


def test_a_simulated_run_in_the_browser(browser, simulated_run):
    """The demo pipeline on a short drive (shared by the session), then its page: the first screen answers,
    every figure, an incident on the map opens its drill-down; the first screen is saved for a person to look at."""
    path = simulated_run / "report.html"
    run = json.loads((simulated_run / "run.json").read_text())
    p = Page(browser, path, viewport=(1280, 800))
    try:
        pg = p.page
        assert p.console_errors == [] and p.failed == [] and p.remote == []
        ARTIFACTS.mkdir(exist_ok=True)
        pg.screenshot(path=str(ARTIFACTS / "report-first-screen.png"))
        _first_screen_checks(p, [s for s in run["solutions"] if s != "ground-truth"])
        imgs = pg.eval_on_selector_all("img[data-figure]", "els => els.map(e => [e.dataset.figure, e.naturalWidth])")
        assert {"png-maps", "png-errors", "png-trajectories"} <= {n for n, _ in imgs} and all(w > 100 for _, w in imgs)
        for fig in pg.eval_on_selector_all("canvas[data-figure]", "els => els.map(e => e.dataset.figure)"):
            if not fig.startswith("drill-"):
                assert _ink(p, f"canvas[data-figure='{fig}']") > 100, fig
        if pg.get_attribute("#summary-map", "data-markers") not in (None, "[]"):
            iid = _click_map_incident(p)
            assert pg.is_visible("#drilldown") and p.attr("#drilldown", "data-incident-id") == iid
            assert _ink(p, "#drill-before") > 100
        # the score of `singularities --score` is explained where it is shown, "-" where a figure means nothing
        assert pg.is_visible("#incident-score")
        note = pg.text_content("#score-note")
        assert "event log" in note and "Chance" in note and "seconds" in note
        cells = pg.eval_on_selector_all("#score-table tr", "rs => rs.map(r => [...r.cells].map(c => c.textContent))")
        assert cells[0][:5] == ["detector", "solution", "precision", "chance", "recall"] and len(cells) > 1
        pg.locator("#timeline-slider").fill("100")
        assert p.index() == 100
        pg.screenshot(path=str(ARTIFACTS / "report-simulated.png"), full_page=True)
        assert (ARTIFACTS / "report-first-screen.png").stat().st_size > 20_000
        assert p.console_errors == []
    finally:
        p.close()


def test_a_run_without_ground_truth(browser, tmp_path):
    """A real log has no ground truth: the same page, judged against the relations, saying so."""
    from navscope.report import build_report

    sols = ["encoder", "vo-nn-at", "vo-interp-at"]
    run = make_run(tmp_path / "nogt", n_scans=150, evaluated=False, solutions=sols)
    p = Page(browser, build_report(run, figures=False), viewport=(1280, 800))
    try:
        assert "none" in p.page.inner_text("#summary-reference")
        assert "not been evaluated" in p.page.inner_text("#metrics-note")
    finally:
        p.close()
    rel = {
        "n_relations": 2984,
        "matched": 1639,
        "matched_fraction": 1639 / 2984,
        "tolerance_s": 0.001,
        "match": "stamp",
        "local": {
            "n": 1500,
            "trans_m": {"mean": 0.02, "std": 0.01, "max": 0.1},
            "rot_deg": {"mean": 0.5, "std": 0.2, "max": 2.0},
        },
        "all": {
            "n": 1639,
            "trans_m": {"mean": 1.2, "std": 0.5, "max": 3.0},
            "rot_deg": {"mean": 3.0, "std": 1.0, "max": 9.0},
        },
    }
    (run / "evaluation.json").write_text(
        json.dumps(
            {
                "reference": "relations",
                "align": "se2",
                "relations_file": "/data/intel.relations",
                "relations_tolerance_s": 0.001,
                "relations_match": "stamp",
                "n_relations": 2984,
                "solutions": {s: {"ate_m": None, "relations": rel, "completeness": 1.0, "errors": None} for s in sols},
            }
        )
    )
    p = Page(browser, build_report(run, figures=False), viewport=(1280, 800))
    try:
        pg = p.page
        assert p.console_errors == [] and p.failed == [] and p.remote == []
        _first_screen_checks(p, sols)
        ref = pg.inner_text("#summary-reference")
        assert "relations" in ref and "intel.relations" in ref and "1639 of 2984" in ref
        assert "--relations-match interpolate" in ref  # 55 % matched: the hint
        assert "0.020 m / 0.50°" in pg.inner_text("#summary-table tr[data-solution='encoder']")
        keys = pg.eval_on_selector_all("#metrics-table th[data-metric]", "els => els.map(e => e.dataset.metric)")
        assert "relations.local.trans_m.mean" in keys and not any("matched" in k or "tolerance" in k for k in keys)
        assert "Ground-truth" not in pg.inner_text("#section-maps")
        assert pg.eval_on_selector_all("#maps-grid canvas[data-map]", "els => els.map(e => e.dataset.map)") == sols
        assert "No error series" in pg.inner_text("#section-errors")
        x0 = p.attr("#timeline-map", "data-robot-x")
        pg.locator("#timeline-slider").fill("120")
        assert p.attr("#timeline-map", "data-robot-x") != x0  # the robot drawn from the encoder
        pg.click("#incident-table tr[data-incident-id='I2']")
        assert "No ground truth" in pg.inner_text("#drill-note")
        assert _ink(p, "#drill-after") > 100 and _ink(p, "#drill-corr") > 100
        assert p.console_errors == []
    finally:
        p.close()


# ------------------------------------------------------------------------------------------ the first screen's content
VIEWPORTS = [(1280, 800), (1920, 1080)]


@pytest.fixture(scope="module")
def intel_page_run(intel_excerpt) -> Path:
    """The page of the Intel excerpt (conftest: no ground truth, evaluated with its relations), every figure."""
    from navscope.report import build_report

    build_report(intel_excerpt)
    return intel_excerpt


_FIXED = {  # the one rule of navscope.base.numbers, as the first screen prints it
    "m": r"-?\d+\.\d{3} m",
    "deg": r"-?\d+\.\d{2}°",
}


def _content_checks(p: Page, run: Path) -> None:
    """Items 1-4 of the first screen: the best first and named, each row's worst the incident that cost it most
    with its own cause and level, numbers by the one rule, the timeline on the best solution's map."""
    import re

    from navscope.report.build import collect_report_data

    data = collect_report_data(run)
    pg = p.page
    rows = pg.eval_on_selector_all("#summary-table tr[data-solution]", "els => els.map(e => e.dataset.solution)")
    assert rows == [r["solution"] for r in data["summary"]]  # best first, as the data ranks them
    best = data["reference"]["best_solution"]
    assert best == rows[0] and pg.get_attribute(f"#summary-table tr[data-solution='{best}']", "data-best") == "1"
    note = pg.inner_text("#summary-note")
    assert f"Best on this run: {best}" in note and "cost it most" in note
    assert pg.input_value("#timeline-solution") == best  # the timeline opens on the best solution's map
    for r in data["summary"]:
        line = pg.inner_text(f"#summary-table tr[data-solution='{r['solution']}']")
        assert r["verdict"] in line
        for m in re.findall(r"-?\d+\.\d+ m\b", line):
            assert re.fullmatch(_FIXED["m"], m), (r["solution"], m)
        for d in re.findall(r"-?\d+\.\d+°", line):
            assert re.fullmatch(_FIXED["deg"], d), (r["solution"], d)
        w = r["worst"]
        if w is None:
            continue
        assert w["id"] in line and w["level"] in line
        if w["cost_text"]:
            assert w["cost_text"] in line
        cause_cell = pg.get_attribute(f"#summary-table tr[data-solution='{r['solution']}'] td.why", "data-cause")
        assert cause_cell == w["cause"]  # the solution's own finding, not the merged incident's
    verdicts = {r["verdict"] for r in data["summary"]}
    if len(data["summary"]) > 2 and data["reference"]["kind"] != "none":
        assert len(verdicts) > 1 or verdicts == {"good"}, verdicts  # the verdict tells solutions apart


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=["1280x800", "1920x1080"])
def test_the_first_screen_of_a_simulated_run(browser, simulated_run, viewport):
    p = Page(browser, simulated_run / "report.html", viewport=viewport)
    try:
        assert p.console_errors == []
        run = json.loads((simulated_run / "run.json").read_text())
        _first_screen_checks(p, [s for s in run["solutions"] if s != "ground-truth"])
        _content_checks(p, simulated_run)
    finally:
        p.close()


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=["1280x800", "1920x1080"])
def test_the_first_screen_of_a_real_log(browser, intel_page_run, viewport):
    """Intel: judged against the relations; the error section points at the relations' figure; no testbed
    section; each row's cause is its own; every figure embedded and drawn."""
    p = Page(browser, intel_page_run / "report.html", viewport=viewport)
    try:
        pg = p.page
        assert p.console_errors == [] and p.remote == []
        _first_screen_checks(p, ["encoder", "vo-nn-at", "vo-plicp-at"])
        _content_checks(p, intel_page_run)
        assert "relations" in pg.inner_text("#summary-reference")
        assert not pg.is_visible("#section-events")
        assert "relations" in pg.inner_text("#section-errors")
        imgs = pg.eval_on_selector_all("img[data-figure]", "els => els.map(e => [e.dataset.figure, e.naturalWidth])")
        names = {n for n, _ in imgs}
        assert {"png-errors", "png-singularities_errors", "png-singularities_trajectory"} <= names
        assert all(w > 100 for _, w in imgs)
    finally:
        p.close()


@pytest.fixture(scope="module")
def maze_run(tmp_path_factory) -> Path:
    """A generated maze (the README's `world generate --seed 7 --kind maze`), 40 s through the whole road."""
    from navscope.run.pipeline import run_pipeline
    from navscope.sim import simulate
    from navscope.sim.generate import generate_world

    g = generate_world(7, "maze")
    ds = simulate(g.world, seed=1, duration=40.0)
    run = tmp_path_factory.mktemp("maze") / "RUN"
    run_pipeline(ds, run, score=True)
    return run


@pytest.mark.parametrize("viewport", VIEWPORTS, ids=["1280x800", "1920x1080"])
def test_the_first_screen_of_a_generated_maze(browser, maze_run, viewport):
    """Items 1-4 of the first screen on a world nobody tuned the page on: a line per solution inside the
    window, best first, each row's worst incident its own, verdicts that tell the solutions apart."""
    p = Page(browser, maze_run / "report.html", viewport=viewport)
    try:
        assert p.console_errors == [] and p.remote == []
        run = json.loads((maze_run / "run.json").read_text())
        _first_screen_checks(p, [s for s in run["solutions"] if s != "ground-truth"])
        _content_checks(p, maze_run)
        assert "ground truth" in p.page.inner_text("#summary-reference")
    finally:
        p.close()
