"""``robosim rank``: every controller over the suites, on the sweep engine, one ranking table.

The suites: ``paper`` (the paper's eleven scenes), ``examples`` (the other bundled worlds),
``stage`` (Stage's own floor plans, the six runs of ``docs/buildings.md``: :data:`STAGE_CASES`),
``barn`` (BARN's worlds, as ``robosim bench barn`` runs them, 0.15 m cells), ``movingai`` (the
90 deep problems of ``maze-32-32-4``, as ``robosim bench movingai`` runs them) and ``dynabarn``
(DynaBARN's moving-obstacle worlds of generator seed 0, every tier, as ``robosim bench
dynabarn`` runs them). On the paper's, the bundled and Stage's worlds each controller gets its
own default grid cell (``control.default_cell_size_m``: VFH+ and DWA their papers' 0.1 m, the
paper's controller its 0.8 m), whatever cell the world names; on BARN, Moving AI and DynaBARN
every controller gets the benchmark's.

Each suite is one sweep (:func:`robosim.experiments.spec.sweep_from_dict`) into one results store:
a killed ``rank`` resumes where it stopped, and a second one with more seeds or worlds runs only
the jobs it lacks. The table, per suite and controller, ranked by success: runs, success rate,
collision rate, simulated time of the successful runs, path over the shortest on the successful
runs (Moving AI's optimal path, BARN's reference path, on Stage's plans the shortest path of
:mod:`robosim.world.reach`; on the paper's, the bundled and DynaBARN's worlds, which have none,
the straight line from start to goal, a lower bound), BARN's score; each mean
with its 95% interval (:func:`robosim.experiments.stats.mean_ci`).
"""

from __future__ import annotations

import math
import sqlite3
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robosim.errors import UsageError

__all__ = ["SUITES", "RankOptions", "rank_command", "rank_rows", "rank_sweeps", "rank_table"]

#: The suites, in the table's order.
SUITES = ("paper", "examples", "stage", "barn", "movingai", "dynabarn")
#: The controllers ranked by default (teleop needs a person).
RANKED = ("reactive", "planner", "vfh", "dwa", "bug2")
#: Moving AI's deep maze problems: the map, the scenario and the map cell (m).
MAZE_MAP = "maps/maze-32-32-4.map"
MAZE_SCEN = "scen/maze-32-32-4-deep.scen"
#: Stage's floor plans: name: (world file under ``stage/worlds``, start (x, y, heading deg) or
#: None for the file's Pioneer, goal (x, y) or None for the free point farthest by path), in
#: Stage's frame: the runs of ``docs/buildings.md``, which ``perf/bench_buildings.py`` also runs.
STAGE_CASES: dict[str, tuple[str, tuple[float, float, float] | None,
                             tuple[float, float] | None]] = {
    # The hospital section, 40 x 18 m: the file's robot1 in the corridor, to the farthest point.
    "section": ("everything.world", None, None),
    # The same plan from a room south of the corridor to a room at the north-east end.
    "section-rooms": ("everything.world", (-13.0, -3.5, 90.0), (13.0, 6.5)),
    # The Autonomy Lab, 20 x 20 m: out of the north-west room, through the hall, through the
    # south door into the south corridor.
    "autolab": ("autolab.world", (-8.0, 8.5, 0.0), (1.5, -9.0)),
    # The UoA robotics lab, 6.27 x 15.7 m: the file's robot to the farthest point, behind the
    # partition's door.
    "uoa-lab": ("uoa_robotics_lab.world", None, None),
    # Stage's hospital, 140 x 60 m: from a room of the west wing's north row, along the
    # corridor, into a room of the south row.
    "hospital-wing": ("benchmark/hospital.world", (-57.0, -10.5, -90.0), (-37.0, -18.0)),
    # The cave of simple.world, 16 x 16 m: no doors, the file's robot to the farthest point.
    "cave": ("simple.world", None, None),
}
#: DynaBARN's generator seed in the ranking.
DYNABARN_SEED = 0


