"""The contract of control: what a controller sees, what it returns, and the registry of them.

A controller is a callable ``(Observation) -> Command`` built by a factory registered in
:data:`CONTROLLERS` by name and entry point (``"module:attr"``, imported on first use); adding one
is adding one factory and one line (:func:`register` from outside the package). A factory takes
keyword parameters (the world file's ``controller.params``) and has a ``params_class``, a frozen
dataclass whose fields are the parameters, which :func:`check_params` checks them against.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from robosim import pioneer
from robosim.registry import Registry

if TYPE_CHECKING:
    from robosim.evidence.grid import EvidenceGrid


@dataclass(frozen=True)
class Observation:
    """What a controller sees at one control step (world frame, metres, radians, seconds)."""

    x_m: float
    y_m: float
    heading_rad: float
    goal_xy: tuple[float, float]
    goal_tolerance_m: float
    grid: EvidenceGrid
    ranges_m: np.ndarray  # (16,) the last ring, inf = no echo
    sonar_poses: np.ndarray  # (16, 3) world poses of the sonars at that reading
    time_s: float
    dt_s: float
    max_speed_mps: float
    max_turn_rate_radps: float
    #: (k, 2) world points of the echoes of the last few seconds (``EchoMemory``): the
    #: short-term sensor memory the safety checks use between coarse cells.
    echo_points: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))
    #: The drive's acceleration limits (m/s², rad/s²) and its velocity when the ring was read
    #: (m/s, rad/s): what a dynamic window (``dwa``) is built from.
    max_accel_mps2: float = pioneer.MAX_ACCEL_MPS2
    max_turn_accel_radps2: float = math.radians(pioneer.MAX_TURN_ACCEL_DPS2)
    v_mps: float = 0.0
    omega_radps: float = 0.0
    #: The last laser scan (empty without a ``laser:`` section): each beam's world pose
    #: ``(n, 3)`` (x m, y m, heading rad) and its range ``(n,)`` in metres (inf: no return),
    #: read beside the ring's ``ranges_m`` and ``sonar_poses`` by a controller that takes
    #: the last scan's echoes (``dwa``).
    laser_poses: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))
    laser_ranges_m: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))


@dataclass(frozen=True)
class Command:
    """Forward speed (m/s) and turn rate (rad/s, counter-clockwise); ``stuck`` ends the run
    with outcome ``stuck`` (the controller knows the goal cannot be reached)."""

    v_mps: float
    omega_radps: float
    stuck: bool = False
    reason: str = ""


class Controller(Protocol):
    name: str

    def __call__(self, obs: Observation) -> Command: ...


ControllerFactory = Callable[..., Controller]

#: The controllers by name.
CONTROLLERS: Registry[ControllerFactory] = Registry("controller")
CONTROLLERS.register("reactive", "robosim.control.reactive:Reactive")
CONTROLLERS.register("planner", "robosim.control.planner:Planner")
CONTROLLERS.register("vfh", "robosim.control.vfh:VFHPlus")
CONTROLLERS.register("dwa", "robosim.control.dwa:DWA")
CONTROLLERS.register("bug2", "robosim.control.bug2:Bug2")
CONTROLLERS.register("teleop", "robosim.control.teleop:Teleop")
#: The evidence grid's cell, metres, that a controller gets when the world file gives none
#: (``grid.cell_size``); a controller not listed gets the paper's 0.8 m
#: (:data:`robosim.evidence.base.PAPER_CELL_M`). The planner plans on the evidence grid, and a
#: door must be a row of free cells on it: a 0.9 m door between walls smeared over 0.8 m cells
#: never is, and the planner timed out in 4 of 6 of Stage's floor plans at 0.8 m (5 of 6 reached
#: the goal at 0.2 m; docs/buildings.md). ``reactive`` keeps the paper's cell, and Table 1.
#: VFH+ and DWA read the grid as their papers' certainty grids, of 0.1 m cells (Borenstein and
#: Koren 1991; Ulrich and Borenstein 1998); Bug2 and teleop do not steer on the grid.
_DEFAULT_CELL_M: dict[str, float] = {"planner": 0.2, "vfh": 0.1, "dwa": 0.1, "bug2": 0.2,
                                     "teleop": 0.2}


def register(name: str, factory: ControllerFactory | str, *,
             default_cell_size_m: float | None = None) -> None:
    """Register a controller factory (or its ``"module:attr"`` entry point) under ``name``; a
    taken name is refused. The factory needs a ``params_class`` (see :func:`check_params`).
    ``default_cell_size_m``: the grid cell its worlds get when they give none (default: the
    paper's 0.8 m)."""
    CONTROLLERS.register(name, factory)
    if default_cell_size_m is not None:
        _DEFAULT_CELL_M[name] = float(default_cell_size_m)


def default_cell_size_m(name: str) -> float:
    """The evidence grid's cell, metres, for the controller ``name`` in a world file that gives
    no ``grid.cell_size``: 0.2 m for ``planner``, the paper's 0.8 m for ``reactive``."""
    from robosim.evidence.base import PAPER_CELL_M

    return _DEFAULT_CELL_M.get(CONTROLLERS.canonical(name), PAPER_CELL_M)


def make(name: str, params: dict | None = None) -> Controller:
    """Build the controller ``name`` with ``params``; ``ValueError`` naming what is wrong."""
    factory = CONTROLLERS.get(name)
    return factory(**check_params(name, params or {}))


def params_class(name: str) -> type:
    """The parameter dataclass of the controller ``name``."""
    factory = CONTROLLERS.get(name)
    cls = getattr(factory, "params_class", None)
    if cls is None or not dataclasses.is_dataclass(cls):
        raise ValueError(f"controller {name!r}: its factory has no params_class dataclass")
    return cls


def check_params(name: str, params: dict) -> dict:
    """``params`` checked against the controller's parameter dataclass (names and types)."""
    cls = params_class(name)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key, value in params.items():
        if key not in fields:
            near = difflib.get_close_matches(key, list(fields), n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise ValueError(f"controller.params.{key}: unknown parameter of {name!r}{hint}")
        want = str(getattr(fields[key].type, "__name__", fields[key].type))
        if want == "bool":
            ok = isinstance(value, bool)
        elif want == "int":
            ok = isinstance(value, int) and not isinstance(value, bool)
        else:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            ok = ok and math.isfinite(value)
        if not ok:
            what = {"bool": "true or false", "int": "a whole number"}.get(want, "a finite number")
            raise ValueError(f"controller.params.{key}: expected {what}, got {value!r}")
    cls(**params)  # runs the dataclass's own range checks
    return dict(params)
