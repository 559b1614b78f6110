"""Belief masses on the frame {E, O}: fusion rules, decisions, pignistic probability.

Masses are arrays of shape ``(..., 3)`` with the columns ``(m_E, m_O, m_U)``, where U = E ∪ O
("unknown"). Every rule here takes the cell's fused masses so far (``prev``) and the masses from
one new reading (``new``) and returns the fused masses; fuse sequentially, oldest first, since
DSmH and PCR5 are not associative. The formulas are those of ``docs/theory.md``.

Rules are a small registry, :data:`RULES`: adding one is adding one function of ``(a, b)``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

E, O, U = 0, 1, 2  # noqa: E741 -- column indices, named as the frame names them

#: Decision codes of :func:`decide`.
EMPTY, OBSTACLE, UNKNOWN = np.int8(0), np.int8(1), np.int8(2)

#: The clamp on a sensor's probability of occupancy before it enters the log-odds sum.
LOGODDS_P_MIN, LOGODDS_P_MAX = 0.02, 0.98

#: Bound on a cell's log-odds, |l| <= logit(1 - 1e-6): without it p rounds to exactly 1 after a few
#: dozen readings and the cell can never change again.
LOGODDS_L_MAX = 13.815510557964274

#: The largest committed sensor mass Dempster's rule is fed by the grid (see ``docs/theory.md``):
#: with a cap below 1 the conflict K of two readings can never reach 1.
DEMPSTER_KAPPA_MAX = 0.98

Rule = Callable[[np.ndarray, np.ndarray], np.ndarray]
RULES: dict[str, Rule] = {}
RULE_ALIASES = {"yager": "dsmh"}


def rule(name: str) -> Callable[[Rule], Rule]:
    """Register a fusion rule under ``name``."""

    def register(fn: Rule) -> Rule:
        RULES[name] = fn
        return fn

    return register


def canonical_rule(name: str) -> str:
    """The registry name for ``name`` (aliases resolved); ``ValueError`` if unknown."""
    key = RULE_ALIASES.get(name, name)
    if key not in RULES:
        known = ", ".join(sorted([*RULES, *RULE_ALIASES]))
        raise ValueError(f"unknown fusion rule {name!r}; expected one of: {known}")
    return key


def _split(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return m[..., E], m[..., O], m[..., U]


def _stack(me: np.ndarray, mo: np.ndarray, mu: np.ndarray) -> np.ndarray:
    return np.stack(np.broadcast_arrays(me, mo, mu), axis=-1)


@rule("dsmh")
def dsmh(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """DSm hybrid rule with E ∩ O ≡ ∅: the conflict goes to E ∪ O (identical to Yager here)."""
    ae, ao, au = _split(a)
    be, bo, bu = _split(b)
    me = ae * (be + bu) + au * be
    mo = ao * (bo + bu) + au * bo
    mu = au * bu + ae * bo + ao * be
    return _stack(me, mo, mu)


@rule("dempster")
def dempster(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dempster's normalised rule. Where the conflict is total (K = 1) the rule is undefined;
    there the result is the vacuous mass (0, 0, 1): the two sources cancel into ignorance."""
    ae, ao, au = _split(a)
    be, bo, bu = _split(b)
    k = ae * bo + ao * be
    norm = 1.0 - k
    total = norm <= 0.0
    safe = np.where(total, 1.0, norm)
    me = np.where(total, 0.0, (ae * (be + bu) + au * be) / safe)
    mo = np.where(total, 0.0, (ao * (bo + bu) + au * bo) / safe)
    mu = np.where(total, 1.0, au * bu / safe)
    return _stack(me, mo, mu)


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """num / den, with 0 where den is 0 (PCR5 drops a fraction whose denominator is zero)."""
    out = np.zeros(np.broadcast_shapes(np.shape(num), np.shape(den)))
    np.divide(num, den, out=out, where=np.broadcast_to(den > 0.0, out.shape))
    return out


