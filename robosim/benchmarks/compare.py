"""``robosim compare``: fusion rules side by side, over worlds and seeds, navigation and map.

Every combination of world, rule and seed is one job (run in spawned processes with
``--workers``; the results do not depend on the number of workers, since each run's randomness
comes from its own seed). Each job runs the world (with ``--set`` overrides, the seed, the rule
and the controller applied) with its map scored against the ground truth every ``--every``
steps (:mod:`robosim.sim.evaluation`), or, with ``--replay TRACE``, drives the recorded
trajectory instead, reading the sonars again at the recorded poses with the job's seed and
fusing by the job's rule: the route is the same for every rule, so the map differences come
from fusion alone.

The report has a table per world and rule: the navigation outcomes (success rate; path and
simulated time over the successful runs) and the final map metrics, each the mean over the seeds
with a 95% confidence interval from Student's t (:mod:`robosim.benchmarks.stats`).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robosim.benchmarks.stats import mean_ci
from robosim.errors import UsageError
from robosim.evidence.metrics import METRIC_NAMES

DEFAULT_RULES = ("dsmh", "dempster", "pcr5", "logodds")
#: The navigation columns: success over every run; path and time over the successful runs.
NAV_NAMES = ("success", "path_length_m", "sim_time_s")
#: Short column headings of the text tables.
HEADINGS = {
    "success": "success", "path_length_m": "path m", "sim_time_s": "time s",
    "coverage": "coverage", "accuracy": "accuracy", "false_free_rate": "false free",
    "unobservable_decided_empty": "unobs empty", "false_obstacle_rate": "false obst",
    "brier": "brier", "log_loss": "log loss", "mean_conflict": "conflict",
    "mean_unknown": "unknown",
}


def parse_rules(spec: str) -> list[str]:
    """``"dsmh,pcr5"`` -> the canonical rule names in order; ``ValueError`` naming a bad one."""
    from robosim.evidence.base import canonical_rule

    out: list[str] = []
    for name in spec.split(","):
        key = canonical_rule(name.strip())
        if key not in out:
            out.append(key)
    return out


@dataclass(frozen=True)
class CompareJob:
    """One run of the comparison: a world dict (overrides, seed, rule, controller applied) and
    how to score it."""

    world: dict[str, Any]
    base_dir: str | None
    label: str
    rule: str
    seed: int
    every: int
    keep_maps: bool = False
    replay: str | None = None


def run_compare_job(job: CompareJob) -> dict[str, Any]:
    """Run (or replay) one job; a picklable dict: ``label``, ``rule``, ``seed``, ``summary``,
    ``final``, ``series`` and, if asked, the final ``masses`` and the ``truth``."""
    from robosim.sim.evaluation import evaluate, evaluate_replay
    from robosim.world.loading import world_from_dict

    world = world_from_dict(job.world, source=job.label,
                            base_dir=None if job.base_dir is None else Path(job.base_dir))
    if job.replay is not None:
        from robosim.sim.trace import Trace

        ev = evaluate_replay(Trace.load(job.replay), world, every=job.every)
    else:
        ev = evaluate(world, every=job.every)
    out = {"label": job.label, "rule": job.rule, "seed": job.seed, "summary": ev.summary,
           "final": ev.final, "series": ev.series}
    if job.keep_maps:
        out.update(masses=ev.masses, truth=ev.truth, x_min_m=ev.x_min_m, y_min_m=ev.y_min_m,
                   cell_size_m=ev.cell_size_m)
    return out


def build_jobs(worlds: list[tuple[str, Any]], *, rules: list[str], seeds: list[int],
               controller: str | None, every: int, keep_maps: bool,
               replay: str | None) -> list[CompareJob]:
    """The jobs in report order: world, then rule, then seed. ``worlds``: (label, World)."""
    jobs = []
    for label, world in worlds:
        for rule in rules:
            for seed in seeds:
                w = world.with_overrides(seed=seed, rule=rule, controller=controller)
                base = None if w.base_dir is None else str(Path(w.base_dir).resolve())
                jobs.append(CompareJob(world=w.model_dump(mode="json", exclude_none=True),
                                       base_dir=base, label=label, rule=rule, seed=seed,
                                       every=every, keep_maps=keep_maps, replay=replay))
    return jobs


def _finite(v: Any) -> float | None:
    return float(v) if v is not None and math.isfinite(float(v)) else None


def summarise(runs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (world, rule), in the order of ``runs``: ``n_runs`` and, for each name of
    :data:`NAV_NAMES` and ``METRIC_NAMES``, ``{"mean", "lo", "hi", "n"}`` over the seeds."""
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
        for name in METRIC_NAMES:
            row[name] = mean_ci(r["final"][name] for r in rs)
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
    """The text report: per world, a navigation table and a map table, one line per rule."""
    out: list[str] = []
    by_world: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_world.setdefault(r["world"], []).append(r)
    for label, rs in by_world.items():
        seeds = rs[0]["seeds"]
        out.append(f"world {label} ({rs[0]['world_name']}): {rs[0]['n_runs']} seeds "
                   f"({_seed_text(seeds)}) per rule" + ("; replayed along one recorded "
                                                        "trajectory" if replay else ""))
        for names in (NAV_NAMES, METRIC_NAMES):
            cols = [HEADINGS[n] for n in names]
            cells = [[_cell(r[n], digits=_DIGITS.get(n, 3)) for n in names] for r in rs]
            widths = [max(len(c), *(len(row[k]) for row in cells)) for k, c in enumerate(cols)]
            out.append("  " + f"{'rule':<9}" + "  ".join(f"{c:>{w}}" for c, w in
                                                       zip(cols, widths, strict=True)))
            for r, row in zip(rs, cells, strict=True):
                out.append("  " + f"{r['rule']:<9}" + "  ".join(
                    f"{c:>{w}}" for c, w in zip(row, widths, strict=True)))
        out.append("")
    out.append("mean ± half-width of the 95% confidence interval over seeds (Student's t, "
               "n - 1 degrees of freedom; no interval with one seed); path and time over the "
               "successful runs; map metrics at the end of each run (docs/maps.md)")
    return "\n".join(out)


