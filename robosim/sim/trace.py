"""What a run sensed and did, step by step, saved so that its map can be rebuilt exactly.

A :class:`Trace` holds, for every ring reading of a run in order, the robot's pose when it read
(x m, y m, heading rad), the sonars' world poses ``(n_sonars, 3)``, their ranges (metres, inf =
no echo) and the command that followed ((v m/s, omega rad/s); NaN where none did, e.g. the
controller said stuck), plus the world (as its validated dict) and how the run ended. With a
``localization`` other than ``truth`` it also holds the believed pose at each reading
(``estimated_poses``), and the sonars' world poses are those the grid fused: computed from the
belief (the ranges were measured at the true pose).
:class:`TraceRecorder` is a ``run(on_step=...)`` hook that fills one; :func:`replay_grid` feeds
the recorded readings into a fresh grid, which reproduces the run's masses bit for bit (the same
readings, fused in the same order by the same compiled update); :func:`resense` reads the ring
again along the recorded poses, which with the world's own seed and sonar settings gives the
recorded readings again, and with others (another seed, ``sonar.dropout``) new readings along the
same path (what ``robosim compare --replay`` uses).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from robosim.evidence.grid import EvidenceGrid
    from robosim.sim.simulation import Simulation
    from robosim.world.schema import World

#: The version of the trace file's layout.
TRACE_FORMAT = 1


def capsules_digest(world: World) -> str:
    """A digest of a world's wall geometry (its capsules): two worlds with the same digest have
    the same walls, so a trajectory recorded in one can be driven in the other."""
    caps = world.capsules()
    h = hashlib.sha256()
    for arr in (caps.a, caps.b, caps.radius):
        h.update(np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    return h.hexdigest()


@dataclass(frozen=True)
class Trace:
    """A run's readings and commands (see the module's docstring); arrays have one row per
    reading: ``robot_poses (n, 3)``, ``sonar_poses (n, s, 3)``, ``ranges_m (n, s)``,
    ``commands (n, 2)``."""

    robot_poses: np.ndarray
    sonar_poses: np.ndarray
    ranges_m: np.ndarray
    commands: np.ndarray
    world: dict[str, Any]
    base_dir: str | None
    walls_digest: str
    outcome: str
    success: bool
    sim_time_s: float
    path_length_m: float
    steps: int
    #: The believed pose at each reading ``(n, 3)``; ``None``: the belief was the truth.
    estimated_poses: np.ndarray | None = None
    #: Which sonars each reading fused ``(n, s)`` bool, with the ring fired in sequence (the
    #: others hold their last reading); ``None``: all of them, every reading.
    fired: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.ranges_m)

    def to_world(self) -> World:
        """The recorded world, validated again."""
        from robosim.world.loading import world_from_dict

        return world_from_dict(self.world, source="the trace's world",
                               base_dir=None if self.base_dir is None else Path(self.base_dir))

    def arrays(self) -> dict[str, np.ndarray]:
        """The trace as the arrays of its ``.npz`` file (no pickled objects)."""
        return {
            "format": np.array(TRACE_FORMAT),
            "robot_poses": self.robot_poses, "sonar_poses": self.sonar_poses,
            "ranges_m": self.ranges_m, "commands": self.commands,
            "world_json": np.array(json.dumps(self.world, sort_keys=True)),
            "base_dir": np.array("" if self.base_dir is None else self.base_dir),
            "walls_digest": np.array(self.walls_digest),
            "outcome": np.array(self.outcome), "success": np.array(self.success),
            "sim_time_s": np.array(self.sim_time_s),
            "path_length_m": np.array(self.path_length_m), "steps": np.array(self.steps),
            **({} if self.estimated_poses is None
               else {"estimated_poses": self.estimated_poses}),
            **({} if self.fired is None else {"fired": self.fired}),
        }

    def save(self, path: str | Path) -> None:
        """Write the trace to ``path`` (``.npz``), atomically."""
        from robosim.atomic import save_npz_atomic

        save_npz_atomic(path, self.arrays())

    @classmethod
    def load(cls, path: str | Path) -> Trace:
        """Read a trace written by :meth:`save`; ``UsageError`` naming the file if it is not
        one."""
        from robosim.errors import UsageError
        from robosim.limits import LimitError, check_input_file, check_npz_unpacked

        try:
            check_input_file(Path(path), "trace")  # a FIFO blocked np.load for ever
            check_npz_unpacked(Path(path), "trace")
            with np.load(path, allow_pickle=False) as z:
                if int(z["format"]) != TRACE_FORMAT:
                    raise UsageError(f"{path}: trace format {int(z['format'])}, expected "
                                     f"{TRACE_FORMAT}")
                base = str(z["base_dir"])
                return cls(
                    robot_poses=z["robot_poses"], sonar_poses=z["sonar_poses"],
                    ranges_m=z["ranges_m"], commands=z["commands"],
                    world=json.loads(str(z["world_json"])), base_dir=base or None,
                    walls_digest=str(z["walls_digest"]), outcome=str(z["outcome"]),
                    success=bool(z["success"]), sim_time_s=float(z["sim_time_s"]),
                    path_length_m=float(z["path_length_m"]), steps=int(z["steps"]),
                    estimated_poses=(z["estimated_poses"] if "estimated_poses" in z.files
                                     else None),
                    fired=z["fired"].astype(bool) if "fired" in z.files else None,
                )
        except FileNotFoundError:
            raise UsageError(f"{path}: trace file not found") from None
        except LimitError as exc:
            raise UsageError(str(exc)) from None
        except (OSError, KeyError, ValueError) as exc:
            if isinstance(exc, UsageError):
                raise
            what = "missing key " + str(exc) if isinstance(exc, KeyError) else "unreadable"
            raise UsageError(f"{path}: not a robosim trace (an .npz from robosim run "
                             f"--save-trace; {what})") from None


class TraceRecorder:
    """A ``run(on_step=...)`` hook recording every reading the run fuses; :meth:`trace` after the
    run. It reads the simulation, never changes it."""

    def __init__(self) -> None:
        self._robot: list[tuple[float, float, float]] = []
        self._sonar: list[np.ndarray] = []
        self._ranges: list[np.ndarray] = []
        self._cmd: list[tuple[float, float]] = []
        self._est: list[tuple[float, float, float]] = []
        self._fired: list[np.ndarray] = []
        self._seen = 0
        self.sim: Simulation | None = None

    def __call__(self, sim: Simulation) -> None:
        self.sim = sim
        if sim.readings > self._seen:  # one reading per control step at most
            self._seen = sim.readings
            self._robot.append(sim.sensed_pose)
            self._sonar.append(np.array(sim.sonar_poses, dtype=np.float64))
            self._ranges.append(np.array(sim.ranges_m, dtype=np.float64))
            self._cmd.append(sim.command)
            self._est.append(sim.sensed_estimate)
            self._fired.append(np.array(sim.fired, dtype=bool))

    def trace(self) -> Trace:
        sim = self.sim
        if sim is None:
            raise RuntimeError("TraceRecorder: no run was recorded")
        s = sim.ring.n_sonars if sim.sonar_enabled else 0  # none: a laser alone
        n = len(self._ranges)
        base = sim.world.base_dir
        ok = sim.outcome == "goal" and not sim.physics.collisions
        return Trace(
            robot_poses=np.array(self._robot, dtype=np.float64).reshape(n, 3),
            sonar_poses=np.array(self._sonar, dtype=np.float64).reshape(n, s, 3),
            ranges_m=np.array(self._ranges, dtype=np.float64).reshape(n, s),
            commands=np.array(self._cmd, dtype=np.float64).reshape(n, 2),
            world=sim.world.model_dump(mode="json", exclude_none=True),
            base_dir=None if base is None else str(Path(base).resolve()),
            walls_digest=capsules_digest(sim.world), outcome=sim.outcome or "timeout",
            success=ok, sim_time_s=sim.time_s, path_length_m=sim.path_length_m,
            steps=sim.step,
            estimated_poses=(None if sim.estimator is None
                             else np.array(self._est, dtype=np.float64).reshape(n, 3)),
            fired=(None if sim.firing is None or s == 0
                   else np.array(self._fired, dtype=bool).reshape(n, s)),
        )


def replay_grid(trace: Trace, *, world: World | None = None, rule: str | None = None,
                track_conflict: bool = False,
                on_reading: Callable[[int, EvidenceGrid], None] | None = None) -> EvidenceGrid:
    """A fresh grid of ``world`` (default: the trace's) fed the recorded readings in order, by
    ``rule`` (default: the world's); ``on_reading(k, grid)`` after reading k (0-based). With the
    trace's own world and rule the masses equal the run's, bit for bit."""
    from robosim.sim.simulation import make_grid

    w = trace.to_world() if world is None else world
    grid = make_grid(w, rule=rule, track_conflict=track_conflict)
    for k in range(len(trace)):
        if trace.fired is None:
            grid.update(trace.sonar_poses[k], trace.ranges_m[k])
        else:
            f = trace.fired[k]
            grid.update(trace.sonar_poses[k][f], trace.ranges_m[k][f])
        if on_reading is not None:
            on_reading(k, grid)
    return grid


def resense(trace: Trace, world: World) -> tuple[np.ndarray, np.ndarray]:
    """The ring of ``world`` read again at every recorded robot pose, in order, with a generator
    seeded by ``world.seed``: ``(sonar_poses (n, s, 3), ranges_m (n, s))``. ``world`` must have
    the trace's walls (``ValueError`` otherwise). With the recorded world (its seed and sonar
    settings) these are the recorded readings, bit for bit: the ring draws a fixed number of
    variates per reading, and nothing else in a run draws from the generator. A trace with
    believed poses gives the sonars' poses from those, as the run fused them."""
    from robosim.sensing.ring import SonarRing
    from robosim.sim.simulation import ring_params

    if capsules_digest(world) != trace.walls_digest:
        raise ValueError("the world's walls differ from the trace's: its trajectory belongs to "
                         "another world")
    ring = SonarRing(world.capsules(), ring_params(world))
    rng = np.random.default_rng(world.seed)
    n = len(trace)
    poses = np.empty((n, ring.n_sonars, 3))
    ranges = np.empty((n, ring.n_sonars))
    for k in range(n):
        x, y, th = trace.robot_poses[k]
        poses[k], ranges[k] = ring.sense(float(x), float(y), float(th), rng)
        if trace.estimated_poses is not None:
            poses[k] = ring.world_poses(*trace.estimated_poses[k])
    return poses, ranges


def trace_summary(trace: Trace) -> dict[str, Any]:
    """The navigation part of a run summary, from the trace: outcome, success, time, path."""
    return {"outcome": trace.outcome, "success": trace.success,
            "sim_time_s": round(trace.sim_time_s, 3), "steps": trace.steps,
            "path_length_m": round(trace.path_length_m, 3)}
