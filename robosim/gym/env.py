"""The Gymnasium environments: the sonar Pioneer in a world, driven by an agent's (v, omega).

Each step drives the run loop itself, :class:`~robosim.sim.simulation.Simulation`: the agent's
command goes to ``Simulation.step_with`` where a controller's would, and
``Simulation.observe`` senses, fuses and checks the goal and the time limit as in every run, so
an episode is a run of ``robosim run`` with the agent as its controller (the same outcomes,
the same summary). Spaces, rewards and keys: ``docs/gym.md``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from robosim import pioneer
from robosim.benchmarks.barn import BarnSet, barn_score
from robosim.control.base import Command, Observation
from robosim.errors import UsageError
from robosim.gym.patch import egocentric_patch
from robosim.sim.base import COLLISION, GOAL, STUCK, TIMEOUT
from robosim.sim.simulation import Simulation
from robosim.world import World, load_world, world_from_dict

__all__ = ["DEFAULT_DISCRETE_ACTIONS", "DEFAULT_WORLD", "SonarBarnEnv", "SonarEnv"]

#: The scene ``robosim/Sonar-v0`` drives by default: the paper's scene 7.
DEFAULT_WORLD = "paper/07"
#: The discrete actions, as fractions of the top speed and of the top turn rate: no, half and
#: full speed, each with a hard or half turn either way or none (15 actions).
DEFAULT_DISCRETE_ACTIONS: tuple[tuple[float, float], ...] = tuple(
    (v, w) for v in (0.0, 0.5, 1.0) for w in (-1.0, -0.5, 0.0, 0.5, 1.0)
)
N_SONARS = len(pioneer.SONAR_POSES)
_SEED_BOUND = 2**31 - 1  # episode seeds drawn in [0, this): any world seed the schema takes


class _Agent:
    """The controller slot of a Simulation that the environment drives: the agent's commands
    arrive through ``step_with``, so this is never called (``name`` goes into the summary)."""

    name = "agent"

    def __call__(self, obs: Observation) -> Command:
        raise RuntimeError("the environment's Simulation takes its commands from step()")


_AGENT = _Agent()


#: The largest observation bound: the largest float32 below its maximum's rounding.
_FLOAT32_BOUND = float(np.finfo(np.float32).max) / 2


def _number(name: str, value: Any, *, minimum: float | None = None, positive: bool = False,
            allow_inf: bool = False) -> float:
    """``value`` as a float; ``UsageError`` naming ``name`` unless it is a real number (finite
    unless ``allow_inf``), > 0 if ``positive``, >= ``minimum`` if given."""
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    v = float(value) if ok else math.nan
    if not ok or math.isnan(v) or (math.isinf(v) and not (allow_inf and v > 0)):
        what = "a number" + (" (or math.inf)" if allow_inf else "")
        raise UsageError(f"{name}: expected {what}, got {value!r}")
    if positive and v <= 0.0:
        raise UsageError(f"{name}: expected a number > 0, got {value!r}")
    if minimum is not None and v < minimum:
        raise UsageError(f"{name}: expected a number >= {minimum:g}, got {value!r}")
    return v


def _load(world: str | Path | dict | World) -> World:
    """A World from a file, a bundled world's name (``"paper/07"``), a dict or a World."""
    if isinstance(world, World):
        return world
    if isinstance(world, (str, Path)):
        return load_world(world)
    if isinstance(world, dict):
        return world_from_dict(world)
    raise UsageError(f"world: expected a world file, a bundled world's name, a dict or a World, "
                     f"got {type(world).__name__}")


