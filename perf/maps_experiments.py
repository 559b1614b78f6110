"""The experiments behind docs/maps.md: no-echo treatments and fusion rules, measured over the
paper's eleven scenes, BARN worlds and the deep problems of a Moving AI maze, with clean sonars,
5% dropout, specular walls and heavy noise.

Each experiment is a list of ``robosim compare`` runs (the same jobs, through the same spawn
pool: every missing run of one invocation in one pool); the runs are cached as JSON under
``--out``, a file per rule, treatment, scenario and cell (so the DSmH row of ``rules`` and the
paper's row of ``no_echo`` are one group, run once), and summarised as markdown tables pooled
over the worlds and seeds: the mean and a 95% Student's t interval over all those runs (runs of
one scene are not independent draws of "a scene", so read the intervals as a measure of spread,
not of generalisation). ``rules`` and ``replay`` also print each rule's difference from DSmH
(``--paired``), paired by world and seed, with the t interval of the differences;
``no_echo`` the paper's treatment minus each other treatment, the same way.

    python -m perf.maps_experiments no_echo --controller planner --seeds 0-2 --workers 2
    python -m perf.maps_experiments rules --cells 0.8,0.4,0.2 --seeds 0-2 --workers 2
    python -m perf.maps_experiments no_echo --worlds barn --seeds 0-2      # 10 BARN worlds
    python -m perf.maps_experiments rules --worlds movingai --n-worlds 9 --seeds 0-2
    python -m perf.maps_experiments replay --cells 0.8,0.4,0.2 --seeds 0-2

``replay`` compares the rules by fusion alone: per scene and scenario one route is recorded
(DSmH, the planner, seed 0; ``robosim run --save-trace``), then every rule is driven along it
with each seed's sonar noise (``robosim compare SCENE --replay TRACE``); the navigation columns
are then those of the recorded route, the same for every rule.

``--worlds barn`` takes ``--n-worlds`` worlds spread evenly over the 250 of
``../shared/datasets/barn/barn_dev_250.npz`` (indices 0, 25, ..., 225 for 10), as ``robosim
bench barn`` runs them (its sonar fan of 5 rays over 8°, 15 cm cells, an inverse model whose range
error is one cell); ``--worlds barn-default`` the same worlds with robosim's default sonar (the
first version of this study). ``--worlds movingai`` takes ``--n-worlds`` of the 90 deep problems
of ``maze-32-32-4`` (``robosim bench movingai maze-32-32-4.map maze-32-32-4-random-1.scen
--min-backtrack 8``, numbered as it numbers them; 0, 10, ..., 80 for 9), each as that command
runs it (1 m map cells, 25 cm grid cells, its time limit).

Every run is the job ``robosim compare WORLD... --rules R --seeds S --controller C --set
KEY=VALUE...`` runs for one row of the tables.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from robosim.argtypes import controllers, names_from, positive_float, positive_int
from robosim.experiments.compare import build_jobs, compare_runs, parse_rules
from robosim.experiments.runner import EngineOptions
from robosim.experiments.spec import parse_seeds
from robosim.experiments.stats import mean_ci
from robosim.world.bundled import bundled_root
from robosim.world.overrides import load_world_with_sets

SCENARIOS: dict[str, list[tuple[str, Any]]] = {
    "clean": [],
    "dropout": [("sonar.dropout", 0.05)],
    "specular": [("sonar.specular", True)],
    "noise": [("sonar.noise_std", 0.1), ("sonar.noise_prop", 0.1)],
}
SCENARIO_TEXT = {"clean": "clean sonars", "dropout": "5% dropout",
                 "specular": "specular walls (70°)", "noise": "heavy noise (σ 0.1 m + 10%)"}
TREATMENTS: dict[str, list[tuple[str, Any]]] = {
    "paper": [("grid.no_echo", "paper")],
    "discount": [("grid.no_echo", "discount"), ("grid.no_echo_discount", 0.5)],
    "ignore": [("grid.no_echo", "ignore")],
}
COLUMNS = ("success", "coverage", "false_free_rate", "unobservable_decided_empty",
           "false_obstacle_rate", "accuracy", "brier", "log_loss", "mean_conflict")


DATA = Path(__file__).resolve().parents[1].parent / "shared/datasets"
BARN_NPZ = DATA / "barn/barn_dev_250.npz"
MOVINGAI_MAP = DATA / "movingai/maps/maze-32-32-4.map"
MOVINGAI_SCEN = DATA / "movingai/scen/maze-32-32-4-random-1.scen"
#: ``robosim bench movingai MAP SCEN --min-backtrack 8``: the 90 deep problems of the maze.
MOVINGAI_MIN_BACKTRACK = 8.0
#: The worlds each set holds, and the grid cell (m) it is run at when ``--cells`` is not given:
#: the paper's 80 cm; BARN's 15 cm (its posts' lattice, ``robosim bench barn``); a quarter of
#: the maze's 1 m map cell (``robosim bench movingai``).
WORLD_SETS = {"paper": (11, 0.8), "barn": (250, 0.15), "barn-default": (250, 0.15),
              "movingai": (90, 0.25)}


def picked(total: int, n: int) -> list[int]:
    """``n`` indices spread evenly over ``range(total)`` (all of them when ``n >= total``):
    ``i * total // n``, so BARN's 250 worlds give 0, 25, ..., 225 and the maze's 90 problems
    0, 9, ..., 81 for ``n = 10``."""
    if n >= total:
        return list(range(total))
    return [i * total // n for i in range(n)]


def _barn_worlds(sets: list[tuple[str, Any]], indices: list[int], *, bench: bool,
                 controller: str) -> list[tuple[str, Any]]:
    """BARN worlds ``indices`` of ``barn_dev_250.npz`` with ``sets`` applied. ``bench``: as
    ``robosim bench barn`` runs them (its sonar fan, an inverse model whose range error is one
    cell); otherwise robosim's default sonar (the first version of this study)."""
    from robosim.benchmarks.barn import barn_world_dict, load_barn
    from robosim.benchmarks.barn_bench import bench_world_dict
    from robosim.world.loading import make_world
    from robosim.world.overrides import apply_sets

    barn = load_barn(BARN_NPZ)
    out = []
    for i in indices:
        d = (bench_world_dict(barn, i, controller=controller) if bench
             else barn_world_dict(barn, i))
        out.append((d["name"], make_world(apply_sets(d, sets, source="barn"), d["name"], None)))
    return out


