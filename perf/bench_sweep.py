"""A sweep's throughput and overheads on the paper's eleven scenes (reactive controller): the
plain in-process loop, the store, local worker processes (1 and 2) and Dask (1 and 2 workers),
all in the same run, round after round (the machine is shared: compare ratios of one round, and
CPU seconds, not seconds across runs).

    python -m perf.bench_sweep [--seeds N] [--repeat R] [--short N] [--no-dask]

Each round measures, in this order:

1. the plain loop: ``execute_job(job)`` for every job in this process (warm: imports done and
   compiled kernels loaded before the first round), wall and CPU time;
2. the store alone: each of those outcomes written as a row (WAL, ``synchronous=NORMAL`` as the
   store opens it, and FULL for comparison, one transaction each);
3. ``run_sweep`` with one worker (this process) and the store;
4. local worker processes, 1 then 2 (:class:`runner.LocalPool`): the steady rate (from the
   N-th outcome to the last: the workers' start left out), and the whole wall time of a short
   sweep of the first ``--short`` jobs from a cold start (spawning the workers included);
5. Dask, 1 then 2 single-threaded workers, with Dask's default settings and with the lean
   settings of docs/scale.md (:data:`LEAN`). The scheduler and the workers are real processes
   started with ``python -m dask scheduler`` / ``dask worker`` (a nanny per worker), as a user
   starts them, so that the CPU time of each (psutil) is its own: the coordinator (this
   process), the scheduler, the nannies, and in the workers the tasks' thread apart from the
   other threads (the worker's event loop: heartbeats, ticks, the statistical profiler, the
   memory monitor). On fresh workers: their idle CPU per second; the short sweep, cold (each
   worker's first job imports robosim and loads its kernels); then every job, warm.

**The overhead per job** of a backend is its wall time per job in a sweep of every job, minus
the plain loop's of the same round, in percent of the plain loop's: for Dask from the first task
submitted to the last row written, on warm workers (the steady state: a sweep of thousands of
jobs is that). Medians over the rounds. On a 2-core machine the Dask path's four processes
(coordinator, scheduler, nanny, worker) share the cores, so the benchmark also prints their CPU
per job: what every process of the path spends beyond the job itself (the machine's whole
cost), and what the worker's own process spends beyond it (the part on the critical path when
the worker has a core to itself and the others run elsewhere: its event loop holds the GIL while
it runs). Last, the coordinator's and the scheduler's CPU per task, measured on null tasks,
give the estimate for 100 workers.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from robosim.argtypes import positive_int
from robosim.experiments import runner
from robosim.experiments.spec import sweep_from_dict
from robosim.experiments.store import Store

#: Dask settings for workers that run sweeps (docs/scale.md shows them as a config file): the
#: worker's statistical profiler samples the running task's stack every 10 ms in the worker's
#: event loop, holding the GIL the task needs; the event loops of the scheduler, the nanny and
#: the worker tick every 20 ms; the nanny and the worker read the worker's memory every 100 ms.
LEAN = {"DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": "False",
        "DASK_DISTRIBUTED__ADMIN__TICK__INTERVAL": "1s",
        "DASK_DISTRIBUTED__WORKER__MEMORY__MONITOR_INTERVAL": "1s"}
ROLES = ("coordinator", "scheduler", "nanny", "worker tasks", "worker other")
#: Every Dask setting measured: (workers, "default" or "lean").
DASK_CONFIGS = tuple((w, s) for s in ("default", "lean") for w in (1, 2))
#: The suite's smoke sizes (that it runs, not how fast): three jobs, one worker process, Dask
#: with one worker.
SMOKE = {"seeds": 1, "repeat": 1, "short": 2, "jobs": 3, "pools": (1,),
         "dask": ((1, "lean"),), "null_task_count": 20, "idle_s": 0.5}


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
    """A sweep of ``jobs`` on a fresh pool of ``workers`` processes: the steady rate (jobs/s),
    the whole wall time (s, spawning included) and the workers' mean CPU seconds per job."""
    t0 = time.perf_counter()
    times, cpu = [], []
    for o in runner.LocalPool(workers=workers).run(jobs):
        times.append(time.perf_counter())
        cpu.append(o.cpu_s)
    return {"rate": steady_rate(times, workers), "whole_s": times[-1] - t0,
            "cpu_ms": statistics.mean(cpu) * 1e3}


