"""Control: from what the robot knows (its evidence grid, its last ring) to a (v, omega) command.

The contract and the registry are in :mod:`.base`; the local steering the controllers share in
:mod:`.steering`; the paper's ``reactive`` controller in :mod:`.reactive`; the ``planner``, which
follows a cost-to-go field (:mod:`robosim.paths`) over the grid, in :mod:`.planner`. Controllers are
imported when first made, by name.
"""

from __future__ import annotations

from robosim.control.base import (
    CONTROLLERS,
    Command,
    Controller,
    ControllerFactory,
    Observation,
    check_params,
    default_cell_size_m,
    make,
    params_class,
    register,
)

__all__ = [
    "CONTROLLERS", "Command", "Controller", "ControllerFactory", "Observation", "check_params",
    "default_cell_size_m", "make", "params_class", "register",
]
