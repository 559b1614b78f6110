"""The sweep spec: a YAML file validated as strictly as a world file, made into jobs.

Its keys are exactly these (every one optional but for a source of worlds)::

    worlds: [paper/01, paper/02, "my_worlds/*.yaml"]   # files, globs, bundled worlds by name
    controllers: [reactive, planner]                   # default: each world's own
    rules: [dsmh, dempster, pcr5, logodds]             # default: each world's own
    seeds: [0, 1, 2]                                   # or a range string "0-9" ("0-4,10")
    set: {sonar.dropout: [0.0, 0.05], grid.cell_size: [0.8]}   # world key -> values
    barn: {file: barn_dev_250.npz, worlds: "1-50"}     # BARN worlds, as `robosim bench barn`
    movingai: {map: maze.map, scen: maze.scen, limit: 10}      # as `robosim bench movingai`

Paths are relative to the spec file's folder, and a spec reads only inside it (links and ``..``
resolved; ``ROBOSIM_ALLOW_MAP_OUTSIDE=1`` lifts the rule, as for worlds): its ``worlds`` (a
name is taken literally when such a file exists, ``w[1].yaml`` included, else as a pattern,
which walks at most ``ROBOSIM_MAX_GLOB_ENTRIES`` folder entries), ``barn.file``,
``movingai.map`` and ``.scen``, and a map file a ``set`` gives a world (which may also lie in
that world's own folder). The jobs are the cartesian product, in this
order: world (the ``worlds`` in their order, then BARN's, then Moving AI's), controller, rule,
``set`` values (the keys in their order, the last varying fastest), seed. Everything is checked
before anything runs: the spec's keys (an unknown one gets a did-you-mean), every world, and every
world with every combination of ``set`` values, by the world schema. A bad spec raises
:class:`~robosim.errors.SpecError`: ``"<spec file>: <key path>: <what was expected>"``.

A job's parameters are what it runs, not how the spec asked for it: the controller, rule and seed
actually used (a world's own when the spec leaves them out, a rule by its canonical name) and
each ``set`` value as the schema reads it (``0`` for a float key is ``0.0``). So a spec that
leaves ``rules`` out and one that lists the world's own rule make the same jobs, with the same
keys, and a store holding one holds the other.
"""

from __future__ import annotations

import difflib
import hashlib
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictInt,
    StrictStr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from robosim.errors import RobosimError, SpecError, WorldError
from robosim.experiments.base import (
    SweepJob,
    apply_overrides,
    canonical_json,
    job_key,
    param_column,
)
from robosim.experiments.sources import (
    BARN_CELL_M,
    MOVINGAI_MAP_CELL_M,
    BaseWorld,
    barn_worlds,
    file_worlds,
    movingai_worlds,
)
from robosim.limits import (
    INT64_MAX,
    INT64_MIN,
    LimitError,
    allowed_outside,
    check_count,
    parse_int,
)
from robosim.world.confine import outside, outside_message
from robosim.world.loading import key_path, model_at, parse_yaml
from robosim.world.overrides import parse_key
from robosim.world.schema import RuleName

#: World keys a ``set`` may not sweep, and the spec key that sweeps them instead.
_RESERVED = {"seed": "seeds", "controller": "controllers", "controller.type": "controllers",
             "grid.rule": "rules"}
#: A parameter name a ``set`` key may not take (it would shadow the job's own).
_PARAM_NAMES = ("world", "controller", "rule", "seed")


def _show(v: Any) -> str:
    text = repr(v)
    return (text if len(text) <= 40 else text[:37] + "...") + f" ({type(v).__name__})"


