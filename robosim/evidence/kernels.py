"""Compiled scalar twins of the fusion rules of :mod:`robosim.evidence`, for the hot loops.

:mod:`robosim.evidence.rules` holds the rules as readable, vectorised numpy functions (the
reference); these numba functions apply the same formulas one cell at a time, in a single pass over
memory, for the grid's beam update and for whole-grid fusion. Tests check they agree to 1e-12.

They are compiled with ``error_model="numpy"``: a division by zero gives inf or NaN instead of
raising, which removes a branch per division and lets LLVM schedule the loops freely (valid
masses never divide by zero; invalid ones are flagged by the validation in the same pass).
"""

from __future__ import annotations

import math

import numpy as np

from robosim._jit import njit
from robosim.evidence.rules import LOGODDS_L_MAX, LOGODDS_P_MAX, LOGODDS_P_MIN

#: Masses below this are flushed to 0 after each fusion (far above the subnormal range, ~2e-308;
#: far below anything that could change a decision).
TINY = 1e-200

#: Rule codes of the compiled rules; a rule registered only in ``evidence.RULES`` has none and
#: runs on the numpy path.
RULE_IDS = {"dsmh": 0, "dempster": 1, "pcr5": 2, "logodds": 3}
_L_MAX = LOGODDS_L_MAX
_P_MIN, _P_MAX = LOGODDS_P_MIN, LOGODDS_P_MAX
# The logistic of -+LOGODDS_L_MAX: the log-odds sum l = logit(pa) + logit(pb), clamped to
# [-L, L], is the Bayes product pa pb / (pa pb + (1 - pa)(1 - pb)) clamped to these, with no
# logarithm (which keeps the loop vectorisable).
_PL_LO = 1.0 / (1.0 + math.exp(_L_MAX))
_PL_HI = 1.0 - _PL_LO


@njit(cache=True, error_model="numpy")
def _frac(num, den):
    return num / den if den > 0.0 else 0.0


@njit(cache=True, error_model="numpy", inline="always")
def fuse(ae, ao, au, be, bo, bu, rule):
    """Fuse (be, bo, bu) into (ae, ao, au) by ``rule`` (a ``RULE_IDS`` code); the result clipped
    to [0, 1] and renormalised, as ``evidence.combine`` does. Inlined where it is called, so a
    caller passing a constant ``rule`` gets a loop without the rule's branches."""
    if rule == 0:  # dsmh
        me = ae * (be + bu) + au * be
        mo = ao * (bo + bu) + au * bo
        mu = au * bu + ae * bo + ao * be
    elif rule == 1:  # dempster
        norm = 1.0 - (ae * bo + ao * be)
        if norm <= 0.0:
            me, mo, mu = 0.0, 0.0, 1.0
        else:
            me = (ae * (be + bu) + au * be) / norm
            mo = (ao * (bo + bu) + au * bo) / norm
            mu = au * bu / norm
    elif rule == 2:  # pcr5
        me = ae * (be + bu) + au * be + _frac(ae * ae * bo, ae + bo) + _frac(be * be * ao, be + ao)
        mo = ao * (bo + bu) + au * bo + _frac(ao * ao * be, ao + be) + _frac(bo * bo * ae, bo + ae)
        mu = au * bu
    else:  # logodds, in probability form: clamping l to +-L is clamping p to [P_LO, P_HI]
        pa = min(max(ao + 0.5 * au, _PL_LO), _PL_HI)
        pb = min(max(bo + 0.5 * bu, _P_MIN), _P_MAX)
        num = pa * pb
        p = min(max(num / (num + (1.0 - pa) * (1.0 - pb)), _PL_LO), _PL_HI)
        me = max(1.0 - 2.0 * p, 0.0)
        mo = max(2.0 * p - 1.0, 0.0)
        mu = 1.0 - me - mo
    # Only the lower clip is needed: with all three >= 0, each divided by their (correctly
    # rounded) sum is <= 1 exactly. It flushes masses below TINY to 0: a cell seen hundreds of
    # times holds masses that shrink geometrically, and subnormal floats cost the CPU ~100x.
    me = me if me >= TINY else 0.0
    mo = mo if mo >= TINY else 0.0
    mu = mu if mu >= TINY else 0.0
    s = me + mo + mu
    return me / s, mo / s, mu / s


