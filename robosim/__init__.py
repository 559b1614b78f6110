"""robosim: evidential (DSmT) sonar mapping and obstacle avoidance for a simulated Pioneer 2 DX.

The pipeline, one subpackage a stage: :mod:`robosim.sensing` (the sonar ring) ->
:mod:`robosim.evidence` (inverse model, fusion rules, evidence grid) -> :mod:`robosim.control`
(controllers, with :mod:`robosim.paths`' cost-to-go fields) -> :mod:`robosim.sim` (physics and
the run loop) -> :mod:`robosim.viz` (frames and recordings), with :mod:`robosim.world` (world
files and maps) feeding it, :mod:`robosim.experiments` running many runs and
:mod:`robosim.benchmarks` at its edge. ``docs/architecture.md`` draws the house;
``docs/api.md`` lists the public API.

Importing the package does nothing but define names; each name below loads its module (and the
heavy parts, numba and pygame) when first used.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

__all__ = [
    "EvidenceGrid", "RunResult", "Simulation", "World", "__version__", "betp_occupied",
    "combine", "decide", "load_world", "register_rule", "run", "world_from_dict",
]

if TYPE_CHECKING:
    from robosim.evidence import betp_occupied, combine, decide, register_rule
    from robosim.evidence.grid import EvidenceGrid
    from robosim.sim import RunResult, Simulation, run
    from robosim.world import World, load_world, world_from_dict

#: Where each lazily loaded public name lives.
_LAZY = {
    "load_world": "robosim.world", "world_from_dict": "robosim.world", "World": "robosim.world",
    "run": "robosim.sim", "Simulation": "robosim.sim", "RunResult": "robosim.sim",
    "combine": "robosim.evidence", "decide": "robosim.evidence",
    "betp_occupied": "robosim.evidence", "register_rule": "robosim.evidence",
    "EvidenceGrid": "robosim.evidence.grid",
}

#: The distribution's name on the package index (``robosim`` there is another project).
DISTRIBUTION = "robosim-dsmt"


def __getattr__(name: str) -> object:
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version(DISTRIBUTION)
        except PackageNotFoundError:  # a source tree that was never installed
            return "0+unknown"
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'robosim' has no attribute {name!r}")
