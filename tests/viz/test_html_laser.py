"""The HTML replay of a run with a laser (robosim.viz.html): the scans fused as the run fused
them, drawn, and the cell panel saying what it does not recompute."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from robosim.sim.simulation import run
from robosim.sim.trace import Trace, TraceRecorder, replay_grid
from robosim.viz import html as rhtml
from robosim.world.loading import world_from_dict
from tests.viz.test_html import _open, browser  # noqa: F401 (the browser fixture)

WORLD = {
    "name": "laser room", "arena": {"width": 6.0, "height": 4.0},
    "start": {"x": 1.0, "y": 2.0}, "goal": {"x": 5.0, "y": 2.0},
    "walls": [{"points": [[3.0, 0.5], [3.0, 2.5]]}],
    "controller": {"type": "planner"}, "limits": {"max_time": 5.0},
    "laser": {"samples": 60, "range_max_m": 4.0},
}


@pytest.fixture(scope="module")
def trace() -> Trace:
    rec = TraceRecorder()
    run(world_from_dict(WORLD, source="test"), on_step=rec)
    return rec.trace()


@pytest.mark.parametrize("rule", ["dsmh", "dempster"])
def test_payload_fuses_the_scans_as_the_run(trace, rule):
    data = rhtml.replay_payload(trace, [rule])
    assert np.array_equal(data.streams[rule].final, replay_grid(trace, rule=rule).copy_masses())
    bare = dataclasses.replace(trace, laser_poses=None, laser_ranges_m=None)
    assert not np.array_equal(replay_grid(bare, rule=rule).copy_masses(),
                              data.streams[rule].final)
    assert len(data.meta["laser"]["angles"]) == 60 and data.meta["laser"]["range_max"] == 4.0


def test_conflict_of_a_scan_fusion_from_the_masses_before_it(trace):
    # The last reading's laser-only cells: their conflict is aE.bO + aO.bE of the last beam
    # that fused them, which the per-beam reference gives.
    from robosim.sim.simulation import make_grid
    from robosim.sim.trace import ScanFuser

    data = rhtml.replay_payload(trace, ["dsmh"])
    st = data.streams["dsmh"]
    world = trace.to_world()
    k = len(trace) - 1
    grid = make_grid(world)
    fuser = ScanFuser(world)
    for j in range(k):
        grid.update(trace.sonar_poses[j], trace.ranges_m[j])
        fuser.fuse(grid, trace.laser_poses[j], trace.laser_ranges_m[j])
    grid.update(trace.sonar_poses[k], trace.ranges_m[k])
    before = grid.copy_masses()
    fuser.fuse(grid, trace.laser_poses[k], trace.laser_ranges_m[k])
    after = grid.copy_masses()
    sel = st.reading == k
    cells, q = st.cell[sel], st.q[sel]
    changed = np.flatnonzero(np.any(before.reshape(-1, 3) != after.reshape(-1, 3), axis=1))
    assert set(changed) <= set(cells.tolist())
    assert np.any(q[:, 3] > 0)  # some scan fusion met an obstacle mass or an empty one
    assert np.all(np.abs(q[:, :3] / rhtml.QUANT - after.reshape(-1, 3)[cells]) <= 0.5e-4 + 1e-12)


def test_page_carries_the_scans_and_no_exact_panel(trace):
    html, info = rhtml.build_html(trace)
    assert info["exact"] is False and info["every"] == 1
    payload = rhtml.encode(info["data"], trace, every=1, exact=False)
    assert {"scan_poses", "scan_ranges"} <= set(payload["blobs"])
    assert "drawScan" in html


def test_browser_draws_the_scan_and_says_why_no_exact_panel(browser, trace, tmp_path):  # noqa: F811
    path = tmp_path / "laser.html"
    rhtml.write_html(path, trace)
    page, errors = _open(browser, path)
    assert "a laser of 60 beams" in page.inner_text("#summary")
    page.evaluate("window.__replay.goFrame(10)")
    # the scan's red returns are on the map; without the scan layer they are not
    red = ("(() => { const c = document.getElementById('map-0'); const d = c.getContext('2d')"
           ".getImageData(0, 0, c.width, c.height).data; let n = 0; for (let i = 0; i < d.length;"
           " i += 4) if (d[i] === 220 && d[i + 1] === 20 && d[i + 2] === 60) n++; return n; })()")
    shown = page.evaluate(red)
    page.uncheck("#show-scan")
    assert shown > 20 and page.evaluate(red) < shown / 4
    page.evaluate("window.__replay.select(10, 15)")
    assert "fused a laser's scans" in page.inner_text("#cell")
    assert errors == []
    page.close()
