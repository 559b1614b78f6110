"""The schema of a saved grid file (``run --save-grid``, ``map --save-grid``) and its one
loader, :func:`load_grid`.

Every key is checked from the archive's ``.npy`` headers (kind, dtype, shape, the cells within
``ROBOSIM_MAX_GRID_CELLS``) before any array is read, then its values (masses finite, in
[0, 1] and summing to 1 within :data:`MASS_SUM_TOL`; decision and truth codes 0, 1 or 2; the
placement within the coordinate limit, the cell within :data:`robosim.limits.MIN_CELL_M` ..
:data:`robosim.limits.MAX_COORD_M`; the rule a known one). A file that fails gives one
:class:`~robosim.errors.UsageError`: ``"<file>: not a robosim grid: <key>: <expected>"``. Keys
not in :data:`GRID_KEYS` are left unread.
"""

from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from robosim.errors import UsageError

#: How far a cell's three masses may sum from 1: the fusion rules renormalise in float64, so a
#: grid robosim wrote is within 1e-12; a file beyond 1e-6 was damaged or made elsewhere.
MASS_SUM_TOL = 1e-6
#: The largest header of one ``.npy`` member read (numpy's own default bound).
_MAX_HEADER_BYTES = 10_000


class GridKey(NamedTuple):
    """One key of a saved grid: ``dtype`` (numpy's ``dtype.str`` without byte order, or ``"U"``
    for text of any length) and ``ndim`` (3: ``(ny, nx, 3)``, 2: ``(ny, nx)``, 0: a value)."""

    name: str
    dtype: str
    ndim: int
    what: str


#: Every key :func:`load_grid` reads, in the order the writers write them.
GRID_KEYS: tuple[GridKey, ...] = (
    GridKey("masses", "f8", 3, "float64 masses of shape (ny, nx, 3)"),
    GridKey("decisions", "i1", 2, "int8 decisions of shape (ny, nx)"),
    GridKey("truth", "i1", 2, "int8 truth codes of shape (ny, nx)"),
    GridKey("x_min_m", "f8", 0, "a float64 value, metres"),
    GridKey("y_min_m", "f8", 0, "a float64 value, metres"),
    GridKey("cell_size_m", "f8", 0, "a float64 value, metres"),
    GridKey("rule", "U", 0, "text: a fusion rule's name"),
    GridKey("world", "U", 0, "text: the world's name"),
    GridKey("codes", "U", 0, "text: what the codes mean"),
)


@dataclass(frozen=True)
class SavedGrid:
    """A saved grid as :func:`load_grid` read it: ``masses (ny, nx, 3)`` (m_E, m_O, m_U),
    ``decisions`` and ``truth (ny, nx)`` int8, the lower-left corner ``x_min_m``, ``y_min_m``
    and the cell side ``cell_size_m`` (metres), the canonical ``rule``, the ``world``'s name and
    the ``codes`` text."""

    masses: np.ndarray
    decisions: np.ndarray
    truth: np.ndarray
    x_min_m: float
    y_min_m: float
    cell_size_m: float
    rule: str
    world: str
    codes: str

    @property
    def shape(self) -> tuple[int, int]:
        """``(ny, nx)``: rows along +y, columns along +x."""
        return self.decisions.shape  # type: ignore[return-value]


def _dtype_word(dtype: np.dtype) -> str:
    return f"{dtype.name} ({dtype.str[:12]})" if dtype.kind != "O" else "Python objects"


def _shape_word(shape: tuple[int, ...]) -> str:
    return str(tuple(shape)) if len(shape) <= 6 else f"({', '.join(map(str, shape[:6]))}, ... " \
                                                     f"{len(shape)} axes)"


