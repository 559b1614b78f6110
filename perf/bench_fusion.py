"""Fusion throughput: whole-grid fusion of a 1000 x 1000 grid, in cell updates per second, beside
a plain numpy copy of the same arrays measured in the same run (ratio = fusion rate / copy
rate; goal >= 0.5); then the time to update a grid from one full 16-sonar ring at 0.8 m and at
0.1 m cells.

Two layouts of the same (1000, 1000, 3) masses: "planes", the grid's own (three contiguous
planes, ``evidence.plane_masses``), and "interleaved" (an ordinary C-contiguous array), each
against a copy of arrays of its own layout. One thread throughout.

    python perf/bench_fusion.py [--repeat R]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from _args import positive_int

from robosim import evidence, pioneer
from robosim.evidence.grid import EvidenceGrid


def best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def random_masses(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    w = rng.random((*shape, 3)) ** 2
    return w / w.sum(axis=-1, keepdims=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=positive_int, default=5, help="best of R (default 5)")
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    n = 1000 * 1000
    inter = [random_masses(rng, (1000, 1000)) for _ in range(2)]
    planes = []
    for m in inter:
        p = evidence.plane_masses((1000, 1000))
        p[...] = m
        planes.append(p)
    for layout, (prev, new), out in (
            ("planes", planes, evidence.plane_masses((1000, 1000))),
            ("interleaved", inter, np.empty_like(inter[0]))):
        t_copy = best_of(lambda o=out, p=prev: np.copyto(o, p), a.repeat)
        print(f"whole-grid fusion, 1000 x 1000 cells, {layout} "
              f"(copy: {n / t_copy / 1e6:.1f} M cells/s)")
        print(f"  {'rule':<10} {'M cells/s':>10} {'vs copy':>8}")
        for rule in ("dsmh", "dempster", "pcr5", "logodds"):
            evidence.combine(prev, new, rule, out=out)  # warm up (compiles on first use)
            t = best_of(lambda r=rule, p=prev, q=new, o=out: evidence.combine(p, q, r, out=o),
                        a.repeat)
            print(f"  {rule:<10} {n / t / 1e6:>10.1f} {t_copy / t:>8.2f}")

    print("\none full 16-sonar ring into the grid (a 16 x 12 m field)")
    poses = pioneer.sonar_world_poses(8.0, 6.0, 0.4)
    for ranges, what in ((np.full(16, 2.5), "echoes at 2.5 m"),
                         (np.full(16, np.inf), "no echo (empties to 4.8 m)")):
        for cell in (0.8, 0.1):
            g = EvidenceGrid(width_m=16.0, height_m=12.0, cell_size_m=cell)
            g.update(poses, ranges)  # warm up
            reps = 200

            def ring(g=g, r=ranges, reps=reps):
                for _ in range(reps):
                    g.update(poses, r)

            t = best_of(ring, a.repeat)
            cells = g.update(poses, ranges)
            print(f"  {what:<28} {cell:>4} m cells: {t / reps * 1e6:8.1f} us per ring, "
                  f"{cells:6d} cell fusions")


if __name__ == "__main__":
    main()
