"""The local steering's compiled kernels against their numpy twins: random cases, bit for bit.

The numpy functions below are the steering's checks written with whole-array operations (the
reference): the compiled checks must give the same numbers, so that a run's every
decision, and its fingerprint, stays the same.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from robosim import pioneer
from robosim.control import steering
from robosim.control.base import Command, Observation
from robosim.control.steering import SteeringParams, _pairwise_sum
from robosim.evidence.base import OBSTACLE, PAPER_CELL_M
from robosim.evidence.grid import EvidenceGrid

CASES = 300

NUMPY_MAJOR = int(np.__version__.split(".")[0])


# --- the numpy twins (the steering's checks as whole-array operations) ---------------------------


def ref_echo_free_distance(obs: Observation, directions_rad: np.ndarray,
                           half_width_m: float) -> np.ndarray:
    dirs = np.asarray(directions_rad, dtype=np.float64).reshape(-1)
    pts = np.asarray(obs.echo_points, dtype=np.float64).reshape(-1, 2)
    c, s = np.cos(dirs)[:, None], np.sin(dirs)[:, None]
    dx, dy = pts[None, :, 0] - obs.x_m, pts[None, :, 1] - obs.y_m
    along = c * dx + s * dy
    ok = (along > 0.0) & (np.abs(-s * dx + c * dy) <= half_width_m)
    return np.where(ok, along, np.inf).min(axis=1, initial=np.inf)


def ref_grid_free_length(obs: Observation, directions_rad: np.ndarray, length_m: float,
                         half_width_m: float, arrive_m: float | None = None) -> np.ndarray:
    grid = obs.grid
    dec = grid.decisions()
    cs = grid.cell_size_m
    step = min(cs / 2.0, 0.1)
    s = np.arange(step, length_m + 1e-9, step)
    lateral = np.linspace(-half_width_m, half_width_m,
                          max(3, math.ceil(2 * half_width_m / cs) + 1))
    c, si = np.cos(directions_rad), np.sin(directions_rad)
    px = obs.x_m + c[:, None, None] * s[None, :, None] - si[:, None, None] * lateral[None, None, :]
    py = obs.y_m + si[:, None, None] * s[None, :, None] + c[:, None, None] * lateral[None, None, :]
    rows, cols = grid.cell_of(px, py)
    own_r, own_c = grid.cell_of(obs.x_m, obs.y_m)
    ny, nx = grid.shape
    rr, cc = np.clip(rows, 0, ny - 1), np.clip(cols, 0, nx - 1)
    hit = grid.inside(rows, cols) & (dec[rr, cc] == OBSTACLE)
    hit &= ~((rows == own_r) & (cols == own_c))
    goal_r, goal_c = grid.cell_of(*obs.goal_xy)
    hit &= ~((rows == goal_r) & (cols == goal_c))
    if arrive_m is not None:  # the arrival disc round the goal (choose_direction)
        gx, gy = obs.goal_xy
        r2 = arrive_m * arrive_m
        hit &= ~((px - gx) * (px - gx) + (py - gy) * (py - gy) < r2)
        mx = obs.x_m + c[:, None] * s[None, :] - gx
        my = obs.y_m + si[:, None] * s[None, :] - gy
        arrived = np.cumsum(mx * mx + my * my < r2, axis=1) > 0
        hit &= ~arrived[:, :, None]  # from where the middle enters the disc on
    hit = hit.any(axis=2)
    first = np.where(hit.any(axis=1), s[np.argmax(hit, axis=1)] - step, length_m)
    return np.maximum(first, 0.0)


def ref_mean_along(obs: Observation, field: np.ndarray, directions_rad: np.ndarray,
                   length_m: float) -> np.ndarray:
    grid = obs.grid
    step = min(grid.cell_size_m / 2.0, 0.2)
    s = np.arange(step, length_m + 1e-9, step)
    px = obs.x_m + np.cos(directions_rad)[:, None] * s[None, :]
    py = obs.y_m + np.sin(directions_rad)[:, None] * s[None, :]
    rows, cols = grid.cell_of(px, py)
    ny, nx = grid.shape
    vals = field[np.clip(rows, 0, ny - 1), np.clip(cols, 0, nx - 1)]
    return np.where(grid.inside(rows, cols), vals, 0.0).mean(axis=1)


def ref_drive_toward(obs: Observation, direction_rad: float, p: SteeringParams) -> Command:
    err = float(steering.wrap_angle(direction_rad - obs.heading_rad))
    omega = float(np.clip(p.turn_gain * err, -obs.max_turn_rate_radps, obs.max_turn_rate_radps))
    ahead = float(ref_echo_free_distance(obs, np.array([obs.heading_rad]),
                                         pioneer.HALF_WIDTH_M + p.clearance_m)[0]) - pioneer.FRONT_M
    gap = ahead - p.clearance_m
    if p.brake_mps2 > 0.0:
        gap -= obs.max_speed_mps * obs.dt_s
        v = min(obs.max_speed_mps, math.sqrt(2.0 * p.brake_mps2 * max(gap, 0.0)))
    else:
        v = obs.max_speed_mps * float(np.clip(gap / max(p.slow_m, 1e-6), 0.0, 1.0))
    v *= max(0.0, math.cos(err)) ** 2
    dist_goal = math.hypot(obs.goal_xy[0] - obs.x_m, obs.goal_xy[1] - obs.y_m)
    v = min(v, max(dist_goal, 0.05))
    return Command(v, omega)


def ref_choose_direction(obs: Observation, score: np.ndarray, dirs: np.ndarray,
                         p: SteeringParams) -> float | None:
    half_w = pioneer.HALF_WIDTH_M + p.clearance_m
    free = ref_grid_free_length(obs, dirs, p.lookahead_m, half_w, obs.goal_tolerance_m)
    near_ok = ref_echo_free_distance(obs, dirs, half_w) > pioneer.FRONT_M + p.clearance_m + 0.1
    dist_goal = math.hypot(obs.goal_xy[0] - obs.x_m, obs.goal_xy[1] - obs.y_m)
    for need in (p.lookahead_m, p.lookahead_m / 2, min(PAPER_CELL_M, p.lookahead_m / 4)):
        ok = near_ok & (free >= min(need, dist_goal) - 1e-9)
        if ok.any():
            return float(dirs[np.argmax(np.where(ok, score, -np.inf))])
    return None


def ref_target_done(obs: Observation, target: tuple[float, float], since_s: float,
                    p: SteeringParams) -> bool:
    tx, ty = target
    dist = math.hypot(tx - obs.x_m, ty - obs.y_m)
    if dist < p.step_m / 3:
        return True
    if obs.time_s - since_s > 2.0 * p.step_m / obs.max_speed_mps + 3.0:
        return True
    d = np.array([math.atan2(ty - obs.y_m, tx - obs.x_m)])
    half_w = pioneer.HALF_WIDTH_M + p.clearance_m
    if ref_grid_free_length(obs, d, dist, half_w, obs.goal_tolerance_m)[0] < dist - 1e-9:
        return True
    return bool(ref_echo_free_distance(obs, d, half_w)[0] <= pioneer.FRONT_M + p.clearance_m + 0.1)


# --- random cases -------------------------------------------------------------------------------


def bits(a) -> bytes:
    """The bytes of a float64 array (or float): equality of these is equality bit for bit,
    the sign of zero and NaN's payload included."""
    return np.ascontiguousarray(a, dtype=np.float64).tobytes()