def parse_seeds(text: str, *, unique: bool) -> list[int]:
    """``"0-9"`` -> ``[0, ..., 9]``; ``"0,3,5-7"`` -> ``[0, 3, 5, 6, 7]``, in the order given.
    ``unique``: keep only the first of a seed listed again (``robosim compare --seeds``);
    without it repeats stay, for the caller to refuse (a sweep spec's ``seeds``). ``ValueError``
    saying what is wrong (a seed is a whole number >= 0; a range runs upward; at most
    ``ROBOSIM_MAX_JOBS`` seeds, :func:`robosim.limits.check_count`)."""
    out: list[int] = []
    for part in text.split(","):
        part = part.strip()
        lo, dash, hi = part.partition("-")
        try:
            a = parse_int(lo)  # 64 bits at most: what the store's INTEGER holds
            b = parse_int(hi) if dash else a
        except ValueError:
            raise ValueError(f"expected seeds like '0-9' or '0,3,5-7', got {text!r}") from None
        if a < 0 or b < a:
            raise ValueError(f"{part!r}: expected seeds >= 0 and a range running upward")
        try:  # counted from the range's ends, before it is expanded
            check_count(b - a + 1, what=f"{part!r}: a range of", unit="seeds")
            check_count(len(out) + b - a + 1, what=f"{text!r}:", unit="seeds")
        except LimitError as exc:
            raise ValueError(str(exc)) from None
        out.extend(range(a, b + 1))
    # dict keys keep the order they were first set in: the first of each seed, in place.
    return list(dict.fromkeys(out)) if unique else out


def _no_duplicates(values: list[Any], what: str) -> list[Any]:
    seen: set[str] = set()
    for v in values:
        k = canonical_json(v)
        if k in seen:
            raise ValueError(f"{v!r} is listed twice: each {what} once")
        seen.add(k)
    return values


class _SetValueError(ValueError):
    """A ``set`` value refused, named by its key path (``set.<key>``) in the message."""

    def __init__(self, key: str, message: str) -> None:
        self.key = key
        super().__init__(message)


def _storable(value: Any, key: str) -> None:
    """Refuse a ``set`` value of ``key`` the store cannot hold as a parameter: a whole number
    beyond SQLite's 64 bits or a NaN or infinity (JSON has none), anywhere inside it; its
    nesting is bounded by the YAML reader's depth limit."""
    stack = [value]
    while stack:
        v = stack.pop()
        if isinstance(v, bool):
            continue
        if isinstance(v, int) and not INT64_MIN <= v <= INT64_MAX:
            raise _SetValueError(key, f"{str(v)[:30]}: a whole number beyond the 64 bits the "
                                      f"store holds ({INT64_MIN} .. {INT64_MAX})")
        if isinstance(v, float) and not math.isfinite(v):
            raise _SetValueError(key, f"{v!r}: expected a finite number (the store keeps a "
                                      "sweep's values as JSON, which has no NaN or infinity)")
        if isinstance(v, dict):
            stack.extend(v.keys())
            stack.extend(v.values())
        elif isinstance(v, (list, tuple)):
            stack.extend(v)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class BarnEntry(_Strict):
    """BARN worlds, as ``robosim bench barn`` runs them."""

    file: StrictStr = Field(min_length=1)  #: an npz or BARN's own folder
    worlds: StrictStr | None = None  #: BARN world numbers, "1-50,120" (default: all)


class MovingAIEntry(_Strict):
    """Moving AI problems, as ``robosim bench movingai`` runs them (1 m per map cell)."""

    map: StrictStr = Field(min_length=1)  #: a .map file
    scen: StrictStr = Field(min_length=1)  #: its .scen file
    limit: StrictInt | None = Field(None, ge=1, le=INT64_MAX)  #: the first N (default: all)


Seed = Annotated[StrictInt, Field(ge=0)]


