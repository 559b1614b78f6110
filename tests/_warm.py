"""Compile robosim's cached kernels once, before the tests run, when pytest-xdist runs them.

With an empty kernel cache, every process that reaches a kernel first compiles it: at the start
of ``python -m pytest -n auto`` that is both xdist workers and every process their first tests
start (the slow tests come first: signals to commands with two workers, a Dask cluster of two,
benchmarks), each compiling the same kernels at once, 40-60 CPU seconds apiece for a planner
run. :func:`start` (called by ``tests/conftest.py`` in xdist's controller) starts the
:data:`PARTS` below, each a process running short commands that reach the kernels the suite
uses, the two parts on two cores; the workers collect meanwhile and wait for them before
their first test (:func:`wait`). The tests then load the kernels as from a warm cache, as a
second run of the suite does. Nothing a test checks depends on it: the tests about compiling
(``tests/cli/test_jit_cache.py``, ``test_read_only.py``, ``test_install.py``, the steering
kernels' cache test) use caches of their own.

Each command runs in the part's process (:func:`robosim.cli.main`); one that fails is named on
stderr and the part exits 1, which the controller reports at the end of the session (the tests
of that command say what is wrong).

    python -m tests._warm PART FOLDER   # one part of FOLDER/parts.json, its outputs in FOLDER
"""

from __future__ import annotations

import contextlib
import fcntl
import io
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DATASETS = REPO.parent / "shared" / "datasets"
BARN_NPZ = DATASETS / "barn" / "barn_dev_250.npz"
MAZE = DATASETS / "movingai" / "maps" / "empty-32-32.map"
SCEN = DATASETS / "movingai" / "scen" / "empty-32-32-random-1.scen"

#: Short runs (a few simulated seconds: every per-step kernel is reached in the first steps).
#: ``{out}`` is the part's output folder. The planner's own kernels take the longest to
#: compile (``repair``, ``planner_memory``), so they are one part and the rest the other.
PARTS: dict[str, list[list[str]]] = {
    "planner": [
        ["run", "paper/10", "--controller", "planner", "--set", "limits.max_time=12"],
        ["bench", "barn", str(BARN_NPZ), "--worlds", "1", "--set", "limits.max_time=3"],
        ["bench", "movingai", str(MAZE), str(SCEN), "--limit", "1", "--set",
         "limits.max_time=3"],
    ],
    "others": [
        ["run", "paper/07", "--gif", "{out}/a.gif", "--every", "5", "--width", "160",
         "--set", "limits.max_time=6", "--metrics"],
        *(["run", "paper/07", "--rule", rule, "--set", "limits.max_time=2"]
          for rule in ("pcr5", "dempster", "logodds")),
        *(["run", "paper/07", "--controller", c, "--set", "limits.max_time=2"]
          for c in ("vfh", "dwa", "bug2")),
        ["run", "paper/07", "--set", "laser={}", "--set", "limits.max_time=2"],
    ],
}

#: How long a worker waits for the parts at most, seconds (they take 20-60 s of wall clock on
#: an idle 2-core machine; a loaded one is slower).
WAIT_S = 900.0


def start(parts: Mapping[str, list[list[str]]] = PARTS) -> tuple[str, dict[str, subprocess.Popen]]:
    """Start every part of ``parts``; the path of the lock file the parts hold while they run,
    and their processes by name. The lock is taken here, before they start, and handed to them
    (an open file they inherit), so a worker that looks before a part has run still finds it
    held."""
    folder = tempfile.mkdtemp(prefix="robosim-tests-warm-")
    Path(folder, "parts.json").write_text(json.dumps(parts))
    lock = os.path.join(folder, "lock")
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o600)
    fcntl.flock(fd, fcntl.LOCK_EX)
    procs = {}
    try:
        for part in parts:
            with open(os.path.join(folder, f"{part}.log"), "w") as log:
                procs[part] = subprocess.Popen(
                    [sys.executable, "-m", "tests._warm", part, folder], cwd=REPO,
                    stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                    pass_fds=(fd,))
    finally:
        os.close(fd)  # the lock stays while a part holds the inherited descriptor
    return lock, procs


def wait(lock: str, *, timeout_s: float = WAIT_S) -> None:
    """Until no part holds ``lock`` (every part has ended), ``timeout_s`` seconds at most."""
    try:
        fd = os.open(lock, os.O_RDONLY)
    except OSError:
        return  # no warm-up (removed, or another machine's path)
    end = time.monotonic() + timeout_s
    try:
        while time.monotonic() < end:
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
                return
            except BlockingIOError:
                time.sleep(0.1)
    finally:
        os.close(fd)


def finish(lock: str, procs: Mapping[str, subprocess.Popen]) -> list[str]:
    """At the session's end: stop the parts still running (an interrupted session), remove
    their folder, and give one line for each part that ended badly (its log's last line)."""
    lines = []
    for part, proc in procs.items():
        if proc.poll() is None:
            proc.terminate()
            proc.wait()
        elif proc.returncode != 0:
            log = Path(lock).with_name(f"{part}.log").read_text(errors="replace").splitlines()
            lines.append(f"warming the kernel cache, part {part}: status {proc.returncode}: "
                         f"{log[-1] if log else ''}")
    shutil.rmtree(Path(lock).parent, ignore_errors=True)
    return lines


def main(part: str, folder: str) -> int:
    """Run the commands of ``part`` (from ``folder/parts.json``), their outputs in ``folder``;
    1 if any failed, named on the last line of stderr."""
    from robosim import cli

    failed = []
    for argv in json.loads(Path(folder, "parts.json").read_text())[part]:
        argv = [a.replace("{out}", folder) for a in argv]
        if not all(Path(a).is_file() for a in argv if a.startswith(str(DATASETS))):
            continue  # the shared datasets are absent (a fresh clone): the tests skip too
        with contextlib.redirect_stdout(io.StringIO()):
            try:
                code = cli.main(argv)
            except SystemExit as exc:
                code = exc.code
        if code:
            failed.append(f"robosim {' '.join(argv)} (status {code})")
    if failed:
        print("failed: " + "; ".join(failed), file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))
