"""The inverse sonar model: what one range reading says about a cell (paper eqs 4-8, corrected).

A sonar at the origin of its beam measures range ``r``; a cell whose centre lies at distance ``d``
from the sonar, inside the beam, receives the masses below (``docs/theory.md`` derives them):

- ``d < r - eps``: the empty zone, ``m_E = kappa * (1 - (d / (r - eps))**2)``;
- ``|d - r| <= eps``: the occupied band, ``m_O = kappa * (1 - ((d - r) / eps)**2)``;
- ``d > r + eps``: the cell (half side ``h = cell_size / 2``) may still reach into the band:
  with ``s = d - h``, ``m_O = kappa`` if ``s < r - eps``,
  ``kappa * (1 - ((s - (r - eps)) / (2 eps))**2)`` if ``s`` lies in the band, nothing beyond.

A reading with no echo (``inf``, or ``r >= max_range_m``) only empties the cells up to
``max_range_m - eps``: it never places an occupied band.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from robosim import pioneer

VARIANTS = ("corrected", "literal")

#: Treatments of a reading with no echo: ``paper`` empties the beam out to max range - eps as
#: the paper does; ``discount`` does the same with its committed mass scaled by
#: ``no_echo_discount``; ``ignore`` fuses nothing. A specular miss and a lost reading both read
#: ``inf``: the model cannot tell them apart, so the treatment applies to both.
NO_ECHO_MODES = ("paper", "discount", "ignore")

#: The literal variant's printed constants (paper eqs 6-7), metres.
LITERAL_HALF_CELL_M = 0.50
LITERAL_QUARTER_M = 0.25


def validate_range(r: float | np.ndarray, *, name: str = "range") -> np.ndarray:
    """Reject readings that no sonar can report: NaN, zero or negative (a driver bug must be loud,
    not mapped). ``+inf`` is the "no echo" value and is accepted."""
    arr = np.asarray(r, dtype=np.float64)
    if np.any(np.isnan(arr)):
        raise ValueError(f"{name}: a sonar reading is NaN; use inf for 'no echo'")
    if np.any(arr <= 0.0):
        bad = float(arr[arr <= 0.0].flat[0])
        raise ValueError(
            f"{name}: a sonar reading must be > 0 m (got {bad}); use inf for 'no echo'"
        )
    return arr


def inverse_model(
    d: np.ndarray,
    r: float | np.ndarray,
    *,
    eps: float,
    cell_size: float,
    kappa: float = 1.0,
    variant: str = "corrected",
    max_range_m: float | None = None,
    no_echo_scale: float = 1.0,
) -> np.ndarray:
    """Masses ``(..., 3)`` = (m_E, m_O, m_U) for cells at distance ``d`` (metres, from the sonar
    to the cell centre) given the measured range ``r`` (metres; ``inf`` = no echo).

    ``eps`` is the range error (m), ``cell_size`` the cell side (m; the model's h is half of it),
    ``kappa`` in (0, 1] caps the committed mass, ``variant`` is ``"corrected"`` or ``"literal"``
    (the printed constants 50 cm and 25 cm, masses clamped to [0, 1]). A reading at or beyond
    ``max_range_m`` (or ``inf``) counts as no echo; ``inf`` needs ``max_range_m``. The masses
    of a reading with no echo are scaled by ``no_echo_scale`` in [0, 1] (the no-echo treatment,
    :data:`NO_ECHO_MODES`; 1 is the paper's).
    """
    if variant not in VARIANTS:
        raise ValueError(f"variant: expected one of {VARIANTS}, got {variant!r}")
    if not (eps > 0.0 and math.isfinite(eps)):
        raise ValueError(f"eps: the range error must be a finite number > 0 m, got {eps}")
    if not (cell_size > 0.0 and math.isfinite(cell_size)):
        raise ValueError(f"cell_size: must be a finite number > 0 m, got {cell_size}")
    if not (0.0 < kappa <= 1.0):
        raise ValueError(f"kappa: the mass cap must lie in (0, 1], got {kappa}")
    if max_range_m is not None and not (max_range_m > 0.0 and not math.isnan(max_range_m)):
        raise ValueError(f"max_range_m: must be a number > 0 m (or None), got {max_range_m}")
    d = np.asarray(d, dtype=np.float64)
    if np.any(~np.isfinite(d)) or np.any(d < 0.0):
        raise ValueError("d: distances to cells must be finite and >= 0 m")
    r = validate_range(r)
    if max_range_m is None:
        if np.any(np.isinf(r)):
            raise ValueError("r: a reading of inf (no echo) needs max_range_m")
        no_echo = np.zeros(r.shape, dtype=bool)
    else:
        no_echo = r >= max_range_m
    d, r, no_echo = np.broadcast_arrays(d, r, no_echo)
    me = np.zeros(d.shape)
    mo = np.zeros(d.shape)

    # No echo: only the empty zone, up to max_range - eps.
    if np.any(no_echo):
        lo_free = (max_range_m or 0.0) - eps
        if lo_free > 0.0:
            sel = no_echo & (d < lo_free)
            me[sel] = (1.0 - (d[sel] / lo_free) ** 2) * no_echo_scale

    echo = ~no_echo
    re = np.where(echo, r, 1.0)  # placeholder where no echo, masked out below
    lo, hi = re - eps, re + eps
    empty = echo & (d < lo) & (lo > 0.0)
    band = echo & (d >= lo) & (d <= hi)
    beyond = echo & (d > hi)
    me[empty] = 1.0 - (d[empty] / lo[empty]) ** 2
    if variant == "corrected":
        mo[band] = np.maximum(0.0, 1.0 - ((d[band] - re[band]) / eps) ** 2)
        s = d - cell_size / 2.0
        full = beyond & (s < lo)
        part = beyond & (s >= lo) & (s <= hi)
        mo[full] = 1.0
        mo[part] = 1.0 - ((s[part] - lo[part]) / (2.0 * eps)) ** 2
    else:  # the printed constants, clamped: eq 7 goes negative whenever eps < 25 cm
        mo[band] = 1.0 - ((d[band] - re[band]) / eps) ** 2
        s = d - LITERAL_HALF_CELL_M
        full = beyond & (s < lo)
        part = beyond & (s >= lo) & (s <= hi)
        mo[full] = 1.0
        mo[part] = 1.0 - ((d[part] - LITERAL_QUARTER_M - lo[part]) / eps) ** 2
    me = kappa * np.clip(me, 0.0, 1.0)
    mo = kappa * np.clip(mo, 0.0, 1.0)
    return np.stack([me, mo, 1.0 - me - mo], axis=-1)


@dataclass(frozen=True)
class InverseModel:
    """Parameters of the inverse sonar model used by an evidence grid.

    ``eps_m``: range error; ``divergence_rad``: full beam angle psi; ``max_range_m``: readings at or
    beyond it are "no echo"; ``kappa``: mass cap; ``angular_weighting``: Elfes' factor
    ``1 - (2 theta / psi)**2`` on the committed mass, theta the bearing off the beam axis;
    ``no_echo``: the treatment of a reading with no echo (:data:`NO_ECHO_MODES`), with
    ``no_echo_discount`` in [0, 1] the factor on its committed mass under ``discount``.
    """

    eps_m: float = 0.2
    divergence_rad: float = math.radians(pioneer.SONAR_DIVERGENCE_DEG)
    max_range_m: float = pioneer.SONAR_MAX_RANGE_M
    kappa: float = 1.0
    variant: str = "corrected"
    angular_weighting: bool = False
    no_echo: str = "paper"
    no_echo_discount: float = 0.5

    @property
    def no_echo_scale(self) -> float:
        """The factor on the committed mass of a reading with no echo: 1 (paper), the discount,
        or 0 (ignore)."""
        return {"paper": 1.0, "discount": float(self.no_echo_discount), "ignore": 0.0}[
            self.no_echo]

    def __post_init__(self) -> None:
        if self.variant not in VARIANTS:
            raise ValueError(f"variant: expected one of {VARIANTS}, got {self.variant!r}")
        if not (self.eps_m > 0.0 and math.isfinite(self.eps_m)):
            raise ValueError(f"eps_m: must be a finite number > 0, got {self.eps_m}")
        if not (0.0 < self.divergence_rad < math.pi):
            raise ValueError(f"divergence_rad: must lie in (0, pi), got {self.divergence_rad}")
        if not (self.max_range_m > self.eps_m and math.isfinite(self.max_range_m)):
            raise ValueError(f"max_range_m: must be finite and > eps_m, got {self.max_range_m}")
        if not (0.0 < self.kappa <= 1.0):
            raise ValueError(f"kappa: must lie in (0, 1], got {self.kappa}")
        if self.no_echo not in NO_ECHO_MODES:
            raise ValueError(f"no_echo: expected one of {NO_ECHO_MODES}, got {self.no_echo!r}")
        if not (0.0 <= self.no_echo_discount <= 1.0):
            raise ValueError(f"no_echo_discount: must lie in [0, 1], got {self.no_echo_discount}")