class SonarEnv(gym.Env):
    """``robosim/Sonar-v0``: the sonar Pioneer driving to the goal of one world.

    Observation (a ``Dict``, float32 but for the mask; see ``docs/gym.md``):
    ``ranges_m`` (16,) the sonar readings, metres, no echo as the maximum range;
    ``echo_mask`` (16,) 1 where a sonar heard an echo; ``goal_xy_m`` (2,) the goal in the
    robot's frame (x forward, y left), metres; ``speeds`` (2,) the robot's (v m/s, omega
    rad/s); with ``grid_obs`` also ``grid_patch`` (3, n, n), the evidence grid around the robot
    (:mod:`robosim.gym.patch`).

    Action: ``"continuous"``, a Box of (v m/s, omega rad/s) within the drive's limits (the
    world's ``robot`` section; the drive's acceleration limits apply); ``"discrete"``, an index
    into ``discrete_actions``, (v, omega) pairs as fractions of the top speed and turn rate.

    Reward per step: ``w_progress_per_m`` x (metres the goal came nearer) + ``w_goal`` at the
    goal - ``w_collision`` at a collision - ``w_time_per_s`` x the step's seconds.
    ``terminated`` at the goal or a collision; ``truncated`` at the time limit (``max_time_s``,
    default the world's) or when the robot made no progress for ``stall_time_s`` (default the
    world's; ``math.inf``: never). The episode's last ``info`` holds the run's summary, keyed as
    ``robosim run --json`` keys it, and ``is_success``.

    ``world``: a world file, a bundled world's name, a dict of the world file's keys or a
    World; its controller section is ignored, and each episode's seed (sonar noise, dropouts)
    is drawn from the generator ``reset(seed=...)`` seeds. ``render_mode``: ``"rgb_array"``
    (the recordings' frames, ``render_width_px`` wide) or ``"human"`` (a window).
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(
        self,
        *,
        world: str | Path | dict | World = DEFAULT_WORLD,
        render_mode: str | None = None,
        action_type: Literal["continuous", "discrete"] = "continuous",
        discrete_actions: Sequence[tuple[float, float]] = DEFAULT_DISCRETE_ACTIONS,
        grid_obs: bool = False,
        patch_cells: int = 32,
        patch_cell_m: float | None = None,
        max_time_s: float | None = None,
        stall_time_s: float | None = None,
        w_progress_per_m: float = 1.0,
        w_goal: float = 10.0,
        w_collision: float = 10.0,
        w_time_per_s: float = 0.01,
        render_width_px: int = 480,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise UsageError(f"render_mode: expected one of {self.metadata['render_modes']} or "
                             f"None, got {render_mode!r}")
        if action_type not in ("continuous", "discrete"):
            raise UsageError(f"action_type: expected 'continuous' or 'discrete', "
                             f"got {action_type!r}")
        if not isinstance(grid_obs, bool):
            raise UsageError(f"grid_obs: expected True or False, got {grid_obs!r}")
        if not isinstance(patch_cells, (int, np.integer)) or isinstance(patch_cells, bool) \
                or not 1 <= patch_cells <= 1024:
            raise UsageError(f"patch_cells: expected a whole number in 1..1024, "
                             f"got {patch_cells!r}")
        from robosim.outputs import WIDTH_RANGE_PX  # the recordings' bounds, one source

        lo, hi = WIDTH_RANGE_PX
        if not isinstance(render_width_px, (int, np.integer)) or isinstance(render_width_px, bool) \
                or not lo <= render_width_px <= hi:
            raise UsageError(f"render_width_px: expected a whole number in {lo}..{hi}, "
                             f"got {render_width_px!r:.60}")
        render_width_px = int(render_width_px)
        self.render_mode = render_mode
        self.action_type = action_type
        self.grid_obs = grid_obs
        self.patch_cells = int(patch_cells)
        self._patch_cell_m = None if patch_cell_m is None else _number(
            "patch_cell_m", patch_cell_m, positive=True)
        self._max_time_s = None if max_time_s is None else _number(
            "max_time_s", max_time_s, positive=True)
        self.stall_time_s = None if stall_time_s is None else _number(
            "stall_time_s", stall_time_s, positive=True, allow_inf=True)
        self.w_progress_per_m = _number("w_progress_per_m", w_progress_per_m, minimum=0.0)
        self.w_goal = _number("w_goal", w_goal, minimum=0.0)
        self.w_collision = _number("w_collision", w_collision, minimum=0.0)
        self.w_time_per_s = _number("w_time_per_s", w_time_per_s, minimum=0.0)
        self.render_width_px = render_width_px

        template = self._template_world(world)
        self._set_spaces(template, discrete_actions)
        self.metadata = {**self.metadata, "render_fps": 1.0 / template.limits.dt}
        #: The run of the current episode (``None`` before the first ``reset``).
        self.sim: Simulation | None = None
        self._goal_distance_m = math.nan
        self._t0 = 0.0
        self._renderer: Any = None
        self._window: Any = None
        if render_mode == "human":
            from robosim.viz.window import Window

            # Now, not at the first frame: where no display exists, say so before any run.
            self._window = Window(title=f"robosim: {template.name}",
                                  fps=self.metadata["render_fps"])

    # -- worlds -----------------------------------------------------------------------------------
    def _template_world(self, world: Any) -> World:
        """The world every episode runs, the overrides applied; it also sizes the spaces."""
        self._world = self._prepare(_load(world))
        return self._world

    def _prepare(self, world: World) -> World:
        """``world`` with ``max_time_s`` applied, checked to be drivable as an episode."""
        if self._max_time_s is not None:
            world = world.with_overrides(max_time=self._max_time_s)
        (x, y, _), (gx, gy) = world.start_pose, world.goal_xy
        if math.hypot(gx - x, gy - y) <= world.limits.goal_tolerance:
            raise UsageError(f"world: {world.source}: the start is within goal_tolerance "
                             f"({world.limits.goal_tolerance:g} m) of the goal: no episode")
        return world

    def _episode_world(self, options: dict[str, Any]) -> World:
        """The world of the next episode: the world with a seed drawn from ``np_random``."""
        if options:
            raise UsageError(f"options: unknown key(s) {', '.join(map(repr, options))} "
                             "(this environment takes none)")
        return self._world.with_overrides(seed=int(self.np_random.integers(_SEED_BOUND)))

    # -- spaces -----------------------------------------------------------------------------------
    def _set_spaces(self, world: World, discrete_actions: Sequence[tuple[float, float]]) -> None:
        r = world.robot
        v_max, w_max = r.max_speed, math.radians(r.max_turn_rate)
        self.max_speed_mps, self.max_turn_rate_radps = v_max, w_max
        self.max_range_m = world.sonar.max_range
        self._grid_cell_m = world.grid.cell_size
        self.patch_cell_m = self._patch_cell_m or world.grid.cell_size
        limits = np.array([v_max, w_max], dtype=np.float32)
        # The goal is never farther than at the start plus the path the time limit allows at
        # top speed (a collision ends the run, so no contact pushes the robot further); a
        # metre spare for rounding. A finite bound, as normalising wrappers want.
        (x, y, _), (gx, gy) = world.start_pose, world.goal_xy
        # Held as float32: a time limit of 1e300 s would give a bound no float32 holds.
        self.goal_bound_m = float(min(math.ceil(math.hypot(gx - x, gy - y)
                                                + v_max * world.limits.max_time + 1.0),
                                      _FLOAT32_BOUND))
        obs: dict[str, spaces.Space] = {
            "ranges_m": spaces.Box(0.0, self.max_range_m, (N_SONARS,), np.float32),
            "echo_mask": spaces.MultiBinary(N_SONARS),
            "goal_xy_m": spaces.Box(-self.goal_bound_m, self.goal_bound_m, (2,), np.float32),
            "speeds": spaces.Box(-limits, limits, (2,), np.float32),
        }
        if self.grid_obs:
            n = self.patch_cells
            obs["grid_patch"] = spaces.Box(0.0, 1.0, (3, n, n), np.float32)
        self.observation_space = spaces.Dict(obs)
        if self.action_type == "continuous":
            self.action_space = spaces.Box(-limits, limits, (2,), np.float32)
            self.discrete_actions_mps_radps: np.ndarray | None = None
            self._table: list[tuple[float, float]] | None = None
        else:
            table = []
            try:
                pairs = list(discrete_actions)
            except TypeError:
                pairs = None
            if not pairs:
                raise UsageError(f"discrete_actions: expected (v, omega) fraction pairs, "
                                 f"got {discrete_actions!r}")
            for i, pair in enumerate(pairs):
                if not isinstance(pair, (tuple, list)) or len(pair) != 2:
                    raise UsageError(f"discrete_actions[{i}]: expected a (v, omega) pair of "
                                     f"fractions, got {pair!r}")
                fv = _number(f"discrete_actions[{i}][0]", pair[0])
                fw = _number(f"discrete_actions[{i}][1]", pair[1])
                if not (abs(fv) <= 1.0 and abs(fw) <= 1.0):
                    raise UsageError(f"discrete_actions[{i}]: fractions of the drive's limits "
                                     f"must lie in [-1, 1], got {pair!r}")
                table.append((fv * v_max, fw * w_max))
            #: (n, 2) the discrete actions' (v m/s, omega rad/s).
            self.discrete_actions_mps_radps = np.array(table)
            self._table = [tuple(map(float, row)) for row in table]  # plain floats: no numpy
            self.action_space = spaces.Discrete(len(table))

    # -- the Gymnasium API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[dict[str, np.ndarray], dict]:
        super().reset(seed=seed)
        world = self._episode_world(dict(options or {}))
        sim = Simulation(world, controller=_AGENT)
        if self.stall_time_s is not None:
            sim.stall_time_s = self.stall_time_s
        sim.observe()  # the first reading; the start is not at the goal (_prepare)
        self.sim = sim
        self._t0 = time.perf_counter()
        x, y, _ = sim.pose
        self._goal_distance_m = math.hypot(sim.goal_xy[0] - x, sim.goal_xy[1] - y)
        info = self._reset_info()
        if self.render_mode == "human":
            self._show()
        return self._observation(), info

    def step(self, action: Any) -> tuple[dict[str, np.ndarray], float, bool, bool, dict]:
        sim = self.sim
        if sim is None:
            raise gym.error.ResetNeeded("step() before reset(): call reset() first")
        if sim.outcome is not None:
            raise gym.error.ResetNeeded(f"the episode has ended ({sim.outcome}): call reset()")
        sim.step_with(self._command(action))
        if sim.outcome is None:
            sim.observe()  # the goal and time checks, then the next reading
        if sim.outcome is not None:
            # The run ended before (or instead of) sensing: read the ring at the final pose,
            # so that the last observation, which a truncated episode bootstraps from, is
            # of where the robot stands (the outcome is already fixed).
            sim.sense()
        x, y, _ = sim.pose
        gx, gy = sim.goal_xy
        d = math.hypot(gx - x, gy - y)
        outcome = sim.outcome
        progress = self.w_progress_per_m * (self._goal_distance_m - d)
        goal = self.w_goal if outcome == GOAL else 0.0
        collision = -self.w_collision if outcome == COLLISION else 0.0
        time_ = -self.w_time_per_s * sim.dt_s
        self._goal_distance_m = d
        # Few keys and flat: a Gymnasium vector gathers every key into arrays (a cost per key).
        info: dict[str, Any] = {"goal_distance_m": d, "reward_progress": progress,
                                "reward_goal": goal, "reward_collision": collision,
                                "reward_time": time_}
        if outcome is not None:
            self._add_outcome(info)
        if self.render_mode == "human":
            self._show()
        return (self._observation(), progress + goal + collision + time_,
                outcome == GOAL or outcome == COLLISION, outcome == TIMEOUT or outcome == STUCK,
                info)

    def render(self) -> np.ndarray | None:
        """The current frame as RGB ``(H, W, 3)`` uint8 (``"rgb_array"``), or shown in the
        window (``"human"``, which shows every step by itself)."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: make the environment with "
                            "render_mode='rgb_array' or 'human'")
            return None
        if self.sim is None:
            raise gym.error.ResetNeeded("render() before reset(): call reset() first")
        if self.render_mode == "rgb_array":
            return self._frame()
        self._show()
        return None

    def close(self) -> None:
        if self._window is not None:
            self._window.close()
        self._renderer = None

    # -- internals --------------------------------------------------------------------------------
    def _reset_info(self) -> dict[str, Any]:
        return {"goal_distance_m": self._goal_distance_m}

    def _command(self, action: Any) -> Command:
        """The agent's action as a command; ``ValueError`` naming ``action`` when it is none."""
        if self._table is not None:
            # An index: a whole number (a NumPy integer, or a 0-d integer array, as
            # Discrete.sample gives); not True, 2.0 or a one-element list.
            a = -1
            if isinstance(action, np.ndarray) and action.shape == () and action.dtype.kind in "iu":
                a = int(action)
            elif isinstance(action, (int, np.integer)) and not isinstance(action, (bool,
                                                                                 np.bool_)):
                a = int(action)
            bad = not 0 <= a < len(self._table)
            if bad:
                raise UsageError(f"action: expected an index in 0..{len(self._table) - 1}, "
                                 f"got {action!r}")
            v, w = self._table[a]
            return Command(v, w)
        try:
            # A sequence or array of two real numbers: not a dict, text, or True.
            if not isinstance(action, (list, tuple, np.ndarray)) or len(action) != 2 or any(
                    isinstance(x, (bool, np.bool_)) or not isinstance(
                        x, (int, float, np.integer, np.floating)) for x in action):
                raise TypeError
            v, w = float(action[0]), float(action[1])
        except (TypeError, ValueError, IndexError):
            raise UsageError(f"action: expected (v m/s, omega rad/s), got "
                             f"{action!r:.80}") from None
        if not (math.isfinite(v) and math.isfinite(w)):
            # The drive would carry a NaN into the physics and every later pose.
            raise UsageError(f"action: expected finite (v m/s, omega rad/s), got {action!r}")
        return Command(v, w)  # the drive clamps to its limits, as for any controller

    def _observation(self) -> dict[str, np.ndarray]:
        sim = self.sim
        assert sim is not None
        r = sim.ranges_m
        x, y, th = sim.pose
        gx, gy = sim.goal_xy
        dx, dy = gx - x, gy - y
        c, s = math.cos(th), math.sin(th)
        obs = {
            "ranges_m": np.minimum(r, self.max_range_m, dtype=np.float32),
            "echo_mask": np.isfinite(r).view(np.int8),
            "goal_xy_m": np.array((c * dx + s * dy, c * dy - s * dx), dtype=np.float32),
            "speeds": np.array((sim.physics.v_mps, sim.physics.omega_radps), dtype=np.float32),
        }
        if self.grid_obs:
            g = sim.grid
            obs["grid_patch"] = egocentric_patch(
                g.planes, x_min_m=g.x_min_m, y_min_m=g.y_min_m, grid_cell_m=g.cell_size_m,
                pose=(x, y, th), n_cells=self.patch_cells, cell_m=self.patch_cell_m)
        return obs

    def _add_outcome(self, info: dict[str, Any]) -> None:
        """Add the ended run's summary (``robosim run --json``'s keys) and ``is_success``."""
        assert self.sim is not None
        info.update(self.sim.result((time.perf_counter() - self._t0) * 1e3).summary())
        info["is_success"] = info["success"]  # the key Stable-Baselines3's callbacks read

    def _frame(self) -> np.ndarray:
        if self._renderer is None:
            from robosim.viz.renderer import Renderer

            self._renderer = Renderer(width_px=self.render_width_px)
        return self._renderer.draw(self.sim)

    def _show(self) -> None:
        self._window.show(self._frame())


