"""The HTML replay (robosim.viz.html): its data against the simulation, its size limits, the CLI,
and the page itself in a real browser (headless Chromium through Playwright)."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest

from robosim.sim.simulation import make_grid, run
from robosim.sim.trace import Trace, TraceRecorder, replay_grid
from robosim.viz import html as rhtml
from robosim.world.overrides import load_world_with_sets
from tests._cli import robosim
from tests.conftest import PAPER

CHROMIUM = os.environ.get("ROBOSIM_CHROMIUM", "/usr/bin/chromium")
#: The launch flags: no network of its own, no first-run work, a fresh profile per test.
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                 "--no-first-run", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync"]


@pytest.fixture(scope="module")
def trace() -> Trace:
    """Scene 7 for its first 15 s (150 readings): walls, echoes and no-echo readings."""
    world = load_world_with_sets(PAPER / "07_right_angle_and_z_wall.yaml",
                                 [("limits.max_time", 15.0)])
    rec = TraceRecorder()
    run(world, on_step=rec)
    return rec.trace()


def _reference(trace: Trace, rule: str, k: int, row: int, col: int) -> dict:
    """The simulation's own arithmetic for cell (row, col) at reading k: the masses before, and
    for each sonar whose reading changed it, the sensor masses and the result (one reading at a
    time through the grid's compiled update, which gives the run's masses bit for bit)."""
    from robosim.evidence.grid import beam_masses

    grid = make_grid(trace.to_world(), rule=rule)
    for j in range(k):
        grid.update(trace.sonar_poses[j], trace.ranges_m[j])
    before = grid.copy_masses()[row, col].copy()
    mdl = grid.model
    ny, nx = grid.shape
    steps = []
    for s in range(trace.ranges_m.shape[1]):
        p = trace.sonar_poses[k, s]
        rows, cols, me, mo = beam_masses(
            grid.x_min_m, grid.y_min_m, grid.cell_size_m, ny, nx, p[0], p[1], p[2],
            trace.ranges_m[k, s], mdl.eps_m, 0.5 * mdl.divergence_rad, mdl.max_range_m,
            grid.kappa, mdl.variant == "literal", mdl.angular_weighting, grid.kappa_no_echo)
        prev = grid.copy_masses()[row, col].copy()
        grid.update(trace.sonar_poses[k, s:s + 1], trace.ranges_m[k, s:s + 1])
        hit = np.nonzero((rows == row) & (cols == col))[0]
        if len(hit):
            b = (me[hit[0]], mo[hit[0]], 1.0 - me[hit[0]] - mo[hit[0]])
            steps.append({"sonar": s, "b": b, "K": prev[0] * b[1] + prev[1] * b[0],
                          "after": grid.copy_masses()[row, col].copy()})
    return {"before": before, "steps": steps, "after": grid.copy_masses()[row, col].copy()}


def _busy_cell(data: rhtml.ReplayData, trace: Trace, nx: int) -> tuple[int, int, int]:
    """(reading, row, col) of a cell that two or more readings of one step change, one of them
    with an echo: the case worth checking by hand."""
    n, s = trace.ranges_m.shape
    off, cells = data.readings_off, data.readings_cells
    for k in range(n // 2, n):
        seen: dict[int, list[int]] = {}
        for j in range(s):
            for c in cells[off[k * s + j]:off[k * s + j + 1]]:
                seen.setdefault(int(c), []).append(j)
        for c, js in seen.items():
            if len(js) >= 2 and any(np.isfinite(trace.ranges_m[k, j]) for j in js):
                return k, c // nx, c % nx
    raise AssertionError("no cell changed twice in one step")


# --- the data ------------------------------------------------------------------------------------


@pytest.mark.parametrize("rule", ["dsmh", "dempster", "pcr5", "logodds"])
def test_replay_reading_by_reading_equals_the_run(trace, rule):
    data = rhtml.replay_payload(trace, [rule])
    ref = replay_grid(trace, rule=rule).copy_masses()
    assert np.array_equal(data.streams[rule].final, ref)  # bit for bit


def test_frames_rebuild_the_quantised_masses(trace):
    data = rhtml.replay_payload(trace, ["dsmh"])
    g = data.meta["grid"]
    ncells = g["nx"] * g["ny"]
    frames = rhtml._frames(len(trace), 7)
    b = rhtml._bucket(data.streams["dsmh"], frames, ncells)
    q = np.zeros((ncells, 4), dtype=np.uint16)
    q[:, 2] = rhtml.QUANT
    for f in range(len(frames)):
        sl = slice(b["off"][f], b["off"][f + 1])
        q[b["cell"][sl]] = b["q"][sl]
    final = data.streams["dsmh"].final.reshape(-1, 3)
    assert np.max(np.abs(q[:, :3] / rhtml.QUANT - final)) <= 0.5 / rhtml.QUANT + 1e-12


def test_paper_scene_within_3_mb_even_for_a_full_length_run(trace):
    """The longest run a paper scene allows (300 s, 3000 readings), at 0.8 m cells, for two
    rules side by side: within 3 MB (frames decimated if needed, with a warning; the exact cell
    panel kept)."""
    reps = math.ceil(3000 / len(trace))
    long = dataclasses.replace(
        trace, robot_poses=np.tile(trace.robot_poses, (reps, 1))[:3000],
        sonar_poses=np.tile(trace.sonar_poses, (reps, 1, 1))[:3000],
        ranges_m=np.tile(trace.ranges_m, (reps, 1))[:3000],
        commands=np.tile(trace.commands, (reps, 1))[:3000])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        html, info = rhtml.build_html(long, ["dsmh", "dempster"])
    assert len(html.encode()) <= rhtml.DEFAULT_BUDGET_BYTES
    assert info["exact"]


def test_over_budget_decimates_then_drops_exact_data_with_warnings(trace):
    html, info = rhtml.build_html(trace)
    full = info["bytes"]
    with pytest.warns(UserWarning, match="one reading in"):
        _, info = rhtml.build_html(trace, budget_bytes=int(full * 0.8))
    assert info["every"] > 1 and info["exact"] and info["bytes"] <= full * 0.8
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _, info = rhtml.build_html(trace, budget_bytes=int(full * 0.3))
    assert not info["exact"]
    assert any("quantised masses only" in str(w.message) for w in caught)
    with pytest.raises(rhtml.ReplayTooLarge):
        rhtml.build_html(trace, budget_bytes=10_000)


def test_page_is_self_contained(trace, tmp_path):
    info = rhtml.write_html(tmp_path / "r.html", trace)
    text = (tmp_path / "r.html").read_text()
    assert info["bytes"] == len(text.encode())
    for needle in ("http://", "https://", "<script src", "<link "):
        assert needle not in text
    payload = text.split('id="replay-data">', 1)[1].split("</script>", 1)[0]
    assert json.loads(payload)["meta"]["n_readings"] == len(trace)


def test_cli_run_html_and_replay(tmp_path):
    tr, page, cmp = tmp_path / "t.npz", tmp_path / "run.html", tmp_path / "cmp.html"
    r = robosim("run", "paper/03", "--set", "limits.max_time=3", "--save-trace", str(tr),
                "--html", str(page))
    assert r.returncode == 0, r.stderr
    assert page.stat().st_size > 1000 and tr.is_file()
    r = robosim("replay", str(tr), "--html", str(cmp), "--rules", "dsmh,dempster")
    assert r.returncode == 0, r.stderr
    assert "rules dsmh, dempster" in r.stdout
    r = robosim("replay", str(tmp_path / "missing.npz"), "--html", str(cmp))
    assert r.returncode == 2 and "trace file not found" in r.stderr


# --- in a real browser ---------------------------------------------------------------------------


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium (the distribution's /usr/bin/chromium) through Playwright, which
    never downloads a browser of its own here; skipped, saying why, where either is missing."""
    if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium, or set "
                    "ROBOSIM_CHROMIUM)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install -e '.[test]')")
    profile = tempfile.mkdtemp(prefix="robosim-chromium-")
    try:
        with sync_playwright() as p:
            ctx = p.chromium.launch_persistent_context(
                profile, executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
                viewport={"width": 1400, "height": 1000})
            try:
                yield ctx
            finally:
                ctx.close()
    finally:
        shutil.rmtree(profile, ignore_errors=True)


