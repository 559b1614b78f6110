"""What the robot believes its pose is: odometry that drifts, as Stage models it, and the hook
for a corrector.

Stage's position model (``libstage/model_position.cc``, ``localization "odom"``) integrates
the robot's motion with a scale error per axis, drawn once when the model starts, uniform in
``[-E/2, +E/2]`` for the world file's ``odom_error`` E:

    heading += dtheta * (1 + e_heading)
    x += (dx * (1 + e_x)) * cos(heading) - (dy * (1 + e_y)) * sin(heading)
    y += (dx * (1 + e_x)) * sin(heading) + (dy * (1 + e_y)) * cos(heading)

so the drift is systematic: a robot that drives 100 m with ``e_x = 0.01`` believes it drove
101 m. Here ``(dx, dy, dtheta)`` is the motion the physics made in one control step, in the
robot's frame at the step's start (metres, radians: what wheel encoders measure, so a robot
pushed sideways by a contact measures that too), and the position is advanced along the
estimated heading at the step's start, so that with no error the estimate follows the truth.
The optional per-step noise adds ``noise * N(0, 1)`` to each axis' factor, every step: a
random walk on top of the systematic drift, zero while the robot stands still.

All draws come from a generator of the estimator's own, seeded from the run's seed and a
fixed stream key (:data:`ODOMETRY_STREAM`), never from the simulation's generator: the sonar
readings of a run are the same with or without odometry error. The draws per step are fixed
in number (three normals, drawn even when the noise is zero).

A :class:`PoseEstimator` is what the simulation asks: :meth:`~PoseEstimator.predict` after
each control step's motion, :meth:`~PoseEstimator.correct` before each reading is fused (the
ranges measured at the true pose, the grid as it is before this reading). Dead reckoning
(:class:`DeadReckoning`) corrects nothing; a corrector from the sonars registers itself in
:data:`ESTIMATORS` under its ``localization`` name.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:
    from robosim.evidence.grid import EvidenceGrid

#: The key that separates the odometry's random stream from the simulation's (both seeded by
#: the world's seed).
ODOMETRY_STREAM = 0x0D0


@dataclass(frozen=True)
class OdometryParams:
    """Stage's odometry error model: ``error`` (x, y, heading) the full width E of the uniform
    scale error drawn once per run in ``[-E/2, E/2]`` (fractions), ``noise`` (x, y, heading)
    the standard deviation of a per-step Gaussian added to each factor (fractions)."""

    error: tuple[float, float, float] = (0.0, 0.0, 0.0)
    noise: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for name in ("error", "noise"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(e) and e >= 0.0 for e in v):
                raise ValueError(f"OdometryParams: {name} must be three finite numbers >= 0, "
                                 f"got {v!r}")


#: Stage's default ``odom_error`` for x, y and heading (``model_position.cc``'s
#: ``INTEGRATION_ERROR_MAX_*``; its z, 0, has no axis here).
STAGE_ODOM_ERROR: tuple[float, float, float] = (0.03, 0.03, 0.05)


def body_motion(before: tuple[float, float, float],
                after: tuple[float, float, float]) -> tuple[float, float, float]:
    """The motion from pose ``before`` to ``after`` (x m, y m, heading rad, world frame) in the
    robot's frame at ``before``: forward m, left m, heading change rad (in (-pi, pi])."""
    x0, y0, th0 = before
    x1, y1, th1 = after
    c, s = math.cos(th0), math.sin(th0)
    ddx, ddy = x1 - x0, y1 - y0
    dth = math.remainder(th1 - th0, 2.0 * math.pi)
    return (c * ddx + s * ddy, -s * ddx + c * ddy, dth)


class PoseEstimator(Protocol):
    """What the robot believes its pose is, kept step by step (x m, y m, heading rad)."""

    @property
    def pose(self) -> tuple[float, float, float]: ...

    def predict(self, *, before: tuple[float, float, float],
                after: tuple[float, float, float]) -> tuple[float, float, float]:
        """Advance the belief by the motion of one control step, the true poses ``before`` and
        ``after`` it (what the odometer measures, with its errors); the new belief."""
        ...

    def correct(self, *, ranges_m: np.ndarray, sonar_local: np.ndarray,
                grid: EvidenceGrid) -> tuple[float, float, float]:
        """Correct the belief from a reading before it is fused: ``ranges_m (n,)`` measured at
        the true pose (inf: no echo), ``sonar_local (n, 3)`` the sonars' robot-frame poses
        (x m, y m, heading rad), ``grid`` the map so far; the corrected belief."""
        ...


