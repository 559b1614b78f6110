"""What a command writes: its output files checked before the run, a symbolic link or a
device never replaced, a full disk or a read-only folder one line and status 2 with the old
file intact, and a full or closed stdout the same."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests._cli import SMALL, one_line_error, robosim, world
from tests.conftest import PAPER

SCENE = PAPER / "07_right_angle_and_z_wall.yaml"
DEEP = PAPER / "10_deep_u_trap.yaml"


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


def test_mp4_on_a_full_disk_keeps_the_earlier_file(tiny_tmpfs):
    old = tiny_tmpfs / "a.mp4"
    old.write_bytes(b"previous")
    p = robosim("run", str(SCENE), "--mp4", str(old), "--every", "1", "--width", "1200",
                "--set", "limits.max_time=20")
    one_line_error(p, "cannot write MP4", "no space left on the device")
    assert old.read_bytes() == b"previous"
    assert sorted(x.name for x in tiny_tmpfs.iterdir()) == ["a.mp4"]


def test_read_only_folder_refused(tiny_tmpfs):
    subprocess.run(["mount", "-o", "remount,ro", str(tiny_tmpfs)], check=True)
    one_line_error(robosim("run", str(SCENE), "--gif", str(tiny_tmpfs / "a.gif")),
                   "is not writable")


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



# --- no output over an input ---------------------------------------------------------------------


def _ros_world(folder: Path) -> Path:
    from tests.world.test_ros import WORLD, room_pixels, ros_map

    ros_map(folder, room_pixels())
    w = folder / "w.yaml"
    w.write_text(WORLD)
    return w


def _stage_world(folder: Path) -> Path:
    from tests.world.test_stage import BASIC, write_world

    return write_world(folder, BASIC)


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


@pytest.mark.parametrize("make, option, target, what", [
    (lambda d: world(d, SMALL), "--html", "w.yaml", "world file"),
    (lambda d: world(d, SMALL), "--save-trace", "w.yaml", "world file"),
    (lambda d: world(d, SMALL), "--save-grid", "w.yaml", "world file"),
    (_ros_world, "--save-grid", "building.pgm", "image"),  # the map's image, read by its YAML
    (_ros_world, "--html", "building.yaml", "map"),
    (_stage_world, "--save-trace", "map.inc", "Stage include file"),
    (_stage_world, "--html", "room.png", "image"),  # the floor plan's bitmap
    (_stage_world, "--png", "room.png", "image"),
])
def test_an_output_on_an_input_is_refused_before_the_run(tmp_path, make, option, target, what):
    w = make(tmp_path)
    before = _snapshot(tmp_path)
    t = time.monotonic()
    one_line_error(robosim("run", str(w), option, target,
                           cwd=tmp_path), f"{option} {target}: is the", what,
                   "never writes over an input")
    assert time.monotonic() - t < 30
    assert _snapshot(tmp_path) == before  # nothing written, nothing left


def test_an_input_by_another_name_is_refused(tmp_path):
    w = world(tmp_path, SMALL)
    before = _snapshot(tmp_path)
    (tmp_path / "link.yaml").symlink_to(w)
    os.link(w, tmp_path / "hard.yaml")
    one_line_error(robosim("run", "link.yaml", "--html", "w.yaml", cwd=tmp_path),
                   "--html w.yaml: is the world file (link.yaml)")
    one_line_error(robosim("run", "w.yaml", "--save-trace", "hard.yaml", cwd=tmp_path),
                   "--save-trace hard.yaml: is the world file (w.yaml)")
    assert (tmp_path / "w.yaml").read_bytes() == before["w.yaml"]


def test_replay_never_writes_over_its_trace(tmp_path):
    w = world(tmp_path, SMALL + "limits: {max_time: 3}\n")
    assert robosim("run", str(w), "--save-trace", "t.npz", cwd=tmp_path).returncode == 0
    before = (tmp_path / "t.npz").read_bytes()
    one_line_error(robosim("replay", "t.npz", "--html", "t.npz", cwd=tmp_path),
                   "--html t.npz: is the trace")
    assert (tmp_path / "t.npz").read_bytes() == before


@pytest.mark.parametrize("store", [":memory:", "file:x.db?mode=memory"])
def test_a_store_that_is_no_file_is_refused(tmp_path, store):
    w = world(tmp_path, SMALL + "limits: {max_time: 1}\n")
    spec = tmp_path / "s.yaml"
    spec.write_text(f"worlds: [{w.name}]\n")
    one_line_error(robosim("sweep", str(spec), "--store", store, cwd=tmp_path),
                   "SQLite reads it as no file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml", "w.yaml"]


def test_table1_gif_dir_with_a_fifo_inside(tmp_path):
    d = tmp_path / "gifs"
    d.mkdir()
    os.mkfifo(d / "01_two_right_angle_walls.gif")  # the first scene's GIF
    t = time.monotonic()
    one_line_error(robosim("table1", "--gif-dir", str(d)), "01_two_right_angle_walls.gif",
                   "not a regular file")
    assert time.monotonic() - t < 30  # refused before the first scene runs
    assert [p.name for p in d.iterdir()] == ["01_two_right_angle_walls.gif"]
    assert (d / "01_two_right_angle_walls.gif").is_fifo()


@pytest.mark.parametrize("store, what", [("s.yaml", "spec file"), ("w.yaml", "world file")])
def test_a_sweeps_store_on_its_spec_or_a_world_is_refused(tmp_path, store, what):
    world(tmp_path, SMALL + "limits: {max_time: 1}\n")
    (tmp_path / "s.yaml").write_text("worlds: [w.yaml]\n")
    before = _snapshot(tmp_path)
    one_line_error(robosim("sweep", "s.yaml", "--store", store, cwd=tmp_path),
                   f"--store {store}: is the {what} this command reads")
    assert _snapshot(tmp_path) == before