def npz_headers(path: Path, source: str, *,
                what: str = "grid") -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """The members of the ``.npz`` at ``path`` as ``name -> (shape, dtype)``, read from their
    ``.npy`` headers only (no array data). Raises :class:`UsageError` naming ``source`` (``not
    a robosim <what>``) for a file that is no zip archive or a member whose header cannot be
    read."""
    fmt = np.lib.format
    out: dict[str, tuple[tuple[int, ...], np.dtype]] = {}
    try:
        with zipfile.ZipFile(path) as z:
            for info in z.infolist():
                if not info.filename.endswith(".npy"):
                    continue
                name = info.filename.removesuffix(".npy")
                try:
                    with z.open(info) as f:
                        major, _ = fmt.read_magic(f)
                        read = (fmt.read_array_header_1_0 if major == 1
                                else fmt.read_array_header_2_0)
                        shape, _, dtype = read(f, max_header_size=_MAX_HEADER_BYTES)
                except (ValueError, OSError, EOFError, zipfile.BadZipFile, TypeError,
                        SyntaxError, NotImplementedError):
                    raise UsageError(f"{source}: not a robosim {what}: {name[:40]}: its "
                                     "array header cannot be read (a damaged file)") from None
                out.setdefault(name, (tuple(shape), dtype))
    except (zipfile.BadZipFile, EOFError, NotImplementedError):
        made = {"grid": "robosim run --save-grid or robosim map --save-grid",
                "trace": "robosim run --save-trace"}.get(what, "robosim")
        raise UsageError(f"{source}: not a robosim {what} (an .npz from {made}): not a zip "
                         "archive") from None
    return out


def _check_headers(headers: dict[str, tuple[tuple[int, ...], np.dtype]],
                   source: str) -> tuple[int, int]:
    """Every key of :data:`GRID_KEYS` present with its dtype and number of axes, the planes
    agreeing on ``(ny, nx)``, at most ``ROBOSIM_MAX_GRID_CELLS`` cells. Returns ``(ny, nx)``."""
    from robosim.limits import GRID_BYTES_PER_CELL, LimitError, check

    def bad(key: str, msg: str) -> UsageError:
        return UsageError(f"{source}: not a robosim grid: {key}: {msg}")

    plane: tuple[tuple[int, int], str] | None = None
    for key in GRID_KEYS:
        if key.name not in headers:
            raise bad(key.name, f"missing (expected {key.what})")
        shape, dtype = headers[key.name]
        ok_dtype = (dtype.kind == "U" if key.dtype == "U"
                    else dtype.str.lstrip("<>|=") == key.dtype and dtype.isnative)
        if not ok_dtype or len(shape) != key.ndim:
            raise bad(key.name, f"expected {key.what}, got {_dtype_word(dtype)} of shape "
                                f"{_shape_word(shape)}")
        if key.ndim == 3 and shape[2] != 3:
            raise bad(key.name, f"expected {key.what}, got shape {_shape_word(shape)}")
        if key.ndim >= 2:
            ny_nx = (int(shape[0]), int(shape[1]))
            if plane is None:
                plane = (ny_nx, key.name)
                try:
                    check(f"{source}: a grid of", float(ny_nx[0]) * float(ny_nx[1]),
                          "ROBOSIM_MAX_GRID_CELLS", unit="cells",
                          bytes_each=GRID_BYTES_PER_CELL)
                except LimitError as exc:
                    raise UsageError(str(exc)) from None
                if 0 in ny_nx:
                    raise bad(key.name, f"expected at least one cell, got shape "
                                        f"{_shape_word(shape)}")
            elif ny_nx != plane[0]:
                raise bad(key.name, f"{ny_nx[0]} x {ny_nx[1]} cells, but {plane[1]} has "
                                    f"{plane[0][0]} x {plane[0][1]}")
    assert plane is not None  # masses is the first key
    return plane[0]


