"""The world file's schema: the validated, frozen models of every key (``World`` and its parts).

A world file is YAML (every key in ``robosim/data/worlds/README.md``): lengths in metres, angles in
degrees, origin lower left, +x right, +y up, heading 0 along +x, counter-clockwise positive. The
models hold the file's values (degrees; convert with ``math.radians``); :attr:`World.start_pose`
is in radians. The defaults are those of the parameter classes the simulation builds from the
models (:class:`~robosim.sensing.base.RingParams`, :class:`~robosim.evidence.inverse_model.
InverseModel`), read from them here, and the Pioneer's drive limits of :mod:`robosim.pioneer`,
which :class:`~robosim.sim.base.DriveLimits` defaults to as well: one source each.
"""

from __future__ import annotations

import bisect
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AllowInfNan,
    BaseModel,
    ConfigDict,
    Field,
    PlainValidator,
    PrivateAttr,
    Strict,
    StrictBool,
    StrictInt,
    StrictStr,
    field_validator,
    model_validator,
)

from robosim import geometry, pioneer
from robosim.evidence.base import PAPER_CELL_M, canonical_rule
from robosim.evidence.inverse_model import InverseModel
from robosim.sensing.base import SPECULAR_MAX_INCIDENCE_DEG, RingParams

#: The default goal is the centre of the upper-right cell this size (or the grid's, if coarser).
DEFAULT_GOAL_CELL_M = PAPER_CELL_M


def _default(cls: type, name: str) -> Any:
    """The default of field ``name`` of the dataclass ``cls``: the one source of that default."""
    return cls.__dataclass_fields__[name].default

#: A finite number; an int is accepted, a string or a bool is not.
Num = Annotated[float, Strict(), AllowInfNan(False)]
Point = tuple[Num, Num]


def _show(v: Any) -> str:
    text = repr(v)
    return (text if len(text) <= 40 else text[:37] + "...") + f" ({type(v).__name__})"



def _scalar(v: Any) -> bool | int | float:
    if isinstance(v, (bool, int)) or (isinstance(v, float) and math.isfinite(v)):
        return v
    raise ValueError(f"expected a finite number or a bool, got {_show(v)}")


Geometry = tuple[geometry.Capsules, list[tuple[int, str]], "np.ndarray | None"]


class WorldCache:
    """Derived data of a World (its wall geometry), computed once; not part of its value, so
    it compares equal to any other cache."""

    def __init__(self, geom: Geometry | None = None) -> None:
        self.geom = geom

    def __eq__(self, other: object) -> bool:
        return isinstance(other, WorldCache)

    __hash__ = None  # type: ignore[assignment]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Arena(_Spec):
    width: Num = Field(gt=0)  #: m
    height: Num = Field(gt=0)  #: m
    border: StrictBool = True  #: closed walls along the four edges


class Start(_Spec):
    x: Num  #: m
    y: Num  #: m
    heading: Num = 0.0  #: degrees, CCW from +x


class Goal(_Spec):
    x: Num  #: m
    y: Num  #: m


class Arc(_Spec):
    """Runs counter-clockwise from ``start`` to ``end`` (degrees from +x); ``end - start`` is
    taken modulo 360, and a non-zero multiple of 360 is a full ring."""

    center: Point  #: m
    radius: Num = Field(gt=0)  #: m
    start: Num  #: degrees
    end: Num  #: degrees
    thickness: Num = Field(0.1, gt=0)  #: m


class Circle(_Spec):
    """A solid round post."""

    center: Point  #: m
    radius: Num = Field(gt=0)  #: m


class Wall(_Spec):
    """Exactly one of ``points`` (a polyline, with ``thickness`` and ``closed``), ``arc``,
    ``circle``."""

    points: list[Point] | None = None  #: m
    thickness: Num | None = Field(None, gt=0)  #: m, polyline only; default 0.1
    closed: StrictBool | None = None  #: polyline only; default false
    arc: Arc | None = None
    circle: Circle | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> Wall:
        kinds = [k for k in ("points", "arc", "circle") if getattr(self, k) is not None]
        if len(kinds) != 1:
            got = f"; got {' and '.join(kinds)}" if kinds else ""
            raise ValueError(f"expected exactly one of 'points', 'arc', 'circle'{got}")
        for k in ("thickness", "closed"):
            if self.points is None and getattr(self, k) is not None:
                where = " (put it inside the arc mapping)" if k == "thickness" and self.arc else ""
                raise ValueError(f"{k!r} belongs to a polyline ('points'){where}")
        return self


