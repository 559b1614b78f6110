"""A fingerprint of every step of the paper's scenes, to show that a change leaves runs alone.

For each bundled scene of ``paper/`` (or the ``*.yaml`` of a folder given) and each controller,
every control step's sonar ranges, sonar poses, robot pose and grid masses are hashed
(SHA-256, float64 bytes): two commits whose fingerprints are equal ran every step alike, bit for
bit. Prints JSON, ``{"<scene>/<controller>": {"outcome", "steps", "path", "sha"}}``.

    python -m perf.fingerprint [FOLDER] [--cell-size M] > after.json   # compare with before
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from pathlib import Path

import numpy as np

import robosim
from robosim.argtypes import controllers, positive_float
from robosim.world.bundled import bundled_root


def fingerprint(path: Path, controller: str, cell_size_m: float | None = None) -> dict:
    """The outcome, steps, path length (m) and step hash of one run of the world at ``path``
    (with the grid's cells ``cell_size_m`` wide when given)."""
    world = robosim.load_world(path).with_overrides(controller=controller,
                                                    cell_size=cell_size_m)
    h = hashlib.sha256()

    def on_step(s: robosim.Simulation) -> None:
        h.update(np.ascontiguousarray(s.ranges_m, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(s.sonar_poses, dtype=np.float64).tobytes())
        h.update(np.asarray(s.pose, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(s.grid.masses, dtype=np.float64).tobytes())

    r = robosim.run(world, on_step=on_step)
    return {"outcome": r.outcome, "steps": r.steps, "path": r.path_length_m, "sha": h.hexdigest()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", type=Path, default=bundled_root() / "paper")
    parser.add_argument("--controllers", type=controllers, default="reactive,planner")
    parser.add_argument("--cell-size", type=positive_float, metavar="M",
                        help="grid cells this wide for every run (default: the worlds')")
    args = parser.parse_args(argv)
    out = {}
    for p in sorted(args.folder.glob("*.yaml")):
        for c in args.controllers.split(","):
            out[f"{p.stem}/{c}"] = fingerprint(p, c, args.cell_size)
            print(p.stem, c, out[f"{p.stem}/{c}"]["outcome"], file=sys.stderr)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
