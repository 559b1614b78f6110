"""The planner's incremental cost-to-go: a field repaired after any sequence of cost changes
equals the field computed afresh, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import robosim
from robosim import evidence
from robosim.control import planner_field
from robosim.control import planner_rays as F
from robosim.control.planner import Planner
from robosim.paths import repair
from robosim.paths.base import RepairScratch
from robosim.paths.repair import RATIO_MIN, CostToGo
from robosim.paths.traversal import traversal_cost
from robosim.paths.wavefront import cost_to_go, dijkstra
from robosim.sim import Simulation
from tests.conftest import PAPER

E, OB, U = evidence.EMPTY, evidence.OBSTACLE, evidence.UNKNOWN
#: Cell costs as the planner makes them: empty, unknown, empty or unknown in the band,
#: an unconfirmed obstacle cell, impassable.
COSTS = np.array([1.0, 2.0, 4.0, 5.0, 20.0, np.inf])


def bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype=np.float64).tobytes()


def random_cost(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    p = rng.dirichlet(np.ones(len(COSTS)))
    return rng.choice(COSTS, size=shape, p=p)


def random_cell(rng: np.random.Generator, shape: tuple[int, ...]) -> tuple[int, int]:
    return int(rng.integers(0, shape[0])), int(rng.integers(0, shape[1]))


def random_problem(rng: np.random.Generator, lo: int, hi: int
                   ) -> tuple[tuple[int, ...], tuple[int, int], np.ndarray]:
    """A grid of ``lo``..``hi - 1`` cells a side, a goal in it and random costs, the goal's
    passable."""
    shape = tuple(int(v) for v in rng.integers(lo, hi, 2))
    goal = random_cell(rng, shape)
    cost = random_cost(rng, shape)
    cost[goal] = 1.0
    return shape, goal, cost


def change(rng: np.random.Generator, cost: np.ndarray, goal: tuple[int, int]) -> np.ndarray:
    """One step's change: a disc round a random point re-drawn (what a ring of sonars does),
    scattered cells, a wall drawn or erased, the goal's own cost, or nothing."""
    c = cost.copy()
    ny, nx = c.shape
    kind = rng.integers(0, 7)
    if kind == 0:  # a disc re-drawn
        r0, c0 = rng.integers(0, ny), rng.integers(0, nx)
        rad = rng.uniform(0.5, max(1.0, max(ny, nx) / 3))
        rr, cc = np.mgrid[:ny, :nx]
        disc = (rr - r0) ** 2 + (cc - c0) ** 2 <= rad ** 2
        c[disc] = random_cost(rng, (int(disc.sum()),))
    elif kind == 1:  # scattered cells
        k = int(rng.integers(1, max(2, c.size // 10)))
        c.flat[rng.integers(0, c.size, k)] = rng.choice(COSTS, k)
    elif kind == 2:  # a wall, or a gap in one
        r0 = rng.integers(0, ny)
        a, b = sorted(rng.integers(0, nx, 2))
        c[r0, a:b + 1] = np.inf if rng.random() < 0.6 else 1.0
    elif kind == 3:  # the goal's cost (kept passable)
        c[goal] = rng.choice(COSTS[:-1])
    elif kind == 4:  # cells next to the goal closed or opened
        r, q = goal
        c[max(r - 1, 0):r + 2, max(q - 1, 0):q + 2] = rng.choice([1.0, np.inf])
        c[goal] = 1.0
    elif kind == 5:  # a single cell
        c[rng.integers(0, ny), rng.integers(0, nx)] = rng.choice(COSTS)
    return c


@pytest.mark.slow
def test_a_field_computed_afresh_is_dijkstras() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        shape = tuple(int(v) for v in rng.integers(1, 30, 2))
        cost = random_cost(rng, shape)
        goal = random_cell(rng, shape)
        assert bits(CostToGo()(cost, goal)) == bits(dijkstra(cost, *goal))


@pytest.mark.parametrize("seed", range(8))
def test_a_repaired_field_equals_the_field_computed_afresh(seed: int) -> None:
    rng = np.random.default_rng(seed)
    shape, goal, cost = random_problem(rng, 2, 45)
    field = CostToGo()
    for _ in range(60):
        got = field(cost, goal)
        assert bits(got) == bits(cost_to_go(cost, goal))
        cost = change(rng, cost, goal)
    assert field.repairs > 40 and field.full >= 1
    assert field.repaired_cells > 0


def test_the_goal_closed_and_opened_and_moved_computes_afresh() -> None:
    rng = np.random.default_rng(11)
    cost = random_cost(rng, (20, 25))
    goal = (3, 4)
    cost[goal] = 1.0
    field = CostToGo()
    for new_goal, goal_cost in [((3, 4), np.inf), ((3, 4), np.inf), ((3, 4), 2.0),
                                ((10, 10), 1.0)]:
        cost = cost.copy()
        cost[new_goal] = goal_cost
        assert bits(field(cost, new_goal)) == bits(cost_to_go(cost, new_goal))
    # Afresh: the first field (goal closed), the goal reopened, the goal moved; the second
    # call (nothing changed) is a repair.
    assert field.full == 3 and field.repairs == 1


def test_the_caller_may_change_its_arrays_afterwards() -> None:
    cost = np.ones((10, 10))
    field = CostToGo()
    first = field(cost, (0, 0))
    kept = first.copy()
    cost[5, :8] = np.inf  # the caller's array changed in place
    first[:] = -1.0  # and the field handed out
    again = field(cost, (0, 0))
    assert bits(again) == bits(cost_to_go(cost, (0, 0)))
    field2 = CostToGo()
    field2(np.ones((10, 10)), (0, 0))
    assert bits(field2(np.ones((10, 10)), (0, 0))) == bits(kept)


def test_bad_costs_are_refused_as_cost_to_go_refuses_them() -> None:
    field = CostToGo()
    field(np.ones((4, 4)), (0, 0))
    bad = np.ones((4, 4))
    bad[2, 2] = np.nan
    with pytest.raises(ValueError, match="no NaN"):
        field(bad, (0, 0))
    bad[2, 2] = -1.0
    with pytest.raises(ValueError, match=">= 0"):
        field(bad, (0, 0))
    with pytest.raises(ValueError, match="outside"):
        field(np.ones((4, 4)), (4, 0))
    assert bits(field(np.ones((4, 4)), (0, 0))) == bits(cost_to_go(np.ones((4, 4)), (0, 0)))


def test_a_bounded_field_refuses_bad_arguments_and_settles_only_what_it_has() -> None:
    field = CostToGo()
    with pytest.raises(ValueError, match="no field to settle"):
        field.settle(10.0)
    with pytest.raises(ValueError, match="near_rc.*outside"):
        field(np.ones((4, 4)), (0, 0), near_rc=(0, 4), margin=1.0)
    with pytest.raises(ValueError, match="margin: must be >= 0"):
        field(np.ones((4, 4)), (0, 0), near_rc=(0, 1), margin=-1.0)
    # A 1 x 40 corridor, the goal at one end: bounded near it, the far end is left for later.
    cost = np.ones((1, 40))
    got = field(cost, (0, 0), near_rc=(0, 1), margin=2.0)
    fresh = cost_to_go(cost, (0, 0))
    assert 3.0 <= field.exact_below < 39.0
    assert bits(got[got < field.exact_below]) == bits(fresh[got < field.exact_below])
    assert bits(field.settle(np.inf)) == bits(fresh) and field.exact_below == np.inf


@pytest.mark.parametrize("seed", range(4))
def test_repairs_on_the_planners_own_costs(seed: int) -> None:
    """Decisions that change round a moving point, made into costs as the planner makes them
    (obstacle growth, the band, soft cells): every repaired field equals the fresh one."""
    rng = np.random.default_rng(100 + seed)
    ny, nx = 40, 48
    dec = np.full((ny, nx), U, dtype=np.int8)
    goal = (int(rng.integers(0, ny)), int(rng.integers(0, nx)))
    fields = {k: CostToGo() for k in (0, 1, 2)}
    r0, c0 = ny / 2, nx / 2
    rr, cc = np.mgrid[:ny, :nx]
    for _ in range(40):
        r0 = float(np.clip(r0 + rng.normal(0, 2), 0, ny - 1))
        c0 = float(np.clip(c0 + rng.normal(0, 2), 0, nx - 1))
        seen = (rr - r0) ** 2 + (cc - c0) ** 2 <= rng.uniform(4, 12) ** 2
        dec[seen] = rng.choice([E, OB, U], size=int(seen.sum()), p=[0.7, 0.2, 0.1])
        soft = rng.random((ny, nx)) < 0.3
        for k, field in fields.items():
            cost = traversal_cost(dec, inflate_cells=k, unknown_cost=2.0, band_cells=2,
                                  band_cost=3.0, soft=soft, soft_cost=20.0)
            cost[goal] = 1.0
            assert bits(field(cost, goal)) == bits(cost_to_go(cost, goal))


@pytest.mark.parametrize("low", [0.0, 1e-9, RATIO_MIN / 2])
def test_costs_the_repair_cannot_take_are_computed_by_dijkstra(low: float) -> None:
    """Zero costs (steps that add nothing: the field is then not the one fixed point) and
    ranges wider than RATIO_MIN (too many buckets) go to dijkstra, every call."""
    rng = np.random.default_rng(3)
    cost = random_cost(rng, (15, 17))
    goal = (7, 8)
    field = CostToGo()
    for _ in range(5):
        cost = change(rng, cost, goal)
        cost[rng.integers(0, 15), rng.integers(0, 17)] = low
        assert bits(field(cost, goal)) == bits(dijkstra(cost, *goal))
    assert field.repairs == 0 and field.full == 5


@pytest.mark.slow
def test_every_field_of_a_planner_run_equals_the_field_computed_afresh(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A planner's run (the paper's scene 9 at 0.2 m cells): every field its StageFields hands
    out, repaired or not, is cost_to_go's of the same costs below its ``exact_below`` (the
    robot's value among them where it is finite), and at least that above it."""
    calls = []
    kept = planner_field.StageFields.__call__

    def checked(self, stage, cost, goal_rc, **bounded):
        got = kept(self, stage, cost, goal_rc, **bounded)
        calls.append(stage)
        fresh = cost_to_go(cost, goal_rc)
        final = got < self.exact_below(stage)
        assert bits(got[final]) == bits(fresh[final]), (len(calls), stage)
        assert (got >= fresh).all(), (len(calls), stage)
        near = bounded.get("near_rc")
        assert near is None or not fresh[near] < np.inf or got[near] == fresh[near]
        return got

    monkeypatch.setattr(planner_field.StageFields, "__call__", checked)
    world = robosim.load_world(PAPER / "09_shallow_u_trap.yaml").with_overrides(
        cell_size=0.2, controller="planner", max_time=20.0)
    robosim.run(world)
    assert len(calls) >= 150


def ref_checks(dec: np.ndarray, cost: np.ndarray) -> np.ndarray | None:
    """The numpy twin of planner_field.checks_decisions: the obstacle cells of finite cost made
    unknown (None when there is none)."""
    through = (dec == evidence.OBSTACLE) & np.isfinite(cost)
    return np.where(through, np.int8(evidence.UNKNOWN), dec) if through.any() else None


def test_the_checks_decisions_equal_the_numpy_twin() -> None:
    rng = np.random.default_rng(5)
    codes = np.array([evidence.EMPTY, evidence.OBSTACLE, evidence.UNKNOWN], dtype=np.int8)
    for _ in range(200):
        shape = tuple(int(v) for v in rng.integers(1, 30, 2))
        dec = rng.choice(codes, size=shape, p=rng.dirichlet([1.0, 1.0, 1.0]))
        cost = np.where(rng.random(shape) < rng.random(), np.inf, 1.0)
        got, want = planner_field.checks_decisions(dec, cost), ref_checks(dec, cost)
        assert (got is None) == (want is None)
        if got is not None:
            np.testing.assert_array_equal(got, want)
            assert not got.flags.writeable


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["09_shallow_u_trap.yaml", "10_deep_u_trap.yaml"])
def test_the_checks_decisions_of_a_planner_run_equal_the_twin_step_by_step(
        monkeypatch: pytest.MonkeyPatch, scene: str) -> None:
    """StageFields.through, updated only where the memory's decisions and the stage's cost
    changed, gives at every step of a planner's run what the whole computation gives; and it
    did update most steps so, not compute afresh."""
    kept = planner_field.StageFields.through
    calls = {"all": 0, "listed": 0}
    listed = planner_field._through_at

    def counted(*args):
        calls["listed"] += 1
        return listed(*args)

    def checked(self, stage, dec, cost, moved):
        got = kept(self, stage, dec, cost, moved)
        calls["all"] += 1
        want = ref_checks(dec, cost)
        assert (got is None) == (want is None), calls
        if got is not None:
            np.testing.assert_array_equal(got, want, err_msg=str(calls))
        return got

    monkeypatch.setattr(planner_field.StageFields, "through", checked)
    monkeypatch.setattr(planner_field, "_through_at", counted)
    world = robosim.load_world(PAPER / scene).with_overrides(
        cell_size=0.2, controller="planner", max_time=40.0)
    robosim.run(world)
    assert calls["all"] >= 150 and calls["listed"] >= calls["all"]  # two lists a listed call


def test_the_checks_decisions_refuse_a_bad_cell_list_and_start_afresh() -> None:
    fields = planner_field.StageFields()
    dec = np.full((4, 5), evidence.OBSTACLE, dtype=np.int8)
    stage = (0, True, False)
    cost = fields.cost(stage, dec, moved=(1, None), inflate_cells=0, unknown_cost=2.0)
    assert fields.through(stage, dec, cost, (1, None)) is None  # every obstacle impassable
    dec2 = dec.copy()
    dec2[1, 1] = evidence.EMPTY
    cost2 = fields.cost(stage, dec2, moved=(2, np.array([6])), inflate_cells=0,
                        unknown_cost=2.0)
    with pytest.raises(ValueError, match="cell indices"):
        fields.through(stage, dec2, cost2, (2, np.array([20])))
    assert fields.through(stage, dec2, cost2, (2, np.array([6]))) is None


def test_a_view_of_the_field_kept_and_the_callers_copies() -> None:
    """CostToGo(copy=False) and settle(copy=False) hand out a read-only view of the field kept,
    which the next call changes in place (the planner's own use: it reads a field only until
    the stage's next call); by default, and from Planner.field and full_field, the caller's
    copy, which no later step changes."""
    rng = np.random.default_rng(3)
    cost = rng.choice([1.0, 2.0, np.inf], size=(30, 40), p=[0.6, 0.3, 0.1])
    cost[5, 5] = 1.0
    field = CostToGo()
    view = field(cost, (5, 5), copy=False)
    assert not view.flags.writeable and bits(view) == bits(dijkstra(cost, 5, 5))
    mine = field(cost, (5, 5))
    assert mine.flags.writeable
    before = mine.copy()
    cost2 = cost.copy()
    cost2[10:20, 10:12] = np.inf
    fresh2 = dijkstra(cost2, 5, 5)
    field(cost2, (5, 5), copy=False)
    assert bits(view) == bits(fresh2)  # the view follows the field kept
    assert bits(mine) == bits(before)  # the copy does not
    assert not field.settle(np.inf, copy=False).flags.writeable
    assert field.settle(np.inf).flags.writeable

    world = robosim.load_world(PAPER / "09_shallow_u_trap.yaml").with_overrides(
        cell_size=0.2, controller="planner")
    s = Simulation(world)
    for _ in range(5):
        s.advance()
    planner = s.controller
    full = planner.full_field()
    kept = full.copy()
    for _ in range(40):
        s.advance()
    assert bits(full) == bits(kept)
    assert not bits(planner.full_field()) == bits(kept)  # the field did change meanwhile


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(6))
def test_the_rays_read_final_values_once_settled_to_what_ray_unsettled_asks(seed: int) -> None:
    """On a field bounded near a cell, after changes: settled to ``ray_unsettled``'s answer
    (none when it says -1), every value the planner's rays read is the fresh field's, bit for
    bit: ``ray_fall`` and ``field_at`` at the robot give the same numbers. The fused
    ``ray_fall_bounded`` gives ray_fall's falls and ray_unsettled's answer, which is -1 once
    settled."""
    rng = np.random.default_rng(300 + seed)
    shape, goal, cost = random_problem(rng, 8, 40)
    field = CostToGo()
    dirs = np.linspace(-np.pi, np.pi, 16, endpoint=False)
    asked = 0
    for _ in range(60):
        near = random_cell(rng, shape)
        got = field(cost, goal, near_rc=near, margin=float(rng.uniform(0.0, 4.0)))
        fresh = cost_to_go(cost, goal)
        fr0, fc0 = near[0] + rng.uniform(-0.5, 0.5), near[1] + rng.uniform(-0.5, 0.5)
        step, n = float(rng.uniform(0.3, 1.0)), int(rng.integers(1, 12))
        need = F.ray_unsettled(got, cost, fr0, fc0, dirs, step, n, field.exact_below)
        fused = np.empty(len(dirs))
        assert F.ray_fall_bounded(got, cost, fr0, fc0, dirs, step, n, field.exact_below,
                                  fused) == need
        assert bits(fused) == bits(F.ray_fall(got, fr0, fc0, dirs, step, n))
        if need >= 0.0:
            asked += 1
            got = field.settle(need)
        assert F.ray_fall_bounded(got, cost, fr0, fc0, dirs, step, n, field.exact_below,
                                  fused) == -1.0
        assert bits(F.ray_fall(got, fr0, fc0, dirs, step, n)) == bits(
            F.ray_fall(fresh, fr0, fc0, dirs, step, n))
        assert bits(F.field_at(got, fr0, fc0)) == bits(F.field_at(fresh, fr0, fc0))
        cost = change(rng, cost, goal)
    assert asked > 5  # the rays did read past the bound


@pytest.mark.parametrize("margin", [None, 1.0])
def test_a_planner_steers_as_it_would_on_the_whole_field(
        monkeypatch: pytest.MonkeyPatch, margin: float | None) -> None:
    """The field made final only near the robot's value changes no decision: a run whose
    planner settles the whole field every step (as if it were never bounded) drives the same
    poses, bit for bit (the paper's scene 9 at 0.2 m cells), with the planner's own margin
    and with one of a single cost unit, where the steering reads past the bound most steps
    and must settle the field itself."""
    if margin is not None:
        monkeypatch.setattr(Planner, "_margin", lambda self, cs: margin)
    world = robosim.load_world(PAPER / "09_shallow_u_trap.yaml").with_overrides(
        cell_size=0.2, controller="planner", max_time=15.0)
    bounded = robosim.run(world)
    used = []
    step_field = Planner._step_field

    def whole(self, obs):
        step_field(self, obs)
        used.append(self._exact_below < np.inf)
        return self._settled(np.inf)

    monkeypatch.setattr(Planner, "_step_field", whole)
    settled = robosim.run(world)
    assert sum(used) > 50  # the bounded run did leave fields unfinished
    assert (settled.steps, settled.outcome) == (bounded.steps, bounded.outcome)
    assert bits(settled.trace) == bits(bounded.trace)


def test_a_queue_too_small_falls_back_to_dijkstra(monkeypatch: pytest.MonkeyPatch) -> None:
    """repair_field stops when its queue is full (-2); CostToGo then gives dijkstra's field and
    computes the next one afresh."""

    def tiny(n: int) -> RepairScratch:
        return RepairScratch(np.zeros((2, n), dtype=np.uint8), np.empty((2, n), dtype=np.int64),
                             np.empty(2 * n, dtype=np.int64), np.empty(2 * n),
                             np.empty((2, 8), dtype=np.int64), np.empty(8))

    rng = np.random.default_rng(5)
    cost = random_cost(rng, (20, 20))
    cost[3, 3] = 1.0
    field = CostToGo()
    monkeypatch.setattr(repair, "_scratch", tiny)
    assert bits(field(cost, (3, 3))) == bits(dijkstra(cost, 3, 3))
    view = field(cost, (3, 3), copy=False)  # afresh too, and read-only as a view would be
    assert bits(view) == bits(dijkstra(cost, 3, 3)) and not view.flags.writeable
    monkeypatch.undo()
    cost = change(rng, cost, (3, 3))
    assert bits(field(cost, (3, 3))) == bits(dijkstra(cost, 3, 3))
    assert field.full == 3 and field.repairs == 0


@pytest.mark.parametrize("seed", range(6))
def test_a_field_bounded_near_a_cell_is_final_below_its_bound(seed: int) -> None:
    """With ``near_rc``, after any sequence of changes and settles: the values below
    ``exact_below`` are the fresh field's, bit for bit (the near cell's among them when it
    reaches the goal), every other cell's fresh value is at least the bound and the value
    held at least the fresh one; settling to a bound makes every value below it final, to inf
    the whole field."""
    rng = np.random.default_rng(200 + seed)
    shape, goal, cost = random_problem(rng, 2, 45)
    field = CostToGo()
    bounded = 0
    for _ in range(60):
        near = random_cell(rng, shape)
        got = field(cost, goal, near_rc=near, margin=float(rng.uniform(0.0, 20.0)))
        fresh = cost_to_go(cost, goal)
        for _ in range(2):
            bound = field.exact_below
            final = got < bound
            assert bits(got[final]) == bits(fresh[final])
            assert (fresh[~final] >= bound).all() and (got >= fresh).all()
            assert not fresh[near] < np.inf or got[near] == fresh[near]
            bounded += bound < np.inf
            if rng.random() < 0.5:
                break
            to = np.inf if rng.random() < 0.3 else float(rng.uniform(0.0, 100.0))
            got = field.settle(to)
            assert field.exact_below > to or field.exact_below == np.inf
            if to == np.inf:
                assert bits(got) == bits(fresh)
        cost = change(rng, cost, goal)
    assert bounded > 10  # the bound did stop some wavefronts short


@pytest.mark.parametrize("seed", range(6))
def test_a_field_told_the_changed_cells_equals_the_field_computed_afresh(seed: int) -> None:
    """Given the cells whose costs changed (with some unchanged ones, in any order, now and
    then none, or after a call that compared every cell), bounded near a cell or not and
    settled: the same field as computed afresh below its bound, and the whole of it once
    settled."""
    rng = np.random.default_rng(300 + seed)
    shape, goal, cost = random_problem(rng, 2, 45)
    field = CostToGo()
    listed = 0
    for _ in range(60):
        new = change(rng, cost, goal)
        cells = np.flatnonzero(new != cost)  # (inf equals inf)
        extra = rng.integers(0, new.size, int(rng.integers(0, 5)))
        changed = rng.permutation(np.concatenate([cells, extra])).astype(np.int64)
        cost = new
        told = None if rng.random() < 0.15 else changed
        listed += told is not None
        near = random_cell(rng, shape) if rng.random() < 0.5 else None
        got = field(cost, goal, near_rc=near, margin=float(rng.uniform(0.0, 20.0)),
                    changed=told)
        fresh = cost_to_go(cost, goal)
        final = got < field.exact_below
        assert bits(got[final]) == bits(fresh[final])
        if rng.random() < 0.3:
            assert bits(field.settle(np.inf)) == bits(fresh)
    assert listed > 40 and field.repairs > 30


def test_a_changed_cell_left_out_is_a_different_field_and_a_bad_one_is_refused() -> None:
    """The list is trusted: a changed cell left out of it is not seen (this is what the
    test above would catch), and an index outside the grid is refused, naming the list."""
    cost = np.ones((12, 12))
    field = CostToGo()
    field(cost, (0, 0))
    wall = cost.copy()
    wall[6, :] = np.inf
    half = np.arange(6 * 12, 6 * 12 + 6, dtype=np.int64)  # half the wall's cells
    assert bits(field(wall, (0, 0), changed=half)) != bits(cost_to_go(wall, (0, 0)))
    with pytest.raises(ValueError, match="changed"):
        field(cost, (0, 0), changed=np.array([cost.size], dtype=np.int64))
    assert bits(field(wall, (0, 0))) == bits(cost_to_go(wall, (0, 0)))  # afresh after it


def test_a_field_told_the_changed_cells_takes_costs_it_cannot_repair_to_dijkstra() -> None:
    """Told a changed cell whose cost the repair cannot take (a range wider than RATIO_MIN),
    the field is dijkstra's; once that cost is gone the field is repaired again, told the
    changed cells, and is still the fresh one's."""
    rng = np.random.default_rng(5)
    cost = random_cost(rng, (15, 17))
    goal = (7, 8)
    cost[goal] = 1.0
    field = CostToGo()
    field(cost, goal)
    for low in (RATIO_MIN / 2, 1.0):
        new = cost.copy()
        new[3, 4] = low
        got = field(new, goal, changed=np.array([3 * 17 + 4], dtype=np.int64))
        assert bits(got) == bits(dijkstra(new, *goal))
        cost = new
    # Afresh: the first field, dijkstra's for the cost it cannot take, then the field after
    # it (none of them a repair).
    assert field.full == 3 and field.repairs == 0
    for _ in range(5):
        new = change(rng, cost, goal)
        got = field(new, goal, changed=np.flatnonzero(new != cost).astype(np.int64))
        assert bits(got) == bits(cost_to_go(new, goal))
        cost = new
    assert field.repairs == 5
