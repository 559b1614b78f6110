"""Drift added to a log's poses by Stage's odometry model, the sonar correction run on its laser
scans, and the trajectory error against the log's own poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim.logs.base import LASER, read_log
from robosim.logs.drift import (
    corrected,
    corrector_model,
    drifted,
    trajectory_error,
    with_poses,
)
from robosim.logs.mapping import MapSettings, grid_geometry, map_log, survey
from robosim.sensing.odometry import STAGE_ODOM_ERROR, DeadReckoning, OdometryParams
from tests.logs.conftest import flaser_line


def test_no_error_keeps_the_poses_and_the_map(room):
    recs = list(read_log(room))
    same = list(drifted(recs, error=(0.0, 0.0, 0.0), seed=3))
    for a, b in zip(recs, same, strict=True):
        assert b.pose[:2] == pytest.approx(a.pose[:2], abs=1e-12)
        assert math.remainder(b.pose[2] - a.pose[2], 2 * math.pi) == pytest.approx(0, abs=1e-12)
        assert b.kind == a.kind and b.ranges_m is a.ranges_m and b.mounts is a.mounts
    assert trajectory_error(recs, [r.pose for r in same])["pos_mean_m"] < 1e-9


def test_drift_is_stages_dead_reckoning_along_the_records(room):
    recs = list(read_log(room))
    got = [r.pose for r in drifted(recs, error=STAGE_ODOM_ERROR, seed=7)]
    est = DeadReckoning(start=recs[0].pose, params=OdometryParams(error=STAGE_ODOM_ERROR),
                        seed=7)
    want = [est.pose]
    for a, b in zip(recs[:-1], recs[1:], strict=True):
        want.append(est.predict(before=a.pose, after=b.pose))
    assert got == want  # the same floats: the model itself, record after record
    err = trajectory_error(recs, got)
    assert err["pos_final_m"] > 0.0 and err["heading_final_deg"] > 0.0
    other = [r.pose for r in drifted(recs, error=STAGE_ODOM_ERROR, seed=8)]
    assert other != got  # drawn per seed


def test_with_poses_replaces_each_pose_and_counts_them(room):
    recs = list(read_log(room))
    moved = [(p[0] + 1.0, p[1], p[2]) for p in (r.pose for r in recs)]
    out = list(with_poses(recs, moved))
    assert [r.pose for r in out] == moved
    with pytest.raises(ValueError, match="records for"):
        list(with_poses(recs, moved + [(0.0, 0.0, 0.0)]))
    with pytest.raises(ValueError, match="more records"):
        list(with_poses(recs, moved[:-1]))


def test_a_map_on_drifted_poses_is_the_map_of_moved_scans(room):
    recs = list(read_log(room))
    clean = map_log(room, cell_size_m=0.1)
    g = clean.grid
    geo = (g.x_min_m, g.y_min_m, g.shape[1] * 0.1, g.shape[0] * 0.1)
    drift = [r.pose for r in drifted(recs, error=(0.2, 0.2, 0.3), seed=1)]
    lm = map_log(room, cell_size_m=0.1, geometry=geo,
                 transform=lambda it: with_poses(it, drift))
    assert lm.grid.shape == g.shape and lm.grid.x_min_m == g.x_min_m
    assert not np.array_equal(lm.grid.planes, g.planes)  # the drift shows in the map
    same = map_log(room, cell_size_m=0.1, geometry=geo,
                   transform=lambda it: with_poses(it, [r.pose for r in recs]))
    assert np.array_equal(same.grid.planes, g.planes)


def _loop_log(path, *, steps: int = 40, loops: int = 5):
    """A robot driving an ellipse round the room's middle, ``loops`` times."""
    lines = []
    for k in range(steps * loops):
        a = 2 * math.pi * k / steps
        x, y = 3.0 + 1.8 * math.cos(a), 2.0 + 1.0 * math.sin(a)
        th = math.atan2(1.0 * math.cos(a), -1.8 * math.sin(a))
        lines.append(flaser_line(x, y, th, 0.5 * k))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_the_correction_runs_on_laser_scans_and_lowers_the_drift(tmp_path):
    recs = list(read_log(_loop_log(tmp_path / "loop.log")))
    drift_m, corr_m, applied = [], [], 0
    for seed in range(5):
        drift = [r.pose for r in drifted(recs, error=STAGE_ODOM_ERROR, seed=seed)]
        sv = survey(drifted(recs, error=STAGE_ODOM_ERROR, seed=seed), MapSettings())
        corr = corrected(recs, error=STAGE_ODOM_ERROR, seed=seed, cell_size_m=0.1, eps_m=0.05,
                         geometry=grid_geometry(sv, 0.1))
        assert len(corr.poses) == len(recs) and corr.poses[0] == recs[0].pose
        assert corr.tries == len(recs) // 5 - 1  # every 5 scans, once the map holds one
        applied += corr.applied
        drift_m.append(trajectory_error(recs, drift)["pos_mean_m"])
        corr_m.append(trajectory_error(recs, corr.poses)["pos_mean_m"])
    assert applied > 0
    # A symmetric room is the matcher's worst case; over five draws it still gains.
    assert np.mean(corr_m) < 0.85 * np.mean(drift_m), (corr_m, drift_m)


def test_the_correctors_model_is_the_lasers_beam(room):
    rec = next(r for r in read_log(room) if r.kind == LASER)
    m = corrector_model(rec, eps_m=0.05)
    assert m.divergence_rad == rec.divergence_rad and m.max_range_m == rec.max_range_m
    assert m.eps_m == 0.05 and m.no_echo == "ignore" and m.divergence_rad < math.radians(1)
