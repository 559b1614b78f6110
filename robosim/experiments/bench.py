"""``robosim bench barn``, ``movingai`` and ``dynabarn`` as front ends of a sweep.

Each makes the benchmark's worlds (:mod:`robosim.benchmarks.barn_bench`,
:mod:`robosim.benchmarks.movingai`), runs them as a sweep (on local processes or, with
``--scheduler``, on Dask), keeps them in ``--store`` if given (an in-memory store otherwise:
nothing is kept), and prints the command's table or JSON from the rows.
With a store, running the command again runs only what has no row: the rows already there are
printed with the new ones.
"""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from robosim.experiments.base import OK
from robosim.experiments.runner import (
    IN_PROCESS,
    EngineOptions,
    check_scheduler,
    engine_client,
    run_sweep,
)
from robosim.experiments.sources import BaseWorld, barn_worlds, dynabarn_worlds, movingai_worlds
from robosim.experiments.spec import Sweep, sweep_from_dict, with_fixed_sets
from robosim.experiments.store import Store

#: Result keys a sweep adds that the benchmark commands never printed.
_NOT_PRINTED = ("world_file",)


def _run(engine: EngineOptions, sweep: Sweep, *, label: str,
         progress: bool) -> list[dict[str, Any]] | None:
    """Run ``sweep`` as ``engine`` says; the rows in the sweep's order, or ``None`` (after
    saying which on stderr) when some job failed."""
    check_scheduler(engine)  # before the store is made: a refused address leaves none
    store = Store(engine.store)  # StoreError (exit 2) before anything runs
    with contextlib.ExitStack() as stack:
        stack.callback(store.close)
        client = stack.enter_context(engine_client(engine))
        counts = run_sweep(sweep.jobs, store, spec_hash=sweep.spec_hash,
                           workers=engine.workers, client=client,
                           retry_failed=engine.retry_failed, label=label, progress=progress)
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


def bench_rule(rule: str | None, sets: Sequence[tuple[str, Any]], *,
               what: str) -> tuple[str | None, list[tuple[str, Any]]]:
    """The fusion rule a benchmark runs with (``None``: each world's own) from ``--rule`` and
    ``--set grid.rule=R`` (a sweep's ``set`` may not give the rule: the benchmark sweeps it as
    its ``rules``, so that the store's ``rule`` column says which), and the other ``sets``.
    ``UsageError`` for an unknown rule, or two different ones."""
    from robosim.errors import UsageError
    from robosim.evidence import canonical_rule

    rest = []
    for key, value in sets:
        if key != "grid.rule":
            rest.append((key, value))
            continue
        try:
            given = canonical_rule(str(value))
        except ValueError as exc:
            raise UsageError(f"{what}: --set grid.rule={value}: {exc}") from None
        if rule is not None and given != rule:
            raise UsageError(f"{what}: --rule {rule} and --set grid.rule={value}: two rules")
        rule = given
    return rule, rest


def _sweep_of(worlds: list[BaseWorld], *, controller: str, seeds: list[int],
              what: str, sets: Sequence[tuple[str, Any]] = (),
              rule: str | None = None) -> Sweep:
    """The benchmark's sweep; ``sets`` (``--set KEY=VALUE``) apply to every world; ``rule``
    (``--rule``, or ``--set grid.rule``; ``None``: each world's own) is its one rule."""
    rule, sets = bench_rule(rule, sets, what=what)
    data: dict[str, Any] = {"controllers": [controller], "seeds": seeds}
    if rule is not None:
        data["rules"] = [rule]  # the world's own rule named makes the same jobs (spec.py)
    data = with_fixed_sets(data, sets, source=what)
    return sweep_from_dict(data, source=what, worlds=worlds, map_metrics=False)


