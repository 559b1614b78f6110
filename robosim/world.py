"""World files: the validated schema, the loader and the wall geometry a world describes.

A world file is YAML (every key in ``worlds/README.md``): lengths in metres, angles in degrees,
origin lower left, +x right, +y up, heading 0 along +x, counter-clockwise positive. The models
hold the file's values (degrees; convert with ``math.radians``); :attr:`World.start_pose` is in
radians. Bad input raises :class:`WorldError`: one message naming the source file,
the key path (``walls[2].arc.radius``) and what was expected.
"""

from __future__ import annotations

import bisect
import difflib
import math
import typing
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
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
    ValidationError,
    field_validator,
    model_validator,
)

from robosim import evidence, geometry, pioneer

BORDER_RADIUS_M = 0.05  #: half-thickness of the arena's border walls, metres
ARC_SAGITTA_M = 0.01  #: largest gap between an arc and the chords that stand in for it, metres
DEFAULT_GOAL_CELL_M = 0.8  #: the default goal is the centre of the upper-right cell this size

#: A finite number; an int is accepted, a string or a bool is not.
Num = Annotated[float, Strict(), AllowInfNan(False)]
Point = tuple[Num, Num]


class WorldError(ValueError):
    """An invalid world: ``str()`` is ``"<source>: <key path>: <what was expected>"``."""

    def __init__(self, source: str, path: str, message: str) -> None:
        self.source, self.path, self.message = source, path, message
        super().__init__(f"{source}: {path}: {message}" if path else f"{source}: {message}")


def _scalar(v: Any) -> bool | int | float:
    if isinstance(v, (bool, int)) or (isinstance(v, float) and math.isfinite(v)):
        return v
    raise ValueError(f"expected a finite number or a bool, got {_show(v)}")


_Geometry = tuple[geometry.Capsules, list[tuple[int, str]], "np.ndarray | None"]


class _Cache:
    """Derived data of a World (its wall geometry), computed once; not part of its value, so
    it compares equal to any other cache."""

    def __init__(self, geom: _Geometry | None = None) -> None:
        self.geom = geom

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Cache)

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
    format: Literal["auto", "movingai", "npy"] = "auto"  #: auto: by extension .map / .npy
    cell_size: Num = Field(1.0, gt=0)  #: m per map cell
    origin: Point = (0.0, 0.0)  #: m, world position of the map's lower-left corner


class Robot(_Spec):
    max_speed: Num = Field(0.5, gt=0)  #: m/s
    max_turn_rate: Num = Field(90.0, gt=0)  #: deg/s
    max_accel: Num = Field(1.0, gt=0)  #: m/s²
    max_turn_accel: Num = Field(360.0, gt=0)  #: deg/s²


class Sonar(_Spec):
    divergence: Num = Field(15.0, gt=0, lt=180)  #: degrees, full beam width
    rays: StrictInt = Field(11, ge=1)  #: rays per beam
    min_range: Num = Field(0.1, gt=0)  #: m
    max_range: Num = Field(5.0, gt=0)  #: m
    noise_std: Num = Field(0.01, ge=0)  #: m, Gaussian
    noise_prop: Num = Field(0.0, ge=0, lt=1)  #: fraction: range * prop * U(-1, 1)
    dropout: Num = Field(0.0, ge=0, lt=1)  #: probability of no echo
    specular: StrictBool = False  #: smooth walls: no echo beyond specular_angle
    specular_angle: Num = Field(70.0, ge=0, le=90)  #: degrees of incidence from the normal


class Grid(_Spec):
    cell_size: Num = Field(0.8, gt=0)  #: m
    rule: StrictStr = "dsmh"  #: a name or alias of evidence.RULES
    eps: Num = Field(0.2, gt=0)  #: m
    kappa: Num = Field(1.0, gt=0, le=1)
    variant: Literal["corrected", "literal"] = "corrected"
    angular_weighting: StrictBool = False

    @field_validator("rule")
    @classmethod
    def _known_rule(cls, v: str) -> str:
        evidence.canonical_rule(v)  # ValueError names the known rules
        return v


