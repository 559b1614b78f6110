"""``wrap``: an angle's remainder of a turn, compiled, as Python's ``%`` gives it but cheaper.

``t % (2π)`` in Python (and in numba, which follows it) is an ``fmod`` and a correction; on the
angles the classic controllers' kernels reduce (within a turn or two of ``[0, 2π)``) one
comparison and at most one addition give the same float, bit for bit (see :func:`mod_turn`).
``tests/control/test_wrap.py`` holds it to Python's ``%``, its plain twin.
"""

from __future__ import annotations

import math

from robosim._jit import njit

__all__ = ["TURN_RAD", "mod_turn"]

#: A full turn (rad), the float ``2.0 * math.pi``.
TURN_RAD = 2.0 * math.pi


@njit(cache=True, error_model="numpy", inline="always")
def mod_turn(t):  # pragma: no cover - numba
    """``t % TURN_RAD`` (rad, in ``[0, 2π)``), the float Python's ``%`` gives. Why it is the
    same: on ``(0, 2π)`` ``fmod`` returns ``t``; on ``[-2π, 0)`` it returns ``t`` and the sign
    correction adds the turn (``t + 2π``, rounded as here); on ``[2π, 4π)`` it returns ``t - 2π``,
    which the subtraction gives exactly (Sterbenz: ``2π <= t <= 4π``), and a zero result is +0.0
    in Python's rule as here. Other angles (a zero, NaN) take ``%`` itself."""
    if 0.0 < t < TURN_RAD:
        return t
    if -TURN_RAD <= t < 0.0:
        return t + TURN_RAD
    if TURN_RAD <= t < 2.0 * TURN_RAD:
        return t - TURN_RAD
    return t % TURN_RAD
