"""The contract of a sweep: a job, its key, what running it gave, and the store's fixed columns.

A sweep is a list of :class:`SweepJob`: a world dict (already validated by the coordinator and
validated again where it runs), the job's parameters and the result keys its source adds. Its
key is the SHA-256 of the canonical JSON of its parameters (:func:`job_key`): the same
parameters give the same key in any sweep, on any machine, so a store knows which jobs it holds
whatever spec they came from. Running a job gives a :class:`JobOutcome`: ``ok`` with the result
dict (every key of ``robosim run --json``), or ``failed`` with the error. Nothing here runs or
stores anything; :mod:`.runner` runs, :mod:`.store` stores.
"""

from __future__ import annotations

import copy
import hashlib
import json
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

#: A job's status in the store.
OK, FAILED = "ok", "failed"
STATUSES = (OK, FAILED)

#: Columns whose values depend on the wall clock or the machine, not on the job: they differ
#: between two runs of the same job, every other column does not.
WALL_CLOCK_COLUMNS = ("runtime_ms", "worker", "started_at", "finished_at", "wall_s", "cpu_s",
                      "robosim_version", "source_commit")


def canonical_json(value: Any) -> str:
    """``value`` as JSON with sorted keys and no spaces: one text for one value (NaN refused)."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def job_key(params: dict[str, Any]) -> str:
    """The job key: the SHA-256 (hex) of the canonical JSON of the job's parameters."""
    return hashlib.sha256(canonical_json(params).encode("utf-8")).hexdigest()


_NOT_IDENT = re.compile(r"[^0-9A-Za-z_]+")


def param_column(name: str) -> str:
    """The store column of parameter ``name``: ``p_`` and the name with every run of other
    characters than letters, digits and ``_`` made one ``_`` (``sonar.dropout`` ->
    ``p_sonar_dropout``, ``walls[0].thickness`` -> ``p_walls_0_thickness``): a plain SQL name."""
    return "p_" + _NOT_IDENT.sub("_", name).strip("_")


def apply_overrides(world: dict[str, Any],
                    overrides: tuple[tuple[str, Any], ...]) -> dict[str, Any]:
    """A deep copy of the world dict ``world`` with each ``(key, value)`` of ``overrides``
    set in order (``key`` as :func:`robosim.world.overrides.parse_key` reads it); mappings
    missing on the way are made. ``ValueError`` when the path runs through a value that is not
    a mapping or a list, or past a list's end. ``world`` itself is never changed (jobs share it)."""
    # Here, not at the top: robosim.world loads numba, which the store and reports never need.
    from robosim.world.overrides import parse_key

    out = copy.deepcopy(world)
    for key, value in overrides:
        parts = parse_key(key)
        node: Any = out
        for depth, p in enumerate(parts):
            if isinstance(p, int):
                if not isinstance(node, list) or p >= len(node):
                    raise ValueError(f"{key}: no item [{p}] to set")
            elif not isinstance(node, dict):
                raise ValueError(f"{key}: {p!r} cannot be set in a value that is not a mapping")
            if depth == len(parts) - 1:
                node[p] = copy.deepcopy(value)
            else:
                nxt = node[p] if isinstance(p, int) else node.get(p)
                if nxt is None:  # a section the world leaves out
                    nxt = node[p] = {}
                node = nxt
    return out


@dataclass(frozen=True)
class MapEvaluation:
    """A job that scores its map as it runs (``robosim compare``) instead of the plain run:
    the map metrics every ``every`` control steps; ``keep_maps``: the final masses and the
    ground truth in the result too; ``replay``: a trace file (``robosim run --save-trace``)
    driven instead of the controller, its sonars read again with the job's seed."""

    every: int
    keep_maps: bool = False
    replay: str | None = None


@dataclass(frozen=True)
class SweepJob:
    """One run of a sweep.

    ``params``: the canonical parameters (``world``, ``controller``, ``rule``, ``seed``, one
    entry per ``set`` key, and what a source adds), JSON-ready, whose hash is ``key``.
    ``world``: the world dict its source validated, shared by all the jobs of that world and
    never changed; ``overrides``: the ``(key, value)`` pairs that make it this job's world
    (:meth:`world_dict`), so that ten thousand jobs do not hold ten thousand copies of a world.
    ``base_dir``: where the world's relative paths resolve. ``extra``: result keys the source
    adds (a BARN world's ``world_id``...). ``world_file``: the ``world_file`` result key (the
    world as the spec names it). ``index``: the job's place in the sweep's order.
    ``map_metrics``: score the final map against the ground truth. ``finish``: what the
    job's source adds to its result row, in place (BARN's score); a module-level function, so
    that the job pickles for a worker. ``evaluation``: run as :class:`MapEvaluation` says
    instead (its result is then the evaluation's, not a store row)."""

    key: str
    index: int
    params: dict[str, Any] = field(hash=False)
    world: dict[str, Any] = field(hash=False, repr=False)
    overrides: tuple[tuple[str, Any], ...] = ()
    base_dir: str | None = None
    extra: tuple[tuple[str, Any], ...] = ()
    world_file: str | None = None
    map_metrics: bool = True
    finish: Callable[[dict[str, Any]], None] | None = field(default=None, repr=False)
    evaluation: MapEvaluation | None = None

    def world_dict(self) -> dict[str, Any]:
        """This job's world: :attr:`world` with :attr:`overrides` applied (a new dict)."""
        return apply_overrides(self.world, self.overrides)


@dataclass(frozen=True)
class JobOutcome:
    """What running one job gave. ``result``: the result dict (empty when failed); ``error``:
    ``"Type: message"`` of a failure and ``traceback`` its full text; ``worker``: host and
    process that ran it; times in UTC ISO 8601, ``wall_s`` (wall clock) and ``cpu_s`` (the
    worker's CPU time) in seconds; ``robosim_version`` and ``source_commit`` of the code that
    ran it."""

    key: str
    index: int
    status: str
    result: dict[str, Any]
    error: str | None = None
    traceback: str | None = None
    worker: str = ""
    started_at: str = ""
    finished_at: str = ""
    wall_s: float = 0.0
    cpu_s: float = 0.0
    robosim_version: str = ""
    source_commit: str | None = None