class Controller(_Spec):
    type: StrictStr = Field("reactive", min_length=1)  #: a key of control.CONTROLLERS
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
    _cache: _Cache = PrivateAttr(default_factory=lambda: _Cache())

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

    def _geometry(self) -> _Geometry:
        if self._cache.geom is None:
            self._cache.geom = _build_geometry(self)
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
        new = _make(data, f"{self.source} (with overrides)", self._base_dir, self._cache.geom)
        new._source = self._source
        return new


# ---------------------------------------------------------------------------------- geometry


def arc_span_rad(arc: Arc) -> float:
    """The counter-clockwise sweep of an arc, radians in (0, 2 pi]; 0 when start == end."""
    d = arc.end - arc.start
    if d == 0:
        return 0.0
    s = d % 360.0
    return math.radians(360.0 if s == 0 else s)


def arc_points(arc: Arc) -> np.ndarray:
    """Chord end points ``(n + 1, 2)`` along an arc's centre line, metres, each chord's
    sagitta at most :data:`ARC_SAGITTA_M` (and at most a quarter turn)."""
    span = arc_span_rad(arc)
    step = min(2.0 * math.acos(max(0.0, 1.0 - ARC_SAGITTA_M / arc.radius)), math.pi / 2)
    n = max(1, math.ceil(span / step))
    t = math.radians(arc.start) + np.linspace(0.0, span, n + 1)
    cx, cy = arc.center
    return np.column_stack([cx + arc.radius * np.cos(t), cy + arc.radius * np.sin(t)])


def _chain(pts: np.ndarray, radius: float, closed: bool = False) -> geometry.Capsules:
    b = np.roll(pts, -1, axis=0) if closed else pts[1:]
    a = pts if closed else pts[:-1]
    return geometry.Capsules(a, b, np.full(len(a), radius))


def _build_geometry(w: World) -> _Geometry:
    parts: list[geometry.Capsules] = []
    ends: list[tuple[int, str]] = []
    n = 0

    def add(c: geometry.Capsules, label: str) -> None:
        nonlocal n
        parts.append(c)
        n += len(c)
        ends.append((n, label))

    if w.arena.border:
        W, H = w.arena.width, w.arena.height
        add(
            _chain(np.array([(0, 0), (W, 0), (W, H), (0, H)], float), BORDER_RADIUS_M, True),
            "the arena border",
        )
    for i, wall in enumerate(w.walls):
        if wall.points is not None:
            r = (wall.thickness if wall.thickness is not None else 0.1) / 2
            add(_chain(np.array(wall.points, float), r, bool(wall.closed)), f"walls[{i}]")
        elif wall.arc is not None:
            add(_chain(arc_points(wall.arc), wall.arc.thickness / 2), f"walls[{i}]")
        elif wall.circle is not None:
            c = np.array([wall.circle.center], float)
            add(geometry.Capsules(c, c, np.array([wall.circle.radius])), f"walls[{i}]")
    occ = None
    if w.map is not None:
        from robosim import maps  # lazily: only worlds with a map need it

        try:
            occ = maps.read_map(w.map_path, w.map.format)
        except ValueError as exc:
            raise WorldError(w.source, "map.file", str(exc)) from None
        add(
            maps.occupancy_capsules(occ, cell_size_m=w.map.cell_size, origin_m=w.map.origin),
            f"the map ({w.map.file})",
        )
    return geometry.Capsules.concat(parts), ends, occ


def _in_map_block(w: World, occ: np.ndarray | None, x: float, y: float) -> bool:
    """Whether (x, y) lies in a blocked cell of the world's map."""
    if occ is None or w.map is None:
        return False
    c = w.map.cell_size
    col = math.floor((x - w.map.origin[0]) / c)
    row = occ.shape[0] - 1 - math.floor((y - w.map.origin[1]) / c)
    return 0 <= row < occ.shape[0] and 0 <= col < occ.shape[1] and bool(occ[row, col])


