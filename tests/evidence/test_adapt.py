"""The grid in a changing world: conflict by kind, forgetting, the moving label."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim import evidence
from robosim.evidence import adapt
from robosim.evidence.adapt import MOVING, AdaptParams
from robosim.evidence.grid import EvidenceGrid, _age, _labels
from robosim.evidence.inverse_model import InverseModel, inverse_model

RULES = ["dsmh", "dempster", "pcr5", "logodds"]
KINDS = AdaptParams(conflict_kinds=True)


def _dirichlet_planes(rng, shape):
    m = rng.dirichlet([0.5, 0.5, 0.5], size=shape)
    m[rng.random(shape) < 0.3] = (0.0, 0.0, 1.0)  # some vacuous cells
    return np.ascontiguousarray(np.moveaxis(m, -1, 0))


def test_conflict_kinds_on_hand_computed_cases():
    prev = np.array([[0.7, 0.1, 0.2], [0.0, 0.9, 0.1], [0.0, 0.0, 1.0]])
    new = np.array([[0.0, 0.6, 0.4], [0.8, 0.0, 0.2], [0.5, 0.5, 0.0]])
    k_eo, k_oe = adapt.conflict_kinds(prev, new)
    np.testing.assert_allclose(k_eo, [0.42, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(k_oe, [0.0, 0.72, 0.0], atol=1e-15)
    # Their sum is the conflict K the rules treat.
    np.testing.assert_allclose(k_eo + k_oe, prev[:, 0] * new[:, 1] + prev[:, 1] * new[:, 0])


def test_a_grid_layer_holds_the_hand_computed_conflict_of_one_reading():
    # One cell known empty (0.8, 0, 0.2) meets the echo band of a reading at its centre:
    # the sensor gives that cell m_O = 1 (kappa 1, d = r), so K_EO = 0.8 * 1 and K_OE = 0.
    g = EvidenceGrid(width_m=2.0, height_m=2.0, cell_size_m=0.2, adaptive=KINDS)
    g._m[:, 5, 7] = (0.8, 0.0, 0.2)
    g.update(np.array([[0.1, 1.1, 0.0]]), np.array([1.4]))  # to the centre (1.5, 1.1)
    assert g.conflict_eo[5, 7] == pytest.approx(0.8, abs=1e-12)
    assert g.conflict_oe[5, 7] == 0.0
    # Seen through next (a longer echo): K_OE = m_O (after the fusion) * the sensor's m_E there.
    m_o = g.masses[5, 7, 1]
    d = 1.4
    lo = 1.9 - g.model.eps_m
    g.update(np.array([[0.1, 1.1, 0.0]]), np.array([1.9]))
    assert g.conflict_oe[5, 7] == pytest.approx(m_o * (1.0 - (d / lo) ** 2), abs=1e-12)
    assert g.conflict_eo[5, 7] == pytest.approx(0.8, abs=1e-12)  # remembered, not added


def _reference(g: EvidenceGrid, pose, r, rule, k_eo, k_oe):
    """The numpy path of one reading: beam cells, inverse model, combine; the layers by
    adapt.conflict_kinds and adapt.remember."""
    m = g.copy_masses()
    mdl = g.model
    rows, cols = g.beam_cells(*pose, reach_m=g.reach_m(r))
    xc, yc = g.cell_center(rows, cols)
    new = inverse_model(np.hypot(xc - pose[0], yc - pose[1]), r, eps=mdl.eps_m,
                        cell_size=g.cell_size_m, kappa=g.kappa, variant=mdl.variant,
                        max_range_m=mdl.max_range_m, no_echo_scale=mdl.no_echo_scale)
    eo, oe = adapt.conflict_kinds(m[rows, cols], new)
    k_eo[rows, cols] = adapt.remember(k_eo[rows, cols], eo)
    k_oe[rows, cols] = adapt.remember(k_oe[rows, cols], oe)
    m[rows, cols] = evidence.combine(m[rows, cols], new, rule)
    return m


@pytest.mark.parametrize("rule", RULES)
def test_compiled_layers_match_the_numpy_reference(rule):
    rng = np.random.default_rng(3)
    g = EvidenceGrid(width_m=8.0, height_m=6.0, cell_size_m=0.25, rule=rule,
                     model=InverseModel(eps_m=0.2), adaptive=KINDS)
    k_eo, k_oe = np.zeros(g.shape), np.zeros(g.shape)
    for _ in range(40):
        pose = (rng.uniform(1, 7), rng.uniform(1, 5), rng.uniform(-np.pi, np.pi))
        r = float(rng.choice([rng.uniform(0.2, 4.0), np.inf]))
        expected = _reference(g, pose, r, rule, k_eo, k_oe)
        g.update(np.array([pose]), np.array([r]))
        np.testing.assert_allclose(g.masses, expected, atol=1e-12, rtol=0)
        np.testing.assert_allclose(g.conflict_eo, k_eo, atol=1e-12, rtol=0)
        np.testing.assert_allclose(g.conflict_oe, k_oe, atol=1e-12, rtol=0)
    assert k_eo.max() > 0.1 and k_oe.max() > 0.1  # the sequence did meet both kinds


def test_the_numpy_update_keeps_the_same_layers_as_the_compiled_one():
    rng = np.random.default_rng(5)
    kw = {"width_m": 6.0, "height_m": 6.0, "cell_size_m": 0.3, "adaptive": KINDS}
    compiled, plain = EvidenceGrid(**kw), EvidenceGrid(**kw)
    poses = np.column_stack([rng.uniform(1, 5, 60), rng.uniform(1, 5, 60),
                             rng.uniform(-np.pi, np.pi, 60)])
    ranges = rng.uniform(0.3, 3.5, 60)
    compiled.update(poses, ranges)
    plain._update_numpy(poses, ranges)
    np.testing.assert_allclose(plain.conflict_eo, compiled.conflict_eo, atol=1e-12, rtol=0)
    np.testing.assert_allclose(plain.conflict_oe, compiled.conflict_oe, atol=1e-12, rtol=0)
    np.testing.assert_allclose(plain.masses, compiled.masses, atol=1e-12, rtol=0)


@pytest.mark.parametrize("forget, kinds", [(True, True), (True, False), (False, True)])
def test_age_kernel_matches_its_numpy_twin(forget, kinds):
    rng = np.random.default_rng(8)
    for _ in range(20):
        planes = _dirichlet_planes(rng, (7, 9))
        k_eo, k_oe = rng.random((7, 9)), rng.random((7, 9))
        a_e, a_o, c = rng.uniform(0.2, 1.0, 3)
        dec = np.full((7, 9), 2, np.int8)
        p2, ke2, ko2 = planes.copy(), k_eo.copy(), k_oe.copy()
        want = adapt.age_numpy(p2, ke2, ko2, a_empty=a_e, a_obstacle=a_o, c=c, forget=forget)
        _age(planes, dec, k_eo, k_oe, a_e, a_o, c, forget, kinds, 0, 6, 0, 8)
        np.testing.assert_allclose(planes, p2, atol=1e-15, rtol=0)
        if forget:
            np.testing.assert_array_equal(dec, want)
        if kinds:
            np.testing.assert_array_equal(k_eo, ke2)
            np.testing.assert_array_equal(k_oe, ko2)


def test_labels_kernel_matches_its_numpy_twin():
    rng = np.random.default_rng(9)
    dec = rng.integers(0, 3, (30, 40)).astype(np.int8)
    k_eo, k_oe = rng.random((30, 40)) * 0.6, rng.random((30, 40)) * 0.6
    out = np.empty_like(dec)
    _labels(dec, k_eo, k_oe, 0.3, out)
    want = adapt.labels_numpy(dec, k_eo, k_oe, threshold=0.3)
    np.testing.assert_array_equal(out, want)
    assert 0 < np.count_nonzero(out == MOVING) < out.size


def test_discounting_formulas():
    m = np.array([0.5, 0.3, 0.2])
    a = math.exp(-0.4)
    d = adapt.discount(m, a_empty=a, a_obstacle=a)
    np.testing.assert_allclose(d, [a * 0.5, a * 0.3, 1.0 - a * (1.0 - 0.2)], atol=1e-15)
    # Contextual: the obstacle mass alone forgotten.
    d = adapt.discount(m, a_empty=1.0, a_obstacle=0.5)
    np.testing.assert_allclose(d, [0.5, 0.15, 0.35], atol=1e-15)
    p = AdaptParams(forget_empty_per_s=0.1, forget_obstacle_per_s=0.5, half_life_s=2.0)
    assert p.factors(2.0) == pytest.approx((math.exp(-0.2), math.exp(-1.0), 0.5))


def test_age_forgets_a_grid_toward_ignorance_and_decays_its_layers():
    opts = AdaptParams(conflict_kinds=True, forget_empty_per_s=0.5, forget_obstacle_per_s=0.5,
                       half_life_s=1.0)
    g = EvidenceGrid(width_m=6.0, height_m=6.0, cell_size_m=0.2, adaptive=opts)
    pose = np.array([[1.0, 3.0, 0.0]])
    g.update(pose, np.array([2.0]))
    g.update(pose, np.array([3.0]))  # seen through the first echo: K_OE there
    before, k_before = g.copy_masses(), g.conflict_oe.copy()
    assert k_before.max() > 0.3
    g.age(2.0)
    a = math.exp(-1.0)
    np.testing.assert_allclose(g.masses[..., :2], a * before[..., :2], atol=1e-15)
    np.testing.assert_allclose(g.masses.sum(-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(g.conflict_oe, 0.25 * k_before, atol=1e-15)
    np.testing.assert_array_equal(g.decisions(), evidence.decide(g.masses))
    with pytest.raises(ValueError, match="dt_s"):
        g.age(-1.0)


def test_age_with_the_options_off_changes_nothing():
    g = EvidenceGrid(width_m=4.0, height_m=4.0, cell_size_m=0.2)
    g.update(np.array([[0.5, 2.0, 0.0]]), np.array([2.5]))
    before = g.copy_masses()
    g.age(10.0)
    assert g.copy_masses().tobytes() == before.tobytes()
    with pytest.raises(ValueError, match="conflict_kinds"):
        _ = g.conflict_eo
    np.testing.assert_array_equal(g.labels(), g.decisions())


def _see_cell_occupied_then_through(rule, opts, *, occupied_steps, clear_steps, dt_s=0.1):
    """A sonar at (0.5, 1.1) looking along +x at a cell centred 2 m away: echoes from the
    cell for ``occupied_steps`` control steps (a mover stands there), then echoes from a wall
    3.5 m away (it has left) for ``clear_steps``; the grid aged by ``dt_s`` before each
    reading. Returns the grid and the cell."""
    g = EvidenceGrid(width_m=5.0, height_m=2.2, cell_size_m=0.2, rule=rule,
                     model=InverseModel(eps_m=0.1), adaptive=opts)
    pose = np.array([[0.5, 1.1, 0.0]])
    row, col = (int(v) for v in g.cell_of(2.5, 1.1))
    for k in range(occupied_steps + clear_steps):
        g.age(dt_s)
        g.update(pose, np.array([2.0 if k < occupied_steps else 3.5]))
    return g, (row, col)


@pytest.mark.parametrize("rule", ["dempster", "dsmh"])
def test_a_vacated_cell_returns_to_empty_with_forgetting(rule):
    forget = AdaptParams(forget_empty_per_s=0.2, forget_obstacle_per_s=0.2)
    g, cell = _see_cell_occupied_then_through(rule, forget, occupied_steps=300, clear_steps=100)
    assert g.decisions()[cell] == evidence.EMPTY


def test_a_vacated_cell_stays_obstacle_under_dempster_without_forgetting():
    # Seen occupied long enough, Dempster's cell is certain (m_O = 1: the other masses shrink
    # geometrically to below kernels.TINY), and no later reading can revise it.
    g, cell = _see_cell_occupied_then_through("dempster", None, occupied_steps=300,
                                              clear_steps=100)
    assert g.masses[cell][1] == 1.0
    assert g.decisions()[cell] == evidence.OBSTACLE


def _moving_disc_run(opts, *, rule="dsmh"):
    """A ring of 16 sonars at the centre of a 6 m arena whose echoes come from a disc of radius
    0.3 m circling at 1.5 m from the centre (0.5 m/s), else from the arena's wall 2.9 m away:
    the ranges by exact geometry, 20 s at 10 Hz. Returns the grid and the disc's cells over the
    last 2 s, the disc's cells now, and the cells the disc never held."""
    g = EvidenceGrid(width_m=6.0, height_m=6.0, cell_size_m=0.2, rule=rule,
                     model=InverseModel(eps_m=0.1, divergence_rad=math.radians(15)),
                     adaptive=opts)
    headings = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
    cx = cy = 3.0
    rows, cols = np.indices(g.shape)
    xc, yc = g.cell_center(rows, cols)
    ever = np.zeros(g.shape, bool)
    recent: list[np.ndarray] = []
    now = None
    dt = 0.1
    for k in range(200):
        phi = 0.5 / 1.5 * k * dt
        dx, dy = cx + 1.5 * math.cos(phi), cy + 1.5 * math.sin(phi)
        poses = np.column_stack([np.full(16, cx), np.full(16, cy), headings])
        ranges = np.full(16, 2.9)
        for s, th in enumerate(headings):  # the ray's first hit on the disc
            ux, uy = math.cos(th), math.sin(th)
            px, py = dx - cx, dy - cy
            along = px * ux + py * uy
            perp2 = px * px + py * py - along * along
            if along > 0 and perp2 < 0.3 ** 2:
                ranges[s] = along - math.sqrt(0.3 ** 2 - perp2)
        g.age(dt)
        g.update(poses, ranges)
        now = np.hypot(xc - dx, yc - dy) < 0.3 + 0.1
        ever |= now
        recent = ([*recent, now])[-20:]
    return g, np.logical_or.reduce(recent), now, ~ever


