"""The log readers: what they read, in which units, and their one-line answers to bad input."""

from __future__ import annotations

import gzip
import math

import numpy as np
import pytest

from robosim import cli
from robosim.errors import LogError
from robosim.logs.base import LASER, LOG_FORMATS, ODOM, SONAR, detect_format, read_log
from tests.logs.conftest import box_range, room_log, sonar8_folder


def _records(path, kind=None):
    return [r for r in read_log(path) if kind is None or r.kind == kind]


def test_flaser_bearings_pose_offset_and_no_return(tmp_path):
    path = room_log(tmp_path / "r.log", k=3, offset_m=0.25)
    lasers, odoms = _records(path, LASER), _records(path, ODOM)
    assert len(lasers) == 3 and len(odoms) == 3
    rec = lasers[1]
    # CARMEN's spacing for 180 beams: 179 degrees from -90, 1 degree apart.
    np.testing.assert_allclose(np.degrees(rec.mounts[[0, 1, -1], 2]), [-90.0, -89.0, 89.0])
    np.testing.assert_allclose(rec.mounts[:, 0], 0.25)  # the PARAM offset, ahead of the robot
    x, y, th = rec.pose
    beams = rec.beam_poses()
    np.testing.assert_allclose(beams[0, :2], (x + 0.25 * math.cos(th), y + 0.25 * math.sin(th)))
    # Every beam ends on the room's walls (the synthetic ranges were cast from the laser).
    r = rec.ranges_m
    ends = beams[:, :2] + r[:, None] * np.stack([np.cos(beams[:, 2]), np.sin(beams[:, 2])], 1)
    on_wall = np.minimum.reduce([np.abs(ends[:, 0]), np.abs(ends[:, 0] - 6),
                                 np.abs(ends[:, 1]), np.abs(ends[:, 1] - 4)])
    assert on_wall.max() < 1e-3
    assert rec.max_range_m == 80.0


def test_a_laser_range_at_its_limit_is_no_return(tmp_path):
    path = tmp_path / "far.log"
    ranges = " ".join(["81.83"] + ["2.0"] * 179)
    path.write_text(f"PARAM robot_front_laser_max 50.0 h 0\nFLASER 180 {ranges} 1 2 0 1 2 0 "
                    "5.0 h 5.0\n")
    rec = _records(path, LASER)[0]
    assert math.isinf(rec.ranges_m[0]) and rec.ranges_m[1] == 2.0 and rec.max_range_m == 50.0


def test_robotlaser1_offset_from_its_two_poses(tmp_path):
    n = 5
    ranges = " ".join(["1.5"] * n)
    # Robot at (1, 2) facing +y; the laser 0.1 m ahead of it, i.e. at (1, 2.1), facing +y.
    line = (f"ROBOTLASER1 0 -0.5 1.0 0.25 30.0 0.01 0 {n} {ranges} 0 1.0 2.1 1.5707963 "
            "1.0 2.0 1.5707963 0 0 0 0 0 7.0 host 7.0")
    path = tmp_path / "rl.log"
    path.write_text(line + "\n")
    rec = _records(path, LASER)[0]
    np.testing.assert_allclose(rec.mounts[0, :2], (0.1, 0.0), atol=1e-6)
    np.testing.assert_allclose(rec.mounts[:, 2], -0.5 + 0.25 * np.arange(n), atol=1e-7)
    assert rec.time_s == 7.0 and rec.max_range_m == 30.0


def test_sonar_message_takes_the_last_odom_pose(tmp_path):
    path = tmp_path / "s.log"
    path.write_text("ODOM 1 2 0.5 0 0 0 1.0 h 1.0\n"
                    "SONAR 0.26 2 1.5 2.5 0.1 0.0 0.0 0.1 0.05 1.5708 2.0 h 2.0\n")
    rec = _records(path, SONAR)[0]
    assert rec.pose == (1.0, 2.0, 0.5) and rec.divergence_rad == 0.26
    np.testing.assert_allclose(rec.mounts, [[0.1, 0.0, 0.0], [0.1, 0.05, 1.5708]])
    np.testing.assert_allclose(rec.ranges_m, [1.5, 2.5])


def test_gzip_is_read_as_the_plain_file(tmp_path):
    plain = _records(room_log(tmp_path / "a.log"))
    packed = _records(room_log(tmp_path / "a.log.gz"))
    assert len(plain) == len(packed)
    for a, b in zip(plain, packed, strict=True):
        assert a.pose == b.pose and np.array_equal(a.ranges_m, b.ranges_m)


def test_sonar8_units_bearings_and_no_echo(tmp_path):
    folder = sonar8_folder(tmp_path / "u8", [(1000, [400, 1000, 4990, 5000, 5110, 700, 800, 900],
                                              (1500, -2500, 900))])
    assert detect_format(folder) == "udacity8"
    assert detect_format(folder / "measurement.txt") == "udacity8"
    rec = _records(folder)[0]
    assert rec.kind == SONAR and rec.time_s == 1.0
    np.testing.assert_allclose(rec.pose, (1.5, -2.5, math.radians(90.0)))
    np.testing.assert_allclose(np.degrees(rec.mounts[:, 2]),
                               [-90, -37.5, -22.5, -7.5, 7.5, 22.5, 37.5, 90])
    assert rec.ranges_m[0] == 0.4 and rec.ranges_m[2] == 4.99
    assert math.isinf(rec.ranges_m[3]) and math.isinf(rec.ranges_m[4])
    assert math.isclose(rec.divergence_rad, math.radians(20.0)) and rec.max_range_m == 5.0


