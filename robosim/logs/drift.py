"""Odometry drift added to a log's corrected poses, and what the sonar pose correction recovers.

A corrected log (Radish's ``*-corrected`` logs) holds the robot's trajectory after SLAM. Drift is
added to it with Stage's odometry model (:class:`robosim.sensing.odometry.DeadReckoning`): the
belief starts at the log's first pose and is advanced, record by record in the file's order, by
the motion between consecutive poses (what an odometer measures) times the scale errors drawn
once per seed, uniform in ``[-E/2, E/2]`` for ``odom_error`` E (Stage's default
:data:`~robosim.sensing.odometry.STAGE_ODOM_ERROR`). A reading keeps its mountings and ranges;
only the robot's pose changes.

The correction is :class:`robosim.sensing.localize.SonarLocalization` as a simulated run uses
it, with its defaults (``MatchParams()``): the same drifting odometry (the same seed, the same
scale errors), each laser scan queued as a reading of beams of the laser's width and matched
against the corrector's own grid. That grid fuses the scans by the *sonar* inverse model (the
corrector is built for sonars), given the laser's beam width, range limit and range error
(:func:`corrector_model`), beams with no return ignored. Nothing is tuned to the laser.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from robosim.evidence.inverse_model import InverseModel
from robosim.logs.base import LASER, Record

Pose = tuple[float, float, float]


def drifted(records: Iterable[Record], *, error: Sequence[float], seed: int
            ) -> Iterator[Record]:
    """``records`` with their poses replaced by Stage's dead reckoning from the first one:
    ``error`` the (x, y, heading) ``odom_error`` (fractions), drawn per ``seed``."""
    from robosim.sensing.odometry import DeadReckoning, OdometryParams

    params = OdometryParams(error=tuple(float(e) for e in error))  # type: ignore[arg-type]
    est = None
    prev: Pose | None = None
    for rec in records:
        if est is None:
            est = DeadReckoning(start=rec.pose, params=params, seed=seed)
        else:
            assert prev is not None
            est.predict(before=prev, after=rec.pose)
        prev = rec.pose
        yield dataclasses.replace(rec, pose=est.pose)


def with_poses(records: Iterable[Record], poses: Sequence[Pose]) -> Iterator[Record]:
    """``records`` with the ``k``-th one's pose ``poses[k]`` (one pose per record)."""
    k = -1
    for k, rec in enumerate(records):
        if k >= len(poses):
            raise ValueError(f"with_poses: more records than the {len(poses)} poses")
        yield dataclasses.replace(rec, pose=tuple(poses[k]))
    if k + 1 != len(poses):
        raise ValueError(f"with_poses: {k + 1} records for {len(poses)} poses")


def corrector_model(rec: Record, *, eps_m: float) -> InverseModel:
    """The sonar inverse model the corrector's grid fuses a laser's scans by: the laser's beam
    width and range limit, the range error ``eps_m`` (the laser model's), beams with no return
    ignored."""
    return InverseModel(eps_m=eps_m, divergence_rad=rec.divergence_rad,
                        max_range_m=rec.max_range_m, no_echo="ignore")


@dataclass
class Correction:
    """A corrected run over a log: the belief after each record (``poses``, one per record)
    and the corrector's counts (corrections tried and applied)."""

    poses: list[Pose]
    tries: int
    applied: int


def corrected(records: Iterable[Record], *, error: Sequence[float], seed: int,
              geometry: tuple[float, float, float, float], cell_size_m: float,
              eps_m: float) -> Correction:
    """The belief of :class:`~robosim.sensing.localize.SonarLocalization` over ``records``:
    dead reckoning as :func:`drifted` (the same ``error`` and ``seed``), each laser scan given
    to its ``correct`` before the next record; its grid over ``geometry`` ``(x_min_m, y_min_m,
    width_m, height_m)`` at ``cell_size_m``, the model :func:`corrector_model`."""
    from robosim.evidence.grid import EvidenceGrid
    from robosim.sensing.localize import SonarLocalization
    from robosim.sensing.odometry import OdometryParams

    params = OdometryParams(error=tuple(float(e) for e in error))  # type: ignore[arg-type]
    x0, y0, w, h = geometry
    est: SonarLocalization | None = None
    template: EvidenceGrid | None = None
    prev: Pose | None = None
    poses: list[Pose] = []
    for rec in records:
        if est is None:
            est = SonarLocalization(start=rec.pose, params=params, seed=seed)
        else:
            assert prev is not None
            est.predict(before=prev, after=rec.pose)
        prev = rec.pose
        if rec.kind == LASER:
            if template is None:  # the corrector copies its extent, rule and model
                template = EvidenceGrid(width_m=w, height_m=h, x_min_m=x0, y_min_m=y0,
                                        cell_size_m=cell_size_m,
                                        model=corrector_model(rec, eps_m=eps_m))
            est.correct(ranges_m=rec.ranges_m, sonar_local=rec.mounts, grid=template)
        poses.append(est.pose)
    if est is None:
        return Correction(poses=[], tries=0, applied=0)
    c = est.corrector
    return Correction(poses=poses, tries=c.tries if c else 0, applied=c.applied if c else 0)


def trajectory_error(records: Iterable[Record], poses: Sequence[Pose]) -> dict[str, float]:
    """The error of ``poses`` (one per record) against the records' own poses, at the laser
    scans: position (m) mean, 95th percentile and final; heading (deg) mean and final."""
    dxy, dth = [], []
    for rec, p in zip(records, poses, strict=True):
        if rec.kind != LASER:
            continue
        dxy.append(math.hypot(p[0] - rec.pose[0], p[1] - rec.pose[1]))
        dth.append(abs(math.degrees(math.remainder(p[2] - rec.pose[2], 2.0 * math.pi))))
    if not dxy:
        nan = math.nan
        return {"pos_mean_m": nan, "pos_p95_m": nan, "pos_final_m": nan,
                "heading_mean_deg": nan, "heading_final_deg": nan}
    a, b = np.asarray(dxy), np.asarray(dth)
    return {"pos_mean_m": float(a.mean()), "pos_p95_m": float(np.percentile(a, 95)),
            "pos_final_m": float(a[-1]), "heading_mean_deg": float(b.mean()),
            "heading_final_deg": float(b[-1])}
