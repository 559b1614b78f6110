"""Where the planner's step goes: the CPU time of each part of a control step, per step, on
``perf/bench_control.py``'s worlds at 0.2 m cells (its room, and Moving AI's maze-32-32-4 deep
problem 0 when the data set is found), with how much of the field each step's repair sets again
and leaves for later.

    python perf/profile_planner.py [--steps N] [--repeat K] [--movingai DIR]

Each part is timed by a wrapper (``time.process_time`` before and after; the wrappers cost about
a microsecond a call, so the parts add up to a little more than the step). The parts nest:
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
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _args import positive_int  # noqa: E402  (perf/_args.py: the options' types)
from bench_control import MOVINGAI, maze_world, room_world, with_controller  # noqa: E402

from robosim import control, sim  # noqa: E402
from robosim.control import planner as planner_mod  # noqa: E402
from robosim.control import planner_field, planner_memory  # noqa: E402
from robosim.paths import repair, traversal  # noqa: E402

#: (owner, attribute, label) of the parts timed; ``owner`` a class or module.
PARTS = [
    (sim.Simulation, "advance", "the whole step"),
    (sim.Simulation, "sense", "  sensing + fusion"),
    (planner_mod.Planner, "__call__", "  the planner"),
    (planner_mod.Planner, "_step_field", "    Planner._step_field"),
    (planner_mod, "stage_field", "      stage_field"),
    (planner_field.StageFields, "cost", "        traversal cost (kept, updated)"),
    (repair.CostToGo, "__call__", "        the field's repair (CostToGo)"),
    (planner_memory.CellMemory, "step", "      memory: CellMemory.step"),
    (planner_mod.Planner, "_steer_down", "    steering: progress, empty ahead, choice"),
    (planner_field.StageFields, "settle", "      the field settled where the rays read"),
    (planner_mod.steering, "drive_toward", "    steering.drive_toward"),
]
#: The compiled kernels the planner's step calls from Python (module, attribute, label): their
#: time, the call's cost included, is what the step would cost with none of the planner's
#: Python; those of the field's upkeep and those of the steering apart.
FIELD_KERNELS = "    the field's (memory, cost, repair)"
STEER_KERNELS = "    the steering's"
KERNELS = [
    (planner_memory, "_memory_flat", FIELD_KERNELS),
    (planner_memory, "readings_ok", FIELD_KERNELS),
    (planner_field, "_through", FIELD_KERNELS),
    (traversal, "_changed_cells", FIELD_KERNELS),
    (traversal, "_changed_cells_at", FIELD_KERNELS),
    (traversal, "_traversal_cost_at", FIELD_KERNELS),
    (traversal, "_traversal_cost", FIELD_KERNELS),
    (repair, "_repair_flat", FIELD_KERNELS),
    (planner_mod, "_steer", STEER_KERNELS),
    (planner_mod.steering, "_echo_ahead", STEER_KERNELS),
]
KERNELS_LABEL = "  the planner's compiled kernels, in all"
#: The part that keeps the field: the memory, the traversal cost and the repair.
UPKEEP = "    Planner._step_field"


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
                counts["carry"] += sum(f._ncarry for f in fields._by_stage.values())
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
    return min(runs, key=lambda run: run[0]["the whole step"])


def _repair_counts(s: sim.Simulation) -> collections.Counter:
    f = getattr(s.controller, "fields", None)
    if f is None:
        return collections.Counter()
    return collections.Counter({"repaired": f.repaired_cells, "repairs": f.repairs,
                                "full": f.full})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=positive_int, default=2000,
                    help="control steps per world (2000)")
    ap.add_argument("--repeat", type=positive_int, default=3,
                    help="runs of each profile, the least costly kept (3)")
    ap.add_argument("--movingai", type=Path, default=MOVINGAI,
                    help="the Moving AI data set's folder (maps/, scen/)")
    args = ap.parse_args()
    worlds = [("room 0.2 m", room_world(0.2))]
    maze = maze_world(args.movingai, "planner")
    if maze is None:
        print(f"(maze skipped: no maze-32-32-4 in {args.movingai})")
    else:
        worlds.append(("maze 0.2 m", maze))
    for name, world in worlds:
        reactive = best(args.repeat, lambda w=world: sim.Simulation(
            w, controller=control.make("reactive")), args.steps)[0]["the whole step"]
        parts, counts = best(args.repeat, with_controller(world, "planner"), args.steps)
        print(f"{name}, grid {sim.Simulation(world).grid.shape}: CPU us per step")
        kernels = parts[FIELD_KERNELS] + parts[STEER_KERNELS]
        for label, v in parts.items():
            if label == FIELD_KERNELS:
                print(f"  {KERNELS_LABEL:44s} {kernels * 1e6:8.1f}")
            print(f"  {label:44s} {v * 1e6:8.1f}")
        print(f"  {'the reactive step, for comparison':44s} {reactive * 1e6:8.1f}")
        # The bound: the whole step with every line of the planner's Python gone, its kernels
        # kept; the rate the planner's step could reach against the reactive one's by removing
        # Python alone.
        rest = parts["the whole step"] - parts["  the planner"]  # sensing, fusion, physics
        bound = rest + kernels
        label = "the whole step less the planner's Python"
        print(f"  {label:44s} {bound * 1e6:8.1f}"
              f"  (reactive / that: {reactive / bound:.2f}x; reactive / whole step: "
              f"{reactive / parts['the whole step']:.2f}x)")
        # The second bound: the whole step with the field's upkeep (the memory, the traversal
        # cost and the repair, all of Planner._step_field) free, the steering kept as it is:
        # what the planner's step could reach however cheaply its field were kept. Timed in a
        # run of its own with only these two parts wrapped, so that the other wrappers' cost
        # (a microsecond each, some fifteen a step) does not lower it.
        two = best(args.repeat, with_controller(world, "planner"), args.steps,
                   [p for p in PARTS if p[2] in ("the whole step", UPKEEP)])[0]
        free_field = two["the whole step"] - two[UPKEEP]
        label = "the whole step less the field's upkeep"
        print(f"  {label:44s} {free_field * 1e6:8.1f}  (reactive / that: "
              f"{reactive / free_field:.2f}x)")
        # The third: what is left of the step with the steering and every line of Python
        # free, only the field's kernels kept: the field's upkeep alone against the goal.
        only = rest + parts[FIELD_KERNELS]
        label = "sensing, physics and the field's kernels"
        print(f"  {label:44s} {only * 1e6:8.1f}  (reactive / that: {reactive / only:.2f}x)")
        print(f"  field cells set again by the repairs        {counts.get('repaired', 0):8.0f}"
              f"  (fields computed afresh in all: {counts.get('full', 0) * args.steps:.0f})")
        print(f"  field cells left queued for a later step    {counts.get('carry', 0):8.0f}")
        print(f"  steps settling more of the field            {counts.get('settled', 0):8.2%}"
              f"  (all of it: {counts.get('settled_all', 0):.2%})")


if __name__ == "__main__":
    main()