def _cpu_s(proc) -> float:
    t = proc.cpu_times()
    return t.user + t.system


class Cluster:
    """A Dask scheduler and ``workers`` single-threaded worker processes (one nanny each) on
    the loopback, started with the ``dask`` command line under the environment ``env``, and a
    client of it."""

    def __init__(self, workers: int, env: dict[str, str]) -> None:
        self.n, self.env = workers, dict(os.environ, **env)

    def __enter__(self) -> Cluster:
        import psutil
        from distributed import Client

        self.tmp = tempfile.TemporaryDirectory()
        sfile = Path(self.tmp.name) / "scheduler.json"
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": self.env}
        self.sched = subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host",
                                       "127.0.0.1", "--port", "0", "--no-dashboard",
                                       "--scheduler-file", str(sfile)], **quiet)
        t0 = time.monotonic()
        while True:  # the file is written whole once the scheduler listens
            try:
                address = json.loads(sfile.read_text())["address"]
                break
            except (OSError, ValueError, KeyError):
                if time.monotonic() - t0 > 60:
                    raise RuntimeError("the Dask scheduler did not start in 60 s") from None
                time.sleep(0.1)
        self.cli = subprocess.Popen([sys.executable, "-m", "dask", "worker", address,
                                     "--nworkers", str(self.n), "--nthreads", "1",
                                     "--no-dashboard"], **quiet)
        self.client = Client(address, set_as_default=False, timeout=60)
        self.client.wait_for_workers(self.n, timeout=120)
        self.procs = {"coordinator": [psutil.Process()],
                      "scheduler": [psutil.Process(self.sched.pid)],
                      "nanny": [psutil.Process(self.cli.pid)],  # the nannies' process
                      "worker": [psutil.Process(p) for p in self.client.run(os.getpid).values()]}
        return self

    def cpu(self) -> dict:
        """CPU seconds so far of each role; a worker's threads apart (its busiest: the tasks')."""
        out = {r: sum(_cpu_s(p) for p in self.procs[r])
               for r in ("coordinator", "scheduler", "nanny")}
        out["threads"] = [{t.id: t.user_time + t.system_time for t in p.threads()}
                          for p in self.procs["worker"]]
        return out

    @staticmethod
    def per_job(a: dict, b: dict, n: int) -> dict[str, float]:
        """Milliseconds of CPU per job of each role between the readings ``a`` and ``b``."""
        out = {r: (b[r] - a[r]) / n * 1e3 for r in ("coordinator", "scheduler", "nanny")}
        tasks = other = 0.0
        for ta, tb in zip(a["threads"], b["threads"], strict=True):
            d = sorted((tb[t] - ta.get(t, 0.0) for t in tb), reverse=True)
            tasks += d[0]
            other += sum(d[1:])
        out["worker tasks"], out["worker other"] = tasks / n * 1e3, other / n * 1e3
        return out

    def sweep(self, jobs) -> dict:
        """``jobs`` through :func:`runner.dask_outcomes`, each row written to an in-memory
        store (the store's file costs are measured apart): wall seconds, CPU ms/job by role."""
        a = self.cpu()
        t0 = time.perf_counter()
        by_key = {j.key: j for j in jobs}
        with Store(None) as store:
            for o in runner.dask_outcomes(jobs, self.client):
                store.write(by_key[o.key], o, spec_hash=None)
        wall = time.perf_counter() - t0
        return {"wall_s": wall, "cpu": self.per_job(a, self.cpu(), len(jobs))}

    def idle(self, seconds: float = 3.0) -> dict[str, float]:
        """CPU ms per second of the scheduler, the nannies and the workers with nothing to do
        (the workers' event loops: ticks, heartbeats, the profiler, the memory monitor)."""
        a = self.cpu()
        time.sleep(seconds)
        d = self.per_job(a, self.cpu(), 1)
        return {"scheduler": d["scheduler"] / seconds, "nanny": d["nanny"] / seconds,
                "worker": (d["worker tasks"] + d["worker other"]) / seconds}

    def __exit__(self, *exc) -> None:
        self.client.close()
        for p in (self.cli, self.sched):  # SIGTERM: the nannies stop their workers first
            p.terminate()
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(10)
        self.tmp.cleanup()