@dataclass(frozen=True)
class RankOptions:
    """What ``rank`` runs: ``suites`` (of :data:`SUITES`), ``controllers``, ``seeds``,
    ``barn_worlds`` (BARN's numbering, ``"0-24"``; None: all 250), ``movingai_limit`` (the
    first N deep problems; None: all 90), ``stage_cases`` (names of :data:`STAGE_CASES`;
    None: all), ``dynabarn_worlds`` (worlds per tier), ``datasets`` (the folder holding
    ``barn/``, ``movingai/`` and ``stage/``), ``sets`` (``--set KEY=VALUE`` pairs applied to
    every world of every suite; a ``grid.cell_size`` among them replaces the controllers' own
    cells on the bundled and Stage's worlds)."""

    suites: tuple[str, ...] = SUITES
    controllers: tuple[str, ...] = RANKED
    seeds: tuple[int, ...] = tuple(range(10))
    barn_worlds: str | None = None
    movingai_limit: int | None = None
    stage_cases: tuple[str, ...] | None = None
    dynabarn_worlds: int = 20
    datasets: Path = Path("../shared/datasets")
    sets: tuple[tuple[str, Any], ...] = ()


def _bundled_names() -> tuple[list[str], list[str]]:
    """The paper's scenes and the other bundled worlds, by their bundled names."""
    from robosim.world.bundled import bundled_root

    root = bundled_root()
    names = sorted(p.relative_to(root).with_suffix("").as_posix()
                   for p in root.rglob("*.yaml"))
    return [n for n in names if n.startswith("paper/")], \
        [n for n in names if not n.startswith("paper/")]


def rank_sweeps(opts: RankOptions) -> list[tuple[str, Any]]:
    """``(suite, Sweep)`` pairs: one sweep per suite and controller (the cell differs by
    controller on the bundled worlds). ``UsageError`` naming a missing data set."""
    from robosim.control.base import default_cell_size_m
    from robosim.experiments.spec import sweep_from_dict, with_fixed_sets

    paper, examples = _bundled_names()
    seeds = list(opts.seeds)
    stage = stage_worlds(opts) if "stage" in opts.suites else []
    out = []
    for suite in opts.suites:
        for c in opts.controllers:
            spec: dict[str, Any] = {"controllers": [c], "seeds": seeds}
            base = opts.datasets
            given: list[Any] = []
            if suite == "stage":
                given = stage
                spec["set"] = {"grid.cell_size": [default_cell_size_m(c)]}
            elif suite == "dynabarn":
                from robosim.benchmarks.dynabarn import parse_tiers
                from robosim.experiments.sources import dynabarn_worlds

                given = dynabarn_worlds(DYNABARN_SEED, opts.dynabarn_worlds,
                                        parse_tiers("all"))
            elif suite in ("paper", "examples"):
                spec["worlds"] = paper if suite == "paper" else examples
                spec["set"] = {"grid.cell_size": [default_cell_size_m(c)]}
                base = Path(".")
            elif suite == "barn":
                npz = opts.datasets / "barn" / "barn_dev_250.npz"
                if not npz.is_file():
                    raise UsageError(f"rank: BARN's worlds are not at {npz} (--datasets DIR; "
                                     "docs/benchmarks.md says where to get them)")
                spec["barn"] = {"file": "barn/barn_dev_250.npz"}
                if opts.barn_worlds is not None:
                    spec["barn"]["worlds"] = opts.barn_worlds
            else:
                if not (opts.datasets / MAZE_SCEN.replace("scen/", "movingai/scen/")).is_file():
                    raise UsageError(f"rank: Moving AI's maze is not in {opts.datasets}/movingai"
                                     " (--datasets DIR; docs/benchmarks.md)")
                spec["movingai"] = {"map": "movingai/" + MAZE_MAP,
                                    "scen": "movingai/" + MAZE_SCEN}
                if opts.movingai_limit is not None:
                    spec["movingai"]["limit"] = opts.movingai_limit
            given_keys = {k for k, _ in opts.sets}
            if "set" in spec:  # the user's value of a key wins over the ranking's own
                spec["set"] = {k: v for k, v in spec["set"].items() if k not in given_keys}
            spec = with_fixed_sets(spec, opts.sets, source=f"rank {suite} {c}")
            out.append((suite, sweep_from_dict(spec, source=f"rank {suite} {c}",
                                               base_dir=base, map_metrics=False,
                                               worlds=given)))
    return out


