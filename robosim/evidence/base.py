"""The contract of evidence: belief masses on the frame {E, O}, their decisions, the rule registry.

Masses are arrays of shape ``(..., 3)`` with the columns ``(m_E, m_O, m_U)``, where U = E ∪ O
("unknown"). A fusion rule is a pure function ``(prev, new) -> fused`` of two such arrays (the
cell's fused masses so far and the masses of one new reading); fuse sequentially, oldest first,
since DSmH and PCR5 are not associative. The formulas are those of ``docs/theory.md``.

Rules are registered in :data:`RULES` by name and entry point (``"module:attr"``, imported on
first use); adding one is adding one function and one line (:func:`register_rule` from outside
the package). A registered rule is usable everywhere a rule name is: :func:`~robosim.evidence.
fusion.combine`, the evidence grid, world files and the command line.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from robosim.registry import Registry

E, O, U = 0, 1, 2  # noqa: E741 -- column indices, named as the frame names them

#: Decision codes of :func:`decide`.
EMPTY, OBSTACLE, UNKNOWN = np.int8(0), np.int8(1), np.int8(2)

#: The paper's rule, the default everywhere a rule is chosen (world files, grids, ``combine``).
DEFAULT_RULE = "dsmh"

#: The paper's cell size, metres: the grid's default, and the cell the default goal is centred in.
PAPER_CELL_M = 0.8

Rule = Callable[[np.ndarray, np.ndarray], np.ndarray]

#: The fusion rules by name; the built-in ones have compiled twins (``robosim.evidence.kernels``),
#: a rule registered from outside runs as its numpy function.
RULES: Registry[Rule] = Registry("fusion rule")
RULES.register("dsmh", "robosim.evidence.rules:dsmh", aliases=("yager",))
RULES.register("dempster", "robosim.evidence.rules:dempster")
RULES.register("pcr5", "robosim.evidence.rules:pcr5")
RULES.register("logodds", "robosim.evidence.rules:logodds")


def register_rule(name: str, fn: Rule | str) -> None:
    """Register the fusion rule ``fn`` (a function of ``(prev, new)`` mass arrays, or its
    ``"module:attr"`` entry point) under ``name``; a taken name is refused."""
    RULES.register(name, fn)


def canonical_rule(name: str) -> str:
    """The registry name for ``name`` (aliases resolved); ``ValueError`` if unknown."""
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
