"""A sweep's throughput and overheads on the paper's eleven scenes (reactive controller): jobs/s
with 1 and 2 local worker processes, and the cost per job of the store and of the Dask path
against a plain in-process loop, all measured in the same run (the machine is noisy: compare
ratios, not seconds).

    python perf/bench_sweep.py [--seeds N] [--repeat R] [--no-dask]

Measured, in order:

1. the plain loop: ``run_result(job)`` for every job in this process (after a warm-up run);
2. the store alone: writing each of those outcomes as a row (WAL, synchronous=NORMAL as the
   store opens, and FULL for comparison, one transaction each), per row;
3. ``run_sweep`` with one worker (this process) and the store: its time per job minus the
   plain loop's is the sweep's overhead;
4. local worker processes, 1 then 2: jobs/s once the workers are up (from the N-th outcome to
   the last), and the time to start them;
5. Dask (``LocalCluster``, 1 then 2 worker processes of 1 thread, warmed up): jobs/s, and the
   costs of a null task (submit, schedule, return a result-sized outcome, write its row) in the
   coordinator and in the scheduler: with the jobs a task holds (``runner.DASK_TASK_S``), the
   cost per job that bounds how many workers one coordinator and one scheduler can feed.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import statistics
import tempfile
import time
from pathlib import Path

from robosim.experiments import runner
from robosim.experiments.spec import sweep_from_dict
from robosim.experiments.store import Store


def paper_jobs(seeds: int):
    from robosim.world.bundled import bundled_worlds

    names = [n for n in bundled_worlds() if n.startswith("paper/")]
    return sweep_from_dict({"worlds": names, "controllers": ["reactive"],
                            "seeds": list(range(seeds))}, map_metrics=False).jobs


def steady_rate(times: list[float], workers: int) -> float:
    """Jobs/s from the ``workers``-th outcome to the last (the workers' start left out)."""
    if len(times) <= workers:
        return float("nan")
    return (len(times) - workers) / (times[-1] - times[workers - 1])


def local(jobs, workers: int) -> dict:
    """Jobs/s of a pool of ``workers`` processes once they are up, the time to start them, and
    the workers' mean CPU seconds per job (the same with 1 and 2 workers when nothing in robosim
    contends: the rate then scales with the free cores)."""
    t0 = time.perf_counter()
    times, cpu = [], []
    for o in runner.LocalPool(workers=workers).run(jobs):
        times.append(time.perf_counter())
        cpu.append(o.cpu_s)
    return {"rate": steady_rate(times, workers), "start_s": times[workers - 1] - t0,
            "cpu_ms": statistics.mean(cpu) * 1e3}


def null_task(outcome):
    return outcome


def _cpu() -> float:
    return time.process_time()


def null_tasks(client, jobs, outcome, k: int = 400) -> dict:
    """The coordinator's and the scheduler's costs per job, on null tasks that return an
    outcome of a real job's size: submitted a window at a time and written as they complete,
    as a sweep does. Wall and CPU (coordinator), CPU (scheduler)."""
    from distributed import as_completed

    with tempfile.TemporaryDirectory() as tmp, Store(Path(tmp) / "n.db") as store:
        sched0 = client.run_on_scheduler(_cpu)
        t0, c0 = time.perf_counter(), time.process_time()
        ac = as_completed(loop=client.loop)
        for i in range(k):
            ac.add(client.submit(null_task, outcome, key=f"null-{i}", pure=False))
        for i, fut in enumerate(ac):
            o = fut.result()
            fut.release()
            store.write(jobs[0], dataclasses.replace(o, key=f"{i:064d}"), spec_hash=None)
        wall = (time.perf_counter() - t0) / k * 1e3
        cpu = (time.process_time() - c0) / k * 1e3
        sched = (client.run_on_scheduler(_cpu) - sched0) / k * 1e3
    return {"null_wall_ms": wall, "null_cpu_ms": cpu, "sched_cpu_ms": sched}


def dask_rates(jobs, outcome, counts: list[int]) -> dict:
    from distributed import Client, LocalCluster

    out = {}
    for n in counts:
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
                Client(cluster, set_as_default=False) as client:
            # Warm up: each worker imports robosim and loads the compiled kernels.
            warm = [client.submit(runner.execute_job, j, pure=False) for j in jobs[:2 * n]]
            client.gather(warm)
            t0 = time.perf_counter()
            times = []
            with Store(None) as store:
                for o in runner.dask_outcomes(jobs, client):
                    store.write(next(j for j in jobs if j.key == o.key), o, spec_hash=None)
                    times.append(time.perf_counter())
            out[n] = {"rate": len(jobs) / (times[-1] - t0), "wall_s": times[-1] - t0}
            if n == counts[0]:
                out.update(null_tasks(client, jobs, outcome))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=2, help="seeds per scene (default 2)")
    ap.add_argument("--repeat", type=int, default=2,
                    help="rounds of each measurement (median in-process, best local rate)")
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask measurements")
    args = ap.parse_args()
    jobs = paper_jobs(args.seeds)
    n = len(jobs)
    print(f"{n} jobs: the 11 paper scenes x {args.seeds} seeds, reactive; {os.cpu_count()} "
          "cores (shared: compare ratios)")
    runner.run_result(jobs[0])  # warm-up: imports, compiled kernels

    # In this process, plain loop and sweep interleaved, --repeat times; wall and CPU time
    # (the CPU time is what other jobs on a shared machine do not change).
    plain_w, plain_c, sweep_w, sweep_c, write_ms = [], [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            outcomes = [runner.execute_job(j) for j in jobs]
            plain_w.append(time.perf_counter() - t0)
            plain_c.append(time.process_time() - c0)
            for sync in ("NORMAL", "FULL"):
                with Store(Path(tmp) / f"w{r}{sync}.db") as store:
                    store.conn.execute(f"PRAGMA synchronous = {sync}")
                    t0 = time.perf_counter()
                    for j, o in zip(jobs, outcomes, strict=True):
                        store.write(j, o, spec_hash="x")
                    write_ms.append(((time.perf_counter() - t0) / n * 1e3, sync))
            with Store(Path(tmp) / f"s{r}.db") as store:
                t0, c0 = time.perf_counter(), time.process_time()
                runner.run_sweep(jobs, store, progress=False)
                sweep_w.append(time.perf_counter() - t0)
                sweep_c.append(time.process_time() - c0)
    med = statistics.median
    per_job_ms = med(plain_w) / n * 1e3
    per_job_cpu_ms = med(plain_c) / n * 1e3
    print(f"plain loop in this process      {n / med(plain_w):7.2f} jobs/s   {per_job_ms:7.1f} "
          f"ms/job wall, {per_job_cpu_ms:.1f} ms CPU")
    with tempfile.TemporaryDirectory() as tmp, Store(Path(tmp) / "c.db") as store:
        c0 = time.process_time()
        for j, o in zip(jobs, outcomes, strict=True):
            store.write(j, o, spec_hash="x")
        write_cpu_ms = (time.process_time() - c0) / n * 1e3
    for sync in ("NORMAL", "FULL"):
        ms = med([t for t, s in write_ms if s == sync])
        print(f"store write, WAL, {sync:<6} 1 tx {ms:7.2f} ms/row   "
              f"{100 * ms / per_job_ms:5.2f}% of a job")
    over_w = (med(sweep_w) - med(plain_w)) / n * 1e3
    over_c = (med(sweep_c) - med(plain_c)) / n * 1e3
    print(f"sweep, 1 worker, with the store {n / med(sweep_w):7.2f} jobs/s   overhead "
          f"{over_c:+6.2f} ms/job CPU ({100 * over_c / per_job_cpu_ms:+5.2f}% of a job), "
          f"{over_w:+6.1f} ms wall (noise included)")

    best: dict[int, dict] = {}
    for _ in range(args.repeat):
        for w in (1, 2):
            got = local(jobs, w)
            if w not in best or got["rate"] > best[w]["rate"]:
                best[w] = got
    for w in (1, 2):
        b = best[w]
        ratio = f"   x{b['rate'] / best[1]['rate']:.2f} of 1 worker" if w > 1 else ""
        print(f"local processes, {w} worker(s)    {b['rate']:7.2f} jobs/s   (start "
              f"{b['start_s']:4.1f} s; {b['cpu_ms']:.0f} ms CPU/job){ratio}")
    if args.no_dask:
        return
    try:
        d = dask_rates(jobs, outcomes[0], [1, 2])
    except ImportError:
        print("dask: not installed (pip install 'robosim-dsmt[dask]')")
        return
    d_over = (1e3 / d[1]["rate"] - per_job_ms)
    print(f"dask, 1 worker                  {d[1]['rate']:7.2f} jobs/s   overhead "
          f"{d_over:+6.2f} ms/job ({100 * d_over / per_job_ms:+5.2f}% of a job)")
    print(f"dask, 2 workers                 {d[2]['rate']:7.2f} jobs/s   "
          f"x{d[2]['rate'] / d[1]['rate']:.2f} of 1 worker")
    print(f"null tasks, one outcome each, its row written: {d['null_wall_ms']:.2f} ms/task wall; "
          f"CPU {d['null_cpu_ms']:.2f} ms in the coordinator, {d['sched_cpu_ms']:.2f} ms in the "
          "scheduler")
    # A sweep puts about DASK_TASK_S seconds of jobs in a task: the per-task costs are shared.
    k = max(1, min(runner.DASK_MAX_CHUNK, int(runner.DASK_TASK_S * 1e3 / per_job_cpu_ms)))
    coord = d["null_cpu_ms"] / k + write_cpu_ms
    sched = d["sched_cpu_ms"] / k
    need = 100 * 1e3 / per_job_cpu_ms
    print(f"-> with {k} jobs a task: {coord:.2f} ms coordinator CPU and {sched:.2f} ms scheduler "
          f"CPU per job; 100 workers on these jobs ({per_job_cpu_ms:.0f} ms CPU each) need "
          f"{need:.0f} jobs/s, {need * coord / 1e3:.0%} of the coordinator's core and "
          f"{need * sched / 1e3:.0%} of the scheduler's")


if __name__ == "__main__":
    main()
