"""Gymnasium environments of robosim: the sonar Pioneer and its evidence grid, for learning
controllers (``docs/gym.md``).

    import gymnasium as gym
    import robosim.gym  # registers robosim/Sonar-v0 and robosim/SonarBARN-v0

    env = gym.make("robosim/Sonar-v0", world="paper/07")

or, without the import, ``gym.make("robosim.gym:robosim/Sonar-v0")`` (Gymnasium imports the
module before the ``:``). Gymnasium 1.x loads no plugins by itself (it dropped the
``gymnasium.envs`` entry-point group at 1.0), so this module registers, and ``import robosim``
never does. Registering is by entry-point string: the environments' modules (numba, pymunk)
load when an environment is first made.

Needs the ``gym`` extra: ``pip install 'robosim-dsmt[gym]'``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

try:
    import gymnasium
except ImportError as exc:  # the optional extra
    raise ImportError("robosim.gym needs Gymnasium: pip install 'robosim-dsmt[gym]'") from exc

if TYPE_CHECKING:
    from robosim.gym.baseline import GoalSeeker
    from robosim.gym.env import SonarBarnEnv, SonarEnv

__all__ = ["ENV_IDS", "GoalSeeker", "SonarBarnEnv", "SonarEnv", "register_envs"]

#: The environments' ids and their entry points.
ENV_IDS: dict[str, str] = {
    "robosim/Sonar-v0": "robosim.gym.env:SonarEnv",
    "robosim/SonarBARN-v0": "robosim.gym.env:SonarBarnEnv",
}

_LAZY = {"SonarEnv": "robosim.gym.env", "SonarBarnEnv": "robosim.gym.env",
         "GoalSeeker": "robosim.gym.baseline"}


def register_envs() -> None:
    """Register the environments with Gymnasium (again: nothing, and no warning)."""
    for env_id, entry_point in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            # No max_episode_steps: the run's own time limit truncates, in simulated seconds.
            gymnasium.register(id=env_id, entry_point=entry_point)


register_envs()


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'robosim.gym' has no attribute {name!r}")
