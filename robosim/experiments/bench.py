"""``robosim bench barn`` and ``robosim bench movingai`` as front ends of a sweep.

Each makes the benchmark's worlds (:mod:`robosim.benchmarks.barn_bench`,
:mod:`robosim.benchmarks.movingai`), runs them as a sweep (on local processes or, with
``--scheduler``, on Dask), keeps them in ``--store`` if given (an in-memory store otherwise, so
that nothing is kept, as before), and prints what the command always printed, from the rows.
With a store, running the command again runs only what has no row: the rows already there are
printed with the new ones.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path
from typing import Any

from robosim.errors import UsageError
from robosim.experiments.base import OK
from robosim.experiments.runner import connect_dask, run_sweep
from robosim.experiments.sources import BaseWorld, barn_worlds, movingai_worlds
from robosim.experiments.spec import Sweep, sweep_from_dict
from robosim.experiments.store import Store

#: Result keys a sweep adds that the benchmark commands never printed.
_NOT_PRINTED = ("world_file",)


def _run(args: argparse.Namespace, sweep: Sweep, *, label: str) -> list[dict[str, Any]] | None:
    """Run ``sweep`` as the command's options say; the rows in the sweep's order, or ``None``
    (after saying which on stderr) when some job failed."""
    scheduler = getattr(args, "scheduler", None)
    if scheduler and args.workers > 1:
        raise UsageError("--workers and --scheduler: give one (the cluster has its own workers)")
    store = Store(getattr(args, "store", None))  # StoreError (exit 2) before anything runs
    with contextlib.ExitStack() as stack:
        stack.callback(store.close)
        client = connect_dask(scheduler) if scheduler else None
        if client is not None:
            stack.callback(client.close)
        counts = run_sweep(sweep.jobs, store, spec_hash=sweep.spec_hash, workers=args.workers,
                           client=client, retry_failed=getattr(args, "retry_failed", False),
                           label=label, progress=not args.json)
        if counts.skipped and store.path is not None:
            print(f"robosim: {counts.skipped} of {counts.total} runs were in {store.path} "
                  "already", file=sys.stderr)
        got = store.results([j.key for j in sweep.jobs])
    rows, failed = [], []
    for job in sweep.jobs:
        r = got.get(job.key)
        if r is None or r["status"] != OK:
            failed.append((job, None if r is None else r["error"]))
            continue
        rows.append({k: v for k, v in r["result"].items() if k not in _NOT_PRINTED})
    if failed:
        print(f"robosim: {len(failed)} of {len(sweep.jobs)} runs failed:", file=sys.stderr)
        for job, error in failed:
            print(f"  {job.params['world']} seed {job.params['seed']}: {error}",
                  file=sys.stderr)
        return None
    return rows


def _sweep_of(worlds: list[BaseWorld], *, controller: str, seeds: list[int],
              what: str) -> Sweep:
    return sweep_from_dict({"controllers": [controller], "seeds": seeds}, source=what,
                           worlds=worlds, map_metrics=False)


def barn_main(args: argparse.Namespace) -> int:
    """``robosim bench barn``: BARN's worlds x ``--runs`` seeds, printed as a table or JSON."""
    from robosim.benchmarks.barn_bench import print_results
    from robosim.benchmarks.barn_original import read_barn

    barn = read_barn(args.npz)  # the npz or BARN's own folder; BarnError -> exit 2
    worlds = barn_worlds(str(args.npz), args.worlds, base=Path("."), option="--worlds",
                         controller=args.controller, cell_size_m=args.cell_size, barn=barn)
    sweep = _sweep_of(worlds, controller=args.controller, seeds=list(range(args.runs)),
                      what="robosim bench barn")
    rows = _run(args, sweep, label="barn")
    if rows is None:
        return 1
    print_results(rows, args, n_worlds=len(worlds))
    return 0


def movingai_main(args: argparse.Namespace) -> int:
    """``robosim bench movingai``: a scenario's problems, printed as a table or JSON."""
    from robosim.benchmarks.movingai import print_results

    worlds = movingai_worlds(str(args.map), str(args.scen), args.limit, base=Path("."),
                             cell_size_m=args.cell_size,
                             min_backtrack=getattr(args, "min_backtrack", None),
                             controller=args.controller)  # MapError (exit 2) before any run
    sweep = _sweep_of(worlds, controller=args.controller, seeds=[args.seed],
                      what="robosim bench movingai")
    rows = _run(args, sweep, label="movingai")
    if rows is None:
        return 1
    print_results(rows, args)
    return 0
