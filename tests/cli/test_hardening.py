"""Issue 18: bad input and faults. Every case ends in a result or one line and exit status 2 (an
interrupt: 128 + signal), never a traceback, a hang, or a file left behind."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.conftest import PAPER

SCENE = PAPER / "07_right_angle_and_z_wall.yaml"
DEEP = PAPER / "10_deep_u_trap.yaml"
SMALL = "name: small\narena: {width: 4, height: 4}\nstart: {x: 1, y: 1}\n"


def robosim(*args: str, timeout: float = 120, cwd: Path | None = None,
            env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "robosim", *args], capture_output=True,
                          text=True, timeout=timeout, cwd=cwd, env=env)


def one_line_error(p: subprocess.CompletedProcess, *needles: str, status: int = 2) -> None:
    """Exit ``status``, no traceback, one line on stderr holding every needle."""
    assert p.returncode == status, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr
    # argparse's own errors come after its usage lines; the message is the one line else
    lines = [ln for ln in p.stderr.splitlines()
             if ln.strip() and not ln.startswith(("usage:", " "))]
    assert len(lines) == 1, p.stderr
    for n in needles:
        assert n in lines[0], p.stderr


def world(tmp_path: Path, text: str, name: str = "w.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# --- 1. outputs checked before the run --------------------------------------------------------

@pytest.mark.parametrize("args, needle", [
    (["--gif", "missing_dir/x.gif"], "the folder missing_dir does not exist"),
    (["--gif", "."], "is a folder"),
    (["--mp4", "out.gif"], "an MP4 file must end in .mp4"),
    (["--gif", "x.png"], "a GIF file must end in .gif"),
    (["--png", "x.gif"], "a PNG file must end in .png"),
    (["--gif", "/dev/null"], "is not a regular file"),
    (["--gif", "a.gif", "--width", "119"], "--width: expected 120..4096"),
    (["--gif", "a.gif", "--width", "100000"], "--width: expected 120..4096"),
    (["--gif", "a.gif", "--fps", "0.001"], "--fps: expected 0.1..100"),
    (["--mp4", "a.mp4", "--fps", "1e300"], "--fps: expected 0.1..100"),
    (["--gif", "a.gif", "--every", "0"], "expected a whole number >= 1"),
    (["--gif", "a.gif", "--save-trace", "a.gif"], "the same file as --gif a.gif"),
    (["--png", "a.png", "--html", "./a.png"], "the same file as --png a.png"),
])
def test_bad_output_refused_before_the_run(tmp_path, args, needle):
    t = time.monotonic()
    p = robosim("run", str(DEEP), *args, cwd=tmp_path)
    one_line_error(p, needle)
    assert time.monotonic() - t < 30  # not after a 3000-step run
    assert list(tmp_path.iterdir()) == []


def test_symlink_and_device_are_never_replaced(tmp_path):
    target = tmp_path / "real.gif"
    target.write_bytes(b"old")
    (tmp_path / "link.gif").symlink_to(target)
    one_line_error(robosim("run", str(SCENE), "--gif", "link.gif", cwd=tmp_path),
                   "symbolic link")
    assert target.read_bytes() == b"old" and (tmp_path / "link.gif").is_symlink()
    for option in ("--save-trace", "--save-grid", "--html"):  # the other outputs of run too
        one_line_error(robosim("run", str(SCENE), option, "link.gif", cwd=tmp_path),
                       f"{option}: link.gif: is a symbolic link")
        assert (tmp_path / "link.gif").is_symlink() and target.read_bytes() == b"old"
    assert Path("/dev/null").is_char_device()


def test_gif_dir_that_is_a_file(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    one_line_error(robosim("table1", "--gif-dir", str(f)), "is a file, not a folder")


def test_frame_budget_refused_before_the_run(tmp_path):
    w = world(tmp_path, SMALL + "limits: {max_time: 1.0e+308}\n")
    one_line_error(robosim("run", str(w), "--gif", str(tmp_path / "a.gif")),
                   "limits.max_time", "the limit is 100000 frames", "ROBOSIM_MAX_FRAMES")
    w = world(tmp_path, SMALL + "limits: {max_time: 3000}\n")
    env = {**os.environ, "ROBOSIM_MAX_FRAMES": "100"}
    one_line_error(robosim("run", str(w), "--gif", str(tmp_path / "a.gif"), env=env),
                   "--every 307")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["w.yaml"]


def test_disk_full_in_process(tmp_path, monkeypatch, capsys):
    """ENOSPC while writing: one message, status 2, no temporary, the old file intact."""
    from robosim import cli
    from robosim.viz import gif as gifmod

    old = tmp_path / "a.gif"
    old.write_bytes(b"previous")

    def full(self, *a, **k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(gifmod.GifWriter, "_flush_pending", full)
    assert cli.main(["run", str(SCENE), "--gif", str(old), "--every", "5"]) == 2
    err = capsys.readouterr().err
    assert "no space left on the device" in err and "Traceback" not in err
    assert old.read_bytes() == b"previous"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.gif"]


@pytest.fixture
def tiny_tmpfs(tmp_path):
    """A 64 KiB tmpfs (needs root and a kernel that lets this container mount), else a skip."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(mnt)],
                      capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    yield mnt
    subprocess.run(["umount", str(mnt)], capture_output=True)