def barn_command(*, source: Path, worlds: str | None = None, runs: int = 1,
                 controller: str = "planner", cell_size_m: float = 0.15,
                 engine: EngineOptions = IN_PROCESS, as_json: bool = False,
                 movers: int = 0, sets: Sequence[tuple[str, Any]] = (),
                 rule: str | None = None) -> int:
    """``robosim bench barn``: the BARN worlds numbered ``worlds`` (``"0-49,120"``; ``None``:
    all) of ``source`` (an npz or BARN's own folder) x ``runs`` seeds (0..runs-1), with
    ``controller`` on a grid of ``cell_size_m`` metres, printed as a table or JSON
    (``as_json``); ``movers``: that many movers added to each world; ``sets``: ``--set
    KEY=VALUE`` on every world; ``rule``: the fusion rule (``None``: the world's). The number
    of jobs is bounded (``ROBOSIM_MAX_JOBS``) before anything is read."""
    from robosim.benchmarks.barn_bench import print_results
    from robosim.benchmarks.barn_original import read_barn
    from robosim.limits import check_count

    check_count(runs, what="--runs:")  # before the file is read
    barn = read_barn(source)  # the npz or BARN's own folder; BarnError -> exit 2
    bws = barn_worlds(str(source), worlds, base=Path("."), option="--worlds",
                      controller=controller, cell_size_m=cell_size_m, barn=barn,
                      movers=movers)
    check_count(len(bws) * runs, what=f"{len(bws)} BARN worlds x --runs {runs}:")
    sweep = _sweep_of(bws, controller=controller, seeds=list(range(runs)),
                      what="robosim bench barn", sets=sets, rule=rule)
    rows = _run(engine, sweep, label="barn", progress=not as_json)
    if rows is None:
        return 1
    print_results(rows, source=source, controller=controller, cell_size_m=cell_size_m,
                  runs=runs, n_worlds=len(bws), as_json=as_json)
    return 0


def movingai_command(*, map_file: Path, scen: Path, limit: int | None = None,
                     cell_size_m: float = 1.0, min_backtrack: float | None = None,
                     controller: str = "planner", seed: int = 0,
                     engine: EngineOptions = IN_PROCESS, as_json: bool = False,
                     sets: Sequence[tuple[str, Any]] = (), rule: str | None = None) -> int:
    """``robosim bench movingai``: the problems of the scenario ``scen`` on the map
    ``map_file`` (the first ``limit``; only those backing away from the goal by
    ``min_backtrack`` cells or more if given), ``cell_size_m`` metres per map cell, with
    ``controller`` and ``seed``, printed as a table or JSON (``as_json``); ``sets``:
    ``--set KEY=VALUE`` on every world; ``rule``: the fusion rule (``None``: the world's)."""
    from robosim.benchmarks.movingai import print_results

    worlds = movingai_worlds(str(map_file), str(scen), limit, base=Path("."),
                             cell_size_m=cell_size_m, min_backtrack=min_backtrack,
                             controller=controller)  # MapError (exit 2) before any run
    sweep = _sweep_of(worlds, controller=controller, seeds=[seed],
                      what="robosim bench movingai", sets=sets, rule=rule)
    rows = _run(engine, sweep, label="movingai", progress=not as_json)
    if rows is None:
        return 1
    print_results(rows, map_file=map_file, scen=scen, controller=controller,
                  cell_size_m=cell_size_m, seed=seed, min_backtrack=min_backtrack,
                  as_json=as_json)
    return 0


def dynabarn_command(*, seed: int = 0, n_worlds: int = 20, tier: str = "all", runs: int = 1,
                     controller: str = "planner", cell_size_m: float | None = None,
                     engine: EngineOptions = IN_PROCESS, as_json: bool = False,
                     sets: Sequence[tuple[str, Any]] = (), rule: str | None = None) -> int:
    """``robosim bench dynabarn``: ``n_worlds`` DynaBARN worlds of generator seed ``seed`` in
    ``tier`` (``all``: each tier) x ``runs`` run seeds (0..runs-1), with ``controller`` on a
    grid of ``cell_size_m`` metres (``None``: the controller's default cell), printed as a
    table or JSON (``as_json``); ``sets``: ``--set KEY=VALUE`` on every world; ``rule``: the
    fusion rule (``None``: the world's)."""
    from robosim.benchmarks.dynabarn import parse_tiers, print_results
    from robosim.limits import check_count

    tiers = parse_tiers(tier)
    check_count(n_worlds * len(tiers) * runs, what=f"--worlds {n_worlds} x --runs {runs}:")
    bws = dynabarn_worlds(seed, n_worlds, tiers, controller=controller,
                          cell_size_m=cell_size_m)
    sweep = _sweep_of(bws, controller=controller, seeds=list(range(runs)),
                      what="robosim bench dynabarn", sets=sets, rule=rule)
    rows = _run(engine, sweep, label="dynabarn", progress=not as_json)
    if rows is None:
        return 1
    print_results(rows, seed=seed, controller=controller, as_json=as_json)
    return 0
