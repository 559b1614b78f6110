"""A run's map scored against the ground truth: at its end, and as time series while it runs.

:class:`MapSampler` is a ``run(on_step=...)`` hook computing the map metrics
(:func:`robosim.evidence.metrics.grid_metrics`) every ``every`` control steps; :func:`evaluate`
runs a world with it (and the grid recording its conflict) and returns an :class:`Evaluation`;
:func:`evaluate_replay` does the same along a recorded trajectory (:mod:`robosim.sim.trace`),
fusing readings taken again at the recorded poses, so that rules compared that way differ by
their fusion alone. A run that asks for none of this is not touched: the metrics are computed
only by these hooks, and the conflict only by grids made to record it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from robosim.evidence.metrics import METRIC_NAMES, dynamic_metrics, grid_metrics, wall_metrics

if TYPE_CHECKING:
    from robosim.control.base import Controller
    from robosim.evidence.grid import EvidenceGrid
    from robosim.sim.simulation import Simulation
    from robosim.sim.trace import Trace
    from robosim.world.schema import World


#: s: the cells a mover held this long before a sample count as recently held (the ``moving``
#: label's truth, docs/dynamic.md).
RECENT_S = 2.0


def mover_masks(world: World, grid: EvidenceGrid, time_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(now, recent) ``(ny, nx)`` bool on ``grid``'s cells: those a mover of ``world`` holds at
    ``time_s``, and those it held at that time or at a control step of the :data:`RECENT_S`
    seconds before."""
    from robosim.world.movers import world_mover_mask

    kw = {"shape": grid.shape, "x_min_m": grid.x_min_m, "y_min_m": grid.y_min_m,
          "cell_m": grid.cell_size_m}
    now = world_mover_mask(world, time_s, **kw)
    recent = now.copy()
    dt = world.limits.dt
    for k in range(1, round(RECENT_S / dt) + 1):
        if time_s - k * dt < -1e-9:
            break
        recent |= world_mover_mask(world, time_s - k * dt, **kw)
    return now, recent


def world_map_metrics(world: World, grid: EvidenceGrid, time_s: float,
                      truth: np.ndarray) -> dict[str, float]:
    """:func:`grid_metrics` of ``grid`` against the walls' ``truth``; in a world with movers, the
    static metrics on the walls alone (over the cells no mover held recently, see
    :func:`robosim.evidence.metrics.wall_metrics`) and the changing world's
    (:data:`robosim.evidence.metrics.DYNAMIC_METRIC_NAMES`) at ``time_s``."""
    if not world.movers:
        return grid_metrics(grid, truth)
    now, recent = mover_masks(world, grid, time_s)
    out = wall_metrics(grid.masses, truth, recent, conflict_sum=grid.conflict_sum,
                       fusions=grid.updates)
    out.update(dynamic_metrics(grid.masses, grid.labels(), truth, now, recent))
    return out


class MapSampler:
    """A ``run(on_step=...)`` hook: the map metrics against ``truth (ny, nx)`` at every step that
    is a multiple of ``every`` (step 0, before any reading, included); ``None``: never (only
    :meth:`final`). The samples are rows of :attr:`rows`: ``step``, ``time_s`` and the metrics."""

    def __init__(self, truth: np.ndarray, *, every: int | None = 10) -> None:
        if every is not None and (int(every) != every or every < 1):
            raise ValueError(f"every: expected a whole number >= 1 or None, got {every!r}")
        self.truth = np.ascontiguousarray(truth, dtype=np.int8)
        self.every = every
        self.rows: list[dict[str, float]] = []
        self._last = -1
        self.sim: Simulation | None = None

    def __call__(self, sim: Simulation) -> None:
        self.sim = sim
        self.sample(sim.step, sim.time_s, sim.grid)

    def sample(self, step: int, time_s: float, grid: EvidenceGrid) -> None:
        """Take a sample at ``step`` if it is due (and not taken already)."""
        if self.every is None or step % self.every or step == self._last:
            return
        self._last = step
        row = grid_metrics(grid, self.truth)
        row["step"], row["time_s"] = step, time_s
        self.rows.append(row)

    def series(self) -> dict[str, list[float]]:
        """The samples as columns: ``step``, ``time_s`` and each metric of ``METRIC_NAMES``."""
        keys = ("step", "time_s", *METRIC_NAMES)
        return {k: [r[k] for r in self.rows] for k in keys}


