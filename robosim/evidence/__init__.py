"""Evidence: belief masses, the fusion rules, the inverse sonar model and the evidence grid.

The data flow of this stage: a reading (a sonar's pose and range) becomes per-cell masses by the
inverse model (:mod:`.inverse_model`); the grid (:mod:`.grid`) fuses them into its cells by a
rule (:mod:`.rules`, compiled twins in :mod:`.kernels`, dispatch in :mod:`.fusion`); the
representation of masses, decisions and the rule registry are the contract (:mod:`.base`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from robosim.evidence.base import (
    EMPTY,
    OBSTACLE,
    RULES,
    UNKNOWN,
    VACUOUS,
    E,
    O,
    Rule,
    RuleSpec,
    U,
    betp_occupied,
    canonical_rule,
    decide,
    plane_masses,
    probability_to_masses,
    register_rule,
    stack_masses,
    validate_masses,
)
from robosim.evidence.fusion import combine
from robosim.evidence.inverse_model import InverseModel, inverse_model, validate_range
from robosim.evidence.rules import (
    DEMPSTER_KAPPA_MAX,
    LOGODDS_L_MAX,
    LOGODDS_P_MAX,
    LOGODDS_P_MIN,
    dempster,
    dsmh,
    logodds,
    pcr5,
)

if TYPE_CHECKING:
    from robosim.evidence.grid import EvidenceGrid

__all__ = [
    "DEMPSTER_KAPPA_MAX", "EMPTY", "LOGODDS_L_MAX", "LOGODDS_P_MAX", "LOGODDS_P_MIN", "OBSTACLE",
    "RULES", "UNKNOWN", "VACUOUS", "E", "EvidenceGrid", "InverseModel", "O", "Rule", "RuleSpec",
    "U",
    "betp_occupied", "canonical_rule", "combine", "decide", "dempster", "dsmh",
    "inverse_model", "logodds", "pcr5", "plane_masses", "probability_to_masses",
    "register_rule", "stack_masses", "validate_masses", "validate_range",
]


def __getattr__(name: str) -> object:
    # The grid loads numba; the rest of this stage does not need it.
    if name == "EvidenceGrid":
        from robosim.evidence.grid import EvidenceGrid

        return EvidenceGrid
    raise AttributeError(f"module 'robosim.evidence' has no attribute {name!r}")
