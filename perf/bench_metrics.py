"""What the map metrics cost: whole runs of a paper scene, plain and with the metrics sampled every
10 control steps (the ground truth computed once, the grid recording its conflict, the final
metrics), alternated in the same process; best of R each, and their ratio. Beside it the same
cost accounted piece by piece (the truth, the samples, the final metrics, each timed on its own,
over the plain run), and the grid update with and without the conflict recorded.

    python perf/bench_metrics.py [--world paper/07] [--repeat R] [--every N]

Times are CPU time of this process (``time.process_time``): on a shared machine the wall clock
counts the time other jobs hold the cores, CPU time does not (caches are still shared, so read
the ratios, measured side by side, not the seconds).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _args import positive_int

from robosim.evidence.metrics import grid_metrics
from robosim.sim.evaluation import evaluate
from robosim.sim.simulation import Simulation, make_grid, run
from robosim.sim.trace import TraceRecorder
from robosim.world.loading import load_world
from robosim.world.truth import world_truth


def _cpu(fn) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def _update_ratio(world, repeat: int) -> float:
    """CPU time of fusing a run's recorded readings with the conflict recorded, over without
    (best of ``repeat`` each, alternated)."""
    rec = TraceRecorder()
    run(world, on_step=rec)
    tr = rec.trace()
    poses = [np.ascontiguousarray(p) for p in tr.sonar_poses]
    ranges = [np.ascontiguousarray(r) for r in tr.ranges_m]

    def fuse(track: bool) -> None:
        g = make_grid(world, track_conflict=track)
        for p, r in zip(poses, ranges, strict=True):
            g.update_unchecked(p, r)

    fuse(True)
    fuse(False)
    off, on = [], []
    for _ in range(repeat):
        off.append(_cpu(lambda: fuse(False)))
        on.append(_cpu(lambda: fuse(True)))
    return min(on) / min(off)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="paper/07")
    ap.add_argument("--repeat", type=positive_int, default=5, help="best of R (default 5)")
    ap.add_argument("--every", type=positive_int, default=10)
    a = ap.parse_args()
    base = load_world(a.world)
    print(f"{a.world}: CPU time, best of {a.repeat}, alternated; metrics every {a.every} steps")
    print(f"{'controller':<10} {'cell m':>6} {'steps':>6} {'plain s':>8} {'measured':>9} "
          f"{'accounted':>9} {'truth ms':>8} {'sample us':>9} {'update+K':>8}")
    for controller in ("reactive", "planner"):
        for cell in (0.8, 0.1):
            w = base.with_overrides(cell_size=cell, controller=controller)
            run(w)  # warm-up: compile and load every kernel once
            evaluate(w, every=a.every)
            plain, scored = [], []
            for _ in range(a.repeat):
                plain.append(_cpu(lambda w=w: run(w)))
                scored.append(_cpu(lambda w=w: evaluate(w, every=a.every)))
            steps = run(w).steps
            truth_s = min(_cpu(lambda w=w: world_truth(w)) for _ in range(a.repeat))
            sim = Simulation(w, track_conflict=True)
            for _ in range(min(200, steps)):
                sim.advance()
            truth = world_truth(w)
            n = 1000
            sample_s = min(_cpu(lambda g=sim.grid, t=truth, n=n: [grid_metrics(g, t)
                                                                   for _ in range(n)])
                           for _ in range(3)) / n
            samples = steps // a.every + 2  # step 0, every N-th, the final metrics
            p, s = min(plain), min(scored)
            accounted = (truth_s + samples * sample_s) / p
            print(f"{controller:<10} {cell:>6g} {steps:>6} {p:>8.3f} {s / p - 1:>+9.1%} "
                  f"{accounted:>+9.1%} {truth_s * 1e3:>8.1f} {sample_s * 1e6:>9.1f} "
                  f"{_update_ratio(w, a.repeat) - 1:>+8.1%}")
    print("measured: whole runs with metrics over plain runs, less 1; accounted: (truth + samples "
          "x one sample) over the plain run; update+K: the grid update recording the conflict "
          "over the plain update, less 1. Goal: at most +10%.")


if __name__ == "__main__":
    main()
