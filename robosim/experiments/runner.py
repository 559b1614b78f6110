"""The engine of every command that runs many jobs (``sweep``, ``bench``, ``compare``): in this
process, in local worker processes, or on a Dask cluster (:class:`EngineOptions` says which),
each outcome written to the store as it arrives (:func:`run_sweep`) or gathered in the jobs'
order (:func:`run_in_order`, no store).

:func:`execute_job` runs one job anywhere (a worker process, a Dask worker) and never raises for
the job's own failure: an exception becomes a ``failed`` outcome with its error. The backends:

- one worker: the jobs run in this process, one after another;
- ``N`` local workers (:class:`LocalPool`): ``N`` spawned processes, each given one job at a
  time over a pipe, so that at most ``N`` jobs are in flight. A worker that dies (killed, out of
  memory, a crash in compiled code) is replaced and its job given again; a job in flight at two
  deaths is recorded as failed, so that a job that kills its worker cannot stop the sweep;
- Dask (:func:`dask_outcomes`): the jobs go to a ``dask.distributed`` scheduler, a bounded number
  of tasks at a time, each task a few jobs once their duration is known (:data:`DASK_TASK_S`,
  smaller as the sweep ends: :func:`dask_chunk_size`);
  Dask itself reruns a task whose worker died (up to its ``allowed-failures``).

Only this process writes the store, one transaction per outcome (:mod:`.store`): a row is either
written whole or not at all, whatever kills what.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import functools
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robosim.errors import UsageError
from robosim.experiments.base import FAILED, OK, JobOutcome, SweepJob
from robosim.signals import Terminated, exit_status, shielded_children

#: A job in flight when its worker process died this many times is recorded as failed.
MAX_WORKER_DEATHS = 2


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")


@functools.lru_cache(maxsize=1)
def code_version() -> tuple[str, str | None]:
    """robosim's version and the git commit of its source (``-dirty`` appended when the work
    tree has uncommitted changes to tracked files), or ``None`` outside a git checkout."""
    import robosim

    here = Path(__file__).resolve().parents[1]
    commit: str | None = None
    try:
        done = subprocess.run(["git", "-C", str(here), "describe", "--always", "--dirty",
                               "--abbrev=40", "--match=NO-TAG-MATCHES"], capture_output=True,
                              text=True, timeout=10)
        if done.returncode == 0 and done.stdout.strip():
            commit = done.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = None
    return str(robosim.__version__), commit


def _map_metrics(world, sim) -> dict[str, Any]:
    """The map metrics of a finished run's (world, simulation): its grid against the ground
    truth (docs/maps.md); in a world with movers, those on the walls alone and the changing
    world's (:func:`robosim.sim.evaluation.world_map_metrics`, docs/dynamic.md)."""
    from robosim.world.truth import grid_truth

    truth = grid_truth(world, sim.grid)
    if world.movers:
        from robosim.sim.evaluation import world_map_metrics

        return dict(world_map_metrics(world, sim.grid, sim.time_s, truth))
    from robosim.evidence.metrics import grid_metrics

    return dict(grid_metrics(sim.grid, truth))


def _json_number(v: Any) -> Any:
    # NaN and inf have no JSON and no SQL value: a rate with an empty denominator is null.
    return None if isinstance(v, float) and not math.isfinite(v) else v


def _evaluated(job: SweepJob, world) -> dict[str, Any]:
    """Run ``world`` as ``job.evaluation`` says (:class:`~.base.MapEvaluation`): a picklable
    dict of ``label``, ``rule``, ``seed`` (the job's parameters), ``summary``, ``final``,
    ``series`` and, if asked, the final ``masses`` and the ``truth`` with the grid's place."""
    from robosim.sim.evaluation import evaluate, evaluate_replay

    how = job.evaluation
    assert how is not None
    if how.replay is not None:
        from robosim.sim.trace import Trace

        ev = evaluate_replay(Trace.load(how.replay), world, every=how.every)
    else:
        last: dict[str, Any] = {}
        ev = evaluate(world, every=how.every, hooks=[lambda s: last.__setitem__("sim", s)])
        if world.movers and "sim" in last:  # the walls' and the changing world's metrics
            ev.final = _map_metrics(world, last["sim"])
    out = {"label": job.params["world"], "rule": job.params["rule"], "seed": job.params["seed"],
           "summary": ev.summary, "final": ev.final, "series": ev.series}
    if how.keep_maps:
        out.update(masses=ev.masses, truth=ev.truth, x_min_m=ev.x_min_m, y_min_m=ev.y_min_m,
                   cell_size_m=ev.cell_size_m)
    return out


