"""DWA: the compiled arcs and objective equal their numpy twins, an arc's distance is the
geometry's, the window is the drive's, and it reaches the goal past a wall."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim import control, sim
from robosim.control import dwa
from robosim.control.base import Observation
from robosim.evidence.grid import EvidenceGrid
from robosim.world import load_world
from robosim.world.bundled import bundled_root


def obs_with(obstacle: np.ndarray, *, xy=(2.0, 2.0), heading_rad=0.0, goal_xy=(3.9, 3.9),
             v_mps=0.3, omega_radps=0.0, ranges=None) -> Observation:
    """An observation on 0.1 m cells whose obstacle cells are ``obstacle (ny, nx)`` (bool)."""
    masses = np.tile([0.0, 0.0, 1.0], (*obstacle.shape, 1))
    masses[obstacle] = [0.0, 0.9, 0.1]
    grid = EvidenceGrid.from_masses(masses, cell_size_m=0.1)
    poses = np.zeros((16, 3))
    poses[:, 0], poses[:, 1] = xy
    poses[:, 2] = np.linspace(-math.pi, math.pi, 16, endpoint=False)
    return Observation(x_m=xy[0], y_m=xy[1], heading_rad=heading_rad, goal_xy=goal_xy,
                       goal_tolerance_m=0.4, grid=grid,
                       ranges_m=np.full(16, np.inf) if ranges is None else ranges,
                       sonar_poses=poses, time_s=0.0, dt_s=0.1, max_speed_mps=0.5,
                       max_turn_rate_radps=math.pi / 2, v_mps=v_mps, omega_radps=omega_radps)


@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_arcs_and_objective_equal_their_numpy_twins(seed: int) -> None:
    rng = np.random.default_rng(seed)
    obstacle = rng.random((40, 40)) < 0.05
    ranges = np.where(rng.random(16) < 0.5, rng.uniform(0.3, 3.0, 16), np.inf)
    obs = obs_with(obstacle, xy=(float(rng.uniform(1, 3)), float(rng.uniform(1, 3))),
                   heading_rad=float(rng.uniform(-3, 3)), v_mps=float(rng.uniform(0, 0.5)),
                   omega_radps=float(rng.uniform(-1, 1)), ranges=ranges)
    p = dwa.DWAParams()
    vs, ws = dwa.dynamic_window(obs, p)
    got = dwa.arc_distances(obs, vs, ws, radius_m=dwa.robot_radius_m(p), cap_m=p.horizon_m)
    ref = dwa.arc_distances_numpy(obs, vs, ws, radius_m=dwa.robot_radius_m(p),
                                  cap_m=p.horizon_m)
    assert (got < p.horizon_m).any()
    np.testing.assert_allclose(got, ref, rtol=1e-9, atol=1e-9)
    g = np.empty(got.shape)
    i, j = dwa._choose_kernel(got, vs, ws, obs.x_m, obs.y_m, obs.heading_rad, *obs.goal_xy,
                              obs.dt_s, obs.max_speed_mps, obs.max_accel_mps2,
                              obs.max_turn_accel_radps2, p.alpha, p.beta, p.gamma,
                              p.horizon_m, p.smooth, g)
    g_ref, i_ref, j_ref = dwa.choose_numpy(obs, p, got, vs, ws)
    np.testing.assert_allclose(g, g_ref, rtol=1e-12, atol=1e-12)
    assert (i, j) == (i_ref, j_ref)


def test_a_laser_return_blocks_an_arc_that_no_sonar_or_cell_does() -> None:
    """With a laser the last scan's returns are obstacle points beside the ring's echoes and
    the cells: one return 1.2 m straight ahead on an empty grid, no sonar echo, shortens the
    straight arc to where the disc meets it, in the compiled arcs and their twins alike, and
    the step turns away from it or slows."""
    import dataclasses

    obs = obs_with(np.zeros((40, 40), dtype=bool), xy=(2.0, 2.05))
    n = 181
    poses = np.zeros((n, 3))
    poses[:, 0], poses[:, 1] = 2.0, 2.05
    poses[:, 2] = np.linspace(-math.pi / 2, math.pi / 2, n)
    ranges = np.full(n, np.inf)
    ranges[n // 2] = 1.2  # the beam straight ahead
    lasered = dataclasses.replace(obs, laser_poses=poses, laser_ranges_m=ranges)
    r = 0.375
    vs, ws = np.array([0.3]), np.array([0.0, 0.3])
    assert dwa.arc_distances(obs, vs, ws, radius_m=r, cap_m=3.0)[0, 0] == 3.0
    got = dwa.arc_distances(lasered, vs, ws, radius_m=r, cap_m=3.0)
    assert got[0, 0] == pytest.approx(1.2 - r, abs=1e-12)
    np.testing.assert_allclose(got, dwa.arc_distances_numpy(lasered, vs, ws, radius_m=r,
                                                            cap_m=3.0), atol=1e-9)
    np.testing.assert_array_equal(got, dwa.arc_distances_plain(lasered, vs, ws, radius_m=r,
                                                               cap_m=3.0))
    goal_ahead = dataclasses.replace(lasered, goal_xy=(3.9, 2.05))
    free = dwa.DWA()(dataclasses.replace(goal_ahead, laser_ranges_m=np.full(n, np.inf)))
    blocked = dwa.DWA()(goal_ahead)
    assert (blocked.v_mps, blocked.omega_radps) != (free.v_mps, free.omega_radps)


def test_an_arcs_distance_is_where_the_disc_first_touches() -> None:
    """One obstacle cell centred 1.45 m straight ahead: the straight arc meets it after
    1.45 - r; a left circle of radius 1 through a cell on it meets it after R (φ - δ)."""
    obstacle = np.zeros((40, 40), dtype=bool)
    obstacle[20, 34] = True  # centre (3.45, 2.05)
    obs = obs_with(obstacle, xy=(2.0, 2.05))
    r = 0.375
    d = dwa.arc_distances(obs, np.array([0.3]), np.array([0.0]), radius_m=r, cap_m=3.0)
    assert d[0, 0] == pytest.approx(1.45 - r, abs=1e-12)
    # Left turn of radius 1: centre (2.05, 3.05); the cell at 90° round it lies on the path.
    obstacle[:] = False
    obstacle[30, 30] = True  # centre (3.05, 3.05): a quarter turn from the start
    obs = obs_with(obstacle, xy=(2.05, 2.05))
    d = dwa.arc_distances(obs, np.array([0.3]), np.array([0.3]), radius_m=r, cap_m=3.0)
    delta = math.acos((1 + 1 - r * r) / 2)
    assert d[0, 0] == pytest.approx(math.pi / 2 - delta, abs=1e-9)
    # On the spot: never blocked.
    d = dwa.arc_distances(obs, np.array([0.0]), np.array([0.5]), radius_m=r, cap_m=3.0)
    assert d[0, 0] == 3.0


def test_the_window_is_what_the_drive_reaches_in_a_step() -> None:
    obs = obs_with(np.zeros((40, 40), dtype=bool), v_mps=0.3, omega_radps=0.2)
    vs, ws = dwa.dynamic_window(obs, dwa.DWAParams())
    assert vs[0] == pytest.approx(0.3 - 0.1) and vs[-1] == pytest.approx(0.4)
    turn = math.radians(360.0) * 0.1
    assert ws[0] == pytest.approx(0.2 - turn) and ws[-1] == pytest.approx(0.2 + turn)


def test_a_wall_close_ahead_makes_fast_arcs_inadmissible() -> None:
    """A wall 0.5 m ahead of the disc: at 0.4 m/s the robot cannot stop in time (0.4 >
    sqrt(2 * 0.12 * 1.0) for the straight arcs), so DWA picks a slower or turning one."""
    obstacle = np.zeros((40, 40), dtype=bool)
    obstacle[:, 29] = True  # x = 2.95
    obs = obs_with(obstacle, xy=(2.0, 2.0), goal_xy=(3.9, 2.0), v_mps=0.4)
    cmd = control.make("dwa")(obs)
    assert cmd.v_mps < 0.4 - 1e-9


def test_dwa_params_are_checked() -> None:
    with pytest.raises(ValueError, match="horizon_m"):
        control.make("dwa", {"horizon_m": 0.0})


def test_dwa_reaches_the_goal_past_the_papers_scene_2() -> None:
    world = load_world(bundled_root() / "paper" / "02_wall_with_two_right_angles.yaml")
    r = sim.run(world.with_overrides(controller="dwa"))
    assert r.success, (r.outcome, r.reason)


def _random_obs(rng: np.random.Generator) -> Observation:
    obstacle = rng.random((40, 40)) < rng.uniform(0.02, 0.2)
    ranges = np.where(rng.random(16) < 0.5, rng.uniform(0.2, 3.0, 16), np.inf)
    return obs_with(obstacle, xy=(float(rng.uniform(1, 3)), float(rng.uniform(1, 3))),
                    heading_rad=float(rng.uniform(-3, 3)), v_mps=float(rng.uniform(0, 0.5)),
                    omega_radps=float(rng.uniform(-1.5, 1.5)), ranges=ranges)


def test_the_pruned_arcs_are_every_points_arcs_bit_for_bit() -> None:
    """The arcs' distances with points passed over (past an arc's reach round its circle,
    inside the disc) equal, exactly, every point's length minimised over all points; on
    windows of every size, tight turns among them."""
    rng = np.random.default_rng(7)
    p = dwa.DWAParams()
    r = dwa.robot_radius_m(p)
    shorter = 0
    for _ in range(60):
        obs = _random_obs(rng)
        vs, ws = dwa.dynamic_window(obs, p)
        # Wider windows than one step's too: arcs from on-the-spot turns to straight lines.
        for vs_, ws_ in ((vs, ws), (np.linspace(0.0, 0.5, 11), np.linspace(-1.6, 1.6, 41))):
            got = dwa.arc_distances(obs, vs_, ws_, radius_m=r, cap_m=p.horizon_m)
            ref = dwa.arc_distances_plain(obs, vs_, ws_, radius_m=r, cap_m=p.horizon_m)
            np.testing.assert_array_equal(got, ref)
            shorter += int((ref < p.horizon_m).sum())
    assert shorter > 1000  # the arcs met obstacles, often


def test_one_compiled_step_is_the_window_the_arcs_and_the_objective() -> None:
    rng = np.random.default_rng(3)
    p = dwa.DWAParams()
    for _ in range(30):
        obs = _random_obs(rng)
        vs, ws = dwa.dynamic_window(obs, p)
        dist = dwa.arc_distances_plain(obs, vs, ws, radius_m=dwa.robot_radius_m(p),
                                       cap_m=p.horizon_m)
        g = np.empty(dist.shape)
        i, j = dwa._choose_kernel(dist, vs, ws, obs.x_m, obs.y_m, obs.heading_rad,
                                  *obs.goal_xy, obs.dt_s, obs.max_speed_mps,
                                  obs.max_accel_mps2, obs.max_turn_accel_radps2, p.alpha,
                                  p.beta, p.gamma, p.horizon_m, p.smooth, g)
        a = control.make("dwa")
        a(obs)
        np.testing.assert_array_equal(a._vs, vs)
        np.testing.assert_array_equal(a._ws, ws)
        np.testing.assert_array_equal(a._dist, dist)
        np.testing.assert_array_equal(a._g, g)
    # numpy's linspace, step 0 included (a window pinned at both limits).
    out = np.empty(7)
    for lo, hi in ((0.0, 0.1), (0.2, 0.2), (-1.3, 0.7), (0.5, 0.5000000001)):
        dwa._linspace_into(lo, hi, out)
        np.testing.assert_array_equal(out, np.linspace(lo, hi, 7))


def test_points_behind_the_disc_shorten_only_tight_arcs_as_every_points_arcs_do() -> None:
    """Points behind the robot's disc (x < -r), each alone: the pruned arcs (which pass over
    such a point for arcs too wide to come round to it within the cap) equal every point's
    arcs bit for bit, and the tight arcs that come round past half a turn do meet them."""
    p = dwa.DWAParams()
    r, cap = dwa.robot_radius_m(p), p.horizon_m
    vs, ws = np.linspace(0.0, 0.5, 21), np.linspace(-1.6, 1.6, 81)
    met = 0
    for px in (-0.4, -0.55, -0.7, -0.9):
        for py in np.linspace(-1.4, 1.4, 29):
            lx, ly = np.array([px]), np.array([py])
            lr2 = lx * lx + ly * ly
            got = np.empty((len(vs), len(ws)))
            dwa._arcs_pruned(lx, ly, lr2, 1, False, vs, ws, r, cap, got)
            want = np.array([[dwa._arc_min(lx, ly, 1, v, w, r, cap) for w in ws] for v in vs])
            np.testing.assert_array_equal(got, want)
            met += int((want < cap).sum())
    assert met > 100  # behind points do shorten arcs: the case is exercised
