"""Input files a command cannot use: unreadable ones (a FIFO, a device, a folder), values
beyond the geometry, worlds that would run wrongly, bad BARN and Moving AI sets. Each is one
line naming the file and what is wrong, status 2, never a traceback or a hang."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from tests._cli import SMALL, one_line_error, robosim, world
from tests.conftest import PAPER

SCENE = PAPER / "07_right_angle_and_z_wall.yaml"
DEEP = PAPER / "10_deep_u_trap.yaml"


@pytest.mark.parametrize("make", ["fifo", "stage_fifo", "device", "folder", "big"])
def test_world_files_that_cannot_be_read(tmp_path, make):
    p = tmp_path / "w.yaml"
    if make in ("fifo", "stage_fifo"):
        p = p.with_suffix(".world") if make == "stage_fifo" else p
        os.mkfifo(p)
    elif make == "device":
        p = Path("/dev/zero")
    elif make == "folder":
        p.mkdir()
    else:
        p.write_text(SMALL + "#" * 2000 + "\n")
    env = {**os.environ, "ROBOSIM_MAX_FILE_BYTES": "1000"}
    needle = {"folder": "is a folder", "big": "ROBOSIM_MAX_FILE_BYTES"}.get(
        make, "not a regular file")
    one_line_error(robosim("run", str(p), env=env, timeout_s=30), needle)


@pytest.mark.parametrize("args", [["sweep", "{f}", "--store", "s.db"],
                                  ["replay", "{f}", "--html", "r.html"],
                                  ["compare", str(SCENE), "--replay", "{f}", "--seeds", "0"]],
                         ids=["sweep-spec", "replay-trace", "compare-replay"])
@pytest.mark.parametrize("make", ["fifo", "device"])
def test_spec_and_trace_that_cannot_be_read(tmp_path, args, make):
    """A FIFO or /dev/zero given as any input (a sweep spec, a trace) is refused at once: read,
    /dev/zero would fill the memory and a FIFO block for ever."""
    f = Path("/dev/zero")
    if make == "fifo":
        f = tmp_path / "in.yaml"
        os.mkfifo(f)
    p = robosim(*[a.replace("{f}", str(f)) for a in args], cwd=tmp_path, timeout_s=60)
    one_line_error(p, "is not a regular file")
    assert sorted(q.name for q in tmp_path.iterdir()) == (["in.yaml"] if make == "fifo" else [])


def _npz(path: Path, grids=None, *, truncate: bool = False) -> Path:
    import numpy as np

    g = np.zeros((2, 30, 30)) if grids is None else grids
    np.savez(path, grids=g, world_ids=np.array([3, 7]), paths=np.array([[0, 0], [1, 1]] * 2),
             path_offsets=np.array([0, 2, 4]))
    if truncate:
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])
    return path


def test_barn_huge_range_answers_at_once(tmp_path):
    npz = _npz(tmp_path / "b.npz")
    t = time.monotonic()
    one_line_error(robosim("bench", "barn", str(npz), "--worlds", "100-99999999999"),
                   "--worlds: '100-99999999999': a range of 1e+11 world numbers",
                   "ROBOSIM_MAX_JOBS")
    assert time.monotonic() - t < 20


def test_barn_inputs(tmp_path):
    import numpy as np

    trunc = _npz(tmp_path / "t.npz", truncate=True)
    one_line_error(robosim("bench", "barn", str(trunc)), "not a readable .npz archive")
    g = np.zeros((2, 30, 30))
    g[0, 3, 3] = np.nan
    nan = _npz(tmp_path / "n.npz", g)
    one_line_error(robosim("bench", "barn", str(nan)), "NaN")


def test_movingai_bad_problems(tmp_path):
    m = tmp_path / "t.map"
    m.write_text("type octile\nheight 4\nwidth 4\nmap\n....\n.@@.\n....\n....\n")
    empty = tmp_path / "e.scen"
    empty.write_text("version 1\n")
    one_line_error(robosim("bench", "movingai", str(m), str(empty)), "no problems to run")
    blocked = tmp_path / "b.scen"
    blocked.write_text("version 1\n0\tt.map\t4\t4\t1\t1\t3\t3\t3\n")
    one_line_error(robosim("bench", "movingai", str(m), str(blocked)),
                   "problem 0: the start cell (1, 1) is blocked")


@pytest.mark.parametrize("extra, needle", [
    ("walls: [{arc: {center: [1, 1], radius: 1.0e+15, start: 0, end: 90}}]",
     "walls[0].arc.radius: 1e+15 m is beyond"),
    ("walls: [{points: [[0, 0], [1.0e+300, 1]]}]", "walls[0].points[1][0]"),
])
def test_values_that_overflow_geometry(tmp_path, extra, needle):
    one_line_error(robosim("run", str(world(tmp_path, SMALL + extra + "\n"))), needle)


def test_arena_of_1e308(tmp_path):
    w = world(tmp_path, "name: x\narena: {width: 1.0e+308, height: 4}\nstart: {x: 1, y: 1}\n")
    one_line_error(robosim("run", str(w)), "arena.width: 1e+308 m is beyond")


@pytest.mark.parametrize("extra, needle", [
    ("goal: {x: 1.2, y: 1}\n", "is within goal_tolerance"),
    ("walls: [{points: [[50, 50], [60, 50]]}]\n", "walls[0]: lies wholly outside the arena"),
])
def test_worlds_that_would_run_wrongly(tmp_path, extra, needle):
    one_line_error(robosim("run", str(world(tmp_path, SMALL + extra))), needle)


@pytest.mark.parametrize("text, needles", [
    ("name: x\narena: {widthh: 4, height: 4}\nstart: {x: 1, y: 1}\n",
     ["arena.width: required key missing; is 'widthh' a misspelling of 'width'?"]),
    (SMALL + "grid: {eps: 1e-1}\n", ["grid.eps", "1.0e-1"]),
    ("name: x\narena: {width: 4, height: 4}\nmap: {file: .}\nstart: {x: 1, y: 1}\n",
     ["is a folder"]),
])
def test_clearer_messages(tmp_path, text, needles):
    one_line_error(robosim("run", str(world(tmp_path, text))), *needles)

