"""``robosim map LOG --html`` on a laser log (robosim.logs.laser_replay): the page's key frames
against the map, its size budget, and its cell inspector in headless Chromium against Python's
own fusions, beam by beam."""

from __future__ import annotations

import base64
import gzip
import json
import math
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest

from robosim import cli
from robosim.evidence.grid import EvidenceGrid
from robosim.evidence.laser_model import ray_cells
from robosim.logs.base import LASER, read_log
from robosim.logs.laser_replay import ScanRecorder, _range_codes, build_laser_html
from robosim.logs.mapping import grid_geometry, map_log, scan_origin, within_grid
from tests.conftest import SHARED
from tests.logs.conftest import box_range, poses
from tests.viz.test_html import _click_cell, _open, browser  # noqa: F401 (the fixture)

INTEL = SHARED / "real" / "carmen" / "intel-corrected.log.gz"
CELL_M = 0.1
#: Every number of the cell panel: key -> [value, text], in one call.
_SHOWN = ("Object.fromEntries(Array.from(document.querySelectorAll('#cell [data-key]'), "
          "(e) => [e.dataset.key, [e.dataset.val, e.textContent.trim()]]))")


def laser_log(path: Path, *, k: int = 12) -> Path:
    """A CARMEN log of ``k`` scans in the room of ``conftest`` with ranges in centimetres as
    CARMEN writes them, and beams with no return (81.91 m, the SICK's) in four scans."""
    lines = ["# message formats defined: PARAM SYNC ODOM FLASER"]
    step = math.radians(179.0) / 179
    for i, (x, y, th) in enumerate(poses(k)):
        t = 0.5 * i
        r = [box_range(x, y, th - math.pi / 2 + b * step) for b in range(180)]
        if 3 <= i <= 6:
            r = [81.91 if b % 7 == 0 else v for b, v in enumerate(r)]
        pose = f"{x:.6f} {y:.6f} {th:.6f}"
        lines.append("FLASER 180 " + " ".join(f"{v:.2f}" for v in r)
                     + f" {pose} {pose} {t:.3f} host {t:.3f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def intel_head(path: Path, *, lines: int = 700) -> Path:
    """The first ``lines`` lines of the Intel log (a few dozen scans); skipped without it."""
    if not INTEL.is_file():
        pytest.skip(f"needs the Intel log at {INTEL} (absent in a fresh clone)")
    with gzip.open(INTEL, "rt") as f:
        head = [next(f) for _ in range(lines)]
    path.write_text("".join(head))
    return path


def reference(log: Path, *, row: int, col: int, k_end: int, k_from: int,
              rule: str = "dsmh") -> dict:
    """Python's fusions of cell (row, col): the log's scans fused beam by beam by the grid's own
    update (each beam alone, as the scan's update takes them in order), the beams that touch
    the cell from the numpy reference of the ray walk; the fusions of scans after ``k_from``
    up to ``k_end`` as steps, the masses before them, after them, and the count of fusions."""
    lm = map_log(log, cell_size_m=CELL_M, rule=rule)
    x0, y0, w, h = grid_geometry(lm.survey, CELL_M)
    grid = EvidenceGrid(width_m=w, height_m=h, x_min_m=x0, y_min_m=y0, cell_size_m=CELL_M,
                        rule=rule)
    model, mx = lm.laser, lm.survey.max_range_m[LASER]
    free, occ, free_ne = grid._scan_masses(model)
    before, steps, n = None, [], 0
    scans = [r for r in read_log(log) if r.kind == LASER]
    for k, rec in enumerate(scans[:k_end + 1]):
        pose, angles = scan_origin(rec), rec.mounts[:, 2]
        lim = within_grid(grid, pose, rec.ranges_m, mx)
        for b in range(len(angles)):
            r = float(rec.ranges_m[b])
            no_echo = not r < lim
            reach = lim if no_echo else min(r + model.eps_m, lim)
            rows, cols, _, t1 = ray_cells(pose[0], pose[1], pose[2] + angles[b], reach_m=reach,
                                          x_min_m=x0, y_min_m=y0, cell_size_m=CELL_M,
                                          shape=grid.shape)
            prev = grid.planes[:, row, col].copy()
            grid.update_scan(pose, angles[b:b + 1], rec.ranges_m[b:b + 1], model=model,
                             max_range_m=lim)
            for hit in np.flatnonzero((rows == row) & (cols == col)):
                be, bo = ((free_ne, 0.0) if no_echo else
                          (free, 0.0) if t1[hit] < r - model.eps_m else (0.0, occ))
                if be == 0.0 and bo == 0.0:
                    continue
                n += 1
                if k > k_from:
                    before = prev if before is None else before
                    steps.append({"k": k, "b": b, "bm": (be, bo, 1.0 - be - bo),
                                  "K": prev[0] * bo + prev[1] * be,
                                  "after": grid.planes[:, row, col].copy()})
    after = grid.copy_masses()[row, col].copy()
    return {"before": after if before is None else before, "steps": steps, "after": after,
            "n": n}


def _decode(html: str) -> tuple[dict, dict]:
    payload = json.loads(html.split('id="replay-data">', 1)[1].split("</script>", 1)[0])
    blobs = {k: zlib.decompress(base64.b64decode(v)) for k, v in payload["blobs"].items()}
    return payload["meta"], blobs


def _map_with_recorder(log: Path) -> tuple:
    rec = ScanRecorder()
    lm = map_log(log, cell_size_m=CELL_M, on_record=rec)
    return lm, rec


# --- the data ------------------------------------------------------------------------------------


def test_key_frames_rebuild_the_maps_quantised_masses_and_keep_every_beam(tmp_path):
    log = laser_log(tmp_path / "room.log")
    lm, rec = _map_with_recorder(log)
    truth = np.zeros(lm.grid.shape, dtype=np.int8)
    html, info = build_laser_html(lm, rec, name="room", truth=truth, budget_bytes=3_000_000)
    meta, b = _decode(html)
    assert meta["kind"] == "laser_log" and meta["laser_exact"] and info["n_frames"] == 12
    off = np.frombuffer(b["r0_off"], "<u4")
    small = np.frombuffer(b["r0_dcell"], np.uint8).astype(np.int64)
    cell = small.copy()
    cell[small == 255] = np.frombuffer(b["r0_dcell_big"], "<u4")
    assert np.any(small == 255)  # the escapes are exercised
    e, o, dec = (np.frombuffer(b[f"r0_{k}"], np.uint8) for k in ("e", "o", "dec"))
    ncells = meta["grid"]["nx"] * meta["grid"]["ny"]
    state = np.zeros((ncells, 2)), np.full(ncells, 2)
    for f in range(len(off) - 1):
        sl = slice(off[f], off[f + 1])
        c = np.cumsum(cell[sl])
        state[0][c, 0], state[0][c, 1], state[1][c] = e[sl], o[sl], dec[sl]
    m = lm.grid.copy_masses().reshape(-1, 3)
    assert np.max(np.abs(state[0] / meta["quant"] - m[:, :2])) <= 0.5 / meta["quant"] + 1e-12
    assert np.array_equal(state[1], np.asarray(lm.grid.decisions()).ravel())
    # every beam of every scan, exactly: centimetres, delta-coded along the scan
    assert meta["range_unit"] == 0.01 and meta["range_bits"] == 16
    codes = np.cumsum(np.frombuffer(b["lcodes"], "<u2").reshape(12, 180).astype(np.int64),
                      axis=1) % 2**16
    ranges = np.stack(rec.ranges)
    got = np.where(codes == 2**16 - 1, np.inf, codes / 100)
    assert np.array_equal(got, np.where(ranges < 80.0, ranges, np.inf))
    assert np.array_equal(np.frombuffer(b["lposes"], "<f8").reshape(12, 3),
                          np.asarray(rec.origins))


def test_ranges_stored_in_the_coarsest_exact_unit_or_as_float64():
    cm = np.array([[1.09, 2.5, 81.91]])
    codes, unit = _range_codes(cm, 80.0)
    assert unit == 0.01 and codes.dtype == np.uint16 and codes.tolist() == [[109, 250, 65535]]
    fine = np.array([[7.2111, 0.1234]])  # 0.1 mm beyond 6.5 m: 32 bits
    codes, unit = _range_codes(fine, 80.0)
    assert unit == 0.0001 and codes.dtype == np.uint32 and np.array_equal(codes / 10_000, fine)
    binary = np.array([[float(np.float32(1.1)), 2.0]])  # a float32 range: no decimal unit
    codes, unit = _range_codes(binary, 80.0)
    assert unit == 0.0 and np.array_equal(codes, binary)


def test_recorder_halves_its_snapshots_and_merges_them_right(tmp_path):
    log = laser_log(tmp_path / "room.log")
    full_lm, full = _map_with_recorder(log)
    rec = ScanRecorder(max_snapshots=4)
    lm = map_log(log, cell_size_m=CELL_M, on_record=rec)
    rec.finish(lm.grid)
    full.finish(full_lm.grid)
    assert rec.step == 4 and [c.scan for c in rec.chunks] == [3, 7, 11]
    sized = ScanRecorder(max_snapshots=6)  # sized by the first pass: 12 scans, one in 3
    map_log(log, cell_size_m=CELL_M, on_record=sized, on_survey=sized.expect)
    assert sized.step == 3 and [c.scan for c in sized.chunks] == [2, 5, 8, 11]
    with pytest.raises(ValueError, match="max_snapshots"):
        ScanRecorder(max_snapshots=5)
    # merged chunks end in the same state as every snapshot applied in turn
    for chunks in (rec.chunks, full.chunks):
        e = np.zeros(full_lm.grid.shape[0] * full_lm.grid.shape[1], np.uint8)
        for c in chunks:
            e[c.cell] = c.e
        assert np.array_equal(e, np.rint(full_lm.grid.masses[..., 0] * 250).ravel())


def _one_frame_size(rec: ScanRecorder, lm, truth) -> int:
    """The page's bytes with every beam and a single key frame (all snapshots merged)."""
    import copy

    from robosim.logs.laser_replay import _merge

    one = copy.copy(rec)
    one.chunks = list(rec.chunks)  # its own list: finish may append
    one.finish(lm.grid)
    one.chunks = [_merge(*one.chunks)]
    return build_laser_html(lm, one, name="r", truth=truth, budget_bytes=10**8)[1]["bytes"]


def test_over_budget_thins_key_frames_then_drops_the_beams(tmp_path):
    log = laser_log(tmp_path / "room.log", k=40)
    lm, rec = _map_with_recorder(log)
    truth = np.zeros(lm.grid.shape, dtype=np.int8)
    full = build_laser_html(lm, rec, name="r", truth=truth, budget_bytes=10**8)[1]["bytes"]
    one = _one_frame_size(rec, lm, truth)
    assert one < full
    with pytest.warns(UserWarning, match="key frames, one every"):
        _, info = build_laser_html(lm, rec, name="r", truth=truth, budget_bytes=full - 1)
    assert info["exact"] and info["n_frames"] < 40 and info["bytes"] < full
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        html, info = build_laser_html(lm, rec, name="r", truth=truth, budget_bytes=one - 1)
    assert not info["exact"] and '"lcodes"' not in html and info["bytes"] < one
    assert any("quantised masses only" in str(w.message) for w in caught)


def test_cli_writes_the_page_and_refuses_what_does_not_fit(tmp_path, capsys):
    log = laser_log(tmp_path / "room.log")
    page = tmp_path / "r.html"
    assert cli.main(["map", str(log), "--html", str(page), "--cell-size", "0.1"]) == 0
    assert "robosim: wrote" in capsys.readouterr().err and page.stat().st_size > 10_000
    status = cli.main(["map", str(log), "--html", str(tmp_path / "s.html"),
                       "--html-budget-mb", "0.01"])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") <= 3 and "error: --html: the replay needs" in err
    assert "Traceback" not in err and not (tmp_path / "s.html").exists()


# --- in a real browser ---------------------------------------------------------------------------


def _cells_to_check(log: Path, k: int) -> list[tuple[int, int]]:
    """Cells of scan ``k`` worth checking: one its returns mark (with beams crossing it too, if
    any), one its beams cross the most, one a beam with no return crosses."""
    lm = map_log(log, cell_size_m=CELL_M)
    g = lm.grid
    rec = [r for r in read_log(log) if r.kind == LASER][k]
    pose, mx = scan_origin(rec), lm.survey.max_range_m[LASER]
    lim = within_grid(g, pose, rec.ranges_m, mx)
    kinds: dict[tuple[int, int], list[str]] = {}
    for b, r in enumerate(rec.ranges_m):
        no_echo = not r < lim
        reach = lim if no_echo else min(r + lm.laser.eps_m, lim)
        rows, cols, _, t1 = ray_cells(pose[0], pose[1], pose[2] + rec.mounts[b, 2],
                                      reach_m=reach, x_min_m=g.x_min_m, y_min_m=g.y_min_m,
                                      cell_size_m=CELL_M, shape=g.shape)
        for i, j, t in zip(rows, cols, t1, strict=True):
            kind = "none" if no_echo else ("empty" if t < r - lm.laser.eps_m else "occ")
            kinds.setdefault((int(i), int(j)), []).append(kind)
    occ = max((c for c, v in kinds.items() if "occ" in v), key=lambda c: len(kinds[c]))
    empty = max((c for c, v in kinds.items() if "occ" not in v), key=lambda c: len(kinds[c]))
    out = [occ, empty]
    none = [c for c, v in kinds.items() if "none" in v]
    if none:
        out.append(max(none, key=lambda c: len(kinds[c])))
    return out


@pytest.mark.parametrize("source", ["synthetic", "intel"])
def test_browser_inspector_shows_pythons_fusions_beam_by_beam(browser, tmp_path,  # noqa: F811
                                                               source):
    log = (laser_log(tmp_path / "room.log") if source == "synthetic"
           else intel_head(tmp_path / "intel.log"))
    page_path = tmp_path / "r.html"
    assert cli.main(["map", str(log), "--html", str(page_path), "--cell-size", str(CELL_M)]) == 0
    page, errors = _open(browser, page_path)
    meta = page.evaluate("window.__replay.meta")
    assert meta["laser_exact"] and "scans of a laser of" in page.inner_text("#summary")
    n = meta["n_readings"]
    k = 4 if source == "synthetic" else n // 2
    frame = page.evaluate(f"window.__replay.frameOfStep({k})")
    k_end = page.evaluate(f"window.__replay.frameScan({frame})")
    k_from = page.evaluate(f"window.__replay.frameScan({frame - 1})") if frame > 0 else -1
    page.evaluate(f"window.__replay.goFrame({frame})")
    assert f"step {k_end} of" in page.inner_text("#stepinfo")
    cells = _cells_to_check(log, k_end)
    checked = 0
    for row, col in cells:
        ref = reference(log, row=row, col=col, k_end=k_end, k_from=k_from)
        _click_cell(page, 0, row, col, meta)
        assert f"Cell row {row}, column {col}" in page.inner_text("#cell")
        shown = page.evaluate(_SHOWN)
        for name, want in (("before", ref["before"]), ("after", ref["after"])):
            for c, v in zip("eou", want, strict=True):
                got, text = shown[f"r0-{name}-{c}"]
                assert abs(float(got) - v) <= 1e-9 and text == f"{v:.4f}", (row, col, name, c)
        assert float(shown["r0-count"][0]) == ref["n"]
        beams = page.evaluate("Array.from(document.querySelectorAll('.rule-panel tr[data-scan]'),"
                              " (r) => [+r.dataset.scan, +r.dataset.beam])")
        assert ref["steps"] and beams == [[st["k"], st["b"]] for st in ref["steps"][:200]]
        for i, st in enumerate(ref["steps"][:200]):
            for key, want in (("b", st["bm"]), ("after", st["after"])):
                for c, v in zip("eou", want, strict=True):
                    got = float(shown[f"r0-s{i}-{key}-{c}"][0])
                    assert abs(got - v) <= 1e-9, (row, col, i, key, c, got, v)
            assert abs(float(shown[f"r0-s{i}-k"][0]) - st["K"]) <= 1e-9
        checked += 1
    assert checked >= 2
    for layer in ("decision", "mE", "mO", "mU", "betp", "truth", "errors", "belief"):
        page.select_option("#layer", layer)
    assert page.locator('#layer option[value="conflict"]').count() == 0
    assert errors == [] and page.evaluate("window.__replayErrors") == []
    page.close()


def test_browser_page_without_the_beams_says_so(browser, tmp_path):  # noqa: F811
    log = laser_log(tmp_path / "room.log", k=40)
    lm, rec = _map_with_recorder(log)
    truth = np.zeros(lm.grid.shape, dtype=np.int8)
    one = _one_frame_size(rec, lm, truth)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        html, _ = build_laser_html(lm, rec, name="r", truth=truth, budget_bytes=one - 1)
    path = tmp_path / "small.html"
    path.write_text(html)
    page, errors = _open(browser, path)
    page.evaluate("window.__replay.select(20, 20)")
    assert "did not fit this file's size budget" in page.inner_text("#cell")
    assert errors == []
    page.close()


def test_a_log_of_two_lasers_is_refused_by_the_replay_before_any_fusion(tmp_path):
    """A rear laser beside the front one: the grid maps both, the page shows one laser, and the
    first pass says so before the second pass fuses a scan."""
    from robosim.errors import UsageError

    log = laser_log(tmp_path / "two.log", k=4)
    lines = log.read_text().splitlines()
    rear = next(ln for ln in lines if ln.startswith("FLASER")).replace("FLASER", "RLASER", 1)
    log.write_text("\n".join([*lines, rear]) + "\n")
    fused: list[int] = []
    with pytest.raises(UsageError, match=r"--html: line 6: the laser's beam angles differ"):
        map_log(log, cell_size_m=CELL_M, on_survey=ScanRecorder().expect,
                on_record=lambda rec, grid: fused.append(rec.line))
    assert fused == []
    assert map_log(log, cell_size_m=CELL_M).survey.scans[LASER] == 5  # the grid takes both