def _movingai_worlds(sets: list[tuple[str, Any]], indices: list[int], *,
                     controller: str) -> list[tuple[str, Any]]:
    """The deep maze problems ``indices`` (numbered 0-89 as ``robosim bench movingai ...
    --min-backtrack 8`` numbers them), each as that command runs it, with ``sets`` applied."""
    from robosim.benchmarks.movingai import bench_problems
    from robosim.world.loading import make_world
    from robosim.world.overrides import apply_sets

    problems = bench_problems(MOVINGAI_MAP, MOVINGAI_SCEN, min_backtrack=MOVINGAI_MIN_BACKTRACK,
                              controller=controller)
    out = []
    for k in indices:
        _, d, _ = problems[k]
        out.append((d["name"], make_world(apply_sets(d, sets, source="movingai"), d["name"],
                                          None)))
    return out


def _worlds(sets: list[tuple[str, Any]], *, world_set: str, n_worlds: int,
            controller: str) -> list[tuple[str, Any]]:
    """(label, World) of the set ``world_set`` with ``sets`` applied."""
    total, _ = WORLD_SETS[world_set]
    if world_set == "paper":
        files = sorted((bundled_root() / "paper").glob("*.yaml"))
        return [(p.stem, load_world_with_sets(p, sets)) for p in files]
    indices = picked(total, n_worlds)
    if world_set == "movingai":
        return _movingai_worlds(sets, indices, controller=controller)
    return _barn_worlds(sets, indices, bench=world_set == "barn", controller=controller)


