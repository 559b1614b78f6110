"""The planner's compiled cell memory and traversal cost against their numpy twins, bit for bit.

The numpy code below is the planner's memory and cost written with whole-array operations (the
reference): on random grids and random sequences of readings the compiled code must leave the
same memory and give the same costs and answers, so that the planner's runs stay the same.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim import pioneer
from robosim.control.base import Observation
from robosim.control.planner_memory import (
    CONFIRM_BEYOND_M,
    HOLD_RELEASE_S,
    SQUARE3,
    CellMemory,
    clip_cell,
)
from robosim.evidence.base import EMPTY, OBSTACLE, UNKNOWN
from robosim.evidence.grid import EvidenceGrid
from robosim.evidence.inverse_model import InverseModel
from robosim.paths.traversal import disc_offsets, inflate_blocked, traversal_cost

STEPS = 40


# --- the numpy twins ----------------------------------------------------------------------------


def ref_clip_cell(grid: EvidenceGrid, x: float, y: float) -> tuple[int, int]:
    r, c = grid.cell_of(x, y)
    ny, nx = grid.shape
    return int(np.clip(r, 0, ny - 1)), int(np.clip(c, 0, nx - 1))


def ref_traversal_cost(dec: np.ndarray, *, inflate_cells: int, unknown_cost: float,
                       band_cells: int = 0, band_cost: float = 0.0,
                       soft: np.ndarray | None = None, soft_cost: float = math.inf) -> np.ndarray:
    k = int(inflate_cells)
    cost = np.where(dec == UNKNOWN, float(unknown_cost), 1.0)
    obstacle = np.ascontiguousarray(dec == OBSTACLE)
    hard = obstacle if soft is None else np.ascontiguousarray(obstacle & ~np.asarray(soft))
    blocked = inflate_blocked(hard, disc_offsets(k)) if k > 0 else hard
    if band_cells > 0 and band_cost > 0.0:
        cost[inflate_blocked(obstacle, disc_offsets(int(band_cells)))] += band_cost
    if soft is not None:
        cost[obstacle & ~hard] = soft_cost
    cost[blocked] = np.inf
    return cost


class RefMemory(CellMemory):
    """CellMemory's update methods as numpy code (the reference)."""

    def update_visited(self, obs: Observation, raw: np.ndarray) -> bool:
        grid = obs.grid
        if self.visited is None or self.visited.shape != raw.shape:
            self.visited = np.zeros(raw.shape, dtype=bool)
        r0, c0 = ref_clip_cell(grid, obs.x_m, obs.y_m)
        rows, cols = r0 + SQUARE3[:, 0], c0 + SQUARE3[:, 1]
        ok = grid.inside(rows, cols)
        rows, cols = rows[ok], cols[ok]
        x, y = grid.cell_center(rows, cols)
        near = np.hypot(x - obs.x_m, y - obs.y_m) <= grid.cell_size_m / 2.0
        near |= (rows == r0) & (cols == c0)
        rows, cols = rows[near], cols[near]
        new = ~self.visited[rows, cols]
        self.visited[rows, cols] = True
        return bool((new & (raw[rows, cols] != EMPTY)).any())

    def update_carved(self, obs: Observation, raw: np.ndarray) -> bool:
        if self.carved is None or self.carved.shape != raw.shape:
            self.carved = np.zeros(raw.shape, dtype=bool)
        if self.specular_guard and self.confirmed is not None:  # a close echo outweighs it
            self.carved &= ~self.confirmed
        before = self.carved.copy()
        fresh = np.zeros(raw.shape, dtype=bool)
        obs.grid.mark_clear(fresh, obs.sonar_poses, obs.ranges_m)
        if self.specular_guard:
            spared = raw == OBSTACLE
            if self.confirmed is not None:
                spared |= self.confirmed
            fresh &= ~spared
        self.carved |= fresh
        new = self.carved & ~before
        return bool((new & (raw != EMPTY)).any())

    def echo_cells(self, obs: Observation) -> np.ndarray:
        grid = obs.grid
        out = np.zeros(grid.shape, dtype=bool)
        pts = np.asarray(obs.echo_points, dtype=np.float64).reshape(-1, 2)
        if self.echo_block_m <= 0.0 or len(pts) == 0:
            return out
        near = np.hypot(pts[:, 0] - obs.x_m, pts[:, 1] - obs.y_m) <= self.echo_block_m
        rows, cols = grid.cell_of(pts[near, 0], pts[near, 1])
        ok = grid.inside(rows, cols)
        out[rows[ok], cols[ok]] = True
        return out

    def update_confirmed(self, obs: Observation, dec: np.ndarray) -> bool:
        grid = obs.grid
        if self.confirmed is None or self.confirmed.shape != dec.shape:
            self.confirmed = np.zeros(dec.shape, dtype=bool)
            self.marked = np.zeros(dec.shape, dtype=bool)
            self.inspected = np.zeros(dec.shape, dtype=bool)
        obstacle = dec == OBSTACLE
        before = obstacle & self.marked & ~self.confirmed
        empty = dec == EMPTY
        self.confirmed &= ~self.carved
        self.marked &= ~empty
        self.inspected &= ~self.carved
        r = np.asarray(obs.ranges_m, dtype=np.float64)
        poses = np.asarray(obs.sonar_poses, dtype=np.float64).reshape(-1, 3)
        ok = np.isfinite(r)
        if ok.any():
            model = getattr(grid, "model", None)
            div = float(getattr(model, "divergence_rad",
                                math.radians(pioneer.SONAR_DIVERGENCE_DEG)))
            depth = float(getattr(model, "eps_m", 0.2)) + grid.cell_size_m / 2.0
            step = grid.cell_size_m / 2.0
            r_max = float(r[ok].max())
            n_across = max(3, math.ceil(div * r_max / step) + 1)
            across = np.linspace(-div / 2.0, div / 2.0, n_across)
            along = np.linspace(-depth, depth, max(3, math.ceil(2.0 * depth / step) + 1) | 1)
            along = np.append(along, CONFIRM_BEYOND_M)
            rr = r[ok][:, None, None] + along[None, None, :]
            a = poses[ok, 2][:, None, None] + across[None, :, None]
            x = poses[ok, 0][:, None, None] + rr * np.cos(a)
            y = poses[ok, 1][:, None, None] + rr * np.sin(a)
            near = np.broadcast_to((r[ok] <= self.confirm_m)[:, None, None], x.shape)
            mid = np.zeros(x.shape, dtype=bool)
            mid[:, :, -1] = True
            rows, cols = grid.cell_of(x.ravel(), y.ravel())
            inside = grid.inside(rows, cols)
            near = near.ravel()
            sel = inside & near & mid.ravel()
            self.confirmed[rows[sel], cols[sel]] = True
            close = np.broadcast_to((r[ok] <= self.inspect_m)[:, None, None], x.shape)
            sel &= close.ravel()
            self.inspected[rows[sel], cols[sel]] = True
            step_marks = np.zeros(dec.shape, dtype=bool)
            step_marks[rows[inside], cols[inside]] = True
            self.marked |= inflate_blocked(step_marks, SQUARE3)
        return not np.array_equal(before, obstacle & self.marked & ~self.confirmed)

    def update_held(self, dec: np.ndarray, time_s: float) -> None:
        obstacle = dec == OBSTACLE
        empty = dec == EMPTY
        if self.held is None or self.held.shape != dec.shape:
            self.held = obstacle
            self.empty_since = np.full(dec.shape, np.inf)
        self.empty_since = np.where(empty, np.minimum(self.empty_since, time_s), np.inf)
        released = empty & (time_s - self.empty_since >= HOLD_RELEASE_S - 1e-9)
        self.held = obstacle | (self.held & ~released)


