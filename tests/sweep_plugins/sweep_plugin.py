"""Controllers for the sweep tests, registered in every process of a test's sweep (the
coordinator, its spawned workers, Dask's) by ``sitecustomize`` beside this file, which the tests
put on ``PYTHONPATH``.

- ``sleepy``: stands still, sleeping ``sleep_s`` each control step, so a job takes a known wall
  time (steps x sleep_s) on any machine without changing its result;
- ``explode``: raises at the first step, unless the file named by ``$ROBOSIM_TEST_DEFUSE``
  exists (so that ``--retry-failed`` can then succeed).
"""

from __future__ import annotations

import dataclasses
import os
import time
from pathlib import Path

from robosim.control.base import Command, Observation


@dataclasses.dataclass(frozen=True)
class SleepyParams:
    sleep_s: float = 0.004


class Sleepy:
    name = "sleepy"
    params_class = SleepyParams

    def __init__(self, **params: float) -> None:
        self.p = SleepyParams(**params)

    def __call__(self, obs: Observation) -> Command:
        time.sleep(self.p.sleep_s)
        return Command(0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class ExplodeParams:
    pass


class Explode:
    name = "explode"
    params_class = ExplodeParams

    def __init__(self, **params: float) -> None:
        pass

    def __call__(self, obs: Observation) -> Command:
        defuse = os.environ.get("ROBOSIM_TEST_DEFUSE")
        if defuse and Path(defuse).exists():
            return Command(0.0, 0.0)
        raise RuntimeError("the explode controller exploded, as asked")


def register() -> None:
    from robosim import control

    for name, factory in (("sleepy", Sleepy), ("explode", Explode)):
        if name not in control.CONTROLLERS:
            control.register(name, factory)
