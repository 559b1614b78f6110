"""``robosim compare``: fusion rules side by side, over worlds and seeds, navigation and map.

Every combination of world, rule and seed is one job of the sweeps' engine
(:mod:`robosim.experiments.runner`: spawned processes with ``--workers``, Dask with
``--scheduler``; the results do not depend on the number of workers, since each run's
randomness comes from its own seed). Each job runs the world (with ``--set`` overrides, the
seed, the rule and the controller applied) with its map scored against the ground truth every
``--every`` steps (:mod:`robosim.sim.evaluation`), or, with ``--replay TRACE``, drives the
recorded trajectory instead, reading the sonars again at the recorded poses with the job's seed and
fusing by the job's rule: the route is the same for every rule, so the map differences come
from fusion alone.

The report has a table per world and rule: the navigation outcomes (success rate; path and
simulated time over the successful runs) and the final map metrics, each the mean over the seeds
with a 95% confidence interval from Student's t (:mod:`robosim.experiments.stats`).
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from robosim.errors import UsageError
from robosim.evidence.metrics import DYNAMIC_METRIC_NAMES, METRIC_NAMES
from robosim.experiments.base import OK, MapEvaluation, SweepJob, job_key
from robosim.experiments.runner import IN_PROCESS, EngineOptions, run_in_order
from robosim.experiments.stats import mean_ci
from robosim.limits import check_count

DEFAULT_RULES = ("dsmh", "dempster", "pcr5", "logodds")
#: The navigation columns: success over every run; path and time over the successful runs.
NAV_NAMES = ("success", "path_length_m", "sim_time_s")
#: Short column headings of the text tables.
HEADINGS = {
    "success": "success", "path_length_m": "path m", "sim_time_s": "time s",
    "coverage": "coverage", "accuracy": "accuracy", "false_free_rate": "false free",
    "unobservable_decided_empty": "unobs empty", "false_obstacle_rate": "false obst",
    "brier": "brier", "log_loss": "log loss", "mean_conflict": "conflict",
    "mean_unknown": "unknown", "ghost_rate": "ghost", "mover_recall": "mover rec",
    "moving_precision": "moving prec", "moving_recall": "moving rec",
}


def metric_names(runs: list[dict[str, Any]]) -> tuple[str, ...]:
    """The map columns of ``runs``: :data:`METRIC_NAMES`, then the changing world's
    (:data:`DYNAMIC_METRIC_NAMES`) when a run of a world with movers gave them."""
    dynamic = any(n in r["final"] for r in runs for n in DYNAMIC_METRIC_NAMES)
    return (*METRIC_NAMES, *DYNAMIC_METRIC_NAMES) if dynamic else METRIC_NAMES


def parse_rules(spec: str) -> list[str]:
    """``"dsmh,pcr5"`` -> the canonical rule names in order; ``ValueError`` naming a bad one."""
    from robosim.evidence.base import canonical_rule

    out: list[str] = []
    for name in spec.split(","):
        key = canonical_rule(name.strip())
        if key not in out:
            out.append(key)
    return out


def build_jobs(worlds: list[tuple[str, Any]], *, rules: list[str], seeds: list[int],
               controller: str | None, every: int, keep_maps: bool,
               replay: str | None) -> list[SweepJob]:
    """The jobs in report order: world, then rule, then seed. ``worlds``: (label, World).
    Each job carries its whole world dict (overrides, seed, rule, controller applied) and a
    :class:`~robosim.experiments.base.MapEvaluation` (score the map every ``every`` steps;
    ``keep_maps``: keep the final masses; ``replay``: drive this trace file)."""
    check_count(len(worlds) * len(rules) * len(seeds),
                what=f"{len(worlds)} world(s) x {len(rules)} rule(s) x {len(seeds)} seed(s):")
    how = MapEvaluation(every=every, keep_maps=keep_maps, replay=replay)
    jobs: list[SweepJob] = []
    for label, world in worlds:
        for rule in rules:
            for seed in seeds:
                w = world.with_overrides(seed=seed, rule=rule, controller=controller)
                base = None if w.base_dir is None else str(Path(w.base_dir).resolve())
                params = {"world": label, "rule": rule, "seed": seed,
                          "controller": w.controller.type}
                jobs.append(SweepJob(key=job_key(params), index=len(jobs), params=params,
                                     world=w.model_dump(mode="json", exclude_none=True),
                                     base_dir=base, map_metrics=False, evaluation=how))
    return jobs


def compare_runs(jobs: list[SweepJob], engine: EngineOptions, *,
                 progress: bool = False) -> list[dict[str, Any]]:
    """Run ``jobs`` (:func:`build_jobs`) as ``engine`` says: each job's result (``label``,
    ``rule``, ``seed``, ``summary``, ``final``, ``series``...) in the order of ``jobs``, the
    same on 1 or N workers. ``RunsFailed`` naming the jobs that failed."""
    numbered = []
    for k, j in enumerate(jobs):
        # The place in the list is a parameter: a world named twice (or the jobs of two
        # build_jobs calls) are distinct jobs with distinct keys.
        params = {**j.params, "job": k}
        numbered.append(dataclasses.replace(j, index=k, params=params, key=job_key(params)))
    jobs = numbered
    outcomes = run_in_order(jobs, engine, label="compare", progress=progress)
    failed = [(j, o) for j, o in zip(jobs, outcomes, strict=True) if o.status != OK]
    if failed:
        raise RunsFailed([f"{j.params['world']} rule {j.params['rule']} seed "
                          f"{j.params['seed']}: {o.error}" for j, o in failed], total=len(jobs))
    return [o.result for o in outcomes]


class RunsFailed(Exception):
    """Some runs of a comparison failed: ``lines`` says which and why, one line each."""

    def __init__(self, lines: list[str], *, total: int) -> None:
        super().__init__(f"{len(lines)} of {total} runs failed")
        self.lines, self.total = lines, total


def _finite(v: Any) -> float | None:
    return float(v) if v is not None and math.isfinite(float(v)) else None


def summarise(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (world, rule), in the order of ``runs``: ``n_runs`` and, for each name of
    :data:`NAV_NAMES` and :func:`metric_names`, ``{"mean", "lo", "hi", "n"}`` over the seeds
    (the changing world's where that group's runs gave them)."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in runs:
        groups.setdefault((r["label"], r["rule"]), []).append(r)
    rows = []
    for (label, rule), rs in groups.items():
        ok = [r for r in rs if r["summary"]["success"]]
        row: dict[str, Any] = {"world": label, "world_name": rs[0]["summary"]["world"],
                               "rule": rule, "n_runs": len(rs),
                               "seeds": [r["seed"] for r in rs]}
        row["success"] = mean_ci(float(r["summary"]["success"]) for r in rs)
        row["path_length_m"] = mean_ci(r["summary"]["path_length_m"] for r in ok)
        row["sim_time_s"] = mean_ci(r["summary"]["sim_time_s"] for r in ok)
        for name in metric_names(rs):
            row[name] = mean_ci(r["final"].get(name, math.nan) for r in rs)
        rows.append(row)
    return rows


def _cell(stat: dict[str, float], *, digits: int) -> str:
    m, lo, hi = stat["mean"], stat["lo"], stat["hi"]
    if not math.isfinite(m):
        return "-"
    if not math.isfinite(lo):
        return f"{m:.{digits}f}"
    return f"{m:.{digits}f}±{(hi - lo) / 2:.{digits}f}"


_DIGITS = {"path_length_m": 2, "sim_time_s": 1, "unobservable_decided_empty": 1,
           "log_loss": 3}


def format_tables(rows: list[dict[str, Any]], *, replay: bool) -> str:
    """The text report: per world, a navigation table and a map table, one line per rule,
    each within :data:`~robosim.experiments.report.TABLE_WIDTH` columns (the map's in blocks
    of columns: :func:`~robosim.experiments.report.fit_columns`)."""
    from robosim.experiments.report import TABLE_WIDTH, fit_columns

    out: list[str] = []
    by_world: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_world.setdefault(r["world"], []).append(r)
    for label, rs in by_world.items():
        seeds = rs[0]["seeds"]
        title = (f"world {label} ({rs[0]['world_name']}): {rs[0]['n_runs']} seeds "
                 f"({_seed_text(seeds)}) per rule"
                 + ("; replayed along one recorded trajectory" if replay else ""))
        out.append(textwrap.fill(title, TABLE_WIDTH, subsequent_indent="  "))
        for names in (NAV_NAMES, _row_metrics(rs)):
            head = ["rule", *(HEADINGS[n] for n in names)]
            body = [[r["rule"], *(_cell(r[n], digits=_DIGITS.get(n, 3)) for n in names)]
                    for r in rs]
            out += fit_columns(head, body, keys=1, align=">", indent="  ")
        out.append("")
    out += ["mean ± half-width of the 95% confidence interval over seeds (Student's t, n - 1",
            "degrees of freedom; no interval with one seed); path and time over the successful "
            "runs;", "map metrics at the end of each run (docs/maps.md)"]
    if any(n in r for r in rows for n in DYNAMIC_METRIC_NAMES):
        out.append("among movers: the static metrics on the walls alone, and the changing "
                   "world's (docs/dynamic.md)")
    return "\n".join(out)


def _row_metrics(rows: list[dict[str, Any]]) -> tuple[str, ...]:
    """The map columns that :func:`summarise` gave any of ``rows``."""
    return tuple(n for n in (*METRIC_NAMES, *DYNAMIC_METRIC_NAMES) if any(n in r for r in rows))


def _seed_text(seeds: list[int]) -> str:
    if seeds and seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"{seeds[0]}-{seeds[-1]}"
    return _shortened(",".join(map(str, seeds)))


def _shortened(text: str, width: int = 40) -> str:
    # A long list of seeds: its start and its count say enough in a title.
    return text if len(text) <= width else text[:width - 1] + "…"


def format_csv(rows: list[dict[str, Any]]) -> str:
    """One line per (world, rule): ``<name>_mean``, ``<name>_ci95_lo``, ``<name>_ci95_hi`` for
    every column (empty where undefined)."""
    names = (*NAV_NAMES, *(_row_metrics(rows) if rows else METRIC_NAMES))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["world", "world_name", "rule", "n_runs",
                *[f"{n}_{s}" for n in names for s in ("mean", "ci95_lo", "ci95_hi")]])
    for r in rows:
        vals = []
        for n in names:
            for s in ("mean", "lo", "hi"):
                v = _finite(r[n][s]) if n in r else None
                vals.append("" if v is None else repr(v))
        w.writerow([r["world"], r["world_name"], r["rule"], r["n_runs"], *vals])
    return buf.getvalue()


def _json_safe(v: Any) -> Any:
    """NaN and inf as null (JSON has neither)."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    return v


