"""What the map metrics cost: whole runs of a paper scene, plain and with the metrics sampled every
10 control steps (the ground truth computed once, the grid recording its conflict, the final
metrics), alternated in the same process; best of R each, and their ratio. Beside it the same
cost accounted piece by piece (the truth, the samples, the final metrics, each timed on its own,
over the plain run), and the grid update with and without the conflict recorded.

    python -m perf.bench_metrics [--world paper/07] [--repeat R] [--every N]

Times are CPU time of this process (``time.process_time``): on a shared machine the wall clock
counts the time other jobs hold the cores, CPU time does not (caches are still shared, so read
the ratios, measured side by side, not the seconds).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from robosim.argtypes import positive_int
from robosim.evidence.metrics import grid_metrics
from robosim.sim.evaluation import evaluate
from robosim.sim.simulation import Simulation, make_grid, run
from robosim.sim.trace import TraceRecorder
from robosim.world.loading import load_world
from robosim.world.truth import world_truth

CASES = (("reactive", 0.8), ("reactive", 0.1), ("planner", 0.8), ("planner", 0.1))
#: The suite's smoke sizes (that it runs, not how fast): one case, runs cut at 10 s simulated.
SMOKE = {"repeat": 1, "cases": (("reactive", 0.8),), "max_time_s": 10.0, "samples": 10}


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


def measure(*, world: str = "paper/07", repeat: int = 5, every: int = 10,
            cases: tuple[tuple[str, float], ...] = CASES, max_time_s: float | None = None,
            samples: int = 1000) -> dict:
    """Per (controller, cell m) of ``cases``: the plain run's CPU seconds (best of ``repeat``),
    the run with the metrics every ``every`` steps over it (measured, and accounted from the
    pieces: the truth's time and one sample's, the best of 3 blocks of ``samples``), and the
    update recording the conflict over the plain update; runs cut at ``max_time_s`` of
    simulated time when given."""
    base = load_world(world)
    figures: dict[str, float] = {}
    ratios: dict[str, float] = {}
    steps_of: dict[str, int] = {}
    for controller, cell in cases:
        w = base.with_overrides(cell_size=cell, controller=controller, max_time=max_time_s)
        run(w)  # warm-up: compile and load every kernel once
        evaluate(w, every=every)
        plain, scored = [], []
        for _ in range(repeat):
            plain.append(_cpu(lambda w=w: run(w)))
            scored.append(_cpu(lambda w=w: evaluate(w, every=every)))
        steps = run(w).steps
        truth_s = min(_cpu(lambda w=w: world_truth(w)) for _ in range(repeat))
        sim = Simulation(w, track_conflict=True)
        for _ in range(min(200, steps)):
            sim.advance()
        truth = world_truth(w)
        sample_s = min(_cpu(lambda g=sim.grid, t=truth: [grid_metrics(g, t)
                                                        for _ in range(samples)])
                       for _ in range(3)) / samples
        n_samples = steps // every + 2  # step 0, every N-th, the final metrics
        p, s = min(plain), min(scored)
        key = f"{controller}, {cell:g} m"
        steps_of[key] = steps
        figures[f"{key}, plain run: CPU s"] = p
        figures[f"{key}, run with metrics: CPU s"] = s
        figures[f"{key}, truth: CPU ms"] = truth_s * 1e3
        figures[f"{key}, one sample: CPU us"] = sample_s * 1e6
        ratios[f"{key}, with metrics / plain, measured"] = s / p
        ratios[f"{key}, with metrics / plain, accounted"] = 1 + (truth_s
                                                                 + n_samples * sample_s) / p
        ratios[f"{key}, update recording the conflict / plain"] = _update_ratio(w, repeat)
    return {"figures": figures, "ratios": ratios,
            "info": {"world": world, "repeat": repeat, "every": every, "clock": "cpu",
                     "steps": steps_of, "max_time_s": max_time_s}}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="paper/07")
    ap.add_argument("--repeat", type=positive_int, default=5, help="best of R (default 5)")
    ap.add_argument("--every", type=positive_int, default=10)
    a = ap.parse_args(argv)
    print(f"{a.world}: CPU time, best of {a.repeat}, alternated; metrics every {a.every} steps",
          flush=True)
    res = measure(world=a.world, repeat=a.repeat, every=a.every)
    f, r = res["figures"], res["ratios"]
    print(f"{'controller':<10} {'cell m':>6} {'steps':>6} {'plain s':>8} {'measured':>9} "
          f"{'accounted':>9} {'truth ms':>8} {'sample us':>9} {'update+K':>8}")
    for controller, cell in CASES:
        k = f"{controller}, {cell:g} m"
        print(f"{controller:<10} {cell:>6g} {res['info']['steps'][k]:>6} "
              f"{f[f'{k}, plain run: CPU s']:>8.3f} "
              f"{r[f'{k}, with metrics / plain, measured'] - 1:>+9.1%} "
              f"{r[f'{k}, with metrics / plain, accounted'] - 1:>+9.1%} "
              f"{f[f'{k}, truth: CPU ms']:>8.1f} {f[f'{k}, one sample: CPU us']:>9.1f} "
              f"{r[f'{k}, update recording the conflict / plain'] - 1:>+8.1%}")
    print("measured: whole runs with metrics over plain runs, less 1; accounted: (truth + samples "
          "x one sample) over the plain run; update+K: the grid update recording the conflict "
          "over the plain update, less 1. Goal: at most +10%.")


if __name__ == "__main__":
    main()
