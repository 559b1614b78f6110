"""The fusion rules as readable, vectorised numpy functions (the reference formulas).

Each takes the fused masses so far ``a`` and one reading's masses ``b``, both ``(..., 3)``
arrays of ``(m_E, m_O, m_U)`` (see :mod:`robosim.evidence.base`), and returns the fused masses.
They are registered by name in :data:`robosim.evidence.base.RULES`; the compiled twins in
:mod:`robosim.evidence.kernels` apply the same formulas (tests check they agree to 1e-12).
"""

from __future__ import annotations

import numpy as np

from robosim.evidence.base import E, O, U, betp_occupied, probability_to_masses, stack_masses

#: The clamp on a sensor's probability of occupancy before it enters the log-odds sum.
LOGODDS_P_MIN, LOGODDS_P_MAX = 0.02, 0.98

#: Bound on a cell's log-odds, |l| <= logit(1 - 1e-6): without it p rounds to exactly 1 after a few
#: dozen readings and the cell can never change again.
LOGODDS_L_MAX = 13.815510557964274

#: The largest committed sensor mass Dempster's rule is fed by the grid (see ``docs/theory.md``):
#: with a cap below 1 the conflict K of two readings can never reach 1.
DEMPSTER_KAPPA_MAX = 0.98

def _split(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return m[..., E], m[..., O], m[..., U]


def dsmh(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """DSm hybrid rule with E ∩ O ≡ ∅: the conflict goes to E ∪ O (identical to Yager here)."""
    ae, ao, au = _split(a)
    be, bo, bu = _split(b)
    me = ae * (be + bu) + au * be
    mo = ao * (bo + bu) + au * bo
    mu = au * bu + ae * bo + ao * be
    return stack_masses(me, mo, mu)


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
    return stack_masses(me, mo, mu)


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """num / den, with 0 where den is 0 (PCR5 drops a fraction whose denominator is zero)."""
    out = np.zeros(np.broadcast_shapes(np.shape(num), np.shape(den)))
    np.divide(num, den, out=out, where=np.broadcast_to(den > 0.0, out.shape))
    return out


def pcr5(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """PCR5 (equal to PCR6 for two sources): each partial conflict aE·bO, aO·bE goes back to E
    and O in proportion to the masses that made it."""
    ae, ao, au = _split(a)
    be, bo, bu = _split(b)
    me = ae * (be + bu) + au * be + _ratio(ae * ae * bo, ae + bo) + _ratio(be * be * ao, be + ao)
    mo = ao * (bo + bu) + au * bo + _ratio(ao * ao * be, ao + be) + _ratio(bo * bo * ae, bo + ae)
    mu = au * bu
    return stack_masses(me, mo, mu)


def _logit(p: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.log(p) - np.log1p(-p)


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