def run_result(job: SweepJob) -> dict[str, Any]:
    """Run ``job`` in this process: its result dict (every key of ``robosim run --json``,
    the source's extra keys and what its ``finish`` adds, the map metrics if asked), or, for a
    job with an ``evaluation``, the evaluation's (:func:`_evaluated`). Raises whatever the run
    raises."""
    from robosim.sim.simulation import run
    from robosim.world.loading import world_from_dict

    world = world_from_dict(job.world_dict(), source=str(job.params.get("world", "<job>")),
                            base_dir=None if job.base_dir is None else Path(job.base_dir))
    if job.evaluation is not None:
        return _evaluated(job, world)
    last: dict[str, Any] = {}
    if job.map_metrics:
        # The mean conflict metric needs the grid to record its conflict.
        result = run(world, on_step=lambda s: last.__setitem__("sim", s), track_conflict=True)
    else:
        result = run(world)
    row = result.summary()
    row["world_file"] = job.world_file
    row.update(dict(job.extra))
    if job.finish is not None:
        job.finish(row)
    if "sim" in last:
        row.update({k: _json_number(v) for k, v in _map_metrics(world, last["sim"]).items()})
    return {k: _json_number(v) for k, v in row.items()}


def execute_job(job: SweepJob) -> JobOutcome:
    """Run ``job`` and say how it went; an exception of the job is a ``failed`` outcome, never
    raised (a ``KeyboardInterrupt`` or ``SystemExit`` is). Module-level: worker processes and
    Dask workers import it."""
    version, commit = code_version()
    started, t0, c0 = _now(), time.perf_counter(), time.process_time()
    status, result, error, tb = OK, {}, None, None
    try:
        result = run_result(job)
    except Exception as exc:  # noqa: BLE001 - the job's failure is data, not the sweep's
        status, error = FAILED, f"{type(exc).__name__}: {exc}"
        tb = traceback.format_exc()
    return JobOutcome(key=job.key, index=job.index, status=status, result=result, error=error,
                      traceback=tb, worker=f"{socket.gethostname()}:{os.getpid()}",
                      started_at=started, finished_at=_now(),
                      wall_s=round(time.perf_counter() - t0, 6),
                      cpu_s=round(time.process_time() - c0, 6), robosim_version=version,
                      source_commit=commit)


def _lost(job: SweepJob, what: str) -> JobOutcome:
    version, commit = code_version()
    now = _now()
    return JobOutcome(key=job.key, index=job.index, status=FAILED, result={}, error=what,
                      worker="", started_at=now, finished_at=now, robosim_version=version,
                      source_commit=commit)


# --- local processes ------------------------------------------------------------------------


def _worker_main(conn) -> None:
    """A worker process: run each job received, send back its outcome; stop on ``None`` or
    when the coordinator has gone (the pipe closed)."""
    # Ctrl-C on a terminal reaches the whole process group; the coordinator decides what stops.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        try:
            conn.send(execute_job(job))
        except (BrokenPipeError, OSError):
            return


@dataclass
class _Worker:
    process: Any
    conn: Any
    job: SweepJob | None = None