def _bad_carmen(tmp_path, text, name="bad.log"):
    path = tmp_path / name
    path.write_text(text)
    return path


GOOD = "FLASER 180 " + " ".join(["2.0"] * 180) + " 1 2 0 1 2 0 5.0 h 5.0"


@pytest.mark.parametrize("text, message", [
    ("ODOM 0 0 0 0 0 0 1 h 1\n" + GOOD.replace("FLASER 180 2.0 ", "FLASER 180 "),
     ":2: FLASER: expected 191 fields"),
    (GOOD.replace(" 1 2 0 1 2 0", " 1 nan 0 1 2 0") + "\n", ":1: pose y: expected a finite"),
    (GOOD.replace("2.0 2.0 2.0", "2.0 abc 2.0", 1) + "\n", ":1: range 2: expected a number"),
    (GOOD.replace("2.0 2.0", "2.0 -1", 1) + "\n", ":1: range 2: must be > 0 m"),
    ("ODOM 0 0 0 0 0 0 1 h 1\nWHEELS 1 2 3\n", ":2: unknown message 'WHEELS'"),
    ("FLASER 7 " + " ".join(["2.0"] * 7) + " 1 2 0 1 2 0 5 h 5\n", "number of beams 7"),
    ("SONAR 0.26 1 1.5 0 0 0 2.0 h 2.0\n", ":1: SONAR before any ODOM"),
    ("PARAM robot_front_laser_max 0 h 0\n" + GOOD + "\n",
     ":2 (PARAM robot_front_laser_max): a range limit must be > 0 m"),
])
def test_bad_carmen_lines_name_the_file_line_and_field(tmp_path, text, message):
    path = _bad_carmen(tmp_path, text)
    with pytest.raises(LogError, match=None) as exc:
        _records(path)
    assert message in str(exc.value) and str(path) in str(exc.value)
    assert "\n" not in str(exc.value)


def test_a_truncated_gzip_is_one_message(tmp_path):
    full = room_log(tmp_path / "a.log.gz", k=40)
    data = full.read_bytes()
    cut = tmp_path / "cut.log.gz"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(LogError, match="gzip stream is truncated or corrupt"):
        _records(cut)


@pytest.mark.parametrize("meas, poses, message", [
    ("1000 1 2 3 4 5 6 7\n", "1000 0 0 0\n", "measurement.txt:1: expected 9 fields"),
    ("1000 1 2 3 4 5 6 7 8\n", "1000 0 0\n", "poses.txt:1: expected 4 fields"),
    ("1000 1 2 3 4 5 6 7 8\n", "1001 0 0 0\n", "poses.txt:1: t_ms 1001 differs"),
    ("1000 1 2 3 4 5 6 7 8\n1200 1 2 3 4 5 6 7 8\n", "1000 0 0 0\n", "poses.txt: ends at line 1"),
    ("1000 1 2 3 4 5 6 7 8\n", "1000 0 nan 0\n", "poses.txt:1: field 3: expected a finite"),
])
def test_bad_sonar8_lines(tmp_path, meas, poses, message):
    folder = tmp_path / "u8"
    folder.mkdir()
    (folder / "measurement.txt").write_text(meas)
    (folder / "poses.txt").write_text(poses)
    with pytest.raises(LogError) as exc:
        _records(folder)
    assert message in str(exc.value)


@pytest.mark.parametrize("make, message", [
    (lambda p: _bad_carmen(p, GOOD.replace(" 1 2 0 1 2 0", " 1 nan 0 1 2 0") + "\n"),
     "pose y: expected a finite number"),
    (lambda p: p / "missing.log", "missing.log: no such file"),
    (lambda p: _bad_carmen(p, "x", name="notes.txt"), "not a log robosim knows"),
])
def test_map_answers_a_bad_log_with_one_line_and_status_2(tmp_path, capsys, make, message):
    status = cli.main(["map", str(make(tmp_path))])
    err = capsys.readouterr().err
    assert status == 2
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_registry_lists_the_formats():
    assert set(LOG_FORMATS.names()) >= {"carmen", "udacity8"}
    assert LOG_FORMATS.get("carmen").name == "carmen"


def test_box_range_helper_is_right():  # the synthetic logs rest on it
    assert math.isclose(box_range(1.0, 2.0, 0.0), 5.0)
    assert math.isclose(box_range(1.0, 2.0, math.pi / 2), 2.0)


# --- the real logs (skipped where ../shared/datasets is absent) ----------------------------------


def test_the_real_logs_read_whole(shared_datasets):
    real = shared_datasets / "real"
    intel = [r for r in read_log(real / "carmen" / "intel-corrected.log.gz")]
    assert sum(r.kind == LASER for r in intel) == 910
    assert sum(r.kind == ODOM for r in intel) == 14541
    assert {len(r.ranges_m) for r in intel if r.kind == LASER} == {180}
    u8 = list(read_log(real / "udacity_8sonar"))
    assert len(u8) == 413 and all(r.kind == SONAR for r in u8)
    with gzip.open(real / "carmen" / "freiburg-079-corrected.log.gz", "rt") as f:
        n_flaser = sum(line.startswith("FLASER 360 ") for line in f)
    assert n_flaser == 4791
