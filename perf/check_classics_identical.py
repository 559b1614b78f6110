"""Hashes of the classic controllers' runs, command by command, to show a change decides alike.

For each controller (VFH+ and DWA by default) and each of the paper's twelve worlds (its eleven
scenes and ``u_trap``) and ``corridor_crossing``, one run at seed 0 on cells of ``--cell-size``
(0.1 m, VFH+'s and DWA's own): every command's speed, turn rate and stuck flag (float64 bytes)
and the final grid's masses are hashed (SHA-256). Prints JSON, ``{"<controller> <world>":
[sha (16 hex digits), steps, outcome]}``; two commits whose files are equal decided every
step alike, bit for bit.

    python -m perf.check_classics_identical [--controllers vfh,dwa] [--cell-size M] > after.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys

import numpy as np

from robosim import sim
from robosim.argtypes import controllers, positive_float
from robosim.world import load_world
from robosim.world.bundled import bundled_root


def world_paths() -> list:
    """The worlds checked: the paper's scenes, ``u_trap`` and ``corridor_crossing``."""
    root = bundled_root()
    return sorted((root / "paper").glob("*.yaml")) + [root / "u_trap.yaml",
                                                      root / "corridor_crossing.yaml"]


def run_hash(path, controller: str, cell_size_m: float) -> list:
    """``[sha, steps, outcome]`` of one run (see the module's text)."""
    world = load_world(path).with_overrides(controller=controller, cell_size=cell_size_m, seed=0)
    s = sim.Simulation(world)
    h = hashlib.sha256()
    n = 0
    while True:
        obs = s.observe()
        if obs is None:
            break
        cmd = s.controller(obs)
        h.update(np.array([cmd.v_mps, cmd.omega_radps, float(cmd.stuck)]).tobytes())
        s.step_with(cmd)
        n += 1
    h.update(np.ascontiguousarray(s.grid.masses, dtype=np.float64).tobytes())
    return [h.hexdigest()[:16], n, str(s.outcome)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controllers", type=controllers, default="vfh,dwa")
    ap.add_argument("--cell-size", type=positive_float, default=0.1, metavar="M",
                    help="grid cell size, metres (0.1)")
    a = ap.parse_args(argv)
    out = {}
    for c in a.controllers.split(","):
        for p in world_paths():
            key = f"{c} {p.parent.name + '/' if p.parent.name == 'paper' else ''}{p.stem}"
            out[key] = run_hash(p, c, a.cell_size)
            print(key, out[key], file=sys.stderr, flush=True)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
