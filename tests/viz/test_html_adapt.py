"""The HTML replay of a changing world (robosim.viz.html_adapt): the adaptive grid aged as the run
ages it, its conflict layers and moving label as layers of the page, and the movers' cells."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim.evidence.adapt import MOVING
from robosim.sim.simulation import run
from robosim.sim.trace import Trace, TraceRecorder, replay_grid
from robosim.viz import html as rhtml
from robosim.viz import html_adapt
from robosim.world.loading import world_from_dict
from tests.viz.test_html import _open, browser  # noqa: F401  (a fixture, used by name)

WORLD = {
    "name": "a disc crossing", "arena": {"width": 8.0, "height": 6.0},
    "start": {"x": 1.0, "y": 3.0, "heading": 0}, "goal": {"x": 7.0, "y": 3.0},
    "controller": {"type": "reactive"}, "limits": {"max_time": 8.0},
    "grid": {"cell_size": 0.2, "conflict_kinds": True, "forget": 0.2},
    "movers": [{"radius": 0.3, "path": [[3.5, 0.8], [3.5, 5.2]], "speed": 0.6}],
}


@pytest.fixture(scope="module")
def trace() -> Trace:
    rec = TraceRecorder()
    run(world_from_dict(WORLD), on_step=rec)
    return rec.trace()


def _rebuild(b: dict, upto: int, ncells: int, cols: int,
             start: tuple[int, ...] | None = None) -> np.ndarray:
    """A bucketed stream's values at frame ``upto``, rebuilt from its changes as the page does
    from ``start`` (each cell's values before any change; default 0)."""
    q = np.zeros((ncells, cols), dtype=np.int64)
    if start is not None:
        q[:] = start
    for f in range(upto + 1):
        sl = slice(b["off"][f], b["off"][f + 1])
        q[b["cell"][sl]] = b["q"][sl][:, :cols]
    return q


def test_layers_and_aged_masses_rebuild_as_the_run_left_them(trace):
    data = rhtml.replay_payload(trace, ["dsmh"])
    ref = replay_grid(trace)  # the run's grid, aged before every reading as the run ages it
    assert np.array_equal(data.streams["dsmh"].final, ref.copy_masses())
    g = data.meta["grid"]
    ncells = g["nx"] * g["ny"]
    frames = rhtml._frames(len(trace), 1)
    last = len(frames) - 1
    q = _rebuild(rhtml._bucket(data.streams["__adapt__dsmh"], frames, ncells), last, ncells, 3)
    assert np.max(np.abs(q[:, 0] / html_adapt.LAYER_QUANT - ref.conflict_eo.ravel())) <= 0.005
    assert np.max(np.abs(q[:, 1] / html_adapt.LAYER_QUANT - ref.conflict_oe.ravel())) <= 0.005
    assert np.array_equal(q[:, 2] == 1, ref.labels().ravel() == MOVING)
    assert (q[:, 2] == 1).sum() > 0  # the disc's crossing is labelled
    # Forgetting changes cells no reading reached: the rebuilt masses are the aged ones.
    m = _rebuild(rhtml._bucket(data.streams["dsmh"], frames, ncells), last, ncells, 3,
                 start=(0, 0, rhtml.QUANT))
    assert np.max(np.abs(m / rhtml.QUANT - ref.copy_masses().reshape(-1, 3))) <= 0.5e-4 + 1e-12
    assert data.meta["forgets"] and data.meta["adaptive"]["threshold"] == 0.3


def test_movers_cells_are_the_truth_at_each_reading(trace):
    from robosim.world.movers import world_mover_mask

    data = rhtml.replay_payload(trace, ["dsmh"])
    g = data.meta["grid"]
    ncells = g["nx"] * g["ny"]
    frames = rhtml._frames(len(trace), 1)
    b = rhtml._bucket(data.streams["__movers__"], frames, ncells)
    w = world_from_dict(WORLD)
    for f in (0, 40, len(frames) - 1):
        held = _rebuild(b, f, ncells, 1)[:, 0] == 1
        truth = world_mover_mask(w, f * w.limits.dt, shape=(g["ny"], g["nx"]),
                                 x_min_m=g["x_min"], y_min_m=g["y_min"], cell_m=g["cs"])
        assert held.sum() > 0 and np.array_equal(held, truth.ravel())


def test_a_world_without_the_options_has_no_layers():
    plain = {k: v for k, v in WORLD.items() if k not in ("grid", "movers")}
    rec = TraceRecorder()
    run(world_from_dict({**plain, "limits": {"max_time": 1.0}}), on_step=rec)
    data = rhtml.replay_payload(rec.trace(), ["dsmh"])
    assert not [k for k in data.streams if k.startswith("__")]
    assert "adaptive" not in data.meta and data.meta["forgets"] is False


def _pixel(page, rule_index: int, x_m: float, y_m: float, meta: dict) -> list[int]:
    """The canvas pixel at world point (x_m, y_m) of the map of rule ``rule_index``."""
    ox, oy = meta.get("arena_origin_m", (0.0, 0.0))
    return page.evaluate(
        """([i, x, y, aw, ox, oy]) => {
          const cv = document.getElementById('map-' + i), pad = 6, s = (cv.width - 2 * pad) / aw;
          const px = Math.floor(pad + (x - ox) * s);
          const py = Math.floor(cv.height - pad - (y - oy) * s);
          return Array.from(cv.getContext('2d').getImageData(px, py, 1, 1).data.slice(0, 3));
        }""", [rule_index, x_m, y_m, meta["arena_m"][0], ox, oy])


def test_browser_switches_to_the_conflict_and_moving_layers(browser, trace, tmp_path):  # noqa: F811
    path = tmp_path / "adapt.html"
    rhtml.write_html(path, trace)
    page, errors = _open(browser, path)
    values = [o for o in page.eval_on_selector_all("#layer option", "os => os.map(o => o.value)")]
    assert {"keo", "koe", "moving", "movers"} <= set(values)
    for box in ("show-beams", "show-scan", "show-noecho", "show-path", "show-walls"):
        page.uncheck(f"#{box}")
    meta = page.evaluate("window.__replay.meta")
    g = meta["grid"]
    k = 60  # a reading after the disc has crossed part of the beams
    grid_at = {}

    def keep(i, grid):
        if i == k:
            grid_at[k] = (grid.conflict_eo.copy(), grid.labels())

    replay_grid(trace, on_reading=keep)
    keo, labels = grid_at[k]
    page.evaluate(f"window.__replay.goFrame(window.__replay.frameOfStep({k}))")
    # A cell with a clear K_EO, away from the robot and the disc drawn over the map.
    robot = trace.robot_poses[k]
    mover = trace.mover_states[k][0]
    rows, cols = np.nonzero(keo > 0.3)
    best = None
    for r, c in zip(rows, cols, strict=True):
        x, y = g["x_min"] + (c + 0.5) * g["cs"], g["y_min"] + (r + 0.5) * g["cs"]
        if math.hypot(x - robot[0], y - robot[1]) > 0.7 and math.hypot(x - mover[0],
                                                                        y - mover[1]) > 0.6:
            best = (int(r), int(c), x, y)
            break
    assert best is not None
    r, c, x, y = best
    page.select_option("#layer", "keo")
    assert "K_EO" in page.inner_text("#legend")
    shown = page.evaluate(f"window.__replay.cellLayers(0, {r}, {c})")
    assert abs(shown["keo"] - keo[r, c]) <= 0.005
    t = min(1.0, round(keo[r, c] * html_adapt.LAYER_QUANT) / html_adapt.LAYER_QUANT)
    want = [255 + (a - 255) * t for a in (215, 110, 0)]
    got = _pixel(page, 0, x, y, meta)
    assert max(abs(a - b) for a, b in zip(got, want, strict=True)) <= 1.5, (got, want)
    page.select_option("#layer", "moving")
    assert labels[r, c] == MOVING  # K_EO above the threshold
    got = _pixel(page, 0, x, y, meta)
    assert got == [200, 0, 200]
    page.select_option("#layer", "belief")
    assert _pixel(page, 0, x, y, meta) != got  # the switch changes what the cell shows
    page.evaluate(f"window.__replay.select({r}, {c})")
    assert "forgets as time passes" in page.inner_text("#cell")  # no exact panel: it says why
    assert errors == []
    page.close()
