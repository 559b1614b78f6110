"""Running many worlds, in parallel processes if asked, with results in a fixed order.

Each job is a world given as a dict (picklable, validated again in the worker) plus a label;
each result is the run's summary dict. ``workers=1`` runs in this process. The same jobs give the
same results whatever the number of workers: every run's randomness comes from its own world.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Job:
    """One run: a world dict, where to resolve its relative paths, and extra output fields."""

    world: dict[str, Any]
    base_dir: str | None = None
    extra: tuple[tuple[str, Any], ...] = ()


def run_job(job: Job) -> dict[str, Any]:
    """Run one job; its summary dict with ``job.extra`` merged in."""
    from robosim.sim.simulation import run
    from robosim.world.loading import world_from_dict

    world = world_from_dict(job.world, source=str(job.world.get("name", "<job>")),
                            base_dir=None if job.base_dir is None else Path(job.base_dir))
    summary = run(world).summary()
    summary.update(dict(job.extra))
    return summary


def run_jobs(jobs: Sequence[Any], *, workers: int = 1,
             progress: Callable[[int, int], None] | None = None,
             fn: Callable[[Any], Any] = run_job) -> Iterator[Any]:
    """Yield ``fn(job)`` for each job (default :func:`run_job`: its summary), in the order of
    ``jobs``; ``progress(done, total)`` after each. ``fn`` must be a module-level function (the
    spawned workers import it) and its results picklable."""
    total = len(jobs)
    if workers <= 1 or total <= 1:
        for k, job in enumerate(jobs):
            yield fn(job)
            if progress:
                progress(k + 1, total)
        return
    workers = min(workers, total, os.cpu_count() or 1)
    # Forked workers would inherit compiled kernels and state; spawn starts them clean, the same
    # on every platform.
    import multiprocessing
    from multiprocessing import resource_tracker

    from robosim.signals import shielded_children

    ctx = multiprocessing.get_context("spawn")
    # Within the shield: the resource tracker (started by the pool's first queue, if not
    # running) and the workers (map submits every job, and each submit may start one).
    with shielded_children():
        resource_tracker.ensure_running()
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    try:
        with shielded_children():
            results = pool.map(fn, jobs, chunksize=1)
        for k, summary in enumerate(results):
            yield summary
            if progress:
                progress(k + 1, total)
    except BaseException:  # an interrupt, a failed job, the caller closing the generator
        _stop_workers(pool)
        raise
    pool.shutdown(wait=True)


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """Stop ``pool``'s workers now, their jobs in flight abandoned. ``shutdown`` alone waits
    for every job in flight to finish: a SIGTERM would take as long as the slowest run, and a
    batch system's grace period may be shorter."""
    procs = list((getattr(pool, "_processes", None) or {}).values())  # no public handle
    manager = getattr(pool, "_executor_manager_thread", None)
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(timeout=5)
        if p.is_alive():
            p.kill()
            p.join(timeout=5)
    # The pool's thread sees its workers gone and closes the queues; joined, the queues'
    # semaphores are freed (unlinked) here. The command then leaves by os._exit, which runs no
    # clean-up: left to the resource tracker, they made it warn of "leaked semaphore objects".
    if manager is not None:
        manager.join(timeout=5)


def progress_printer(label: str, *, enabled: bool) -> Callable[[int, int], None] | None:
    """A progress callback that draws a tqdm bar on stderr, only on a terminal."""
    if not (enabled and sys.stderr.isatty()):
        return None
    from tqdm import tqdm

    bar: dict[str, Any] = {}

    def update(done: int, total: int) -> None:
        if "bar" not in bar:
            bar["bar"] = tqdm(total=total, desc=label, unit="run", file=sys.stderr, leave=False)
        bar["bar"].update(done - bar["bar"].n)
        if done == total:
            bar["bar"].close()

    return update