def _replay_runs(sets: list[tuple[str, Any]], *, rules: list[str], seeds: list[int],
                 controller: str, workers: int, trace_dir: Path) -> list[dict[str, Any]]:
    from robosim.sim.simulation import run
    from robosim.sim.trace import TraceRecorder

    trace_dir.mkdir(parents=True, exist_ok=True)
    files = sorted((bundled_root() / "paper").glob("*.yaml"))
    jobs = []
    for p in files:
        world = load_world_with_sets(p, sets)
        tag = "_".join(f"{k}={v}" for k, v in sets).replace("/", "_")
        path = trace_dir / f"{p.stem}_{tag}.npz"
        if not path.exists():
            rec = TraceRecorder()
            run(world.with_overrides(seed=0, rule="dsmh", controller=controller), on_step=rec)
            rec.trace().save(path)
        jobs += build_jobs([(p.stem, world)], rules=rules, seeds=seeds, controller=controller,
                           every=10 ** 9, keep_maps=False, replay=str(path))
    out = []
    for r in compare_runs(jobs, EngineOptions(workers=workers)):
        r.pop("series", None)
        out.append(r)
    return out


def pooled(runs: list[dict[str, Any]]) -> dict[str, dict[str, float]]:
    """Mean and 95% t interval of each column over every run given."""
    out = {"success": mean_ci(float(r["summary"]["success"]) for r in runs)}
    for c in COLUMNS[1:]:
        out[c] = mean_ci(r["final"][c] for r in runs)
    return out


def _fmt(s: dict[str, float], digits: int = 3) -> str:
    if s["n"] == 0:
        return "-"
    if s["n"] == 1:
        return f"{s['mean']:.{digits}f}"
    return f"{s['mean']:.{digits}f} ± {(s['hi'] - s['lo']) / 2:.{digits}f}"


def table(rows: list[tuple[str, str, dict[str, dict[str, float]]]], heads: tuple[str, str]
          ) -> str:
    names = ("success", "coverage", "false-free rate", "unobs. empty", "false-obstacle",
             "accuracy", "Brier", "log loss", "conflict")
    out = [f"| {heads[0]} | {heads[1]} | " + " | ".join(names) + " |",
           "|" + "---|" * (len(names) + 2)]
    for a, b, p in rows:
        cells = [_fmt(p[c], 1 if c == "unobservable_decided_empty" else 3) for c in COLUMNS]
        out.append(f"| {a} | {b} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def paired(runs: list[dict[str, Any]], base: str, other: str
           ) -> dict[str, dict[str, float]]:
    """Mean and 95% t interval of ``base`` minus ``other`` over the runs of the two rules
    paired by world and seed (the same scene and the same seed's noise), per column: tighter
    than comparing the two pooled intervals, since the scenes' own spread cancels."""
    by = {(r["label"], r["seed"], r["rule"]): r for r in runs}
    pairs = [(by[(w, s, base)], by[(w, s, other)]) for (w, s, rule) in by
             if rule == base and (w, s, other) in by]

    def diff(a: Any, b: Any) -> float | None:
        if a is None or b is None:
            return None
        return float(a) - float(b)

    out = {"success": mean_ci(float(a["summary"]["success"]) - float(b["summary"]["success"])
                              for a, b in pairs)}
    for c in COLUMNS[1:]:
        out[c] = mean_ci(diff(a["final"][c], b["final"][c]) for a, b in pairs)
    return out


#: Which way is better for each column (+1 higher, -1 lower, 0 neither: the conflict met is a
#: property of the rule, not a quality).
BETTER = {"success": 1, "coverage": 1, "false_free_rate": -1, "unobservable_decided_empty": -1,
          "false_obstacle_rate": -1, "accuracy": 1, "brier": -1, "log_loss": -1,
          "mean_conflict": 0}