class LocalPool:
    """``workers`` spawned processes (clean: no inherited compiled state, the same on every
    platform), each running one job at a time. :meth:`run` yields outcomes as they complete."""

    def __init__(self, *, workers: int) -> None:
        import multiprocessing

        self.ctx = multiprocessing.get_context("spawn")
        self.n = workers
        self.workers: list[_Worker] = []
        self.deaths: dict[str, int] = {}

    def _start(self) -> _Worker:
        parent, child = self.ctx.Pipe(duplex=True)
        p = self.ctx.Process(target=_worker_main, args=(child,), daemon=True,
                             name="robosim-sweep-worker")
        with shielded_children():  # Ctrl-C and hang-up are for the coordinator alone
            from multiprocessing import resource_tracker

            resource_tracker.ensure_running()
            p.start()
        child.close()
        w = _Worker(p, parent)
        self.workers.append(w)
        return w

    def run(self, jobs: Iterable[SweepJob]) -> Iterator[JobOutcome]:
        from multiprocessing.connection import wait

        todo = deque(jobs)
        try:
            for _ in range(min(self.n, len(todo))):
                self._start()
            for w in self.workers:
                self._give(w, todo)
            while any(w.job is not None for w in self.workers):
                busy = {w.conn: w for w in self.workers if w.job is not None}
                sentinels = {w.process.sentinel: w for w in busy.values()}
                for ready in wait([*busy, *sentinels]):
                    w = busy.get(ready) or sentinels[ready]
                    if w.job is None:
                        continue  # its result and its death in one wake-up
                    outcome = self._receive(w)
                    if outcome is not None:
                        yield outcome
                        self._give(w, todo)
                        continue
                    # The worker died with a job: give the job again, or record it failed.
                    job, w.job = w.job, None
                    code = w.process.exitcode
                    self._drop(w)
                    n = self.deaths[job.key] = self.deaths.get(job.key, 0) + 1
                    if n >= MAX_WORKER_DEATHS:
                        yield _lost(job, f"WorkerDied: the worker process died while running "
                                         f"this job {n} times (last exit status {code})")
                    else:
                        todo.appendleft(job)
                    if todo:
                        self._give(self._start(), todo)
        finally:
            self.close()

    def _give(self, w: _Worker, todo: deque) -> None:
        w.job = None
        if todo:
            job = todo.popleft()
            try:
                w.conn.send(job)
                w.job = job
            except (BrokenPipeError, OSError):
                todo.appendleft(job)  # dead already: its sentinel fires, none is lost

    def _receive(self, w: _Worker) -> JobOutcome | None:
        try:
            if w.conn.poll():
                return w.conn.recv()
        except (EOFError, OSError):
            return None
        return None

    def _drop(self, w: _Worker) -> None:
        with contextlib.suppress(OSError):
            w.conn.close()
        w.process.join(timeout=1)
        self.workers.remove(w)

    def close(self) -> None:
        """Stop the workers now: a job in flight is lost (it has no row, so it runs again on
        the next run of the sweep)."""
        for w in self.workers:
            with contextlib.suppress(OSError):
                w.conn.close()
            if w.process.is_alive():
                w.process.terminate()
        for w in self.workers:
            w.process.join(timeout=5)
            if w.process.is_alive():
                w.process.kill()
                w.process.join(timeout=5)
        self.workers.clear()


def local_outcomes(jobs: Sequence[SweepJob], *, workers: int) -> Iterator[JobOutcome]:
    """Each job's outcome as it completes: in this process with one worker, else in a
    :class:`LocalPool` of ``workers`` processes (never more than the jobs)."""
    if workers <= 1 or len(jobs) <= 1:
        for job in jobs:
            yield execute_job(job)
        return
    yield from LocalPool(workers=min(capped_workers(workers), len(jobs))).run(jobs)


def usable_cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def capped_workers(workers: int) -> int:
    """``workers``, at most :func:`usable_cores`, saying so on stderr when it caps: the jobs
    are CPU-bound, so workers beyond the cores finish no sooner, and each holds its own
    memory (a world, a grid, the compiled kernels)."""
    cores = usable_cores()
    if workers <= cores:
        return workers
    print(f"robosim: note: --workers {workers} capped at {cores}, the cores this process may "
          "use (more workers than cores finish no sooner and each takes its own memory)",
          file=sys.stderr)
    return cores


# --- Dask -----------------------------------------------------------------------------------


