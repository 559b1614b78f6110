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

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        for k, summary in enumerate(pool.map(fn, jobs, chunksize=1)):
            yield summary
            if progress:
                progress(k + 1, total)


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
