"""Fusion throughput: whole-grid fusion of a 1000 x 1000 grid, in cell updates per second, beside
a plain numpy copy of the same arrays measured in the same run (ratio = fusion rate / copy
rate; goal >= 0.5); then the time to update a grid from one full 16-sonar ring at 0.8 m and at
0.1 m cells.

Two layouts of the same (1000, 1000, 3) masses: "planes", the grid's own (three contiguous
planes, ``evidence.plane_masses``), and "interleaved" (an ordinary C-contiguous array), each
against a copy of arrays of its own layout. One thread throughout.

    python -m perf.bench_fusion [--repeat R]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from robosim import evidence, pioneer
from robosim.argtypes import positive_int
from robosim.evidence.grid import EvidenceGrid

RULES = ("dsmh", "dempster", "pcr5", "logodds")
#: The suite's smoke sizes: that it runs, not how fast.
SMOKE = {"repeat": 1, "side": 50, "ring_reps": 2}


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


def measure(*, repeat: int = 5, side: int = 1000, ring_reps: int = 200) -> dict:
    """Whole-grid fusion of a ``side`` x ``side`` grid (M cells/s, best of ``repeat``) beside a
    copy of the same arrays, per layout and rule; then microseconds per ring update (best of
    ``repeat`` blocks of ``ring_reps`` updates) at 0.8 and 0.1 m cells."""
    rng = np.random.default_rng(0)
    n = side * side
    inter = [random_masses(rng, (side, side)) for _ in range(2)]
    planes = []
    for m in inter:
        p = evidence.plane_masses((side, side))
        p[...] = m
        planes.append(p)
    figures: dict[str, float] = {}
    ratios: dict[str, float] = {}
    for layout, (prev, new), out in (
            ("planes", planes, evidence.plane_masses((side, side))),
            ("interleaved", inter, np.empty_like(inter[0]))):
        t_copy = best_of(lambda o=out, p=prev: np.copyto(o, p), repeat)
        figures[f"{layout}, copy: M cells/s"] = n / t_copy / 1e6
        for rule in RULES:
            evidence.combine(prev, new, rule, out=out)  # warm up (compiles on first use)
            t = best_of(lambda r=rule, p=prev, q=new, o=out: evidence.combine(p, q, r, out=o),
                        repeat)
            figures[f"{layout}, {rule}: M cells/s"] = n / t / 1e6
            ratios[f"{layout}, {rule} / copy"] = t_copy / t
    cell_fusions: dict[str, int] = {}
    poses = pioneer.sonar_world_poses(8.0, 6.0, 0.4)
    for ranges, what in ((np.full(16, 2.5), "echoes at 2.5 m"),
                         (np.full(16, np.inf), "no echo (empties to 4.8 m)")):
        for cell in (0.8, 0.1):
            g = EvidenceGrid(width_m=16.0, height_m=12.0, cell_size_m=cell)
            g.update(poses, ranges)  # warm up

            def ring(g=g, r=ranges, reps=ring_reps):
                for _ in range(reps):
                    g.update(poses, r)

            t = best_of(ring, repeat)
            key = f"ring, {what}, {cell:g} m cells"
            figures[f"{key}: us per ring"] = t / ring_reps * 1e6
            cell_fusions[key] = int(g.update(poses, ranges))
    return {"figures": figures, "ratios": ratios,
            "info": {"repeat": repeat, "side_cells": side, "ring_reps": ring_reps,
                     "clock": "wall", "cell_fusions": cell_fusions}}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=positive_int, default=5, help="best of R (default 5)")
    a = ap.parse_args(argv)
    res = measure(repeat=a.repeat)
    f, r = res["figures"], res["ratios"]
    for layout in ("planes", "interleaved"):
        print(f"whole-grid fusion, 1000 x 1000 cells, {layout} "
              f"(copy: {f[f'{layout}, copy: M cells/s']:.1f} M cells/s)")
        print(f"  {'rule':<10} {'M cells/s':>10} {'vs copy':>8}")
        for rule in RULES:
            print(f"  {rule:<10} {f[f'{layout}, {rule}: M cells/s']:>10.1f} "
                  f"{r[f'{layout}, {rule} / copy']:>8.2f}")
    print("\none full 16-sonar ring into the grid (a 16 x 12 m field)")
    for key, cells in res["info"]["cell_fusions"].items():
        _, what, cell = key.split(", ")
        print(f"  {what:<28} {cell.removesuffix(' cells'):>6} cells: "
              f"{f[f'{key}: us per ring']:8.1f} us per ring, {cells:6d} cell fusions")


if __name__ == "__main__":
    main()