def null_task(outcome):
    return outcome


def null_tasks(cluster: Cluster, job, outcome, k: int = 300) -> dict[str, float]:
    """CPU ms per task of the coordinator and the scheduler, on ``k`` null tasks that return
    an outcome of a real job's size, submitted a window at a time and each written as a row,
    as a sweep does."""
    from distributed import as_completed

    client = cluster.client
    a = cluster.cpu()
    with Store(None) as store:
        ac = as_completed(loop=client.loop)
        futs = iter(range(k))
        for _ in range(16):
            ac.add(client.submit(null_task, outcome, key=f"null-{next(futs)}", pure=False))
        for i, fut in enumerate(ac):
            o = fut.result()
            fut.release()
            store.write(job, dataclasses.replace(o, key=f"{i:064d}"), spec_hash=None)
            nxt = next(futs, None)
            if nxt is not None:
                ac.add(client.submit(null_task, outcome, key=f"null-{nxt}", pure=False))
    return Cluster.per_job(a, cluster.cpu(), k)


def collect(jobs, short, dask_cfgs, repeat: int, *, pools: tuple[int, ...] = (1, 2),
            null_k: int = 300, idle_s: float = 3.0, progress: bool = True) -> list[dict]:
    """``repeat`` rounds of the measurements of the module's docstring on ``jobs`` (the short
    sweep: ``short``), local pools of each of ``pools`` workers, Dask in each of
    ``dask_cfgs`` ((workers, "default" or "lean")),
    ``null_k`` null tasks in the first round, each fresh cluster left idle ``idle_s`` seconds:
    each round's raw figures."""
    n = len(jobs)
    for j in jobs[:2]:
        runner.execute_job(j)  # warm-up: imports, compiled kernels, the source commit
    rounds: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeat):
            got: dict = {}
            t0, c0 = time.perf_counter(), time.process_time()
            outcomes = [runner.execute_job(j) for j in jobs]
            got["plain"] = {"wall_s": time.perf_counter() - t0,
                            "cpu_ms": (time.process_time() - c0) / n * 1e3}
            t0 = time.perf_counter()
            outcomes_short = [runner.execute_job(j) for j in short]
            got["plain"]["short_s"] = time.perf_counter() - t0
            del outcomes_short
            for sync in ("NORMAL", "FULL"):
                with Store(Path(tmp) / f"w{r}{sync}.db") as store:
                    store.conn.execute(f"PRAGMA synchronous = {sync}")
                    t0, c0 = time.perf_counter(), time.process_time()
                    for j, o in zip(jobs, outcomes, strict=True):
                        store.write(j, o, spec_hash="x")
                    got[f"write {sync}"] = ((time.perf_counter() - t0) / n * 1e3,
                                            (time.process_time() - c0) / n * 1e3)
            with Store(Path(tmp) / f"s{r}.db") as store:
                t0 = time.perf_counter()
                runner.run_sweep(jobs, store, progress=False)
                got["sweep"] = {"wall_s": time.perf_counter() - t0}
            for w in pools:
                got[f"local {w}"] = local(jobs, w)
                got[f"local {w}"]["short_s"] = local(short, w)["whole_s"]
            for w, setting in dask_cfgs:
                with Cluster(w, LEAN if setting == "lean" else {}) as c:
                    idle = c.idle(idle_s)
                    cold = c.sweep(short)
                    warm = c.sweep(jobs)
                    got[f"dask {w} {setting}"] = {"idle": idle, "short_s": cold["wall_s"],
                                                  "wall_s": warm["wall_s"], "cpu": warm["cpu"]}
                    if w == 1 and r == 0:
                        got[f"null {setting}"] = null_tasks(c, jobs[0], outcomes[0], null_k)
            got["load"] = os.getloadavg()[0]
            rounds.append(got)
            if progress:
                print(f"round {r + 1}: plain {n / got['plain']['wall_s']:.2f} jobs/s, load "
                      f"{got['load']:.1f}", flush=True)
    return rounds


