"""The short-term echo memory against a plain numpy reference, before and after it wraps."""

from __future__ import annotations

import math

import numpy as np

from robosim.sensing.echoes import EchoMemory


def reference_points(history: list[tuple[np.ndarray, np.ndarray]], offsets: np.ndarray,
                     keep: int) -> np.ndarray:
    """The points of the last ``keep`` readings, frame ``i`` in slot ``i % keep`` (the
    memory's ring order): per sonar, ``len(offsets)`` points across its beam at its range,
    NaN without an echo."""
    frames: list[np.ndarray | None] = [None] * keep
    for i, (poses, ranges) in enumerate(history):
        r = np.where(np.isfinite(ranges), ranges, np.nan)[:, None]
        a = poses[:, 2:3] + offsets[None, :]
        pts = np.stack([poses[:, 0:1] + r * np.cos(a), poses[:, 1:2] + r * np.sin(a)], axis=-1)
        frames[i % keep] = pts.reshape(-1, 2)
    return np.concatenate([f for f in frames if f is not None])


def test_push_returns_the_remembered_points_bit_for_bit() -> None:
    rng = np.random.default_rng(40)
    mem = EchoMemory(divergence_rad=math.radians(15.0), duration_s=0.5, dt_s=0.1)
    assert mem.keep == 5
    history = []
    for step in range(13):  # fills, wraps twice
        poses = np.column_stack([rng.uniform(-3, 3, 16), rng.uniform(-3, 3, 16),
                                 rng.uniform(-math.pi, math.pi, 16)])
        ranges = rng.uniform(0.1, 5.0, 16)
        ranges[rng.random(16) < 0.3] = math.inf
        history.append((poses, ranges))
        got = mem.push(poses, ranges)
        want = reference_points(history, mem.offsets, mem.keep)
        assert got.shape == (min(step + 1, mem.keep) * 48, 2)
        np.testing.assert_array_equal(got, want)
        assert np.isnan(got).any() and np.isfinite(got).any()