def connect_dask(address: str, *, timeout_s: float = 10.0):
    """A ``dask.distributed`` client of the scheduler at ``address``; ``UsageError`` when Dask
    is not installed or the scheduler cannot be reached (before any job runs)."""
    try:
        from distributed import Client
    except ImportError:
        raise UsageError("--scheduler needs Dask: pip install 'robosim-dsmt[dask]'") from None
    _probe_scheduler(address, timeout_s=timeout_s)
    try:
        return Client(address, timeout=timeout_s, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise UsageError(f"--scheduler {address[:80]}: cannot reach the Dask scheduler: "
                         f"{exc}") from None


def check_scheduler(engine: EngineOptions, *, timeout_s: float = 10.0) -> None:
    """Before a store is made: ``engine``'s scheduler, if any, reachable (Dask installed, its
    host and port accepting a connection), so that a refused address leaves no new store
    behind. ``UsageError`` otherwise."""
    if not engine.scheduler:
        return
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise UsageError("--scheduler needs Dask: pip install 'robosim-dsmt[dask]'") from None
    _probe_scheduler(engine.scheduler, timeout_s=timeout_s)


def _probe_scheduler(address: str, *, timeout_s: float) -> None:
    """``UsageError`` unless ``address`` is a scheduler address whose host and port accept a
    connection, checked before any ``Client`` is made: a client that fails to start is left to
    Dask's finaliser, which prints a traceback seconds after robosim's message."""
    from distributed.comm import parse_address, parse_host_port

    shown = address[:80]
    scheme, rest = parse_address(address) if "://" in address else ("tcp", address)
    if scheme == "inproc":
        raise UsageError(f"--scheduler {shown}: an inproc:// address names a scheduler inside "
                         "this process, and robosim starts none; give tcp://HOST:PORT")
    if scheme not in ("tcp", "tls", "ws", "wss"):
        return  # another transport (ucx): Dask's client says what it makes of it
    try:
        host, port = parse_host_port(rest)
        if port is None:
            raise ValueError("no port")
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except (ValueError, TypeError):
        raise UsageError(f"--scheduler {shown}: not a scheduler address (no HOST:PORT); "
                         "expected tcp://HOST:PORT") from None
    except OSError as exc:
        raise UsageError(f"--scheduler {shown}: cannot reach the Dask scheduler: "
                         f"{exc.strerror or exc}") from None


def execute_jobs(jobs: Sequence[SweepJob]) -> list[JobOutcome]:
    """:func:`execute_job` for each of ``jobs``, in order: one Dask task of several jobs."""
    return [execute_job(j) for j in jobs]


#: A Dask task holds jobs for about this many seconds (of the jobs' own wall time so far).
#: Every task costs the scheduler, the coordinator and the worker's event loop a few
#: milliseconds of CPU whatever it holds (perf/bench_sweep.py measures them per process); jobs
#: of a tenth of a second one to a task would make them the bottleneck long before 100 workers.
DASK_TASK_S = 2.0
#: The most jobs in one Dask task (a worker's death reruns them all).
DASK_MAX_CHUNK = 32
#: Task sizes follow the median wall time of this many of the latest jobs: a cold worker's
#: first job (imports, compiled kernels loaded: a second or more) does not shrink the tasks
#: after it, as a mean over all jobs would.
DASK_RECENT_JOBS = 64


def dask_chunk_size(job_s: float | None, todo: int, threads: int, *,
                    task_s: float = DASK_TASK_S) -> int:
    """How many jobs the next Dask task holds: as many as take about ``task_s`` seconds at
    ``job_s`` seconds a job (``None``: not known yet, one job), never more than
    :data:`DASK_MAX_CHUNK`, and never more than ``todo / (2 * threads)`` (rounded up) of the
    ``todo`` jobs not yet submitted. The last bound is guided self-scheduling: the tasks
    shrink as the sweep ends, so that no worker runs a long last task while the others have
    nothing left (with 2 workers and 22 jobs of 0.1 s, one task of 20 would leave one worker
    alone for 2 s at the end)."""
    if job_s is None or todo <= 0:
        return 1
    by_time = int(task_s / job_s) if job_s > 0 else DASK_MAX_CHUNK
    by_tail = -(-todo // (2 * max(1, threads)))
    return max(1, min(DASK_MAX_CHUNK, by_time, by_tail))


def dask_outcomes(jobs: Sequence[SweepJob], client, *, in_flight: int | None = None,
                  task_s: float = DASK_TASK_S) -> Iterator[JobOutcome]:
    """Each job's outcome as its task completes on the cluster of ``client``.

    Until a job's duration is known, two single-job tasks per worker thread are submitted
    (every worker busy, one task queued behind it); from the first outcome on, the window is
    filled up to ``in_flight`` tasks (default: two per worker thread, at least 16), each of
    :func:`dask_chunk_size` jobs by the median wall time of the latest jobs. The scheduler
    thus holds a window of the sweep, not all of it, and a short sweep is not all single-job
    tasks. A task's key is a hash of its jobs' keys: the same chunk of the same sweep is one
    task, so a second coordinator started with the same sweep attaches to the first one's
    single-job tasks (later chunks depend on measured durations and may differ: the store
    then keeps the first ``ok`` row). Dask reruns a task whose worker died (its
    ``allowed-failures`` times); after that, its jobs are recorded as failed."""
    import hashlib
    import statistics

    from distributed import as_completed

    threads = max(1, sum(client.nthreads().values()))
    if in_flight is None:
        in_flight = max(16, 2 * threads)
    probes = min(in_flight, 2 * threads)
    todo = deque(jobs)
    pending: dict[str, list[SweepJob]] = {}
    ac = as_completed(loop=client.loop)  # not the default client: set_as_default=False
    recent: deque[float] = deque(maxlen=DASK_RECENT_JOBS)

    def submit() -> None:
        job_s = statistics.median(recent) if recent else None
        n = dask_chunk_size(job_s, len(todo), threads, task_s=task_s)
        chunk = [todo.popleft() for _ in range(min(n, len(todo)))]
        digest = hashlib.sha256("".join(j.key for j in chunk).encode()).hexdigest()
        fut = client.submit(execute_jobs, chunk, key=f"robosim-jobs-{digest}", pure=False)
        pending[fut.key] = chunk
        ac.add(fut)

    try:
        while todo and len(pending) < probes:
            submit()
        for fut in ac:
            chunk = pending.pop(fut.key)
            try:
                outcomes = fut.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker and the like: jobs failed
                outcomes = [_lost(j, f"{type(exc).__name__}: {exc}") for j in chunk]
            fut.release()
            for o in outcomes:
                if o.status == OK:  # a lost job's zero seconds say nothing of the others
                    recent.append(o.wall_s)
                yield o
            while todo and len(pending) < (in_flight if recent else probes):
                submit()
    finally:
        for fut in list(getattr(ac, "futures", ())):
            with contextlib.suppress(Exception):
                fut.cancel()


# --- the engine: where jobs run -------------------------------------------------------------


@dataclass(frozen=True)
class EngineOptions:
    """Where a command's jobs run and what is kept of them: ``workers`` local processes (1:
    in this process) or the Dask scheduler at ``scheduler`` (``tcp://HOST:8786``); ``store``:
    the SQLite results store (``None``: an in-memory one, nothing kept); ``retry_failed``: run
    again the jobs the store holds as failed. ``UsageError`` for both ``workers`` > 1 and a
    scheduler (the cluster has its own workers)."""

    workers: int = 1
    scheduler: str | None = None
    store: Path | None = None
    retry_failed: bool = False

    def __post_init__(self) -> None:
        if self.scheduler is not None and not self.scheduler.strip():
            raise UsageError("--scheduler: an empty address; give tcp://HOST:PORT, or leave "
                             "the option out to run here")
        if self.scheduler and self.workers > 1:
            raise UsageError("--workers and --scheduler: give one (the cluster has its own "
                             "workers)")

    def where(self) -> str:
        """Where the jobs run, for messages."""
        return (f"Dask at {self.scheduler}" if self.scheduler
                else f"{self.workers} local worker(s)")


#: One worker, in this process, nothing kept: the engine of a command given no options.
IN_PROCESS = EngineOptions()


@contextlib.contextmanager
def engine_client(engine: EngineOptions) -> Iterator[Any]:
    """The Dask client of ``engine.scheduler`` within the block (closed after), or ``None`` for
    local workers; ``UsageError`` when the scheduler cannot be reached, before any job runs."""
    client = connect_dask(engine.scheduler) if engine.scheduler else None
    try:
        yield client
    finally:
        if client is not None:
            client.close()


def job_outcomes(jobs: Sequence[SweepJob], *, workers: int = 1,
                 client=None) -> Iterator[JobOutcome]:
    """Each job's outcome as it completes: on the Dask cluster of ``client`` if given
    (:func:`dask_outcomes`), else on ``workers`` local processes (:func:`local_outcomes`).
    The one pool of every command that runs jobs; closing the iterator stops its workers."""
    if client is not None:
        return dask_outcomes(jobs, client)
    return local_outcomes(jobs, workers=workers)


def run_in_order(jobs: Sequence[SweepJob], engine: EngineOptions, *, label: str,
                 progress: bool) -> list[JobOutcome]:
    """Run every job of ``jobs`` as ``engine`` says, keeping nothing (no store): the outcomes
    in the order of ``jobs``, whatever order they completed in, so that the same jobs give the
    same list on 1 or N workers. An interrupt stops the workers and propagates."""
    if len({j.index for j in jobs}) != len(jobs) or len({j.key for j in jobs}) != len(jobs):
        raise ValueError("run_in_order: each job needs an index and a key of its own")
    by_index: dict[int, JobOutcome] = {}
    bar = Progress(label, total=len(jobs), done=0, enabled=progress, unit="run")
    with engine_client(engine) as client:
        outcomes = job_outcomes(jobs, workers=engine.workers, client=client)
        try:
            for outcome in outcomes:
                by_index[outcome.index] = outcome
                bar.update(outcome)
        finally:
            outcomes.close()  # stops the workers now, on an interrupt too
            bar.close()
    return [by_index[j.index] for j in jobs]


# --- the sweep ------------------------------------------------------------------------------


class Progress:
    """Progress on a terminal (stderr): a tqdm bar with done / total, rate, ETA and failures;
    nothing elsewhere (or when not ``enabled``)."""

    def __init__(self, label: str, *, total: int, done: int, enabled: bool,
                 unit: str = "job") -> None:
        self.bar = None
        self.failed = 0
        if enabled and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, desc=label, unit=unit, file=sys.stderr,
                            leave=False, dynamic_ncols=True)
            self.bar.set_postfix(failed=0)

    def update(self, outcome: JobOutcome) -> None:
        if outcome.status == FAILED:
            self.failed += 1
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(failed=self.failed)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def outcome_line(job: SweepJob, outcome: JobOutcome) -> str:
    """The ``--json`` line of a finished job: its result keys, then ``job_key``, ``status``,
    ``error`` and ``params``."""
    return json.dumps({**outcome.result, "job_key": outcome.key, "status": outcome.status,
                       "error": outcome.error, "params": job.params})


@dataclass
class SweepCounts:
    """What a sweep did: ``total`` jobs, ``skipped`` (a row already), ``ran``, ``failed`` of
    those, and ``failed_kept`` (failed rows left as they were, without ``--retry-failed``)."""

    total: int = 0
    skipped: int = 0
    ran: int = 0
    failed: int = 0
    failed_kept: int = 0


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`KeyboardInterrupt` (a
    :class:`robosim.signals.Terminated` saying so). The command line's guard handles SIGHUP
    the same way (:func:`robosim.signals.handle_termination`)."""
    def handler(signum, frame) -> None:
        raise Terminated(signal.SIGTERM)

    try:
        old = signal.signal(signal.SIGTERM, handler)
    except ValueError:  # not the main thread: leave the signal alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def is_sigterm(exc: BaseException) -> bool:
    return isinstance(exc, Terminated) and exc.signum == signal.SIGTERM


def run_sweep(jobs: Sequence[SweepJob], store, *, spec_hash: str | None = None,
              workers: int = 1, client=None, retry_failed: bool = False,
              on_outcome: Callable[[SweepJob, JobOutcome], None] | None = None,
              label: str = "sweep", progress: bool = True) -> SweepCounts:
    """Run the ``jobs`` that have no row in ``store`` (nor a failed one, unless
    ``retry_failed``), on ``client`` (a Dask client) if given, else on ``workers`` local
    processes, writing each outcome as it completes; ``on_outcome(job, outcome)`` after each
    write. An interrupt (Ctrl-C, SIGTERM within :func:`sigterm_as_interrupt`) stops the
    workers and propagates: the rows written stay, the jobs in flight are lost."""
    have = store.statuses([j.key for j in jobs])
    counts = SweepCounts(total=len(jobs))
    todo = []
    for j in jobs:
        status = have.get(j.key)
        if status is None or (status == FAILED and retry_failed):
            todo.append(j)
        elif status == FAILED:
            counts.failed_kept += 1
        else:
            counts.skipped += 1
    by_key = {j.key: j for j in todo}
    bar = Progress(label, total=len(jobs), done=len(jobs) - len(todo), enabled=progress)
    outcomes = job_outcomes(todo, workers=workers, client=client)
    try:
        for outcome in outcomes:
            job = by_key[outcome.key]
            store.write(job, outcome, spec_hash=spec_hash)
            counts.ran += 1
            counts.failed += outcome.status == FAILED
            bar.update(outcome)
            if on_outcome is not None:
                on_outcome(job, outcome)
    finally:
        outcomes.close()  # stops the workers now, on an interrupt too
        bar.close()
    return counts


def sweep_command(*, spec: Path, engine: EngineOptions, json_lines: bool = False,
                  sets: Sequence[tuple[str, Any]] = ()) -> int:
    """``robosim sweep SPEC --store DB``: validate the spec and the store (exit 2 on bad input,
    before anything runs), run the jobs without a row, write each as it completes;
    ``json_lines``: one JSON line per finished job on stdout instead of a progress bar. Exit 0
    when every job of the spec has an ``ok`` row, 1 when some failed, 128 + n on signal n (130
    Ctrl-C, 143 SIGTERM, 129 SIGHUP; the rows written stay; the same command resumes).
    ``sets``: ``--set KEY=VALUE`` on every world of the spec, as a one-value ``set`` key."""
    from robosim.experiments.spec import load_sweep
    from robosim.experiments.store import Store

    if engine.store is None:
        raise UsageError("sweep: --store DB is required (the rows are the sweep's result)")
    sweep = load_sweep(spec, sets=sets)  # SpecError: exit 2
    check_scheduler(engine)  # before the store is made: a refused address leaves none
    store = Store(engine.store)  # StoreError: exit 2
    written = 0
    try:
        with engine_client(engine) as client:
            store.add_sweep(spec_hash=sweep.spec_hash, spec=sweep.spec, source=sweep.source,
                            at=_now())

            def on_outcome(job: SweepJob, outcome: JobOutcome) -> None:
                nonlocal written
                written += 1
                if json_lines:
                    print(outcome_line(job, outcome), flush=True)

            have = store.statuses([j.key for j in sweep.jobs])
            n_ok = sum(s == OK for s in have.values())
            n_failed = len(have) - n_ok
            todo = len(sweep.jobs) - n_ok - (0 if engine.retry_failed else n_failed)
            again = "run again" if engine.retry_failed else "kept; --retry-failed runs them"
            print(f"robosim sweep: {len(sweep.jobs)} jobs, {n_ok} done already"
                  + (f", {n_failed} failed ({again})" if n_failed else "")
                  + f"; running {todo} on {engine.where()}", file=sys.stderr)
            with sigterm_as_interrupt():
                counts = run_sweep(sweep.jobs, store, spec_hash=sweep.spec_hash,
                                   workers=engine.workers, client=client,
                                   retry_failed=engine.retry_failed, on_outcome=on_outcome,
                                   progress=not json_lines)
    except KeyboardInterrupt as exc:
        what = (f"terminated ({signal.Signals(exc.signum).name})"
                if isinstance(exc, Terminated) else "interrupted")
        print(f"robosim sweep: {what}; {written} rows written in this run are kept in "
              f"{engine.store}; the same command runs the rest", file=sys.stderr)
        return exit_status(exc)  # 128 + the signal: 130 Ctrl-C, 143 SIGTERM, 129 SIGHUP
    finally:
        store.close()
    left = counts.failed + counts.failed_kept
    print(f"robosim sweep: ran {counts.ran} ({counts.failed} failed), {counts.skipped} done "
          f"before; {engine.store}"
          + (f"; {left} failed jobs: `robosim report {engine.store}` lists them" if left else ""),
          file=sys.stderr)
    return 1 if left else 0