# --- random cases -------------------------------------------------------------------------------


def random_grid(rng: np.random.Generator) -> EvidenceGrid:
    cs = float(rng.choice([0.1, 0.15, 0.2, 0.25, 0.8, 0.173]))
    ny, nx = (int(v) for v in rng.integers(2, 50, 2))
    x0, y0 = (float(v) for v in rng.uniform(-3.0, 3.0, 2))
    return EvidenceGrid(width_m=nx * cs, height_m=ny * cs, x_min_m=x0, y_min_m=y0,
                        cell_size_m=cs)


def random_step(rng: np.random.Generator, grid: EvidenceGrid, t: float, *,
                at: tuple[float, float] | None = None, short: bool = False) -> Observation:
    """A random ring fused into ``grid`` at a random pose in or near it (or at ``at``), echo
    points round the robot; the observation of it. ``short``: ranges of at most 3 m."""
    ny, nx = grid.shape
    cs = grid.cell_size_m
    x = grid.x_min_m + float(rng.uniform(-0.1, 1.1)) * nx * cs
    y = grid.y_min_m + float(rng.uniform(-0.1, 1.1)) * ny * cs
    if at is not None:
        x, y = at
    th = float(rng.uniform(-math.pi, math.pi))
    poses = np.column_stack([x + 0.2 * np.cos(th + np.linspace(-2, 2, 16)),
                             y + 0.2 * np.sin(th + np.linspace(-2, 2, 16)),
                             th + np.linspace(-1.6, 1.6, 16)])
    ranges = rng.uniform(0.15, 3.0 if short else 5.0, 16)
    ranges[rng.random(16) < 0.3] = np.inf
    grid.update(poses, ranges)
    k = int(rng.integers(0, 300))
    pts = np.column_stack([x + rng.normal(0.0, 1.2, k), y + rng.normal(0.0, 1.2, k)])
    pts[rng.random(k) < 0.2] = np.nan
    return Observation(
        x_m=x, y_m=y, heading_rad=th, goal_xy=(x + 1.0, y), goal_tolerance_m=0.3, grid=grid,
        ranges_m=ranges, sonar_poses=poses, time_s=t, dt_s=0.1, max_speed_mps=0.5,
        max_turn_rate_radps=1.7, echo_points=pts)


