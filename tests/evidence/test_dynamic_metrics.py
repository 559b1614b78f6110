"""The metrics of a changing world on hand-made maps and on a synthetic moving disc."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim.evidence import metrics
from robosim.evidence.adapt import MOVING
from robosim.evidence.base import EMPTY, OBSTACLE, UNKNOWN
from robosim.evidence.metrics import FREE, OCCUPIED

E_, O_, U_, M_ = EMPTY, OBSTACLE, UNKNOWN, MOVING


def _case():
    # 2 x 4 cells. Walls in column 0; a mover now in (0, 2); it held (0, 2), (0, 3) and (1, 3)
    # in the last seconds.
    truth = np.array([[OCCUPIED, FREE, FREE, FREE], [OCCUPIED, FREE, FREE, FREE]], np.int8)
    now = np.zeros((2, 4), bool)
    now[0, 2] = True
    recent = now.copy()
    recent[0, 3] = recent[1, 3] = True
    labels = np.array([[O_, O_, M_, M_], [E_, U_, M_, O_]], np.int8)
    return truth, now, recent, labels


def test_dynamic_metrics_on_a_hand_made_map():
    truth, now, recent, labels = _case()
    decisions = np.where(labels == M_, O_, labels).astype(np.int8)
    # Decided obstacle: (0,0) wall, (0,1) ghost, (0,2) mover, (0,3) ghost (left), (1,2) ghost,
    # (1,3) ghost: 4 ghosts of 6.
    assert metrics.ghost_rate(decisions, truth, now) == pytest.approx(4 / 6)
    assert metrics.mover_recall(labels, now) == 1.0  # (0, 2) is moving
    assert metrics.mover_recall(np.where(labels == M_, E_, labels), now) == 0.0
    # Moving: (0,2) (0,3) (1,2); recent: (0,2) (0,3) (1,3).
    assert metrics.moving_precision(labels, recent) == pytest.approx(2 / 3)
    assert metrics.moving_recall(labels, recent) == pytest.approx(2 / 3)
    assert math.isnan(metrics.moving_precision(decisions, recent))  # nothing labelled
    assert math.isnan(metrics.ghost_rate(np.full((2, 4), U_, np.int8), truth, now))
    with pytest.raises(ValueError, match="shape"):
        metrics.mover_recall(labels, now[:, :3])


def test_wall_metrics_leave_out_the_cells_movers_held():
    truth, now, recent, _ = _case()
    m = np.tile([0.0, 0.0, 1.0], (2, 4, 1))
    m[:, 0] = (0.0, 1.0, 0.0)  # the walls, right
    m[:, 1] = (1.0, 0.0, 0.0)  # free, right
    m[0, 2] = m[0, 3] = m[1, 3] = (0.0, 1.0, 0.0)  # the mover and its trail: not scored
    w = metrics.wall_metrics(m, truth, recent)
    assert w["accuracy"] == 1.0 and w["false_obstacle_rate"] == 0.0
    assert w["n_free"] + w["n_occupied"] == 5
    full = metrics.map_metrics(m, truth)
    assert full["false_obstacle_rate"] > 0.0  # scored on every cell, the trail is a wall


def test_dynamic_metrics_combine_them():
    truth, now, recent, labels = _case()
    m = np.tile([0.0, 0.0, 1.0], (2, 4, 1))
    m[labels == O_] = (0.0, 1.0, 0.0)
    m[labels == M_] = (0.0, 0.9, 0.1)
    m[labels == E_] = (1.0, 0.0, 0.0)
    out = metrics.dynamic_metrics(m, labels, truth, now, recent)
    assert tuple(out) == metrics.DYNAMIC_METRIC_NAMES
    assert out["ghost_rate"] == pytest.approx(4 / 6)
    assert out["moving_precision"] == pytest.approx(2 / 3)


def _mover_world(*, movers: bool = True, **grid):
    from robosim.world import world_from_dict

    disc = {"radius": 0.3, "path": [[2.0, 3.0], [6.0, 3.0]], "speed": 0.5}
    return world_from_dict({
        "name": "a disc crossing", "arena": {"width": 8.0, "height": 4.0},
        "start": {"x": 1.0, "y": 1.0, "heading": 0}, "goal": {"x": 7.0, "y": 1.0},
        "movers": [disc] if movers else [], "grid": {"cell_size": 0.2, **grid},
        "controller": {"type": "planner"}})


def test_mover_masks_hold_the_disc_now_and_its_last_two_seconds():
    from robosim.sim.evaluation import RECENT_S, mover_masks
    from robosim.sim.simulation import make_grid

    w = _mover_world()
    g = make_grid(w)
    now, recent = mover_masks(w, g, 5.0)  # the disc's centre at x = 4.5 m, from x = 3.5 m
    cols_now, cols_recent = np.nonzero(now.any(0))[0], np.nonzero(recent.any(0))[0]
    assert now.sum() > 0 and np.all(recent[now])
    width_m = (cols_recent.max() - cols_recent.min() - (cols_now.max() - cols_now.min())) * 0.2
    assert width_m == pytest.approx(0.5 * RECENT_S, abs=0.2 + 1e-9)
    assert cols_recent.max() == cols_now.max()  # moving toward +x: the past lies behind it


def test_world_map_metrics_score_a_run_among_movers():
    from robosim.sim.evaluation import mover_masks, world_map_metrics
    from robosim.sim.simulation import Simulation
    from robosim.world.truth import grid_truth

    w = _mover_world(conflict_kinds=True, forget=0.2)
    sim = Simulation(w, track_conflict=True)
    for _ in range(60):
        sim.advance()
    truth = grid_truth(w, sim.grid)
    out = world_map_metrics(w, sim.grid, sim.time_s, truth)
    assert set(metrics.DYNAMIC_METRIC_NAMES) <= set(out)
    assert 0.0 <= out["ghost_rate"] <= 1.0 and 0.0 <= out["mover_recall"] <= 1.0
    _, recent = mover_masks(w, sim.grid, sim.time_s)
    assert out["n_free"] + out["n_occupied"] + out["n_unobservable"] == (
        sim.grid.shape[0] * sim.grid.shape[1] - recent.sum())
    # Without movers the static metrics are the grid's, unchanged.
    plain_w = _mover_world(movers=False)
    s2 = Simulation(plain_w)
    for _ in range(5):
        s2.advance()
    t2 = grid_truth(plain_w, s2.grid)
    assert world_map_metrics(plain_w, s2.grid, s2.time_s, t2) == metrics.grid_metrics(s2.grid, t2)


def test_a_replayed_trace_reproduces_an_adaptive_run_bit_for_bit():
    from robosim.sim.simulation import run
    from robosim.sim.trace import TraceRecorder, replay_grid

    w = _mover_world(conflict_kinds=True, forget=0.3)
    rec = TraceRecorder()
    run(w, on_step=rec)
    live = rec.sim.grid
    again = replay_grid(rec.trace())
    assert again.masses.tobytes() == live.masses.tobytes()
    assert again.conflict_eo.tobytes() == live.conflict_eo.tobytes()


def test_run_metrics_among_movers_print_the_changing_worlds_rates(tmp_path):
    import json

    import yaml

    from tests._cli import robosim

    world = {
        "name": "a disc crossing", "arena": {"width": 8.0, "height": 4.0},
        "start": {"x": 1.0, "y": 1.0, "heading": 0}, "goal": {"x": 7.0, "y": 1.0},
        "movers": [{"radius": 0.3, "path": [[2.0, 3.0], [6.0, 3.0]], "speed": 0.5}],
        "grid": {"cell_size": 0.2, "conflict_kinds": True}, "limits": {"max_time": 5.0}}
    (tmp_path / "w.yaml").write_text(yaml.safe_dump(world))
    ran = robosim("run", str(tmp_path / "w.yaml"), "--metrics", "--json")
    assert ran.returncode == 0, ran.stderr
    out = json.loads(ran.stdout)
    for key in metrics.DYNAMIC_METRIC_NAMES:
        assert key in out
    world.pop("movers")
    (tmp_path / "w.yaml").write_text(yaml.safe_dump(world))
    plain = json.loads(robosim("run", str(tmp_path / "w.yaml"), "--metrics", "--json").stdout)
    assert "ghost_rate" not in plain and "coverage" in plain
