"""`robosim sweep --scheduler`: a sweep on a Dask cluster (a LocalCluster of 2 worker processes
on the loopback) gives the rows of local processes, bit for bit but for the wall clock, and
survives a worker killed in the middle with exactly one row per job."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import time

import pytest

from tests.experiments.test_sweep import (
    PLUGINS,
    comparable,
    robosim,
    rows_of,
    tiny_worlds,
    write_spec,
)
from tests.experiments.test_sweep_signals import N_JOBS, WORLD, wait_for_rows

distributed = pytest.importorskip("distributed")
# One worker runs them all, on one cluster: the task sizes' test needs its workers warm (a job
# that takes a cold worker over 2 s gets tasks of one job only).
pytestmark = pytest.mark.xdist_group("dask-cluster")

from robosim.errors import UsageError  # noqa: E402
from robosim.experiments import runner  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    # The workers are spawned from this process: with the test controllers on their path
    # (PYTHONPATH runs their sitecustomize; spawn hands the workers this sys.path).
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = os.pathsep.join([str(PLUGINS), old or ""]).rstrip(os.pathsep)
    sys.path.insert(0, str(PLUGINS))
    c = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                 host="127.0.0.1", dashboard_address=None,
                                 silence_logs=logging.ERROR)
    try:
        yield c
    finally:
        c.close()
        sys.path.remove(str(PLUGINS))
        if old is None:
            os.environ.pop("PYTHONPATH", None)
        else:
            os.environ["PYTHONPATH"] = old


@pytest.mark.slow
def test_dask_gives_the_rows_of_local_processes(cluster, tmp_path):
    tiny_worlds(tmp_path, 2)
    spec = write_spec(tmp_path / "s.yaml", "worlds: ['tiny*.yaml']\n"
                      "controllers: [reactive, planner]\nseeds: '0-2'\n"
                      "set: {sonar.dropout: [0.0, 0.1]}\n")
    on_dask = robosim("sweep", str(spec), "--store", str(tmp_path / "dask.db"), "--scheduler",
                      cluster.scheduler_address, "--json")
    local = robosim("sweep", str(spec), "--store", str(tmp_path / "local.db"))
    assert on_dask.returncode == 0, on_dask.stderr
    assert local.returncode == 0, local.stderr
    assert f"on Dask at {cluster.scheduler_address}" in on_dask.stderr
    assert len(on_dask.stdout.splitlines()) == 24
    a, b = rows_of(tmp_path / "dask.db"), rows_of(tmp_path / "local.db")
    assert len(a) == 24 and comparable(a) == comparable(b)
    assert {r["worker"].split(":")[1] for r in a} != {str(os.getpid())}  # ran elsewhere


@pytest.mark.slow
def test_a_worker_killed_in_the_middle_costs_no_row(cluster, tmp_path):
    (tmp_path / "room.yaml").write_text(WORLD)
    spec = write_spec(tmp_path / "s.yaml", f"worlds: [room.yaml]\nseeds: '0-{N_JOBS - 1}'\n")
    db = tmp_path / "r.db"
    proc = subprocess.Popen([sys.executable, "-m", "robosim", "sweep", str(spec), "--store",
                             str(db), "--scheduler", cluster.scheduler_address],
                            env=dict(os.environ), text=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    wait_for_rows(db, proc, 2)
    with distributed.Client(cluster.scheduler_address, timeout=10) as client:
        pids = sorted(client.run(os.getpid).values())
    os.kill(pids[0], signal.SIGKILL)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 0, err
    got = rows_of(db)
    assert len(got) == N_JOBS and len({r["job_key"] for r in got}) == N_JOBS
    assert {r["status"] for r in got} == {"ok"}
    # The module's cluster, shared with the tests after this one, is whole again: its nanny
    # puts a new worker in the dead one's place.
    t0 = time.monotonic()
    while len(cluster.scheduler_info["workers"]) < 2 and time.monotonic() - t0 < 60:
        time.sleep(0.2)
    assert len(cluster.scheduler_info["workers"]) == 2, "no worker took the killed one's place"


def test_no_scheduler_or_no_dask_is_exit_2_before_anything_runs(monkeypatch):
    with pytest.raises(UsageError, match="cannot reach the Dask scheduler"):
        runner.connect_dask("tcp://127.0.0.1:9", timeout_s=1)
    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(UsageError, match=r"needs Dask: pip install 'robosim-dsmt\[dask\]'"):
        runner.connect_dask("tcp://127.0.0.1:9")


def test_task_sizes_follow_the_jobs_durations_and_shrink_at_the_end():
    size = runner.dask_chunk_size
    assert size(None, 100, 2) == 1  # no duration known yet
    assert size(0.1, 1000, 2, task_s=2.0) == 20  # about task_s of jobs
    assert size(0.001, 10_000, 2, task_s=2.0) == runner.DASK_MAX_CHUNK
    assert size(5.0, 1000, 2, task_s=2.0) == 1  # a job longer than task_s: alone
    # The tail: never more than a quarter of what is left with 2 threads, so no worker is
    # left with a long last task while the other has nothing.
    assert size(0.1, 18, 2, task_s=2.0) == 5
    assert size(0.1, 3, 2, task_s=2.0) == 1
    assert size(0.1, 0, 2) == 1


class _Spy:
    """A client that records the jobs of each task submitted."""

    def __init__(self, client) -> None:
        self.client, self.chunks = client, []

    def __getattr__(self, name):
        return getattr(self.client, name)

    def submit(self, fn, chunk, **kw):
        self.chunks.append([j.key for j in chunk])
        return self.client.submit(fn, chunk, **kw)


@pytest.mark.slow
def test_only_the_first_two_tasks_per_thread_are_single_jobs(cluster, tmp_path):
    from robosim.experiments.spec import load_sweep

    tiny_worlds(tmp_path, 2)
    sweep = load_sweep(write_spec(tmp_path / "s.yaml",
                                  "worlds: ['tiny*.yaml']\nseeds: '0-9'\n"))
    with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
        spy = _Spy(client)
        got = [o.key for o in runner.dask_outcomes(sweep.jobs, spy)]
    assert sorted(got) == sorted(j.key for j in sweep.jobs)  # each job once
    assert [len(c) for c in spy.chunks[:4]] == [1, 1, 1, 1]  # 2 workers x 1 thread x 2
    assert max(len(c) for c in spy.chunks) > 1 and len(spy.chunks) < len(sweep.jobs)
    assert len(spy.chunks[-1]) == 1  # the sweep's end: small tasks
