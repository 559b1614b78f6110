"""Short-term sensor memory: world points of the echoes of the last few seconds."""

from __future__ import annotations

import math

import numpy as np

from robosim._jit import njit


@njit(cache=True)
def _echo_points(sonar_poses, ranges, offsets, frame):
    """Into ``frame (n * k, 2)``: for each sonar, ``k`` points across its beam (``offsets``,
    radians off the axis) at its range; NaN where it had no echo."""
    k = offsets.shape[0]
    for i in range(ranges.shape[0]):
        r = ranges[i] if math.isfinite(ranges[i]) else math.nan
        for j in range(k):
            a = sonar_poses[i, 2] + offsets[j]
            frame[i * k + j, 0] = sonar_poses[i, 0] + r * math.cos(a)
            frame[i * k + j, 1] = sonar_poses[i, 1] + r * math.sin(a)


class EchoMemory:
    """World points of recent sonar echoes: for each echo, points across the beam at the
    measured range, kept for ``duration_s``. The robot's pose is known (simulated odometry)."""

    def __init__(self, *, divergence_rad: float, duration_s: float = 3.0, dt_s: float = 0.1,
                 points_per_echo: int = 3) -> None:
        self.offsets = np.linspace(-0.5, 0.5, points_per_echo) * divergence_rad
        self.keep = max(1, round(duration_s / dt_s))
        self._buf: np.ndarray | None = None  # (keep, sonars * points_per_echo, 2), NaN = none
        self._slots: list[np.ndarray] = []  # the buffer's frames, as views made once
        self._all: np.ndarray | None = None  # the whole buffer as (k, 2), once it is full
        self._next = 0

    def push(self, sonar_poses: np.ndarray, ranges_m: np.ndarray) -> np.ndarray:
        """Add one ring's echoes; returns the remembered points ``(k, 2)`` (a view, valid until
        the next push; rows of NaN where a sonar had no echo, which no distance test passes)."""
        if self._buf is None:
            per = len(ranges_m) * len(self.offsets)
            self._buf = np.full((self.keep, per, 2), np.nan)
            # Views made once (each slice costs about what the kernel does): the frames, and
            # the whole buffer, what every push returns once the memory is full.
            self._slots = list(self._buf)
            self._all = self._buf.reshape(-1, 2)
        _echo_points(np.asarray(sonar_poses, dtype=np.float64),
                     np.asarray(ranges_m, dtype=np.float64), self.offsets,
                     self._slots[self._next % self.keep])
        self._next += 1
        if self._next >= self.keep:
            return self._all
        return self._buf[: self._next].reshape(-1, 2)