@dataclass
class Evaluation:
    """A run (or a replay) with its map scored: ``summary`` (the run's summary dict), ``final``
    (the metrics at the end), ``series`` (sampled metrics), the final ``masses (ny, nx, 3)``
    and their ``truth``, and the grid's origin and cell size (metres)."""

    summary: dict[str, Any]
    final: dict[str, float]
    series: dict[str, list[float]]
    masses: np.ndarray
    truth: np.ndarray
    x_min_m: float
    y_min_m: float
    cell_size_m: float
    extra: dict[str, Any] = field(default_factory=dict)


def evaluate(world: World, *, every: int | None = 10, controller: Controller | None = None,
             hooks: Sequence[Callable[[Simulation], None]] = ()) -> Evaluation:
    """Run ``world`` with its map scored: the metrics every ``every`` steps and at the end
    (the grid records its conflict; its masses are those of a plain run); ``hooks`` are further
    ``on_step`` callables (after the sampler)."""
    from robosim.sim.simulation import run
    from robosim.world.truth import world_truth

    truth = world_truth(world)
    sampler = MapSampler(truth, every=every)

    def on_step(sim: Simulation) -> None:
        sampler(sim)
        for h in hooks:
            h(sim)

    result = run(world, controller=controller, on_step=on_step, track_conflict=True)
    sim = sampler.sim
    assert sim is not None
    sampler.sample(sim.step, sim.time_s, sim.grid)  # the last step, if it is due
    g = sim.grid
    return Evaluation(summary=result.summary(), final=grid_metrics(g, truth),
                      series=sampler.series(), masses=g.copy_masses(), truth=truth,
                      x_min_m=g.x_min_m, y_min_m=g.y_min_m, cell_size_m=g.cell_size_m)


def evaluate_replay(trace: Trace, world: World, *, every: int | None = 10) -> Evaluation:
    """Drive ``world`` along the trajectory of ``trace`` (which must have the same walls):
    the ring (and a laser) read again at each recorded pose with ``world``'s seed and
    sensors, fused by ``world``'s rule into ``world``'s grid, scored every ``every``
    readings. The navigation part of the summary is the trace's (the route is the recorded
    one)."""
    from robosim.sim.simulation import make_grid
    from robosim.sim.trace import ScanFuser, resense_all, trace_summary
    from robosim.world.truth import grid_truth

    again = resense_all(trace, world)  # the ring, and the laser of a world with one
    scans = None if world.laser is None else ScanFuser(world)
    grid = make_grid(world, track_conflict=True)
    truth = grid_truth(world, grid)
    sampler = MapSampler(truth, every=every)
    dt = world.limits.dt
    sampler.sample(0, 0.0, grid)
    for k in range(len(trace)):
        if grid.adaptive.on:  # as the run: a control step passes before each reading
            grid.age(dt)
        again.fuse(grid, k, scans)
        sampler.sample(k + 1, (k + 1) * dt, grid)
    summary = trace_summary(trace)
    summary.update(world=world.name, seed=world.seed, rule=grid.rule,
                   cell_size_m=grid.cell_size_m, kappa=grid.kappa, replayed=True,
                   controller=str(trace.world.get("controller", {}).get("type", "?")))
    return Evaluation(summary=summary, final=grid_metrics(grid, truth), series=sampler.series(),
                      masses=grid.copy_masses(), truth=truth, x_min_m=grid.x_min_m,
                      y_min_m=grid.y_min_m, cell_size_m=grid.cell_size_m)