class MapSpec(_Spec):
    file: StrictStr = Field(min_length=1)  #: relative to the world file's folder
    #: ``auto`` (by the file's extension) or a name in robosim.world.maps.MAP_FORMATS
    format: StrictStr = "auto"
    cell_size: Num = Field(1.0, gt=0)  #: m per map cell
    origin: Point = (0.0, 0.0)  #: m, world position of the map's lower-left corner


    @field_validator("format")
    @classmethod
    def _known_format(cls, v: str) -> str:
        from robosim.world.maps import MAP_FORMATS

        if v != "auto":
            MAP_FORMATS.canonical(v)  # ValueError names the known formats
        return v


class Robot(_Spec):
    max_speed: Num = Field(pioneer.MAX_SPEED_MPS, gt=0)  #: m/s
    max_turn_rate: Num = Field(pioneer.MAX_TURN_RATE_DPS, gt=0)  #: deg/s
    max_accel: Num = Field(pioneer.MAX_ACCEL_MPS2, gt=0)  #: m/s²
    max_turn_accel: Num = Field(pioneer.MAX_TURN_ACCEL_DPS2, gt=0)  #: deg/s²


class Sonar(_Spec):
    divergence: Num = Field(pioneer.SONAR_DIVERGENCE_DEG, gt=0, lt=180)  #: degrees, full beam
    rays: StrictInt = Field(_default(RingParams, "rays_per_sonar"), ge=1)  #: rays per beam
    min_range: Num = Field(_default(RingParams, "min_range_m"), gt=0)  #: m
    max_range: Num = Field(_default(RingParams, "max_range_m"), gt=0)  #: m
    noise_std: Num = Field(_default(RingParams, "noise_std_m"), ge=0)  #: m, Gaussian
    #: fraction: range * prop * U(-1, 1)
    noise_prop: Num = Field(_default(RingParams, "noise_prop"), ge=0, lt=1)
    dropout: Num = Field(_default(RingParams, "dropout_prob"), ge=0, lt=1)  #: P(no echo)
    #: smooth walls: no echo beyond specular_angle
    specular: StrictBool = _default(RingParams, "specular")
    #: degrees of incidence from the normal
    specular_angle: Num = Field(SPECULAR_MAX_INCIDENCE_DEG, ge=0, le=90)


class Grid(_Spec):
    cell_size: Num = Field(PAPER_CELL_M, gt=0)  #: m
    rule: StrictStr = "dsmh"  #: a name or alias of robosim.evidence.RULES
    eps: Num = Field(_default(InverseModel, "eps_m"), gt=0)  #: m
    kappa: Num = Field(_default(InverseModel, "kappa"), gt=0, le=1)
    variant: Literal["corrected", "literal"] = _default(InverseModel, "variant")
    angular_weighting: StrictBool = _default(InverseModel, "angular_weighting")
    #: a reading with no echo: paper (empty to max range), discount, ignore
    no_echo: Literal["paper", "discount", "ignore"] = _default(InverseModel, "no_echo")
    #: factor on a no-echo reading's committed mass under ``no_echo: discount``
    no_echo_discount: Num = Field(_default(InverseModel, "no_echo_discount"), ge=0, le=1)

    @field_validator("rule")
    @classmethod
    def _known_rule(cls, v: str) -> str:
        canonical_rule(v)  # ValueError names the known rules
        return v


class Controller(_Spec):
    type: StrictStr = Field("reactive", min_length=1)  #: a name in robosim.control.CONTROLLERS
    params: dict[StrictStr, Annotated[bool | int | float, PlainValidator(_scalar)]] = Field(
        default_factory=dict
    )  #: checked by the controller registry