class DeadReckoning:
    """Odometry alone (``localization: odometry``): the belief starts at ``start`` (the true
    start pose) and is advanced by the measured motion; :meth:`correct` changes nothing."""

    def __init__(self, *, start: tuple[float, float, float], params: OdometryParams,
                 seed: int) -> None:
        self.params = params
        self.rng = np.random.default_rng(np.random.SeedSequence(seed,
                                                                spawn_key=(ODOMETRY_STREAM,)))
        e = np.asarray(params.error, dtype=np.float64)
        #: The run's scale errors (x, y, heading), drawn once: uniform in [-E/2, E/2].
        self.scale_error = tuple(float(v) for v in self.rng.random(3) * e - e / 2.0)
        self._noise = np.asarray(params.noise, dtype=np.float64)
        self._draw = np.empty(3)
        self._pose = (float(start[0]), float(start[1]), float(start[2]))

    @property
    def pose(self) -> tuple[float, float, float]:
        return self._pose

    def factors(self) -> tuple[float, float, float]:
        """This step's measured-to-true factor per axis: ``1 + scale_error + noise * N(0, 1)``
        (three normals drawn every step, whatever the noise)."""
        self.rng.standard_normal(out=self._draw)
        ex, ey, ea = self.scale_error
        nx, ny, na = (self._noise * self._draw).tolist()
        return (1.0 + ex + nx, 1.0 + ey + ny, 1.0 + ea + na)

    def predict(self, *, before: tuple[float, float, float],
                after: tuple[float, float, float]) -> tuple[float, float, float]:
        dx, dy, dth = body_motion(before, after)
        fx, fy, fa = self.factors()
        x, y, th = self._pose
        mx, my = dx * fx, dy * fy
        c, s = math.cos(th), math.sin(th)
        th_new = math.remainder(th + dth * fa, 2.0 * math.pi)
        self._pose = (x + c * mx - s * my, y + s * mx + c * my, th_new)
        return self._pose

    def correct(self, *, ranges_m: np.ndarray, sonar_local: np.ndarray,
                grid: EvidenceGrid) -> tuple[float, float, float]:
        return self._pose


#: A ``localization`` name to the factory of its estimator, ``(start=, params=, seed=)``, or
#: its ``"module:attr"`` (imported on first use: a corrector adds one line here); ``truth`` is
#: not here: with it the simulation keeps no estimator (the belief is the truth).
ESTIMATORS: dict[str, Callable[..., PoseEstimator] | str] = {
    "odometry": DeadReckoning,
    "sonar": "robosim.sensing.localize:SonarLocalization",
}

#: Every ``localization`` value the schema knows; one not in :data:`ESTIMATORS` (nor
#: ``truth``) is refused as not built.
LOCALIZATIONS = ("truth", "odometry", "sonar")


def make_estimator(localization: str, *, start: tuple[float, float, float],
                   params: OdometryParams, seed: int) -> PoseEstimator | None:
    """The estimator of ``localization`` (``None`` for ``truth``: the belief is the truth)."""
    if localization == "truth":
        return None
    try:
        factory = ESTIMATORS[localization]
    except KeyError:
        raise ValueError(f"localization {localization!r} is not built (built: truth, "
                         f"{', '.join(sorted(ESTIMATORS))})") from None
    if isinstance(factory, str):
        import importlib

        module, _, attr = factory.partition(":")
        factory = getattr(importlib.import_module(module), attr)
    return factory(start=start, params=params, seed=seed)


class PoseErrorStats:
    """The estimate's error against the truth over a run: position (m) per control step and
    the heading's (deg) at the end."""

    def __init__(self) -> None:
        self.total_m = 0.0
        self.count = 0
        self.final_m = 0.0
        self.heading_final_deg = 0.0

    def add(self, *, true: tuple[float, float, float],
            estimate: tuple[float, float, float]) -> None:
        e = math.hypot(estimate[0] - true[0], estimate[1] - true[1])
        self.total_m += e
        self.count += 1
        self.final_m = e
        self.heading_final_deg = abs(math.degrees(
            math.remainder(estimate[2] - true[2], 2.0 * math.pi)))

    def summary(self) -> dict[str, float]:
        """``pose_error_mean_m``, ``pose_error_final_m``, ``heading_error_final_deg``."""
        mean = self.total_m / self.count if self.count else 0.0
        return {"pose_error_mean_m": round(mean, 4), "pose_error_final_m": round(self.final_m, 4),
                "heading_error_final_deg": round(self.heading_final_deg, 3)}
