"""The compiled kernels that take named records are called through flat twins (numba reads
plain arguments faster than records): each twin's parameters are its records' fields, in
their order, so that the records are made again of the right values."""

from __future__ import annotations

import inspect

import pytest

from robosim.control import planner_memory as M
from robosim.paths import base as B
from robosim.paths import repair as R


@pytest.mark.parametrize(("flat", "records"), [
    (R._repair_flat, (B.RepairArrays, B.RepairScratch, B.RepairRequest)),
    (M._memory_flat, (M.MemoryCells, M.MemoryScratch, M.MemoryOutputs, M.MemoryStep,
                      M.MemoryModel)),
])
def test_a_flat_twin_takes_its_records_fields_in_order(flat, records) -> None:
    params = list(inspect.signature(flat.py_func).parameters)
    assert params == [f for rec in records for f in rec._fields]