def stage_worlds(opts: RankOptions) -> list[Any]:
    """The ``stage`` suite's worlds (:data:`STAGE_CASES`, those of ``opts.stage_cases``), each
    with the shortest path of :mod:`robosim.world.reach` from its start to its goal as the
    result key ``shortest_m``. ``UsageError`` when Stage's worlds are not in the data sets or
    a case is unknown."""
    from robosim.experiments.sources import BaseWorld
    from robosim.world.loading import load_stage_world
    from robosim.world.reach import reach_from

    root = opts.datasets / "stage" / "worlds"
    names = list(opts.stage_cases) if opts.stage_cases else list(STAGE_CASES)
    for n in names:
        if n not in STAGE_CASES:
            raise UsageError(f"rank: {n!r} is not a Stage case; expected one of "
                             f"{', '.join(STAGE_CASES)}")
        if not (root / STAGE_CASES[n][0]).is_file():
            raise UsageError(f"rank: Stage's worlds are not in {root} (no "
                             f"{STAGE_CASES[n][0]}; --datasets DIR; docs/buildings.md)")
    out = []
    for n in names:
        file, start, goal = STAGE_CASES[n]
        world = load_stage_world(root / file, start=start, goal=goal)
        shortest = reach_from(world.placed_map, world.start_pose[:2]).length_to(*world.goal_xy)
        out.append(BaseWorld(ref=f"stage:{n}", world=world.model_dump(exclude_none=True),
                             base_dir=str((root / file).resolve().parent),
                             extra=(("shortest_m", round(float(shortest), 3)),),
                             world_file=f"stage/worlds/{file}", where="stage"))
    return out


def _suite_of(world: str) -> str:
    for suite in ("barn", "movingai", "stage", "dynabarn"):
        if world.startswith(suite + ":"):
            return suite
    return "paper" if world.startswith("paper/") else "examples"


def straight_lines(jobs: Sequence[Any]) -> dict[str, float]:
    """Per job key, the straight line (m) from the world's start to its goal."""
    from robosim.world.loading import world_from_dict

    out = {}
    for j in jobs:
        w = world_from_dict(j.world, base_dir=j.base_dir)
        (sx, sy), (gx, gy) = w.start_pose[:2], w.goal_xy
        out[j.key] = math.hypot(gx - sx, gy - sy)
    return out


def rank_rows(conn: sqlite3.Connection, keys: Sequence[str],
              straight_m: dict[str, float] | None = None) -> list[dict[str, Any]]:
    """The ``ok`` rows of the store among the job ``keys``, each with ``suite`` and
    ``path_ratio`` (path over the suite's shortest, successful runs only; ``straight_m``: the
    straight lines of the jobs whose suite has no shortest path)."""
    straight_m = straight_m or {}
    from robosim.experiments.store import result_column

    conn.row_factory = sqlite3.Row
    try:
        rows = []
        wanted = set(keys)
        for r in conn.execute("SELECT * FROM runs WHERE status = 'ok'"):
            d = dict(r)
            if d["job_key"] not in wanted:
                continue
            rows.append(d)
    finally:
        conn.row_factory = None
    out = []
    for d in rows:
        world = d["p_world"]
        suite = _suite_of(world)
        success = bool(d[result_column("success")])
        path = d.get("path_length_m")
        if suite == "movingai":
            shortest = d.get("optimal_m")
        elif suite == "barn":
            from robosim.benchmarks.barn_bench import TOP_SPEED_MPS

            shortest = d["t_opt_s"] * TOP_SPEED_MPS if d.get("t_opt_s") else None
        elif suite == "stage":
            shortest = d.get("shortest_m")
        else:
            shortest = straight_m.get(d["job_key"])
        out.append({"suite": suite, "controller": d["p_controller"], "world": world,
                    "seed": d["p_seed"], "success": float(success),
                    "collision": float((d.get("collisions") or 0) > 0),
                    "time_s": d.get("sim_time_s") if success else None,
                    "path_ratio": (path / shortest if success and shortest and path else None),
                    "score": d.get("score")})
    return out


def rank_table(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per suite (in :data:`SUITES` order) and controller, ranked by mean success (ties share a
    rank, the faster first): ``n`` and each measure's ``mean``, ``lo``, ``hi`` (95%)."""
    from robosim.experiments.stats import mean_ci

    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["suite"], r["controller"]), []).append(r)
    table = []
    for (suite, ctrl), members in groups.items():
        g: dict[str, Any] = {"suite": suite, "controller": ctrl, "n": len(members)}
        for m in ("success", "collision", "time_s", "path_ratio", "score"):
            g[m] = mean_ci(r[m] for r in members)
        table.append(g)
    # Ties in success share a rank; among them the faster (mean time of the successful runs)
    # is listed first.
    table.sort(key=lambda g: (SUITES.index(g["suite"]), -g["success"]["mean"],
                              _or_inf(g["time_s"]["mean"])))
    first = 0  # the index of the suite's first row
    for i, g in enumerate(table):
        if i and table[i - 1]["suite"] == g["suite"]:
            prev = table[i - 1]
            g["rank"] = prev["rank"] if prev["success"]["mean"] == g["success"]["mean"] \
                else i + 1 - first
        else:
            first = i
            g["rank"] = 1
    return table


