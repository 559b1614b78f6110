"""The planner's parameters: the local steering's and its own (a module of their own, so that
the planner's field staging can read them without importing the planner)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from robosim import pioneer
from robosim.control.steering import SteeringParams


@dataclass(frozen=True)
class PlannerParams(SteeringParams):
    """The local steering's parameters (:class:`robosim.control.steering.SteeringParams`, all
    accepted so a shared params dict works) plus the planner's own:

    ``unknown_cost``: traversal cost of an unknown cell relative to an empty one (>= 1: the robot
    explores, but prefers what it has seen to be free); ``block_m``: how far obstacle cells are
    grown into impassable cells, metres (default the footprint's half-width, what a straight passage
    needs), rounded to cells by :func:`~robosim.paths.traversal.block_cells_for`; ``inflate_m``: how
    far they are grown into the costly band, metres (default the footprint's radius, what turning in
    place needs), rounded by :func:`~robosim.paths.traversal.inflate_cells_for`; ``near_cost``:
    what a band cell costs on top of its own cost (a tight passage is taken when the way round is
    longer by more than that many cells per cell of it); ``confirm_m``: an obstacle cell is
    *confirmed* once the arc of an echo from within this range, metres, has crossed it,
    :data:`~robosim.control.planner_memory.CONFIRM_BEYOND_M` beyond the echo's range (the arc of a
    15° beam is then at most 0.52 m wide), and unconfirmed obstacle cells cost ``unconfirmed_cost``
    cells of empty travel instead of being impassable (see
    :class:`~robosim.control.planner.Planner`); ``inspect_m``: an obstacle cell is *inspected* once
    the arc of an echo from within this range, metres, has crossed it (the arc of a 15° beam at 1 m
    is 0.26 m wide, about a cell of a maze's grid; only cells confirmed as well count, so a value
    above ``confirm_m`` acts as ``confirm_m``): while the goal is unreachable, breaches not yet
    inspected are gone to first, and the run is reported stuck only at an inspected one (see
    :class:`~robosim.control.planner.Planner`); ``w_cost``: weight of the fall of the cost-to-go
    along a direction, per look-ahead length (following the field through empty cells scores 1);
    ``stuck_after_s``: how long, seconds, the goal must stay unreachable with the robot at the
    cheapest breach (see :class:`~robosim.control.planner.Planner`) before the run is reported
    stuck, so that one noisy step cannot end a run; ``echo_block_m``: cells holding a remembered
    echo within this distance of the robot, metres, are planned as obstacles whatever they were
    decided (0 turns this off); ``field_lookahead_m``: how far along each candidate direction the
    field is read, metres (short, so that the robot follows the field's slope, which keeps it off
    walls and at speed, rather than the longest straight run); ``squeeze_m``: the gap, metres,
    kept on each side of the body to remembered echoes when no direction that keeps
    ``clearance_m`` goes down the field (a door the sonars narrow: see
    :meth:`~robosim.control.planner.Planner.choose`; a value above ``clearance_m`` acts as
    ``clearance_m``); ``squeeze_after_s``: for how long, seconds, that must have lasted first (a
    maze's corner is turned within it; at the UoA lab's door the robot turned on the spot for a
    minute). Without the wait the squeeze took 83 of the 90 deep maze runs' corners closer,
    down to 0.040 m from a wall (0.137 m without any squeeze).

    ``brake_mps2`` (0.5 m/s², half the Pioneer's acceleration limit, where ``reactive`` keeps the
    paper-era linear ``slow_m`` ramp): the robot drives near an echo ahead no faster than it can
    stop from (:func:`robosim.control.steering.drive_toward`); the ramp kept it below top speed
    within 1.1 m of every wall ahead: 48% of the steps of one deep maze problem (number 3).

    ``mover_guard_s``: the horizon, seconds, over which the guard against movers
    (:class:`robosim.control.planner_movers.MoverGuard`) checks the chosen direction against
    the echoes that approach (0, the default: no guard, the planner as it is without it);
    ``mover_margin_m``: the gap, metres, it keeps beyond the footprint's radius from them.
    ``mover_vo_s``: the horizon, seconds, of the guard over commands
    (:class:`robosim.control.planner_movers.VelocityGuard`: stop and reverse among them, the
    choice by the field's cost-to-go plus a threat penalty), which keeps ``mover_margin_m``
    too (0, the default: no such guard).

    ``specular_guard`` (false by default: the planner as it is without it): for a ring whose
    walls are specular (``sonar.preset: pioneer``), where a beam that meets a wall at grazing
    incidence gets no echo from it and its reading is that of something farther, a close echo's
    confirmation (``confirm_m``) outweighs the carving of far beams: carving spares the cells
    the grid decides obstacles and the confirmed ones, a carved cell an echo later confirms is
    carved no more, and confirmed cells are planned as obstacles unless visited (as held
    cells are: the field falls back on the decisions without them when they close the goal
    off). See :meth:`robosim.control.planner_memory.CellMemory.step` and ``docs/sensing.md``.

    ``turn_guard_m`` (0, the default: no guard, the planner as it is without it): the gap,
    metres, a turn on the spot keeps between the footprint and the remembered echoes, its sweep
    checked before it is commanded and replaced by a creep forward or backward with the turn
    when it would come nearer (:mod:`robosim.control.planner_turn`); while a sonar reads its
    minimum range, where the echoes cannot tell touching from a gap, the body's outline near it
    is kept on ground the body has swept (its trail of poses). A parameter of its own,
    not part of ``specular_guard``: the corner's sweep is the body's geometry, after a squeeze
    along any wall, whatever the ring.

    ``w_empty`` and ``w_heading`` weigh the same terms as for ``reactive`` (mean m_E out to
    ``lookahead_m``; keeping the direction chosen last step); ``lookahead_m`` also caps the corridor
    check of :meth:`robosim.control.planner.Planner.choose`. ``w_goal`` is not used: the field
    replaces the cosine to the goal.
    """

    unknown_cost: float = 2.0
    brake_mps2: float = 0.5
    inflate_m: float = pioneer.FOOTPRINT_RADIUS_M
    w_cost: float = 1.0
    stuck_after_s: float = 2.0
    echo_block_m: float = 1.0
    field_lookahead_m: float = 1.0
    block_m: float = pioneer.HALF_WIDTH_M
    near_cost: float = 3.0
    confirm_m: float = 2.0
    unconfirmed_cost: float = 20.0
    inspect_m: float = 1.0
    #: Four times the range noise's standard deviation (1 cm): an echo point lies on its beam's
    #: axis at the range of the nearest surface in the beam, in free space at or before that
    #: surface, so the margin is for the noise, not for the beam's width.
    squeeze_m: float = 0.04
    squeeze_after_s: float = 1.0
    mover_guard_s: float = 0.0
    mover_margin_m: float = 0.3
    mover_vo_s: float = 0.0
    specular_guard: bool = False
    turn_guard_m: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.unknown_cost < 1.0:
            raise ValueError(
                f"controller.params.unknown_cost: must be >= 1, got {self.unknown_cost}")
        if not (math.isfinite(self.inspect_m) and self.inspect_m >= 0.0):
            raise ValueError("controller.params.inspect_m: must be a finite number >= 0, "
                             f"got {self.inspect_m}")
        for name in ("mover_guard_s", "mover_margin_m", "mover_vo_s", "turn_guard_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"controller.params.{name}: must be a finite number >= 0, "
                                 f"got {v}")
        if not isinstance(self.specular_guard, bool):
            raise ValueError("controller.params.specular_guard: must be true or false, "
                             f"got {self.specular_guard!r}")
        if not self.unconfirmed_cost >= 1.0:
            raise ValueError("controller.params.unconfirmed_cost: must be >= 1 (inf allowed), "
                             f"got {self.unconfirmed_cost}")