def random_obs(rng: np.random.Generator, *, sparse: bool = False) -> Observation:
    """A grid of random size, origin and cell size whose masses give every decision (a tenth to
    a half obstacle cells), the robot anywhere in or near it, a goal, and echo points round it.
    ``sparse``: at most one cell in twenty an obstacle and the goal near the robot, so that
    corridors reach the goal's arrival disc."""
    cs = float(rng.choice([0.05, 0.1, 0.15, 0.2, 0.25, 0.8, 0.173, 1.0]))
    ny, nx = (int(v) for v in rng.integers(1, 60, 2))
    masses = rng.dirichlet([1.0, 1.0, 1.0], size=(ny, nx))
    p_obst = rng.uniform(0.0, 0.05) if sparse else rng.uniform(0.1, 0.5)
    obst = rng.random((ny, nx)) < p_obst
    masses[obst] = [0.1, 0.8, 0.1]
    x0, y0 = (float(v) for v in rng.uniform(-5.0, 5.0, 2))
    grid = EvidenceGrid.from_masses(masses, x_min_m=x0, y_min_m=y0, cell_size_m=cs)
    w, h = nx * cs, ny * cs
    x = x0 + float(rng.uniform(-0.2, 1.2)) * w
    y = y0 + float(rng.uniform(-0.2, 1.2)) * h
    if sparse or rng.random() < 0.3:  # the goal in a cell the corridor crosses
        gx, gy = x + float(rng.uniform(-1.5, 1.5)), y + float(rng.uniform(-1.5, 1.5))
    else:
        gx, gy = x0 + float(rng.uniform(0, 1)) * w, y0 + float(rng.uniform(0, 1)) * h
    k = int(rng.integers(0, 200))
    pts = np.column_stack([x + rng.normal(0.0, 1.5, k), y + rng.normal(0.0, 1.5, k)])
    pts[rng.random(k) < 0.1] = np.nan  # sonars without an echo
    return Observation(
        x_m=x, y_m=y, heading_rad=float(rng.uniform(-math.pi, math.pi)), goal_xy=(gx, gy),
        goal_tolerance_m=0.3, grid=grid, ranges_m=np.full(16, np.inf),
        sonar_poses=np.zeros((16, 3)), time_s=float(rng.uniform(0, 50)), dt_s=0.1,
        max_speed_mps=0.5, max_turn_rate_radps=1.7, echo_points=pts)


