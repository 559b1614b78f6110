"""Control steps per second, headless: the full 16-sonar ring (11 rays each), grid fusion and
the physics, in a 10 x 10 m room with about 50 wall segments; then with 2000 segments and with a
100 x 100 m grid. Each rate is printed beside the physics alone, measured in the same run (the
machine is noisy: compare ratios, not seconds).

    python -m perf.bench_sim [--steps N] [--repeat R]

For comparison (not measured here): the Python simulator ir-sim runs about 1,800 steps/s with a
16-beam lidar and no mapping on this kind of machine.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from robosim import control, sim
from robosim.argtypes import positive_int
from robosim.world import world_from_dict

#: The suite's smoke sizes: that it runs, not how fast.
SMOKE = {"steps": 20, "repeat": 1}
BASELINE = "physics alone (baseline)"
FULL = "ring + grid 0.1 m + physics, 50 segments"


class Circle:
    """Drives a 1 m circle about (5, 6) m in the room, clear of every wall: a fixed, tiny
    controller cost, so the rates measure sensing, mapping and physics."""

    name = "circle"

    def __call__(self, obs: control.Observation) -> control.Command:
        return control.Command(0.5, 0.5)


def room(segments: int, *, grid_m: float = 10.0, seed: int = 1) -> dict:
    """A 10 x 10 m room (inside an arena ``grid_m`` wide, which sets the grid's extent) holding
    about ``segments`` wall segments: short polylines scattered away from the centre."""
    rng = np.random.default_rng(seed)
    walls = []
    n = 4  # the room's four sides
    ox = oy = (grid_m - 10.0) / 2
    walls.append({"points": [[ox, oy], [ox + 10, oy], [ox + 10, oy + 10], [ox, oy + 10]],
                  "closed": True})
    while n < segments:
        k = int(min(segments - n, 5))
        cx, cy = rng.uniform(1.0, 9.0, 2)
        if math.hypot(cx - 5, cy - 6) < 2.5:  # keep clear of the robot's circle
            continue
        ang = rng.uniform(0, 2 * math.pi)
        pts = [[ox + cx + 0.15 * j * math.cos(ang), oy + cy + 0.15 * j * math.sin(ang + 0.3 * j)]
               for j in range(k + 1)]
        walls.append({"points": pts, "thickness": 0.05})
        n += k
    return {
        "name": f"bench room, {segments} segments, {grid_m:g} m grid",
        "arena": {"width": grid_m, "height": grid_m, "border": grid_m > 10.0},
        "start": {"x": ox + 5.0, "y": oy + 5.0, "heading": 0},
        "goal": {"x": ox + 9.0, "y": oy + 9.0},
        "walls": walls,
        "seed": seed,
        "sonar": {"rays": 11},
        "grid": {"cell_size": 0.1},
        "limits": {"max_time": 1e6, "stall_time": 1e6},
    }


def rate(world_dict: dict, steps: int, *, controller=None, physics_only: bool = False) -> float:
    """Control steps per second over ``steps`` steps (after a short warm-up)."""
    s = sim.Simulation(world_from_dict(world_dict), controller=controller or Circle())
    for _ in range(20):  # warm-up: compile, fill caches
        s.advance()
    t0 = time.perf_counter()
    if physics_only:
        for _ in range(steps):
            s.physics.step(0.5, 0.5, s.dt_s)
        done = steps
    else:
        first = s.step
        while s.step - first < steps and s.outcome is None:  # a controller may end the run
            s.advance()
        done = s.step - first
    dt = time.perf_counter() - t0
    if done < min(steps, 100):
        raise RuntimeError(f"the bench run ended early: {s.outcome} {s.reason}")
    return done / dt


def measure(*, steps: int = 2000, repeat: int = 3) -> dict:
    """Each case's control steps per second (best of ``repeat`` runs of ``steps``), and its
    ratios to the physics alone and to the 50-segment room, measured in the same run."""
    cases = [
        (BASELINE, room(50), {"physics_only": True}),
        (FULL, room(50), {}),
        ("same, 2000 segments", room(2000), {}),
        ("same, 50 segments, 100 x 100 m grid", room(50, grid_m=100.0), {}),
        ("same, 50 segments, reactive controller", room(50), {"controller": "reactive"}),
    ]
    rates: dict[str, float] = {}
    for label, wd, kw in cases:
        kw = dict(kw)
        if kw.get("controller") == "reactive":
            kw["controller"] = control.make("reactive")
        rates[label] = max(rate(wd, steps, **kw) for _ in range(repeat))
    figures = {f"{label}: steps/s": r for label, r in rates.items()}
    ratios = {}
    for label, r in rates.items():
        if label != BASELINE:
            ratios[f"{label} / physics"] = r / rates[BASELINE]
        if label not in (BASELINE, FULL):
            ratios[f"{label} / 50 segments"] = r / rates[FULL]
    return {"figures": figures, "ratios": ratios,
            "info": {"steps": steps, "repeat": repeat, "clock": "wall"}}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=positive_int, default=2000)
    ap.add_argument("--repeat", type=positive_int, default=3, help="best of R (default 3)")
    a = ap.parse_args(argv)
    res = measure(steps=a.steps, repeat=a.repeat)
    rates = {k.removesuffix(": steps/s"): v for k, v in res["figures"].items()}
    base, full = rates[BASELINE], rates[FULL]
    print(f"{'case':<45} {'steps/s':>10} {'/physics':>9} {'/50 seg':>8}")
    for label, r in rates.items():
        print(f"{label:<45} {r:>10.0f} {r / base:>9.3f} {r / full:>8.3f}")
    print("ir-sim, quoted: ~1800 steps/s (16-beam lidar, no mapping); goal >= 9000 steps/s with "
          "the full ring and mapping")


if __name__ == "__main__":
    main()