def _seed_text(seeds: list[int]) -> str:
    if seeds and seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(map(str, seeds))


def format_csv(rows: list[dict[str, Any]]) -> str:
    """One line per (world, rule): ``<name>_mean``, ``<name>_ci95_lo``, ``<name>_ci95_hi`` for
    every column (empty where undefined)."""
    names = (*NAV_NAMES, *METRIC_NAMES)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["world", "world_name", "rule", "n_runs",
                *[f"{n}_{s}" for n in names for s in ("mean", "ci95_lo", "ci95_hi")]])
    for r in rows:
        vals = []
        for n in names:
            for s in ("mean", "lo", "hi"):
                v = _finite(r[n][s])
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
        for n in (*NAV_NAMES, *METRIC_NAMES):
            s = r[n]
            g[n] = {"mean": s["mean"], "ci95_lo": s["lo"], "ci95_hi": s["hi"], "n": s["n"]}
        groups.append(g)
    plain = [{k: r[k] for k in ("label", "rule", "seed", "summary", "final", "series")}
             for r in runs]
    return json.dumps(_json_safe({"settings": settings, "groups": groups, "runs": plain}))


# --- the command --------------------------------------------------------------------------------


def main(args: argparse.Namespace) -> int:
    """``robosim compare`` (arguments from ``robosim.cli``)."""
    from robosim.sim.batch import progress_printer, run_jobs
    from robosim.world.overrides import load_world_with_sets

    sets = args.sets or []
    worlds = []
    for path in args.worlds:
        worlds.append((str(path), load_world_with_sets(path, sets)))  # validate all first
    if args.plot is not None:
        if args.plot.exists() and not args.plot.is_dir():
            raise UsageError(f"--plot: {args.plot}: not a folder")
        from robosim.viz import plots  # noqa: F401 -- matplotlib missing: say so before running
    replay = None
    if args.replay is not None:
        from robosim.sim.trace import Trace, capsules_digest

        trace = Trace.load(args.replay)
        if len(worlds) != 1:
            raise UsageError("--replay: a trace is one world's trajectory: give exactly one "
                             f"WORLD (got {len(worlds)})")
        if capsules_digest(worlds[0][1]) != trace.walls_digest:
            raise UsageError(f"--replay: {args.replay}: recorded in a world with other walls "
                             f"than {worlds[0][0]}")
        replay = str(Path(args.replay).resolve())
    jobs = build_jobs(worlds, rules=args.rules, seeds=args.seeds, controller=args.controller,
                      every=args.every, keep_maps=args.plot is not None, replay=replay)
    progress = progress_printer("compare", enabled=not (args.json or args.csv))
    runs = list(run_jobs(jobs, workers=args.workers, progress=progress, fn=run_compare_job))
    rows = summarise(runs)
    if args.plot is not None:
        from robosim.viz.plots import write_plots

        args.plot.mkdir(parents=True, exist_ok=True)
        write_plots(runs, args.plot)
    settings = {"worlds": [str(p) for p in args.worlds], "rules": args.rules,
                "seeds": args.seeds, "controller": args.controller,
                "sets": [f"{k}={v}" for k, v in sets], "replay": args.replay and str(args.replay),
                "every": args.every, "ci": "95% two-sided, Student's t over seeds"}
    if args.json:
        print(to_json(rows, runs, settings))
    elif args.csv:
        print(format_csv(rows), end="")
    else:
        print(format_tables(rows, replay=replay is not None))
    return 0
