"""The command line: its output and exit status; Ctrl-C to a real process."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests._cli import robosim
from tests.conftest import PAPER, WORLDS

SCENE = PAPER / "07_right_angle_and_z_wall.yaml"
KEYS = {"world", "outcome", "success", "sim_time_s", "steps", "path_length_m", "collisions",
        "min_clearance_m", "runtime_ms"}


def test_run_json():
    p = robosim("run", str(SCENE), "--json", "--seed", "3", "--rule", "pcr5")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert KEYS <= set(out)
    assert out["outcome"] in ("goal", "collision", "timeout", "stuck")
    assert out["success"] == (out["outcome"] == "goal" and out["collisions"] == 0)
    assert out["seed"] == 3 and out["rule"] == "pcr5"


def test_run_text():
    p = robosim("run", str(WORLDS / "u_trap.yaml"), "--cell-size", "0.4")
    assert p.returncode == 0, p.stderr
    for word in ("outcome", "simulated time", "path length", "collisions", "min clearance",
                 "runtime"):
        assert word in p.stdout


@pytest.mark.parametrize(
    "args, message",
    [
        (["run", "missing.yaml"], "missing.yaml: world file not found"),
        (["run", str(SCENE), "--rule", "bayes"], "unknown fusion rule 'bayes'"),
        (["run", str(SCENE), "--controller", "magic"], "unknown controller 'magic'"),
        (["run", str(SCENE), "--seed", "x"], "expected a whole number"),
        (["run", str(SCENE), "--cell-size", "-1"], "expected a number > 0"),
        (["run", str(SCENE), "--cell-size", "nan"], "expected a number > 0"),
        (["table1", "--worlds-dir", "nowhere"], "nowhere: not a folder"),
    ],
)
def test_bad_input_is_one_message_and_status_2(args, message):
    p = robosim(*args)
    assert p.returncode == 2
    assert message in p.stderr
    assert "Traceback" not in p.stderr and p.stdout == ""


def test_bad_world_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\narena: {width: 4, height: 4}\nstart: {x: 1, y: 1}\n"
                   "sonar: {divergense: 10}\n")
    p = robosim("run", str(bad))
    assert p.returncode == 2
    assert "bad.yaml: sonar.divergense: unknown key; did you mean 'divergence'?" in p.stderr
    assert "Traceback" not in p.stderr


def test_table1_json():
    p = robosim("table1", "--json")
    assert p.returncode == 0, p.stderr
    rows = json.loads(p.stdout)
    assert [r["scene"] for r in rows] == list(range(1, 12))
    for r in rows:
        assert KEYS <= set(r) and "paper_runtime_ms" in r and "description" in r
    assert sum(r["success"] for r in rows) == 10 and not rows[9]["success"]


def test_run_writes_gif_mp4_png(tmp_path):
    import imageio.v3 as iio

    gif, mp4, png = tmp_path / "a.gif", tmp_path / "a.mp4", tmp_path / "a.png"
    p = robosim("run", str(SCENE), "--gif", str(gif), "--mp4", str(mp4), "--png", str(png),
                "--every", "10", "--width", "320", "--json")
    assert p.returncode == 0, p.stderr
    assert [ln for ln in p.stderr.splitlines() if ln.startswith("wrote ")] == [
        f"wrote {gif}", f"wrote {mp4}", f"wrote {png}"]
    steps = json.loads(p.stdout)["steps"]
    frames = iio.imread(gif, index=None)
    assert frames.shape[1:3] == iio.imread(png).shape[:2] and frames.shape[2] == 320
    assert steps // 10 - 2 <= len(frames) <= steps // 10 + 2  # every 10th step, plus the last
    video = iio.imread(mp4, index=None, plugin="FFMPEG")
    assert len(video) >= len(frames) and video.shape[2] == 320  # the GIF merges repeats
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.gif", "a.mp4", "a.png"]


def test_ctrl_c_leaves_no_partial_output(tmp_path):
    import signal
    import time

    gif = tmp_path / "deep.gif"
    proc = subprocess.Popen(
        [sys.executable, "-m", "robosim", "run", str(PAPER / "10_deep_u_trap.yaml"), "--gif",
         str(gif), "--every", "1"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 60  # until the recording has begun (its temporary file), then on
    while time.monotonic() < end and not any(".tmp-" in p.name for p in tmp_path.iterdir()):
        time.sleep(0.1)
    time.sleep(1.0)  # into the 3000-step run, its temporary GIF open
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # neither the GIF nor its temporary file


def test_limits_prints_each_limit_with_the_value_in_force():
    """``robosim limits``: every limit of the one table, its default and the value in force
    (the environment's where set); a value that is not a whole number is one line, status 2.
    Each limit message points there."""
    import os

    from robosim.limits import LIMITS

    def limits(**env: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "robosim", "limits"], capture_output=True,
                              text=True, timeout=300, env={**os.environ, **env})

    p = limits(ROBOSIM_MAX_WALLS="5e6", ROBOSIM_MAX_FILE_BYTES="1024")
    assert p.returncode == 0 and p.stderr == "", p.stderr
    rows = {ln.split()[-1]: ln.split() for ln in p.stdout.splitlines()
            if ln.split() and ln.split()[-1].startswith("ROBOSIM_")}
    assert set(rows) == {lim.variable for lim in LIMITS}
    assert rows["ROBOSIM_MAX_WALLS"][-3:-1] == ["2,000,000", "5,000,000"]
    assert rows["ROBOSIM_MAX_GRID_CELLS"][-3:-1] == ["25,000,000", "25,000,000"]
    assert rows["ROBOSIM_MAX_FILE_BYTES"][-5:-1] == ["64", "MiB", "1", "KiB"]
    assert "ROBOSIM_ALLOW_MAP_OUTSIDE=1 (in force: no)" in p.stdout

    bad = limits(ROBOSIM_MAX_WALLS="many")
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr == ("robosim: error: ROBOSIM_MAX_WALLS: expected a whole number (1e5 and "
                          "100000 alike), got 'many'\n")

    over = robosim("run", str(SCENE), "--cell-size", "0.0001")
    assert over.returncode == 2
    assert "raise it with ROBOSIM_MAX_GRID_CELLS=N (`robosim limits`)" in over.stderr
