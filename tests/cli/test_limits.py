"""The sizes robosim allows (robosim.limits): an input over one is refused at once, in one
line naming the estimate and the variable that raises it, within the memory docs/limits.md
states."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from tests._cli import SMALL, one_line_error, robosim, robosim_process, world
from tests.conftest import PAPER

SCENE = PAPER / "07_right_angle_and_z_wall.yaml"
DEEP = PAPER / "10_deep_u_trap.yaml"


BOMB = "a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol]\n" + "".join(
    f"{c}: &{c} [{', '.join(['*' + p] * 9)}]\n"
    for p, c in zip("abcdefgh", "bcdefghi", strict=True))


@pytest.mark.parametrize("text, needles", [
    (BOMB, ["expands", "ROBOSIM_MAX_YAML_NODES"]),
    ("a: " + "[" * 100_000 + "]" * 100_000 + "\n", ["nests deeper than 64"]),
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
    # A process of its own: how soon a command answers is a fresh process's time, not that of
    # a test worker whose large heap the garbage collector scans while the YAML is read (the
    # 100,000-deep document took 38 s in one, 2 s alone).
    one_line_error(robosim_process("run", str(w)), *needles)
    assert time.monotonic() - t < 20


def test_map_pixels_checked_before_decoding(tmp_path):
    import numpy as np

    np.save(tmp_path / "m.npy", np.zeros((300, 400), bool))
    w = world(tmp_path, "name: x\nmap: {file: m.npy}\nstart: {x: 1, y: 1}\n")
    env = {**os.environ, "ROBOSIM_MAX_MAP_PIXELS": "1000"}
    one_line_error(robosim("run", str(w), env=env), "1.2e+05 pixels", "ROBOSIM_MAX_MAP_PIXELS")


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


@pytest.mark.slow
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

