"""The experiments behind docs/maps.md: no-echo treatments and fusion rules, measured over the
paper's eleven scenes with clean sonars, 5% dropout, specular walls and heavy noise.

Each experiment is a list of ``robosim compare`` runs (the same jobs, through the same spawn
pool); the runs are saved as JSON under ``--out`` and summarised as markdown tables, pooled over
the scenes and seeds: the mean and a 95% Student's t interval over all those runs (runs of one
scene are not independent draws of "a scene", so read the intervals as a measure of spread,
not of generalisation).

    python perf/maps_experiments.py no_echo --controller planner --seeds 0-2 --workers 2
    python perf/maps_experiments.py rules --cells 0.8 --seeds 0-2 --workers 2
    python perf/maps_experiments.py rules --cells 0.4,0.2 --scenarios clean,dropout --seeds 0-1
    python perf/maps_experiments.py no_echo --worlds barn --seeds 0-2   # 10 BARN worlds
    python perf/maps_experiments.py replay --cells 0.8,0.4,0.2 --seeds 0-2

``replay`` compares the rules by fusion alone: per scene and scenario one route is recorded
(DSmH, the planner, seed 0; ``robosim run --save-trace``), then every rule is driven along it
with each seed's sonar noise (``robosim compare SCENE --replay TRACE``); the navigation columns
are then those of the recorded route, the same for every rule.

``--worlds barn`` takes BARN worlds 0, 25, ..., 225 of ``../shared/datasets/barn/barn_dev_250.npz``
(posts of 7.5 cm radius on a 15 cm lattice, 15 cm cells: the planner's benchmark) instead of the
paper's scenes.

Every run is the command ``robosim compare robosim/data/worlds/paper/*.yaml --rules R --seeds S
--controller C --set KEY=VALUE...`` for one row of the tables.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from robosim.benchmarks.compare import build_jobs, parse_seeds, run_compare_job
from robosim.benchmarks.stats import mean_ci
from robosim.sim.batch import run_jobs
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


BARN_NPZ = Path(__file__).resolve().parents[1].parent / "shared/datasets/barn/barn_dev_250.npz"


def _barn_worlds(sets: list[tuple[str, Any]]) -> list[tuple[str, Any]]:
    from robosim.benchmarks.barn import barn_world_dict, load_barn
    from robosim.world.loading import make_world
    from robosim.world.overrides import apply_sets

    barn = load_barn(BARN_NPZ)
    out = []
    for i in range(0, 250, 25):
        d = barn_world_dict(barn, i)
        out.append((d["name"], make_world(apply_sets(d, sets, source="barn"), d["name"], None)))
    return out


def _runs(sets: list[tuple[str, Any]], *, rules: list[str], seeds: list[int],
          controller: str, workers: int, world_set: str = "paper") -> list[dict[str, Any]]:
    if world_set == "barn":
        worlds = _barn_worlds(sets)
    else:
        files = sorted((bundled_root() / "paper").glob("*.yaml"))
        worlds = [(p.stem, load_world_with_sets(p, sets)) for p in files]
    jobs = build_jobs(worlds, rules=rules, seeds=seeds, controller=controller, every=10 ** 9,
                      keep_maps=False, replay=None)
    out = []
    for r in run_jobs(jobs, workers=workers, fn=run_compare_job):
        r.pop("series", None)
        out.append(r)
    return out


def _replay_runs(sets: list[tuple[str, Any]], *, rules: list[str], seeds: list[int],
                 controller: str, workers: int, trace_dir: Path) -> list[dict[str, Any]]:
    from robosim.benchmarks.compare import CompareJob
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
        for rule in rules:
            for seed in seeds:
                w = world.with_overrides(seed=seed, rule=rule, controller=controller)
                jobs.append(CompareJob(world=w.model_dump(mode="json", exclude_none=True),
                                       base_dir=None, label=p.stem, rule=rule, seed=seed,
                                       every=10 ** 9, replay=str(path)))
    out = []
    for r in run_jobs(jobs, workers=workers, fn=run_compare_job):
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("experiment", choices=("no_echo", "rules", "replay"))
    ap.add_argument("--controller", default="planner")
    ap.add_argument("--seeds", default="0-2")
    ap.add_argument("--cells", default="0.8")
    ap.add_argument("--rules", default="dsmh,dempster,pcr5,logodds")
    ap.add_argument("--scenarios", default="clean,dropout,specular,noise")
    ap.add_argument("--treatments", default="paper,discount,ignore")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--worlds", choices=("paper", "barn"), default="paper")
    ap.add_argument("--out", type=Path, default=Path("perf/results"))
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    seeds = parse_seeds(a.seeds)
    rows = []
    computed = 0.0
    cells = a.cells
    if a.worlds == "barn" and cells == "0.8":
        cells = "0.15"  # BARN's own cell (its posts' lattice)
    for scen in a.scenarios.split(","):
        for cell in (float(c) for c in cells.split(",")):
            if a.experiment == "no_echo":
                variants = [(t, TREATMENTS[t], ["dsmh"]) for t in a.treatments.split(",")]
            elif a.experiment == "replay":
                variants = [("all", TREATMENTS["paper"], a.rules.split(","))]
            else:
                variants = [(r, TREATMENTS["paper"], [r]) for r in a.rules.split(",")]
            for name, extra, rules in variants:
                sets = [*SCENARIOS[scen], *extra, ("grid.cell_size", cell)]
                key = f"{a.experiment}_{a.controller}_{scen}_{cell:g}_{name}_{a.seeds}"
                if a.worlds == "barn":
                    key = "barn_" + key
                path = a.out / f"{key}.json"
                if path.exists():
                    runs = json.loads(path.read_text())
                else:
                    t1 = time.perf_counter()
                    if a.experiment == "replay":
                        runs = _replay_runs(sets, rules=rules, seeds=seeds,
                                            controller=a.controller, workers=a.workers,
                                            trace_dir=a.out / "traces")
                    else:
                        runs = _runs(sets, rules=rules, seeds=seeds, controller=a.controller,
                                     workers=a.workers, world_set=a.worlds)
                    computed += time.perf_counter() - t1
                    path.write_text(json.dumps(runs, default=float))
                label = SCENARIO_TEXT[scen] + (f", {cell:g} m" if "," in cells else "")
                if a.experiment == "replay":
                    for rule in rules:
                        rows.append((label, rule, pooled([r for r in runs
                                                          if r["rule"] == rule])))
                else:
                    rows.append((label, name, pooled(runs)))
    head = ("scenario", "no echo" if a.experiment == "no_echo" else "rule")
    print(table(rows, head))
    scenes = "10 BARN worlds" if a.worlds == "barn" else "11 scenes"
    print(f"\n{len(seeds)} seeds ({a.seeds}) x {scenes} per row, controller {a.controller}; "
          f"mean ± half-width of the 95% t interval over the runs; computed in "
          f"{computed:.0f} s wall clock on a shared 2-core machine (0: read from --out)")


if __name__ == "__main__":
    main()
