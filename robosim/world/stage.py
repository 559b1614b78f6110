"""Player/Stage world files (``.world``) as robosim worlds, and Stage's floorplan bitmaps.

A Stage world file is read as Stage 4's ``worldfile.cc`` reads it: ``#`` comments to the end of
the line; words (a letter, then letters, digits and ``. - _ [ ]``: ``point[0]`` is one word),
numbers, ``"strings"``; ``include "file"`` splices a file's tokens in (relative to the main world
file's folder, as Stage resolves it, else to the including file's); ``define NAME PARENT ( ... )``
makes a model type from another, properties and nested models included, the use site's
properties winning over the definition's; ``name value`` and ``name [v v ...]`` are properties,
``type ( ... )`` a model, nested to any depth. ``unit_length`` (``m``, ``cm``, ``mm``) and
``unit_angle`` (``degrees``, ``radians``) scale lengths and angles as in Stage.

What robosim takes from the world (:func:`stage_world`), all in Stage's own frame (x right, y up,
metres; headings in degrees, counter-clockwise from +x):

- **the floor plan**: the first top-level model whose type derives from ``floorplan`` (Stage's
  ``map.inc``). Its ``bitmap`` (relative to the world file's folder) is read by Stage's rule
  (:func:`read_stage_bitmap`: a pixel whose first channel is at most 127 is solid, and the
  bitmap is cropped to its solid pixels' bounding box), stretched to the model's ``size``
  ``[x y z]`` and centred on its ``pose`` ``[x y z a]`` (plus its ``origin`` offset, if any),
  turned by ``a``. The arena is the plan's bounding box, walled when the model's ``boundary``
  is 1 (``map.inc`` sets it).
- **the start**: the ``pose`` ``[x y z heading]`` of the first top-level model whose type
  derives from a Pioneer 2 DX of Stage's ``pioneer.inc`` (:data:`P2DX_TYPES`), or of the model
  named ``robot``; ``start`` overrides it.
- **the sonars**: the robot's ranger layout (the ``sensor`` models of its ``ranger``
  children, each ``pose`` composed with its ranger's, ``fov`` or ``view``'s third value the
  divergence) becomes ``robot.sonars``, unless it is ``pioneer.inc``'s ``p2dx_sonar``, which is
  robosim's own P2DX table (:func:`_ranger_sonars`); lasers (``sick.inc``) are left out.
- **the goal**: ``goal``, else the free point farthest by path from the start (:mod:`robosim.
  world.reach`).

Everything else (sensors, controllers, other models, GUI settings) is ignored and listed in
:attr:`robosim.world.schema.World.ignored`. Syntax errors and missing keys are
:class:`~robosim.errors.WorldError` naming the file, the model and the line.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from robosim.errors import MapError, WorldError
from robosim.limits import MAX_COORD_M, LimitError, check, check_input_file, limit
from robosim.world.confine import allowed_outside, outside, outside_message, stage_root
from robosim.world.maps import MapData, load_image

__all__ = [
    "P2DX_TYPES",
    "STAGE_SOLID_MAX",
    "StageModel",
    "StageWorldFile",
    "parse_stage",
    "read_stage_bitmap",
    "stage_world",
]

#: A bitmap pixel whose first channel (grey, or red) is at most this is solid: Stage's
#: ``polys_from_image_file`` (its threshold 127 skips brighter pixels as blank).
STAGE_SOLID_MAX = 127
#: The Pioneer 2 DX types of Stage's ``pioneer.inc``: a model deriving from any of them is a
#: Pioneer 2 DX (``fancypioneer2dx``, the same robot with finer polygons, derives from
#: ``pioneer2dx_base`` and not from ``pioneer2dx``).
P2DX_TYPES = frozenset({"pioneer2dx", "fancypioneer2dx", "pioneer2dx_front_sonar",
                        "pioneer2dx_base", "pioneer2dx_base_front_sonar",
                        "pioneer2dx_base_no_sonar"})
#: The top-level properties robosim reads.
_USED_GLOBALS = frozenset({"unit_length", "unit_angle"})
_UNIT_LENGTH = {"m": 1.0, "cm": 0.01, "mm": 0.001}
_UNIT_ANGLE = {"degrees": 1.0, "radians": 180.0 / math.pi}
_MAX_INCLUDE_DEPTH = 16
#: A Stage world's time limit: four times the shortest path's driving time plus a minute, and
#: at least robosim's default (the run is not cut short on a large building).
_TIME_FACTOR, _TIME_EXTRA_S, _TIME_MIN_S = 4.0, 60.0, 300.0


# --- tokens ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Token:
    kind: str  #: word, num, str, ( ) [ ]
    text: str  #: the text (a string's without its quotes)
    file: Path
    line: int

    def where(self, main: Path) -> str:
        """``line N`` in the main file, ``FILE line N`` in an included one."""
        return f"line {self.line}" if self.file == main else f"{self.file.name} line {self.line}"


_TOKEN = re.compile(r"""
    (?P<comment>\#[^\r\n]*)
  | (?P<nl>\r\n?|\n\r?)
  | (?P<space>[ \t\f\v]+)
  | (?P<word>[A-Za-z][A-Za-z0-9._\[\]-]*)
  | (?P<num>[-+.0-9]+)
  | (?P<str>"[^"\r\n]*")
  | (?P<badstr>")
  | (?P<punct>[()\[\]])
""", re.VERBOSE)


#: What may be a token (a comment counted as one): matched in C by ``re.subn``, so that a
#: file's tokens are counted at a few hundred nanoseconds each, before any is built.
_TOKEN_ESTIMATE = re.compile(
    r'\#[^\r\n]*|[A-Za-z][A-Za-z0-9._\[\]-]*|[-+.0-9]+|"[^"\r\n]*"|[()\[\]]')
#: An ``include "FILE"`` outside comments and strings (the estimate's include graph).
_INCLUDE_ESTIMATE = re.compile(
    r'\#[^\r\n]*|"[^"\r\n]*"|(?<![A-Za-z0-9._\[\]-])include[ \t]*"([^"\r\n]*)"')
#: The characters of text counted at a time: a file far over the limit stops being counted
#: once the limit is passed (tokens never span a line, so chunks end at one).
_ESTIMATE_CHUNK = 1 << 20


def _read_text(path: Path) -> str:
    data = path.read_bytes()
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")  # Stage reads bytes; comments may hold anything


def _count_tokens(text: str, *, stop_above: int) -> int:
    """At least the tokens of ``text`` (each comment counted as one), counted chunk by chunk
    and stopped once above ``stop_above``."""
    count, pos, n = 0, 0, len(text)
    while pos < n and count <= stop_above:
        end = text.find("\n", min(pos + _ESTIMATE_CHUNK, n))
        end = n if end < 0 else end + 1
        count += _TOKEN_ESTIMATE.subn("", text[pos:end])[1]
        pos = end
    return count


def _bounded(main: Path, what: str, value: float, name: str, *, unit: str) -> None:
    """:func:`robosim.limits.check` as a :class:`WorldError` of the world file ``main``."""
    try:
        check(what, value, name, unit=unit)
    except LimitError as exc:
        raise WorldError(str(main), "", str(exc)) from None


class _Tokenizer:
    def __init__(self, main: Path) -> None:
        self.main = main
        self.missing: list[str] = []  # include files not found
        self.root = stage_root(main)  # include files must lie in it (robosim.world.confine)
        self._texts: dict[Path, str] = {}  # each file read once, for the estimate and the tokens

    def text(self, path: Path) -> str:
        if path not in self._texts:
            self._texts[path] = _read_text(path)
        return self._texts[path]

    def check_size(self) -> int:
        """Refuse the world when its tokens, every include spliced in as often as it is
        included, exceed ``ROBOSIM_MAX_STAGE_TOKENS``: computed on the include graph (each
        file counted once, its total reused), before any token is built, so that a 1 KB world
        of nested includes or a 60 MB world is answered at once. An include the estimate
        cannot resolve counts nothing: the tokenizer then names it. Returns the estimate
        (each ``include "FILE"`` counted as two tokens, each comment as one)."""
        cap = limit("ROBOSIM_MAX_STAGE_TOKENS")
        totals: dict[Path, int] = {}
        on_path: set[Path] = set()

        def total(path: Path, depth: int) -> int:
            if path in totals:
                return totals[path]
            if path in on_path or depth > _MAX_INCLUDE_DEPTH:
                return 0  # a cycle or too deep: the tokenizer says so
            on_path.add(path)
            text = self.text(path)
            n = _count_tokens(text, stop_above=cap)
            for m in _INCLUDE_ESTIMATE.finditer(text):
                if n > cap:
                    break
                if m.group(1) is not None:
                    found = self._resolve(path, m.group(1), 0, quiet=True)
                    n += total(found, depth + 1) if found is not None else 0
            on_path.discard(path)
            totals[path] = n
            return n

        n = total(self.main, 0)
        _bounded(self.main, "a Stage world (its includes spliced in) of at least", n,
                 "ROBOSIM_MAX_STAGE_TOKENS", unit="tokens")
        return n


    def error(self, file: Path, line: int, msg: str) -> WorldError:
        where = f"line {line}" if file == self.main else f"{file.name} line {line}"
        return WorldError(str(self.main), "", f"{where}: {msg}")

    def tokens(self, path: Path, depth: int = 0) -> list[Token]:
        text = self.text(path)
        out: list[Token] = []
        line, pos, n = 1, 0, len(text)
        pending_include: Token | None = None
        skip_line = False
        while pos < n:
            m = _TOKEN.match(text, pos)
            if m is None:
                raise self.error(path, line, f"syntax error at {text[pos]!r}")
            kind, value = m.lastgroup, m.group()
            pos = m.end()
            if kind == "nl":
                line += 1
                skip_line = False
                if pending_include is not None:
                    raise self.error(path, pending_include.line,
                                     'include: expected a file name in quotes, include "FILE"')
                continue
            if kind in ("comment", "space") or skip_line:
                continue
            if kind == "badstr":
                raise self.error(path, line, "unterminated string")
            if pending_include is not None:
                if kind != "str":
                    raise self.error(path, line,
                                     'include: expected a file name in quotes, include "FILE"')
                out.extend(self._include(path, value[1:-1], line, depth))
                pending_include = None
                skip_line = True  # Stage ignores the rest of an include's line
                continue
            if kind == "str":
                tok = Token("str", value[1:-1], path, line)
            else:  # a word, a number, or one of ( ) [ ] (its own kind)
                tok = Token(value if kind == "punct" else str(kind), value, path, line)
            if kind == "word" and value == "include":
                pending_include = tok
                continue
            out.append(tok)
        if pending_include is not None:
            raise self.error(path, pending_include.line,
                             'include: expected a file name in quotes, include "FILE"')
        return out

    def _include(self, path: Path, name: str, line: int, depth: int) -> list[Token]:
        if depth >= _MAX_INCLUDE_DEPTH:
            raise self.error(path, line, f"include {name!r}: includes nested more than "
                                         f"{_MAX_INCLUDE_DEPTH} deep (a file including itself?)")
        found = self._resolve(path, name, line)
        if found is None:
            where = "" if path == self.main else f" (from {path.name})"
            self.missing.append(f"include {name!r}{where}: not found, skipped")
            return []
        return self.tokens(found, depth + 1)

    def _resolve(self, path: Path, name: str, line: int, *, quiet: bool = False
                 ) -> Path | None:
        """The file ``include "name"`` of ``path`` reads, None when there is none; raises
        :class:`WorldError` for one outside the root or unfit to read (``quiet``: None)."""
        target = Path(name).expanduser()
        # Stage resolves every include against the main world file's folder; the including
        # file's folder is tried next, for include files kept beside each other.
        candidates = [target] if target.is_absolute() else \
            [self.main.parent / target, path.parent / target]
        if not allowed_outside():
            inside = [c for c in candidates if not outside(c, self.root)]
            if not inside:  # refused whether or not it exists: no probing for files outside
                if quiet:
                    return None
                raise self.error(path, line, "include " + outside_message(
                    repr(name), self.root, "the Stage world's folder"))
            candidates = inside
        try:
            found = next((c for c in candidates if c.is_file()), None)
            if found is not None:
                check_input_file(found, "Stage include file")  # a FIFO would block for ever
        except (LimitError, OSError) as exc:
            if quiet:
                return None
            raise self.error(path, line, f"include {name!r}: {exc}") from None
        return found


# --- syntax -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Prop:
    """A property: ``name`` and its values (num or str tokens; one unless a tuple)."""

    name: Token
    values: tuple[Token, ...]
    tuple_: bool


@dataclass(frozen=True)
class Body:
    props: tuple[Prop, ...]
    children: tuple[Use, ...]


@dataclass(frozen=True)
class Use:
    """``word ( body )``: a model of type ``word``."""

    word: Token
    body: Body


@dataclass(frozen=True)
class Define:
    name: Token
    parent: Token
    body: Body


class _Parser:
    def __init__(self, toks: list[Token], tz: _Tokenizer) -> None:
        self.toks, self.k, self.tz = toks, 0, tz

    def peek(self) -> Token | None:
        return self.toks[self.k] if self.k < len(self.toks) else None

    def next(self) -> Token:
        t = self.toks[self.k]
        self.k += 1
        return t

    def error(self, tok: Token | None, msg: str) -> WorldError:
        if tok is None:
            last = self.toks[-1] if self.toks else None
            if last is None:
                return WorldError(str(self.tz.main), "", msg)
            return self.tz.error(last.file, last.line, f"{msg} at the end of the file")
        return self.tz.error(tok.file, tok.line, msg)

    def statements(self) -> list[Prop | Use | Define]:
        out: list[Prop | Use | Define] = []
        while (t := self.peek()) is not None:
            if t.kind != "word":
                raise self.error(t, f"syntax error: expected a name, got {t.text!r}")
            if t.text == "define":
                out.append(self.define())
            else:
                out.append(self.item())
        return out

    def define(self) -> Define:
        kw = self.next()
        names = []
        while (t := self.peek()) is not None and t.kind == "word":
            names.append(self.next())
        if len(names) != 2:
            raise self.error(kw, "define: expected 'define NAME PARENT ( ... )', got "
                                 f"{' '.join(n.text for n in names) or 'nothing'} before '('")
        t = self.peek()
        if t is None or t.kind != "(":
            raise self.error(t or kw, f"define {names[0].text}: expected '(' after "
                                      f"'{names[1].text}'")
        self.next()
        return Define(names[0], names[1], self.body(names[0]))

    def item(self) -> Prop | Use:
        name = self.next()
        t = self.peek()
        if t is None:
            raise self.error(None, f"{name.text}: expected a value or '('")
        if t.kind == "(":
            self.next()
            return Use(name, self.body(name))
        if t.kind in ("num", "str"):
            return Prop(name, (self.next(),), False)
        if t.kind == "[":
            self.next()
            values = []
            while (v := self.peek()) is not None and v.kind in ("num", "str"):
                values.append(self.next())
            v = self.peek()
            if v is None or v.kind != "]":
                raise self.error(v, f"{name.text}: expected a number, a string or ']' in the "
                                    f"tuple opened at {name.where(self.tz.main)}")
            self.next()
            return Prop(name, tuple(values), True)
        raise self.error(t, f"{name.text}: expected a value or '(', got {t.text!r}")

    def body(self, opener: Token) -> Body:
        props: list[Prop] = []
        children: list[Use] = []
        while True:
            t = self.peek()
            if t is None:
                raise self.error(None, f"missing ')' for the '(' of {opener.text!r} at "
                                       f"{opener.where(self.tz.main)}")
            if t.kind == ")":
                self.next()
                return Body(tuple(props), tuple(children))
            if t.kind != "word" or t.text == "define":
                raise self.error(t, f"syntax error in {opener.text!r}: got {t.text!r}")
            it = self.item()
            (children if isinstance(it, Use) else props).append(it)


# --- models ---------------------------------------------------------------------------------------


@dataclass
class StageModel:
    """A model as Stage builds it: ``chain`` is the word written at its use, then each type it
    was defined from, down to Stage's built-in type (``("redrob", "rob", "fancypioneer2dx",
    "pioneer2dx_base", ..., "position")``); ``props`` holds the properties of every definition
    along the chain and of the use site, the nearer winning; ``children`` the nested models."""

    chain: tuple[str, ...]
    props: dict[str, Prop]
    children: list[StageModel]
    at: Token
    own: frozenset[str] = frozenset()  #: the properties written at the use site itself

    @property
    def name(self) -> str | None:
        p = self.props.get("name")
        return p.values[0].text if p is not None and p.values else None

    def derives_from(self, types: frozenset[str] | set[str]) -> bool:
        return any(t in types for t in self.chain)


@dataclass
class StageWorldFile:
    """A parsed world file: its top-level properties and models in order, and the include
    files it names that were not found."""

    path: Path
    globals: dict[str, Prop]
    models: list[StageModel]
    missing_includes: list[str] = field(default_factory=list)
    #: the folder its include files and bitmap must lie in (robosim.world.confine.stage_root)
    root: Path = Path(".")


def _expand(use: Use, macros: dict[str, Define], tz: _Tokenizer) -> StageModel:
    chain = [use.word.text]
    bodies = [use.body]
    word = use.word.text
    while word in macros:
        d = macros[word]
        word = d.parent.text
        if word in chain:
            raise tz.error(d.name.file, d.name.line,
                           f"define {d.name.text}: its type derives from itself "
                           f"({' -> '.join([*chain, word])})")
        chain.append(word)
        bodies.append(d.body)
    props: dict[str, Prop] = {}
    children: list[StageModel] = []
    for b in reversed(bodies):  # the definitions first, the use site last (it wins)
        props.update({p.name.text: p for p in b.props})
        children.extend(_expand(c, macros, tz) for c in b.children)
    own = frozenset(p.name.text for p in use.body.props)
    return StageModel(tuple(chain), props, children, use.word, own)


def _model_count(use: Use, macros: dict[str, Define], memo: dict[str, int]) -> int:
    """The models :func:`_expand` of ``use`` builds (it, and every nested model of its body and
    of each definition along its chain), computed without building them: each type's count is
    kept in ``memo`` (valid while ``macros`` is unchanged), so that nested defines that would
    expand to billions of models are counted in microseconds. A type deriving from itself
    counts its chain once (:func:`_expand` names it)."""

    def of_type(word: str, seen: frozenset[str]) -> int:
        if word in memo:
            return memo[word]
        d = macros.get(word)
        if d is None or word in seen:
            return 0
        n = sum(of_use(c, seen | {word}) for c in d.body.children) + \
            of_type(d.parent.text, seen | {word})
        memo[word] = n
        return n

    def of_use(u: Use, seen: frozenset[str]) -> int:
        return 1 + sum(of_use(c, seen) for c in u.body.children) + of_type(u.word.text, seen)

    return of_use(use, frozenset())


def parse_stage(path: str | Path) -> StageWorldFile:
    """Parse a Stage world file (and the files it includes). Raises :class:`WorldError`."""
    path = Path(path)
    if not path.exists():
        raise WorldError(str(path), "", "world file not found")
    if not path.is_file():
        raise WorldError(str(path), "", "not a file")
    tz = _Tokenizer(path)
    try:
        if _read_text(path).lstrip().startswith("<"):  # Gazebo's .world files are SDF (XML)
            raise WorldError(str(path), "", "an XML file (a Gazebo SDF world?), not a "
                                            "Player/Stage world file")
        tz.check_size()
        toks = tz.tokens(path)
    except OSError as exc:
        raise WorldError(str(path), "", f"cannot read: {exc}") from None
    macros: dict[str, Define] = {}
    glob: dict[str, Prop] = {}
    models: list[StageModel] = []
    memo: dict[str, int] = {}
    count = 0
    for st in _Parser(toks, tz).statements():
        if isinstance(st, Define):
            macros[st.name.text] = st  # a later define replaces an earlier one, as in Stage
            memo.clear()
        elif isinstance(st, Prop):
            glob[st.name.text] = st
        else:
            count += _model_count(st, macros, memo)
            _bounded(path, "a Stage world whose defines expand to", count,
                     "ROBOSIM_MAX_STAGE_MODELS", unit="models")
            models.append(_expand(st, macros, tz))
    return StageWorldFile(path, glob, models, tz.missing, tz.root)


# --- values ---------------------------------------------------------------------------------------


def _numbers(wf: StageWorldFile, model: str, p: Prop, count: int, *, at_least: int | None = None,
             what: str) -> list[float]:
    where = p.name.where(wf.path)
    need = count if at_least is None else at_least
    if len(p.values) < need:
        raise WorldError(str(wf.path), f"{model}.{p.name.text}",
                         f"expected {what}, got {len(p.values)} value(s) ({where})")
    out = []
    for t in p.values[:count]:
        try:
            v = float(t.text)
        except ValueError:
            v = math.nan
        if t.kind != "num" or not math.isfinite(v):
            raise WorldError(str(wf.path), f"{model}.{p.name.text}",
                             f"expected {what}, got {t.text!r} ({where})")
        out.append(v)
    return out


def _string(wf: StageWorldFile, model: str, p: Prop) -> str:
    if len(p.values) != 1 or p.values[0].kind != "str":
        raise WorldError(str(wf.path), f"{model}.{p.name.text}",
                         f"expected a string in quotes ({p.name.where(wf.path)})")
    return p.values[0].text


def _units(wf: StageWorldFile) -> tuple[float, float]:
    """(metres per length unit, degrees per angle unit) of the file."""
    out = []
    for key, table in (("unit_length", _UNIT_LENGTH), ("unit_angle", _UNIT_ANGLE)):
        p = wf.globals.get(key)
        if p is None:
            out.append(1.0)
            continue
        text = p.values[0].text if p.values else ""
        if text not in table:
            raise WorldError(str(wf.path), key, f"expected one of {', '.join(table)}, got "
                                                f"{text!r} ({p.name.where(wf.path)})")
        out.append(table[text])
    return out[0], out[1]


def _pose(wf: StageWorldFile, m: StageModel, key: str, units: tuple[float, float]
          ) -> tuple[float, float, float]:
    """(x m, y m, a degrees) of a model's ``pose`` or ``origin``, [0 0 0 0] when absent."""
    p = m.props.get(key)
    if p is None:
        return (0.0, 0.0, 0.0)
    if len(p.values) == 3:
        raise WorldError(str(wf.path), f"{m.chain[0]}.{key}",
                         f"expected [x y z a] (Stage 4), got 3 values ({p.name.where(wf.path)}; "
                         "a Stage 3 pose [x y a] needs a z: [x y 0 a])")
    x, y, _, a = _numbers(wf, m.chain[0], p, 4, what="[x y z a]")
    return (x * units[0], y * units[0], a * units[1])