def test_the_moving_label_marks_a_moving_disc_and_not_the_wall():
    opts = AdaptParams(conflict_kinds=True, forget_empty_per_s=0.1, forget_obstacle_per_s=0.1)
    g, recent, now, never = _moving_disc_run(opts)
    lab = g.labels()
    moving = lab == MOVING
    assert moving.any()
    # Every moving cell is one the disc held in the last 2 s or beside it (within a cell).
    near = recent.copy()
    near[1:, :] |= recent[:-1, :]
    near[:-1, :] |= recent[1:, :]
    near[:, 1:] |= recent[:, :-1]
    near[:, :-1] |= recent[:, 1:]
    assert np.count_nonzero(moving & near) >= 0.8 * np.count_nonzero(moving)
    assert np.count_nonzero(moving & recent) >= 0.25 * np.count_nonzero(recent)
    # The wall's echo band (seen the same way every step) is never moving.
    wall_band = never & (np.hypot(*(np.subtract(g.cell_center(*np.indices(g.shape)), 3.0)))
                         > 2.6)
    assert not np.any(moving & wall_band)
    # The decisions are the paper's three, untouched by the label.
    assert set(np.unique(g.decisions())) <= {0, 1, 2}


def _world(**grid):
    from robosim.world import world_from_dict

    return world_from_dict({"name": "t", "arena": {"width": 4.0, "height": 4.0},
                            "start": {"x": 1.0, "y": 1.0}, "grid": grid})