def _open(ctx, path: Path):
    page = ctx.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("requestfailed", lambda r: errors.append("request " + r.url))
    page.goto(path.resolve().as_uri())
    page.wait_for_function("window.__replay && window.__replay.ready", timeout=60_000)
    return page, errors


def _click_cell(page, rule_index: int, row: int, col: int, meta: dict) -> None:
    """A real mouse click at the centre of cell (row, col) on the map of rule ``rule_index``."""
    g = meta["grid"]
    x_m = g["x_min"] + (col + 0.5) * g["cs"]
    y_m = g["y_min"] + (row + 0.5) * g["cs"]
    box = page.locator(f"#map-{rule_index}").bounding_box()
    w, h = page.evaluate(f"[document.getElementById('map-{rule_index}').width, "
                         f"document.getElementById('map-{rule_index}').height]")
    pad = 6
    scale = (w - 2 * pad) / meta["arena_m"][0]
    ox, oy = meta.get("arena_origin_m", (0.0, 0.0))  # the arena's lower-left corner
    px, py = pad + (x_m - ox) * scale, h - pad - (y_m - oy) * scale
    page.mouse.click(box["x"] + px * box["width"] / w, box["y"] + py * box["height"] / h)


def _shown(page, key: str) -> tuple[float, str]:
    el = page.locator(f'[data-key="{key}"]')
    return float(el.get_attribute("data-val")), el.inner_text().strip()


