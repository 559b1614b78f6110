"""Map metrics: each on hand-made masses and truths worked by hand; the compiled pass against the
numpy functions; the grid's recorded conflict against the fusions it made."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim.evidence import metrics as mx
from robosim.evidence.base import decide
from robosim.evidence.grid import EvidenceGrid, beam_masses
from robosim.evidence.metrics import FREE, OCCUPIED, UNOBSERVABLE

F, O, X = FREE, OCCUPIED, UNOBSERVABLE  # noqa: E741 -- short names for the tables below

# A 2 x 3 map, worked by hand below. Decisions: E, U, E / O, E, O.
TRUTH = np.array([[F, F, O],
                  [O, X, F]], dtype=np.int8)
MASSES = np.array([[(0.8, 0.1, 0.1), (0.0, 0.0, 1.0), (0.6, 0.2, 0.2)],
                   [(0.1, 0.7, 0.2), (0.9, 0.0, 0.1), (0.2, 0.5, 0.3)]])
# BetP(O) = m_O + m_U / 2 of the five free or occupied cells, and whether each is occupied.
P = np.array([0.15, 0.5, 0.3, 0.8, 0.65])
Y = np.array([0, 0, 1, 1, 0])


def test_each_metric_by_hand():
    d = decide(MASSES)
    np.testing.assert_array_equal(d, [[0, 2, 0], [1, 0, 1]])
    # 3 free cells, 2 of them decided (one empty, one obstacle).
    assert mx.coverage(d, TRUTH) == pytest.approx(2 / 3)
    # Decided cells that are free or occupied: (0,0) E right, (0,2) E wrong, (1,0) O right,
    # (1,2) O wrong: 2 of 4.
    assert mx.accuracy(d, TRUTH) == pytest.approx(0.5)
    # 2 occupied cells, one decided empty.
    assert mx.false_free_rate(d, TRUTH) == pytest.approx(0.5)
    assert mx.unobservable_decided_empty(d, TRUTH) == 1
    # 3 free cells, one decided obstacle.
    assert mx.false_obstacle_rate(d, TRUTH) == pytest.approx(1 / 3)
    # (0.15² + 0.5² + 0.7² + 0.2² + 0.65²) / 5 = (0.0225 + 0.25 + 0.49 + 0.04 + 0.4225) / 5
    assert mx.brier(MASSES, TRUTH) == pytest.approx(1.225 / 5)
    # -(ln .85 + ln .5 + ln .3 + ln .8 + ln .35) / 5
    by_hand = -(math.log(0.85) + math.log(0.5) + math.log(0.3) + math.log(0.8)
                + math.log(0.35)) / 5
    assert by_hand == pytest.approx(0.666521, abs=1e-6)
    assert mx.log_loss(MASSES, TRUTH) == pytest.approx(by_hand)
    # (0.1 + 1 + 0.2 + 0.2 + 0.3) / 5: the unobservable cell left out.
    assert mx.mean_unknown(MASSES, TRUTH) == pytest.approx(0.36)
    assert mx.mean_conflict(0.3, 4) == pytest.approx(0.075)


def test_the_compiled_pass_agrees_with_the_functions():
    ref = mx.metrics_numpy(MASSES, TRUTH, conflict_sum=0.3, fusions=4)
    got = mx.map_metrics(MASSES, TRUTH, conflict_sum=0.3, fusions=4)
    for k in mx.METRIC_NAMES:
        assert got[k] == pytest.approx(ref[k], abs=1e-12), k
    assert (got["n_free"], got["n_occupied"], got["n_unobservable"]) == (3, 2, 1)
    rng = np.random.default_rng(0)
    for _ in range(20):
        shape = tuple(rng.integers(1, 30, 2))
        raw = rng.random((*shape, 3)) ** 3  # skewed: many near-certain cells
        raw[rng.random(shape) < 0.3] = (0.0, 0.0, 1.0)  # vacuous cells take the shortcut
        raw[rng.random(shape) < 0.1] = (0.0, 1.0, 0.0)  # certain cells hit the clip
        m = raw / raw.sum(axis=-1, keepdims=True)
        t = rng.integers(0, 3, shape).astype(np.int8)
        ref = mx.metrics_numpy(m, t, conflict_sum=1.5, fusions=7)
        got = mx.map_metrics(m, t, conflict_sum=1.5, fusions=7)
        for k in mx.METRIC_NAMES:
            if math.isnan(ref[k]):
                assert math.isnan(got[k]), k
            else:
                assert got[k] == pytest.approx(ref[k], rel=1e-12, abs=1e-12), k


def test_edge_cases_give_nan_not_errors():
    m = np.tile([0.0, 0.0, 1.0], (2, 2, 1))
    t = np.full((2, 2), UNOBSERVABLE, dtype=np.int8)
    got = mx.map_metrics(m, t)
    assert math.isnan(got["coverage"]) and math.isnan(got["false_free_rate"])
    assert math.isnan(got["brier"]) and math.isnan(got["mean_conflict"])
    assert got["unobservable_decided_empty"] == 0
    # A map that knows nothing: Brier 1/4, log loss ln 2, unknown mass 1, nothing decided.
    t = np.array([[F, O], [F, F]], dtype=np.int8)
    got = mx.map_metrics(m, t)
    assert got["brier"] == 0.25 and got["log_loss"] == pytest.approx(math.log(2))
    assert got["mean_unknown"] == 1.0 and got["coverage"] == 0.0
    assert math.isnan(got["accuracy"])
    with pytest.raises(ValueError, match="truth: expected shape"):
        mx.map_metrics(m, t[:1])


def test_a_certain_wrong_cell_costs_the_clipped_loss():
    m = np.array([[(1.0, 0.0, 0.0)]])
    t = np.array([[O]], dtype=np.int8)
    assert mx.log_loss(m, t) == pytest.approx(-math.log(mx.LOG_LOSS_EPS))
    assert mx.map_metrics(m, t)["log_loss"] == pytest.approx(-math.log(mx.LOG_LOSS_EPS))


@pytest.mark.parametrize("rule", ["dsmh", "dempster", "pcr5", "logodds"])
def test_recorded_conflict_is_the_sum_over_fusions_and_masses_are_unchanged(rule):
    rng = np.random.default_rng(3)
    n = 40
    poses = np.column_stack([rng.uniform(1, 5, n), rng.uniform(1, 5, n),
                             rng.uniform(-math.pi, math.pi, n)])
    ranges = rng.uniform(0.3, 4.0, n)
    ranges[::7] = math.inf  # a few readings with no echo
    kw = {"width_m": 6.0, "height_m": 6.0, "cell_size_m": 0.25, "rule": rule}
    plain, tracked = EvidenceGrid(**kw), EvidenceGrid(**kw, track_conflict=True)
    assert math.isnan(plain.conflict_sum)
    expected = 0.0
    mdl = tracked.model
    for k in range(n):
        # The conflict each fusion meets, from the cells and sensor masses the update uses.
        rows, cols, me, mo = beam_masses(
            tracked.x_min_m, tracked.y_min_m, tracked.cell_size_m, *tracked.shape,
            poses[k, 0], poses[k, 1], poses[k, 2], ranges[k], mdl.eps_m,
            0.5 * mdl.divergence_rad, mdl.max_range_m, tracked.kappa, False, False,
            tracked.kappa_no_echo)
        prev = tracked.masses[rows, cols]
        expected += float(np.sum(prev[:, 0] * mo + prev[:, 1] * me))
        plain.update(poses[k:k + 1], ranges[k:k + 1])
        tracked.update(poses[k:k + 1], ranges[k:k + 1])
    assert tracked.conflict_sum == pytest.approx(expected, rel=1e-12)
    assert tracked.conflict_sum > 0
    assert plain.masses.tobytes() == tracked.masses.tobytes()
    assert plain.updates == tracked.updates
    got = mx.grid_metrics(tracked, np.zeros(tracked.shape, dtype=np.int8))
    assert got["mean_conflict"] == pytest.approx(expected / tracked.updates)
    assert math.isnan(mx.grid_metrics(plain, np.zeros(plain.shape, dtype=np.int8))[
        "mean_conflict"])


def test_numpy_rule_path_records_the_same_conflict():
    from robosim.evidence.base import RULES
    from robosim.evidence.rules import dsmh

    if "dsmh_numpy_for_test" not in RULES:
        RULES.register("dsmh_numpy_for_test", dsmh)
    rng = np.random.default_rng(5)
    n = 30
    poses = np.column_stack([rng.uniform(1, 5, n), rng.uniform(1, 5, n),
                             rng.uniform(-math.pi, math.pi, n)])
    ranges = rng.uniform(0.3, 4.0, n)
    kw = {"width_m": 6.0, "height_m": 6.0, "cell_size_m": 0.25, "track_conflict": True}
    a = EvidenceGrid(**kw, rule="dsmh")
    b = EvidenceGrid(**kw, rule="dsmh_numpy_for_test")
    for k in range(n):
        a.update(poses[k:k + 1], ranges[k:k + 1])
        b.update(poses[k:k + 1], ranges[k:k + 1])
    assert b.conflict_sum == pytest.approx(a.conflict_sum, rel=1e-9)
    np.testing.assert_allclose(b.masses, a.masses, atol=1e-12)


def test_lost_readings_empty_a_closed_box_unless_ignored():
    """With 5% dropout a reading with no echo empties its beam through the
    walls of a closed box, which no echo could reach; ignoring such readings does not."""
    from robosim.sim.evaluation import evaluate
    from robosim.world import world_from_dict

    base = {"name": "box", "arena": {"width": 6.0, "height": 5.0},
            "start": {"x": 1.0, "y": 1.0},
            "walls": [{"points": [[2.6, 1.4], [4.2, 1.4], [4.2, 3.0], [2.6, 3.0]],
                       "closed": True}],
            "sonar": {"dropout": 0.05}, "limits": {"max_time": 30.0}}
    got = {}
    for mode in ("paper", "ignore"):
        w = world_from_dict({**base, "grid": {"cell_size": 0.4, "no_echo": mode}})
        ev = evaluate(w, every=None)
        assert ev.final["n_unobservable"] == 9  # 3 x 3 cells inside the box
        got[mode] = ev.final["unobservable_decided_empty"]
    assert got["paper"] > 0 and got["ignore"] == 0