def verdicts(prows: list[tuple[str, str, dict[str, dict[str, float]]]]) -> str:
    """A markdown table counting, per column and per rule compared, the rows where the paired
    difference's 95% interval lies wholly on the better side ("wins"), wholly on the worse side
    ("loses"), or holds 0 ("within noise", also when every difference is 0)."""
    others = list(dict.fromkeys(name for _, name, _ in prows))
    out = ["| column | " + " | ".join(f"{o}: wins / loses / within noise" for o in others)
           + " |", "|" + "---|" * (len(others) + 1)]
    names = dict(zip(COLUMNS, ("success", "coverage", "false-free rate", "unobs. empty",
                               "false-obstacle", "accuracy", "Brier", "log loss"), strict=False))
    for c in COLUMNS:
        if not BETTER[c]:
            continue
        cells = []
        for o in others:
            w = lose = noise = 0
            for _, name, p in prows:
                if name != o or p[c]["n"] == 0:
                    continue
                lo, hi = p[c]["lo"], p[c]["hi"]
                if p[c]["n"] < 2 or lo != lo or lo <= 0.0 <= hi:
                    noise += 1
                elif (lo > 0) == (BETTER[c] > 0):
                    w += 1
                else:
                    lose += 1
            cells.append(f"{w} / {lose} / {noise}")
        out.append(f"| {names[c]} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def _cache_key(a: argparse.Namespace, scen: str, cell: float, treatment: str, rule: str) -> str:
    """One group of runs (one rule, one treatment, one scenario and cell, every world and seed):
    a no-echo row with DSmH and the paper's treatment is the rules row of DSmH, run once."""
    head = "" if a.worlds == "paper" else f"{a.worlds}{a.n_worlds}_"
    return f"{head}{a.controller}_{scen}_{cell:g}_{treatment}_{rule}_{a.seeds}"


def _seed_spec(text: str) -> str:
    """``--seeds``: the text as given (it names the cached files), once it reads as seeds."""
    try:
        parse_seeds(text, unique=True)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _rule_list(text: str) -> str:
    """``--rules``: the text as given, once every name is a fusion rule robosim knows."""
    try:
        parse_rules(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _cell_list(text: str) -> str:
    """``--cells``: the text as given, once each comma-separated cell is a finite number > 0."""
    for part in text.split(","):
        positive_float(part)
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("experiment", choices=("no_echo", "rules", "replay"))
    ap.add_argument("--controller", type=controllers, default="planner")
    ap.add_argument("--seeds", type=_seed_spec, default="0-2")
    ap.add_argument("--cells", type=_cell_list, default=None,
                    help="grid cells, m, comma-separated (default: the world set's own: paper "
                         "0.8, barn 0.15, movingai 0.25)")
    ap.add_argument("--rules", type=_rule_list, default="dsmh,dempster,pcr5,logodds")
    ap.add_argument("--scenarios", type=names_from(SCENARIOS),
                    default="clean,dropout,specular,noise")
    ap.add_argument("--treatments", type=names_from(TREATMENTS), default="paper,discount,ignore")
    ap.add_argument("--workers", type=positive_int, default=2)
    ap.add_argument("--worlds", choices=tuple(WORLD_SETS), default="paper",
                    help="paper: the 11 scenes; barn: BARN worlds as `robosim bench barn` runs "
                         "them; barn-default: the same with robosim's default sonar; movingai: "
                         "the deep problems of maze-32-32-4 as `robosim bench movingai ... "
                         "--min-backtrack 8` runs them")
    ap.add_argument("--n-worlds", type=positive_int, default=10,
                    help="BARN worlds or maze problems, spread evenly over the set (default 10)")
    ap.add_argument("--paired", default="dsmh",
                    help="also print this rule minus each other, paired by world and seed "
                         "(no_echo: the paper's treatment minus each other; '' for none)")
    ap.add_argument("--out", type=Path, default=Path("perf/results"))
    a = ap.parse_args()
    if a.experiment == "replay" and a.worlds != "paper":
        ap.error("replay runs on the paper's scenes only")
    a.out.mkdir(parents=True, exist_ok=True)
    seeds = parse_seeds(a.seeds, unique=True)
    cells_text = a.cells or f"{WORLD_SETS[a.worlds][1]:g}"
    cells = [float(c) for c in cells_text.split(",")]
    # (label, variant, path, sets, rules): a table row each, except replay (a row per rule).
    groups: list[tuple[str, str, Path, list[tuple[str, Any]], list[str]]] = []
    for scen in a.scenarios.split(","):
        for cell in cells:
            label = SCENARIO_TEXT[scen] + (f", {cell:g} m" if len(cells) > 1 else "")
            if a.experiment == "no_echo":
                variants = [(t, t, "dsmh") for t in a.treatments.split(",")]
            elif a.experiment == "rules":
                variants = [(r, "paper", r) for r in a.rules.split(",")]
            else:
                variants = [("all", "paper", "all")]
            for name, treatment, rule in variants:
                sets = [*SCENARIOS[scen], *TREATMENTS[treatment], ("grid.cell_size", cell)]
                if a.worlds == "barn" and cell != WORLD_SETS["barn"][1]:
                    sets.append(("grid.eps", cell))  # the bench's range error: one cell
                if a.experiment == "replay":
                    path = a.out / f"replay_{a.controller}_{scen}_{cell:g}_all_{a.seeds}.json"
                    rules = a.rules.split(",")
                else:
                    path = a.out / f"{_cache_key(a, scen, cell, treatment, rule)}.json"
                    rules = [rule]
                groups.append((label, name, path, sets, rules))

    t0 = time.perf_counter()
    missing = [g for g in groups if not g[2].exists()]
    if a.experiment == "replay":
        for _, _, path, sets, rules in missing:
            runs = _replay_runs(sets, rules=rules, seeds=seeds, controller=a.controller,
                                workers=a.workers, trace_dir=a.out / "traces")
            path.write_text(json.dumps(runs, default=float))
    elif missing:
        # Every missing group's jobs through one pool: the workers start (and load the compiled
        # code) once, and the pool stays busy across groups.
        jobs, owner = [], []
        for k, (_, _, _, sets, rules) in enumerate(missing):
            worlds = _worlds(sets, world_set=a.worlds, n_worlds=a.n_worlds,
                             controller=a.controller)
            new = build_jobs(worlds, rules=rules, seeds=seeds, controller=a.controller,
                             every=10 ** 9, keep_maps=False, replay=None)
            jobs += new
            owner += [k] * len(new)
        print(f"running {len(jobs)} runs in {len(missing)} groups", file=sys.stderr)
        results: list[list[dict[str, Any]]] = [[] for _ in missing]
        for k, r in zip(owner, compare_runs(jobs, EngineOptions(workers=a.workers)),
                        strict=True):
            r.pop("series", None)
            results[k].append(r)
        for g, runs in zip(missing, results, strict=True):
            g[2].write_text(json.dumps(runs, default=float))
    computed = time.perf_counter() - t0 if missing else 0.0

    rows = []
    everything: dict[str, list[dict[str, Any]]] = {}
    for label, name, path, _, rules in groups:
        runs = json.loads(path.read_text())
        # no_echo pairs treatments, not rules: each run is tagged with its treatment.
        tagged = [{**r, "rule": name} for r in runs] if a.experiment == "no_echo" else runs
        everything.setdefault(label, []).extend(tagged)
        if a.experiment == "replay":
            rows += [(label, rule, pooled([r for r in runs if r["rule"] == rule]))
                     for rule in rules]
        else:
            rows.append((label, name, pooled(runs)))
    head = ("scenario", "no echo" if a.experiment == "no_echo" else "rule")
    print(table(rows, head))
    n_w = WORLD_SETS[a.worlds][0] if a.worlds == "paper" else min(a.n_worlds,
                                                                   WORLD_SETS[a.worlds][0])
    scenes = {"paper": "11 scenes", "barn": f"{n_w} BARN worlds (bench settings)",
              "barn-default": f"{n_w} BARN worlds (default sonar)",
              "movingai": f"{n_w} deep maze problems"}[a.worlds]
    print(f"\n{len(seeds)} seeds ({a.seeds}) x {scenes} per row, controller {a.controller}; "
          f"mean ± half-width of the 95% t interval over the runs; computed in "
          f"{computed:.0f} s wall clock on a shared 2-core machine (0: read from --out)")
    rules = a.rules.split(",")
    if a.experiment == "no_echo" and a.paired:
        # The treatments against the paper's, run by run (same world, same seed, DSmH).
        a.paired, rules = "paper", a.treatments.split(",")
    if a.paired and a.paired in rules:
        prows = [(label, f"{a.paired} − {other}", paired(runs, a.paired, other))
                 for label, runs in everything.items() for other in rules if other != a.paired]
        print()
        print(table(prows, ("scenario", "difference")))
        print(f"\n{a.paired} minus each other, paired by world and seed: mean ± half-width of "
              "the 95% t interval of the differences (an interval that holds 0: within noise)")
        print()
        print(verdicts(prows))
        print(f"\nrows (scenario x cell) where {a.paired} is better / worse than the other, or "
              "within noise, by the paired interval above")


if __name__ == "__main__":
    main()
