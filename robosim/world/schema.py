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
import reprlib
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

from pydantic import (
    AfterValidator,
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
from robosim.evidence.adapt import AdaptParams
from robosim.evidence.base import DEFAULT_RULE, PAPER_CELL_M, canonical_rule
from robosim.evidence.inverse_model import InverseModel
from robosim.evidence.laser_model import LaserModel
from robosim.sensing.base import SPECULAR_MAX_INCIDENCE_DEG, RingParams
from robosim.sensing.laser import LaserParams
from robosim.sensing.odometry import ESTIMATORS, LOCALIZATIONS, OdometryParams

if TYPE_CHECKING:
    from robosim.world.maps import PlacedMap

#: The default goal is the centre of the upper-right cell this size (or the grid's, if coarser).
DEFAULT_GOAL_CELL_M = PAPER_CELL_M


def _default(cls: type, name: str) -> Any:
    """The default of field ``name`` of the dataclass ``cls``: the one source of that default."""
    return cls.__dataclass_fields__[name].default

#: A finite number; an int is accepted, a string or a bool is not.
Num = Annotated[float, Strict(), AllowInfNan(False)]
Point = tuple[Num, Num]


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict, _REPR.maxstring, _REPR.maxother = 2, 4, 4, 40, 40


def _show(v: Any) -> str:
    """A short view of a value for a message: bounded, never the whole value (a YAML alias
    bomb's repr would take minutes and gigabytes)."""
    text = _REPR.repr(v)
    return (text if len(text) <= 40 else text[:37] + "...") + f" ({type(v).__name__})"



def _rule_name(v: str) -> str:
    return canonical_rule(v)  # RegistryError (a ValueError) names the known rules


#: A fusion rule's name or alias (``robosim.evidence.RULES``), held as its canonical name: past
#: the schema no one resolves an alias again.
RuleName = Annotated[StrictStr, AfterValidator(_rule_name)]


def _scalar(v: Any) -> bool | int | float:
    if isinstance(v, (bool, int)) or (isinstance(v, float) and math.isfinite(v)):
        return v
    raise ValueError(f"expected a finite number or a bool, got {_show(v)}")


#: A world's walls as capsules, the label of each item's last capsule, and its placed map.
Geometry = tuple[geometry.Capsules, list[tuple[int, str]], "PlacedMap | None"]


class WorldCache:
    """What the loader attaches to a World: its wall geometry (computed once, by the checks)
    and the function that validates a world dict (``remake``, for :meth:`World.with_overrides`),
    handed in so that the schema imports neither the walls nor the loader. Not part of the
    World's value: it compares equal to any other cache."""

    def __init__(self, geom: Geometry | None = None, placed: PlacedMap | None = None,
                 remake: Callable[..., World] | None = None) -> None:
        self.geom = geom
        #: The map, read and placed before the world was validated (to size its arena).
        self.placed = placed
        self.remake = remake

    def __eq__(self, other: object) -> bool:
        return isinstance(other, WorldCache)

    __hash__ = None  # type: ignore[assignment]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Arena(_Spec):
    """The rectangle the robot moves in: ``[x0, x0 + width] x [y0, y0 + height]`` with
    ``(x0, y0) = origin``. A world with a map may leave it out: it is then the map's extent."""

    width: Num = Field(gt=0)  #: m
    height: Num = Field(gt=0)  #: m
    border: StrictBool = True  #: closed walls along the four edges
    origin: Point = (0.0, 0.0)  #: m, world position of the lower-left corner

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max), metres."""
        x0, y0 = self.origin
        return (x0, y0, x0 + self.width, y0 + self.height)


class Start(_Spec):
    x: Num  #: m
    y: Num  #: m
    #: degrees, CCW from +x; reduced modulo 360 (its sign kept), so that 1e17 is a heading and
    #: not a number too large for the trigonometry; any |heading| < 360 is kept as given
    heading: Num = 0.0

    @field_validator("heading")
    @classmethod
    def _reduced(cls, v: float) -> float:
        return math.fmod(v, 360.0)  # exact, and the identity below 360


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
    """An occupancy map's file and placement. ``cell_size``, ``origin`` and ``yaw`` default to
    what the file itself says (a ROS map's ``resolution`` and ``origin``), else 1 m, (0, 0) and
    0. ``size`` stretches the map to that extent instead of ``cell_size`` (Stage's floorplan
    ``size``; cells may then be wider than tall). How pixels become walls: docs/buildings.md."""

    file: StrictStr = Field(min_length=1)  #: relative to the world file's folder
    #: ``auto`` (by the file's extension) or a name in robosim.world.maps.MAP_FORMATS
    format: StrictStr = "auto"
    cell_size: Num | None = Field(None, gt=0)  #: m per map cell
    size: tuple[Annotated[Num, Field(gt=0)], Annotated[Num, Field(gt=0)]] | None = None  #: m
    origin: Point | None = None  #: m, world position of the map's lower-left corner
    yaw: Num | None = None  #: degrees, CCW, the map turned about its origin
    #: what a cell the file leaves unknown (a ROS map's grey) is: a wall or free space
    unknown: Literal["solid", "free"] = "solid"
    #: m²: blocked specks and free pinholes smaller than this are removed (default: the
    #: format's, 0.01 for ros maps, 0 for the others)
    speckle: Num | None = Field(None, ge=0)

    @model_validator(mode="after")
    def _size_or_cell(self) -> MapSpec:
        if self.size is not None and self.cell_size is not None:
            raise ValueError("give 'cell_size' or 'size', not both")
        return self

    @field_validator("format")
    @classmethod
    def _known_format(cls, v: str) -> str:
        from robosim.world.maps import MAP_FORMATS

        if v != "auto":
            MAP_FORMATS.canonical(v)  # ValueError names the known formats
        return v


class SonarMount(_Spec):
    """One sonar of a robot of one's own, in the robot's frame."""

    x: Num  #: m, forward
    y: Num  #: m, left
    heading: Num  #: degrees, counter-clockwise from forward
    #: degrees, full beam; default ``sonar.divergence``
    divergence: Num | None = Field(None, gt=0, lt=180)


class Robot(_Spec):
    max_speed: Num = Field(pioneer.MAX_SPEED_MPS, gt=0)  #: m/s
    max_turn_rate: Num = Field(pioneer.MAX_TURN_RATE_DPS, gt=0)  #: deg/s
    max_accel: Num = Field(pioneer.MAX_ACCEL_MPS2, gt=0)  #: m/s²
    max_turn_accel: Num = Field(pioneer.MAX_TURN_ACCEL_DPS2, gt=0)  #: deg/s²
    #: m, the body's polygon in the robot's frame (robosim.world.robot); default the P2DX's,
    #: held counter-clockwise
    footprint: list[Point] | None = None
    #: the sonar layout; default the P2DX's 16
    sonars: list[SonarMount] | None = Field(None, min_length=1, max_length=256)

    @field_validator("footprint")
    @classmethod
    def _footprint(cls, v: list[tuple[float, float]] | None) -> list[tuple[float, float]] | None:
        if v is None:
            return v
        from robosim.world.robot import counter_clockwise, footprint_problem

        problem = footprint_problem(v)
        if problem is not None:
            raise ValueError(problem)
        return [(float(x), float(y)) for x, y in counter_clockwise(v)]

    @field_validator("sonars")
    @classmethod
    def _one_beam(cls, v: list[SonarMount] | None) -> list[SonarMount] | None:
        beams = sorted({m.divergence for m in v or () if m.divergence is not None})
        if len(beams) > 1:
            raise ValueError("every sonar's divergence must be the same (the ring and the "
                             f"inverse model take one beam width), got {beams}")
        return v


class Sonar(_Spec):
    #: false: the robot has no sonar ring (a laser alone); nothing is read or drawn for it
    enabled: StrictBool = True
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
    #: with specular: a specular ray is mirrored, and the second surface's echo is a long reading
    specular_bounce: StrictBool = _default(RingParams, "specular_bounce")
    #: P(a reading hears a neighbour's pulse instead)
    crosstalk: Num = Field(_default(RingParams, "crosstalk_prob"), ge=0, lt=1)
    #: s between the firings of one array's transducers; 0: the whole ring at once, each step
    fire_interval: Num = Field(0.0, ge=0)
    #: arrays of consecutive transducers that fire in parallel (the Pioneer's front and rear)
    fire_arrays: StrictInt = Field(1, ge=1)
    #: a named set of the keys above, as a real ring shows them (robosim.sensing.failures
    #: .PRESETS); a key given beside it wins where it differs from the key's default
    preset: Literal["none", "pioneer"] = "none"

    @model_validator(mode="before")
    @classmethod
    def _preset(cls, data: Any) -> Any:
        if isinstance(data, dict) and data.get("preset") not in (None, "none"):
            from robosim.sensing.failures import PRESETS

            preset = PRESETS.get(data["preset"])
            if preset is not None:  # an unknown name: the Literal names the known ones
                # A key beside the preset wins where it differs from the default: a validated
                # world's dump holds every key, most at their defaults.
                fields = cls.model_fields
                data = {**data, **{k: v for k, v in preset.items()
                                   if data.get(k, fields[k].default) == fields[k].default}}
        return data


Fraction3 = tuple[Annotated[Num, Field(ge=0, lt=1)], Annotated[Num, Field(ge=0, lt=1)],
                  Annotated[Num, Field(ge=0, lt=1)]]


class Odometry(_Spec):
    """Stage's odometry error model (``robosim.sensing.odometry``), used with
    ``localization: odometry`` (or a corrector)."""

    #: x, y, heading: full width E of the scale error drawn once per run in [-E/2, E/2]
    error: Fraction3 = _default(OdometryParams, "error")
    #: x, y, heading: standard deviation of the per-step noise on each factor
    noise: Fraction3 = _default(OdometryParams, "noise")


def _localization(v: str) -> str:
    if v != "truth" and v not in ESTIMATORS:
        built = ", ".join(["truth", *sorted(ESTIMATORS)])
        raise ValueError(f"{v!r} is not built (built: {built})")
    return v


#: What the robot's belief of its pose is: the truth, dead reckoning, or a corrector.
Localization = Annotated[Literal[LOCALIZATIONS],  # type: ignore[valid-type]
                         AfterValidator(_localization)]


class Laser(_Spec):
    """A scanning laser (``docs/laser.md``); a world without this section has none. The
    defaults are Stage's ``sicklaser``."""

    fov_deg: Num = Field(math.degrees(_default(LaserParams, "fov_rad")), gt=0, le=360)
    samples: StrictInt = Field(_default(LaserParams, "samples"), ge=1, le=100_000)  #: beams
    range_max_m: Num = Field(_default(LaserParams, "range_max_m"), gt=0.01, le=1000)
    noise_std_m: Num = Field(_default(LaserParams, "noise_std_m"), ge=0)  #: Gaussian
    #: where it sits on the robot: x m forward, y m left, heading degrees
    pose: tuple[Num, Num, Num] = (0.0, 0.0, 0.0)
    #: the inverse laser model (robosim.evidence.laser_model.LaserModel): the range error (m),
    #: the masses of a crossed cell and of a return's, and a beam with no return's treatment
    eps_m: Num = Field(_default(LaserModel, "eps_m"), ge=0)
    free_mass: Num = Field(_default(LaserModel, "free_mass"), ge=0, le=1)
    occupied_mass: Num = Field(_default(LaserModel, "occupied_mass"), ge=0, le=1)
    no_echo: Literal["empty", "discount", "ignore"] = _default(LaserModel, "no_echo")
    no_echo_discount: Num = Field(_default(LaserModel, "no_echo_discount"), ge=0, le=1)


class Grid(_Spec):
    #: m; default: the controller's (robosim.control.default_cell_size_m: 0.2 for planner,
    #: the paper's 0.8 for reactive), see :attr:`World.grid_cell_m`
    cell_size: Num | None = Field(None, gt=0)
    #: a name or alias of robosim.evidence.RULES, held as the canonical name (yager: dsmh)
    rule: RuleName = DEFAULT_RULE
    eps: Num = Field(_default(InverseModel, "eps_m"), gt=0)  #: m
    kappa: Num = Field(_default(InverseModel, "kappa"), gt=0, le=1)
    variant: Literal["corrected", "literal"] = _default(InverseModel, "variant")
    angular_weighting: StrictBool = _default(InverseModel, "angular_weighting")
    #: a reading with no echo: paper (empty to max range), discount, ignore
    no_echo: Literal["paper", "discount", "ignore"] = _default(InverseModel, "no_echo")
    #: factor on a no-echo reading's committed mass under ``no_echo: discount``
    no_echo_discount: Num = Field(_default(InverseModel, "no_echo_discount"), ge=0, le=1)
    # A changing world (robosim.evidence.adapt, docs/dynamic.md); every option off by default.
    #: keep the conflict per cell in its two kinds, K_EO and K_OE, and label moving cells
    conflict_kinds: StrictBool = _default(AdaptParams, "conflict_kinds")
    conflict_half_life: Num = Field(_default(AdaptParams, "half_life_s"), gt=0)  #: s
    #: 1/s: both masses discounted toward ignorance at this rate (0: never forgotten)
    forget: Num = Field(0.0, ge=0)
    forget_obstacle: Num | None = Field(None, ge=0)  #: 1/s, the obstacle mass's; default forget
    forget_empty: Num | None = Field(None, ge=0)  #: 1/s, the empty mass's; default forget
    #: the remembered conflict (either kind) from which a cell is labelled moving
    moving_threshold: Num = Field(_default(AdaptParams, "moving_threshold"), gt=0, le=1)

    def adapt_params(self) -> AdaptParams:
        """These options as the grid takes them."""
        return AdaptParams(
            conflict_kinds=self.conflict_kinds, half_life_s=self.conflict_half_life,
            forget_empty_per_s=self.forget if self.forget_empty is None else self.forget_empty,
            forget_obstacle_per_s=(self.forget if self.forget_obstacle is None
                                   else self.forget_obstacle),
            moving_threshold=self.moving_threshold)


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


#: m/s, the fastest a mover may go: near the robot the physics' sub-steps grow with the speed
#: (1 cm of closing each), so a bound keeps a step's cost bounded (200 sub-steps at most).
MAX_MOVER_SPEED_MPS = 20.0


class Wander(_Spec):
    """A random walk: straight legs at ``speed`` to points drawn uniformly in ``region``
    (the mover's centre stays in it), from a generator of its own seeded by the run's seed."""

    region: tuple[Num, Num, Num, Num]  #: m, (x0, y0, x1, y1), x1 > x0 and y1 > y0
    speed: Num = Field(gt=0, le=MAX_MOVER_SPEED_MPS)  #: m/s

    @model_validator(mode="after")
    def _ordered(self) -> Wander:
        x0, y0, x1, y1 = self.region
        if not (x1 > x0 and y1 > y0):
            raise ValueError(f"region [x0, y0, x1, y1] needs x1 > x0 and y1 > y0, got "
                             f"{list(self.region)}")
        return self


class Polynomial(_Spec):
    """The curve ``y = coeffs[0] x^n + ... + coeffs[n]`` (``numpy.polyval``'s order; x, y in
    metres) from ``x[0]`` to ``x[1]``, followed through ``samples`` waypoints evenly spaced in
    x: the kind of trajectory DynaBARN's generator makes."""

    coeffs: list[Num] = Field(min_length=1, max_length=16)
    x: tuple[Num, Num]  #: m, from, to (either order: the direction of travel)
    samples: StrictInt = Field(10, ge=2, le=1000)  #: waypoints along the curve

    @model_validator(mode="after")
    def _span(self) -> Polynomial:
        if self.x[0] == self.x[1]:
            raise ValueError("x [from, to] must differ")
        return self

    def points(self) -> list[tuple[float, float]]:
        """The ``samples`` waypoints (x, y), metres (inf or NaN where the curve overflows)."""
        n, (a, b) = self.samples, self.x
        out = []
        for i in range(n):
            x = a + (b - a) * i / (n - 1)
            y = 0.0
            for c in self.coeffs:  # Horner; a float that overflows is inf, not an error
                y = y * x + c
            out.append((x, y))
        return out


def _speed(v: Any) -> float | list[float]:
    def one(x: Any) -> float:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) \
                or not 0 < x <= MAX_MOVER_SPEED_MPS:
            raise ValueError(f"expected a speed in (0, {MAX_MOVER_SPEED_MPS:g}] (m/s) or a "
                             f"list of them, got {_show(x)}")
        return float(x)

    if isinstance(v, list):
        if not v:
            raise ValueError("expected a speed > 0 (m/s) or a list of them, got []")
        return [one(x) for x in v]
    return one(v)