class SonarBarnEnv(SonarEnv):
    """``robosim/SonarBARN-v0``: each episode a BARN world, drawn by ``reset(seed=...)``.

    ``barn``: a BARN set, as a path to the npz or to a folder in BARN's own layout
    (:func:`~robosim.benchmarks.barn_original.read_barn`), or a loaded
    :class:`~robosim.benchmarks.barn.BarnSet`. ``worlds``: BARN world numbers to draw from,
    e.g. ``"1-50"`` or ``"0-49,120"`` (default: every world of the set). The worlds are those
    ``robosim bench barn`` runs (BARN's geometry, start, goal, 100 s and 1 m tolerance; 8°
    sonar beams; grid cells of ``cell_size_m`` metres). ``reset(options={"world_id": N})``
    drives BARN world N of the set instead of a drawn one. Every other keyword is
    :class:`SonarEnv`'s; the last ``info`` adds ``t_opt_s`` and BARN's ``barn_score``.
    """

    def __init__(self, *, barn: str | Path | BarnSet, worlds: str | None = None,
                 cell_size_m: float = 0.15, **kwargs: Any) -> None:
        from robosim.benchmarks.barn_bench import parse_worlds
        from robosim.benchmarks.barn_original import read_barn

        if "world" in kwargs:
            raise UsageError("world: robosim/SonarBARN-v0 draws its worlds from barn=; "
                             "use robosim/Sonar-v0 for one world")
        if isinstance(barn, BarnSet):
            self.barn = barn
        elif isinstance(barn, (str, Path)):
            self.barn = read_barn(barn)  # BarnError naming the file
        else:
            raise UsageError(f"barn: expected the path of a BARN npz or folder, or a BarnSet, "
                             f"got {type(barn).__name__}")
        if worlds is not None and not isinstance(worlds, str):
            raise UsageError(f"worlds: expected BARN world numbers like '1-50', got {worlds!r}")
        self.cell_size_m = _number("cell_size_m", cell_size_m, positive=True)
        #: Indices into ``barn`` of the worlds episodes are drawn from.
        self.world_indices: list[int] = parse_worlds(worlds, self.barn, option="worlds")
        self._worlds: dict[int, World] = {}
        self._index = self.world_indices[0]
        super().__init__(**kwargs)

    def _template_world(self, world: Any) -> World:
        # Every BARN world has the same arena, limits, sonars and grid: the first sizes all.
        return self._barn_world(self.world_indices[0])

    def _barn_world(self, i: int) -> World:
        """BARN world ``i`` (an index into the set), built and validated once."""
        if i not in self._worlds:
            from robosim.benchmarks.barn_bench import bench_world_dict

            d = bench_world_dict(self.barn, i, cell_size_m=self.cell_size_m)
            self._worlds[i] = self._prepare(world_from_dict(
                d, source=f"BARN world {self.barn.world_id(i)}"))
        return self._worlds[i]

    def _episode_world(self, options: dict[str, Any]) -> World:
        world_id = options.pop("world_id", None)
        if options:
            raise UsageError(f"options: unknown key(s) {', '.join(map(repr, options))} "
                             "(known: 'world_id')")
        if world_id is None:
            self._index = self.world_indices[int(self.np_random.integers(len(self.world_indices)))]
        else:
            if not isinstance(world_id, (int, np.integer)) or isinstance(world_id, bool):
                raise UsageError(f"options['world_id']: expected a BARN world number, "
                                 f"got {world_id!r}")
            self._index = self.barn.index_of(int(world_id))  # BarnError if not in the set
        seed = int(self.np_random.integers(_SEED_BOUND))
        return self._barn_world(self._index).with_overrides(seed=seed)

    def _reset_info(self) -> dict[str, Any]:
        return {**super()._reset_info(), "world_id": self.barn.world_id(self._index)}

    def _add_outcome(self, info: dict[str, Any]) -> None:
        super()._add_outcome(info)
        from robosim.benchmarks.barn_bench import TOP_SPEED_MPS

        t_opt = self.barn.optimal_time_s(self._index, TOP_SPEED_MPS)
        info["world_id"] = self.barn.world_id(self._index)
        info["t_opt_s"] = round(t_opt, 3)
        info["barn_score"] = round(barn_score(info["success"], info["sim_time_s"], t_opt), 4)