def _check_values(z: dict[str, np.ndarray], source: str, ny: int, nx: int) -> None:
    from robosim.limits import MAX_COORD_M, MIN_CELL_M

    def bad(key: str, msg: str) -> UsageError:
        return UsageError(f"{source}: not a robosim grid: {key}: {msg}")

    m = z["masses"]
    if not np.isfinite(m).all():
        raise bad("masses", "holds NaN or an infinity (expected masses in [0, 1])")
    lo, hi = float(m.min()), float(m.max())
    if lo < 0.0 or hi > 1.0:
        raise bad("masses", f"holds {lo:g} .. {hi:g}, expected masses in [0, 1]")
    worst = float(np.abs(m.sum(axis=-1) - 1.0).max())
    if worst > MASS_SUM_TOL:
        raise bad("masses", f"a cell's three masses sum {worst:.3g} away from 1 (expected "
                            f"within {MASS_SUM_TOL:g})")
    for key, words in (("decisions", "0 empty, 1 obstacle, 2 unknown"),
                       ("truth", "0 free, 1 occupied, 2 unobservable")):
        a = z[key]
        if ((a < 0) | (a > 2)).any():
            raise bad(key, f"holds {int(a.min())} .. {int(a.max())}, expected the codes "
                           f"{words}")
    for key in ("x_min_m", "y_min_m"):
        v = float(z[key])
        if not (math.isfinite(v) and abs(v) <= MAX_COORD_M):
            raise bad(key, f"{v:g}: expected a finite coordinate within +-{MAX_COORD_M:g} m")
    cell = float(z["cell_size_m"])
    if not (math.isfinite(cell) and MIN_CELL_M <= cell <= MAX_COORD_M):
        raise bad("cell_size_m", f"{cell:g}: expected a cell of {MIN_CELL_M:g} .. "
                                 f"{MAX_COORD_M:g} m")
    for key, corner, cells in (("x_min_m", "x", nx), ("y_min_m", "y", ny)):
        end = float(z[key]) + cells * cell
        if not abs(end) <= MAX_COORD_M:
            raise bad("cell_size_m", f"{cells} cells of {cell:g} m from {key} reach {corner} = "
                                     f"{end:g} m, beyond the coordinate limit "
                                     f"+-{MAX_COORD_M:g} m")


def load_grid(path: str | Path) -> SavedGrid:
    """The grid saved at ``path`` (an ``.npz`` from ``run --save-grid`` or ``map
    --save-grid``), every key checked (see the module) before it is used. Raises
    :class:`UsageError` naming the file, the key and what was expected."""
    from robosim.errors import RegistryError
    from robosim.evidence.base import canonical_rule
    from robosim.limits import LimitError, check_input_file, check_npz_unpacked

    p = Path(path)
    source = str(path)
    try:
        check_input_file(p, "saved grid")  # a FIFO would block np.load for ever
        check_npz_unpacked(p, "saved grid")  # declared sizes and shapes vs the bytes held
    except FileNotFoundError:
        raise UsageError(f"{source}: grid file not found") from None
    except LimitError as exc:
        raise UsageError(str(exc)) from None
    except OSError as exc:
        raise UsageError(f"{source}: cannot read the grid file: {exc.strerror}") from None
    ny, nx = _check_headers(npz_headers(p, source), source)
    try:
        with np.load(p, allow_pickle=False) as npz:
            z = {key.name: npz[key.name] for key in GRID_KEYS}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise UsageError(f"{source}: not a robosim grid: unreadable ({type(exc).__name__}: "
                         "a damaged file)") from None
    _check_values(z, source, ny, nx)
    try:
        if len(str(z["rule"])) > 64:  # no rule's name is that long; difflib need not see it
            raise RegistryError("too long")
        rule = canonical_rule(str(z["rule"]))
    except RegistryError:
        raise UsageError(f"{source}: not a robosim grid: rule: {str(z['rule'])[:40]!r} is not "
                         "a fusion rule robosim knows") from None
    return SavedGrid(masses=z["masses"], decisions=z["decisions"], truth=z["truth"],
                     x_min_m=float(z["x_min_m"]), y_min_m=float(z["y_min_m"]),
                     cell_size_m=float(z["cell_size_m"]), rule=rule, world=str(z["world"]),
                     codes=str(z["codes"]))
