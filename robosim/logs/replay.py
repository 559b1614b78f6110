"""A sonar log as a trace, so that the HTML replay (``robosim.viz.html``) shows its map reading by
reading with the cell inspector working on the real readings.

The trace's world is the log's: an arena that is the log's grid (no walls but its border), the
sonar's beam width and range limit and the grid's model options those of the log's map, the
start its first pose. Replayed, the trace's readings give the masses of :func:`map_log`, bit for
bit (the same readings, fused in the same order by the same update). A laser log's replay is
:mod:`robosim.logs.laser_replay`'s.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from robosim.errors import UsageError
from robosim.logs.base import SONAR, read_log
from robosim.logs.mapping import LogMap


def log_world(lm: LogMap, *, name: str) -> dict:
    """The world dict of a mapped sonar log (see the module's docstring)."""
    g, mdl = lm.grid, lm.grid.model
    ny, nx = g.shape
    first = lm.first_pose
    return {
        "name": name,
        # A border, though the log has no walls: the world checks refuse a world with no wall
        # item at all (robosim.world.checks); the replay draws it as the grid's frame.
        "arena": {"width": nx * g.cell_size_m, "height": ny * g.cell_size_m, "border": True,
                  "origin": [g.x_min_m, g.y_min_m]},
        "start": {"x": first[0], "y": first[1], "heading": math.degrees(first[2])},
        "sonar": {"divergence": math.degrees(mdl.divergence_rad), "max_range": mdl.max_range_m},
        "grid": {"cell_size": g.cell_size_m, "rule": g.rule, "eps": mdl.eps_m,
                 "kappa": mdl.kappa, "variant": mdl.variant,
                 "angular_weighting": mdl.angular_weighting, "no_echo": mdl.no_echo,
                 "no_echo_discount": mdl.no_echo_discount},
    }


def log_trace(lm: LogMap, path: Path, *, name: str):
    """A :class:`~robosim.sim.trace.Trace` of the sonar log at ``path`` mapped as ``lm``: one
    row per ring reading (robot pose, sonar world poses, ranges), no commands (NaN)."""
    from robosim.sim.trace import Trace, capsules_digest
    from robosim.world.loading import world_from_dict

    if lm.survey.scans["laser"]:
        raise UsageError("--html: the replay's cell inspector recomputes sonar fusions; this "
                         "log holds laser scans (write --png or --save-grid)")
    robot, sonar, ranges = [], [], []
    s = None
    for rec in read_log(path, fmt=lm.fmt):
        if rec.kind != SONAR:
            continue
        if s is None:
            s = len(rec.ranges_m)
        elif len(rec.ranges_m) != s:
            raise UsageError(f"--html: line {rec.line}: {len(rec.ranges_m)} sonars, the first "
                             f"reading had {s}; the replay needs one ring")
        robot.append(rec.pose)
        sonar.append(rec.beam_poses())
        ranges.append(rec.ranges_m)
    n = len(robot)
    data = log_world(lm, name=name)
    world = world_from_dict(data, source=f"the world of {path}")
    return Trace(
        robot_poses=np.asarray(robot, dtype=np.float64).reshape(n, 3),
        sonar_poses=np.asarray(sonar, dtype=np.float64).reshape(n, s or 0, 3),
        ranges_m=np.asarray(ranges, dtype=np.float64).reshape(n, s or 0),
        commands=np.full((n, 2), np.nan), world=world.model_dump(mode="json", exclude_none=True),
        base_dir=None, walls_digest=capsules_digest(world), outcome="log", success=False,
        sim_time_s=lm.survey.t1_s - lm.survey.t0_s, path_length_m=lm.survey.path_m, steps=n)