def summarize(rounds: list[dict], n: int, dask_cfgs, pools: tuple[int, ...] = (1, 2)) -> dict:
    """The suite's figures and ratios of ``rounds`` (medians over the rounds): the plain
    loop's rate, the store's write, each backend's rate, overhead per job and short sweep."""
    med = statistics.median
    figures: dict[str, float] = {}
    ratios: dict[str, float] = {}
    plain_s = med(r["plain"]["wall_s"] for r in rounds)
    figures["plain loop: jobs/s"] = n / plain_s
    figures["plain loop: CPU ms/job"] = med(r["plain"]["cpu_ms"] for r in rounds)
    figures["plain loop, short sweep: s"] = med(r["plain"]["short_s"] for r in rounds)
    for sync in ("NORMAL", "FULL"):
        w = med(r[f"write {sync}"][0] for r in rounds)
        figures[f"store write, WAL, {sync}: ms/row"] = w
        ratios[f"store write, WAL, {sync} / a plain job"] = w / (plain_s / n * 1e3)
    ratios["sweep, 1 worker, the store / plain loop"] = med(
        r["sweep"]["wall_s"] / r["plain"]["wall_s"] for r in rounds)
    for w in pools:
        name = f"local {w}"
        rates = [r[name]["rate"] for r in rounds if math.isfinite(r[name]["rate"])]
        if rates:  # a steady rate needs more jobs than workers
            figures[f"{name} (steady): jobs/s"] = med(rates)
            ratios[f"{name} (steady) / plain loop"] = med(
                r[name]["rate"] * r["plain"]["wall_s"] / n for r in rounds
                if math.isfinite(r[name]["rate"]))
        figures[f"{name}, short sweep: s"] = med(r[name]["short_s"] for r in rounds)
        ratios[f"{name}, short sweep / plain"] = med(
            r[name]["short_s"] / r["plain"]["short_s"] for r in rounds)
    for w, setting in dask_cfgs:
        name = f"dask {w} {setting}"
        figures[f"{name}: jobs/s"] = med(n / r[name]["wall_s"] for r in rounds)
        ratios[f"{name} / plain loop, wall per job"] = med(
            r[name]["wall_s"] / r["plain"]["wall_s"] for r in rounds)
        figures[f"{name}, short sweep: s"] = med(r[name]["short_s"] for r in rounds)
        figures[f"{name}, every process: CPU ms/job"] = med(
            sum(r[name]["cpu"].values()) for r in rounds)
        ratios[f"{name}, every process's CPU / plain CPU"] = med(
            sum(r[name]["cpu"].values()) / r["plain"]["cpu_ms"] for r in rounds)
    return {"figures": figures, "ratios": ratios}