#: A speed along a path: one value (m/s), or one per leg of the path, in order.
Speed = Annotated[float | list[float], PlainValidator(_speed)]


class Mover(_Spec):
    """A moving obstacle: one shape (``radius``: a disc; ``box``: length x width, its length
    along its motion) and one motion (``path`` or ``polynomial`` with ``speed``, ``mode``
    and ``phase``; or ``wander``). Its motion is a pure function of time
    (:mod:`robosim.world.movers`)."""

    radius: Num | None = Field(None, gt=0)  #: m
    box: tuple[Annotated[Num, Field(gt=0)], Annotated[Num, Field(gt=0)]] | None = None  #: m
    path: list[Point] | None = Field(None, min_length=2, max_length=10_000)  #: m, waypoints
    polynomial: Polynomial | None = None
    wander: Wander | None = None
    #: m/s along ``path`` or ``polynomial``: one value, or one per leg (a pingpong path of k
    #: points has k - 1 legs, run backwards on the way back; a loop has k)
    speed: Speed | None = None
    #: ``pingpong`` (the default): back and forth; ``loop``: on from the last waypoint to the
    #: first
    mode: Literal["pingpong", "loop"] | None = None
    phase: Num | None = None  #: s into the motion at t = 0 (default 0)

    @model_validator(mode="after")
    def _one_of_each(self) -> Mover:
        shapes = [k for k in ("radius", "box") if getattr(self, k) is not None]
        if len(shapes) != 1:
            got = f"; got {' and '.join(shapes)}" if shapes else ""
            raise ValueError(f"expected exactly one shape, 'radius' or 'box'{got}")
        kinds = [k for k in ("path", "polynomial", "wander") if getattr(self, k) is not None]
        if len(kinds) != 1:
            got = f"; got {' and '.join(kinds)}" if kinds else ""
            raise ValueError(f"expected exactly one motion, 'path', 'polynomial' or "
                             f"'wander'{got}")
        if self.wander is not None:
            extra = [k for k in ("speed", "mode", "phase") if getattr(self, k) is not None]
            if extra:
                raise ValueError(f"{extra[0]!r} belongs to a path or polynomial; a wander "
                                 f"has its own speed")
            return self
        if self.speed is None:
            raise ValueError(f"'speed' (m/s) is required with {kinds[0]!r}")
        from robosim.limits import MAX_COORD_M

        pts = self.path if self.path is not None else self.polynomial.points()
        if not all(abs(v) <= MAX_COORD_M for p in pts for v in p):
            raise ValueError(f"the {kinds[0]}'s points must lie within {MAX_COORD_M:g} m of "
                             f"the origin (`robosim limits`)")
        if isinstance(self.speed, list):
            points = len(self.path) if self.path is not None else self.polynomial.samples
            legs = points if self.mode == "loop" else points - 1
            if len(self.speed) != legs:
                raise ValueError(f"'speed' as a list needs one value per leg: {legs} for "
                                 f"{points} waypoints in mode {self.mode or 'pingpong'}, got "
                                 f"{len(self.speed)}")
        return self


