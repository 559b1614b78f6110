"""How much of VFH+'s and DWA's shortfall on BARN is the sonars': each controller on BARN's worlds
as ``robosim rank`` runs them (the sonars' evidence grid and echoes), and again fed the world's
ground truth in place of what the sonars built (every cell a wall overlaps an obstacle cell of
certainty 1, every other cell empty; no echoes): perfect perception, more than a lidar gives.
The same worlds, seeds, cells and drive limits; only what the controller sees differs.

    python -m perf.classics_perception [--worlds IDS] [--seeds 0-2] [--controllers vfh,dwa]
                                       [--barn FILE]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

import numpy as np

from robosim import control, sim
from robosim.argtypes import controllers
from robosim.benchmarks.barn import barn_score
from robosim.benchmarks.barn_bench import TOP_SPEED_MPS, bench_worlds, parse_worlds
from robosim.benchmarks.barn_original import read_barn
from robosim.evidence.grid import EvidenceGrid
from robosim.experiments.spec import parse_seeds
from robosim.experiments.stats import mean_ci
from robosim.world import world_from_dict
from robosim.world.truth import occupied_cells

BARN = Path(__file__).resolve().parents[2] / "shared" / "datasets" / "barn" / "barn_dev_250.npz"


class OnTruth:
    """A controller that sees ``truth`` (an evidence grid) in place of the sonars' grid, and no
    echoes."""

    def __init__(self, inner: control.Controller, truth: EvidenceGrid) -> None:
        self.inner, self.truth = inner, truth
        self.name = f"{inner.name} on the truth"

    def __call__(self, obs: control.Observation) -> control.Command:
        return self.inner(dataclasses.replace(
            obs, grid=self.truth, ranges_m=np.full_like(obs.ranges_m, math.inf),
            echo_points=np.zeros((0, 2))))


def truth_grid(world) -> EvidenceGrid:
    """The world's walls as an evidence grid of its own cell size: certain obstacle or empty."""
    s = sim.Simulation(world)
    g = s.grid
    occ = occupied_cells(world.capsules(), shape=g.shape, x_min_m=g.x_min_m, y_min_m=g.y_min_m,
                         cell_size_m=g.cell_size_m)
    masses = np.zeros((*g.shape, 3))
    masses[occ, 1] = 1.0
    masses[~occ, 0] = 1.0
    return EvidenceGrid.from_masses(masses, x_min_m=g.x_min_m, y_min_m=g.y_min_m,
                                    cell_size_m=g.cell_size_m)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default="0-24", help="BARN world ids (0-24)")
    ap.add_argument("--seeds", default="0", help="seeds (0)")
    ap.add_argument("--controllers", type=controllers, default="vfh,dwa",
                    help="comma-separated (vfh,dwa)")
    ap.add_argument("--barn", type=Path, default=BARN, help="BARN's npz")
    a = ap.parse_args(argv)
    barn = read_barn(a.barn)
    indices = parse_worlds(a.worlds, barn)
    seeds = parse_seeds(a.seeds, unique=True)
    print(f"BARN worlds {a.worlds} ({len(indices)}), seeds {a.seeds}: success, collisions, "
          "score (95% intervals)")
    for name in a.controllers.split(","):
        res: dict[str, list[tuple[float, float, float]]] = {"sonars": [], "truth": []}
        for _, wd, extra in bench_worlds(barn, indices, controller=name):
            t_opt = dict(extra)["t_opt_s"]
            for seed in seeds:
                world = world_from_dict({**wd, "seed": seed})
                truth = truth_grid(world)
                for how in res:
                    ctl = control.make(name)
                    r = sim.run(world, controller=ctl if how == "sonars" else OnTruth(ctl, truth))
                    res[how].append((float(r.success), float(bool(r.collisions)),
                                     barn_score(r.success, r.sim_time_s, t_opt)))
        for how, rows in res.items():
            cols = [mean_ci(v[k] for v in rows) for k in range(3)]
            text = "  ".join(f"{c['mean']:.3f} [{c['lo']:.3f}, {c['hi']:.3f}]" for c in cols)
            print(f"  {name:<5} {how:<7} n={len(rows):<4} {text}")
    print(f"(the score's reference: BARN's path at {TOP_SPEED_MPS} m/s)")


if __name__ == "__main__":
    main()
