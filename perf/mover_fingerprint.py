"""A fingerprint of every step of runs among movers, to show that a change leaves them alone.

For DynaBARN worlds (generator seed 0, the worlds and tiers given) and a room of box, disc and
wander movers (:data:`MIXED`), each with each controller, every control step's robot pose,
command, movers' states, sonar ranges and poses are hashed (SHA-256, float64 bytes), and the
grid's masses at the end: two commits whose fingerprints are equal ran every step alike, bit
for bit. Prints JSON, ``{"<world>/<controller>": {"outcome", "steps", "path", "sha"}}``.

    python -m perf.mover_fingerprint [--worlds 0,1] [--tiers slower,same,faster] \\
        [--max-time S] > after.json   # compare with before: diff
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
from typing import Any

import numpy as np

import robosim
from robosim.argtypes import controllers, positive_float
from robosim.benchmarks.dynabarn import dynabarn_world_dict, parse_tiers
from robosim.errors import UsageError
from robosim.world.loading import world_from_dict

#: A room with every kind of mover: boxes on a loop and a pingpong path (their headings turn),
#: a disc on a phased path, a wander; the robot crosses their ways.
MIXED: dict[str, Any] = {
    "name": "mixed movers", "arena": {"width": 10, "height": 8},
    "start": {"x": 1, "y": 4, "heading": 0.0}, "goal": {"x": 9.3, "y": 7.3},
    "walls": [{"points": [[5, 0], [5, 2.5]], "thickness": 0.2}],
    "movers": [
        {"box": [0.8, 0.4], "path": [[3, 1], [7, 1], [7, 7], [3, 7]], "speed": 0.7,
         "mode": "loop"},
        {"box": [0.6, 0.3], "path": [[6, 2], [6, 6], [8, 5]], "speed": [0.5, 0.3]},
        {"radius": 0.3, "path": [[2, 6], [2, 2]], "speed": 0.4, "phase": 3.0},
        {"radius": 0.25, "wander": {"region": [3, 3, 8, 6], "speed": 0.5}},
    ],
    "seed": 0,
    "limits": {"max_time": 30.0},
}


def fingerprint(data: dict[str, Any]) -> dict[str, Any]:
    """The outcome, steps, path length (m) and step hash of one run of the world ``data``."""
    h = hashlib.sha256()

    def on_step(s: robosim.Simulation) -> None:
        h.update(np.asarray(s.pose, dtype=np.float64).tobytes())
        h.update(np.asarray(s.command, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(s.mover_states, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(s.ranges_m, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(s.sonar_poses, dtype=np.float64).tobytes())

    sim: list[robosim.Simulation] = []

    def keep(s: robosim.Simulation) -> None:
        if not sim:
            sim.append(s)
        on_step(s)

    r = robosim.run(world_from_dict(data), on_step=keep)
    h.update(np.ascontiguousarray(sim[0].grid.masses, dtype=np.float64).tobytes())
    return {"outcome": r.outcome, "steps": r.steps, "path": r.path_length_m,
            "sha": h.hexdigest()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", default="0,1", metavar="I,J",
                        help="DynaBARN world indices, generator seed 0 (default 0,1)")
    parser.add_argument("--tiers", default="slower,same,faster", metavar="T,U")
    parser.add_argument("--controllers", type=controllers, default="reactive,planner")
    parser.add_argument("--max-time", type=positive_float, default=30.0, metavar="S",
                        help="each run's time limit, simulated seconds (default 30)")
    args = parser.parse_args(argv)
    try:
        worlds = [int(w) for w in args.worlds.split(",")]
        tiers = [t for text in args.tiers.split(",") for t in parse_tiers(text)]
    except UsageError as e:
        print(f"mover_fingerprint: --tiers{str(e).removeprefix('--tier')}", file=sys.stderr)
        return 2
    except ValueError:
        print(f"mover_fingerprint: --worlds: expected indices such as 0,1, got {args.worlds!r}",
              file=sys.stderr)
        return 2
    out = {}
    for c in args.controllers.split(","):
        runs = {f"dynabarn {i} {t}": dynabarn_world_dict(0, i, t, controller=c)
                for t in tiers for i in worlds}
        runs["mixed"] = {**MIXED, "controller": {"type": c}}
        for name, data in runs.items():
            data["limits"] = {**data["limits"], "max_time": args.max_time}
            out[f"{name}/{c}"] = fingerprint(data)
            print(name, c, out[f"{name}/{c}"]["outcome"], file=sys.stderr)
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