class Limits(_Spec):
    max_time: Num = Field(300.0, gt=0)  #: s
    dt: Num = Field(0.1, gt=0, le=1)  #: s, control step
    goal_tolerance: Num = Field(0.4, gt=0)  #: m
    #: s: a run ends as ``stuck`` when the robot stays within ``stall_radius`` for this long
    stall_time: Num = Field(60.0, gt=0)
    stall_radius: Num = Field(0.5, gt=0)  #: m


class World(_Spec):
    """A validated world. Build with :func:`load_world` or :func:`world_from_dict`."""

    name: StrictStr = Field(min_length=1)
    arena: Arena
    start: Start
    goal: Goal | None = None  #: default: centre of the upper-right grid cell
    walls: list[Wall] = Field(default_factory=list)
    map: MapSpec | None = None
    seed: StrictInt = Field(0, ge=0)
    robot: Robot = Field(default_factory=Robot)
    sonar: Sonar = Field(default_factory=Sonar)
    grid: Grid = Field(default_factory=Grid)
    controller: Controller = Field(default_factory=Controller)
    limits: Limits = Field(default_factory=Limits)

    _source: str = PrivateAttr("<dict>")
    _base_dir: Path | None = PrivateAttr(None)
    _cache: WorldCache = PrivateAttr(default_factory=lambda: WorldCache())

    @property
    def source(self) -> str:
        """Where the world came from (the file path as given, or ``"<dict>"``)."""
        return self._source

    @property
    def base_dir(self) -> Path | None:
        """The folder relative map paths are resolved against (``None``: the working dir)."""
        return self._base_dir

    @property
    def goal_xy(self) -> tuple[float, float]:
        """The goal (x, y), metres, the default applied."""
        if self.goal is not None:
            return (self.goal.x, self.goal.y)
        # The paper's 80 cm cell (or the grid's, if coarser): a finer grid must not move the
        # goal into the border wall's corner.
        c = max(self.grid.cell_size, DEFAULT_GOAL_CELL_M)
        return (self.arena.width - c / 2, self.arena.height - c / 2)

    @property
    def start_pose(self) -> tuple[float, float, float]:
        """The start as (x m, y m, heading rad)."""
        return (self.start.x, self.start.y, math.radians(self.start.heading))

    @property
    def map_path(self) -> Path | None:
        """The map file resolved against :attr:`base_dir`, or ``None`` without a map."""
        if self.map is None:
            return None
        return (self._base_dir or Path(".")) / self.map.file

    def capsules(self) -> geometry.Capsules:
        """All walls as capsules, metres, in order: border, ``walls`` (item by item), map."""
        return self._geometry()[0]

    def _geometry(self) -> Geometry:
        if self._cache.geom is None:
            from robosim.world.walls import build_geometry  # the walls need the model

            self._cache.geom = build_geometry(self)
        return self._cache.geom

    def wall_label(self, index: int) -> str:
        """Which item capsule ``index`` comes from: ``"walls[2]"``, ``"the arena border"``..."""
        ends = self._geometry()[1]
        return ends[bisect.bisect_right([e for e, _ in ends], index)][1]

    def with_overrides(
        self,
        *,
        seed: int | None = None,
        rule: str | None = None,
        cell_size: float | None = None,
        controller: str | None = None,
    ) -> World:
        """A validated copy with some settings replaced (``None``: keep). A new controller
        type starts with empty ``params`` (the old ones belong to the old controller)."""
        data = self.model_dump(exclude_none=True)
        if seed is not None:
            data["seed"] = seed
        if rule is not None:
            data["grid"]["rule"] = rule
        if cell_size is not None:
            data["grid"]["cell_size"] = cell_size
        if controller is not None and controller != self.controller.type:
            data["controller"] = {"type": controller, "params": {}}
        # The overridable settings never move a wall: the copy reuses the geometry.
        from robosim.world.loading import make_world  # loading validates with this model

        new = make_world(data, f"{self.source} (with overrides)", self._base_dir, self._cache.geom)
        new._source = self._source
        return new