def random_dirs(rng: np.random.Generator) -> np.ndarray:
    if rng.random() < 0.5:
        return np.linspace(-math.pi, math.pi, int(rng.integers(1, 100)), endpoint=False)
    return rng.uniform(-4.0, 4.0, int(rng.integers(1, 20)))


def test_pairwise_sum_is_numpys_sum_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    for n in [*range(0, 300), 511, 512, 513, 1000, 1031, 4096]:
        a = rng.normal(0.0, 1.0, n) * 10.0 ** rng.uniform(-8, 8, n)
        assert bits(_pairwise_sum(a, 0, n)) == bits(a.sum()), n
        if n:  # a row of a 2-D array, as mean(axis=1) sees it
            m = np.vstack([a, a[::-1]])
            assert bits(_pairwise_sum(a[::-1].copy(), 0, n)) == bits(m.sum(axis=1)[1]), n


def test_grid_free_length_equals_the_numpy_twin() -> None:
    rng = np.random.default_rng(1)
    for _ in range(CASES):
        obs = random_obs(rng)
        dirs = random_dirs(rng)
        length = float(rng.choice([0.3, 1.0, 3.2, rng.uniform(0.1, 6.0)]))
        half_w = float(rng.choice([0.0, pioneer.HALF_WIDTH_M + 0.12, rng.uniform(0.0, 0.8)]))
        got = steering.grid_free_length(obs, dirs, length, half_w)
        want = ref_grid_free_length(obs, dirs, length, half_w)
        assert bits(got) == bits(want)


def test_echo_free_distance_equals_the_numpy_twin() -> None:
    rng = np.random.default_rng(2)
    for _ in range(CASES):
        obs = random_obs(rng)
        dirs = random_dirs(rng)
        half_w = float(rng.uniform(0.0, 0.8))
        assert bits(steering.echo_free_distance(obs, dirs, half_w)) == bits(
            ref_echo_free_distance(obs, dirs, half_w))


def test_echo_blocked_is_the_free_distance_within_reach() -> None:
    """``echo_blocked`` skips far points: its answer must still be the free distance's, also
    for points on the corridor's edge and at the reach (made to lie there below)."""
    rng = np.random.default_rng(12)
    answers = set()
    for _ in range(CASES):
        obs = random_obs(rng)
        dirs = random_dirs(rng)
        half_w = float(rng.uniform(0.0, 0.8))
        reach = float(rng.choice([pioneer.FRONT_M + 0.22, rng.uniform(0.0, 3.0)]))
        pts = np.asarray(obs.echo_points, dtype=np.float64)
        if rng.random() < 0.5 and len(pts) and len(dirs):  # points at the edges
            k = len(pts) // 2
            d = dirs[rng.integers(0, len(dirs), k)]
            along = reach * rng.choice([1.0, 1.0 - 1e-12, 1.0 + 1e-12], k)
            lat = half_w * rng.choice([-1.0, 1.0, 1.0 - 1e-12, 1.0 + 1e-12], k)
            pts[:k, 0] = obs.x_m + np.cos(d) * along - np.sin(d) * lat
            pts[:k, 1] = obs.y_m + np.sin(d) * along + np.cos(d) * lat
        want = ref_echo_free_distance(obs, dirs, half_w) <= reach
        got = steering.echo_blocked(obs, dirs, half_w, reach)
        assert got.dtype == np.bool_ and np.array_equal(got, want)
        answers.update(want.tolist())
    assert answers == {True, False}


