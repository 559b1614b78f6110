"""The inverse laser model and the grid's scan update, against the numpy reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim import evidence
from robosim.evidence.grid import EvidenceGrid
from robosim.evidence.laser_model import LaserModel, laser_masses, ray_cells

KERNEL_RULES = ["dsmh", "dempster", "pcr5", "logodds"]


def test_masses_empty_before_the_return_occupied_around_it():
    mdl = LaserModel(eps_m=0.05, free_mass=0.5, occupied_mass=0.9)
    t0 = np.array([0.0, 1.0, 1.9, 1.96, 2.04])
    t1 = np.array([1.0, 1.9, 1.96, 2.04, 2.1])
    m = laser_masses(t0, t1, 2.0, model=mdl, max_range_m=8.0)
    np.testing.assert_allclose(m[:, 0], [0.5, 0.5, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(m[:, 1], [0.0, 0.0, 0.9, 0.9, 0.9])
    np.testing.assert_allclose(m.sum(axis=-1), 1.0)
    beyond = laser_masses(np.array([2.2]), np.array([2.3]), 2.0, model=mdl, max_range_m=8.0)
    np.testing.assert_array_equal(beyond, [[0.0, 0.0, 1.0]])


@pytest.mark.parametrize(("mode", "scale"), [("empty", 1.0), ("discount", 0.25), ("ignore", 0.0)])
def test_no_return_empties_by_its_treatment(mode, scale):
    mdl = LaserModel(free_mass=0.4, no_echo=mode, no_echo_discount=0.25)
    for r in (math.inf, 8.0, 9.0):
        m = laser_masses(np.array([0.0, 7.5]), np.array([0.5, 8.0]), r, model=mdl,
                         max_range_m=8.0)
        np.testing.assert_allclose(m[:, 0], 0.4 * scale)
        np.testing.assert_array_equal(m[:, 1], 0.0)


def test_model_refuses_bad_parameters():
    for kw in ({"eps_m": -0.1}, {"free_mass": 1.5}, {"occupied_mass": -0.1},
               {"no_echo": "paper"}, {"no_echo_discount": 2.0}):
        with pytest.raises(ValueError):
            LaserModel(**kw)
    with pytest.raises(ValueError):
        laser_masses(np.zeros(1), np.ones(1), math.nan, model=LaserModel(), max_range_m=8.0)


@pytest.mark.parametrize("angle", [0.0, 0.3, math.pi / 2, 2.0, math.pi, -2.5, -math.pi / 2, 1e-9])
def test_ray_cells_tile_the_ray_in_order(angle):
    cs = 0.1
    rows, cols, t0, t1 = ray_cells(1.03, 0.97, angle, reach_m=0.747, x_min_m=0.0, y_min_m=0.0,
                                   cell_size_m=cs, shape=(20, 20))
    assert t0[0] == 0.0 and t1[-1] == pytest.approx(0.747)
    np.testing.assert_array_equal(t0[1:], t1[:-1])  # contiguous
    assert np.all(t1 > t0)
    steps = np.abs(np.diff(rows)) + np.abs(np.diff(cols))
    assert np.all((steps >= 1) & (steps <= 2))  # to a neighbour (2: through a corner)
    assert (rows[0], cols[0]) == (9, 10)  # the origin's cell
    ex, ey = 1.03 + 0.747 * math.cos(angle), 0.97 + 0.747 * math.sin(angle)
    assert (rows[-1], cols[-1]) == (math.floor(ey / cs), math.floor(ex / cs))
    assert len(set(zip(rows.tolist(), cols.tolist(), strict=True))) == len(rows)


def _random_scan(rng, n=90):
    angles = np.linspace(-math.pi / 2, math.pi / 2, n)
    ranges = rng.uniform(0.05, 9.0, n)
    ranges[rng.random(n) < 0.2] = math.inf
    return angles, ranges


@pytest.mark.parametrize("rule", KERNEL_RULES)
@pytest.mark.parametrize("no_echo", ["empty", "discount", "ignore"])
def test_compiled_update_equals_the_numpy_reference(rule, no_echo):
    rng = np.random.default_rng(7)
    mdl = LaserModel(no_echo=no_echo)
    kw = {"width_m": 9.0, "height_m": 7.0, "x_min_m": -1.0, "y_min_m": -2.0,
          "cell_size_m": 0.2, "rule": rule, "track_conflict": True}
    a, b = EvidenceGrid(**kw), EvidenceGrid(**kw)
    for _ in range(4):
        pose = (rng.uniform(0.0, 7.0), rng.uniform(-1.0, 4.0), rng.uniform(-math.pi, math.pi))
        angles, ranges = _random_scan(rng)
        na = a.update_scan(pose, angles, ranges, model=mdl, max_range_m=8.0)
        nb = b._update_scan_numpy(*pose, angles, ranges, mdl, 8.0)
        assert na == nb and na > 0
    np.testing.assert_allclose(a.masses, b.masses, atol=1e-12)
    np.testing.assert_array_equal(a.decisions(), b.decisions())
    np.testing.assert_allclose(a.conflict_sum, b.conflict_sum, rtol=1e-9)
    np.testing.assert_array_equal(a.decisions(), evidence.decide(a.masses))


def test_a_wall_is_occupied_the_space_before_it_empty_behind_it_unknown():
    g = EvidenceGrid(width_m=6.0, height_m=4.0, cell_size_m=0.1)
    angles = np.linspace(-0.3, 0.3, 31)
    ranges = 2.08 / np.cos(angles)  # a wall face at x = 3.08 seen from (1.0, 2.0)
    n = g.update_scan((1.0, 2.0, 0.0), angles, ranges, model=LaserModel(), max_range_m=8.0)
    assert n > 0 and g.updates == n
    dec = g.decisions()
    row = 20
    assert dec[row, 30] == evidence.OBSTACLE  # the return, at x = 3.08
    assert dec[row, 31] == evidence.OBSTACLE  # within eps_m (0.05) of it
    assert np.all(dec[row, 10:30] == evidence.EMPTY)
    assert np.all(dec[row, 32:] == evidence.UNKNOWN)


def test_dempster_masses_are_capped_below_one():
    g = EvidenceGrid(width_m=4.0, height_m=4.0, cell_size_m=0.2, rule="dempster")
    mdl = LaserModel(free_mass=1.0, occupied_mass=1.0)
    g.update_scan((0.5, 2.0, 0.0), np.zeros(1), np.array([2.0]), model=mdl, max_range_m=8.0)
    assert g.masses[..., :2].max() <= 0.98 + 1e-12


def test_update_scan_refuses_bad_readings():
    g = EvidenceGrid(width_m=4.0, height_m=4.0)
    mdl = LaserModel()
    with pytest.raises(ValueError, match="ranges_m"):
        g.update_scan((1.0, 1.0, 0.0), np.zeros(2), np.array([1.0, math.nan]), model=mdl,
                      max_range_m=8.0)
    with pytest.raises(ValueError, match="angles"):
        g.update_scan((1.0, 1.0, 0.0), np.zeros(2), np.ones(3), model=mdl, max_range_m=8.0)
    with pytest.raises(ValueError, match="finite"):
        g.update_scan((math.nan, 1.0, 0.0), np.zeros(1), np.ones(1), model=mdl,
                      max_range_m=8.0)
    assert g.updates == 0


@pytest.mark.parametrize("rule", KERNEL_RULES)
def test_compiled_update_keeps_the_conflict_layers_as_the_numpy_reference(rule):
    from robosim.evidence.adapt import AdaptParams

    rng = np.random.default_rng(11)
    mdl = LaserModel()
    opts = AdaptParams(conflict_kinds=True, forget_empty_per_s=0.2, forget_obstacle_per_s=0.4)
    kw = {"width_m": 9.0, "height_m": 7.0, "x_min_m": -1.0, "y_min_m": -2.0,
          "cell_size_m": 0.2, "rule": rule, "adaptive": opts}
    a, b = EvidenceGrid(**kw), EvidenceGrid(**kw)
    for _ in range(6):
        pose = (rng.uniform(0.0, 7.0), rng.uniform(-1.0, 4.0), rng.uniform(-math.pi, math.pi))
        angles, ranges = _random_scan(rng)
        a.age(0.1)
        b.age(0.1)
        na = a.update_scan(pose, angles, ranges, model=mdl, max_range_m=8.0)
        nb = b._update_scan_numpy(*pose, angles, ranges, mdl, 8.0)
        assert na == nb and na > 0
    assert a.conflict_eo.max() > 0.1 and a.conflict_oe.max() > 0.1  # the scans disagree
    np.testing.assert_allclose(a.conflict_eo, b.conflict_eo, atol=1e-12)
    np.testing.assert_allclose(a.conflict_oe, b.conflict_oe, atol=1e-12)
    np.testing.assert_array_equal(a._reached, b._reached)
    np.testing.assert_allclose(a.masses, b.masses, atol=1e-12)
    np.testing.assert_array_equal(a.labels(), b.labels())


@pytest.mark.parametrize("numpy_twin", [False, True])
def test_a_scan_through_a_vacated_cell_labels_it_moving_and_ages_what_it_reached(numpy_twin):
    from robosim.evidence.adapt import MOVING, AdaptParams

    opts = AdaptParams(conflict_kinds=True, forget_empty_per_s=0.5, forget_obstacle_per_s=0.5)
    g = EvidenceGrid(width_m=12.0, height_m=4.0, cell_size_m=0.2, adaptive=opts)
    mdl, angles, pose = LaserModel(), np.zeros(1), (0.5, 2.0, 0.0)

    def scan(r):
        if numpy_twin:
            g._update_scan_numpy(*pose, angles, np.array([r]), mdl, 11.0)
        else:
            g.update_scan(pose, angles, np.array([r]), model=mdl, max_range_m=11.0)

    for _ in range(5):  # something stands 3 m ahead
        g.age(0.1)
        scan(3.0)
    cell = g.cell_of(3.5, 2.0)
    assert g.decisions()[cell] == evidence.OBSTACLE and g.labels()[cell] != MOVING
    g.age(0.1)
    scan(10.0)  # it has gone: the beam passes through to a wall at 10 m
    assert g.conflict_oe[cell] >= opts.moving_threshold and g.labels()[cell] == MOVING
    far = g.cell_of(10.5, 2.0)  # beyond a sonar's reach: aged all the same
    before = g.masses[far][1]
    g.age(1.0)
    assert before > 0.5 and g.masses[far][1] == pytest.approx(before * math.exp(-0.5))
