"""Real signals to real `robosim` processes running `--workers 2`: compare, bench barn, bench
movingai (tests/experiments/test_sweep_signals.py has the sweep's; tests/_signals.py what the
two share).

Each case starts the command in a session of its own, waits until both workers run, then sends
SIGINT, SIGTERM or SIGHUP either to the coordinator alone (``kill PID``) or to the whole process
group (what a terminal's Ctrl-C or hang-up does, and a batch system's ``scancel``). It checks:
exit status 128 + n, no traceback, no process of the group left running (by pid and by process
group), no file added to the working folder, and an output there from before left as it was.
"""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path

import pytest

from tests._signals import launch, psutil, signal_and_check, store_rows, wait_until

pytestmark = pytest.mark.slow  # real processes, each starting two workers

CASES = [(sig, to) for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
         for to in ("coordinator", "group")]
IDS = [f"{signal.Signals(s).name}-{to}" for s, to in CASES]


def _cmdline(p: psutil.Process) -> str:
    """``p``'s command line, or "" for a process that ended (a zombie until reaped) meanwhile."""
    try:
        return " ".join(p.cmdline())
    except psutil.Error:
        return ""


def workers_of(proc: subprocess.Popen, n: int = 2, timeout_s: float = 120) -> list:
    """The command's worker processes once ``n`` have run a second (they are then mid-job)."""
    def ready() -> bool:
        lines = [_cmdline(c) for c in psutil.Process(proc.pid).children(recursive=True)]
        spawned = [ln for ln in lines if "multiprocessing" in ln and "spawn_main" in ln]
        return len(spawned) >= n

    wait_until(proc, ready, what=f"{n} workers", timeout_s=timeout_s, every_s=0.1)
    time.sleep(1.5)
    return psutil.Process(proc.pid).children(recursive=True)


def files(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else b"")
            for p in folder.rglob("*")}


def interrupt(proc: subprocess.Popen, sig: int, to: str) -> str:
    """Signal the command as ``to`` says and check how it ended; its stderr."""
    err = signal_and_check(proc, sig, to=to, workers=workers_of(proc),
                           not_in_err=("Traceback", "Error"))
    assert err.strip().splitlines()[-1].startswith("robosim: interrupted"), err
    return err


@pytest.mark.parametrize("sig, to", CASES, ids=IDS)
def test_compare_with_workers(tmp_path, sig, to):
    plots = tmp_path / "plots"
    plots.mkdir()
    (plots / "07_right_angle_and_z_wall_metrics.png").write_bytes(b"an earlier figure")
    before = files(tmp_path)
    proc = launch(["compare", "paper/07", "--seeds", "0-9", "--rules", "dsmh,pcr5",
                   "--workers", "2", "--plot", str(plots)], cwd=tmp_path)
    interrupt(proc, sig, to)
    assert files(tmp_path) == before  # no temporary file, the earlier figure as it was


def _bench_twice(tmp_path: Path, args: list[str], sig: int, to: str) -> None:
    """Interrupt the bench twice on one store: the second run keeps every row of the first,
    and adds no file but the store."""
    proc = launch([*args, "--workers", "2", "--store", "runs.db"], cwd=tmp_path)
    interrupt(proc, sig, to)
    assert set(files(tmp_path)) <= {"runs.db"}  # no journal, no temporary file
    first = store_rows(tmp_path / "runs.db") if (tmp_path / "runs.db").exists() else []
    proc = launch([*args, "--workers", "2", "--store", "runs.db"], cwd=tmp_path)
    interrupt(proc, sig, to)
    assert set(files(tmp_path)) == {"runs.db"}
    assert set(first) <= set(store_rows(tmp_path / "runs.db"))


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