#: World names that stop a page whose inline JSON escapes only "</": an HTML comment opener
#: before a script tag (the parser then reads the real closing tag as the comment's), the
#: closing tag itself, an ampersand entity, and the JavaScript line separators.
HOSTILE_NAMES = ["<!--<script>", "</script><script>alert(1)</script>", "x<!--<script>y",
                 "&amp; \u2028 \u2029 <b>bold</b>"]


@pytest.mark.parametrize("name", HOSTILE_NAMES)
def test_browser_page_starts_whatever_the_worlds_name(browser, trace, tmp_path, name):
    named = dataclasses.replace(trace, world={**trace.world, "name": name})
    path = tmp_path / "replay.html"
    rhtml.write_html(path, named)
    page, errors = _open(browser, path)  # waits until the page's script has started
    assert page.inner_text("#title") == name  # shown as text, never as markup
    assert page.evaluate("document.querySelectorAll('script').length") == 2
    assert not errors, errors
    page.close()


@pytest.mark.parametrize("rules", [["dsmh"], ["pcr5", "dempster"]])
def test_browser_steps_clicks_and_shows_the_simulations_masses(browser, trace, tmp_path, rules):
    path = tmp_path / "replay.html"
    info = rhtml.write_html(path, trace, rules)
    data = info["data"]
    nx = data.meta["grid"]["nx"]
    k, row, col = _busy_cell(data, trace, nx)
    page, errors = _open(browser, path)
    # Step there with the buttons: to the frame, then one step back and one forward.
    frame = page.evaluate(f"window.__replay.frameOfStep({k})")
    page.evaluate(f"window.__replay.goFrame({frame + 1})")
    page.click("#back")
    assert page.evaluate("document.body.dataset.frame") == str(frame)
    assert f"step {k} of" in page.inner_text("#stepinfo")
    _click_cell(page, 0, row, col, data.meta)
    assert f"Cell row {row}, column {col}" in page.inner_text("#cell")
    for ri, rule in enumerate(rules):
        ref = _reference(trace, rule, k, row, col)
        assert len(ref["steps"]) >= 2
        for name, want in (("before", ref["before"]), ("after", ref["after"])):
            for c, v in zip("eou", want, strict=True):
                got, text = _shown(page, f"r{ri}-{name}-{c}")
                assert abs(got - v) <= 1e-9 and text == f"{v:.4f}", (rule, name, c, got, v)
        rows = page.locator(f'.rule-panel[data-rule="{rule}"] tr[data-sonar]')
        assert rows.count() == len(ref["steps"])
        for n, st in enumerate(ref["steps"]):
            assert rows.nth(n).get_attribute("data-sonar") == str(st["sonar"])
            for c, v in zip("eou", st["b"], strict=True):
                got, text = _shown(page, f"r{ri}-s{n}-b-{c}")
                assert abs(got - v) <= 1e-9 and text == f"{v:.4f}"
            for c, v in zip("eou", st["after"], strict=True):
                got, text = _shown(page, f"r{ri}-s{n}-after-{c}")
                assert abs(got - v) <= 1e-9 and text == f"{v:.4f}"
            got, _ = _shown(page, f"r{ri}-s{n}-k")
            assert abs(got - st["K"]) <= 1e-9
    # Every layer draws, play runs, and nothing logged an error.
    for layer in ("decision", "mE", "mO", "mU", "betp", "conflict", "truth", "errors", "belief"):
        page.select_option("#layer", layer)
    page.click("#play")
    page.wait_for_timeout(300)
    page.click("#play")
    assert errors == [] and page.evaluate("window.__replayErrors") == []
    page.close()


def test_browser_page_without_exact_data_says_so(browser, trace, tmp_path):
    path = tmp_path / "small.html"
    full = rhtml.build_html(trace)[1]["bytes"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rhtml.write_html(path, trace, budget_bytes=int(full * 0.3))
    page, errors = _open(browser, path)
    page.evaluate("window.__replay.select(3, 3)")
    assert "quantised to 1e-4" in page.inner_text("#cell")
    assert errors == []
    page.close()


def test_planner_cost_to_go_is_a_layer_of_run_html(browser, tmp_path):
    from robosim import cli

    page_path = tmp_path / "p.html"
    assert cli.main(["run", "paper/10", "--controller", "planner", "--set",
                     "limits.max_time=3", "--html", str(page_path), "--json"]) == 0
    assert '"cost_off"' in page_path.read_text()
    page, errors = _open(browser, page_path)
    assert page.get_attribute("#footer", "data-cost") == "1"
    page.select_option("#layer", "cost")
    page.evaluate("window.__replay.goFrame(20)")
    assert "cost-to-go" in page.inner_text("#legend")
    assert float(page.inner_text("#cost-max")) > 0
    assert errors == []
    page.close()