def measure(*, seeds: int = 5, repeat: int = 3, short: int = 22, jobs: int | None = None,
            pools: tuple[int, ...] = (1, 2), dask: tuple[tuple[int, str], ...] = DASK_CONFIGS,
            null_task_count: int = 300, idle_s: float = 3.0, progress: bool = False) -> dict:
    """The paper's eleven scenes x ``seeds`` seeds (the first ``jobs`` of them when given),
    ``repeat`` rounds, the short sweep's first ``short`` jobs, local pools of each of
    ``pools`` workers, Dask in each of ``dask`` ((workers, "default" or "lean"); none when
    distributed is not installed), ``null_task_count`` null tasks, ``idle_s`` seconds idle:
    the medians of :func:`summarize`."""
    all_jobs = paper_jobs(seeds)[:jobs]
    cfgs = list(dask)
    note = None
    if cfgs:
        try:
            import distributed  # noqa: F401
        except ImportError:
            cfgs, note = [], "Dask skipped: distributed is not installed"
    rounds = collect(all_jobs, all_jobs[:short], cfgs, repeat, pools=pools,
                     null_k=null_task_count, idle_s=idle_s, progress=progress)
    res = summarize(rounds, len(all_jobs), cfgs, pools)
    res["info"] = {"jobs": len(all_jobs), "short": len(all_jobs[:short]), "repeat": repeat,
                   "pools": list(pools), "dask": [list(c) for c in cfgs],
                   "clock": "wall (CPU where named)",
                   "load_after_each_round": [r["load"] for r in rounds]}
    if note:
        res["info"]["dask_note"] = note
    return res


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=positive_int, default=5, help="seeds per scene (default 5)")
    ap.add_argument("--repeat", type=positive_int, default=3, help="rounds (default 3); medians")
    ap.add_argument("--short", type=positive_int, default=22,
                    help="jobs of the short sweep, from a cold start (default 22)")
    ap.add_argument("--no-dask", action="store_true", help="skip the Dask measurements")
    args = ap.parse_args(argv)
    jobs = paper_jobs(args.seeds)
    n, short = len(jobs), jobs[:args.short]
    print(f"{n} jobs: the 11 paper scenes x {args.seeds} seeds, reactive; short sweep "
          f"{len(short)} jobs; {os.cpu_count()} cores; load average at the start "
          f"{os.getloadavg()[0]:.1f} (shared: compare within a round)", flush=True)
    dask_cfgs = [] if args.no_dask else list(DASK_CONFIGS)
    rounds = collect(jobs, short, dask_cfgs, args.repeat)
    report(rounds, jobs, short, dask_cfgs)


