"""The sonar pose correction: the compiled match against its numpy twin, the score field, and
poses perturbed from a run's true ones corrected back."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim.sensing.localize import (
    MatchParams,
    compose,
    match_scan,
    match_scan_numpy,
    moved,
    relative,
    score_field,
)


@pytest.mark.parametrize(("arc", "near"), [(1, False), (5, False), (5, True)])
def test_compiled_match_equals_the_numpy_twin(arc, near):
    rng = np.random.default_rng(2)
    field = rng.random((40, 50))
    near_field = rng.random((40, 50))
    params = MatchParams(window_xy_m=0.2, step_xy_m=0.05, window_th_rad=0.05,
                         step_th_rad=0.01)
    for _ in range(5):
        pts = rng.uniform(-3.0, 3.0, (30, arc, 2)) if arc > 1 else rng.uniform(-3, 3, (30, 2))
        prior = (rng.uniform(3.0, 7.0), rng.uniform(3.0, 5.0), rng.uniform(-3.0, 3.0))
        kw = {"field": field, "x_min_m": -0.5, "y_min_m": 0.3, "cell_size_m": 0.2,
              "points_xy": pts, "prior_pose": prior, "params": params}
        if near:
            kw |= {"near_xy": pts * 0.9, "near_field": near_field}
        a, b = match_scan(**kw), match_scan_numpy(**kw)
        np.testing.assert_allclose(a[0], b[0], atol=1e-12)
        np.testing.assert_allclose(a[1:], b[1:], atol=1e-12)
        assert a[1] >= a[2]  # the best is no worse than the prior
        if near:  # the near points count: without them the scores differ
            plain = match_scan(**{k: v for k, v in kw.items() if not k.startswith("near")})
            assert plain[1] != pytest.approx(a[1])


def test_no_points_is_the_prior():
    pose, best, prior = match_scan(field=np.zeros((3, 3)), x_min_m=0.0, y_min_m=0.0,
                                   cell_size_m=1.0, points_xy=np.zeros((0, 2)),
                                   prior_pose=(1.0, 2.0, 0.5), params=MatchParams())
    assert pose == (1.0, 2.0, 0.5) and math.isnan(best) and math.isnan(prior)


def test_score_field_is_betp_spread_to_neighbours():
    m = np.zeros((3, 4, 3))
    m[..., 0] = 1.0  # all empty
    m[1, 1] = (0.0, 1.0, 0.0)
    f = score_field(m)
    assert f[1, 1] == 1.0 and f[0, 1] == pytest.approx(0.7) and f[0, 0] == pytest.approx(0.5)
    assert f[1, 3] == pytest.approx(0.7 * 0.5)  # the border: unknown beyond it
    assert f[2, 2] == pytest.approx(0.5)  # a diagonal neighbour of the obstacle


def test_pose_algebra_round_trips():
    a, b = (1.0, -2.0, 0.7), (0.3, 0.4, -1.1)
    np.testing.assert_allclose(relative(a, compose(a, b)), b, atol=1e-12)
    poses = np.array([[1.0, 2.0, 0.1], [3.0, 1.0, -2.0]])
    back = moved(moved(poses, a, b), b, a)
    np.testing.assert_allclose(back, poses, atol=1e-12)


def test_drifted_poses_are_corrected_back():
    """A run's readings replayed under a systematic odometry error (Stage's model, the largest
    error of its odom_error [0.03, 0.03, 0.05] on x and heading) and mapped from the estimate:
    matched against the map, the final estimate lies far nearer the truth than dead reckoning's,
    and the estimate is nearer along the way too."""
    from perf.bench_localize import replay, truth_run

    w, sim, poses, ranges, _ = truth_run("paper/07")
    err = (0.015, -0.015, 0.025)
    dead = replay(w, sim, poses, ranges, err, correct=False)
    fixed = replay(w, sim, poses, ranges, err, correct=True)
    assert dead["final_m"] > 0.25  # the drift is real
    assert fixed["final_m"] < 0.5 * dead["final_m"]
    assert fixed["mean_m"] < dead["mean_m"]


def test_params_refuse_bad_values():
    for kw in ({"window_xy_m": 0.0}, {"step_th_rad": -1.0}, {"prior_weight": -0.1},
               {"min_points": 0}, {"every_steps": 1.5}, {"map_cell_m": 0.0},
               {"map_eps_m": math.nan}, {"edge_m": -0.1}, {"gain": 0.0},
               {"hold_below_unknown": 1.5}):
        with pytest.raises(ValueError):
            MatchParams(**kw)


def test_localization_sonar_corrects_the_belief_in_a_run():
    """``localization: sonar`` is dead reckoning (the same drawn errors as ``odometry``) whose
    belief the corrector moves: after 100 steps the two beliefs differ, the truth the same."""
    from robosim.sensing.localize import SonarLocalization
    from robosim.sim.simulation import Simulation
    from robosim.world.overrides import load_world_with_sets

    sims = {}
    for loc in ("odometry", "sonar"):
        w = load_world_with_sets("paper/07", [("controller.type", "planner"),
                                              ("localization", loc),
                                              ("odometry.error", [0.03, 0.03, 0.05])])
        sim = Simulation(w)
        for _ in range(100):
            sim.advance()
        sims[loc] = sim
    est = sims["sonar"].estimator
    assert isinstance(est, SonarLocalization)
    assert est.scale_error == sims["odometry"].estimator.scale_error
    assert est.corrector is not None and est.corrector.tries >= 15 and est.corrector.applied > 0
    assert sims["sonar"].estimated_pose != sims["odometry"].estimated_pose


def _wall_readings(*, wall_x_m: float, n: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """Sonar poses fanned round (1, 3) facing +x and their ranges to a wall at x = wall_x_m."""
    heads = np.linspace(-0.6, 0.6, n)
    poses = np.stack([np.full(n, 1.0), np.full(n, 3.0), heads], axis=1)
    return poses, (wall_x_m - 1.0) / np.cos(heads)


def _empty_map(cell_m: float = 0.2):
    from robosim.evidence.grid import EvidenceGrid

    return EvidenceGrid(width_m=8.0, height_m=6.0, cell_size_m=cell_m)


def test_corrector_map_takes_the_cell_and_range_error_asked():
    from robosim.sensing.localize import corrector_map

    g = _empty_map(0.8)
    same = corrector_map(g, MatchParams())
    assert same.cell_size_m == 0.8 and same.model == g.model and same.shape == g.shape
    fine = corrector_map(g, MatchParams(map_cell_m=0.1, map_eps_m=0.05))
    assert fine.cell_size_m == 0.1 and fine.shape == (64, 80)  # the 8 x 10 cells of 0.8 m
    assert fine.model.eps_m == 0.05 and fine.model.divergence_rad == g.model.divergence_rad
    assert (fine.x_min_m, fine.y_min_m) == (g.x_min_m, g.y_min_m)


def test_held_cells_keep_the_map_they_were_first_seen_with():
    """With hold_below_unknown, the field a match is scored on keeps a cell as it was when it
    was first known, though later readings (a wall 1 m farther) change the live map."""
    from robosim.sensing.localize import SonarCorrector

    fields = {}
    for hold in (None, 0.5):
        cor = SonarCorrector(_empty_map(), MatchParams(hold_below_unknown=hold, min_points=1,
                                                       every_steps=1))
        for wall in (4.0, 4.0, 5.0, 5.0, 5.0, 5.0, 5.0, 5.0):
            cor.push(*_wall_readings(wall_x_m=wall))
            cor.correct((1.0, 3.0, 0.0))
        pts = np.array([[4.0, 3.0], [5.0, 3.0]])
        f, _, x0, y0 = cor._field(pts)
        j, i = int((4.0 - x0) / 0.2), int((3.0 - y0) / 0.2)
        fields[hold] = f[i, j]  # the first wall's cell
    assert fields[0.5] > 0.9  # held as an obstacle
    assert fields[None] < fields[0.5] - 0.2  # emptied by the later readings in the live map


def test_gain_applies_that_share_of_the_correction():
    """Against a map of a thin wall at x = 4 m, readings that see it 0.1 m nearer move the
    estimate forward; with gain 0.5 by half as much."""
    from robosim.evidence.grid import EvidenceGrid
    from robosim.sensing.localize import SonarCorrector

    m = np.zeros((120, 160, 3))
    m[..., 0] = 1.0  # free
    m[:, 80] = (0.0, 1.0, 0.0)  # the wall: the column of cells [4.0, 4.05) m
    moves = {}
    for gain in (1.0, 0.5):
        g = EvidenceGrid.from_masses(m, cell_size_m=0.05)
        g.updates = 1  # a map made beforehand
        cor = SonarCorrector(g, MatchParams(gain=gain, min_points=1, every_steps=1),
                             learn=False)
        poses, ranges = _wall_readings(wall_x_m=4.025)
        cor.push(poses, ranges - 0.1 / np.cos(poses[:, 2]))  # the robot is 0.1 m ahead
        moves[gain] = np.subtract(cor.correct((1.0, 3.0, 0.0)), (1.0, 3.0, 0.0))
    assert 0.04 < moves[1.0][0] < 0.16
    np.testing.assert_allclose(moves[0.5], 0.5 * moves[1.0], atol=1e-12)


def test_a_map_held_as_given_is_not_fused_into():
    """learn=False (a map made beforehand, as the study's true-pose map): matching leaves the
    map's masses as they were; with learning the same readings change them."""
    from robosim.sensing.localize import SonarCorrector

    for learn in (False, True):
        g = _empty_map()
        g.update(*_wall_readings(wall_x_m=4.0))
        before = g.masses.copy()
        cor = SonarCorrector(g, MatchParams(min_points=1, every_steps=1), learn=learn)
        cor.push(*_wall_readings(wall_x_m=5.0))
        cor.correct((1.0, 3.0, 0.0))
        assert cor.tries == 1
        assert np.array_equal(g.masses, before) is not learn
