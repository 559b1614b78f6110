"""Where the planner's step goes: the CPU time of each part of a control step, per step, on
:mod:`perf.bench_control`'s worlds at 0.2 m cells (its room, and Moving AI's maze-32-32-4 deep
problem 0 when the data set is found), with how much of the field each step's repair sets again
and leaves for later.

    python -m perf.profile_planner [--steps N] [--repeat K] [--movingai DIR]

The parts are those :mod:`robosim.sim.profiling` names. Each is timed by a wrapper
(``time.process_time`` before and after; the wrappers cost about a microsecond a call, so the
parts add up to a little more than the step). The parts nest:
``Planner._step_field`` holds ``stage_field`` and the memory's updates, ``stage_field`` holds
the traversal cost and the field's repair (``CostToGo``); the steering holds the settling of
the field where its rays read past the values made final. The planner's compiled kernels are
timed as one more part (each call's cost included): the whole step less the planner's Python,
the planner's time less theirs, bounds what removing Python alone could gain; the whole step less
``Planner._step_field`` (the memory, the traversal cost and the repair) bounds what any cheaper
upkeep of the field could, the steering down it kept; and sensing, fusion and physics with the
field's kernels alone (the steering and all Python free) say whether the upkeep's compiled work
by itself fits in the planner's share of a step. The last lines
count the field's cells the repairs set again per step, the cells left in the repairs'
queues for a later step (the field is made final only up to a margin above the robot's own
value, :meth:`~robosim.control.planner.Planner._margin`), and the steps on which the steering
read past that and settled more of the field.

This is a profile, not a benchmark: compare the parts with each other and with the step, not
with another run's.
"""

from __future__ import annotations

import argparse
import collections
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from perf.bench_control import MOVINGAI, maze_world, room_world, with_controller
from robosim import control, sim
from robosim.argtypes import positive_int
from robosim.control import planner_field
from robosim.sim.profiling import (
    FIELD_KERNELS,
    KERNELS,
    PARTS,
    STEER_KERNELS,
    UPKEEP,
    WHOLE_STEP,
    queued_cells,
)

KERNELS_LABEL = "  the planner's compiled kernels, in all"
#: The suite's smoke sizes: that it runs, not what it shows.
SMOKE = {"steps": 20, "repeat": 1}


def timed(acc: collections.Counter, label: str, f: Callable) -> Callable:
    def wrapper(*args, **kwargs):
        t0 = time.process_time()
        try:
            return f(*args, **kwargs)
        finally:
            acc[label] += time.process_time() - t0
    return wrapper


def profile(make: Callable[[], sim.Simulation], steps: int,
            parts: list[tuple[object, str, str]] | None = None) -> tuple[dict, dict]:
    """Per-part CPU seconds per step, and the repair's counts per step, over ``steps`` steps
    (a run that ends is followed by a new one); ``parts`` those timed (default: all of
    :data:`PARTS` and :data:`KERNELS`)."""
    acc: collections.Counter = collections.Counter()
    if parts is None:
        parts = PARTS + KERNELS
    saved = [(owner, name, getattr(owner, name)) for owner, name, _ in parts]
    s = make()
    for _ in range(20):  # compiled code loaded
        s.advance()
    for owner, name, label in parts:
        setattr(owner, name, timed(acc, label, getattr(owner, name)))
    counts = collections.Counter()
    settled: list[float] = []  # this step's settles' bounds
    settle = planner_field.StageFields.settle

    def counted(self, stage, bound):
        settled.append(bound)
        return settle(self, stage, bound)

    planner_field.StageFields.settle = counted
    try:
        done, s = 0, make()
        while done < steps:
            if s.outcome is not None:
                counts += _repair_counts(s)
                s = make()
            settled.clear()
            s.advance()
            done += 1
            counts["settled"] += bool(settled)
            counts["settled_all"] += np.inf in settled
            fields = getattr(s.controller, "fields", None)
            if fields is not None:
                counts["carry"] += queued_cells(fields)
        counts += _repair_counts(s)
    finally:
        for owner, name, f in saved:
            setattr(owner, name, f)
    return ({label: acc[label] / steps for _, _, label in parts},
            {k: v / steps for k, v in counts.items()})


def best(repeat: int, make: Callable[[], sim.Simulation], steps: int,
         parts: list[tuple[object, str, str]] | None = None) -> tuple[dict, dict]:
    """:func:`profile` ``repeat`` times: the run whose whole step cost least (the machine's
    noise only adds time; its parts, not each part's least, so that they still add up)."""
    runs = [profile(make, steps, parts) for _ in range(repeat)]
    return min(runs, key=lambda run: run[0][WHOLE_STEP])


def _repair_counts(s: sim.Simulation) -> collections.Counter:
    f = getattr(s.controller, "fields", None)
    if f is None:
        return collections.Counter()
    return collections.Counter({"repaired": f.repaired_cells, "repairs": f.repairs,
                                "full": f.full})


