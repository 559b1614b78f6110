"""Environment steps per second of ``robosim/Sonar-v0``, beside the bare simulation step on the
same world measured in the same run (the machine is noisy: compare ratios, not seconds).

The world is :mod:`perf.bench_sim`'s: a 10 x 10 m room with about 50 wall segments, the full ring
(16 sonars, 11 rays each), a 0.1 m grid; the robot drives a 1 m circle clear of every wall, so
no episode ends. The bare step is ``Simulation.advance()`` with a fixed (v, omega) controller;
the environment steps the same (v, omega) as its action, through ``gymnasium.make``'s wrappers
(and without them). A vector of 2 (``gymnasium.make_vec``; ``async``: real subprocesses) counts
the steps of both. Cases run in interleaved blocks timed in CPU time (wall time for
the async vector, whose work is in its subprocesses); each figure is the median block.

    python -m perf.bench_gym [--steps N] [--rounds R]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import robosim.gym  # noqa: F401  (registers the environments)
from perf.bench_sim import Circle, room  # the same world as the step-rate figures
from robosim import sim
from robosim.argtypes import positive_int
from robosim.world import world_from_dict

#: The suite's smoke sizes: that it runs, not how fast.
SMOKE = {"steps": 3, "rounds": 1}
ASYNC = "vector of 2, async (both counted)"
ACTION = np.array([0.5, 0.5], dtype=np.float32)  # Circle's command


class Bare:
    """Simulation.advance() with Circle's fixed command: the step the environment wraps."""

    def __init__(self, world: dict) -> None:
        self.sim = sim.Simulation(world_from_dict(world), controller=Circle())
        self.n = 1

    def step(self) -> None:
        self.sim.advance()

    def close(self) -> None:
        assert self.sim.outcome is None, self.sim.reason


class Env:
    """env.step(ACTION) of robosim/Sonar-v0 (through gymnasium.make's wrappers, or not)."""

    def __init__(self, world: dict, *, unwrapped: bool = False, **kw: object) -> None:
        env = gym.make("robosim/Sonar-v0", world=world, **kw)
        self.env = env.unwrapped if unwrapped else env
        self.env.reset(seed=1)
        self.n = 1

    def step(self) -> None:
        _, _, term, trunc, _ = self.env.step(ACTION)
        assert not (term or trunc)

    def close(self) -> None:
        self.env.close()


class Vector:
    """A vector of ``n`` environments (gymnasium.make_vec); a step counts ``n`` env steps."""

    def __init__(self, world: dict, *, n: int, mode: str) -> None:
        self.env = gym.make_vec("robosim/Sonar-v0", num_envs=n, vectorization_mode=mode,
                                world=world)
        self.env.reset(seed=1)
        self.actions = np.tile(ACTION, (n, 1))
        self.n = n

    def step(self) -> None:
        self.env.step(self.actions)

    def worker_cpu_s(self) -> float:
        """CPU seconds the async vector's subprocesses have used (Linux; 0 elsewhere)."""
        total = 0.0
        for p in getattr(self.env, "processes", []):
            try:
                fields = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                return 0.0
            total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        return total

    def close(self) -> None:
        self.env.close()


def measure(*, steps: int = 200, rounds: int = 15) -> dict:
    """Steps per second of each case (median of ``rounds`` blocks of ``steps``) and its ratio
    to the bare step; the async vector's steps per CPU second of all its processes."""
    world = room(50)
    cases = {
        "bare Simulation.advance() (baseline)": Bare(world),
        "env.step, unwrapped": Env(world, unwrapped=True),
        "env.step, gymnasium.make": Env(world),
        "env.step, gymnasium.make, grid_obs (32 x 32)": Env(world, grid_obs=True),
        ASYNC: Vector(world, n=2, mode="async"),
        "vector of 2, sync (both counted)": Vector(world, n=2, mode="sync"),
    }
    for c in cases.values():  # warm-up: compile, fill caches
        for _ in range(20):
            c.step()
    # Blocks of every case in turn, round after round, timed in this process's CPU time (the
    # machine is shared: wall time counts other jobs' turns too), each case's figure the median
    # of its blocks. The async vector's work is in its subprocesses: wall time for it alone.
    cpu: dict[str, list[float]] = {k: [] for k in cases}
    wall: dict[str, list[float]] = {k: [] for k in cases}
    async_label = ASYNC
    vec = cases[async_label]
    assert isinstance(vec, Vector)
    workers0, main_async_s = vec.worker_cpu_s(), 0.0
    for _ in range(rounds):
        for label, c in cases.items():
            t0, w0 = time.process_time(), time.perf_counter()
            for _ in range(steps):
                c.step()
            n = steps * c.n
            cpu[label].append((time.process_time() - t0) / n)
            if label == async_label:
                main_async_s += time.process_time() - t0
            wall[label].append((time.perf_counter() - w0) / n)
    # The whole CPU cost of the async vector's steps: this process's and its workers' (the
    # tick counters are coarse: totals over every round).
    async_cpu_s = (main_async_s + vec.worker_cpu_s() - workers0) / (rounds * steps * 2)
    for c in cases.values():
        c.close()
    base = float(np.median(cpu[next(iter(cases))]))
    figures, ratios = {}, {}
    for label in cases:
        t = float(np.median(wall[label] if label == ASYNC else cpu[label]))
        figures[f"{label}: steps/s"] = 1 / t
        figures[f"{label}: wall steps/s"] = 1 / float(np.median(wall[label]))
        if label != next(iter(cases)):
            ratios[f"{label} / bare"] = base / t
    if async_cpu_s > 0:
        figures[f"{ASYNC}: steps per CPU second, every process"] = 1 / async_cpu_s
        ratios[f"{ASYNC}, CPU of every process / bare"] = base / async_cpu_s
    return {"figures": figures, "ratios": ratios,
            "info": {"steps": steps, "rounds": rounds, "cores": os.cpu_count(),
                     "clock": f"cpu (wall for {ASYNC})"}}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=positive_int, default=200, help="steps per block (default 200)")
    ap.add_argument("--rounds", type=positive_int, default=15, help="blocks per case (default 15)")
    a = ap.parse_args(argv)
    res = measure(steps=a.steps, rounds=a.rounds)
    f, r = res["figures"], res["ratios"]
    labels = [k.removesuffix(": wall steps/s") for k in f if k.endswith(": wall steps/s")]
    print(f"{'case':<46} {'steps/s':>9} {'/bare':>7} {'overhead':>9}  {'wall steps/s':>12}")
    for label in labels:
        ratio = r.get(f"{label} / bare", 1.0)
        clock = "wall" if label == ASYNC else "cpu"
        print(f"{label:<46} {f[f'{label}: steps/s']:>9.0f} {ratio:>7.3f} {1 / ratio - 1:>+9.1%}  "
              f"{f[f'{label}: wall steps/s']:>12.0f}  ({clock})")
    every = f"{ASYNC}: steps per CPU second, every process"
    if every in f:
        print(f"async vector, CPU of the main process and both workers: {f[every]:.0f} "
              f"steps per CPU-second ({r[f'{ASYNC}, CPU of every process / bare']:.3f} of bare; "
              "the rest of its wall time is waiting for a core)")
    print(f"({os.cpu_count()} cores; median of {a.rounds} blocks of {a.steps} steps per case; "
          "overhead = time per step beyond the bare step; goal: env.step at most +15%)")


if __name__ == "__main__":
    main()