#: The most further robots a world may hold (``robots:``): each senses, maps and decides every
#: control step, so a step costs about one robot's step per robot.
MAX_ROBOTS = 32


class OtherRobot(_Spec):
    """A further robot (``robots:``, :mod:`robosim.sim.robots`): the world's robot model
    (``robot``) at its own ``start`` with its own ``goal``, deciding with its own
    ``controller`` and fusing with its own ``rule`` into a grid of its own (each default: the
    world's); ``sonar``: keys of the world's ``sonar`` section changed for this robot only."""

    #: [x m, y m] or [x m, y m, heading degrees]; the heading reduced modulo 360 as ``start``'s
    start: list[Num] = Field(min_length=2, max_length=3)
    goal: Point  #: m
    controller: Controller | None = None  #: default: the world's
    rule: RuleName | None = None  #: default: grid.rule
    #: the world's ``sonar`` with these keys changed (the merge is made as the world is read)
    sonar: Sonar | None = None

    @field_validator("start")
    @classmethod
    def _heading_reduced(cls, v: list[float]) -> list[float]:
        return [*v[:2], math.fmod(v[2], 360.0)] if len(v) == 3 else v

    @property
    def start_pose(self) -> tuple[float, float, float]:
        """The start as (x m, y m, heading rad)."""
        h = self.start[2] if len(self.start) == 3 else 0.0
        return (self.start[0], self.start[1], math.radians(h))


