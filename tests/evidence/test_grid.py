"""The evidence grid: transforms, beam-cell selection, fusion against the numpy reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim import evidence, pioneer
from robosim.evidence.grid import EvidenceGrid, _wedge_box
from robosim.evidence.inverse_model import InverseModel, inverse_model
from robosim.geometry import Capsules
from robosim.sensing.base import RingParams
from robosim.sensing.ring import SonarRing

RULES = ["dsmh", "dempster", "pcr5", "logodds"]


def test_starts_vacuous_with_the_right_shape():
    g = EvidenceGrid(width_m=16.0, height_m=12.0)
    assert g.shape == (15, 20)
    np.testing.assert_array_equal(g.copy_masses()[..., 2], 1.0)
    assert np.all(g.decisions() == evidence.UNKNOWN)
    g2 = EvidenceGrid(width_m=3.05, height_m=1.0, x_min_m=-1.0, y_min_m=2.0, cell_size_m=0.1)
    assert g2.shape == (10, 31)


def test_world_cell_transforms_round_trip():
    g = EvidenceGrid(width_m=4.0, height_m=2.0, x_min_m=-1.0, y_min_m=0.5, cell_size_m=0.25)
    rows, cols = np.meshgrid(np.arange(g.shape[0]), np.arange(g.shape[1]), indexing="ij")
    x, y = g.cell_center(rows, cols)
    r2, c2 = g.cell_of(x, y)
    np.testing.assert_array_equal(r2, rows)
    np.testing.assert_array_equal(c2, cols)
    assert g.cell_of(-1.0, 0.5) == (0, 0)
    assert tuple(g.cell_of(-0.76, 0.76)) == (1, 0)


def test_masses_view_is_read_only_and_copy_is_a_copy():
    g = EvidenceGrid(width_m=2.0, height_m=2.0)
    with pytest.raises(ValueError):
        g.masses[0, 0, 0] = 1.0
    c = g.copy_masses()
    c[...] = 0
    assert g.masses[0, 0, 2] == 1.0


def test_planes_are_the_masses_by_plane_read_only():
    g = EvidenceGrid.from_masses(np.random.default_rng(1).dirichlet([1, 1, 1], size=(3, 4)),
                                 cell_size_m=0.5)
    p = g.planes
    assert p.shape == (3, 3, 4) and p.flags.c_contiguous and p is g.planes
    np.testing.assert_array_equal(np.moveaxis(p, 0, -1), g.masses)
    with pytest.raises(ValueError):
        p[0, 0, 0] = 1.0


def _sector_contains(px, py, ox, oy, th, half, reach):
    dx, dy = px - ox, py - oy
    dist = np.hypot(dx, dy)
    ang = np.abs((np.arctan2(dy, dx) - th + np.pi) % (2 * np.pi) - np.pi)
    return (dist <= reach) & ((ang <= half) | (dist == 0))


def test_wedge_box_is_exact_against_dense_sampling():
    rng = np.random.default_rng(1)
    u = np.linspace(0.0, 1.0, 201)
    sx, sy = np.meshgrid(u, u)
    disagree_false_neg = 0
    for _ in range(800):
        ox, oy = rng.uniform(-2, 2, 2)
        th = rng.uniform(-np.pi, np.pi)
        half = math.radians(rng.uniform(0.5, 40))
        reach = rng.uniform(0.3, 3.0)
        x0, y0 = rng.uniform(-3, 3, 2)
        cs = rng.uniform(0.1, 1.0)
        got = _wedge_box(ox, oy, math.cos(th), math.sin(th), math.cos(half), math.sin(half),
                         reach, x0, y0, x0 + cs, y0 + cs)
        inside = _sector_contains(x0 + cs * sx, y0 + cs * sy, ox, oy, th, half, reach)
        if inside.any():
            disagree_false_neg += not got  # a sampled point is covered: must count
        elif got:
            # Covered only by a sliver between samples: a slightly larger sector must find it.
            grown = _sector_contains(x0 + cs * sx, y0 + cs * sy, ox, oy, th,
                                     half + 0.05 * cs / max(reach, 0.1) + 0.02, reach + cs / 20)
            assert grown.any()
    assert disagree_false_neg == 0


def test_row_scan_selects_exactly_the_cells_the_sector_meets():
    # The update scans rows (the sector's slice of each row is convex); it must select the same
    # cells as the exact per-cell test, which the sampling test above checks.
    rng = np.random.default_rng(5)
    for _ in range(300):
        cs = float(rng.choice([0.1, 0.15, 0.8]))
        g = EvidenceGrid(width_m=8.0, height_m=6.0, x_min_m=-1.0, y_min_m=0.5, cell_size_m=cs)
        ox, oy = rng.uniform(-2.0, 8.0), rng.uniform(-0.5, 7.5)
        th = rng.uniform(-np.pi, np.pi)
        if rng.random() < 0.2:
            th = float(rng.choice([0.0, np.pi / 2, np.pi, -np.pi / 2]))  # axis-aligned beams
        half = math.radians(rng.uniform(0.5, 40))
        reach = rng.uniform(0.2, 5.0)
        rows, cols = g.beam_cells(ox, oy, th, reach_m=reach, divergence_rad=2 * half)
        got = set(zip(rows.tolist(), cols.tolist(), strict=True))
        want = set()
        for i in range(g.shape[0]):
            for j in range(g.shape[1]):
                x0, y0 = g.x_min_m + j * cs, g.y_min_m + i * cs
                if _wedge_box(ox, oy, math.cos(th), math.sin(th), math.cos(half),
                              math.sin(half), reach, x0, y0, x0 + cs, y0 + cs):
                    want.add((i, j))
        assert got == want, (got - want, want - got)


def test_narrow_beam_reaches_the_coarse_cells_it_crosses():
    g = EvidenceGrid(width_m=8.0, height_m=8.0, cell_size_m=0.8)
    # A 2° beam along y = 4.0 exactly (a cell boundary): no cell centre lies in it, yet it crosses
    # the cells on both sides of the boundary.
    rows, cols = g.beam_cells(0.5, 4.0, 0.0, reach_m=4.0, divergence_rad=math.radians(2.0))
    got = set(zip(rows.tolist(), cols.tolist(), strict=True))
    # The boundary y = 4.0 lies between rows 4 and 5; the beam runs to x = 4.5 (columns 0-5).
    assert got == {(r, c) for r in (4, 5) for c in range(6)}
    # Cell centres: none within 1° of the axis, so a centre test would find nothing.
    xc, yc = g.cell_center(rows, cols)
    assert np.all(np.abs(np.degrees(np.arctan2(yc - 4.0, xc - 0.5))) > 1.0)


def _reference_update(g0: EvidenceGrid, pose, r, rule):
    """The numpy path: cells from beam_cells, masses from sonar.inverse_model, evidence.combine."""
    m = g0.copy_masses()
    mdl = g0.model
    rows, cols = g0.beam_cells(*pose, reach_m=g0.reach_m(r))
    xc, yc = g0.cell_center(rows, cols)
    d = np.hypot(xc - pose[0], yc - pose[1])
    new = inverse_model(d, r, eps=mdl.eps_m, cell_size=g0.cell_size_m, kappa=g0.kappa,
                        variant=mdl.variant, max_range_m=mdl.max_range_m,
                        no_echo_scale=mdl.no_echo_scale)
    m[rows, cols] = evidence.combine(m[rows, cols], new, rule)
    return m


@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("no_echo, discount", [("paper", 0.5), ("discount", 0.3),
                                               ("ignore", 0.5)])
def test_no_echo_treatments_match_the_numpy_reference(rule, no_echo, discount):
    rng = np.random.default_rng(11)
    mdl = InverseModel(eps_m=0.2, no_echo=no_echo, no_echo_discount=discount)
    g = EvidenceGrid(width_m=10.0, height_m=8.0, cell_size_m=0.4, rule=rule, model=mdl)
    for _ in range(30):
        pose = (rng.uniform(1, 9), rng.uniform(1, 7), rng.uniform(-np.pi, np.pi))
        r = float(rng.choice([rng.uniform(0.15, 4.9), np.inf]))
        expected = _reference_update(g, pose, r, rule)
        before = g.copy_masses()
        g.update(np.array([pose]), np.array([r]))
        np.testing.assert_allclose(g.masses, expected, atol=1e-12, rtol=0)
        if no_echo == "ignore" and math.isinf(r):
            assert g.masses.tobytes() == before.tobytes()  # nothing fused


def test_a_discounted_no_echo_reading_commits_that_share_of_the_empty_mass():
    pose, r = np.array([[1.0, 4.0, 0.0]]), np.array([np.inf])
    paper = EvidenceGrid(width_m=8.0, height_m=8.0, cell_size_m=0.4)
    disc = EvidenceGrid(width_m=8.0, height_m=8.0, cell_size_m=0.4,
                        model=InverseModel(no_echo="discount", no_echo_discount=0.25))
    paper.update(pose, r)
    disc.update(pose, r)
    # From vacuous cells every rule but log-odds returns the sensor's masses.
    np.testing.assert_allclose(disc.masses[..., 0], 0.25 * paper.masses[..., 0], atol=1e-15)
    assert np.all(disc.masses[..., 1] == 0.0) and paper.masses[..., 0].max() > 0.9
    with pytest.raises(ValueError, match="no_echo"):
        InverseModel(no_echo="sometimes")
    with pytest.raises(ValueError, match="no_echo_discount"):
        InverseModel(no_echo="discount", no_echo_discount=1.5)


@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("variant", ["corrected", "literal"])
@pytest.mark.parametrize("cell", [0.8, 0.15])
def test_compiled_update_matches_the_numpy_reference(rule, variant, cell):
    rng = np.random.default_rng(7)
    mdl = InverseModel(eps_m=0.2, variant=variant)
    g = EvidenceGrid(width_m=10.0, height_m=8.0, cell_size_m=cell, rule=rule, model=mdl)
    for _ in range(40):
        pose = (rng.uniform(1, 9), rng.uniform(1, 7), rng.uniform(-np.pi, np.pi))
        r = float(rng.choice([rng.uniform(0.15, 4.9), np.inf, 5.0]))
        expected = _reference_update(g, pose, r, rule)
        g.update(np.array([pose]), np.array([r]))
        np.testing.assert_allclose(g.masses, expected, atol=1e-12, rtol=0)
        # The decisions kept up to date by the kernel are those of the masses.
        np.testing.assert_array_equal(g.decisions(), evidence.decide(g.masses))


def test_only_cells_in_the_beam_change():
    g = EvidenceGrid(width_m=10.0, height_m=10.0, cell_size_m=0.2)
    before = g.copy_masses()
    g.update(np.array([[5.0, 5.0, 0.0]]), np.array([2.0]))
    changed = np.argwhere(np.any(g.masses != before, axis=-1))
    assert len(changed) > 0
    xc, yc = g.cell_center(changed[:, 0], changed[:, 1])
    # Every changed cell lies (at least partly) ahead, within the reach.
    assert np.all(xc > 5.0 - 0.2) and np.all(np.hypot(xc - 5, yc - 5) < 2.0 + 0.2 + 0.1 + 0.15)


def test_repeated_wall_readings_mark_the_wall_and_free_space():
    g = EvidenceGrid(width_m=8.0, height_m=8.0, cell_size_m=0.8)
    poses = np.array([[1.2, 4.0, 0.0]])
    for _ in range(5):
        g.update(poses, np.array([4.0]))  # a wall at x = 5.2
    dec = g.decisions()
    r, c = g.cell_of(5.2, 4.0)
    assert dec[r, c] == evidence.OBSTACLE
    r, c = g.cell_of(3.0, 4.0)
    assert dec[r, c] == evidence.EMPTY


def test_no_echo_makes_no_obstacle():
    g = EvidenceGrid(width_m=12.0, height_m=12.0, cell_size_m=0.4)
    poses = pioneer.sonar_world_poses(6.0, 6.0, 0.3)
    for _ in range(3):
        g.update(poses, np.full(16, np.inf))
    assert not np.any(g.decisions() == evidence.OBSTACLE)
    assert np.any(g.decisions() == evidence.EMPTY)


@pytest.mark.parametrize("bad", [np.nan, 0.0, -0.5])
def test_bad_readings_rejected(bad):
    g = EvidenceGrid(width_m=4.0, height_m=4.0)
    with pytest.raises(ValueError, match="ranges_m"):
        g.update(np.array([[1.0, 1.0, 0.0]]), np.array([bad]))


def test_dempster_caps_kappa():
    g = EvidenceGrid(width_m=4.0, height_m=4.0, rule="dempster")
    assert g.kappa == evidence.DEMPSTER_KAPPA_MAX
    g.update(np.array([[0.5, 2.0, 0.0]]), np.array([2.0]))
    g.update(np.array([[0.5, 2.0, 0.0]]), np.array([np.inf]))
    assert np.all(np.isfinite(g.masses))


def test_beam_outside_the_grid_is_harmless():
    g = EvidenceGrid(width_m=2.0, height_m=2.0, cell_size_m=0.5)
    assert g.update(np.array([[-5.0, -5.0, math.pi]]), np.array([1.0])) == 0
    np.testing.assert_array_equal(g.masses[..., 2], 1.0)


def test_from_masses():
    m = np.tile(evidence.VACUOUS, (3, 4, 1))
    m[1, 2] = [0, 1, 0]
    g = EvidenceGrid.from_masses(m, cell_size_m=0.5)
    assert g.shape == (3, 4) and g.decisions()[1, 2] == evidence.OBSTACLE


@pytest.mark.parametrize("rule", ["dsmh", "dempster", "pcr5", "logodds"])
def test_masses_of_a_cell_seen_thousands_of_times_never_go_subnormal(rule):
    """A cell seen again and again holds masses that shrink geometrically; they are flushed to
    0 below kernels.TINY instead of passing through the subnormal range (where every
    operation costs the CPU about a hundred times more), and they still sum to 1."""
    from robosim.evidence import kernels

    g = EvidenceGrid(width_m=6.0, height_m=6.0, cell_size_m=0.1, rule=rule)
    poses = pioneer.sonar_world_poses(3.0, 3.0, 0.0)
    ranges = np.full(len(poses), 2.0)
    for _ in range(1500):
        g.update(poses, ranges)
    m = g.masses
    tiny = (m > 0.0) & (m < kernels.TINY)
    assert not tiny.any()
    assert np.count_nonzero(m == 0.0) > 0  # some did shrink that far and were flushed
    np.testing.assert_allclose(m.sum(axis=-1), 1.0, atol=1e-12)


def _wholly_in_sector(g: EvidenceGrid, ox, oy, th, half, reach) -> np.ndarray:
    """Brute force: the cells whose four corners lie strictly nearer than ``reach`` and within
    ``half`` of the axis (a convex sector holds the cell then)."""
    cs = g.cell_size_m
    ny, nx = g.shape
    ok = np.ones((ny, nx), dtype=bool)
    for di in (0, 1):
        for dj in (0, 1):
            cx = g.x_min_m + (np.arange(nx)[None, :] + dj) * cs
            cy = g.y_min_m + (np.arange(ny)[:, None] + di) * cs
            dist = np.hypot(cx - ox, cy - oy)
            ang = np.abs((np.arctan2(cy - oy, cx - ox) - th + np.pi) % (2 * np.pi) - np.pi)
            ok &= (dist < reach) & (ang <= half)
    return ok


def test_mark_clear_marks_exactly_the_cells_wholly_in_the_empty_zone():
    rng = np.random.default_rng(11)
    for _ in range(200):
        cs = float(rng.choice([0.1, 0.25, 0.8]))
        model = InverseModel(eps_m=float(rng.uniform(0.05, 0.3)),
                             divergence_rad=math.radians(rng.uniform(5.0, 40.0)))
        g = EvidenceGrid(width_m=8.0, height_m=6.0, x_min_m=-1.0, y_min_m=0.5,
                         cell_size_m=cs, model=model)
        ox, oy = rng.uniform(-2.0, 8.0), rng.uniform(-0.5, 7.5)
        th = float(rng.uniform(-np.pi, np.pi))
        r = float(rng.uniform(0.2, 4.9))
        out = np.zeros(g.shape, dtype=bool)
        g.mark_clear(out, np.array([[ox, oy, th]]), np.array([r]))
        want = _wholly_in_sector(g, ox, oy, th, model.divergence_rad / 2, r - model.eps_m)
        if r - model.eps_m <= cs:
            want[:] = False  # too short to hold a whole cell: skipped
        np.testing.assert_array_equal(out, want)


def test_mark_clear_ors_into_the_mask_and_skips_lost_echoes():
    g = EvidenceGrid(width_m=6.0, height_m=2.0, cell_size_m=0.25)
    out = np.zeros(g.shape, dtype=bool)
    out[0, 0] = True
    g.mark_clear(out, np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]]),
                 np.array([math.inf, g.model.max_range_m]))
    assert out.sum() == 1 and out[0, 0]  # no echo proves nothing; the mask is only added to
    g.mark_clear(out, np.array([[0.0, 1.0, 0.0]]), np.array([4.0]))
    # A 15° beam along y = 1 to 4 m: the two rows beside the axis, from where the beam is half
    # a metre wide (x = 0.25 / tan 7.5° = 1.9 m) to the last cell nearer than 3.8 m.
    rows, cols = np.nonzero(out[:, 1:])
    assert set(rows.tolist()) == {3, 4}
    assert cols.min() + 1 == 8 and cols.max() + 1 == 14
    with pytest.raises(ValueError, match="out"):
        g.mark_clear(np.zeros((2, 2), dtype=bool), np.zeros((1, 3)), np.ones(1))


def test_cells_marked_clear_by_the_ring_hold_no_wall():
    # The sonar reports its nearest echo: in a one-metre corridor no cell it marks clear may
    # reach into a wall, and the corridor's middle is marked clear ahead of the robot.
    walls = Capsules(np.array([[-1.0, 0.0], [-1.0, 1.0]]), np.array([[20.0, 0.0], [20.0, 1.0]]),
                     np.full(2, 0.02))
    ring = SonarRing(walls, RingParams())
    g = EvidenceGrid(width_m=12.0, height_m=3.0, x_min_m=-1.0, y_min_m=-1.0, cell_size_m=0.25)
    rng = np.random.default_rng(3)
    out = np.zeros(g.shape, dtype=bool)
    for x in np.arange(0.5, 6.0, 0.5):
        for y in (0.4, 0.5, 0.6):
            for th in np.radians([-20.0, -5.0, 0.0, 5.0, 20.0]):
                poses, ranges = ring.sense(x, y, th, rng)
                g.mark_clear(out, poses, ranges)
    rows, cols = np.nonzero(out)
    _, y0 = g.cell_center(rows, cols)
    assert (np.abs(y0 - 0.5) <= 0.5 - 0.02 - 0.125 + 1e-9).all()  # inside the corridor
    assert (np.abs(y0 - 0.5) < 0.25).sum() >= 20  # the corridor's middle, ahead