# -------------------------------------------------------------------------------- validation


def _check_controller(w: World) -> None:
    """The controller's type and params, checked by the controller registry."""
    from robosim import control  # lazily: the registry imports the planner

    control._ensure_registered()
    kind = w.controller.type
    if kind not in control.CONTROLLERS:
        known = sorted(control.CONTROLLERS)
        near = difflib.get_close_matches(kind, known, n=1)
        hint = f"; did you mean {near[0]!r}?" if near else f" (known: {', '.join(known)})"
        raise WorldError(w.source, "controller.type", f"unknown controller {kind!r}{hint}")
    try:
        control.check_params(kind, dict(w.controller.params))
    except ValueError as exc:
        path, _, msg = str(exc).partition(": ")
        raise WorldError(w.source, path if msg else "controller.params", msg or str(exc)) from None


def _check(w: World) -> None:
    """Semantic checks the schema cannot express; raises WorldError with the key path."""

    def err(path: str, msg: str) -> WorldError:
        return WorldError(w.source, path, msg)

    for i, wall in enumerate(w.walls):
        if wall.points is not None:
            pts = wall.points
            if len(pts) < 2:
                raise err(
                    f"walls[{i}].points", f"a polyline needs at least 2 points, got {len(pts)}"
                )
            if wall.closed and len(pts) < 3:
                raise err(f"walls[{i}].points", "a closed polyline needs at least 3 points")
            for j in range(len(pts) if wall.closed else len(pts) - 1):
                if pts[j] == pts[(j + 1) % len(pts)]:
                    k = (j + 1) % len(pts)
                    raise err(
                        f"walls[{i}].points[{k}]",
                        f"zero-length segment: repeats points[{j}] {list(pts[j])}",
                    )
        elif wall.arc is not None and arc_span_rad(wall.arc) == 0.0:
            raise err(f"walls[{i}].arc.end", f"equals start ({wall.arc.start}): an empty arc")
    _check_controller(w)
    if w.sonar.min_range >= w.sonar.max_range:
        raise err(
            "sonar.min_range",
            f"must be less than sonar.max_range ({w.sonar.max_range}), got {w.sonar.min_range}",
        )
    if w.map is not None and not w.map_path.is_file():
        raise err("map.file", f"map file not found: {w.map_path}")
    caps, _, occ = w._geometry()
    W, H = w.arena.width, w.arena.height
    x, y, h = w.start_pose
    if not (0 <= x <= W and 0 <= y <= H):
        raise err("start", f"({x}, {y}) lies outside the arena [0, {W}] x [0, {H}]")
    fp = pioneer.footprint_world(x, y, h)
    if len(caps) and geometry.polygon_clearance(fp, caps) < 0:
        p0, p1 = fp[:, None, :], np.roll(fp, -1, axis=0)[:, None, :]
        d = geometry.segment_segment_distance(p0, p1, caps.a[None], caps.b[None]).min(axis=0)
        k = int(np.argmin(d - caps.radius))
        raise err("start", f"the robot's footprint at ({x}, {y}) overlaps {w.wall_label(k)}")
    near = np.flatnonzero(np.hypot(*(caps.a - (x, y)).T) < pioneer.FOOTPRINT_RADIUS_M)
    inside = [k for k in near if geometry.point_in_polygon(caps.a[k], fp)]
    if inside or _in_map_block(w, occ, x, y):
        what = w.wall_label(inside[0]) if inside else "a blocked cell of the map"
        raise err("start", f"the robot's footprint at ({x}, {y}) overlaps {what}")
    gx, gy = w.goal_xy
    what = f"({gx}, {gy})" if w.goal else f"the default goal ({gx}, {gy}), the top-right cell,"
    if not (0 <= gx <= W and 0 <= gy <= H):
        raise err("goal", f"{what} lies outside the arena [0, {W}] x [0, {H}]")
    if len(caps):
        d = geometry.point_segment_distance(np.array([gx, gy]), caps.a, caps.b) - caps.radius
        if d.min() < 0:
            raise err("goal", f"{what} lies inside {w.wall_label(int(np.argmin(d)))}")
    if _in_map_block(w, occ, gx, gy):
        raise err("goal", f"{what} lies in a blocked cell of the map")


