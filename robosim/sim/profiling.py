"""The parts of the planner's control step that a profiler may time
(``python -m perf.profile_planner``), named here, beside the code, so that a part renamed in
robosim is renamed in its list too. In ``sim`` because the whole step is the simulation's.

Each part is ``(owner, attribute, label)``: ``owner`` a class or module whose ``attribute`` is a
function looked up where it is called, so that replacing ``getattr(owner, attribute)`` with a
timing wrapper (and restoring it afterwards) times every call. The parts nest as their labels'
indents show. Nothing here runs or changes anything on import.
"""

from __future__ import annotations

from robosim.control import planner as planner_mod
from robosim.control import planner_field, planner_memory, steering
from robosim.paths import repair, traversal
from robosim.sim.simulation import Simulation

__all__ = ["FIELD_KERNELS", "KERNELS", "PARTS", "STEER_KERNELS", "UPKEEP", "WHOLE_STEP",
           "queued_cells"]

#: The label of the whole control step (``Simulation.advance``).
WHOLE_STEP = "the whole step"
#: The label of the part that keeps the field: the memory, the traversal cost and the repair.
UPKEEP = "    Planner._step_field"
#: The parts of the step, as (owner, attribute, label); they nest by their labels' indents:
#: ``Planner._step_field`` holds ``stage_field`` and the memory's updates, ``stage_field`` holds
#: the traversal cost and the field's repair; the steering holds the field's settling.
PARTS: list[tuple[object, str, str]] = [
    (Simulation, "advance", WHOLE_STEP),
    (Simulation, "sense", "  sensing + fusion"),
    (planner_mod.Planner, "__call__", "  the planner"),
    (planner_mod.Planner, "_step_field", UPKEEP),
    (planner_mod, "stage_field", "      stage_field"),
    (planner_field.StageFields, "cost", "        traversal cost (kept, updated)"),
    (repair.CostToGo, "__call__", "        the field's repair (CostToGo)"),
    (planner_memory.CellMemory, "step", "      memory: CellMemory.step"),
    (planner_mod.Planner, "_steer_down", "    steering: progress, empty ahead, choice"),
    (planner_field.StageFields, "settle", "      the field settled where the rays read"),
    (steering, "drive_toward", "    steering.drive_toward"),
]
#: The label shared by the compiled kernels of the field's upkeep.
FIELD_KERNELS = "    the field's (memory, cost, repair)"
#: The label shared by the compiled kernels of the steering.
STEER_KERNELS = "    the steering's"
#: The compiled kernels the planner's step calls from Python, as (module, attribute, label):
#: their time, each call's cost included, is what the step would cost without the planner's
#: Python.
KERNELS: list[tuple[object, str, str]] = [
    (planner_memory, "_memory_flat", FIELD_KERNELS),
    (planner_memory, "readings_ok", FIELD_KERNELS),
    (planner_field, "_through", FIELD_KERNELS),
    (traversal, "_changed_cells", FIELD_KERNELS),
    (traversal, "_changed_cells_at", FIELD_KERNELS),
    (traversal, "_traversal_cost_at", FIELD_KERNELS),
    (traversal, "_traversal_cost", FIELD_KERNELS),
    (repair, "_repair_flat", FIELD_KERNELS),
    (planner_mod, "_steer", STEER_KERNELS),
    (steering, "_echo_ahead", STEER_KERNELS),
]


def queued_cells(fields: planner_field.StageFields) -> int:
    """The field cells left in the repairs' queues for a later step, over ``fields``' stages
    (a field is made final only up to a margin above the robot's own value)."""
    return sum(f._ncarry for f in fields._by_stage.values())