@rule("pcr5")
def pcr5(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """PCR5 (equal to PCR6 for two sources): each partial conflict aE·bO, aO·bE goes back to E
    and O in proportion to the masses that made it."""
    ae, ao, au = _split(a)
    be, bo, bu = _split(b)
    me = ae * (be + bu) + au * be + _ratio(ae * ae * bo, ae + bo) + _ratio(be * be * ao, be + ao)
    mo = ao * (bo + bu) + au * bo + _ratio(ao * ao * be, ao + be) + _ratio(bo * bo * ae, bo + ae)
    mu = au * bu
    return _stack(me, mo, mu)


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
    return _stack(me, mo, 1.0 - me - mo)


def _logit(p: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(p) - np.log1p(-p)


@rule("logodds")
def logodds(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Bayesian log-odds (Moravec-Elfes): l = logit(BetP(a)) + logit(clamp(BetP(b), .02, .98)),
    returned as the triple of :func:`probability_to_masses`. The new reading is clamped so that one
    reading can never make a cell certain, and the sum is bounded by ``LOGODDS_L_MAX`` so that a
    cell never becomes so certain that it cannot change."""
    pa = np.clip(betp_occupied(a), 0.0, 1.0)
    pb = np.clip(betp_occupied(b), LOGODDS_P_MIN, LOGODDS_P_MAX)
    la = np.clip(_logit(pa), -LOGODDS_L_MAX, LOGODDS_L_MAX)
    lsum = np.clip(la + _logit(pb), -LOGODDS_L_MAX, LOGODDS_L_MAX)
    p = 0.5 * (1.0 + np.tanh(0.5 * lsum))  # the logistic function, stable for large |l|
    return probability_to_masses(p)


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


def _planes(m: np.ndarray) -> np.ndarray | None:
    """The ``(3, ...)`` block behind a plane-stored ``(..., 3)`` array, else None."""
    block = np.moveaxis(m, -1, 0)
    return block if block.flags.c_contiguous else None


def combine(prev: np.ndarray, new: np.ndarray, rule: str = "dsmh", *,
            out: np.ndarray | None = None) -> np.ndarray:
    """Fuse ``new`` into ``prev`` (both ``(..., 3)``, broadcastable) by ``rule``:
    ``dsmh`` (alias ``yager``), ``dempster``, ``pcr5`` or ``logodds``. Both are validated
    (``ValueError`` naming which is bad). ``out``, if given, receives the result.

    Same-shape float64 arrays take a compiled single pass (``robosim.kernels``: the same
    formulas, validation included), the faster when all of them (``out`` too) are stored as
    planes (:func:`plane_masses`); other inputs, and rules registered only here, the numpy
    functions of this module. A new ``out`` is stored as planes when both inputs are."""
    key = canonical_rule(rule)
    a = np.asarray(prev, dtype=np.float64)
    b = np.asarray(new, dtype=np.float64)
    if a.ndim >= 1 and a.shape == b.shape and a.shape[-1] == 3 and a.size >= 3 * 64:
        from . import kernels  # lazily: numba compiles on first use only

        compiled = key in kernels.RULE_IDS
        same_out = out is None or (out.shape == a.shape and out.dtype == np.float64)
        pa, pb = _planes(a), _planes(b)
        po = None if out is None else _planes(out)
        bad = None
        if compiled and same_out and pa is not None and pb is not None and (
                out is None or po is not None):
            if out is None:
                out = plane_masses(a.shape[:-1])
                po = _planes(out)
            bad = kernels.combine_into(pa, pb, po, key, 1e-9, planes=True)
        elif compiled and same_out and a.flags.c_contiguous and b.flags.c_contiguous and (
                out is None or out.flags.c_contiguous):
            if out is None:
                out = np.empty_like(a)
            bad = kernels.combine_into(a, b, out, key, 1e-9)
        if bad is not None:
            if bad:  # let the numpy validation name the problem
                validate_masses(a, name="prev")
                validate_masses(b, name="new")
            return out
    a = validate_masses(a, name="prev")
    b = validate_masses(b, name="new")
    res = RULES[key](a, b)
    # Rounding can leave a sum 1 ± 1 ulp or a mass at -0.0: renormalise so the invariant is exact
    # enough (1e-12) for any number of sequential fusions.
    np.clip(res, 0.0, 1.0, out=res)
    res /= res.sum(axis=-1, keepdims=True)
    if out is not None:
        out[...] = res
        return out
    return res


def decide(m: np.ndarray) -> np.ndarray:
    """The paper's three states as int8 codes: OBSTACLE where m_O > max(m_E, m_U), EMPTY where
    m_E > max(m_O, m_U), UNKNOWN otherwise (ties go to unknown)."""
    m = np.asarray(m)
    me, mo, mu = m[..., E], m[..., O], m[..., U]
    out = np.full(m.shape[:-1], UNKNOWN, dtype=np.int8)
    out[(mo > me) & (mo > mu)] = OBSTACLE
    out[(me > mo) & (me > mu)] = EMPTY
    return out


VACUOUS = np.array([0.0, 0.0, 1.0])
VACUOUS.setflags(write=False)
