"""robosim.gym: registration, Gymnasium's checker, spaces, rewards, outcomes, seeding, vectors,
rendering, the baseline policy and the BARN environment."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # headless, before pygame is touched
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

gym = pytest.importorskip("gymnasium")  # the `gym` extra, which `test` includes

import robosim.gym  # noqa: E402  (registers the environments)
from robosim import sim  # noqa: E402
from robosim.benchmarks.barn import load_barn  # noqa: E402
from robosim.control.base import Command  # noqa: E402
from robosim.errors import BarnError, UsageError  # noqa: E402
from robosim.evidence.grid import EvidenceGrid  # noqa: E402
from robosim.gym.baseline import GoalSeeker  # noqa: E402
from robosim.gym.patch import egocentric_patch, egocentric_patch_numpy  # noqa: E402
from robosim.world import world_from_dict  # noqa: E402
from tests.conftest import SHARED  # noqa: E402

BARN_NPZ = SHARED / "barn" / "barn_dev_250.npz"
BARN_FOLDER = SHARED / "barn" / "original"
#: Gymnasium's advice on a Box of actions in physical units, not a fault (docs/gym.md).
ADVICE = "symmetric and normalized space"


def room(**over: object) -> dict:
    """A 6 x 4 m room, the goal 4 m ahead of the start."""
    data = {
        "name": "gym room",
        "arena": {"width": 6.0, "height": 4.0},
        "start": {"x": 1.0, "y": 2.0, "heading": 0},
        "goal": {"x": 5.0, "y": 2.0},
        "grid": {"cell_size": 0.4},
        "limits": {"max_time": 30.0},
    }
    data.update(over)
    return data


WALL = [{"points": [[2.5, 0.5], [2.5, 3.5]]}]  # across the way, 1.5 m ahead


def fake_barn(tmp_path, n: int = 3):
    """A BARN npz of ``n`` open fields (side walls only), worlds numbered 10, 11, ..."""
    grids = np.zeros((n, 30, 30), dtype=np.uint8)
    grids[:, [0, 29], :] = 1
    path = tmp_path / "fake_barn.npz"
    np.savez(path, grids=grids, world_ids=np.arange(n, dtype=np.int64) + 10,
             paths=np.array([[15, c] for c in range(30)] * n, dtype=np.int64),
             path_offsets=np.arange(n + 1, dtype=np.int64) * 30)
    return path


def check(env) -> list[str]:
    """Gymnasium's checker on ``env``; the warnings it gave, Gymnasium's advice left out."""
    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    return [str(w.message) for w in caught if ADVICE not in str(w.message)]


def episode(env, actions, *, seed: int):
    """Run ``actions(obs)`` from ``reset(seed)`` to the end: observations, rewards, last info."""
    obs, info = env.reset(seed=seed)
    seen, rewards = [obs], []
    while True:
        obs, r, terminated, truncated, info = env.step(actions(obs))
        seen.append(obs)
        rewards.append(r)
        if terminated or truncated:
            return seen, rewards, info, terminated, truncated


# -- registration ---------------------------------------------------------------------------------

def run_python(code: str) -> str:
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_registration_by_import_only_and_nothing_loaded_until_made() -> None:
    out = run_python(
        "import sys, gymnasium, robosim\n"
        "a = 'robosim/Sonar-v0' in gymnasium.registry\n"
        "import robosim.gym\n"
        "b = all(i in gymnasium.registry for i in robosim.gym.ENV_IDS)\n"
        "heavy = [m for m in ('robosim.gym.env', 'numba', 'pymunk') if m in sys.modules]\n"
        "e = gymnasium.make('robosim/Sonar-v0')\n"
        "print(a, b, heavy, 'robosim.gym.env' in sys.modules)\n")
    assert out == "False True [] True"


def test_module_prefix_registers_without_an_import() -> None:
    out = run_python("import gymnasium\n"
                     "e = gymnasium.make('robosim.gym:robosim/Sonar-v0')\n"
                     "print(type(e.unwrapped).__name__)")
    assert out == "SonarEnv"


def test_registering_again_is_quiet() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        robosim.gym.register_envs()


# -- Gymnasium's checker --------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs", [
    {},
    {"action_type": "discrete"},
    {"grid_obs": True, "patch_cells": 9, "patch_cell_m": 0.25},
])
def test_check_env_sonar(kwargs: dict) -> None:
    env = gym.make("robosim/Sonar-v0", world=room(walls=WALL), **kwargs)
    assert check(env) == []  # every render mode included: "human" under SDL's dummy driver


def test_check_env_barn(tmp_path) -> None:
    env = gym.make("robosim/SonarBARN-v0", barn=fake_barn(tmp_path), grid_obs=True)
    assert check(env) == []


# -- spaces and observations ----------------------------------------------------------------------

def test_observation_at_the_start() -> None:
    # 12 m long: the sonars looking ahead hear no echo.
    env = gym.make("robosim/Sonar-v0", world=room(arena={"width": 12.0, "height": 4.0},
                                                  goal={"x": 1.0, "y": 3.5}))
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space
    assert set(obs) == {"ranges_m", "echo_mask", "goal_xy_m", "speeds"}
    np.testing.assert_allclose(obs["goal_xy_m"], [0.0, 1.5], atol=1e-6)  # to the robot's left
    np.testing.assert_array_equal(obs["speeds"], [0.0, 0.0])
    sim_ = env.unwrapped.sim
    np.testing.assert_array_equal(obs["echo_mask"], np.isfinite(sim_.ranges_m))
    no_echo = obs["echo_mask"] == 0
    assert no_echo.any() and np.all(obs["ranges_m"][no_echo] == env.unwrapped.max_range_m)
    np.testing.assert_allclose(obs["ranges_m"][~no_echo], sim_.ranges_m[~no_echo], rtol=1e-6)
    assert info["goal_distance_m"] == pytest.approx(1.5)


def test_goal_in_the_robots_frame_and_speeds_after_moving() -> None:
    env = gym.make("robosim/Sonar-v0", world=room())
    env.reset(seed=0)
    for _ in range(10):
        obs, *_ = env.step(np.array([0.3, 0.5], dtype=np.float32))
    x, y, th = env.unwrapped.sim.pose
    dx, dy = 5.0 - x, 2.0 - y
    want = [math.cos(th) * dx + math.sin(th) * dy, -math.sin(th) * dx + math.cos(th) * dy]
    np.testing.assert_allclose(obs["goal_xy_m"], want, rtol=1e-5)
    phys = env.unwrapped.sim.physics
    np.testing.assert_allclose(obs["speeds"], [phys.v_mps, phys.omega_radps], rtol=1e-6)
    assert obs["speeds"][0] == pytest.approx(0.3) and obs["speeds"][1] == pytest.approx(0.5)


def test_action_spaces_are_the_drives_limits() -> None:
    env = gym.make("robosim/Sonar-v0", world=room(robot={"max_speed": 0.4, "max_turn_rate": 60}))
    np.testing.assert_allclose(env.action_space.high, [0.4, math.radians(60)], rtol=1e-6)
    np.testing.assert_allclose(env.action_space.low, [-0.4, -math.radians(60)], rtol=1e-6)
    d = gym.make("robosim/Sonar-v0", world=room(), action_type="discrete",
                 discrete_actions=[(0.0, 0.0), (1.0, -0.5)])
    assert d.action_space == gym.spaces.Discrete(2)
    np.testing.assert_allclose(d.unwrapped.discrete_actions_mps_radps,
                               [[0.0, 0.0], [0.5, -math.pi / 4]])
    d.reset(seed=0)
    for _ in range(10):
        obs, *_ = d.step(1)
    assert obs["speeds"][0] == pytest.approx(0.5) and obs["speeds"][1] < 0


# -- the egocentric grid patch --------------------------------------------------------------------

def test_patch_matches_the_numpy_reference() -> None:
    rng = np.random.default_rng(5)
    m = rng.dirichlet([1, 1, 1], size=(10, 14))
    grid = EvidenceGrid.from_masses(m, x_min_m=-1.0, y_min_m=0.5, cell_size_m=0.3)
    for _ in range(20):
        pose = (rng.uniform(-2, 4), rng.uniform(-1, 5), rng.uniform(-4, 4))
        n, cell = int(rng.integers(1, 20)), rng.uniform(0.05, 0.7)
        kw = dict(x_min_m=-1.0, y_min_m=0.5, grid_cell_m=0.3, pose=pose, n_cells=n, cell_m=cell)
        got = egocentric_patch(grid.planes, **kw)
        assert got.shape == (3, n, n) and got.dtype == np.float32
        np.testing.assert_array_equal(got, egocentric_patch_numpy(grid.planes, **kw))


def test_patch_is_egocentric() -> None:
    # One obstacle cell 1 m north of a robot facing north: ahead is the patch's +column.
    m = np.zeros((20, 20, 3))
    m[..., 2] = 1.0
    m[15, 10] = (0.0, 1.0, 0.0)  # the cell centred at (1.05, 1.55) m, cells 0.1 m
    planes = np.ascontiguousarray(np.moveaxis(m, -1, 0))
    patch = egocentric_patch(planes, x_min_m=0.0, y_min_m=0.0, grid_cell_m=0.1,
                             pose=(1.05, 0.55, math.pi / 2), n_cells=41, cell_m=0.1)
    rows, cols = np.nonzero(patch[1])
    assert (rows.tolist(), cols.tolist()) == ([20], [30])  # centre row, 10 cells forward
    # Off the grid (behind the robot, below y = 0) nothing is known: (0, 0, 1).
    np.testing.assert_array_equal(patch[:, 20, 0], [0.0, 0.0, 1.0])


def test_grid_patch_in_the_observation_is_the_simulations_grid() -> None:
    env = gym.make("robosim/Sonar-v0", world=room(walls=WALL), grid_obs=True, patch_cells=16)
    env.reset(seed=1)
    for _ in range(5):
        obs, *_ = env.step(np.array([0.2, 0.0], dtype=np.float32))
    s = env.unwrapped.sim
    want = egocentric_patch_numpy(s.grid.planes, x_min_m=0.0, y_min_m=0.0, grid_cell_m=0.4,
                                  pose=s.pose, n_cells=16, cell_m=0.4)
    np.testing.assert_array_equal(obs["grid_patch"], want)
    assert obs["grid_patch"][1].max() > 0.5  # the wall ahead is seen
    np.testing.assert_allclose(obs["grid_patch"].sum(axis=0), 1.0, atol=1e-6)


# -- rewards, outcomes, info ----------------------------------------------------------------------

def const(v: float, w: float = 0.0):
    a = np.array([v, w], dtype=np.float32)
    return lambda obs: a


def test_the_episode_is_the_run_loops_run() -> None:
    # The environment drives Simulation itself: a constant action gives the run that a
    # constant controller gives in sim.run, step for step, and the same summary.
    env = gym.make("robosim/Sonar-v0", world=room(walls=WALL))
    _, _, info, terminated, _ = episode(env, const(0.4), seed=3)

    class Constant:
        name = "agent"

        def __call__(self, obs):
            return Command(float(np.float32(0.4)), 0.0)  # the action's float32 value

    world = world_from_dict(room(walls=WALL)).with_overrides(seed=info["seed"])
    ref = sim.run(world, controller=Constant())
    np.testing.assert_array_equal(env.unwrapped.sim.trace, ref.trace)
    want = ref.summary()
    assert {k: info[k] for k in want if k != "runtime_ms"} == \
        {k: v for k, v in want.items() if k != "runtime_ms"}
    assert info["outcome"] == "collision" and terminated


def test_collision_terminates_with_its_penalty() -> None:
    env = gym.make("robosim/Sonar-v0", world=room(walls=WALL), w_collision=7.0)
    _, rewards, info, terminated, truncated = episode(env, const(0.4), seed=0)
    assert terminated and not truncated and info["outcome"] == "collision"
    terms = {k: v for k, v in info.items() if k.startswith("reward_")}
    assert info["reward_collision"] == -7.0 and info["reward_goal"] == 0.0 and len(terms) == 4
    assert rewards[-1] == pytest.approx(sum(terms.values()))
    assert info["is_success"] is False and info["collisions"] == 1


def test_goal_terminates_with_its_bonus_and_progress_sums_to_the_distance() -> None:
    env = gym.make("robosim/Sonar-v0", world=room(), w_goal=3.0, w_time_per_s=0.5,
                   w_progress_per_m=2.0)
    _, rewards, info, terminated, truncated = episode(env, const(0.5), seed=0)
    assert terminated and not truncated and info["outcome"] == "goal" and info["is_success"]
    n = info["steps"]
    progress_m = 4.0 - info["goal_distance_m"]
    assert sum(rewards) == pytest.approx(2.0 * progress_m + 3.0 - 0.5 * 0.1 * n)
    assert info["reward_goal"] == 3.0


def test_time_limit_truncates() -> None:
    env = gym.make("robosim/Sonar-v0", world=room(), max_time_s=2.0)
    obs, _, info, terminated, truncated = episode(env, const(0.0, 0.5), seed=0)
    assert truncated and not terminated and info["outcome"] == "timeout"
    assert info["steps"] == 20 and info["sim_time_s"] == pytest.approx(2.0)
    # The last observation is read at the final pose (a truncated episode bootstraps from it).
    assert obs[-1] in env.observation_space


def test_no_progress_truncates_unless_disabled() -> None:
    w = room(limits={"max_time": 30.0, "stall_time": 3.0})
    env = gym.make("robosim/Sonar-v0", world=w)
    _, _, info, terminated, truncated = episode(env, const(0.0), seed=0)
    assert truncated and not terminated and info["outcome"] == "stuck"
    env = gym.make("robosim/Sonar-v0", world=w, stall_time_s=math.inf, max_time_s=5.0)
    _, _, info, _, truncated = episode(env, const(0.0), seed=0)
    assert truncated and info["outcome"] == "timeout"


def test_info_keys() -> None:
    env = gym.make("robosim/Sonar-v0", world=room(walls=WALL))
    _, info = env.reset(seed=0)
    assert set(info) == {"goal_distance_m"}
    _, _, _, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert set(info) == {"goal_distance_m", "reward_progress", "reward_goal", "reward_collision",
                         "reward_time"}
    _, _, last, _, _ = episode(env, const(0.4), seed=0)
    summary_keys = {"world", "outcome", "success", "sim_time_s", "steps", "path_length_m",
                    "collisions", "min_clearance_m", "runtime_ms", "seed", "rule", "controller",
                    "cell_size_m", "kappa", "reason", "collision_events", "wall_collisions",
                    "mover_collisions"}
    assert set(last) == set(info) | summary_keys | {"is_success"}
    assert last["controller"] == "agent"


def test_step_after_the_end_or_before_reset_is_refused() -> None:
    env = robosim.gym.SonarEnv(world=room(walls=WALL))
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(2, dtype=np.float32))
    episode(env, const(0.4), seed=0)
    with pytest.raises(gym.error.ResetNeeded, match="collision"):
        env.step(np.zeros(2, dtype=np.float32))


# -- seeding --------------------------------------------------------------------------------------

def test_same_seed_same_episode_other_seed_other_noise() -> None:
    def run(seed: int):
        env = gym.make("robosim/Sonar-v0", world=room(walls=WALL, sonar={"noise_std": 0.02}),
                       action_type="discrete")
        env.action_space.seed(seed)
        obs, rewards, info, *_ = episode(env, lambda o: env.action_space.sample(), seed=seed)
        info.pop("runtime_ms")
        return obs, rewards, info

    a, b, c = run(11), run(11), run(12)
    assert len(a[0]) == len(b[0]) and a[1] == b[1] and a[2] == b[2]
    for oa, ob in zip(a[0], b[0], strict=True):
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k])
    assert not np.array_equal(a[0][0]["ranges_m"], c[0][0]["ranges_m"])


# -- vectors --------------------------------------------------------------------------------------

def test_async_vector_runs_in_subprocesses() -> None:
    envs = gym.make_vec("robosim/Sonar-v0", num_envs=2, vectorization_mode="async",
                        world=room(walls=WALL), max_time_s=1.0)
    try:
        workers = [p for p in envs.processes if p.is_alive()]
        assert len(workers) == 2 and os.getpid() not in {p.pid for p in workers}
        obs, info = envs.reset(seed=[1, 2])
        assert obs["ranges_m"].shape == (2, 16)
        assert not np.array_equal(obs["ranges_m"][0], obs["ranges_m"][1])  # own noise each
        outcomes = []
        for _ in range(12):  # past the 1 s limit: both episodes end, and reset themselves
            obs, reward, terminated, truncated, info = envs.step(np.zeros((2, 2), np.float32))
            assert obs in envs.observation_space and reward.shape == (2,)
            if truncated.any():
                outcomes += list(info["outcome"][truncated])
        assert outcomes == ["timeout", "timeout"]
    finally:
        envs.close()


# -- rendering ------------------------------------------------------------------------------------

def test_rgb_array_is_the_recordings_drawing() -> None:
    from robosim.viz.renderer import Renderer

    env = gym.make("robosim/Sonar-v0", world=room(walls=WALL), render_mode="rgb_array",
                   render_width_px=300)
    env.reset(seed=0)
    env.step(np.array([0.3, 0.2], dtype=np.float32))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[1:] == (300, 3)
    np.testing.assert_array_equal(frame, Renderer(width_px=300).draw(env.unwrapped.sim))
    assert env.metadata["render_fps"] == pytest.approx(10.0)


def test_frames_for_video_wrappers() -> None:
    # RecordVideo takes render()'s frames (it writes them with moviepy, see the next test).
    from gymnasium.wrappers import RenderCollection

    env = RenderCollection(gym.make("robosim/Sonar-v0", world=room(), render_mode="rgb_array",
                                    render_width_px=200))
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.array([0.3, 0.0], dtype=np.float32))
    frames = env.render()
    assert len(frames) == 4 and len({f.shape for f in frames}) == 1


def test_record_video(tmp_path) -> None:
    pytest.importorskip("moviepy", reason="RecordVideo writes with moviepy (not a dependency)")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("robosim/Sonar-v0", world=room(), render_mode="rgb_array",
                               render_width_px=200, max_time_s=1.0), str(tmp_path / "videos"),
                      episode_trigger=lambda e: True)
    episode(env, const(0.3), seed=0)
    env.close()
    assert list((tmp_path / "videos").glob("*.mp4"))


def test_human_without_a_display_says_so(monkeypatch) -> None:
    for var in ("SDL_VIDEODRIVER", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(var, raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    with pytest.raises(UsageError, match=r"render_mode='human': no display.*rgb_array"):
        gym.make("robosim/Sonar-v0", world=room(), render_mode="human")


def test_human_opens_a_window() -> None:
    # Under SDL's dummy driver (this test's display) the window is invisible but real.
    import pygame

    env = gym.make("robosim/Sonar-v0", world=room(), render_mode="human", render_width_px=200)
    env.unwrapped._window.fps = 1000.0  # no real-time wait in a test
    env.reset(seed=0)
    assert env.step(np.zeros(2, dtype=np.float32))[0] is not None
    assert env.render() is None
    assert pygame.display.get_surface().get_size()[0] == 200
    env.close()
    env.close()


# -- bad input ------------------------------------------------------------------------------------

@pytest.mark.parametrize(("kwargs", "pattern"), [
    ({"render_mode": "ansi"}, "render_mode"),
    ({"action_type": "box"}, "action_type"),
    ({"world": 3}, "world: expected"),
    ({"world": "no/such/world"}, "world file not found"),
    ({"patch_cells": 0}, "patch_cells"),
    ({"patch_cell_m": -0.1}, "patch_cell_m"),
    ({"w_collision": -1.0}, "w_collision"),
    ({"w_time_per_s": math.nan}, "w_time_per_s"),
    ({"max_time_s": 0}, "max_time_s"),
    ({"action_type": "discrete", "discrete_actions": [(0.5, 2.0)]}, r"discrete_actions\[0\]"),
    ({"world": room(start={"x": 4.9, "y": 2.0})}, "within goal_tolerance"),
])
def test_bad_arguments_are_named(kwargs: dict, pattern: str) -> None:
    with pytest.raises(ValueError, match=pattern):
        robosim.gym.SonarEnv(**({"world": room()} | kwargs))


@pytest.mark.parametrize("action", [[math.nan, 0.0], [0.1], "fast", [[0.1, 0.2]]])
def test_bad_continuous_actions_are_named(action: object) -> None:
    env = robosim.gym.SonarEnv(world=room())
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


@pytest.mark.parametrize("action", [15, -1, 2.5, "a"])
def test_bad_discrete_actions_are_named(action: object) -> None:
    env = robosim.gym.SonarEnv(world=room(), action_type="discrete")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action: expected an index in 0\.\.14"):
        env.step(action)


def test_unknown_reset_options_are_named() -> None:
    env = gym.make("robosim/Sonar-v0", world=room())
    with pytest.raises(ValueError, match="options"):
        env.reset(options={"world_id": 3})


# -- the baseline policy --------------------------------------------------------------------------

def test_baseline_reaches_the_goal_of_scene_7() -> None:
    env = gym.make("robosim/Sonar-v0", world="paper/07")
    policy = GoalSeeker.for_env(env)
    _, _, info, terminated, _ = episode(env, policy, seed=0)
    assert terminated and info["outcome"] == "goal" and info["collisions"] == 0, info["reason"]


def test_baseline_avoids_the_wall_a_straight_drive_hits() -> None:
    w = room(walls=[{"points": [[2.5, 1.2], [2.5, 2.8]]}], arena={"width": 6.0, "height": 5.0})
    env = gym.make("robosim/Sonar-v0", world=w)
    assert episode(env, const(0.5), seed=0)[2]["outcome"] == "collision"
    assert episode(env, GoalSeeker.for_env(env), seed=0)[2]["outcome"] == "goal"


# -- BARN -----------------------------------------------------------------------------------------

def test_barn_draws_a_world_per_episode_by_seed(tmp_path) -> None:
    env = gym.make("robosim/SonarBARN-v0", barn=fake_barn(tmp_path, 4), worlds="10-12")
    drawn = {env.reset(seed=s)[1]["world_id"] for s in range(12)}
    assert drawn == {10, 11, 12}  # world 13 is outside worlds=
    assert env.reset(seed=5)[1]["world_id"] == env.reset(seed=5)[1]["world_id"]
    assert env.reset(options={"world_id": 13})[1]["world_id"] == 13
    assert env.unwrapped.sim.name == "BARN world 13"


def test_barn_last_info_has_the_score(tmp_path) -> None:
    env = gym.make("robosim/SonarBARN-v0", barn=fake_barn(tmp_path), max_time_s=2.0)
    _, _, info, _, truncated = episode(env, const(0.5), seed=0)
    assert truncated and info["outcome"] == "timeout"
    assert info["barn_score"] == 0.0 and info["t_opt_s"] == pytest.approx(29 * 0.15 / 0.5,
                                                                            abs=1e-3)


def test_barn_worlds_are_the_benchmarks(tmp_path) -> None:
    from robosim.benchmarks.barn_bench import bench_world_dict

    path = fake_barn(tmp_path)
    env = gym.make("robosim/SonarBARN-v0", barn=path)
    env.reset(options={"world_id": 11})
    world = env.unwrapped.sim.world
    want = world_from_dict(bench_world_dict(load_barn(path), 1, seed=world.seed))
    assert world.model_dump(exclude={"controller"}) == want.model_dump(exclude={"controller"})


@pytest.mark.parametrize(("kwargs", "error", "pattern"), [
    ({"worlds": "9"}, UsageError, "worlds: BARN world 9 is not in the file"),
    ({"worlds": "a-b"}, UsageError, "worlds: 'a-b'"),
    ({"world": "paper/07"}, UsageError, "world: robosim/SonarBARN-v0"),
])
def test_barn_bad_arguments(tmp_path, kwargs: dict, error: type, pattern: str) -> None:
    with pytest.raises(error, match=pattern):
        gym.make("robosim/SonarBARN-v0", barn=fake_barn(tmp_path), **kwargs)


def test_barn_missing_set(tmp_path) -> None:
    with pytest.raises(BarnError, match="nope.npz: no such file"):
        gym.make("robosim/SonarBARN-v0", barn=tmp_path / "nope.npz")
    with pytest.raises(BarnError, match="not in this set"):
        gym.make("robosim/SonarBARN-v0", barn=fake_barn(tmp_path)).reset(
            options={"world_id": 99})


@pytest.mark.skipif(not (BARN_NPZ.is_file() and BARN_FOLDER.is_dir()),
                    reason="needs ../shared/datasets/barn (absent in a fresh clone)")
def test_barn_npz_and_barns_own_folder_give_the_same_episode() -> None:
    def first_steps(barn: object) -> list:
        env = gym.make("robosim/SonarBARN-v0", barn=barn, worlds="1-5")
        obs, _ = env.reset(seed=4, options={"world_id": 3})
        out = [obs["ranges_m"]]
        for _ in range(20):
            out.append(env.step(np.array([0.4, 0.1], dtype=np.float32))[0]["ranges_m"])
        return out

    for a, b in zip(first_steps(BARN_NPZ), first_steps(BARN_FOLDER), strict=True):
        np.testing.assert_array_equal(a, b)
