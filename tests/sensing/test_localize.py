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
               {"map_eps_m": math.nan}, {"edge_m": -0.1}):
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