def measure(*, steps: int = 2000, repeat: int = 3, movingai: Path = MOVINGAI) -> dict:
    """Per world (the room at 0.2 m cells, and the maze when found in ``movingai``): each
    part's CPU microseconds per step (the least costly of ``repeat`` profiles of ``steps``
    steps), the reactive step's, the three bounds of the module's docstring and the reactive
    step over each, and the repairs' counts per step."""
    worlds = [("room 0.2 m", room_world(0.2))]
    info: dict = {"steps": steps, "repeat": repeat, "clock": "cpu", "grids": {}}
    maze = maze_world(Path(movingai), "planner")
    if maze is None:
        info["maze"] = f"skipped: no maze-32-32-4 in {movingai}"
    else:
        worlds.append(("maze 0.2 m", maze))
    figures: dict[str, float] = {}
    ratios: dict[str, float] = {}
    for name, world in worlds:
        reactive = best(repeat, lambda w=world: sim.Simulation(
            w, controller=control.make("reactive")), steps)[0][WHOLE_STEP]
        parts, counts = best(repeat, with_controller(world, "planner"), steps)
        info["grids"][name] = list(sim.Simulation(world).grid.shape)
        kernels = parts[FIELD_KERNELS] + parts[STEER_KERNELS]
        for label, v in parts.items():
            if label == FIELD_KERNELS:
                figures[f"{name}, {KERNELS_LABEL.strip()}: CPU us/step"] = kernels * 1e6
            figures[f"{name}, {label.strip()}: CPU us/step"] = v * 1e6
        figures[f"{name}, the reactive step: CPU us/step"] = reactive * 1e6
        # The bound: the whole step with every line of the planner's Python gone, its kernels
        # kept; the rate the planner's step could reach against the reactive one's by removing
        # Python alone.
        rest = parts[WHOLE_STEP] - parts["  the planner"]  # sensing, fusion, physics
        bound = rest + kernels
        # The second bound: the whole step with the field's upkeep (the memory, the traversal
        # cost and the repair, all of Planner._step_field) free, the steering kept as it is:
        # what the planner's step could reach however cheaply its field were kept. Timed in a
        # run of its own with only these two parts wrapped, so that the other wrappers' cost
        # (a microsecond each, some fifteen a step) does not lower it.
        two = best(repeat, with_controller(world, "planner"), steps,
                   [p for p in PARTS if p[2] in (WHOLE_STEP, UPKEEP)])[0]
        free_field = two[WHOLE_STEP] - two[UPKEEP]
        # The third: what is left of the step with the steering and every line of Python
        # free, only the field's kernels kept: the field's upkeep alone against the goal.
        only = rest + parts[FIELD_KERNELS]
        for label, v in (("the whole step less the planner's Python", bound),
                         ("the whole step less the field's upkeep", free_field),
                         ("sensing, physics and the field's kernels", only)):
            figures[f"{name}, {label}: CPU us/step"] = v * 1e6
            ratios[f"{name}, reactive step / {label}"] = reactive / v
        ratios[f"{name}, reactive step / the whole step"] = reactive / parts[WHOLE_STEP]
        figures[f"{name}, field cells set again by the repairs: per step"] = counts.get(
            "repaired", 0)
        figures[f"{name}, fields computed afresh: in all"] = counts.get("full", 0) * steps
        figures[f"{name}, field cells left queued for a later step: per step"] = counts.get(
            "carry", 0)
        figures[f"{name}, steps settling more of the field: fraction"] = counts.get(
            "settled", 0)
        figures[f"{name}, steps settling all of the field: fraction"] = counts.get(
            "settled_all", 0)
    return {"figures": figures, "ratios": ratios, "info": info}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=positive_int, default=2000,
                    help="control steps per world (2000)")
    ap.add_argument("--repeat", type=positive_int, default=3,
                    help="runs of each profile, the least costly kept (3)")
    ap.add_argument("--movingai", type=Path, default=MOVINGAI,
                    help="the Moving AI data set's folder (maps/, scen/)")
    args = ap.parse_args(argv)
    res = measure(steps=args.steps, repeat=args.repeat, movingai=args.movingai)
    f, r, info = res["figures"], res["ratios"], res["info"]
    if "maze" in info:
        print(f"(maze {info['maze']})")
    for name, shape in info["grids"].items():
        print(f"{name}, grid {tuple(shape)}: CPU us per step")
        for label in [p[2] for p in PARTS] + [KERNELS_LABEL, FIELD_KERNELS, STEER_KERNELS]:
            print(f"  {label:44s} {f[f'{name}, {label.strip()}: CPU us/step']:8.1f}")
        print(f"  {'the reactive step, for comparison':44s} "
              f"{f[f'{name}, the reactive step: CPU us/step']:8.1f}")
        whole = r[f"{name}, reactive step / the whole step"]
        for k, label in enumerate(("the whole step less the planner's Python",
                                   "the whole step less the field's upkeep",
                                   "sensing, physics and the field's kernels")):
            tail = f"; reactive / whole step: {whole:.2f}x" if k == 0 else ""
            print(f"  {label:44s} {f[f'{name}, {label}: CPU us/step']:8.1f}  (reactive / that: "
                  f"{r[f'{name}, reactive step / {label}']:.2f}x{tail})")
        print(f"  field cells set again by the repairs        "
              f"{f[f'{name}, field cells set again by the repairs: per step']:8.0f}  (fields "
              f"computed afresh in all: {f[f'{name}, fields computed afresh: in all']:.0f})")
        print(f"  field cells left queued for a later step    "
              f"{f[f'{name}, field cells left queued for a later step: per step']:8.0f}")
        print(f"  steps settling more of the field            "
              f"{f[f'{name}, steps settling more of the field: fraction']:8.2%}  (all of it: "
              f"{f[f'{name}, steps settling all of the field: fraction']:.2%})")


if __name__ == "__main__":
    main()