class SweepSpec(_Strict):
    """A validated sweep spec (see the module's docstring)."""

    worlds: list[StrictStr] = Field(default_factory=list)
    controllers: list[StrictStr] | None = Field(None, min_length=1)
    rules: list[RuleName] | None = Field(None, min_length=1)  #: held as canonical names
    seeds: list[Seed] | StrictStr | None = None
    set: dict[StrictStr, list[Any]] = Field(default_factory=dict)
    barn: BarnEntry | None = None
    movingai: MovingAIEntry | None = None

    @field_validator("worlds")
    @classmethod
    def _worlds(cls, v: list[str]) -> list[str]:
        for w in v:
            if not w.strip():
                raise ValueError("a world entry is empty")
        return _no_duplicates(v, "world")

    @field_validator("controllers")
    @classmethod
    def _controllers(cls, v: list[str] | None) -> list[str] | None:
        from robosim import control

        if v is None:
            return v
        canon = [control.CONTROLLERS.canonical(c) for c in v]  # ValueError names the known
        _no_duplicates(canon, "controller")
        return canon

    @field_validator("rules")
    @classmethod
    def _rules(cls, v: list[str] | None) -> list[str] | None:
        if v is None:
            return v
        _no_duplicates(v, "rule (aliases count: yager is dsmh)")  # canonical names already
        return v

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, v: list[int] | str | None) -> list[int] | None:
        if v is None:
            return v
        seeds = parse_seeds(v, unique=False) if isinstance(v, str) else v
        if not seeds:
            raise ValueError("expected at least one seed")
        big = next((s for s in seeds if not 0 <= s <= INT64_MAX), None)
        if big is not None:
            raise ValueError(f"{str(big)[:30]}: expected seeds >= 0 within 64 bits (at most "
                             f"{INT64_MAX}, what the store holds)")
        return _no_duplicates(seeds, "seed")

    @field_validator("set")
    @classmethod
    def _sets(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        columns: dict[str, str] = {}
        for key, values in v.items():
            parse_key(key)  # ValueError: malformed
            if key in _RESERVED:
                raise ValueError(f"{key!r}: sweep it with the spec's {_RESERVED[key]!r} key")
            if key in _PARAM_NAMES:
                raise ValueError(f"{key!r}: the name of a job parameter")
            for other in columns:
                if key.startswith(other + ".") or key.startswith(other + "[") \
                        or other.startswith(key + ".") or other.startswith(key + "["):
                    raise ValueError(f"{key!r} and {other!r}: one lies inside the other")
            col = param_column(key)
            if col in columns.values():
                raise ValueError(f"{key!r}: its store column {col!r} is another key's too")
            columns[key] = col
            if not values:
                raise ValueError(f"{key!r}: expected a list of at least one value")
            for value in values:
                _storable(value, key)
            _no_duplicates(values, f"value of {key}")
        return v

    @model_validator(mode="after")
    def _some_world(self, info: ValidationInfo) -> SweepSpec:
        given = bool(info.context and info.context.get("worlds_given"))
        if not (self.worlds or self.barn or self.movingai or given):
            raise ValueError("no worlds: expected 'worlds', 'barn' or 'movingai'")
        return self


def _set_value_error(values: Any) -> _SetValueError | None:
    """The first ``set`` value :func:`_storable` refuses in the mapping ``values``, or
    ``None``."""
    if not isinstance(values, dict):
        return None
    for key, vals in values.items():
        for value in vals if isinstance(vals, list) else ():
            try:
                _storable(value, str(key))
            except _SetValueError as exc:
                return exc
    return None


def _from_validation(exc: ValidationError, source: str) -> SpecError:
    errors = exc.errors(include_url=False)
    e = errors[0]
    # A union (a list of seeds or a range string) reports each branch; its first says it.
    loc = tuple(p for p in e["loc"] if not (isinstance(p, str) and p.startswith(("list[",
                                                                               "str"))))
    kind = e["type"]
    if len(loc) >= 2 and loc[-1] == "[key]":  # a mapping's key, not its value, is wrong
        return SpecError(source, key_path(loc[:-2]), f"key {_show(loc[-2])}: a key must be "
                                                     "text (quote it)")
    if kind == "invalid_key" and loc:  # a spec key itself that is no text
        return SpecError(source, key_path(loc[:-1]), f"key {_show(loc[-1])}: a key must be "
                                                     "text (quote it)")
    if kind == "extra_forbidden":
        model = model_at(loc[:-1], SweepSpec)
        keys = list(model.model_fields) if model else []
        near = difflib.get_close_matches(str(loc[-1]), keys, n=1)
        msg = "unknown key; " + (
            f"did you mean {near[0]!r}?" if near else f"expected one of: {', '.join(keys)}")
    elif kind == "missing":
        msg = "required key missing"
    elif kind in ("model_type", "model_attributes_type", "dict_type"):
        msg = f"expected a mapping, got {_show(e['input'])}"
    elif kind == "value_error":
        msg = str(e["ctx"]["error"])
        named = e["ctx"]["error"]
        if not isinstance(named, _SetValueError) and loc == ("set",):
            # pydantic before 2.4 keeps only the error's text: find its key again
            named = _set_value_error(e.get("input"))
        if isinstance(named, _SetValueError):
            loc = ("set", named.key)
    elif loc and loc[0] == "seeds":
        msg = f"expected a list of seeds (whole numbers >= 0) or a range like '0-9', " \
              f"got {_show(e['input'])}"
    else:
        msg = e["msg"].replace("Input should be", "should be") + f", got {_show(e['input'])}"
    return SpecError(source, key_path(loc), msg)


def read_spec_file(path: str | Path) -> dict[str, Any]:
    """The spec file's contents, a mapping; ``SpecError`` naming the file otherwise."""
    from robosim.limits import LimitError, check_input_file

    source = str(path)
    try:
        # Before reading: a FIFO blocked for ever, /dev/zero read until the OOM killer came.
        check_input_file(Path(path), "spec file")
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SpecError(source, "", "spec file not found") from None
    except IsADirectoryError:
        raise SpecError(source, "", "is a folder, expected a spec file (YAML)") from None
    except LimitError as exc:
        raise SpecError(source, "", str(exc).removeprefix(f"{path}: ")) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(source, "", f"cannot read the spec file: {exc}") from None
    try:
        # The world files' parser: duplicate keys, alias bombs and deep nesting refused.
        data = parse_yaml(text, source)
    except WorldError as exc:
        raise SpecError(source, exc.path, exc.message) from None
    if not isinstance(data, dict):
        raise SpecError(source, "", f"expected a mapping of spec keys, got {_show(data)}")
    return data


@dataclass(frozen=True)
class SourceOptions:
    """What the benchmark commands set that a spec file does not: BARN's grid cell (m) and
    Moving AI's metres per map cell and ``--min-backtrack``. A spec file gets the defaults."""

    barn_cell_size_m: float = BARN_CELL_M
    movingai_cell_size_m: float = MOVINGAI_MAP_CELL_M
    movingai_min_backtrack: float | None = None


@dataclass(frozen=True)
class Sweep:
    """A validated spec made into jobs: ``source`` (the spec file), ``spec`` (its canonical
    JSON), ``spec_hash`` (its SHA-256) and the ``jobs`` in the sweep's order."""

    source: str
    spec: str
    spec_hash: str
    jobs: tuple[SweepJob, ...]


def _value_at(data: Any, parts: list[str | int]) -> Any:
    for p in parts:
        data = data[p]
    return data


def _confined(path: Path, base: Path, source: str, key: str, name: str) -> Path:
    """``path`` (``name`` as the spec wrote it, at spec key ``key``) if it lies in the spec's
    folder ``base`` (links and ``..`` resolved) or ``ROBOSIM_ALLOW_MAP_OUTSIDE=1`` allows
    anywhere; else :class:`SpecError`. Nothing outside is opened, so no message can quote
    it."""
    if not allowed_outside() and outside(path, base):
        raise SpecError(source, key, outside_message(repr(name), base, "the spec file's folder"))
    return path


def _pattern_files(pattern: str, base: Path, source: str, key: str) -> list[Path]:
    """The files that the glob ``pattern`` (``*``, ``?``, ``[...]`` within a name, ``**`` for
    any depth; hidden names only where the pattern spells the dot) matches below ``base``,
    sorted. The part before the first wildcard must lie in ``base``, and every match too
    (:func:`_confined`); the walk visits at most ``ROBOSIM_MAX_GLOB_ENTRIES`` folder entries
    and does not follow links to folders under ``**``. :class:`SpecError` otherwise."""
    import fnmatch
    import glob
    import os

    from robosim.limits import limit

    parts = Path(pattern).parts
    first = next(i for i, part in enumerate(parts) if glob.has_magic(part))
    root = Path(*parts[:first]) if first else Path(".")
    if not root.is_absolute():
        root = base / root
    _confined(root, base, source, key, pattern)
    rest = [p for p in parts[first:]]
    if ".." in rest:
        raise SpecError(source, key, f"{pattern!r}: '..' after a wildcard; give the folder "
                                     "before the wildcard")
    if rest[-1] == "**":
        rest.append("*")
    cap = limit("ROBOSIM_MAX_GLOB_ENTRIES")
    visited = 0
    found: set[str] = set()

    def scan(folder: str) -> list[os.DirEntry]:
        nonlocal visited
        try:
            with os.scandir(folder) as it:
                entries = list(it)
        except OSError:  # unreadable, or not a folder: nothing matches there
            return []
        visited += len(entries)
        if visited > cap:
            raise SpecError(source, key, f"{pattern!r}: the pattern visits more than {cap:,} "
                                         "folder entries; narrow it, or raise "
                                         "ROBOSIM_MAX_GLOB_ENTRIES=N (`robosim limits`)")
        return entries

    def walk(folder: str, i: int) -> None:
        part, last = rest[i], i == len(rest) - 1
        if part == "**":
            walk(folder, i + 1)  # no folder at all
            for e in scan(folder):
                if not e.name.startswith(".") and e.is_dir(follow_symlinks=False):
                    walk(os.path.join(folder, e.name), i)
            return
        if not glob.has_magic(part):
            nxt = os.path.join(folder, part)
            if last and os.path.isfile(nxt):
                found.add(nxt)
            elif not last and os.path.isdir(nxt):
                walk(nxt, i + 1)
            return
        for e in scan(folder):
            if e.name.startswith(".") and not part.startswith("."):
                continue
            if fnmatch.fnmatchcase(e.name, part):
                path = os.path.join(folder, e.name)
                if last and e.is_file():
                    found.add(path)
                elif not last and e.is_dir():
                    walk(path, i + 1)

    walk(str(root), 0)
    files = [Path(p) for p in sorted(found)]
    for f in files:
        _confined(f, base, source, key, f"{pattern} -> {f}")
    return files


def _file_worlds(entries: list[str], base: Path, source: str) -> list[BaseWorld]:
    """The spec's ``worlds``: each entry a file in the spec's folder (taken literally whenever
    such a file exists, even if its name holds ``[`` or ``*``), a pattern
    (:func:`_pattern_files`), or a bundled world by name."""
    import dataclasses
    import glob

    from robosim.world.bundled import find_bundled

    out: dict[str, BaseWorld] = {}
    for i, entry in enumerate(entries):
        key = f"worlds[{i}]"
        p = Path(entry) if Path(entry).is_absolute() else base / entry
        if p.is_file():
            names = [glob.escape(str(_confined(p, base, source, key, entry)))]
        elif glob.has_magic(entry):
            files = _pattern_files(entry, base, source, key)
            if not files:
                raise SpecError(source, key, f"{entry!r} matches no file")
            names = [glob.escape(str(f)) for f in files]
        elif find_bundled(entry) is not None:
            names = [entry]
        else:
            _confined(p, base, source, key, entry)  # a name outside: not even looked for
            names = [entry]  # file_worlds says it is neither a file nor a bundled world
        try:
            made = file_worlds(names, base=base)
        except WorldError as exc:
            raise SpecError(source, "worlds", str(exc)) from None
        except RobosimError as exc:
            msg = str(exc).partition(": ")[2].replace(repr(names[0]), repr(entry))
            raise SpecError(source, key, msg) from None
        for bw in made:
            out.setdefault(bw.ref, dataclasses.replace(bw, where=key))
    return list(out.values())


def _worlds(spec: SweepSpec, base: Path, source: str,
            options: SourceOptions) -> list[BaseWorld]:
    out: list[BaseWorld] = []
    out += _file_worlds(spec.worlds, base, source)
    if spec.barn is not None:
        _confined(base / spec.barn.file, base, source, "barn.file", spec.barn.file)
        try:
            out += barn_worlds(spec.barn.file, spec.barn.worlds, base=base,
                               cell_size_m=options.barn_cell_size_m)
        except RobosimError as exc:
            path, _, msg = str(exc).partition(": ")
            if path != "barn.worlds":
                path, msg = "barn.file", str(exc)
            raise SpecError(source, path, msg) from None
    if spec.movingai is not None:
        m = spec.movingai
        _confined(base / m.map, base, source, "movingai.map", m.map)
        _confined(base / m.scen, base, source, "movingai.scen", m.scen)
        try:
            out += movingai_worlds(m.map, m.scen, m.limit, base=base,
                                   cell_size_m=options.movingai_cell_size_m,
                                   min_backtrack=options.movingai_min_backtrack)
        except RobosimError as exc:
            raise SpecError(source, "movingai", str(exc)) from None
    return out


def _confine_set_map(bw: BaseWorld, data: dict[str, Any], combo: tuple[tuple[str, Any], ...],
                     base: Path, source: str) -> None:
    """A ``set`` that gives a world a map file: the file, resolved against the world's folder,
    must lie in the spec's folder or the world's own (:func:`_confined`), before anything
    reads it."""
    m = data.get("map")
    name = m.get("file") if isinstance(m, dict) else None
    if not isinstance(name, str) or name == (bw.world.get("map") or {}).get("file"):
        return
    key = next((f"set.{k}" for k, _ in combo if k == "map" or k.startswith("map.")), "set")
    path = Path(bw.base_dir or ".") / name
    if allowed_outside() or not outside(path, base) or (
            bw.base_dir is not None and not outside(path, Path(bw.base_dir))):
        return
    raise SpecError(source, key, outside_message(repr(name), base, "the spec file's folder")
                    + f" (world {bw.ref})")


def _check_sets(bw: BaseWorld, combos: list[tuple[tuple[str, Any], ...]],
                controllers: list[str | None], source: str,
                base: Path = Path(".")) -> list[tuple[tuple[str, Any], ...]]:
    """Validate ``bw`` with each ``set`` combination (and each controller, when a ``set`` key
    lies under ``controller``) by the world schema; the combinations with their values as the
    schema reads them. ``SpecError`` naming the ``set`` key and the world otherwise."""
    from robosim.world.loading import world_from_dict

    if combos == [()]:
        return combos
    touches_controller = any(k.startswith("controller.") for k, _ in combos[0])
    canonical = []
    for combo in combos:
        for c in (controllers if touches_controller else [None]):
            over = (() if c is None else _controller_override(bw, c)) + combo
            try:
                data = apply_overrides(bw.world, over)
            except ValueError as exc:
                raise SpecError(source, f"set.{str(exc).partition(': ')[0]}",
                                f"{str(exc).partition(': ')[2]} (world {bw.ref})") from None
            _confine_set_map(bw, data, combo, base, source)
            try:
                world = world_from_dict(data, source=bw.ref, base_dir=bw.base_dir)
            except WorldError as exc:
                for key, value in combo:
                    label = key_path(tuple(parse_key(key)))
                    if exc.path and (exc.path == label or label.startswith(exc.path + ".")
                                     or exc.path.startswith((label + ".", label + "["))):
                        raise SpecError(source, f"set.{key}",
                                        f"{value!r}: {exc.path}: {exc.message} "
                                        f"(world {bw.ref})") from None
                raise SpecError(source, "set", f"{exc} (with {dict(combo)})") from None
        dump = world.model_dump(exclude_none=True)
        canonical.append(tuple((k, _value_at(dump, parse_key(k))) for k, _ in combo))
    return canonical


def _each_value(sets: dict[str, list[Any]]) -> list[tuple[tuple[str, Any], ...]]:
    """Combinations of ``sets`` that give each value of each key once, the other keys at
    their first values: as many as the values, not their product."""
    first = [(k, v[0]) for k, v in sets.items()]
    return [tuple(first[:i]) + ((key, value),) + tuple(first[i + 1:])
            for i, (key, values) in enumerate(sets.items()) for value in values]


def _controller_override(bw: BaseWorld, controller: str) -> tuple[tuple[str, Any], ...]:
    # A new controller starts with no params (the old ones belong to the old controller), as
    # World.with_overrides does.
    if controller == bw.world["controller"]["type"]:
        return ()
    return (("controller", {"type": controller, "params": {}}),)


def sweep_from_dict(data: dict[str, Any], *, source: str = "<spec>",
                    base_dir: str | Path | None = None, options: SourceOptions | None = None,
                    map_metrics: bool = True,
                    worlds: Sequence[BaseWorld] | None = None) -> Sweep:
    """Validate a spec given as a dict (a spec file's contents) and make its jobs; relative
    paths resolve against ``base_dir`` (default: the working directory). ``map_metrics``:
    each job scores its final map where the map metrics exist. ``worlds``: worlds made by the
    caller from :mod:`.sources` (the benchmark commands, which report bad data sets in their
    own words), before the spec's own. ``SpecError`` before any job when anything is wrong."""
    try:
        spec = SweepSpec.model_validate(data, context={"worlds_given": bool(worlds)})
    except ValidationError as exc:
        raise _from_validation(exc, source) from None
    options = options or SourceOptions()
    # Absolute once here: the worlds' files are found below it and then loaded through
    # sources.file_worlds with the same base, which would join a relative one twice.
    base = (Path(base_dir) if base_dir is not None else Path(".")).absolute()
    given = list(worlds or ())
    worlds = given + _worlds(spec, base, source, options)
    set_keys = list(spec.set)
    n_jobs = len(worlds) * len(spec.controllers or [None]) * len(spec.rules or [None]) \
        * math.prod(len(v) for v in spec.set.values()) * len(spec.seeds or [None])
    try:  # before the product is built
        check_count(n_jobs, what="worlds x controllers x rules x set values x seeds:")
    except LimitError as exc:
        raise SpecError(source, "", str(exc)) from None
    controllers: list[str | None] = list(spec.controllers or [None])
    sizes = [len(v) for v in spec.set.values()]
    if len(sizes) > 1 and math.prod(sizes) > sum(sizes):
        for bw in worlds:  # a bad value named at once, not after building the whole product
            _check_sets(bw, _each_value(spec.set), controllers, source, base)
    combos = [tuple(zip(set_keys, values, strict=True))
              for values in itertools.product(*(spec.set[k] for k in set_keys))]
    rules: list[str | None] = list(spec.rules or [None])
    seeds: list[int | None] = list(spec.seeds or [None])
    jobs: list[SweepJob] = []
    seen: dict[str, str] = {}
    for bw in worlds:
        checked = _check_sets(bw, combos, controllers, source, base)
        for c, r, combo, s in itertools.product(controllers, rules, checked, seeds):
            over = (() if c is None else _controller_override(bw, c))
            if r is not None:
                over += (("grid.rule", r),)
            if s is not None:
                over += (("seed", s),)
            over += combo
            params: dict[str, Any] = {
                "world": bw.ref,
                "controller": c if c is not None else bw.world["controller"]["type"],
                "rule": r if r is not None else bw.world["grid"]["rule"],
                "seed": s if s is not None else bw.world["seed"],
            }
            params.update(bw.params)
            params.update(combo)
            key = job_key(params)
            if key in seen:  # two spec entries naming one world file, say
                continue
            seen[key] = bw.ref
            jobs.append(SweepJob(key=key, index=len(jobs), params=params, world=bw.world,
                                 overrides=over, base_dir=bw.base_dir, extra=bw.extra,
                                 world_file=bw.world_file, map_metrics=map_metrics,
                                 finish=bw.finish))
    content: Any = spec.model_dump(mode="json")
    if given:  # the spec alone does not say which worlds: their names do
        content = {"spec": content, "worlds": [bw.ref for bw in given]}
    text = canonical_json(content)
    return Sweep(source=source, spec=text,
                 spec_hash=hashlib.sha256(text.encode("utf-8")).hexdigest(), jobs=tuple(jobs))


def with_fixed_sets(data: dict[str, Any], sets: Sequence[tuple[str, Any]], *,
                    source: str) -> dict[str, Any]:
    """The spec dict ``data`` with each ``(key, value)`` of ``sets`` (``--set KEY=VALUE``) as a
    ``set`` key of that one value, so that it applies to every world and is validated, named
    and stored as a swept key is (a later ``--set`` of a key wins). ``SpecError`` when the spec
    sweeps the key already."""
    if not sets:
        return data
    out = dict(data)
    swept = out.get("set") or {}
    if not isinstance(swept, dict):
        return out  # the spec's validation names it
    fixed: dict[str, Any] = dict(swept)
    for key, value in sets:
        if key in swept:
            raise SpecError(source, f"set.{key}", "the spec sweeps it; --set gives it too")
        fixed[key] = [value]
    out["set"] = fixed
    return out


def load_sweep(path: str | Path, *, map_metrics: bool = True,
               sets: Sequence[tuple[str, Any]] = ()) -> Sweep:
    """Read, validate and expand the spec file ``path`` (see the module's docstring), with
    ``sets`` (``--set``) applied to every world (:func:`with_fixed_sets`)."""
    path = Path(path)
    data = with_fixed_sets(read_spec_file(path), sets, source=str(path))
    return sweep_from_dict(data, source=str(path), base_dir=path.parent,
                           map_metrics=map_metrics)
