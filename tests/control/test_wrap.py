"""``control.wrap``: the compiled remainder of a turn is Python's ``%``, bit for bit."""

from __future__ import annotations

import math

import numpy as np

from robosim._jit import njit
from robosim.control.wrap import TURN_RAD, mod_turn


@njit(cache=False)
def _mod_all(v, out):  # pragma: no cover - numba
    for i in range(v.shape[0]):
        out[i] = mod_turn(v[i])


def test_mod_turn_is_pythons_remainder_bit_for_bit() -> None:
    """On random angles over several turns and at every edge of its cases (0, -0, ±2π, 4π,
    -4π, π, and the floats either side of each), the same float as ``t % (2π)``, sign of
    zero included; NaN stays NaN."""
    rng = np.random.default_rng(0)
    edges = np.array([0.0, -0.0, TURN_RAD, -TURN_RAD, 2 * TURN_RAD, -2 * TURN_RAD, math.pi,
                      -math.pi, 3 * math.pi, 1e-300, -1e-300, 5e-324, -5e-324, 1e6, -1e6])
    base = np.concatenate([rng.uniform(-20.0, 20.0, 20000), edges])
    v = np.concatenate([base, np.nextafter(base, np.inf), np.nextafter(base, -np.inf)])
    got = np.empty_like(v)
    _mod_all(v, got)
    want = np.array([t % TURN_RAD for t in v.tolist()])
    np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))
    out = np.empty(1)
    _mod_all(np.array([np.nan]), out)
    assert math.isnan(out[0])
