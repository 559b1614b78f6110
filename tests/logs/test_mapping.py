"""A log mapped: the grid's extent, the walls where they are, the readings fused as the grid's own
updates fuse them, the outputs of ``robosim map``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from robosim import cli
from robosim.errors import UsageError
from robosim.evidence.base import EMPTY, OBSTACLE
from robosim.evidence.grid import EvidenceGrid
from robosim.evidence.inverse_model import InverseModel
from robosim.logs.base import read_log
from robosim.logs.mapping import map_log, settings_from_sets
from tests.logs.conftest import ROOM_H, ROOM_W, corridor_rows, room_log, sonar8_folder
from tests.viz.test_html import _click_cell, _open, browser  # noqa: F401 (the browser fixture)


def _cell(grid, x, y):
    r, c = grid.cell_of(x, y)
    return int(r), int(c)


def test_a_room_is_mapped_with_its_walls(room):
    lm = map_log(room, cell_size_m=0.1)
    g = lm.grid
    # The extent holds the room (walls at 0 and 6, 0 and 4) with its margin, corner on 1 m.
    assert g.x_min_m == -1.0 and g.y_min_m == -1.0
    assert g.x_min_m + g.shape[1] * 0.1 >= ROOM_W and g.y_min_m + g.shape[0] * 0.1 >= ROOM_H
    dec = np.asarray(g.decisions())
    for x, y in ((3.0, 2.0), (1.5, 3.0), (5.0, 1.0)):  # inside
        assert dec[_cell(g, x, y)] == EMPTY
    for x, y in ((ROOM_W + 0.02, 2.0), (3.0, ROOM_H + 0.02), (-0.02, 1.0), (3.0, -0.02)):
        assert dec[_cell(g, x, y)] == OBSTACLE, (x, y)
    assert lm.stats()["scans"]["laser"] == 12 and lm.fusions == g.updates > 0


def test_the_grid_is_sized_by_the_extent_not_the_length_of_the_log(tmp_path):
    once = map_log(room_log(tmp_path / "a.log"), cell_size_m=0.1)
    ten = map_log(room_log(tmp_path / "b.log", repeat=10), cell_size_m=0.1)
    assert once.grid.shape == ten.grid.shape
    assert ten.survey.scans["laser"] == 10 * once.survey.scans["laser"]


def test_laser_scans_fuse_as_the_grids_update_scan(room):
    lm = map_log(room, rule="pcr5", cell_size_m=0.1)
    g = lm.grid
    ref = EvidenceGrid(width_m=g.shape[1] * 0.1, height_m=g.shape[0] * 0.1, x_min_m=g.x_min_m,
                       y_min_m=g.y_min_m, cell_size_m=0.1, rule="pcr5")
    for rec in read_log(room):
        if rec.kind == "laser":
            origin = rec.beam_poses()[0]
            ref.update_scan((origin[0], origin[1], rec.pose[2]), rec.mounts[:, 2], rec.ranges_m,
                            model=lm.laser, max_range_m=rec.max_range_m)
    assert np.array_equal(ref.masses, g.masses)


def test_sonar_readings_fuse_with_the_logs_beam_width_and_limit(tmp_path):
    folder = sonar8_folder(tmp_path / "u8", corridor_rows(12))
    lm = map_log(folder, rule="dempster", cell_size_m=0.1,
                 settings=settings_from_sets([("sonar.eps", 0.1)]))
    g = lm.grid
    mdl = g.model
    assert math.isclose(mdl.divergence_rad, math.radians(20.0)) and mdl.max_range_m == 5.0
    assert mdl.eps_m == 0.1
    ref = EvidenceGrid(width_m=g.shape[1] * 0.1, height_m=g.shape[0] * 0.1, x_min_m=g.x_min_m,
                       y_min_m=g.y_min_m, cell_size_m=0.1, rule="dempster",
                       model=InverseModel(eps_m=0.1, divergence_rad=math.radians(20.0),
                                          max_range_m=5.0))
    for rec in read_log(folder):
        ref.update(rec.beam_poses(), rec.ranges_m)
    assert np.array_equal(ref.masses, g.masses)
    dec = np.asarray(g.decisions())
    # The walls at y = +-1 m: the cells beyond each edge, centres 1.05 m from the sonars.
    assert dec[_cell(g, 1.0, 1.05)] == OBSTACLE and dec[_cell(g, 1.0, -1.05)] == OBSTACLE
    assert dec[_cell(g, 1.0, 0.5)] == EMPTY


@pytest.mark.parametrize("sets, message", [
    ([("sonar.divergense", 10)], "--set sonar.divergense: not a key of the model"),
    ([("sonar.eps", -1)], "--set sonar.eps: Input should be greater than 0"),
    ([("laser.no_echo", "paper")], "--set laser.no_echo: Input should be"),
    ([("grid.eps", 0.1)], "--set grid.eps: robosim map takes the sensor models' keys"),
])
def test_bad_sets_are_named(sets, message):
    with pytest.raises(UsageError) as exc:
        settings_from_sets(sets)
    assert message in str(exc.value)


def test_laser_settings_reach_the_model(room):
    lm = map_log(room, cell_size_m=0.1,
                 settings=settings_from_sets([("laser.free_mass", 0.3), ("laser.eps", 0.02)]))
    assert lm.laser.free_mass == 0.3 and lm.laser.eps_m == 0.02


def test_map_command_writes_its_files_and_json(room, tmp_path, capsys):
    png, npz = tmp_path / "m.png", tmp_path / "m.npz"
    status = cli.main(["map", str(room), "--cell-size", "0.1", "--rule", "logodds", "--png",
                       str(png), "--save-grid", str(npz), "--metrics", "--json"])
    out = capsys.readouterr()
    assert status == 0, out.err
    doc = json.loads(out.out)
    assert doc["rule"] == "logodds" and doc["scans"]["laser"] == 12
    assert doc["metrics"]["accuracy"] > 0.9 and doc["metrics"]["n_occupied"] > 0
    assert png.stat().st_size > 0
    with np.load(npz) as z:
        # The keys of run --save-grid.
        assert set(z.files) == {"masses", "decisions", "truth", "x_min_m", "y_min_m",
                                "cell_size_m", "rule", "world", "codes"}
        assert z["masses"].shape[:2] == z["truth"].shape == z["decisions"].shape


def test_html_replay_of_a_sonar_log_rebuilds_the_map(tmp_path):
    from robosim.logs.replay import log_trace
    from robosim.viz.html import replay_payload

    folder = sonar8_folder(tmp_path / "u8", corridor_rows(8))
    lm = map_log(folder, cell_size_m=0.2)
    trace = log_trace(lm, folder, name="u8")
    truth = np.full(lm.grid.shape, 2, dtype=np.int8)
    data = replay_payload(trace, None, truth=truth)
    assert np.array_equal(data.streams[lm.grid.rule].final, lm.grid.masses)
    assert data.meta["truth"] == truth.ravel().tolist()


def test_browser_draws_a_sonar_log_whose_grid_starts_below_zero(browser, tmp_path):  # noqa: F811
    """A log's grid has its corner at negative coordinates: the page draws the whole of it, and
    a click on its lower-left and upper-right cells selects those cells."""
    from robosim.logs.replay import log_trace
    from robosim.viz.html import replay_payload, write_html

    folder = sonar8_folder(tmp_path / "u8", corridor_rows(8))
    lm = map_log(folder, cell_size_m=0.2)
    assert lm.grid.x_min_m < 0 and lm.grid.y_min_m < 0
    trace = log_trace(lm, folder, name="u8")
    path = tmp_path / "u8.html"
    write_html(path, trace, None)
    meta = replay_payload(trace, None).meta
    page, errors = _open(browser, path)
    ny, nx = lm.grid.shape
    for row, col in ((0, 0), (ny - 1, nx - 1)):
        _click_cell(page, 0, row, col, meta)
        assert f"Cell row {row}, column {col}" in page.inner_text("#cell")
    # the decided cells are drawn: the map is not blank below y = 0
    drawn = ("(() => { const c = document.getElementById('map-0'); const d = c.getContext('2d')"
             ".getImageData(0, Math.floor(c.height / 2), c.width, Math.floor(c.height / 2) - 8)"
             ".data; let n = 0; for (let i = 0; i < d.length; i += 4) if (d[i] !== 255 || "
             "d[i + 1] !== 255 || d[i + 2] !== 255) n++; return n; })()")
    assert page.evaluate(drawn) > 100
    assert errors == []
    page.close()


def test_html_of_a_log_of_laser_and_sonars_is_refused_before_anything_is_written(room, tmp_path,
                                                                                 capsys):
    # A laser log alone has its replay (tests/logs/test_laser_replay.py); one that holds both
    # sensors is refused: the page shows one.
    both = tmp_path / "both.log"
    both.write_text("PARAM robot_sonar_max 5.0 h 0\n" + room.read_text()
                    + "ODOM 2 2 0 0 0 0 9.0 h 9.0\n"
                    "SONAR 0.26 2 1.5 2.5 0.1 0.0 0.0 0.1 0.05 1.5708 9.1 h 9.1\n")
    status = cli.main(["map", str(both), "--html", str(tmp_path / "r.html"), "--png",
                       str(tmp_path / "r.png")])
    err = capsys.readouterr().err
    assert status == 2 and "--html: this log holds both laser scans and sonar readings" in err
    assert not (tmp_path / "r.html").exists() and not (tmp_path / "r.png").exists()


# --- the real logs ------------------------------------------------------------------------------


def test_the_eight_sonar_log_maps_its_corridor(shared_datasets):
    lm = map_log(shared_datasets / "real" / "udacity_8sonar", cell_size_m=0.2)
    st = lm.stats()
    assert st["scans"]["sonar"] == 413 and st["cells"]["obstacle"] > 100
    # The corridor runs along +x from the start at y = 0: the robot's first metres are empty.
    dec = np.asarray(lm.grid.decisions())
    assert dec[_cell(lm.grid, 2.0, 0.0)] == EMPTY


def test_a_log_too_long_to_keep_is_read_again_to_the_same_map(room, monkeypatch):
    from robosim.logs import base, mapping

    kept = map_log(room, cell_size_m=0.1)
    reads = []
    real = base.read_log

    def counting(path, *, fmt="auto"):
        reads.append(path)
        return real(path, fmt=fmt)

    monkeypatch.setattr(mapping, "read_log", counting)
    map_log(room, cell_size_m=0.1)
    assert len(reads) == 1  # the readings kept from the first pass
    monkeypatch.setattr(mapping, "KEEP_BYTES", 0)
    again = map_log(room, cell_size_m=0.1)
    assert len(reads) == 3  # read twice
    assert np.array_equal(kept.grid.masses, again.grid.masses)


def _open_room_log(path, *, k: int = 10):
    """The room with its right-hand wall missing: beams that would meet it get the SICK's
    no-return code (81.91 m), the others their range."""
    from tests.logs.conftest import box_range, poses

    lines = []
    step = math.radians(179.0) / 179
    for i, (x, y, th) in enumerate(poses(k)):
        rs = []
        for b in range(180):
            a = th - math.pi / 2 + b * step
            r = box_range(x, y, a)
            hit_x = x + r * math.cos(a)
            rs.append(81.91 if hit_x > ROOM_W - 1e-9 else r)
        pose = f"{x:.6f} {y:.6f} {th:.6f}"
        lines.append("FLASER 180 " + " ".join(f"{v:.4f}" for v in rs)
                     + f" {pose} {pose} {i:.3f} host {i:.3f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def _unclipped(lm):
    """The map of the log's scans fused by the grid's own update_scan at the laser's own limit
    (no clipping of the walk to the grid)."""
    g = lm.grid
    ref = EvidenceGrid(width_m=g.shape[1] * g.cell_size_m, height_m=g.shape[0] * g.cell_size_m,
                       x_min_m=g.x_min_m, y_min_m=g.y_min_m, cell_size_m=g.cell_size_m,
                       rule=g.rule, track_conflict=True)
    return ref


@pytest.mark.parametrize("rule", ["dsmh", "dempster"])
def test_beams_with_no_return_walked_to_the_grid_give_the_same_map(tmp_path, rule):
    path = _open_room_log(tmp_path / "open.log")
    for geometry in (None, (1.0, 0.0, 3.0, 3.0)):  # the log's extent; one the returns overrun
        lm = map_log(path, rule=rule, cell_size_m=0.1, geometry=geometry, track_conflict=True)
        ref = _unclipped(lm)
        for rec in read_log(path):
            origin = rec.beam_poses()[0]
            ref.update_scan((origin[0], origin[1], rec.pose[2]), rec.mounts[:, 2],
                            rec.ranges_m, model=lm.laser, max_range_m=rec.max_range_m)
        assert np.isinf(rec.ranges_m).sum() > 20  # the open side gives no returns
        assert np.array_equal(ref.planes, lm.grid.planes), geometry
        assert np.array_equal(ref.decisions(), lm.grid.decisions())
        assert ref.updates == lm.fusions and ref.conflict_sum == lm.grid.conflict_sum


def test_within_grid_clips_the_limit_and_keeps_every_return():
    from robosim.logs.mapping import within_grid

    g = EvidenceGrid(width_m=4.0, height_m=2.0, x_min_m=0.0, y_min_m=0.0, cell_size_m=0.1)
    # From (1, 1) the farthest corner is (4, 0) or (4, 2): sqrt(10) m away.
    assert within_grid(g, (1.0, 1.0, 0.0), np.array([1.0, np.inf]), 80.0) == \
        pytest.approx(math.sqrt(10.0) + 0.1)
    # A return beyond the grid (another map's grid) stays a return.
    assert within_grid(g, (1.0, 1.0, 0.0), np.array([7.5, np.inf]), 80.0) == \
        pytest.approx(7.6)
    assert within_grid(g, (1.0, 1.0, 0.0), np.array([np.inf]), 2.0) == 2.0