def test_disk_full_on_a_real_tiny_filesystem(tiny_tmpfs):
    old = tiny_tmpfs / "a.gif"
    old.write_bytes(b"previous")
    p = robosim("run", str(SCENE), "--gif", str(old), "--every", "1", "--width", "1200")
    one_line_error(p, "no space left on the device")
    assert old.read_bytes() == b"previous"
    assert sorted(x.name for x in tiny_tmpfs.iterdir()) == ["a.gif"]


def test_read_only_folder_refused(tiny_tmpfs):
    subprocess.run(["mount", "-o", "remount,ro", str(tiny_tmpfs)], check=True)
    one_line_error(robosim("run", str(SCENE), "--gif", str(tiny_tmpfs / "a.gif")),
                   "is not writable")


# --- 2. nothing left behind on any signal -----------------------------------------------------

def _long_world(folder: Path) -> Path:
    """The deep U-trap with a hundred times its time limit and no stall rule: a run long enough to
    be signalled even when nothing is rendered (a PNG-only run)."""
    import yaml

    doc = yaml.safe_load(DEEP.read_text())
    # 300,000 steps: a PNG-only run does 13,000 a second on an idle machine, and must still be
    # running when the last of the three runs is signalled.
    doc.setdefault("limits", {}).update(max_time=30000.0, stall_time=30000.0)
    path = folder.parent / f"{folder.name}-long.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _start(out: Path, kind: str) -> subprocess.Popen:
    w = _long_world(out.parent) if kind == "png" else DEEP
    env = {**os.environ, "ROBOSIM_MAX_FRAMES": "1000000"}  # the long world's frame budget
    return subprocess.Popen([sys.executable, "-m", "robosim", "run", str(w), f"--{kind}",
                             str(out), "--every", "1"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def _wait_for_temp(folder: Path, timeout: float = 60) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if any(".tmp-" in p.name for p in folder.iterdir()):
            time.sleep(1.0)  # into the recording
            return
        time.sleep(0.1)
    raise AssertionError("the run never started writing")


@pytest.mark.parametrize("kind", ["gif", "mp4", "png"])
def test_signals_leave_nothing_behind(tmp_path, kind):
    sigs = [signal.SIGINT, signal.SIGTERM, signal.SIGHUP]
    procs = []
    for s in sigs:
        d = tmp_path / s.name
        d.mkdir()
        (d / f"old.{kind}").write_bytes(b"previous")
        procs.append((s, d, _start(d / f"old.{kind}", kind)))
    for s, d, proc in procs:
        _wait_for_temp(d)
        proc.send_signal(s)
    for s, d, proc in procs:
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 128 + s, (s, err)
        assert "interrupted" in err and "Traceback" not in err
        assert [x.name for x in d.iterdir()] == [f"old.{kind}"]
        assert (d / f"old.{kind}").read_bytes() == b"previous"


def test_sigkill_leftovers_removed_by_the_next_writer(tmp_path):
    proc = _start(tmp_path / "a.gif", "gif")
    _wait_for_temp(tmp_path)
    proc.kill()
    proc.communicate(timeout=60)
    stale = [p for p in tmp_path.iterdir() if ".tmp-" in p.name]
    assert stale  # SIGKILL cannot be caught
    alive = tmp_path / f".b.gif.tmp-{os.getpid()}-0123abcd.gif"  # a live writer's: kept
    alive.write_bytes(b"")
    other = tmp_path / ".notes.tmp-1-zz.txt"  # not our pattern: kept
    other.write_bytes(b"")
    w = world(tmp_path, SMALL + "limits: {max_time: 1}\n")
    p = robosim("run", str(w), "--png", str(tmp_path / "c.png"))
    assert p.returncode == 0, p.stderr
    names = sorted(x.name for x in tmp_path.iterdir())
    assert names == sorted([alive.name, other.name, "c.png", "w.yaml"])


def test_remove_stale_temporaries_only_its_own(tmp_path):
    from robosim.viz.atomic import remove_stale_temporaries

    dead = 2**22 + 12345  # above pid_max's default: no such process
    mine = tmp_path / f".a.gif.tmp-{dead}-0123abcd.gif"
    wrong_suffix = tmp_path / f".a.gif.tmp-{dead}-0123abcd.png"
    folder = tmp_path / f".d.gif.tmp-{dead}-0123abcd.gif"
    for p in (mine, wrong_suffix):
        p.write_bytes(b"")
    folder.mkdir()
    assert remove_stale_temporaries(tmp_path) == [mine]
    assert wrong_suffix.exists() and folder.exists()


# --- 3. bounded resources ---------------------------------------------------------------------

BOMB = "a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n" + "".join(
    f"{c}: &{c} [{', '.join(['*' + p] * 9)}]\n"
    for p, c in zip("abcdefgh", "bcdefghi", strict=True))


@pytest.mark.parametrize("text, needles", [
    (BOMB, ["expands", "ROBOSIM_MAX_YAML_NODES"]),
    ("a: " + "[" * 100_000 + "]" * 100_000 + "\n", ["nests too deeply"]),
    ("a: " + "[" * 200 + "]" * 200 + "\n", ["nests deeper than 64"]),
    (SMALL + "limits: {dt: 1.0e-6}\n", ["limits.dt", "3e+06 steps would need 2.15 GiB",
                                        "ROBOSIM_MAX_ECHO_STEPS"]),
    (SMALL + "grid: {cell_size: 0.00001}\n", ["grid.cell_size", "cells would need",
                                              "ROBOSIM_MAX_GRID_CELLS"]),
    ("name: x\narena: {width: 1.0e+5, height: 1.0e+5}\nstart: {x: 1, y: 1}\n",
     ["cells would need"]),
# Short ids: pytest puts the test's id in the environment of every child (PYTEST_CURRENT_TEST),
# and a 200 kB id makes exec fail with E2BIG.
], ids=["alias-bomb", "nesting-100000", "nesting-200", "dt-1e-6", "cell-1e-5", "arena-100km"])
def test_sizes_refused_at_once(tmp_path, text, needles):
    w = world(tmp_path, text)
    t = time.monotonic()
    one_line_error(robosim("run", str(w)), *needles)
    assert time.monotonic() - t < 20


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
    one_line_error(robosim("run", str(p), env=env, timeout=30), needle)


def test_map_pixels_checked_before_decoding(tmp_path):
    import numpy as np

    np.save(tmp_path / "m.npy", np.zeros((300, 400), bool))
    w = world(tmp_path, "name: x\nmap: {file: m.npy}\nstart: {x: 1, y: 1}\n")
    env = {**os.environ, "ROBOSIM_MAX_MAP_PIXELS": "1000"}
    one_line_error(robosim("run", str(w), env=env), "1.2e+05 pixels", "ROBOSIM_MAX_MAP_PIXELS")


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
                   "no BARN world of 100-99999999999")
    assert time.monotonic() - t < 20


def test_polygon_nearest_is_the_brute_force_minimum():
    """The pruned clearance is the same float, and the same capsule, as over every capsule."""
    import numpy as np

    from robosim import geometry, pioneer

    rng = np.random.default_rng(7)
    for trial in range(40):
        n = int(rng.integers(1, 3000))
        a = rng.uniform(-20, 20, (n, 2))
        b = a + rng.normal(0, 1.0 if trial % 2 else 0.05, (n, 2))
        dots = rng.random(n) < 0.1  # capsules whose ends coincide: circles
        b[dots] = a[dots]
        caps = geometry.Capsules(a, b, rng.uniform(0.0, 0.3, n))
        fp = pioneer.footprint_world(*rng.uniform(-5, 5, 2), rng.uniform(-np.pi, np.pi))
        p0, p1 = fp[:, None, :], np.roll(fp, -1, axis=0)[:, None, :]
        d = geometry.segment_segment_distance(p0, p1, caps.a[None], caps.b[None]) \
            - caps.radius[None]
        assert geometry.polygon_nearest(fp, caps) == (float(d.min()),
                                                      int(np.argmin(d.min(axis=0))))


def _drive(physics, seed: int, steps: int) -> list:
    """Drive ``physics`` on a seeded random walk of (v, omega) commands; the poses."""
    import numpy as np

    rng = np.random.default_rng(seed)
    poses = []
    for i in range(steps):
        if i % 20 == 0:
            v, om = rng.uniform(0.2, 0.6), rng.uniform(-1.0, 1.0)
        physics.step(v, om, 0.1)
        poses.append(physics.pose)
    return poses


def test_window_of_walls_holds_every_wall_the_robot_can_reach(monkeypatch):
    """On a map of WINDOW_MIN_CAPSULES capsules or more (lowered here), the space holds a
    window of the walls: at every step each capsule within the footprint's radius plus a step
    of the robot is in it, the window moves, and the same run repeats bit for bit."""
    import numpy as np

    import robosim.sim.physics as ph
    from robosim import geometry, pioneer
    from robosim.world.maps import occupancy_capsules

    rng = np.random.default_rng(3)
    occ = rng.random((300, 300)) < 0.004  # posts, 0.1 m cells: a 30 m square
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[140:160, 140:160] = False
    caps = occupancy_capsules(occ, cell_size_m=0.1)
    monkeypatch.setattr(ph, "WINDOW_MIN_CAPSULES", 1000)
    monkeypatch.setattr(ph, "WINDOW_HALF_M", 1.5)
    assert len(caps) > 1000
    p = ph.Physics(caps, start_pose=(15.0, 15.0, 0.0))
    assert 0 < len(p._walls) < len(caps)
    reach = pioneer.FOOTPRINT_RADIUS_M + 0.7 * 0.1 + p.max_substep_m
    centres, moves = set(), 0
    for i in range(400):
        if i % 20 == 0:
            v, om = rng.uniform(0.3, 0.6), rng.uniform(-0.3, 0.3)
        x, y, _ = p.pose
        near = np.flatnonzero(geometry.point_segment_distance(np.array([x, y]), caps.a, caps.b)
                              - caps.radius <= reach)
        assert set(near.tolist()) <= set(p._walls), "a reachable wall is not in the space"
        assert len(p.space.shapes) == len(p._walls) + 1  # the walls and the robot
        p.step(v, om, 0.1)
        moves += p._window not in centres
        centres.add(p._window)
    assert moves > 3  # the window followed the robot
    again = [ph.Physics(caps, start_pose=(15.0, 15.0, 0.0)) for _ in range(2)]
    assert _drive(again[0], 1, 300) == _drive(again[1], 1, 300)


def test_below_the_window_threshold_every_wall_is_in_the_space():
    """Every shipped world and data set is far below WINDOW_MIN_CAPSULES: its physics holds
    all its walls, as before (their runs are unchanged, bit for bit)."""
    import robosim.sim.physics as ph
    from robosim.world.loading import load_world

    w = load_world(SCENE)
    p = ph.Physics(w._geometry()[0], start_pose=w.start_pose)
    assert p._window is None and len(p.space.shapes) == len(w._geometry()[0]) + 1


def test_a_5000_by_5000_map_answers_in_seconds(tmp_path):
    """A 5000 x 5000 .npy map of 1% posts (977,000 wall capsules): the start checks and the
    physics took 72 s of CPU (docs/limits.md); now a run of 1 s answers in a few seconds."""
    import numpy as np

    rng = np.random.default_rng(0)
    occ = rng.random((5000, 5000)) < 0.01
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[4800:4999, 1:200] = False
    np.save(tmp_path / "posts.npy", occ)
    del occ
    w = world(tmp_path, "name: big\nmap: {file: posts.npy, cell_size: 0.01}\n"
                        "start: {x: 1, y: 1}\ngoal: {x: 40, y: 40}\nlimits: {max_time: 1}\n")
    launch = ("import resource, subprocess, sys; rc = subprocess.call(sys.argv[1:], "
              "stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL); "
              "r = resource.getrusage(resource.RUSAGE_CHILDREN); "
              "print(rc, r.ru_utime + r.ru_stime, r.ru_maxrss)")
    done = subprocess.run([sys.executable, "-c", launch, sys.executable, "-m", "robosim", "run",
                           str(w)], capture_output=True, text=True, check=True, timeout=300)
    rc, cpu_s, maxrss_kib = done.stdout.split()
    assert int(rc) == 0
    assert float(cpu_s) < 20.0  # CPU seconds, not wall: the machine may be shared
    assert int(maxrss_kib) < 800 * 1024


# --- 4. no traceback anywhere -----------------------------------------------------------------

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


def test_barn_inputs(tmp_path):
    import numpy as np

    trunc = _npz(tmp_path / "t.npz", truncate=True)
    one_line_error(robosim("bench", "barn", str(trunc)), "not a readable .npz archive")
    g = np.zeros((2, 30, 30))
    g[0, 3, 3] = np.nan
    nan = _npz(tmp_path / "n.npz", g)
    one_line_error(robosim("bench", "barn", str(nan)), "NaN")


def test_npz_that_unpacks_too_large(tmp_path):
    """A small archive of big zero arrays is refused from its headers, before any is read: the
    limit lowered so that a 14 kB BARN set and a trace exceed it."""
    import numpy as np

    env = {**os.environ, "ROBOSIM_MAX_UNPACKED_BYTES": "10000"}
    barn = tmp_path / "z.npz"
    np.savez_compressed(barn, grids=np.zeros((2, 30, 30)), world_ids=np.array([3, 7]),
                        paths=np.array([[0, 0], [1, 1]] * 2), path_offsets=np.array([0, 2, 4]))
    assert barn.stat().st_size < 2000  # small on disk, 14 kB unpacked
    one_line_error(robosim("bench", "barn", str(barn), env=env),
                   "unpack to 14", "ROBOSIM_MAX_UNPACKED_BYTES")
    trace = tmp_path / "t.npz"
    np.savez_compressed(trace, robot_poses=np.zeros((1000, 3)))
    one_line_error(robosim("replay", str(trace), "--html", str(tmp_path / "r.html"), env=env),
                   "trace whose arrays unpack to", "ROBOSIM_MAX_UNPACKED_BYTES")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.npz", "z.npz"]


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


def test_full_and_closed_stdout(tmp_path):
    with open("/dev/full", "w") as full:
        p = subprocess.run([sys.executable, "-m", "robosim", "run", str(SCENE)], stdout=full,
                           stderr=subprocess.PIPE, text=True, timeout=120)
    one_line_error(p, "No space left on device")
    proc = subprocess.Popen([sys.executable, "-m", "robosim", "run", str(SCENE), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # the reader went away
    err = proc.stderr.read()
    proc.wait(timeout=120)
    assert proc.returncode == 2 and "Traceback" not in err and "closed" in err


def test_guard_turns_a_bug_into_one_line(monkeypatch, capsys):
    from robosim import cli

    def boom(args):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setitem(cli.COMMANDS, "worlds", boom)
    assert cli.main(["worlds"]) == 70
    err = capsys.readouterr().err
    assert "internal error: ZeroDivisionError" in err and "report" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    with pytest.raises(ZeroDivisionError):
        cli.main(["--debug", "worlds"])


def _wait_for_library(pid: int, needle: str, timeout_s: float = 60) -> None:
    """Until a shared library whose path holds ``needle`` is mapped into process ``pid``."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            if needle in Path(f"/proc/{pid}/maps").read_text():
                return
        except OSError:  # ended, or no /proc
            return
        time.sleep(0.01)
    raise AssertionError(f"{needle} never loaded")


def test_ctrl_c_at_start_up():
    proc = subprocess.Popen([sys.executable, "-m", "robosim", "run", str(SCENE)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # In the libraries' loading (numpy's core is the first; numba and pymunk follow), not before
    # robosim's own code runs: a fixed delay lands in the interpreter's start on a loaded machine,
    # where no program can answer a signal yet.
    _wait_for_library(proc.pid, "_multiarray_umath")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err, err


# --- 5. silently wrong made loud or right -----------------------------------------------------

def test_heading_normalised():
    from robosim.world import world_from_dict

    w = world_from_dict({"name": "x", "arena": {"width": 4, "height": 4},
                         "start": {"x": 1, "y": 1, "heading": 1e17}})
    assert -360 < w.start.heading < 360
    w = world_from_dict({"name": "x", "arena": {"width": 4, "height": 4},
                         "start": {"x": 1, "y": 1, "heading": 270.5}})
    assert w.start.heading == 270.5  # below 360: kept exactly (runs unchanged)


@pytest.mark.parametrize("extra, needle", [
    ("goal: {x: 1.2, y: 1}\n", "is within goal_tolerance"),
    ("walls: [{points: [[50, 50], [60, 50]]}]\n", "walls[0]: lies wholly outside the arena"),
])
def test_worlds_that_would_run_wrongly(tmp_path, extra, needle):
    one_line_error(robosim("run", str(world(tmp_path, SMALL + extra))), needle)


def test_api_validates_its_arguments():
    import numpy as np

    from robosim.evidence import EvidenceGrid, combine
    from robosim.evidence.inverse_model import inverse_model

    a = np.tile([0.2, 0.3, 0.5], (10, 1))
    with pytest.raises(ValueError, match="out: expected a float64"):
        combine(a, a, out=np.zeros((10, 3), int))
    with pytest.raises(ValueError, match="out: expected shape"):
        combine(a, a, out=np.zeros((9, 3)))
    with pytest.raises(ValueError, match="max_range_m"):
        inverse_model(np.array([1.0]), 2.0, eps=0.1, cell_size=0.1, max_range_m=float("nan"))
    with pytest.raises(ValueError, match="x_min_m"):
        EvidenceGrid(width_m=4, height_m=4, x_min_m=float("nan"))
    g = EvidenceGrid(width_m=4, height_m=4)
    with pytest.raises(ValueError, match="ranges_m"):
        g.mark_clear(np.zeros(g.shape, bool), np.zeros((1, 3)), np.array([np.nan]))


# --- 6. clearer messages ----------------------------------------------------------------------

@pytest.mark.parametrize("text, needles", [
    ("name: x\narena: {widthh: 4, height: 4}\nstart: {x: 1, y: 1}\n",
     ["arena.width: required key missing; is 'widthh' a misspelling of 'width'?"]),
    (SMALL + "grid: {eps: 1e-1}\n", ["grid.eps", "1.0e-1"]),
    ("name: x\narena: {width: 4, height: 4}\nmap: {file: .}\nstart: {x: 1, y: 1}\n",
     ["is a folder"]),
])
def test_clearer_messages(tmp_path, text, needles):
    one_line_error(robosim("run", str(world(tmp_path, text))), *needles)


def test_map_file_confined_to_the_world_folder(tmp_path):
    secret = tmp_path / "secret.map"
    secret.write_text("top secret line that must not be quoted\n")
    sub = tmp_path / "sub"
    sub.mkdir()
    w = world(sub, "name: x\narena: {width: 4, height: 4}\nmap: {file: ../secret.map}\n"
                   "start: {x: 1, y: 1}\n")
    p = robosim("run", str(w))
    one_line_error(p, "lies outside the world file's folder", "ROBOSIM_ALLOW_MAP_OUTSIDE")
    p = robosim("run", str(w), env={**os.environ, "ROBOSIM_ALLOW_MAP_OUTSIDE": "1"})
    one_line_error(p, "secret.map")
    assert "must not be quoted" not in p.stderr


# Every other path a world reads is confined the same way (robosim.world.confine): a Stage
# world's include files and bitmap, a ROS map YAML's image. Each escape: by "..", by an
# absolute path, by a symbolic link inside the folder that points out of it.

ESCAPES = ["dotdot", "absolute", "symlink"]


def _escape(folder: Path, secret: Path, how: str) -> str:
    """The name, as a world file would write it, that reaches ``secret`` from ``folder``."""
    if how == "dotdot":
        return os.path.relpath(secret, folder)
    if how == "absolute":
        return str(secret)
    link = folder / ("link" + secret.suffix)
    link.symlink_to(secret)
    return link.name


def _stage_folder(tmp_path: Path) -> tuple[Path, Path]:
    """A Stage world's folder (its own include files and bitmap) below ``tmp_path``, and the
    folder above it where the secrets lie."""
    from tests.world.test_stage import MAP_INC, PIONEER_INC, room_png

    top = tmp_path / "outside"
    top.mkdir()
    folder = top / "world"
    folder.mkdir()
    (folder / "map.inc").write_text(MAP_INC)
    (folder / "pioneer.inc").write_text(PIONEER_INC)
    room_png(folder / "room.png")
    return folder, top


STAGE_BODY = ('include "map.inc"\ninclude "pioneer.inc"\n{include}'
              'floorplan( bitmap "{bitmap}" size [5 4 1] )\npioneer2dx( pose [0 0 0 0] )\n')


@pytest.mark.parametrize("how", ESCAPES)
def test_stage_include_confined(tmp_path, how, monkeypatch):
    from robosim.errors import WorldError
    from robosim.world.loading import load_stage_world

    folder, top = _stage_folder(tmp_path)
    secret = top / "secret.inc"
    secret.write_text("define secretmodel model ( color \"top secret\" )\n")
    name = _escape(folder, secret, how)
    w = folder / "w.world"
    w.write_text(STAGE_BODY.format(include=f'include "{name}"\n', bitmap="room.png"))
    with pytest.raises(WorldError) as e:
        load_stage_world(w)
    msg = str(e.value)
    assert "line 3: include" in msg and "lies outside the Stage world's folder" in msg, msg
    assert str(folder.resolve()) in msg and "ROBOSIM_ALLOW_MAP_OUTSIDE=1" in msg
    assert "top secret" not in msg
    monkeypatch.setenv("ROBOSIM_ALLOW_MAP_OUTSIDE", "1")
    assert load_stage_world(w).arena.width == pytest.approx(5.0)  # the option lifts it


def test_stage_include_outside_is_refused_even_when_missing(tmp_path):
    """No probing: an include outside the tree is refused whether or not the file exists."""
    from robosim.errors import WorldError
    from robosim.world.loading import load_stage_world

    folder, _ = _stage_folder(tmp_path)
    w = folder / "w.world"
    w.write_text(STAGE_BODY.format(include='include "../nowhere.inc"\n', bitmap="room.png"))
    with pytest.raises(WorldError, match="lies outside the Stage world's folder"):
        load_stage_world(w)


@pytest.mark.parametrize("how", ESCAPES)
def test_stage_bitmap_confined(tmp_path, how, monkeypatch):
    from robosim.errors import WorldError
    from robosim.world.loading import load_stage_world
    from tests.world.test_stage import room_png

    folder, top = _stage_folder(tmp_path)
    secret = room_png(top / "secret.png")
    w = folder / "w.world"
    w.write_text(STAGE_BODY.format(include="", bitmap=_escape(folder, secret, how)))
    with pytest.raises(WorldError) as e:
        load_stage_world(w)
    msg = str(e.value)
    assert ": floorplan.bitmap: " in msg and "lies outside the Stage world's folder" in msg, msg
    assert "ROBOSIM_ALLOW_MAP_OUTSIDE=1" in msg
    monkeypatch.setenv("ROBOSIM_ALLOW_MAP_OUTSIDE", "1")
    assert load_stage_world(w).arena.width == pytest.approx(5.0)


def test_stage_tree_rule(tmp_path):
    """A world in a subfolder of a Stage worlds folder reaches its include files and bitmaps by
    "..", as Stage's benchmark/hospital.world does; a world that brings its own include files,
    or sits where no folder above holds any, cannot reach up."""
    from robosim.errors import WorldError
    from robosim.world.confine import stage_root
    from robosim.world.loading import load_stage_world
    from tests.world.test_stage import MAP_INC, PIONEER_INC, room_png

    tree = tmp_path / "worlds"
    (tree / "bitmaps").mkdir(parents=True)
    (tree / "map.inc").write_text(MAP_INC)
    (tree / "pioneer.inc").write_text(PIONEER_INC)
    room_png(tree / "bitmaps" / "room.png")
    sub = tree / "benchmark"
    sub.mkdir()
    body = ('include "../map.inc"\ninclude "../pioneer.inc"\n'
            'floorplan( bitmap "../bitmaps/room.png" size [5 4 1] )\n'
            'pioneer2dx( pose [0 0 0 0] )\n')
    (sub / "w.world").write_text(body)
    assert stage_root(sub / "w.world") == tree.resolve()
    assert load_stage_world(sub / "w.world").arena.width == pytest.approx(5.0)
    # the same world beside an include file of its own: its folder is its tree
    (sub / "own.inc").write_text("# nothing\n")
    assert stage_root(sub / "w.world") == sub.resolve()
    with pytest.raises(WorldError, match="include '../map.inc' lies outside"):
        load_stage_world(sub / "w.world")
    # a world with no include file anywhere above it: its own folder
    lone = tmp_path / "downloads" / "x"
    lone.mkdir(parents=True)
    room_png(tmp_path / "downloads" / "photo.png")
    (lone / "w.world").write_text('floorplan( bitmap "../photo.png" size [5 4 1] )\n')
    assert stage_root(lone / "w.world") == lone.resolve()
    with pytest.raises(WorldError, match="floorplan.bitmap: '../photo.png' lies outside"):
        load_stage_world(lone / "w.world", start=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("how", ESCAPES)
def test_ros_map_image_confined(tmp_path, how, monkeypatch):
    from PIL import Image

    from robosim.errors import WorldError
    from robosim.world.loading import load_world
    from tests.world.test_ros import YAML, room_pixels

    folder = tmp_path / "world"
    folder.mkdir()
    secret = tmp_path / "secret.pgm"
    Image.fromarray(room_pixels()).save(secret)
    (folder / "m.yaml").write_text(YAML.format(image=_escape(folder, secret, how), res=0.1,
                                               origin="[0, 0, 0]", negate=0))
    w = world(folder, "name: x\nmap: {file: m.yaml}\nstart: {x: 1, y: 1}\n")
    with pytest.raises(WorldError) as e:
        load_world(w)
    msg = str(e.value)
    assert "m.yaml: image: " in msg and "lies outside the world file's folder" in msg, msg
    assert str(folder.resolve()) in msg and "ROBOSIM_ALLOW_MAP_OUTSIDE=1" in msg
    monkeypatch.setenv("ROBOSIM_ALLOW_MAP_OUTSIDE", "1")
    assert load_world(w).arena.width == pytest.approx(3.0)


def test_ros_map_image_anywhere_in_the_world_folder(tmp_path):
    """The root is the world file's folder, not the YAML's: maps/ and images/ side by side."""
    from PIL import Image

    from robosim.world.loading import load_world
    from tests.world.test_ros import YAML, room_pixels

    (tmp_path / "maps").mkdir()
    (tmp_path / "images").mkdir()
    Image.fromarray(room_pixels()).save(tmp_path / "images" / "m.pgm")
    (tmp_path / "maps" / "m.yaml").write_text(YAML.format(image="../images/m.pgm", res=0.1,
                                                          origin="[0, 0, 0]", negate=0))
    w = world(tmp_path, "name: x\nmap: {file: maps/m.yaml}\nstart: {x: 1, y: 1}\n")
    assert load_world(w).arena.width == pytest.approx(3.0)


def test_confinement_messages_on_the_command_line(tmp_path):
    """Through the CLI: one line, status 2, paths named, the file's content never quoted."""
    from tests.world.test_stage import room_png

    folder, top = _stage_folder(tmp_path)
    (top / "secret.inc").write_text("top secret line that must not be quoted\n")
    w = folder / "w.world"
    w.write_text(STAGE_BODY.format(include='include "../secret.inc"\n', bitmap="room.png"))
    p = robosim("run", str(w))
    one_line_error(p, "include '../secret.inc' lies outside the Stage world's folder",
                   "ROBOSIM_ALLOW_MAP_OUTSIDE")
    assert "must not be quoted" not in p.stderr
    room_png(top / "secret.png")
    w.write_text(STAGE_BODY.format(include="", bitmap="../secret.png"))
    one_line_error(robosim("run", str(w)), "floorplan.bitmap", "lies outside")


STAGE_WORLDS = Path(__file__).resolve().parents[3] / "shared" / "datasets" / "stage" / "worlds"


@pytest.mark.skipif(not STAGE_WORLDS.is_dir(),
                    reason="Stage's worlds (../shared/datasets/stage/worlds) are not here")
def test_stages_own_worlds_still_load():
    """Every world perf/bench_buildings.py runs loads under the confinement rule, including
    benchmark/hospital.world, whose include files and bitmap lie in the folder above."""
    from robosim.world.loading import load_stage_world

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "perf"))
    try:
        import bench_buildings
    finally:
        sys.path.pop(0)
    for file, start, goal in bench_buildings.CASES.values():
        assert load_stage_world(STAGE_WORLDS / file, start=start, goal=goal).arena.width > 0


# --- 7. no writable package folder or home ----------------------------------------------------

@pytest.fixture
def read_only_copy(tmp_path):
    """A copy of the package on a read-only bind mount (root and mount rights), else a skip."""
    import shutil

    src = tmp_path / "src"
    shutil.copytree(Path(__file__).resolve().parents[2] / "robosim", src / "robosim",
                    ignore=shutil.ignore_patterns("__pycache__"))
    ro = tmp_path / "ro"
    ro.mkdir()
    if subprocess.run(["mount", "--bind", str(src), str(ro)], capture_output=True).returncode:
        pytest.skip("cannot bind-mount here")
    try:
        subprocess.run(["mount", "-o", "remount,bind,ro", str(ro)], check=True,
                       capture_output=True)
        yield ro
    finally:
        subprocess.run(["umount", str(ro)], capture_output=True)


@pytest.mark.parametrize("tmpdir_writable", [True, False])
def test_runs_with_nothing_writable(tmp_path, read_only_copy, tmpdir_writable):
    w = world(tmp_path, SMALL + "limits: {max_time: 1}\n")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {k: v for k, v in os.environ.items()
           if k not in ("HOME", "XDG_CACHE_HOME", "NUMBA_CACHE_DIR")}
    env.update(PYTHONPATH=str(read_only_copy), PYTHONDONTWRITEBYTECODE="1",
               HOME=str(read_only_copy),  # exists, and cannot be written
               TMPDIR=str(tmp if tmpdir_writable else read_only_copy))
    p = robosim("run", str(w), "--json", env=env, cwd=tmp_path, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    cached = tmp / f"robosim-numba-{os.getuid()}"
    assert cached.is_dir() == tmpdir_writable


@pytest.mark.parametrize("text", [BOMB, "a: " + "[" * 100_000 + "]" * 100_000 + "\n"],
                         ids=["alias-bomb", "nesting-100000"])
def test_memory_ceiling(tmp_path, text):
    """The worst documents measured: answered in seconds, under the 300 MB stated in
    docs/limits.md (peak resident size of the process)."""
    w = world(tmp_path, text)
    # Through a small launcher: a child forked straight from this (large) test process would
    # count the pages it shared with it in its peak size, which exec does not reset.
    launch = ("import resource, subprocess, sys; rc = subprocess.call(sys.argv[1:], "
              "stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL); "
              "print(rc, resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)")
    t = time.monotonic()
    done = subprocess.run([sys.executable, "-c", launch, sys.executable, "-m", "robosim", "run",
                           str(w)], capture_output=True, text=True, check=True, timeout=60)
    rc, maxrss_kib = map(int, done.stdout.split())
    assert rc == 2
    assert time.monotonic() - t < 20
    assert maxrss_kib < 300 * 1024  # KiB on Linux


def test_sigterm_during_table1_gif_dir(tmp_path):
    out = tmp_path / "gifs"
    proc = subprocess.Popen([sys.executable, "-m", "robosim", "table1", "--gif-dir", str(out),
                             "--every", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    end = time.monotonic() + 60
    while time.monotonic() < end and not (out.is_dir() and any(out.iterdir())):
        time.sleep(0.1)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert "Traceback" not in err
    assert not [p for p in out.iterdir() if ".tmp-" in p.name]  # finished scenes' GIFs stay


# --- found by the fuzz of every subcommand (tests/test_fuzz.py) -------------------------------

def test_compare_of_a_world_without_a_grid_cell(tmp_path):
    """The map truth took ``grid.cell_size`` (None when the file gives none): exit 70."""
    w = world(tmp_path, SMALL + "limits: {max_time: 2}\n")
    p = robosim("compare", str(w), "--seeds", "0", "--rules", "dsmh", "--json")
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr and "internal error" not in p.stderr


def test_report_leaves_no_wal_files(tmp_path):
    """A read-only reader of a WAL store made DB-wal and DB-shm and could not remove them."""
    world(tmp_path, SMALL + "limits: {max_time: 2}\n")
    (tmp_path / "spec.yaml").write_text("worlds: [w.yaml]\nseeds: '0-1'\n")
    p = robosim("sweep", "spec.yaml", "--store", "s.db", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    p = robosim("report", "s.db", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert sorted(q.name for q in tmp_path.iterdir()) == ["s.db", "spec.yaml", "w.yaml"]


@pytest.mark.parametrize("args", [["sweep", "{f}", "--store", "s.db"],
                                  ["replay", "{f}", "--html", "r.html"],
                                  ["compare", str(SCENE), "--replay", "{f}", "--seeds", "0"]],
                         ids=["sweep-spec", "replay-trace", "compare-replay"])
@pytest.mark.parametrize("make", ["fifo", "device"])
def test_spec_and_trace_that_cannot_be_read(tmp_path, args, make):
    """Found re-reading the issue's FIFO and /dev/zero cases for every input: a sweep spec
    read /dev/zero until the OOM killer ended it, a FIFO spec or trace blocked for ever."""
    f = Path("/dev/zero")
    if make == "fifo":
        f = tmp_path / "in.yaml"
        os.mkfifo(f)
    p = robosim(*[a.replace("{f}", str(f)) for a in args], cwd=tmp_path, timeout=60)
    one_line_error(p, "is not a regular file")
    assert sorted(q.name for q in tmp_path.iterdir()) == (["in.yaml"] if make == "fifo" else [])


# A real SIGTERM whose handler runs inside a __del__ (as inside llvmlite's, all through a numba
# compilation): Python prints "Exception ignored" and drops the exception.
LOST_IN_DEL = """\
import os, signal, sys
from pathlib import Path
from robosim import signals
from robosim.sim.simulation import run
from robosim.viz.atomic import save_npz_atomic
from robosim.world.loading import load_world
import numpy as np

class Bomb:
    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)
        sys.getrefcount(self)  # a few more bytecodes: the handler runs here

world, out = load_world(Path(sys.argv[1])), Path(sys.argv[2])
with signals.handle_termination():
    Bomb()
    print("went on", signals.received)
    try:
        run(world)
    except signals.Terminated as exc:
        print("run:", exc)
    try:
        save_npz_atomic(out, {"a": np.zeros(3)})
    except signals.Terminated as exc:
        print("save:", exc)
"""


def test_an_interrupt_lost_in_a_del_still_stops_the_run_and_the_writers(tmp_path):
    """Seen once in the whole suite on two cores: SIGTERM to `robosim run --mp4` during a
    cold-cache compilation ran to the end, replaced the target and exited 0."""
    w = world(tmp_path, SMALL)
    out = tmp_path / "g.npz"
    out.write_bytes(b"previous")
    done = subprocess.run([sys.executable, "-c", LOST_IN_DEL, str(w), str(out)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["went on [15]", "run: terminated by SIGTERM",
                                        "save: terminated by SIGTERM"]
    assert "Exception ignored" not in done.stderr and "Traceback" not in done.stderr
    assert out.read_bytes() == b"previous" and sorted(tmp_path.iterdir()) == sorted([w, out])
