"""Compiled scalar twins of the fusion rules of :mod:`robosim.evidence`, for the hot loops.

:mod:`robosim.evidence` holds the rules as readable, vectorised numpy functions (the reference);
these numba functions apply the same formulas one cell at a time, in a single pass over memory,
for the grid's beam update and for whole-grid fusion. Tests check they agree to 1e-12.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import evidence

#: Rule codes of the compiled rules; a rule registered only in ``evidence.RULES`` has none and
#: runs on the numpy path.
RULE_IDS = {"dsmh": 0, "dempster": 1, "pcr5": 2, "logodds": 3}
_L_MAX = evidence.LOGODDS_L_MAX
_P_MIN, _P_MAX = evidence.LOGODDS_P_MIN, evidence.LOGODDS_P_MAX


@njit(cache=True)
def _frac(num, den):
    return num / den if den > 0.0 else 0.0


@njit(cache=True)
def fuse(ae, ao, au, be, bo, bu, rule):
    """Fuse (be, bo, bu) into (ae, ao, au) by ``rule`` (a ``RULE_IDS`` code); the result clipped
    to [0, 1] and renormalised, as ``evidence.combine`` does."""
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
    else:  # logodds
        pa = min(max(ao + 0.5 * au, 0.0), 1.0)
        pb = min(max(bo + 0.5 * bu, _P_MIN), _P_MAX)
        if 0.0 < pa < 1.0:
            la = math.log(pa) - math.log1p(-pa)
        else:
            la = -math.inf if pa <= 0.0 else math.inf
        la = min(max(la, -_L_MAX), _L_MAX)
        lsum = min(max(la + (math.log(pb) - math.log1p(-pb)), -_L_MAX), _L_MAX)
        p = 0.5 * (1.0 + math.tanh(0.5 * lsum))
        me = min(max(1.0 - 2.0 * p, 0.0), 1.0)
        mo = min(max(2.0 * p - 1.0, 0.0), 1.0)
        mu = 1.0 - me - mo
    me, mo, mu = min(max(me, 0.0), 1.0), min(max(mo, 0.0), 1.0), min(max(mu, 0.0), 1.0)
    s = me + mo + mu
    return me / s, mo / s, mu / s


@njit(cache=True)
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


@njit(cache=True)
def combine_cells(a, b, out, rule, atol):
    """Fuse rows of ``b (n, 3)`` into rows of ``a (n, 3)`` into ``out``, validating both in the
    same pass; returns the number of invalid rows (0: ``out`` is the result)."""
    bad = 0
    for k in range(a.shape[0]):
        ae, ao, au = a[k, 0], a[k, 1], a[k, 2]
        be, bo, bu = b[k, 0], b[k, 1], b[k, 2]
        bad += (not _valid(ae, ao, au, atol)) + (not _valid(be, bo, bu, atol))
        out[k, 0], out[k, 1], out[k, 2] = fuse(ae, ao, au, be, bo, bu, rule)
    return bad


def combine_into(a: np.ndarray, b: np.ndarray, out: np.ndarray, rule: str, atol: float) -> int:
    """The compiled path of ``evidence.combine`` for same-shape C-contiguous float64 arrays."""
    return int(combine_cells(a.reshape(-1, 3), b.reshape(-1, 3), out.reshape(-1, 3),
                             RULE_IDS[rule], atol))
