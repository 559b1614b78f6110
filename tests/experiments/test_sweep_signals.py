"""Killing a sweep: real signals to a real `robosim sweep` process and to its workers.

Each sweep runs 16 jobs of a tiny world whose controller sleeps 8 ms a step for 40 steps, so a
job takes about 0.4 s on any machine and two are always in flight. After a few rows are written
the test signals the coordinator (SIGINT, SIGTERM, SIGKILL) or kills a worker, then checks that
the store is readable and whole, that no written row was lost or changed, and that running the
same command again completes the sweep with exactly one row per job.
"""

from __future__ import annotations

import json
import os
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from tests import _cli
from tests._signals import launch, psutil, signal_and_check, store_rows, wait_until

pytestmark = pytest.mark.slow  # real processes, each starting two workers

PLUGINS = Path(__file__).resolve().parents[1] / "sweep_plugins"
WORLD = """\
name: sleepy room
arena: {width: 3.0, height: 3.0}
start: {x: 0.6, y: 0.6}
goal: {x: 2.4, y: 2.4}
grid: {cell_size: 0.25}
controller: {type: sleepy, params: {sleep_s: 0.008}}
limits: {max_time: 4.0}
"""
N_JOBS = 16


def env() -> dict:
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(PLUGINS), e.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    return e


def start(spec: Path, db: Path, *extra: str) -> subprocess.Popen:
    return launch(["sweep", str(spec), "--store", str(db), "--workers", "2", *extra], env=env())


def rows(db: Path) -> list[tuple]:
    return store_rows(db, "job_key, status, result, finished_at")


def wait_for_rows(db: Path, proc: subprocess.Popen, n: int, timeout_s: float = 120) -> None:
    def ready() -> bool:
        try:
            return len(rows(db)) >= n
        except sqlite3.OperationalError:
            return False  # not made yet

    wait_until(proc, ready, what=f"{n} rows", timeout_s=timeout_s, every_s=0.05)


@pytest.fixture
def sweep(tmp_path) -> tuple[Path, Path]:
    (tmp_path / "room.yaml").write_text(WORLD)
    spec = tmp_path / "spec.yaml"
    spec.write_text(f"worlds: [room.yaml]\nseeds: '0-{N_JOBS - 1}'\n")
    return spec, tmp_path / "results.db"


def check_then_resume(spec: Path, db: Path, before: list[tuple]) -> None:
    assert 2 <= len(before) < N_JOBS
    for _, status, result, _ in before:
        assert status == "ok" and json.loads(result)["steps"] == 40  # whole rows only
    # The resume is about the store, not the process: its coordinator runs in this process
    # (tests/_cli.robosim), its two workers are processes as in the interrupted run.
    done = in_process("sweep", str(spec), "--store", str(db), "--workers", "2")
    assert done.returncode == 0, done.stderr
    assert f"{N_JOBS} jobs, {len(before)} done already" in done.stderr
    after = rows(db)
    assert len(after) == N_JOBS and len({r[0] for r in after}) == N_JOBS
    assert {r[1] for r in after} == {"ok"}
    assert set(before) <= set(after)  # no written row lost or rewritten


def in_process(*args: str) -> _cli.InProcess:
    """``robosim ARGS`` in this process, the sweep tests' controllers registered in it and on
    its workers' PYTHONPATH."""
    sys.path.insert(0, str(PLUGINS))
    try:
        import sweep_plugin

        sweep_plugin.register()
        return _cli.robosim(*args, env=env(), timeout_s=300)
    finally:
        sys.path.remove(str(PLUGINS))


def children(pid: int) -> list:
    return [c for c in psutil.Process(pid).children(recursive=True)
            if "resource_tracker" not in " ".join(c.cmdline())]


@pytest.mark.parametrize("sig, to", [
    (signal.SIGINT, "coordinator"), (signal.SIGTERM, "coordinator"),
    (signal.SIGHUP, "coordinator"),
    # a terminal's Ctrl-C and hang-up, a batch system's scancel: the whole process group
    (signal.SIGINT, "group"), (signal.SIGHUP, "group"), (signal.SIGTERM, "group"),
], ids=lambda v: v if isinstance(v, str) else signal.Signals(v).name)
def test_signals_stop_cleanly_and_keep_every_row(sweep, sig, to):
    spec, db = sweep
    before = set(db.parent.iterdir())
    proc = start(spec, db)
    wait_for_rows(db, proc, 2)
    err = signal_and_check(proc, sig, to=to, workers=children(proc.pid),
                           not_in_err=("Traceback", "Warning"))
    assert "the same command runs the rest" in err
    assert set(db.parent.iterdir()) - before == {db}  # no journal or temporary file left
    check_then_resume(spec, db, rows(db))


def test_kill_9_of_the_coordinator_loses_only_jobs_in_flight(sweep):
    spec, db = sweep
    proc = start(spec, db)
    wait_for_rows(db, proc, 3)
    workers = children(proc.pid)
    proc.kill()
    proc.communicate(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    # The orphaned workers notice the closed pipe and leave after their job.
    gone, alive = psutil.wait_procs(workers, timeout=30)
    assert not alive
    check_then_resume(spec, db, rows(db))


def test_kill_9_of_a_worker_is_survived_with_one_row_per_job(sweep):
    spec, db = sweep
    proc = start(spec, db)
    wait_for_rows(db, proc, 2)
    victim = next(c for c in children(proc.pid) if "spawn" in " ".join(c.cmdline()))
    victim.kill()
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    got = rows(db)
    assert len(got) == N_JOBS and len({r[0] for r in got}) == N_JOBS
    assert {r[1] for r in got} == {"ok"}
