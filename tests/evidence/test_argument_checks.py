"""The evidence API checks its arguments: wrong dtypes, shapes and NaNs raise ValueError
naming the argument."""

from __future__ import annotations

import pytest

from tests.conftest import PAPER

SCENE = PAPER / "07_right_angle_and_z_wall.yaml"
DEEP = PAPER / "10_deep_u_trap.yaml"


def test_api_validates_its_arguments():
    import numpy as np

    from robosim.evidence import EvidenceGrid, combine
    from robosim.evidence.inverse_model import inverse_model

    a = np.tile([0.2, 0.3, 0.5], (10, 1))
    with pytest.raises(ValueError, match="out: expected a float64"):
        combine(a, a, out=np.zeros((10, 3), int))
    with pytest.raises(ValueError, match="out: expected shape"):
        combine(a, a, out=np.zeros((9, 3)))
    with pytest.raises(ValueError, match="max_range_m"):
        inverse_model(np.array([1.0]), 2.0, eps=0.1, cell_size=0.1, max_range_m=float("nan"))
    with pytest.raises(ValueError, match="x_min_m"):
        EvidenceGrid(width_m=4, height_m=4, x_min_m=float("nan"))
    g = EvidenceGrid(width_m=4, height_m=4)
    with pytest.raises(ValueError, match="ranges_m"):
        g.mark_clear(np.zeros(g.shape, bool), np.zeros((1, 3)), np.array([np.nan]))

