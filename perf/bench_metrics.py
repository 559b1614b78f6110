"""What the map metrics cost: whole runs of a paper scene, plain and with the metrics sampled every
10 control steps (the ground truth computed once, the grid recording its conflict, the final
metrics), alternated in the same process; best of R each, and their ratio. Also the run with
the conflict recorded alone, and one sample's cost on its own.

    python perf/bench_metrics.py [--world paper/07] [--repeat R] [--every N]

The machine is shared and noisy: read the ratios, measured side by side, not the seconds.
"""

from __future__ import annotations

import argparse
import time

from robosim.evidence.metrics import grid_metrics
from robosim.sim.evaluation import evaluate
from robosim.sim.simulation import Simulation, run
from robosim.world.loading import load_world
from robosim.world.truth import world_truth


def _time(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="paper/07")
    ap.add_argument("--repeat", type=int, default=5, help="best of R (default 5)")
    ap.add_argument("--every", type=int, default=10)
    a = ap.parse_args()
    base = load_world(a.world)
    print(f"{a.world}: whole runs, best of {a.repeat}, alternated; sampled every {a.every} steps")
    print(f"{'controller':<10} {'cell m':>6} {'steps':>6} {'plain s':>8} {'+conflict':>9} "
          f"{'+metrics':>9} {'ratio':>6} {'truth ms':>8} {'sample us':>9}")
    for controller in ("reactive", "planner"):
        for cell in (0.8, 0.1):
            w = base.with_overrides(cell_size=cell, controller=controller)
            run(w)  # warm-up: compile and load every kernel once
            evaluate(w, every=a.every)
            plain, tracked, scored = [], [], []
            for _ in range(a.repeat):
                plain.append(_time(lambda w=w: run(w)))
                tracked.append(_time(lambda w=w: run(w, track_conflict=True)))
                scored.append(_time(lambda w=w: evaluate(w, every=a.every)))
            steps = run(w).steps
            truth_s = min(_time(lambda w=w: world_truth(w)) for _ in range(a.repeat))
            sim = Simulation(w, track_conflict=True)
            for _ in range(200):
                sim.advance()
            truth = world_truth(w)
            n = 2000
            t0 = time.perf_counter()
            for _ in range(n):
                grid_metrics(sim.grid, truth)
            sample_s = (time.perf_counter() - t0) / n
            p, t, s = min(plain), min(tracked), min(scored)
            print(f"{controller:<10} {cell:>6g} {steps:>6} {p:>8.3f} {t / p:>9.3f} "
                  f"{s / p:>9.3f} {s / p - 1:>+6.1%} {truth_s * 1e3:>8.1f} "
                  f"{sample_s * 1e6:>9.1f}")
    print("+conflict, +metrics: run time relative to the plain run; ratio: the metrics' share "
          "added; goal: at most +10%")


if __name__ == "__main__":
    main()