def _key_path(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _model_at(loc: tuple[int | str, ...]) -> type[BaseModel] | None:
    def find(tp: Any) -> type[BaseModel] | None:
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            return tp
        return next((m for m in map(find, typing.get_args(tp)) if m is not None), None)

    model: type[BaseModel] | None = World
    for part in loc:
        if isinstance(part, str):
            field = model.model_fields.get(part) if model else None
            model = find(field.annotation) if field else None
    return model


def _show(v: Any) -> str:
    text = repr(v)
    return (text if len(text) <= 40 else text[:37] + "...") + f" ({type(v).__name__})"


def _from_validation(exc: ValidationError, source: str) -> WorldError:
    errors = exc.errors(include_url=False)
    e = errors[0]
    loc, kind = tuple(e["loc"]), e["type"]
    if kind == "extra_forbidden":
        model = _model_at(loc[:-1])
        keys = list(model.model_fields) if model else []
        near = difflib.get_close_matches(str(loc[-1]), keys, n=1)
        msg = "unknown key; " + (
            f"did you mean {near[0]!r}?" if near else f"expected one of: {', '.join(keys)}"
        )
    elif kind == "missing":
        msg = "required key missing"
    elif kind in ("model_type", "model_attributes_type", "dict_type"):
        msg = f"expected a mapping, got {_show(e['input'])}"
    elif kind == "value_error":
        msg = str(e["ctx"]["error"])
    else:
        msg = e["msg"].replace("Input should be", "should be") + f", got {_show(e['input'])}"
    if len(errors) > 1:
        msg += f" (and {len(errors) - 1} more)"
    return WorldError(source, _key_path(loc), msg)


def _make(data: Any, source: str, base_dir: Path | None, geom: _Geometry | None = None) -> World:
    if not isinstance(data, dict):
        raise WorldError(source, "", f"expected a mapping of world keys, got {_show(data)}")
    try:
        world = World.model_validate(data)
    except ValidationError as exc:
        raise _from_validation(exc, source) from None
    world._source, world._base_dir, world._cache = source, base_dir, _Cache(geom)
    _check(world)
    return world


def world_from_dict(data: dict, *, source: str = "<dict>", base_dir: Path | None = None) -> World:
    """Validate a world given as a dict (the YAML file's contents). ``base_dir`` resolves a
    relative ``map.file`` (default: the working directory). Raises :class:`WorldError`."""
    return _make(data, source, None if base_dir is None else Path(base_dir))


class _Loader(yaml.SafeLoader):
    """SafeLoader that rejects a key given twice in one mapping."""


def _mapping(loader: _Loader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: set = set()
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue
        key = loader.construct_object(key_node, deep=deep)
        if not isinstance(key, typing.Hashable):
            continue  # construct_mapping reports it
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping)


def load_world(path: str | Path) -> World:
    """Load and validate a world file (YAML). Raises :class:`WorldError`."""
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise WorldError(source, "", "world file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise WorldError(source, "", f"cannot read world file: {exc}") from None
    try:
        data = yaml.load(text, Loader=_Loader)  # a SafeLoader
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        ctx, note = exc.context_mark, ""
        if exc.context and ctx and mark and ctx.line != mark.line:
            note = f" ({exc.context} at line {ctx.line + 1})"
        raise WorldError(source, "", f"{where}invalid YAML: {exc.problem or exc}{note}") from None
    except yaml.YAMLError as exc:
        raise WorldError(source, "", f"invalid YAML: {exc}") from None
    return _make(data, source, path.parent)