def _robots_sonar(data: Any) -> Any:
    """A world dict whose ``robots[i].sonar`` are the world's ``sonar`` keys with the robot's
    over them: a robot's section changes the keys it names, and a dump of the world (every key
    given) reads back as the same world."""
    if not isinstance(data, dict) or not isinstance(data.get("robots"), list):
        return data
    base = data.get("sonar", {})
    if not isinstance(base, dict):
        return data
    robots = [{**r, "sonar": {**base, **r["sonar"]}}
              if isinstance(r, dict) and isinstance(r.get("sonar"), dict) else r
              for r in data["robots"]]
    return {**data, "robots": robots}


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
    laser: Laser | None = None  #: none by default
    grid: Grid = Field(default_factory=Grid)
    odometry: Odometry = Field(default_factory=Odometry)
    localization: Localization = "truth"
    controller: Controller = Field(default_factory=Controller)
    limits: Limits = Field(default_factory=Limits)
    #: moving obstacles (:mod:`robosim.world.movers`); empty: a world that never changes
    movers: list[Mover] = Field(default_factory=list, max_length=1000)
    #: further robots (robosim.sim.robots); empty: the one robot
    robots: list[OtherRobot] = Field(default_factory=list, max_length=MAX_ROBOTS)

    _source: str = PrivateAttr("<dict>")
    _base_dir: Path | None = PrivateAttr(None)
    _cache: WorldCache = PrivateAttr(default_factory=lambda: WorldCache())
    _ignored: tuple[str, ...] = PrivateAttr(())

    @model_validator(mode="before")
    @classmethod
    def _merge_robots_sonar(cls, data: Any) -> Any:
        return _robots_sonar(data)

    @property
    def ignored(self) -> tuple[str, ...]:
        """What the file held that robosim does not use (a Stage world's sensors, other
        models, GUI settings...), one short phrase each; empty for a robosim world file."""
        return self._ignored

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
        c = max(self.grid_cell_m, DEFAULT_GOAL_CELL_M)
        _, _, x1, y1 = self.arena.bounds
        return (x1 - c / 2, y1 - c / 2)

    @property
    def grid_cell_m(self) -> float:
        """The evidence grid's cell, metres: ``grid.cell_size``, or the controller's default
        (:func:`robosim.control.default_cell_size_m`) when the file gives none."""
        if self.grid.cell_size is not None:
            return self.grid.cell_size
        from robosim.control import default_cell_size_m

        return default_cell_size_m(self.controller.type)

    @property
    def sonar_divergence_deg(self) -> float:
        """The sonars' full beam width, degrees: ``robot.sonars``' own, else
        ``sonar.divergence``."""
        for m in self.robot.sonars or ():
            if m.divergence is not None:
                return m.divergence
        return self.sonar.divergence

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

    @property
    def placed_map(self) -> PlacedMap | None:
        """The world's map placed in its frame (metres), as its walls were made from it, or
        ``None`` for a world without a map."""
        return self._geometry()[2]

    def _geometry(self) -> Geometry:
        if self._cache.geom is None:
            raise RuntimeError("a World is made by robosim.world.load_world or world_from_dict, "
                               "which validate it and build its walls")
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
        start: tuple[float, float, float] | None = None,
        goal: tuple[float, float] | None = None,
        max_time: float | None = None,
    ) -> World:
        """A validated copy with some settings replaced (``None``: keep). A new controller
        type starts with empty ``params`` (the old ones belong to the old controller).
        ``start`` is (x m, y m, heading degrees), ``goal`` (x m, y m), ``max_time`` is
        ``limits.max_time``, seconds."""
        data = self.model_dump(exclude_none=True)
        if start is not None:
            data["start"] = {"x": start[0], "y": start[1], "heading": start[2]}
        if goal is not None:
            data["goal"] = {"x": goal[0], "y": goal[1]}
        if seed is not None:
            data["seed"] = seed
        if rule is not None:
            data["grid"]["rule"] = rule
        if cell_size is not None:
            data["grid"]["cell_size"] = cell_size
        if controller is not None and controller != self.controller.type:
            data["controller"] = {"type": controller, "params": {}}
        if max_time is not None:
            data["limits"]["max_time"] = max_time
        # The overridable settings never move a wall: the copy reuses the geometry.
        if self._cache.remake is None:
            raise RuntimeError("a World is made by robosim.world.load_world or world_from_dict")
        new = self._cache.remake(data, f"{self.source} (with overrides)", self._base_dir,
                                 self._cache.geom)
        new._source, new._ignored = self._source, self._ignored
        return new