def _or_inf(v: float) -> float:
    return math.inf if math.isnan(v) else v


def _ci(c: dict[str, float], digits: int) -> str:
    if math.isnan(c["mean"]):
        return "-"
    if math.isnan(c["lo"]):
        return f"{c['mean']:.{digits}f}"
    return f"{c['mean']:.{digits}f} [{c['lo']:.{digits}f}, {c['hi']:.{digits}f}]"


def format_rank(table: list[dict[str, Any]]) -> str:
    """The ranking as a Markdown table (95% intervals in brackets)."""
    lines = ["| suite | rank | controller | runs | success | collisions | time s (ok) | "
             "path / shortest (ok) | BARN score |", "|---|---|---|---|---|---|---|---|---|"]
    for g in table:
        lines.append(f"| {g['suite']} | {g['rank']} | {g['controller']} | {g['n']} | "
                     f"{_ci(g['success'], 2)} | {_ci(g['collision'], 2)} | "
                     f"{_ci(g['time_s'], 1)} | {_ci(g['path_ratio'], 2)} | "
                     f"{_ci(g['score'], 3) if g['suite'] in ('barn', 'dynabarn') else '-'} |")
    return "\n".join(lines)


def _plot(table: list[dict[str, Any]], path: Path) -> None:
    try:
        from matplotlib.figure import Figure
    except ImportError:
        raise UsageError("rank --plot: needs matplotlib (pip install 'robosim-dsmt[plot]')") \
            from None
    from robosim.viz.plots import save_png

    suites = [s for s in SUITES if any(g["suite"] == s for g in table)]
    ctrls = sorted({g["controller"] for g in table})
    fig = Figure(figsize=(1.8 + 1.6 * len(suites), 3.6))
    ax = fig.add_subplot()
    width = 0.8 / max(1, len(ctrls))
    for k, c in enumerate(ctrls):
        xs, ys, errs = [], [], [[], []]
        for i, s in enumerate(suites):
            g = next((g for g in table if g["suite"] == s and g["controller"] == c), None)
            if g is None:
                continue
            m = g["success"]
            xs.append(i + (k - (len(ctrls) - 1) / 2) * width)
            ys.append(m["mean"])
            lo = 0.0 if math.isnan(m["lo"]) else m["mean"] - max(m["lo"], 0.0)
            hi = 0.0 if math.isnan(m["hi"]) else min(m["hi"], 1.0) - m["mean"]
            errs[0].append(lo)
            errs[1].append(hi)
        ax.bar(xs, ys, width, yerr=errs, capsize=2, label=c)
    ax.set_xticks(range(len(suites)), suites)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success (95% interval)")
    ax.legend(fontsize=7, ncol=len(ctrls), loc="upper center", bbox_to_anchor=(0.5, 1.15))
    save_png(fig, path)


def rank_command(*, opts: RankOptions, store: Path, workers: int = 1,
                 plot: Path | None = None, as_json: bool = False) -> int:
    """Run what the store lacks of every suite's sweeps, then print the ranking (Markdown, or
    JSON). Exit 0, or 1 when some job failed."""
    import json

    from robosim.experiments.runner import _now, run_sweep
    from robosim.experiments.store import Store

    sweeps = rank_sweeps(opts)  # bad data sets, bad names: exit 2 before anything runs
    db = Store(store)
    failed = 0
    keys: list[str] = []
    try:
        total = sum(len(sw.jobs) for _, sw in sweeps)
        print(f"robosim rank: {total} jobs over {len(opts.suites)} suite(s), "
              f"{len(opts.controllers)} controller(s), {len(opts.seeds)} seed(s)",
              file=sys.stderr)
        straight: dict[str, float] = {}
        for suite, sw in sweeps:
            if suite in ("paper", "examples", "dynabarn"):
                straight.update(straight_lines(sw.jobs))
            db.add_sweep(spec_hash=sw.spec_hash, spec=sw.spec, source=sw.source, at=_now())
            counts = run_sweep(sw.jobs, db, spec_hash=sw.spec_hash, workers=workers,
                               label=sw.source, progress=sys.stderr.isatty())
            failed += counts.failed
            keys += [j.key for j in sw.jobs]
        table = rank_table(rank_rows(db.conn, keys, straight))
    finally:
        db.close()
    if as_json:
        print(json.dumps(table))
    else:
        print(format_rank(table))
    if plot is not None:
        _plot(table, plot)
        print(f"robosim rank: wrote {plot}", file=sys.stderr)
    return 1 if failed else 0
