"""Ground truth: the occupied cells against a brute-force rasteriser on random capsules, and the
unobservable cells of worlds whose answer is known (a closed box, beyond the border, a slot too
narrow for the robot and deeper than the sonars reach)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robosim.evidence.metrics import FREE, OCCUPIED, UNOBSERVABLE
from robosim.geometry import Capsules
from robosim.world import world_from_dict
from robosim.world.truth import ground_truth, occupied_cells, segment_box_d2, world_truth


def brute_distance(caps: Capsules, *, shape, x_min_m, y_min_m, cell_size_m) -> np.ndarray:
    """Distance from every cell (ny, nx) to every capsule's centre segment (k), by a method that
    shares nothing with the kernel: the distance from a point to a box is convex along the
    segment, so a ternary search over the segment's parameter finds its minimum."""
    ny, nx = shape
    i, j = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    x0 = (x_min_m + j * cell_size_m)[..., None]
    y0 = (y_min_m + i * cell_size_m)[..., None]
    x1, y1 = x0 + cell_size_m, y0 + cell_size_m
    a, b = caps.a[None, None], caps.b[None, None]

    def dist(t):
        px = a[..., 0] + t * (b[..., 0] - a[..., 0])
        py = a[..., 1] + t * (b[..., 1] - a[..., 1])
        ex = np.maximum(np.maximum(x0 - px, 0.0), px - x1)
        ey = np.maximum(np.maximum(y0 - py, 0.0), py - y1)
        return np.hypot(ex, ey)

    lo = np.zeros((ny, nx, len(caps)))
    hi = np.ones_like(lo)
    for _ in range(80):  # (2/3)^80 ~ 1e-14 of the segment
        m1, m2 = lo + (hi - lo) / 3, hi - (hi - lo) / 3
        left = dist(m1) > dist(m2)
        lo = np.where(left, m1, lo)
        hi = np.where(left, hi, m2)
    return np.minimum.reduce([dist(lo), dist(hi), dist(0.0), dist(1.0)])


capsule = st.tuples(
    st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3), st.floats(-3, 3),
    st.floats(0.01, 0.6),
).map(lambda c: (c[0], c[1], c[2] if abs(c[2] - c[0]) > 1e-3 else c[0], c[3], c[4]))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    caps=st.lists(capsule, min_size=1, max_size=6),
    posts=st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(0.02, 0.5)),
                   max_size=2),
    cell=st.floats(0.07, 1.0),
    origin=st.tuples(st.floats(-4, -1), st.floats(-4, -1)),
    shape=st.tuples(st.integers(1, 14), st.integers(1, 14)),
)
def test_occupied_cells_match_brute_force(caps, posts, cell, origin, shape):
    a = [(c[0], c[1]) for c in caps] + [(p[0], p[1]) for p in posts]
    b = [(c[2], c[3]) for c in caps] + [(p[0], p[1]) for p in posts]  # posts: a == b
    r = [c[4] for c in caps] + [p[2] for p in posts]
    c = Capsules(np.array(a), np.array(b), np.array(r))
    kw = {"shape": shape, "x_min_m": origin[0], "y_min_m": origin[1], "cell_size_m": cell}
    got = occupied_cells(c, **kw)
    d = brute_distance(c, **kw)  # (ny, nx, k)
    want = np.any(d < c.radius, axis=-1)
    # Ties (a capsule just touching a cell) are decided by rounding either way: leave them out.
    tie = np.any(np.abs(d - c.radius) < 1e-9, axis=-1)
    assert np.array_equal(got[~tie], want[~tie])


def test_segment_box_distance_cases():
    box = (0.0, 0.0, 1.0, 1.0)
    assert segment_box_d2(-1.0, 0.5, 2.0, 0.5, *box) == 0.0  # crosses
    assert segment_box_d2(0.2, 0.2, 0.3, 0.3, *box) == 0.0  # inside
    assert math.isclose(segment_box_d2(2.0, -1.0, 2.0, 3.0, *box), 1.0)  # beside, vertical
    assert math.isclose(segment_box_d2(2.0, 2.0, 3.0, 3.0, *box), 2.0)  # off the corner
    # A segment passing the corner diagonally: nearest at the corner, not at its ends.
    assert math.isclose(segment_box_d2(2.0, 0.0, 0.0, 2.0, *box), 0.0)
    assert math.isclose(segment_box_d2(3.0, 0.0, 0.0, 3.0, *box), 0.5)


def _world(walls, *, width=8.0, height=6.0, start=(1.0, 1.0), **extra):
    return world_from_dict({"name": "t", "arena": {"width": width, "height": height},
                            "start": {"x": start[0], "y": start[1]}, "walls": walls, **extra})


