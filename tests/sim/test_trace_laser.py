"""A laser's scans in traces (robosim.sim.trace): recorded, checked on load, replayed into the
grid bit for bit, and read again along the path (compare --replay)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from robosim.sim.evaluation import evaluate_replay
from robosim.sim.simulation import run
from robosim.sim.trace import Trace, TraceRecorder, replay_grid, resense_all
from robosim.world.loading import world_from_dict
from tests._cli import one_line_error, robosim

ROOM = {
    "name": "laser room", "arena": {"width": 6.0, "height": 4.0},
    "start": {"x": 1.0, "y": 2.0}, "goal": {"x": 5.0, "y": 2.0},
    "walls": [{"points": [[3.0, 0.5], [3.0, 2.5]]}],
    "controller": {"type": "planner"}, "limits": {"max_time": 6.0},
    "laser": {"noise_std_m": 0.02, "samples": 90, "range_max_m": 4.0},
}
#: Each world: the laser beside the sonars; alone; beside them with drifting odometry (the
#: scans fused where the robot believes it is).
WORLDS = {
    "beside": ROOM,
    "alone": {**ROOM, "sonar": {"enabled": False}},
    "drift": {**ROOM, "localization": "odometry",
              "odometry": {"error": [0.05, 0.05, 0.1]}},
}


def _run(data: dict) -> tuple[Trace, np.ndarray]:
    rec = TraceRecorder()
    holder = {}

    def hook(sim):
        rec(sim)
        holder["sim"] = sim

    run(world_from_dict(data, source="test"), on_step=hook)
    return rec.trace(), holder["sim"].grid.copy_masses()


@pytest.fixture(scope="module")
def runs() -> dict[str, tuple[Trace, np.ndarray]]:
    return {k: _run(v) for k, v in WORLDS.items()}


@pytest.mark.parametrize("which", list(WORLDS))
def test_scans_recorded_and_replayed_bit_for_bit(runs, which, tmp_path):
    trace, masses = runs[which]
    n = len(trace)
    assert n > 20
    assert trace.laser_ranges_m.shape == (n, 90) and trace.laser_poses.shape == (n, 3)
    assert np.isfinite(trace.laser_ranges_m).any() and np.isinf(trace.laser_ranges_m).any()
    trace.save(tmp_path / "t.npz")
    back = Trace.load(tmp_path / "t.npz")
    assert np.array_equal(back.laser_ranges_m, trace.laser_ranges_m)
    assert np.array_equal(replay_grid(back).copy_masses(), masses)  # the laser's update too


def test_without_the_scans_the_replay_is_not_the_run(runs):
    # What the scans add: the grid replayed from the sonars alone differs from the run's.
    import dataclasses

    trace, masses = runs["beside"]
    bare = dataclasses.replace(trace, laser_poses=None, laser_ranges_m=None)
    assert not np.array_equal(replay_grid(bare).copy_masses(), masses)


def test_drift_fuses_scans_where_the_robot_believes(runs):
    trace, _ = runs["drift"]
    # the laser sits at the robot's centre: its fused pose is the believed pose
    assert np.array_equal(trace.laser_poses, trace.estimated_poses)
    assert not np.array_equal(trace.laser_poses, trace.robot_poses)


def test_an_ordinary_trace_has_no_laser_keys():
    data = {k: v for k, v in ROOM.items() if k != "laser"}
    trace, _ = _run(data)
    assert trace.laser_ranges_m is None
    assert not any(k.startswith("laser") for k in trace.arrays())


@pytest.mark.parametrize("which", list(WORLDS))
def test_sensed_again_with_the_worlds_seed_gives_the_recorded_scans(runs, which):
    trace, masses = runs[which]
    world = trace.to_world()
    again = resense_all(trace, world)
    assert np.array_equal(again.laser_ranges_m, trace.laser_ranges_m)
    assert np.array_equal(again.laser_poses, trace.laser_poses)
    assert np.array_equal(again.ranges_m, trace.ranges_m)
    # compare --replay's evaluation fuses them as the run did
    assert np.array_equal(evaluate_replay(trace, world, every=None).masses, masses)


def _rewrite(src, dst, *, drop=(), **members):
    with np.load(src, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if k not in drop}
    arrays.update(members)
    np.savez_compressed(dst, **arrays)
    return dst


@pytest.mark.parametrize(("change", "says"), [
    ({"drop": ("laser_poses",)}, "laser_poses: missing beside laser_ranges_m"),
    ({"drop": ("laser_ranges_m",)}, "laser_ranges_m: missing beside laser_poses"),
    ({"laser_ranges_m": "nan"}, "laser_ranges_m: holds NaN"),
    ({"laser_ranges_m": "zero"}, "laser_ranges_m: holds a range of 0 m"),
    ({"laser_ranges_m": "negative"}, "laser_ranges_m: holds a value below 0"),
    ({"laser_ranges_m": "beams"}, "89 beams per scan, but the trace's world has a laser of 90"),
    ({"laser_ranges_m": "short"}, "along axis 0, but robot_poses has"),
    ({"laser_poses": "inf"}, "laser_poses: holds an infinity"),
    ({"laser_ranges_m": "int"}, "laser_ranges_m: expected an array (n, b) of floating-point"),
])
def test_bad_scans_refused_on_load_one_line(runs, tmp_path, change, says):
    trace, _ = runs["beside"]
    src = tmp_path / "t.npz"
    trace.save(src)
    lr, lp = trace.laser_ranges_m.copy(), trace.laser_poses.copy()
    kind = next(iter(change.values()))
    members = {}
    if "drop" in change:
        _rewrite(src, tmp_path / "bad.npz", drop=change["drop"])
    else:
        key = next(iter(change))
        if key == "laser_poses":
            lp[3, 1] = np.inf
            members["laser_poses"] = lp
        else:
            lr = {"nan": lambda a: np.where(np.arange(a.size).reshape(a.shape) == 5, np.nan, a),
                  "zero": lambda a: np.where(np.arange(a.size).reshape(a.shape) == 5, 0.0, a),
                  "negative": lambda a: -a,
                  "beams": lambda a: a[:, 1:],
                  "short": lambda a: a[1:],
                  "int": lambda a: np.ones(a.shape, dtype=np.int64)}[kind](lr)
            members["laser_ranges_m"] = lr
        _rewrite(src, tmp_path / "bad.npz", **members)
    r = robosim("replay", "bad.npz", "--html", "r.html", cwd=tmp_path)
    one_line_error(r, "bad.npz", says)
    assert not (tmp_path / "r.html").exists()


def test_scans_of_a_world_without_a_laser_refused(runs, tmp_path):
    trace, _ = runs["beside"]
    trace.save(tmp_path / "t.npz")
    w = {k: v for k, v in trace.world.items() if k != "laser"}
    _rewrite(tmp_path / "t.npz", tmp_path / "bad.npz", world_json=np.array(json.dumps(w)))
    r = robosim("replay", "bad.npz", "--html", "r.html", cwd=tmp_path)
    one_line_error(r, "bad.npz: laser_ranges_m: 90 beams per scan, but the trace's world has "
                      "no laser")
