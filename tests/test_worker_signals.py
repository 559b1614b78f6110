"""Real signals to real `robosim` processes running `--workers 2`: compare, bench barn, bench
movingai (tests/test_sweep_signals.py has the sweep's).

Each case starts the command in a session of its own, waits until both workers run, then sends
SIGINT, SIGTERM or SIGHUP either to the coordinator alone (``kill PID``) or to the whole process
group (what a terminal's Ctrl-C or hang-up does, and a batch system's ``scancel``). It checks:
exit status 128 + n, no traceback, no process of the group left running (by pid and by process
group), no file added to the working folder, and an output there from before left as it was.
"""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

psutil = pytest.importorskip("psutil")  # comes with distributed (the test extra)

CASES = [(sig, to) for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
         for to in ("coordinator", "group")]
IDS = [f"{signal.Signals(s).name}-{to}" for s, to in CASES]


def _own_session() -> None:
    """A session and process group of its own (so the test can signal and inspect exactly it),
    with Ctrl-C at its default even when this test runs under a shell that ignores it."""
    os.setsid()
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def launch(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "robosim", *args], cwd=cwd, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=_own_session)


def _cmdline(p: psutil.Process) -> str:
    """``p``'s command line, or "" for a process that ended (a zombie until reaped) meanwhile."""
    try:
        return " ".join(p.cmdline())
    except psutil.Error:
        return ""


def workers_of(proc: subprocess.Popen, n: int = 2, timeout_s: float = 120) -> list:
    """The command's worker processes once ``n`` have run a second (they are then mid-job)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        assert proc.poll() is None, proc.communicate()
        lines = [_cmdline(c) for c in psutil.Process(proc.pid).children(recursive=True)]
        spawned = [ln for ln in lines if "multiprocessing" in ln and "spawn_main" in ln]
        if len(spawned) >= n:
            time.sleep(1.5)
            return psutil.Process(proc.pid).children(recursive=True)
        time.sleep(0.1)
    raise AssertionError(f"no {n} workers after {timeout_s} s")


def group_left(pgid: int) -> list:
    """The processes of group ``pgid`` still running (a zombie has ended: this container's init
    may never reap an orphan's)."""
    left = []
    for p in psutil.process_iter(["pid", "status"]):
        try:
            if os.getpgid(p.pid) == pgid and p.info["status"] != psutil.STATUS_ZOMBIE:
                left.append(p)
        except (ProcessLookupError, psutil.Error):
            continue
    return left


def files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else b"")
            for p in folder.rglob("*")}


def interrupt(proc: subprocess.Popen, sig: int, to: str) -> str:
    """Signal the command as ``to`` says and check how it ended; its stderr."""
    workers = workers_of(proc)
    if to == "group":
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, err
    assert "Traceback" not in err and "Error" not in err, err
    assert err.strip().splitlines()[-1].startswith("robosim: interrupted"), err
    _, alive = psutil.wait_procs(workers, timeout=10)
    assert not [w for w in alive if w.status() != psutil.STATUS_ZOMBIE], alive
    end = time.monotonic() + 10
    while group_left(proc.pid) and time.monotonic() < end:
        time.sleep(0.1)
    assert not group_left(proc.pid)
    return err


@pytest.mark.parametrize("sig, to", CASES, ids=IDS)
def test_compare_with_workers(tmp_path, sig, to):
    plots = tmp_path / "plots"
    plots.mkdir()
    (plots / "07_right_angle_and_z_wall_metrics.png").write_bytes(b"an earlier figure")
    before = files(tmp_path)
    proc = launch(["compare", "paper/07", "--seeds", "0-9", "--rules", "dsmh,pcr5",
                   "--workers", "2", "--plot", str(plots)], tmp_path)
    interrupt(proc, sig, to)
    assert files(tmp_path) == before  # no temporary file, the earlier figure as it was


def _store_rows(db: Path) -> list[tuple]:
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=30)
    try:
        assert con.execute("PRAGMA integrity_check").fetchone() == ("ok",)
        return con.execute("SELECT * FROM runs ORDER BY job_key").fetchall()
    finally:
        con.close()


def _bench_twice(tmp_path: Path, args: list[str], sig: int, to: str) -> None:
    """Interrupt the bench twice on one store: the second run keeps every row of the first,
    and adds no file but the store."""
    proc = launch([*args, "--workers", "2", "--store", "runs.db"], tmp_path)
    interrupt(proc, sig, to)
    assert set(files(tmp_path)) <= {"runs.db"}  # no journal, no temporary file
    first = _store_rows(tmp_path / "runs.db") if (tmp_path / "runs.db").exists() else []
    proc = launch([*args, "--workers", "2", "--store", "runs.db"], tmp_path)
    interrupt(proc, sig, to)
    assert set(files(tmp_path)) == {"runs.db"}
    assert set(first) <= set(_store_rows(tmp_path / "runs.db"))


@pytest.mark.parametrize("sig, to", CASES, ids=IDS)
def test_bench_barn_with_workers(tmp_path, shared_datasets, sig, to):
    npz = shared_datasets / "barn" / "barn_dev_250.npz"
    if not npz.is_file():
        pytest.skip(f"needs BARN's worlds ({npz}): absent here")
    _bench_twice(tmp_path, ["bench", "barn", str(npz), "--worlds", "0-99"], sig, to)


@pytest.mark.parametrize("sig, to", [(signal.SIGTERM, "coordinator"), (signal.SIGINT, "group")],
                         ids=["SIGTERM-coordinator", "SIGINT-group"])
def test_bench_movingai_with_workers(tmp_path, shared_datasets, sig, to):
    mai = shared_datasets / "movingai"
    m, s = mai / "maps" / "maze-32-32-4.map", mai / "scen" / "maze-32-32-4-random-1.scen"
    if not (m.is_file() and s.is_file()):
        pytest.skip(f"needs the Moving AI maze map and scenario ({mai}): absent here")
    _bench_twice(tmp_path, ["bench", "movingai", str(m), str(s), "--limit", "40"], sig, to)