@njit(cache=True, inline="always")
def decide(me, mo, mu):
    """The decision code of one cell; the scalar twin of ``evidence.decide``."""
    if mo > me and mo > mu:
        return 1
    if me > mo and me > mu:
        return 0
    return 2


@njit(cache=True, inline="always")
def _valid(e, o, u, atol):
    # Written as one branch-free expression so the loop below stays a straight pass; NaN fails
    # every comparison, so it is invalid too.
    return ((e >= -atol) & (o >= -atol) & (u >= -atol) & (e <= 1.0 + atol) & (o <= 1.0 + atol)
            & (u <= 1.0 + atol) & (abs(e + o + u - 1.0) <= atol))


_OPTS = {"cache": True, "error_model": "numpy", "boundscheck": False}


@njit(**_OPTS)
def combine_cells(a, b, out, rule, atol):
    """Fuse rows of ``b (n, 3)`` into rows of ``a (n, 3)`` into ``out`` by ``rule``, validating
    both in the same pass; returns the number of invalid rows (0: ``out`` is the result).
    The interleaved layout: the compiler cannot vectorise its stride-3 loads."""
    bad = 0
    for k in range(a.shape[0]):
        ae, ao, au = a[k, 0], a[k, 1], a[k, 2]
        be, bo, bu = b[k, 0], b[k, 1], b[k, 2]
        bad += (not _valid(ae, ao, au, atol)) + (not _valid(be, bo, bu, atol))
        out[k, 0], out[k, 1], out[k, 2] = fuse(ae, ao, au, be, bo, bu, rule)
    return bad


@njit(inline="always", **_OPTS)
def _combine_planes(a, b, out, rule, atol):
    """As :func:`combine_cells` for masses stored as planes, ``(3, n)``: the loads are
    contiguous, so with a constant ``rule`` the loop vectorises."""
    bad = 0
    for k in range(a.shape[1]):
        ae, ao, au = a[0, k], a[1, k], a[2, k]
        be, bo, bu = b[0, k], b[1, k], b[2, k]
        bad += (not _valid(ae, ao, au, atol)) + (not _valid(be, bo, bu, atol))
        out[0, k], out[1, k], out[2, k] = fuse(ae, ao, au, be, bo, bu, rule)
    return bad


# One compiled function per rule, the rule a constant in each (a runtime rule keeps its branches
# in the loop, which stops vectorisation: measured 0.26x against 0.60x of a copy for DSmH).
# Written out, not made by a factory: numba's cache would give the closures one entry; and
# not numba.literally(rule), whose dispatch retries every call (measured 25x slower here).
@njit(**_OPTS)
def _planes_dsmh(a, b, out, atol):
    return _combine_planes(a, b, out, 0, atol)


@njit(**_OPTS)
def _planes_dempster(a, b, out, atol):
    return _combine_planes(a, b, out, 1, atol)


@njit(**_OPTS)
def _planes_pcr5(a, b, out, atol):
    return _combine_planes(a, b, out, 2, atol)


@njit(**_OPTS)
def _planes_logodds(a, b, out, atol):
    return _combine_planes(a, b, out, 3, atol)


_PLANES = {"dsmh": _planes_dsmh, "dempster": _planes_dempster, "pcr5": _planes_pcr5,
           "logodds": _planes_logodds}


def combine_into(a: np.ndarray, b: np.ndarray, out: np.ndarray, rule: str, atol: float, *,
                 planes: bool = False) -> int:
    """The compiled path of ``evidence.combine`` for same-shape float64 arrays: C-contiguous
    ``(..., 3)``, or, with ``planes``, ``(3, ...)`` C-contiguous (the three masses as planes).
    Returns the number of invalid rows (0: ``out`` holds the result)."""
    if planes:
        return int(_PLANES[rule](a.reshape(3, -1), b.reshape(3, -1), out.reshape(3, -1), atol))
    return int(combine_cells(a.reshape(-1, 3), b.reshape(-1, 3), out.reshape(-1, 3),
                             RULE_IDS[rule], atol))