def to_json(rows: list[dict[str, Any]], runs: list[dict[str, Any]],
            settings: dict[str, Any]) -> str:
    """The report as JSON: ``settings``, ``groups`` (the rows, ``{"mean", "ci95_lo",
    "ci95_hi", "n"}`` per column) and ``runs`` (every run's summary, final metrics and sampled
    series); NaN as null."""
    groups = []
    for r in rows:
        g = dict(r)
        for n in (*NAV_NAMES, *_row_metrics([r])):
            s = r[n]
            g[n] = {"mean": s["mean"], "ci95_lo": s["lo"], "ci95_hi": s["hi"], "n": s["n"]}
        groups.append(g)
    plain = [{k: r[k] for k in ("label", "rule", "seed", "summary", "final", "series")}
             for r in runs]
    return json.dumps(_json_safe({"settings": settings, "groups": groups, "runs": plain}))


# --- the command --------------------------------------------------------------------------------


#: What ``compare`` prints: text tables, CSV or JSON.
OUTPUTS = ("text", "csv", "json")


def compare_command(*, worlds: Sequence[Path], rules: Sequence[str] = DEFAULT_RULES,
                    seeds: Sequence[int] = tuple(range(10)), controller: str | None = None,
                    sets: Sequence[tuple[str, Any]] = (), replay: Path | None = None,
                    every: int = 10, engine: EngineOptions = IN_PROCESS,
                    output: str = "text", plot_dir: Path | None = None) -> int:
    """``robosim compare``: every world of ``worlds`` (files or bundled names, with the
    ``sets`` overrides) x each rule of ``rules`` x each seed of ``seeds``, with ``controller``
    (``None``: each world's), the map scored every ``every`` control steps, run as ``engine``
    says; ``replay``: drive this trace (one world's) instead. Printed as ``output`` says
    (``"text"``, ``"csv"``, ``"json"``), figures written to ``plot_dir`` if given. Exit 1 when
    a run failed (each named on stderr)."""
    import sys

    from robosim.world.overrides import load_world_with_sets

    if output not in OUTPUTS:
        raise ValueError(f"output: expected one of {OUTPUTS}, got {output!r}")
    rules, seeds, sets = list(rules), list(seeds), list(sets)
    loaded = []
    for path in worlds:
        loaded.append((str(path), load_world_with_sets(path, sets)))  # validate all first
    if plot_dir is not None:
        if plot_dir.exists() and not plot_dir.is_dir():
            raise UsageError(f"--plot: {plot_dir}: not a folder")
        from robosim.outputs import check_target
        from robosim.viz.plots import plot_paths  # matplotlib missing: say so before running

        # Every figure's target checked before the runs: a link, a FIFO or an input there is
        # refused now, not after minutes of runs.
        for paths in plot_paths([label for label, _ in loaded], plot_dir).values():
            for path in paths.values():
                check_target(path, "--plot")
    trace_file = None
    if replay is not None:
        from robosim.sim.trace import Trace, capsules_digest

        trace = Trace.load(replay)
        if len(loaded) != 1:
            raise UsageError("--replay: a trace is one world's trajectory: give exactly one "
                             f"WORLD (got {len(loaded)})")
        if capsules_digest(loaded[0][1]) != trace.walls_digest:
            raise UsageError(f"--replay: {replay}: recorded in a world with other walls "
                             f"than {loaded[0][0]}")
        trace_file = str(Path(replay).resolve())
    jobs = build_jobs(loaded, rules=rules, seeds=seeds, controller=controller, every=every,
                      keep_maps=plot_dir is not None, replay=trace_file)
    try:
        runs = compare_runs(jobs, engine, progress=output == "text")
    except RunsFailed as exc:
        print(f"robosim: {exc}:", file=sys.stderr)
        for line in exc.lines:
            print(f"  {line}", file=sys.stderr)
        return 1
    rows = summarise(runs)
    if plot_dir is not None:
        from robosim.viz.plots import write_plots

        plot_dir.mkdir(parents=True, exist_ok=True)
        write_plots(runs, plot_dir)
    settings = {"worlds": [str(p) for p in worlds], "rules": rules, "seeds": seeds,
                "controller": controller, "sets": [f"{k}={v}" for k, v in sets],
                "replay": replay and str(replay), "every": every,
                "ci": "95% two-sided, Student's t over seeds"}
    if output == "json":
        print(to_json(rows, runs, settings))
    elif output == "csv":
        print(format_csv(rows), end="")
    else:
        print(format_tables(rows, replay=trace_file is not None))
    return 0