def _label(m: StageModel) -> str:
    return f"{m.chain[0]} {m.name!r}" if m.name else m.chain[0]


# --- the bitmap -----------------------------------------------------------------------------------


def read_stage_bitmap(path: str | Path) -> MapData:
    """Read an image as Stage reads a model's ``bitmap``: a pixel whose first channel (grey, or
    red; alpha ignored) is at most :data:`STAGE_SOLID_MAX` is solid, every other pixel free;
    the image is cropped to the bounding box of its solid pixels, which Stage stretches to the
    model's size (an image with no solid pixel is kept whole). Returns the blocked pixels, row
    0 the image's top row (no placement: the world gives it). Raises ``MapError``."""
    path = Path(path)
    im = load_image(path, where=str(path))
    with im:
        if im.mode in ("I;16", "I;16B", "I;16L", "I"):
            first = np.asarray(im, dtype=np.float64) / 257.0
        else:
            if im.mode not in ("L", "LA", "RGB", "RGBA"):
                im = im.convert("RGBA" if im.mode == "P" else "L" if im.mode in ("1", "F")
                                else "RGB")
            arr = np.asarray(im)
            first = arr if arr.ndim == 2 else arr[..., 0]
    solid = np.asarray(first <= STAGE_SOLID_MAX)
    if solid.size == 0:
        raise MapError(f"{path}: empty image")
    rows = np.flatnonzero(solid.any(axis=1))
    cols = np.flatnonzero(solid.any(axis=0))
    if rows.size:
        solid = solid[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
    return MapData(solid)


# --- the world ------------------------------------------------------------------------------------


def _floorplan(wf: StageWorldFile) -> StageModel:
    for m in wf.models:
        if "floorplan" in m.chain:
            return m
    with_bitmap = [m for m in wf.models if "bitmap" in m.props]
    hint = (f"; {_label(with_bitmap[0])} has a bitmap but is not one" if with_bitmap else "")
    raise WorldError(str(wf.path), "floorplan",
                     "no floorplan model (a model whose type derives from map.inc's "
                     f"'floorplan', with a bitmap){hint}")


def _robot(wf: StageWorldFile, robot: str | None) -> StageModel | None:
    if robot is not None:
        for m in wf.models:
            if m.name == robot:
                return m
        names = [m.name for m in wf.models if m.name]
        shown = ", ".join(repr(n) for n in names[:8]) + (", ..." if len(names) > 8 else "")
        raise WorldError(str(wf.path), "--robot",
                         f"no model named {robot!r}" + (f" (named: {shown})" if names else
                                                        " (no model has a name)"))
    return next((m for m in wf.models if m.derives_from(P2DX_TYPES)), None)


def _ignored(wf: StageWorldFile, plan: StageModel, robot: StageModel | None) -> list[str]:
    """What robosim does not use, as short phrases, in the order of the file."""
    out = list(wf.missing_includes)
    glob = [k for k in wf.globals if k not in _USED_GLOBALS]
    if glob:
        out.append("settings " + ", ".join(glob))
    others = Counter(m.chain[0] for m in wf.models if m is not plan and m is not robot)
    if others:
        out.append("models " + ", ".join(f"{k} x{n}" if n > 1 else k
                                         for k, n in others.items()))
    # Of the floor plan and the robot, what the world file itself sets (the include files'
    # definitions are Stage's defaults, not the user's settings) and every nested model.
    used_plan = {"bitmap", "size", "pose", "origin", "boundary", "name"}
    plan_extra = [k for k, p in plan.props.items()
                  if k not in used_plan and p.name.file == wf.path]
    plan_kids = [c.chain[0] for c in plan.children if c.at.file == wf.path]
    if plan_extra or plan_kids:
        parts = plan_extra + list(dict.fromkeys(plan_kids))
        out.append(f"the floorplan's {', '.join(parts)}")
    if robot is not None:
        parts = [k for k, p in robot.props.items()
                 if k not in ("pose", "name") and p.name.file == wf.path]
        parts += list(dict.fromkeys(c.chain[0] for c in robot.children
                                    if c.at.file == wf.path))
        kind = ("a Pioneer 2 DX" if robot.derives_from(P2DX_TYPES)
                else f"a {robot.chain[-1]} (not a Pioneer 2 DX: robosim drives its P2DX there)")
        if parts:
            out.append(f"the robot's ({kind}) {', '.join(parts)} (robosim simulates its own "
                       "P2DX and 16-sonar ring)")
        elif not robot.derives_from(P2DX_TYPES):
            out.append(f"the robot is {kind}")
    return out


def _ranger_sonars(wf: StageWorldFile, robot: StageModel,
                   units: tuple[float, float]) -> list[dict[str, float]] | None:
    """The robot's ranger layout as ``robot.sonars`` (each sensor's pose composed with its
    ranger's, its ``fov`` or ``view``'s third value as the divergence), or ``None`` when it
    has none or has ``pioneer.inc``'s ``p2dx_sonar`` (robosim's own P2DX table then). A laser
    (``sick.inc``'s ``sickcommon``) is not a sonar: left out."""
    rangers = [c for c in robot.children if "ranger" in c.chain and "sickcommon" not in c.chain]
    if not rangers or any("p2dx_sonar" in c.chain for c in rangers):
        return None
    out: list[dict[str, float]] = []
    for rg in rangers:
        rx, ry, ra = _pose(wf, rg, "pose", units)
        c, s = math.cos(math.radians(ra)), math.sin(math.radians(ra))
        for sen in rg.children:
            if "sensor" not in sen.chain:
                continue
            x, y, a = _pose(wf, sen, "pose", units)
            mount = {"x": rx + c * x - s * y, "y": ry + s * x + c * y, "heading": ra + a}
            label = f"{sen.chain[0]}"
            if "fov" in sen.props:
                mount["divergence"] = _numbers(wf, label, sen.props["fov"], 1,
                                               what="a field of view (degrees)")[0] * units[1]
            elif "view" in sen.props:
                mount["divergence"] = _numbers(wf, label, sen.props["view"], 3,
                                               what="[min max fov]")[2] * units[1]
            out.append(mount)
    return out or None


def stage_world(path: str | Path, *, start: tuple[float, float, float] | None = None,
                goal: tuple[float, float] | None = None, robot: str | None = None,
                ) -> tuple[dict[str, Any], list[str], Any]:
    """A robosim world dict from a Stage world file (see the module's docstring), the list of
    what it ignored, and the placed floor plan. ``start`` is (x m, y m, heading degrees),
    ``goal`` (x m, y m), both in Stage's frame; ``robot`` names the model to start from.
    Raises :class:`WorldError`."""
    from robosim.world.reach import reach_from
    from robosim.world.schema import MapSpec
    from robosim.world.walls import load_placed_map

    path = Path(path)
    wf = parse_stage(path)
    units = _units(wf)
    plan = _floorplan(wf)
    label = plan.chain[0]
    if "bitmap" not in plan.props:
        raise WorldError(str(path), f"{label}.bitmap",
                         f"the floorplan ({plan.at.where(path)}) has no bitmap")
    bitmap = _string(wf, label, plan.props["bitmap"])
    if "size" not in plan.props:
        raise WorldError(str(path), f"{label}.size", f"the floorplan ({plan.at.where(path)}) "
                                                      "has no size [x y z] (metres)")
    sx, sy = (v * units[0] for v in _numbers(wf, label, plan.props["size"], 2,
                                             what="[x y z] (metres, > 0)"))
    if not (sx > 0 and sy > 0):
        raise WorldError(str(path), f"{label}.size", f"expected a size > 0, got [{sx:g} {sy:g}] "
                                                      f"({plan.props['size'].name.where(path)})")
    if max(sx, sy) > MAX_COORD_M:
        raise WorldError(str(path), f"{label}.size", f"[{sx:g} {sy:g}] m is beyond the largest "
                         f"length robosim takes, {MAX_COORD_M:g} m (`robosim limits`; "
                         f"{plan.props['size'].name.where(path)})")
    px, py, pa = _pose(wf, plan, "pose", units)
    ox, oy, oa = _pose(wf, plan, "origin", units)
    # The bitmap's centre: the model's pose with its origin offset (Stage's geom.pose).
    ca, sa = math.cos(math.radians(pa)), math.sin(math.radians(pa))
    cx, cy, yaw = px + ca * ox - sa * oy, py + sa * ox + ca * oy, pa + oa
    cyaw, syaw = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
    llx = cx - (cyaw * sx / 2 - syaw * sy / 2)  # the lower-left corner: centre - R (w/2, h/2)
    lly = cy - (syaw * sx / 2 + cyaw * sy / 2)
    boundary = plan.props.get("boundary")
    border = bool(boundary is not None and boundary.values and boundary.values[0].text not in
                  ("0", "0.0"))
    spec = {"file": bitmap, "format": "stage", "size": [sx, sy], "origin": [llx, lly]}
    if yaw != 0.0:
        spec["yaw"] = yaw
    if not allowed_outside() and outside(path.parent / bitmap, wf.root):
        raise WorldError(str(path), f"{label}.bitmap", outside_message(
            repr(bitmap), wf.root, "the Stage world's folder"))
    placed = load_placed_map(MapSpec.model_validate(spec), path.parent / bitmap,
                             source=str(path), root=wf.root)
    x0, y0, x1, y1 = placed.bounds()

    rob = _robot(wf, robot)
    if start is None:
        if rob is None:
            raise WorldError(str(path), "start", "no Pioneer 2 DX model (one whose type derives "
                                                 f"from {', '.join(sorted(P2DX_TYPES))}): give "
                                                 "--start X Y HEADING or --robot NAME")
        start = _pose(wf, rob, "pose", units)
    elif robot is None:
        rob = None  # --start replaces the robot's pose: none of the models is the robot
    try:
        reach = reach_from(placed, (start[0], start[1]))
    except LimitError as exc:  # the plan's extent: a 3 km plan is 900 M cells of 0.1 m
        raise WorldError(str(path), f"{label}.size", f"{exc} (the floor plan's path lengths, "
                         "for the default goal and time limit)") from None
    if goal is None:
        try:
            goal, path_m = reach.farthest()
        except ValueError:
            raise WorldError(str(path), "start", f"({start[0]:g}, {start[1]:g}): no free cell "
                                                 "of the floor plan can be reached from it; "
                                                 "give --goal X Y") from None
    else:
        path_m = reach.length_to(*goal)
    max_time = _TIME_MIN_S
    if math.isfinite(path_m):
        max_time = max(_TIME_MIN_S, round(_TIME_FACTOR * path_m / 0.5 + _TIME_EXTRA_S, 1))
    name = f"{path.name} ({plan.name})" if plan.name else path.name
    data: dict[str, Any] = {
        "name": name,
        "arena": {"width": x1 - x0, "height": y1 - y0, "origin": [x0, y0], "border": border},
        "start": {"x": float(start[0]), "y": float(start[1]), "heading": float(start[2])},
        "goal": {"x": float(goal[0]), "y": float(goal[1])},
        "map": spec,
        "limits": {"max_time": max_time},
    }
    sonars = None if rob is None else _ranger_sonars(wf, rob, units)
    if sonars is not None:  # a ranger layout of one's own
        data["robot"] = {"sonars": sonars}
    return data, _ignored(wf, plan, rob), placed
