"""Train Stable-Baselines3's PPO for a few thousand steps on one scene of robosim/Sonar-v0, then
drive a few evaluation episodes beside the heuristic baseline (robosim.gym.GoalSeeker).

Stable-Baselines3 (and with it PyTorch, a large download) is not a dependency of robosim:

    pip install 'robosim-dsmt[rl]'        # gymnasium + stable-baselines3 (+ torch)
    python examples/gym_ppo.py [--steps 4096] [--world paper/03] [--save ppo_sonar.zip]

Without Stable-Baselines3 the script still runs the baseline's episodes, then says how to
install it. A few thousand steps are a smoke test of the pipeline, not a trained navigator:
expect the policy to reach the goal rarely, if at all, where the baseline does.
"""

from __future__ import annotations

import argparse
import sys

import gymnasium as gym
from gymnasium.wrappers import RescaleAction

import robosim.gym  # noqa: F401  (registers robosim/Sonar-v0)
from robosim.gym import GoalSeeker


def make_env(world: str, max_time_s: float) -> gym.Env:
    """The environment as PPO wants it: actions scaled to [-1, 1] (Gymnasium's checker and
    Stable-Baselines3 advise a normalised Box; the environment's own is in m/s and rad/s)."""
    env = gym.make("robosim/Sonar-v0", world=world, max_time_s=max_time_s)
    return RescaleAction(env, min_action=-1.0, max_action=1.0)


def run_episodes(env: gym.Env, act, *, episodes: int, seed: int) -> list[dict]:
    """Drive ``episodes`` episodes with ``act(obs) -> action``; their last infos."""
    out = []
    for k in range(episodes):
        obs, info = env.reset(seed=seed + k)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(act(obs))
            done = terminated or truncated
        out.append(info)
    return out


def report(label: str, infos: list[dict]) -> None:
    for info in infos:
        print(f"{label:<9} {info['outcome']:<9} {info['sim_time_s']:>6.1f} s  "
              f"{info['path_length_m']:>5.1f} m  seed {info['seed']}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4096, help="PPO training steps (default 4096)")
    ap.add_argument("--world", default="paper/03", help="a world file or bundled scene")
    ap.add_argument("--max-time", type=float, default=120.0, metavar="S",
                    help="episode time limit, simulated seconds (default 120)")
    ap.add_argument("--episodes", type=int, default=3, help="evaluation episodes (default 3)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--save", default="ppo_sonar.zip", help="where to save the trained policy")
    a = ap.parse_args()

    # The baseline drives the unscaled environment: it speaks m/s and rad/s.
    plain = gym.make("robosim/Sonar-v0", world=a.world, max_time_s=a.max_time)
    seeker = GoalSeeker.for_env(plain)
    report("baseline", run_episodes(plain, seeker, episodes=a.episodes, seed=1000 + a.seed))

    try:
        from stable_baselines3 import PPO
        from stable_baselines3.common.env_util import make_vec_env
    except ImportError:
        print("Stable-Baselines3 is not installed: pip install 'robosim-dsmt[rl]' "
              "(it brings PyTorch), then run this again to train PPO.", file=sys.stderr)
        return 2

    # Two environments stepped in turn; the Dict observation takes the multi-input policy.
    venv = make_vec_env(lambda: make_env(a.world, a.max_time), n_envs=2, seed=a.seed)
    model = PPO("MultiInputPolicy", venv, n_steps=512, batch_size=128, seed=a.seed, verbose=1)
    model.learn(total_timesteps=a.steps)
    model.save(a.save)
    print(f"saved {a.save}")

    env = make_env(a.world, a.max_time)
    report("ppo", run_episodes(env, lambda obs: model.predict(obs, deterministic=True)[0],
                               episodes=a.episodes, seed=1000 + a.seed))
    return 0


if __name__ == "__main__":
    sys.exit(main())