def report(rounds: list[dict], jobs, short, dask_cfgs) -> None:
    n = len(jobs)
    med = statistics.median

    def over(name: str) -> float:  # wall overhead per job, % of the plain loop's, median
        return med(100 * (r[name]["wall_s"] / r["plain"]["wall_s"] - 1) for r in rounds)

    plain_ms = med(r["plain"]["wall_s"] for r in rounds) / n * 1e3
    plain_cpu = med(r["plain"]["cpu_ms"] for r in rounds)
    loads = ", ".join(f"{r['load']:.1f}" for r in rounds)
    print(f"\nload average after each round: {loads}")
    print(f"plain loop in this process   {1e3 / plain_ms:6.2f} jobs/s  {plain_ms:6.1f} ms/job "
          f"wall, {plain_cpu:.1f} ms CPU")
    for sync in ("NORMAL", "FULL"):
        w, c = (med(r[f"write {sync}"][i] for r in rounds) for i in (0, 1))
        print(f"store write, WAL, {sync:<6}     {w:6.2f} ms/row wall ({c:.2f} ms CPU), "
              f"{100 * w / plain_ms:.2f}% of a job")
    print(f"sweep, 1 worker, the store   overhead {over('sweep'):+5.1f}% of a job (wall)")
    print(f"\n{'backend':<20} {'jobs/s':>7} {'overhead':>9} {'x1 worker':>9}   short sweep "
          f"of {len(short)}: wall, x plain")
    for w in (1, 2):
        name = f"local {w}"
        rate = med(r[name]["rate"] for r in rounds)
        ratio = med(r[name]["rate"] / r["local 1"]["rate"] for r in rounds)
        sh = med(r[name]["short_s"] / r["plain"]["short_s"] for r in rounds)
        # The steady rate leaves the workers' start out; its overhead is against the plain rate.
        ov = med(100 * (n / r["plain"]["wall_s"] / r[name]["rate"] - 1) for r in rounds)
        print(f"{name + ' (steady)':<20} {rate:7.2f} {ov:+8.1f}% {ratio:9.2f}   "
              f"{med(r[name]['short_s'] for r in rounds):5.1f} s  x{sh:.2f}")
    for w, setting in dask_cfgs:
        name = f"dask {w} {setting}"
        rate = med(n / r[name]["wall_s"] for r in rounds)
        ratio = med(r["dask 1 " + setting]["wall_s"] / r[name]["wall_s"] for r in rounds)
        sh = med(r[name]["short_s"] / r["plain"]["short_s"] for r in rounds)
        print(f"{name:<20} {rate:7.2f} {over(name):+8.1f}% {ratio:9.2f}   "
              f"{med(r[name]['short_s'] for r in rounds):5.1f} s  x{sh:.2f}")
    if not dask_cfgs:
        return
    print("\nDask, CPU ms per job by process (warm sweep of every job; medians), and idle "
          "CPU ms/s of a fresh cluster")
    print(f"{'':<16}" + "".join(f"{r:>14}" for r in ROLES) + f"{'all - plain':>13}"
          f"{'worker - plain':>16}")
    for w, setting in dask_cfgs:
        name = f"dask {w} {setting}"
        cpu = {k: med(r[name]["cpu"][k] for r in rounds) for k in ROLES}
        extra = med(sum(r[name]["cpu"].values()) - r["plain"]["cpu_ms"] for r in rounds)
        wextra = med(r[name]["cpu"]["worker tasks"] + r[name]["cpu"]["worker other"]
                     - r["plain"]["cpu_ms"] for r in rounds)
        print(f"{name:<16}" + "".join(f"{cpu[k]:14.2f}" for k in ROLES)
              + f"{extra:+9.1f} ({100 * extra / plain_cpu:+.0f}%)"
              + f"{wextra:+8.1f} ({100 * wextra / plain_cpu:+.0f}%)")
        idle = {k: med(r[name]["idle"][k] for r in rounds) for k in ("scheduler", "nanny",
                                                                       "worker")}
        print(f"{'  idle, ms/s':<16}{'':>14}" + "".join(f"{v:14.1f}" for v in idle.values())
              + "  (the workers' threads together)")
    for setting in ("default", "lean"):
        nt = rounds[0].get(f"null {setting}")
        if nt is None:
            continue
        # Tasks sized by the jobs' CPU time: their wall time on a core of their own.
        k = runner.dask_chunk_size(plain_cpu / 1e3, 10**6, 100)
        write = med(r["write NORMAL"][1] for r in rounds)
        coord = nt["coordinator"] / k + write
        sched = nt["scheduler"] / k
        need = 100 * 1e3 / plain_cpu
        print(f"\nnull tasks ({setting}), an outcome back and its row written, CPU ms per task: "
              f"coordinator {nt['coordinator']:.2f}, scheduler {nt['scheduler']:.2f}, worker "
              f"{nt['worker tasks'] + nt['worker other']:.2f}")
        print(f"-> {k} jobs a task ({runner.DASK_TASK_S:g} s): {coord:.2f} ms coordinator CPU "
              f"and {sched:.2f} ms scheduler CPU per job; 100 workers on these jobs "
              f"({plain_cpu:.0f} ms CPU each) finish {need:.0f} jobs/s: {need * coord / 1e3:.0%} "
              f"of the coordinator's core, {need * sched / 1e3:.0%} of the scheduler's")


if __name__ == "__main__":
    main()
