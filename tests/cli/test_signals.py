"""Signals to a real `robosim` process: SIGINT, SIGTERM and SIGHUP end it with 128 + the
signal and one line, leaving neither a partial output nor a temporary; what SIGKILL leaves, the
next writer removes; Ctrl-C in the libraries' start-up; an interrupt lost inside a ``__del__``."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests._cli import SMALL, robosim_process, world
from tests.conftest import PAPER

pytestmark = pytest.mark.slow  # real processes signalled mid-run

SCENE = PAPER / "07_right_angle_and_z_wall.yaml"
DEEP = PAPER / "10_deep_u_trap.yaml"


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
    p = robosim_process("run", str(w), "--png", str(tmp_path / "c.png"))
    assert p.returncode == 0, p.stderr
    names = sorted(x.name for x in tmp_path.iterdir())
    assert names == sorted([alive.name, other.name, "c.png", "w.yaml"])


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


# A real SIGTERM whose handler runs inside a __del__ (as inside llvmlite's, all through a numba
# compilation): Python prints "Exception ignored" and drops the exception.
LOST_IN_DEL = """\
import os, signal, sys
from pathlib import Path
from robosim import signals
from robosim.sim.simulation import run
from robosim.atomic import save_npz_atomic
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



def test_an_interrupt_during_a_compilation_is_raised_when_it_ends(monkeypatch):
    """A signal that arrives while numba compiles is noted, not raised inside the compilation
    (where it cut into llvmlite and the process died of SIGSEGV), and raised as the outermost
    compilation ends."""
    from robosim import _jit, signals

    monkeypatch.setattr(signals.gc, "disable", lambda: None)
    monkeypatch.setattr(signals, "received", [])
    monkeypatch.setattr(signals, "compiling", [0])
    clock = _jit._CompileClock()
    clock.on_start(type("E", (), {"data": {}})())
    clock.on_start(type("E", (), {"data": {}})())  # a callee's compile inside its caller's
    signals._raise(signal.SIGTERM, None)  # held back
    assert signals.received == [signal.SIGTERM]
    clock.on_end(None)  # the callee's end: still compiling
    with pytest.raises(signals.Terminated):
        clock.on_end(None)  # the outermost end
    assert signals.compiling == [0]
