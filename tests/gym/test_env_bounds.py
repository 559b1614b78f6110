"""The Gymnasium environment's arguments and actions checked at their cause: a time limit no
float32 bound holds, a render width beyond the recordings', a dict action, the discrete
action True."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from robosim.errors import UsageError  # noqa: E402
from robosim.gym.env import SonarEnv  # noqa: E402

SMALL = {"name": "s", "arena": {"width": 4, "height": 4}, "start": {"x": 1, "y": 1},
         "goal": {"x": 3, "y": 3}}


def test_huge_time_limit_gives_finite_float32_bounds():
    env = SonarEnv(world=SMALL, max_time_s=1e300)
    box = env.observation_space["goal_xy_m"]
    assert np.isfinite(box.high).all() and box.high.dtype == np.float32


@pytest.mark.parametrize("width", [200_000, 119, True, 480.0, "480"])
def test_render_width_bounded(width):
    with pytest.raises(UsageError, match=r"render_width_px: expected a whole number in "
                                         r"120\.\.4096"):
        SonarEnv(world=SMALL, render_width_px=width)


@pytest.mark.parametrize("action", [{0: 0.1, 1: 0.0}, "ab", True, [True, False], [0.1],
                                    np.zeros((2, 1)), [0.1, "x"]])
def test_continuous_action_must_be_two_numbers(action):
    env = SonarEnv(world=SMALL)
    env.reset(seed=0)
    with pytest.raises(UsageError, match=r"action: expected \(v m/s, omega rad/s\)"):
        env.step(action)


@pytest.mark.parametrize("action", [True, False, np.True_, 2.0, [1], "1", np.array([1]), -1,
                                    15])
def test_discrete_action_must_be_an_index(action):
    env = SonarEnv(world=SMALL, action_type="discrete")
    env.reset(seed=0)
    with pytest.raises(UsageError, match=r"action: expected an index in 0\.\.14"):
        env.step(action)


@pytest.mark.parametrize("action", [3, np.int64(3), np.array(3)])
def test_discrete_indices_taken(action):
    env = SonarEnv(world=SMALL, action_type="discrete")
    env.reset(seed=0)
    env.step(action)
    env.step(env.action_space.sample())