def test_a_closed_box_is_unobservable_inside():
    box = [[4.0, 2.0], [6.0, 2.0], [6.0, 4.0], [4.0, 4.0]]
    w = _world([{"points": box, "closed": True, "thickness": 0.1}], grid={"cell_size": 0.25})
    t = world_truth(w)
    assert t.shape == (24, 32)
    # Cells wholly inside the box's inner faces (x, y in [4.05, 5.95] x [2.05, 3.95]).
    inner = t[9:15, 17:23]  # rows y 2.25..3.75, cols x 4.25..5.75
    assert np.all(inner == UNOBSERVABLE)
    # The cells the box's walls cross are occupied; the room around it free.
    assert t[8, 16] == OCCUPIED and t[12, 16] == OCCUPIED
    assert t[4, 4] == FREE and t[20, 28] == FREE
    assert np.count_nonzero(t == UNOBSERVABLE) == 36
    # Open the box (drop its last side): its inside becomes free.
    w2 = _world([{"points": box, "thickness": 0.1}], grid={"cell_size": 0.25})
    assert np.count_nonzero(world_truth(w2) == UNOBSERVABLE) == 0


def test_cells_beyond_the_border_are_unobservable():
    # An 8 x 6 m arena under a grid reaching 3 m beyond its lower-left corner, 1 m cells: the
    # border (radius 0.05 m about x = 0) overlaps columns 2 and 3 (x in [-1, 0] and [0, 1]);
    # columns 0 and 1 (x in [-3, -1]) and rows 0 and 1 lie outside it.
    w = _world([])
    t = world_truth(w, shape=(10, 12), x_min_m=-3.0, y_min_m=-3.0, cell_size_m=1.0)
    assert np.all(t[:, 0:2] == UNOBSERVABLE) and np.all(t[0:2, :] == UNOBSERVABLE)
    assert np.all(t[2:, 2:4] == OCCUPIED) and np.all(t[2:4, 2:] == OCCUPIED)
    assert np.all(t[4:8, 4:10] == FREE) and np.count_nonzero(t == FREE) == 24


def test_a_slot_too_narrow_for_the_robot_is_unobservable_beyond_the_sonars_reach():
    # A room 4 m wide, then a slot 0.3 m wide (the robot needs 0.36 m) running 14 m to the right.
    walls = [{"points": [[4.0, 0.0], [4.0, 1.85], [18.0, 1.85]], "thickness": 0.1},
             {"points": [[4.0, 4.0], [4.0, 2.25], [18.0, 2.25]], "thickness": 0.1}]
    w = _world(walls, width=18.0, height=4.0, start=(1.0, 2.0), grid={"cell_size": 0.1})
    t = world_truth(w)
    slot_row = 20  # y in [2.0, 2.1]: inside the slot (free between 1.9 and 2.2)
    free_cols = np.nonzero(t[slot_row] == FREE)[0]
    unobs_cols = np.nonzero(t[slot_row] == UNOBSERVABLE)[0]
    # The robot stands up to x = 4 - 0.05 - 0.18 = 3.77 m (the wall's end, less its radius and
    # the inscribed radius); a sonar reaches 5 m + 0.26 m beyond, to x = 9.03 m, which the
    # chamfer bound stretches by at most 8% (9.46 m).
    assert 9.0 <= (free_cols.max() + 1) * 0.1 <= 9.5
    # Beyond, up to the border (column 179, x in [17.9, 18], occupied): unobservable.
    assert unobs_cols.min() == free_cols.max() + 1 and unobs_cols.max() == 178
    assert t[slot_row, 179] == OCCUPIED
    # Without the range limit the whole slot is in the robot's connected free space.
    t_any = world_truth(w, max_range=False)
    assert np.all(t_any[slot_row, 41:179] == FREE)


def test_any_cell_size_and_extent():
    w = _world([{"points": [[2.0, 1.0], [6.0, 5.0]], "thickness": 0.2},
                {"circle": {"center": [6.0, 2.0], "radius": 0.4}}])
    caps = w.capsules()
    for cs in (0.8, 0.4, 0.2, 0.13, 0.05):
        ny, nx = math.ceil(6.0 / cs - 1e-9), math.ceil(8.0 / cs - 1e-9)
        t = ground_truth(caps, shape=(ny, nx), x_min_m=0.0, y_min_m=0.0, cell_size_m=cs,
                         start_xy_m=(1.0, 1.0), max_range_m=5.0)
        kw = {"shape": (ny, nx), "x_min_m": 0.0, "y_min_m": 0.0, "cell_size_m": cs}
        d = brute_distance(caps, **kw)
        tie = np.any(np.abs(d - caps.radius) < 1e-9, axis=-1)
        occ = np.any(d < caps.radius, axis=-1)
        assert np.array_equal((t == OCCUPIED)[~tie], occ[~tie]), cs
        # Nothing is enclosed in this world: every other cell is free.
        assert np.all(t[~occ & ~tie] == FREE), cs
