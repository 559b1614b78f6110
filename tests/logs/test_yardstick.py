"""The yardstick: the compiled ray walk against its numpy twin, the reference of a known room."""

from __future__ import annotations

import numpy as np

from robosim.evidence.metrics import FREE, OCCUPIED, UNOBSERVABLE
from robosim.logs.base import read_log
from robosim.logs.mapping import map_log
from robosim.logs.yardstick import build_yardstick, count_rays, count_rays_numpy
from tests.logs.conftest import rng_beams


def test_the_compiled_walk_agrees_with_the_numpy_twin():
    origins, ends = rng_beams(4, 300, 3.0)
    shape = (40, 40)
    h1, m1 = np.zeros(shape, np.int32), np.zeros(shape, np.int32)
    h2, m2 = np.zeros(shape, np.int32), np.zeros(shape, np.int32)
    count_rays(h1, m1, 0.0, 0.0, 0.1, origins, ends)
    count_rays_numpy(h2, m2, 0.0, 0.0, 0.1, origins, ends)
    assert h1.sum() == 300 and np.array_equal(h1, h2)
    assert m1.sum() > 1000 and np.array_equal(m1, m2)


def test_a_beam_misses_the_cells_before_its_end_and_hits_its_end():
    h, m = np.zeros((1, 10), np.int32), np.zeros((1, 10), np.int32)
    count_rays(h, m, 0.0, 0.0, 1.0, np.array([[0.5, 0.5]]), np.array([[6.5, 0.5]]))
    assert h.tolist() == [[0, 0, 0, 0, 0, 0, 1, 0, 0, 0]]
    assert m.tolist() == [[1, 1, 1, 1, 1, 1, 0, 0, 0, 0]]


def test_the_room_reference_has_its_walls_inside_free_outside_unobserved(room):
    lm = map_log(room, cell_size_m=0.1)
    g = lm.grid
    ys = build_yardstick(read_log(room), x_min_m=g.x_min_m, y_min_m=g.y_min_m,
                         cell_size_m=0.1, shape=g.shape)
    assert ys.k == 4 and abs(ys.fine_m - 0.025) < 1e-12
    t = ys.truth(g.shape)

    def at(x, y):
        r, c = g.cell_of(x, y)
        return t[int(r), int(c)]

    assert at(3.0, 2.0) == FREE and at(1.2, 3.5) == FREE
    assert at(6.0 + 0.01, 2.0) == OCCUPIED and at(3.0, -0.01) == OCCUPIED
    assert at(-0.6, -0.6) == UNOBSERVABLE and at(6.22, 2.0) == UNOBSERVABLE
    # The walls are thin: few cells are occupied, the room's inside is free.
    assert np.count_nonzero(t == OCCUPIED) < 0.2 * np.count_nonzero(t == FREE)
