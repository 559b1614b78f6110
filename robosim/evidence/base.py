"""The contract of evidence: belief masses on the frame {E, O}, their decisions, the rule registry.

Masses are arrays of shape ``(..., 3)`` with the columns ``(m_E, m_O, m_U)``, where U = E ∪ O
("unknown"). A fusion rule is a pure function ``(prev, new) -> fused`` of two such arrays (the
cell's fused masses so far and the masses of one new reading); fuse sequentially, oldest first,
since DSmH and PCR5 are not associative. The formulas are those of ``docs/theory.md``.

A rule is known by its :class:`RuleSpec` in :data:`RULES`: its name and aliases, its numpy
function, its compiled scalar twin, how it treats conflict. Every other part reads the spec:
:func:`~robosim.evidence.fusion.combine`, the evidence grid (its compiled update, its cap on
committed mass), world files and the command line. Adding a rule is adding its function (and,
for speed, its twin) and one :func:`register_rule` line.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, get_args

import numpy as np

from robosim.errors import RegistryError
from robosim.registry import Registry, load_entry_point

E, O, U = 0, 1, 2  # noqa: E741 -- column indices, named as the frame names them

#: Decision codes of :func:`decide`.
EMPTY, OBSTACLE, UNKNOWN = np.int8(0), np.int8(1), np.int8(2)

#: The paper's rule, the default everywhere a rule is chosen (world files, grids, ``combine``).
DEFAULT_RULE = "dsmh"

#: The paper's cell size, metres: the grid's default, and the cell the default goal is centred in.
PAPER_CELL_M = 0.8

Rule = Callable[[np.ndarray, np.ndarray], np.ndarray]

#: How a rule treats the conflict K = aE·bO + aO·bE of two sources: ``normalise`` divides it
#: out (Dempster; undefined at K = 1, so the grid keeps sensor masses below 1), ``ignorance``
#: moves it to E ∪ O (DSmH, Yager), ``redistribute`` gives it back to E and O (PCR5), ``none``:
#: the rule has no conflict term (log-odds) or does not say.
Conflict = Literal["normalise", "ignorance", "redistribute", "none"]
CONFLICTS: tuple[str, ...] = get_args(Conflict)


def _check_entry(what: str, name: str, entry: object) -> None:
    if isinstance(entry, str) and ":" not in entry:
        raise RegistryError(f"fusion rule {name!r}: {what} {entry!r}: expected "
                            "'package.module:attr'")
    if not isinstance(entry, str) and not callable(entry):
        raise RegistryError(f"fusion rule {name!r}: {what} must be a function or "
                            f"'package.module:attr', got {type(entry).__name__}")


@dataclass(frozen=True)
class RuleSpec:
    """Everything robosim knows of one fusion rule; entry points are imported on first use, so
    that registering imports nothing and compiles nothing.

    ``function``: the reference, ``(prev, new) -> fused`` on ``(..., 3)`` mass arrays (or its
    ``"module:attr"``). ``kernel``: its compiled twin, ``"module:attr"`` of a numba function
    ``(ae, ao, au, be, bo, bu) -> (me, mo, mu)`` of one cell, the fused masses before they are
    flushed and renormalised (see :mod:`robosim.evidence.kernels`); ``None``: the rule runs as
    its numpy function everywhere. ``twin_atol``: how far the twin may differ from the function
    on valid masses (the tests hold every registered twin to it). A spec is callable: it applies
    ``function``."""

    name: str
    function: Rule | str
    aliases: tuple[str, ...] = ()
    kernel: Callable[..., tuple[float, float, float]] | str | None = None
    conflict: Conflict = "none"
    twin_atol: float = 1e-12

    def __post_init__(self) -> None:
        if not isinstance(self.aliases, tuple):
            raise RegistryError(f"fusion rule {self.name!r}: aliases must be a tuple, got "
                                f"{type(self.aliases).__name__}")
        _check_entry("function", self.name, self.function)
        if self.kernel is not None:
            _check_entry("kernel", self.name, self.kernel)
        if self.conflict not in CONFLICTS:
            raise RegistryError(f"fusion rule {self.name!r}: conflict {self.conflict!r}: "
                                f"expected one of {', '.join(CONFLICTS)}")
        if not (isinstance(self.twin_atol, (int, float)) and math.isfinite(self.twin_atol)
                and self.twin_atol >= 0):
            raise RegistryError(f"fusion rule {self.name!r}: twin_atol must be a finite "
                                f"number >= 0, got {self.twin_atol!r}")

    @functools.cached_property
    def numpy_fn(self) -> Rule:
        """The numpy function, imported on first use."""
        fn = self.function
        return load_entry_point(fn) if isinstance(fn, str) else fn  # type: ignore[return-value]

    @functools.cached_property
    def kernel_fn(self) -> Callable[..., tuple[float, float, float]] | None:
        """The compiled twin, imported on first use (numba compiles it on its first call);
        ``None`` without one."""
        k = self.kernel
        return load_entry_point(k) if isinstance(k, str) else k  # type: ignore[return-value]

    @property
    def caps_committed_mass(self) -> bool:
        """Whether the grid keeps a reading's committed mass below 1 (``DEMPSTER_KAPPA_MAX``):
        a rule that divides the conflict out is undefined where two sure readings disagree."""
        return self.conflict == "normalise"

    def __call__(self, prev: np.ndarray, new: np.ndarray) -> np.ndarray:
        return self.numpy_fn(prev, new)


class RuleRegistry(Registry[RuleSpec]):
    """The fusion rules by name (aliases resolved), each entry a :class:`RuleSpec`."""

    def register(self, name: str, entry: RuleSpec | Rule | str, *,
                 aliases: tuple[str, ...] = ()) -> None:
        """Register ``entry`` under ``name``: a :class:`RuleSpec` named ``name`` (its own aliases
        apply), or a numpy function or its ``"module:attr"`` (a rule with no compiled twin,
        under ``aliases``); :class:`RegistryError` if a name is taken."""
        if isinstance(entry, RuleSpec):
            if entry.name != name or aliases:
                raise RegistryError(f"fusion rule {name!r}: a RuleSpec is registered under its "
                                    f"own name and aliases ({entry.name!r})")
            spec = entry
        else:
            spec = RuleSpec(name=name, function=entry, aliases=tuple(aliases))
        super().register(spec.name, spec, aliases=spec.aliases)


#: The fusion rules: the one table of what a rule is.
RULES = RuleRegistry("fusion rule")


def register_rule(name: str, function: Rule | str, *, aliases: tuple[str, ...] = (),
                  kernel: Callable[..., tuple[float, float, float]] | str | None = None,
                  conflict: Conflict = "none", twin_atol: float = 1e-12) -> RuleSpec:
    """Register a fusion rule (the fields of :class:`RuleSpec`) and return its spec; a taken
    name or alias is refused (:class:`~robosim.errors.RegistryError`)."""
    spec = RuleSpec(name=name, function=function, aliases=tuple(aliases), kernel=kernel,
                    conflict=conflict, twin_atol=twin_atol)
    RULES.register(name, spec)
    return spec


register_rule("dsmh", "robosim.evidence.rules:dsmh", aliases=("yager",),
              kernel="robosim.evidence.kernels:dsmh", conflict="ignorance")
register_rule("dempster", "robosim.evidence.rules:dempster",
              kernel="robosim.evidence.kernels:dempster", conflict="normalise")
register_rule("pcr5", "robosim.evidence.rules:pcr5",
              kernel="robosim.evidence.kernels:pcr5", conflict="redistribute")
register_rule("logodds", "robosim.evidence.rules:logodds",
              kernel="robosim.evidence.kernels:logodds", conflict="none")


def canonical_rule(name: str) -> str:
    """The registry name for ``name`` (aliases resolved); ``RegistryError`` (a ``ValueError``)
    with a did-you-mean if unknown. For the edges where a name comes in (the world schema, the
    command line); past them names are canonical."""
    return RULES.canonical(name)


def stack_masses(me: np.ndarray, mo: np.ndarray, mu: np.ndarray) -> np.ndarray:
    return np.stack(np.broadcast_arrays(me, mo, mu), axis=-1)


def betp_occupied(m: np.ndarray) -> np.ndarray:
    """Pignistic probability of occupancy, BetP(O) = m_O + m_U / 2."""
    m = np.asarray(m, dtype=np.float64)
    return m[..., O] + 0.5 * m[..., U]


def probability_to_masses(p: np.ndarray) -> np.ndarray:
    """The mass-like triple of a probability of occupancy ``p``: the most committed triple whose
    BetP(O) is ``p``. For p >= 1/2: (0, 2p - 1, 2 - 2p); below: (1 - 2p, 0, 2p). It lets the
    Bayesian baseline be drawn, decided and scored like the evidential rules, and round-trips:
    ``betp_occupied(probability_to_masses(p)) == p``."""
    p = np.asarray(p, dtype=np.float64)
    me = np.clip(1.0 - 2.0 * p, 0.0, 1.0)
    mo = np.clip(2.0 * p - 1.0, 0.0, 1.0)
    return stack_masses(me, mo, 1.0 - me - mo)


def decide(m: np.ndarray) -> np.ndarray:
    """The paper's three states as int8 codes: OBSTACLE where m_O > max(m_E, m_U), EMPTY where
    m_E > max(m_O, m_U), UNKNOWN otherwise (ties go to unknown)."""
    m = np.asarray(m)
    me, mo, mu = m[..., E], m[..., O], m[..., U]
    out = np.full(m.shape[:-1], UNKNOWN, dtype=np.int8)
    out[(mo > me) & (mo > mu)] = OBSTACLE
    out[(me > mo) & (me > mu)] = EMPTY
    return out


def validate_masses(m: np.ndarray, *, name: str = "masses", atol: float = 1e-9) -> np.ndarray:
    """``m`` as a float64 array of shape (..., 3), finite, in [0, 1] and summing to 1;
    ``ValueError`` naming ``name`` otherwise."""
    arr = np.asarray(m, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 3:
        raise ValueError(f"{name}: expected an array of shape (..., 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: masses must be finite")
    if np.any(arr < -atol) or np.any(arr > 1.0 + atol):
        raise ValueError(f"{name}: masses must lie in [0, 1]")
    if np.any(np.abs(arr.sum(axis=-1) - 1.0) > atol):
        raise ValueError(f"{name}: masses must sum to 1 (m_E + m_O + m_U)")
    return arr


def plane_masses(shape: tuple[int, ...], fill: tuple[float, float, float] = (0.0, 0.0, 1.0)
                 ) -> np.ndarray:
    """A ``(*shape, 3)`` mass array (default vacuous) stored as three planes, one per mass: a
    view of a C-contiguous ``(3, *shape)`` block. It is an ordinary array to every function
    here; :func:`combine` fuses such arrays about three times faster than interleaved ones
    (contiguous loads vectorise), and the evidence grid stores its masses so."""
    block = np.empty((3, *shape))
    for c in range(3):
        block[c] = fill[c]
    return np.moveaxis(block, 0, -1)


def planes_of(m: np.ndarray) -> np.ndarray | None:
    """The ``(3, ...)`` block behind a plane-stored ``(..., 3)`` array, else None."""
    block = np.moveaxis(m, -1, 0)
    return block if block.flags.c_contiguous else None


VACUOUS = np.array([0.0, 0.0, 1.0])
VACUOUS.setflags(write=False)