def test_mean_along_equals_the_numpy_twin() -> None:
    rng = np.random.default_rng(3)
    for _ in range(CASES):
        obs = random_obs(rng)
        dirs = random_dirs(rng)
        length = float(rng.choice([3.2, 30.0, rng.uniform(0.2, 8.0)]))  # 30 m: > 128 samples
        field = obs.grid.masses[..., 0]
        assert bits(steering.mean_along(obs, field, dirs, length)) == bits(
            ref_mean_along(obs, field, dirs, length))


def test_choose_direction_equals_the_numpy_twin() -> None:
    rng = np.random.default_rng(4)
    p = SteeringParams()
    dirs = steering.candidate_directions(p)
    chosen = 0
    for case in range(2 * CASES):
        obs = random_obs(rng, sparse=case >= CASES)
        score = rng.normal(0.0, 1.0, len(dirs))
        if rng.random() < 0.2:  # ties: the first maximum wins
            score = np.round(score)
        want = ref_choose_direction(obs, score, dirs, p)
        got = steering.choose_direction(obs, score, dirs, p)
        assert (got is None) == (want is None)
        if want is not None:
            chosen += 1
            assert bits(got) == bits(want)
    assert chosen > CASES // 4  # the cases choose as well as block


def test_target_done_equals_the_numpy_twin() -> None:
    rng = np.random.default_rng(5)
    p = SteeringParams()
    answers = set()
    for case in range(2 * CASES):
        obs = random_obs(rng, sparse=case >= CASES)
        target = (obs.x_m + float(rng.uniform(-2, 2)), obs.y_m + float(rng.uniform(-2, 2)))
        since = obs.time_s - float(rng.uniform(0.0, 12.0))
        want = ref_target_done(obs, target, since, p)
        assert steering.target_done(obs, target, since, p) is want
        answers.add(want)
    assert answers == {True, False}


@pytest.mark.parametrize("brake", [0.0, 0.5])
def test_drive_toward_equals_the_numpy_twin(brake: float) -> None:
    rng = np.random.default_rng(6)
    p = SteeringParams(brake_mps2=brake)
    for _ in range(CASES):
        obs = random_obs(rng)
        direction = float(rng.choice([obs.heading_rad, rng.uniform(-7.0, 7.0)]))
        got, want = steering.drive_toward(obs, direction, p), ref_drive_toward(obs, direction, p)
        assert bits([got.v_mps, got.omega_radps]) == bits([want.v_mps, want.omega_radps])


def test_scalar_helpers_follow_numpys_rules() -> None:
    rng = np.random.default_rng(7)
    vals = [*rng.uniform(-20.0, 20.0, 2000), 0.0, -0.0, math.pi, -math.pi, 3 * math.pi,
            math.inf, -math.inf, math.nan]
    for v in vals:
        with np.errstate(invalid="ignore"):  # inf and NaN: numpy warns, Python does not
            want = float(steering.wrap_angle(v))
        assert bits(steering._wrap(v)) == bits(want)
        for lo, hi in ((-1.7, 1.7), (0.0, 1.0)):
            ref = float(np.clip(v, lo, hi))
            if v == 0.0 and ref == 0.0 and NUMPY_MAJOR < 2:
                # numpy 1.x gives the bound's +0.0 for -0.0 at a bound of 0.0, numpy 2 keeps
                # -0.0 (the rule _clip follows); the two zeros are equal.
                assert steering._clip(v, lo, hi) == ref
                continue
            assert bits(steering._clip(v, lo, hi)) == bits(ref)


def test_the_kernels_load_from_numbas_cache(tmp_path: Path) -> None:
    """The kernels work when loaded from the on-disk cache, not only when just compiled (a
    recursive numba function, cached, jumped to address 0 when loaded: ``_pairwise_sum``
    walks numpy's tree with a stack for that reason)."""
    code = ("import numpy as np; from robosim.control.steering import _pairwise_sum; "
            "a = np.arange(1000.0) / 7.0; print(_pairwise_sum(a, 0, 1000) == a.sum())")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    for _ in range(2):  # compiled and saved, then loaded
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, timeout=300)
        assert out.returncode == 0, out.stderr[-2000:]
        assert out.stdout.strip() == "True"
    assert any(tmp_path.rglob("*.nbc"))
