"""Loading worlds: YAML files and dicts validated into :class:`~robosim.world.schema.World`.

Bad input raises :class:`~robosim.errors.WorldError`: one message naming the source file, the key
path (``walls[2].arc.radius``) and what was expected.
"""

from __future__ import annotations

import difflib
import re
import typing
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ValidationError

from robosim.errors import MapError, WorldError
from robosim.limits import LimitError, check_input_file, limit
from robosim.world.checks import check_world
from robosim.world.confine import allowed_outside, outside, outside_message
from robosim.world.schema import Geometry, MapSpec, World, WorldCache, _show
from robosim.world.walls import load_placed_map

if typing.TYPE_CHECKING:
    from robosim.world.maps import PlacedMap


def key_path(loc: tuple[int | str, ...]) -> str:
    """A pydantic error location as a key path: ``walls[2].arc.radius``."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def model_at(loc: tuple[int | str, ...], root: type[BaseModel] = World) -> type[BaseModel] | None:
    """The model (of ``root``'s tree) a pydantic error location points into, if any."""
    def find(tp: Any) -> type[BaseModel] | None:
        # get_origin: on Python 3.10 list[Wall] is an instance of type, and issubclass of it
        # raises (pydantic before 2.11 did not hide that).
        if isinstance(tp, type) and typing.get_origin(tp) is None and issubclass(tp, BaseModel):
            return tp
        return next((m for m in map(find, typing.get_args(tp)) if m is not None), None)

    model: type[BaseModel] | None = root
    for part in loc:
        if isinstance(part, str):
            field = model.model_fields.get(part) if model else None
            model = find(field.annotation) if field else None
    return model


#: Numbers YAML 1.1 reads as text: an exponent without a dot or without a sign (``1e-1``,
#: ``1.0e5``), and inf/nan spellings PyYAML does not know.
_NUMBER_AS_TEXT = re.compile(r"[-+]?(\d[\d_]*\.?\d*|\.\d+)[eE][-+]?\d+")


def _from_validation(exc: ValidationError, source: str,
                     prefix: tuple[int | str, ...] = ()) -> WorldError:
    errors = exc.errors(include_url=False)
    e = errors[0]
    loc, kind = prefix + tuple(e["loc"]), e["type"]
    if kind == "extra_forbidden":
        model = model_at(loc[:-1])
        keys = list(model.model_fields) if model else []
        near = difflib.get_close_matches(str(loc[-1]), keys, n=1)
        msg = "unknown key; " + (
            f"did you mean {near[0]!r}?" if near else f"expected one of: {', '.join(keys)}"
        )
    elif kind == "missing":
        msg = "required key missing"
        # A misspelt key shows as this one missing and an unknown one present.
        given = e["input"] if isinstance(e["input"], dict) else {}
        model = model_at(loc[:-1])
        known = set(model.model_fields) if model else set()
        near = difflib.get_close_matches(str(loc[-1]), [str(k) for k in given
                                                        if k not in known], n=1)
        if near:
            msg += f"; is {near[0]!r} a misspelling of {str(loc[-1])!r}?"
    elif kind in ("model_type", "model_attributes_type", "dict_type"):
        msg = f"expected a mapping, got {_show(e['input'])}"
    elif kind == "value_error":
        msg = str(e["ctx"]["error"])
    else:
        msg = e["msg"].replace("Input should be", "should be") + f", got {_show(e['input'])}"
        if isinstance(e["input"], str) and _NUMBER_AS_TEXT.fullmatch(e["input"].strip()):
            msg += (" (YAML reads this as text: write the number with a dot and a signed "
                    "exponent, e.g. 1.0e-1 or 1.0e+3)")
    if len(errors) > 1:
        msg += f" (and {len(errors) - 1} more)"
    return WorldError(source, key_path(loc), msg)


def make_world(data: Any, source: str, base_dir: Path | None,
               geom: Geometry | None = None, *, placed: PlacedMap | None = None) -> World:
    """Validate ``data`` (a world file's contents) from ``source`` into a :class:`World`;
    ``geom``, when given, is its wall geometry already built, ``placed`` its map already read
    and placed (as ``data["map"]`` says). Raises :class:`WorldError`."""
    if not isinstance(data, dict):
        raise WorldError(source, "", f"expected a mapping of world keys, got {_show(data)}")
    if "arena" not in data and isinstance(data.get("map"), dict) and geom is None:
        placed = placed or _map_for_arena(data, source, base_dir)
        x0, y0, x1, y1 = placed.bounds()
        data = {**data, "arena": {"width": x1 - x0, "height": y1 - y0, "origin": [x0, y0]}}
    try:
        world = World.model_validate(data)
    except ValidationError as exc:
        raise _from_validation(exc, source) from None
    world._source, world._base_dir = source, base_dir
    world._cache = WorldCache(geom, placed, remake=make_world)
    check_world(world)
    return world


def _map_for_arena(data: dict, source: str, base_dir: Path | None) -> PlacedMap:
    """The map of a world that gives no ``arena``, read and placed (its extent is the arena)."""
    try:
        spec = MapSpec.model_validate(data["map"])
    except ValidationError as exc:
        raise _from_validation(exc, source, ("map",)) from None
    path = (base_dir or Path(".")) / spec.file
    if not path.is_file():
        what = ("is a folder, not a map file" if path.is_dir() else
                "a symbolic link to no file (a loop, or its target missing)"
                if path.is_symlink() else "map file not found")
        raise WorldError(source, "map.file", f"{what}: {path}")
    return load_placed_map(spec, path, source=source, root=base_dir)


def world_from_dict(data: dict, *, source: str = "<dict>", base_dir: Path | None = None) -> World:
    """Validate a world given as a dict (the YAML file's contents). ``base_dir`` resolves a
    relative ``map.file`` (default: the working directory). Raises :class:`WorldError`."""
    return make_world(data, source, None if base_dir is None else Path(base_dir))


class _Loader(yaml.SafeLoader):
    """SafeLoader that rejects a key given twice in one mapping, and, while composing, a
    document of more than ``max_nodes`` values as written (scalars, lists, mappings, aliases)
    or nesting deeper than ``max_depth``: the pure-Python reader (no libyaml) is stopped at the
    limit's line, not after composing the whole document."""

    def __init__(self, stream: str, *, source: str = "<yaml>", max_nodes: int | None = None,
                 max_depth: int | None = None) -> None:
        super().__init__(stream)
        self._source, self._composed, self._depth = source, 0, 0
        self._max_nodes, self._max_depth = max_nodes, max_depth

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node | None:
        self._composed += 1
        if self._max_nodes is not None and self._composed > self._max_nodes:
            cap, line = self._max_nodes, self.peek_event().start_mark.line + 1
            raise WorldError(self._source, "", f"the YAML document holds more than {cap:,} "
                             f"values (refused at line {line}); the limit is {cap:,}, raise "
                             "it with ROBOSIM_MAX_YAML_NODES=N")
        self._depth += 1
        try:
            if self._max_depth is not None and self._depth > self._max_depth + 1:
                raise WorldError(self._source, "", f"the YAML document nests deeper than "
                                 f"{self._max_depth} levels; the limit is {self._max_depth}, "
                                 "raise it with ROBOSIM_MAX_YAML_DEPTH=N")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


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


def _expanded_size(node: yaml.Node, source: str) -> None:
    """Refuse a document whose nodes, aliases expanded, exceed ``ROBOSIM_MAX_YAML_NODES`` or
    nest deeper than ``ROBOSIM_MAX_YAML_DEPTH``: computed on the node graph (each node once),
    so that a billion-laughs document is answered at once instead of being built."""
    max_nodes, max_depth = limit("ROBOSIM_MAX_YAML_NODES"), limit("ROBOSIM_MAX_YAML_DEPTH")
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    # Iterative post-order walk: no recursion, whatever the nesting.
    stack: list[tuple[yaml.Node, bool]] = [(node, False)]
    on_path: set[int] = set()
    while stack:
        n, done = stack.pop()
        key = id(n)
        if done:
            on_path.discard(key)
            kids = _children(n)
            size[key] = 1 + sum(size[id(k)] for k in kids)
            depth[key] = 1 + max((depth[id(k)] for k in kids), default=0)
            if size[key] > max_nodes:
                raise WorldError(source, "", f"the YAML document expands (its aliases repeated) "
                                 f"to more than {max_nodes:,} values; the limit is {max_nodes:,}, "
                                 "raise it with ROBOSIM_MAX_YAML_NODES=N")
            if depth[key] > max_depth:
                raise WorldError(source, "", f"the YAML document nests deeper than {max_depth} "
                                 "levels; the limit is {max_depth}, raise it with "
                                 "ROBOSIM_MAX_YAML_DEPTH=N".replace("{max_depth}",
                                                                      str(max_depth)))
            continue
        if key in size:
            continue
        if key in on_path:  # a recursive alias: PyYAML builds it, pydantic cannot
            raise WorldError(source, "", "the YAML document refers to itself (a recursive alias)")
        on_path.add(key)
        stack.append((n, True))
        if len(on_path) > max_depth + 1:
            raise WorldError(source, "", f"the YAML document nests deeper than {max_depth} "
                             f"levels; the limit is {max_depth}, raise it with "
                             "ROBOSIM_MAX_YAML_DEPTH=N")
        stack.extend((k, False) for k in _children(n) if id(k) not in size)


def _children(n: yaml.Node) -> list[yaml.Node]:
    if isinstance(n, yaml.SequenceNode):
        return list(n.value)
    if isinstance(n, yaml.MappingNode):
        return [x for pair in n.value for x in pair]
    return []


def _confine_map(data: Any, source: str, folder: Path) -> None:
    """A world file's ``map.file`` must lie in the world file's folder or below it (symbolic
    links resolved), unless ``ROBOSIM_ALLOW_MAP_OUTSIDE=1``: a world file from elsewhere must
    not make robosim read, and quote in its errors, any file the user can read
    (:mod:`robosim.world.confine`)."""
    spec = data.get("map") if isinstance(data, dict) else None
    name = spec.get("file") if isinstance(spec, dict) else None
    if not isinstance(name, str) or not name or allowed_outside():
        return
    try:
        out = outside(folder / name, folder)
    except MapError as exc:  # a loop of symbolic links
        raise WorldError(source, "map.file", str(exc).removeprefix(f"{folder / name}: ")
                         + f": {name}") from None
    if out:
        raise WorldError(source, "map.file",
                         outside_message(name, folder, "the world file's folder"))


_NODE_EVENTS = (yaml.ScalarEvent, yaml.SequenceStartEvent, yaml.MappingStartEvent,
                yaml.AliasEvent)


def _count_nodes(text: str, source: str) -> None:
    """Refuse ``text`` once its YAML values (scalars, sequences, mappings, aliases, each
    counted once as written) pass ``ROBOSIM_MAX_YAML_NODES``, counted on libyaml's event
    stream while it is read, before any node is built: a 20 MB flat list is answered after
    the limit's worth of events, not after composing millions of nodes. Without libyaml, or
    on a syntax error (the Python reader then gives its own message), nothing is refused
    here; nor past ``ROBOSIM_MAX_YAML_DEPTH`` levels of nesting, which the loader refuses."""
    if not yaml.__with_libyaml__:
        return
    from yaml.cyaml import CParser  # present when __with_libyaml__

    cap, max_depth = limit("ROBOSIM_MAX_YAML_NODES"), limit("ROBOSIM_MAX_YAML_DEPTH")
    parser = CParser(text)
    count = depth = 0
    try:
        while (event := parser.get_event()) is not None:
            if isinstance(event, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                depth += 1
                if depth > max_depth:
                    # The loader refuses the nesting; older libyaml (PyYAML 6.0.1's) takes
                    # time quadratic in the depth to read on: 46 s for 100,000 levels.
                    return
            elif isinstance(event, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                depth -= 1
            if isinstance(event, _NODE_EVENTS):
                count += 1
                if count > cap:
                    raise WorldError(source, "", f"the YAML document holds more than {cap:,} "
                                     f"values (refused at line {event.start_mark.line + 1}); "
                                     f"the limit is {cap:,}, raise it with "
                                     "ROBOSIM_MAX_YAML_NODES=N")
            if isinstance(event, yaml.StreamEndEvent):
                return
    except yaml.YAMLError:
        return
    finally:
        parser.dispose()


def parse_yaml(text: str, source: str) -> Any:
    """The YAML document ``text`` (from ``source``) as Python values, with duplicate keys,
    aliases that expand too far and deep nesting refused. Raises :class:`WorldError`."""
    try:  # the reader refuses control characters here
        loader = _Loader(text, source=source, max_nodes=limit("ROBOSIM_MAX_YAML_NODES"),
                         max_depth=limit("ROBOSIM_MAX_YAML_DEPTH"))
    except yaml.YAMLError as exc:
        raise WorldError(source, "", f"invalid YAML: {str(exc).splitlines()[0]}") from None
    try:
        _count_nodes(text, source)
    except WorldError:
        loader.dispose()
        raise
    try:
        try:
            node = loader.get_single_node()
        except RecursionError:
            raise WorldError(source, "", "the YAML document nests too deeply to read (the "
                             "limit is ROBOSIM_MAX_YAML_DEPTH levels)") from None
        if node is None:
            return None
        _expanded_size(node, source)
        return loader.construct_document(node)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        ctx, note = exc.context_mark, ""
        if exc.context and ctx and mark and ctx.line != mark.line:
            note = f" ({exc.context} at line {ctx.line + 1})"
        raise WorldError(source, "", f"{where}invalid YAML: {exc.problem or exc}{note}") from None
    except yaml.YAMLError as exc:
        raise WorldError(source, "", "invalid YAML: " + " ".join(str(exc).split())) from None
    finally:
        loader.dispose()


def resolve_world_path(path: str | Path) -> Path:
    """``path`` itself when it exists, else the bundled world it names (``paper/07``, see
    :mod:`robosim.world.bundled`), else ``path`` (whose loading then reports it missing)."""
    p = Path(path)
    if p.exists():
        return p
    from robosim.world.bundled import find_bundled

    return find_bundled(str(path)) or p


def load_world(path: str | Path) -> World:
    """Load and validate a world file (YAML), a Player/Stage world file (``.world``, see
    :mod:`robosim.world.stage`), or a bundled world by name (``"paper/07"``). Raises
    :class:`WorldError`."""
    resolved = resolve_world_path(path)
    if resolved.suffix.lower() == ".world":
        return load_stage_world(resolved)
    data, source, base_dir = read_world_file(path)
    return make_world(data, source, base_dir)


def read_world_file(path: str | Path) -> tuple[Any, str, Path]:
    """The parsed YAML of a world file (or a bundled world by name), unvalidated, with its
    source (the path as a string) and folder. Raises :class:`WorldError` if it cannot be read
    or parsed, or is a Stage world file (which has no YAML keys)."""
    path = resolve_world_path(path)
    if path.suffix.lower() == ".world":
        raise WorldError(str(path), "", "a Player/Stage world file has no world-file keys to "
                                        "read or override (--set); run it as it is")
    source = str(path)
    try:
        check_input_file(path, "world file")  # a FIFO, a device, a huge file: before reading
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise WorldError(source, "", "world file not found (nor a bundled world: "
                                     "`robosim worlds` lists them)") from None
    except IsADirectoryError:
        raise WorldError(source, "", "is a folder, not a world file") from None
    except LimitError as exc:
        raise WorldError(source, "", str(exc).removeprefix(f"{path}: ")) from None
    except UnicodeDecodeError as exc:
        raise WorldError(source, "", f"not a text file ({exc.reason} at byte {exc.start})") \
            from None
    except OSError as exc:
        raise WorldError(source, "", f"cannot read world file: {exc.strerror or exc}") from None
    data = parse_yaml(text, source)
    _confine_map(data, source, path.parent)
    if isinstance(data, dict) and {"image", "resolution"} <= data.keys() and "name" not in data:
        raise WorldError(source, "", "a ROS map_server map, not a world file: name it in a "
                                     f"world file's map key (map: {{file: {path.name}}})")
    return data, source, path.parent


def load_stage_world(path: str | Path, *, start: tuple[float, float, float] | None = None,
                     goal: tuple[float, float] | None = None, robot: str | None = None) -> World:
    """A validated :class:`~robosim.world.schema.World` from a Stage world file (see
    :func:`robosim.world.stage.stage_world`), checked by the normal world loader;
    :attr:`World.ignored` lists what robosim did not use. Raises :class:`WorldError`."""
    from robosim.world.stage import stage_world  # only Stage worlds need the parser

    path = Path(path)
    try:
        check_input_file(path, "Stage world file")  # a FIFO would block, a device never end
    except FileNotFoundError:
        pass  # the Stage reader names it
    except LimitError as exc:
        raise WorldError(str(path), "", str(exc).removeprefix(f"{path}: ")) from None
    data, ignored, placed = stage_world(path, start=start, goal=goal, robot=robot)
    world = make_world(data, str(path), path.parent, placed=placed)
    world._ignored = tuple(ignored)
    return world