def test_clip_cell_equals_the_numpy_twin() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        grid = random_grid(rng)
        ny, nx = grid.shape
        for x, y in rng.uniform(-8.0, 8.0, (20, 2)):
            assert clip_cell(grid, x, y) == ref_clip_cell(grid, x, y)
        # points on cell boundaries
        c = int(rng.integers(0, nx))
        x = grid.x_min_m + c * grid.cell_size_m
        assert clip_cell(grid, x, grid.y_min_m) == ref_clip_cell(grid, x, grid.y_min_m)


def ref_step(mem: RefMemory, obs: Observation, raw: np.ndarray, prev_raw: np.ndarray | None,
             prev_plan: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """CellMemory.step as the numpy methods called one by one (the planner's code before the
    updates were fused), and its flags."""
    flags = 0
    if prev_raw is None or prev_raw.shape != raw.shape or not np.array_equal(prev_raw, raw):
        flags |= 1
    if mem.update_visited(obs, raw) | mem.update_carved(obs, raw):
        flags |= 2
    mem.update_held(raw, obs.time_s)
    if mem.update_confirmed(obs, raw):
        flags |= 4
    free = mem.visited | mem.carved
    dec = raw.copy()
    dec[free] = EMPTY
    plan = dec.copy()
    hard = mem.held | mem.echo_cells(obs)
    if mem.specular_guard:
        hard |= mem.confirmed
    plan[hard & ~free] = OBSTACLE
    if prev_plan is None or prev_plan.shape != plan.shape or not np.array_equal(prev_plan, plan):
        flags |= 8
    if not np.array_equal(plan, dec):
        flags |= 16
    return dec, plan, mem.marked & ~mem.confirmed, flags


def test_cell_memory_equals_the_numpy_twin() -> None:
    answers = set()
    for seed in range(6):
        answers |= _compare_memory(seed)
    assert len(answers) == 10  # each flag seen set and unset


def test_cell_memory_on_a_large_grid_equals_the_numpy_twin() -> None:
    # A grid far larger than the readings' reach: the memory updates only the cells round the
    # robot and those whose decision changed (see _memory_step); the robot walks, jumps now
    # and then, and the time runs backward once in a while.
    answers = set()
    for seed in range(3):
        answers |= _compare_memory(seed, large=True)
    assert len(answers) == 10


def test_cell_memory_with_a_deep_band_equals_the_numpy_twin() -> None:
    # A range error of a metre: the occupied band of an echo nearer than that reaches behind
    # the sonar, beyond the margin of the cells updated round the beam's sector.
    for seed in range(2):
        _compare_memory(seed, large=True, eps_m=1.0)


def _compare_memory(seed: int, *, large: bool = False,
                    eps_m: float | None = None) -> set[tuple[int, int]]:
    """Random steps through CellMemory.step and its numpy twin, compared; the flags seen.
    ``large``: a grid of 100-160 cells a side, the robot walking over it; ``eps_m``: the
    grid's inverse model's range error (default its own)."""
    rng = np.random.default_rng(seed)
    if large:
        cs = float(rng.choice([0.1, 0.15]))
        ny, nx = (int(v) for v in rng.integers(100, 160, 2))
        grid = EvidenceGrid(width_m=nx * cs, height_m=ny * cs, x_min_m=-1.0, y_min_m=2.0,
                            cell_size_m=cs,
                            model=None if eps_m is None else InverseModel(eps_m=eps_m))
    else:
        grid = random_grid(rng)
    kw = dict(confirm_m=float(rng.uniform(0.5, 3.0)), inspect_m=float(rng.uniform(0.0, 2.0)),
              echo_block_m=float(rng.choice([0.0, 1.0, rng.uniform(0.1, 3.0)])),
              specular_guard=bool(seed % 2))
    got, want = CellMemory(**kw), RefMemory(**kw)
    answers = set()
    prev_raw = prev_plan = None
    at = None
    fewest = grid.shape[0] * grid.shape[1]
    listed = 0
    last: list[np.ndarray] = []
    for i in range(STEPS):
        if i == 0 or rng.random() < 0.8:
            obs = random_step(rng, grid, 0.1 * i + (0.95 if rng.random() < 0.2 else 0.0),
                              at=at, short=large)
            if large and rng.random() < 0.9:  # walk on, else jump
                at = (obs.x_m + float(rng.normal(0.0, 0.15)),
                      obs.y_m + float(rng.normal(0.0, 0.15)))
            else:
                at = None
        # else the same reading again (the decisions unchanged): the flags' unset cases
        raw = grid.decisions()
        a = got.step(obs, raw, prev_raw, prev_plan)
        b = ref_step(want, obs, raw, prev_raw, prev_plan)
        if got.changed is not None:  # exactly the cells whose outputs changed, each once
            moved = np.zeros(raw.shape, dtype=bool)
            for x, y in zip(a[:3], last, strict=True):
                moved |= x != y
            assert sorted(got.changed) == list(np.flatnonzero(moved)), i
            listed += 1
        last = [x.copy() for x in a[:3]]
        for name, x, y in zip(("dec", "plan", "soft"), a[:3], b[:3], strict=True):
            np.testing.assert_array_equal(x, y, err_msg=name)
        assert a[3] == b[3]
        answers |= {(k, (a[3] >> k) & 1) for k in range(5)}
        fewest = min(fewest, got.updated_cells)
        np.testing.assert_array_equal(got.echo_cells(obs), want.echo_cells(obs))
        for name in ("visited", "carved", "held", "confirmed", "marked", "inspected"):
            np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
        assert got.empty_since.tobytes() == want.empty_since.tobytes()
        if rng.random() < 0.7:  # as the planner: the last replan's decisions, or older ones
            prev_raw, prev_plan = raw.copy(), a[1]
    if large:  # the cells round the robot only, on some steps at least
        assert fewest < grid.shape[0] * grid.shape[1] / 4 and listed > 0
    return answers


def test_traversal_cost_equals_the_numpy_twin() -> None:
    rng = np.random.default_rng(1)
    for _ in range(300):
        ny, nx = (int(v) for v in rng.integers(1, 40, 2))
        dec = rng.choice(np.array([EMPTY, OBSTACLE, UNKNOWN], dtype=np.int8), size=(ny, nx),
                         p=rng.dirichlet([1.0, 1.0, 1.0]))
        kw = dict(inflate_cells=int(rng.integers(0, 4)), unknown_cost=float(rng.uniform(1, 4)),
                  band_cells=int(rng.integers(0, 4)),
                  band_cost=float(rng.choice([0.0, 3.0, rng.uniform(0, 5)])))
        if rng.random() < 0.6:
            kw.update(soft=rng.random((ny, nx)) < 0.4,
                      soft_cost=float(rng.choice([20.0, math.inf, rng.uniform(1, 50)])))
        got = traversal_cost(dec, **kw)
        assert got.tobytes() == ref_traversal_cost(dec, **kw).tobytes()
        # decisions in another integer type give the same costs
        assert traversal_cost(dec.astype(np.int64), **kw).tobytes() == got.tobytes()


def test_a_kept_traversal_cost_equals_the_numpy_twin_after_every_change() -> None:
    """TraversalCost, updated only round the cells that changed, over random sequences of
    changes (a disc of cells re-drawn, scattered cells, the soft marks, now and then the
    parameters): the numpy twin's costs every call, bit for bit, a read-only array, and
    ``changed`` the cells whose cost the call changed."""
    from robosim.paths.traversal import TraversalCost

    codes = np.array([EMPTY, OBSTACLE, UNKNOWN], dtype=np.int8)
    rng = np.random.default_rng(2)
    updated = listed = told = 0
    for _ in range(30):
        ny, nx = (int(v) for v in rng.integers(1, 40, 2))
        dec = rng.choice(codes, size=(ny, nx), p=rng.dirichlet([1.0, 1.0, 1.0]))
        soft = rng.random((ny, nx)) < 0.3
        kept = TraversalCost()
        kw: dict = {}
        last_dec = last_soft = None
        for step in range(20):
            if step == 0 or rng.random() < 0.1:
                kw = dict(inflate_cells=int(rng.integers(0, 4)),
                          unknown_cost=float(rng.uniform(1, 4)),
                          band_cells=int(rng.integers(0, 4)),
                          band_cost=float(rng.choice([0.0, 3.0])))
                if rng.random() < 0.6:
                    kw.update(soft_cost=float(rng.choice([20.0, math.inf])))
            dec = dec.copy()
            r0, c0 = int(rng.integers(0, ny)), int(rng.integers(0, nx))
            rad = float(rng.uniform(0.0, 4.0))
            rr, cc = np.mgrid[:ny, :nx]
            disc = (rr - r0) ** 2 + (cc - c0) ** 2 <= rad ** 2
            if rng.random() < 0.7:
                dec[disc] = rng.choice(codes, size=int(disc.sum()))
            if rng.random() < 0.3:
                dec.flat[rng.integers(0, ny * nx, 3)] = rng.choice(codes, 3)
            if rng.random() < 0.3:
                soft = soft ^ (rng.random((ny, nx)) < 0.05)
            args = dict(kw, soft=soft) if "soft_cost" in kw else kw
            before = None if kept.kept is None else kept.kept.copy()
            told_cells = None
            if last_dec is not None and rng.random() < 0.5:  # told the cells that changed
                moved = (dec != last_dec) | (soft != last_soft if "soft_cost" in kw else False)
                extra = rng.integers(0, ny * nx, 3)
                told_cells = np.union1d(np.flatnonzero(moved), extra)
                told += 1
            last_dec, last_soft = dec, soft
            got = kept(dec, moved=told_cells, **args)
            assert got.tobytes() == ref_traversal_cost(dec, **args).tobytes(), step
            assert not got.flags.writeable
            if kept.changed is not None:  # exactly the cells whose cost changed, each once
                assert sorted(kept.changed) == list(np.flatnonzero(got != before)), step
                listed += 1
            updated += step > 0
    assert updated > 500 and listed > 400 and told > 200


def test_a_kept_traversal_cost_refuses_a_moved_cell_outside_the_grid() -> None:
    from robosim.paths.traversal import TraversalCost

    kept = TraversalCost()
    dec = np.zeros((4, 5), dtype=np.int8)
    kept(dec, inflate_cells=0, unknown_cost=2.0)
    for bad in (20, -1):
        with pytest.raises(ValueError, match="moved"):
            kept(dec, inflate_cells=0, unknown_cost=2.0, moved=np.array([3, bad]))


def test_planner_scoring_kernels_equal_the_numpy_twins() -> None:
    """The planner's per-direction score, descent, normalisation and choice kernels against
    the numpy code they replaced (planner.py before), bit for bit."""
    from robosim.control import planner as pl

    rng = np.random.default_rng(7)
    for _ in range(300):
        n = int(rng.integers(1, 80))
        dirs = np.sort(rng.uniform(-math.pi, math.pi, n))
        fall = rng.normal(0.0, 1.0, n) * rng.choice([1.0, 0.0, 1e-12])
        fall[rng.random(n) < 0.2] = -np.inf
        length = float(rng.uniform(0.5, 10.0))
        want_fall = np.where(np.isfinite(fall), fall, -length) / length
        got_fall = fall.copy()
        pl._normalise(got_fall, length)
        assert got_fall.tobytes() == want_fall.tobytes()
        empty = rng.random(n)
        w_cost, w_empty, w_heading, keep_dir = (float(v) for v in rng.uniform(-2, 3, 4))
        want = w_cost * want_fall + w_empty * empty + w_heading * np.cos(dirs - keep_dir)
        score, descends = np.empty(n), np.empty(n, dtype=bool)
        pl._score(want_fall, empty, dirs, w_cost, w_empty, w_heading, keep_dir, score, descends)
        assert score.tobytes() == want.tobytes()
        np.testing.assert_array_equal(descends, pl.descending(want_fall))
        # the choice: the first of the best allowed, at the first need some direction meets
        if rng.random() < 0.1:
            score[int(rng.integers(0, n))] = np.nan
        blocked, among = rng.random(n) < 0.3, rng.random(n) < 0.7
        free = rng.uniform(0.0, 1.0, n)
        need1, need2 = (float(v) for v in np.sort(rng.uniform(0.0, 1.2, 2))[::-1])
        use_among = bool(rng.random() < 0.5)
        want_i, want_ok = -1, None
        for need in (need1, need2):
            ok = ~blocked & (among if use_among else True) & (free >= need)
            if ok.any():
                want_i, want_ok = int(np.argmax(np.where(ok, score, -np.inf))), ok
                break
        got_ok = np.empty(n, dtype=bool)
        assert pl._pick(blocked, among, use_among, free, score, need1, need2, got_ok) == want_i
        if want_ok is not None:
            np.testing.assert_array_equal(got_ok, want_ok)


def _checked_steering(monkeypatch, seen: list) -> None:
    """Make every :meth:`Planner._steer_down` check itself against the calls it replaced:
    :meth:`Planner.progress`, :meth:`Planner._empty_ahead`, the score in numpy and
    :meth:`Planner.choose`, from the same state; ``seen`` gets (squeezed, chose none)."""
    from robosim.control import planner as pl

    fused = pl.Planner._steer_down

    def checked(self, obs, grid, field, keep_dir, dist_goal):
        state = (self._blocked_since, self.squeezed)
        got = fused(self, obs, grid, field, keep_dir, dist_goal)
        got_state = (self._blocked_since, self.squeezed)
        got_fall, got_empty, got_score = (b.copy() for b in self._bufs[:3])
        got_free = self._bufs[4].copy()
        self._blocked_since, self.squeezed = state
        p = self.p
        # The field as the fused call left it: settled as far as its rays read.
        fall = self.progress(obs, self._field)
        empty = self._empty_ahead(obs)
        score = p.w_cost * fall + p.w_empty * empty + p.w_heading * np.cos(self.dirs - keep_dir)
        check = min(p.lookahead_m, max(obs.grid.cell_size_m, pl.CHECK_M))
        free = pl.steering.grid_free_length(obs, self.dirs, check, 0.0)
        want = self.choose(obs, score, pl.descending(fall))
        assert got_fall.tobytes() == fall.tobytes()
        assert got_empty.tobytes() == empty.tobytes()
        assert got_score.tobytes() == score.tobytes()
        assert got_free.tobytes() == free.tobytes()
        assert got == want and got_state == (self._blocked_since, self.squeezed)
        seen.append((self.squeezed, got is None))
        return got

    monkeypatch.setattr(pl.Planner, "_steer_down", checked)


def test_the_planner_steering_kernel_equals_the_calls_it_replaced(monkeypatch) -> None:
    # A run through the bundled U-trap at 0.2 m cells (walls, the goal behind the U, turns),
    # every step's choice checked; then a door the echoes narrow, held before it until the
    # planner squeezes through (the squeeze's path, see tests/control/test_planner.py's door test).
    import dataclasses

    from robosim import control, sim
    from robosim.world.bundled import bundled_root
    from robosim.world.overrides import load_world_with_sets

    seen: list = []
    _checked_steering(monkeypatch, seen)
    world = load_world_with_sets(bundled_root() / "u_trap.yaml",
                                 [("controller.type", "planner"), ("grid.cell_size", 0.2)])
    s = sim.Simulation(world)
    for _ in range(300):
        if s.outcome is not None:
            break
        s.advance()
    assert len(seen) > 200
    # The door of tests/control/test_planner.py: a wall across x = 1.45 m with a gap at
    # y = 1.7-2.3 m (0.2 m cells), the echoes of its jambs leaving 0.6 m, the robot before it.
    m = np.zeros((20, 20, 3))
    m[..., 0] = 1.0
    col = math.floor(1.45 / 0.2)
    for row in range(20):
        if not 1.7 <= (row + 0.5) * 0.2 <= 2.3:
            m[row, col] = (0.0, 1.0, 0.0)
    grid = EvidenceGrid.from_masses(m, cell_size_m=0.2)
    ys = np.arange(0.0, 4.0 + 1e-9, 0.02)
    ys = ys[np.abs(ys - 2.0) >= 0.3 - 1e-9]
    obs = Observation(x_m=1.2, y_m=2.0, heading_rad=0.0, goal_xy=(3.5, 2.0),
                      goal_tolerance_m=0.4, grid=grid, ranges_m=np.full(16, math.inf),
                      sonar_poses=pioneer.sonar_world_poses(1.2, 2.0, 0.0), time_s=0.0,
                      dt_s=0.1, max_speed_mps=0.5, max_turn_rate_radps=math.radians(90.0),
                      echo_points=np.stack([np.full(len(ys), 1.45), ys], axis=1))
    planner = control.make("planner")
    for k in range(12):
        planner(dataclasses.replace(obs, time_s=0.1 * k))
    assert any(sq for sq, _ in seen) and not all(sq for sq, _ in seen)
    # Near the goal, where the field cannot fall by a whole look-ahead (the normalisation by
    # the robot's own value): 0.4-1.4 m from it in the open.
    m = np.zeros((20, 20, 3))
    m[..., 0] = 1.0
    grid = EvidenceGrid.from_masses(m, cell_size_m=0.2)
    n = len(seen)
    for dist in (0.4, 0.7, 1.0, 1.4):
        control.make("planner")(dataclasses.replace(obs, grid=grid, goal_xy=(1.2 + dist, 2.1),
                                                    echo_points=np.zeros((0, 2))))
    assert len(seen) == n + 4