def test_world_grid_keys_make_the_grid_adaptive():
    from robosim.sim.simulation import make_grid

    assert make_grid(_world()).adaptive == AdaptParams()  # off by default
    g = make_grid(_world(conflict_kinds=True, forget=0.2, forget_obstacle=0.5,
                         conflict_half_life=3.0, moving_threshold=0.4))
    assert g.adaptive == AdaptParams(conflict_kinds=True, half_life_s=3.0,
                                     forget_empty_per_s=0.2, forget_obstacle_per_s=0.5,
                                     moving_threshold=0.4)


@pytest.mark.parametrize("key, value, match", [
    ("forget", -0.1, "forget"), ("forget_empty", "fast", "forget_empty"),
    ("conflict_half_life", 0.0, "conflict_half_life"), ("moving_threshold", 1.5,
                                                        "moving_threshold"),
    ("conflict_kind", True, "conflict_kinds"),  # a misspelt key, refused with the right name
])
def test_bad_grid_keys_are_refused_by_name(key, value, match):
    from robosim.errors import WorldError

    with pytest.raises(WorldError, match=match):
        _world(**{key: value})


@pytest.mark.parametrize("numpy_path", [False, True])
def test_age_visits_every_cell_readings_reached_and_matches_its_twin_on_the_grid(numpy_path):
    rng = np.random.default_rng(12)
    opts = AdaptParams(conflict_kinds=True, forget_empty_per_s=0.3, forget_obstacle_per_s=0.7)
    g = EvidenceGrid(width_m=30.0, height_m=20.0, cell_size_m=0.25, adaptive=opts)
    poses = np.column_stack([rng.uniform(3, 9, 30), rng.uniform(3, 8, 30),
                             rng.uniform(-np.pi, np.pi, 30)])
    ranges = rng.uniform(0.3, 4.5, 30)
    (g._update_numpy if numpy_path else g.update)(poses, ranges)
    i0, i1, j0, j1 = g._reached
    touched = np.argwhere((g.masses[..., 2] < 1.0) | (g.conflict_eo > 0) | (g.conflict_oe > 0))
    assert len(touched) > 100
    assert touched[:, 0].min() >= i0 and touched[:, 0].max() <= i1
    assert touched[:, 1].min() >= j0 and touched[:, 1].max() <= j1
    assert j1 < g.shape[1] - 40  # the box is not the whole grid
    planes, k_eo, k_oe = g.planes.copy(), g.conflict_eo.copy(), g.conflict_oe.copy()
    a_e, a_o, c = opts.factors(0.5)
    want = adapt.age_numpy(planes, k_eo, k_oe, a_empty=a_e, a_obstacle=a_o, c=c, forget=True)
    g.age(0.5)
    np.testing.assert_allclose(g.planes, planes, atol=1e-15, rtol=0)
    np.testing.assert_array_equal(g.decisions(), want)
    np.testing.assert_array_equal(g.conflict_eo, k_eo)
    np.testing.assert_array_equal(g.conflict_oe, k_oe)
