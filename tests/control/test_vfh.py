"""VFH+: the compiled polar histogram equals its numpy twin, the valleys give VFH+'s candidates,
the binary histogram keeps its state between the thresholds, and it drives past a wall."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim import control, sim
from robosim.control import vfh
from robosim.control.base import Observation
from robosim.evidence.grid import EvidenceGrid
from robosim.world import load_world
from robosim.world.bundled import bundled_root


def grid_obs(m_o: np.ndarray, *, cell_m: float, xy: tuple[float, float], heading_rad: float,
             goal_xy: tuple[float, float], v_mps: float = 0.0) -> Observation:
    """An observation on a grid whose obstacle masses are ``m_o`` (the rest unknown)."""
    masses = np.zeros((*m_o.shape, 3))
    masses[..., 1] = m_o
    masses[..., 2] = 1.0 - m_o
    grid = EvidenceGrid.from_masses(masses, cell_size_m=cell_m)
    return Observation(x_m=xy[0], y_m=xy[1], heading_rad=heading_rad, goal_xy=goal_xy,
                       goal_tolerance_m=0.4, grid=grid, ranges_m=np.full(16, np.inf),
                       sonar_poses=np.zeros((16, 3)), time_s=0.0, dt_s=0.1,
                       max_speed_mps=0.5, max_turn_rate_radps=math.pi / 2, v_mps=v_mps)


@pytest.mark.parametrize("seed", range(6))
def test_the_compiled_histogram_equals_its_numpy_twin(seed: int) -> None:
    rng = np.random.default_rng(seed)
    m_o = np.where(rng.random((60, 70)) < 0.15, rng.random((60, 70)), 0.0)
    xy = (float(rng.uniform(1, 6)), float(rng.uniform(1, 5)))
    goal = (float(rng.uniform(0, 7)), float(rng.uniform(0, 6)))
    heading = float(rng.uniform(-math.pi, math.pi))
    obs = grid_obs(m_o, cell_m=0.1, xy=xy, heading_rad=heading, goal_xy=goal)
    p = vfh.VFHParams()
    turn = float(rng.uniform(0.0, 0.4))
    hist, pr, pl = vfh.polar_histogram(obs, p, turn)
    dist_goal = math.hypot(goal[0] - xy[0], goal[1] - xy[1])
    ref, rr, rl = vfh.polar_histogram_numpy(
        m_o, x0_m=0.0, y0_m=0.0, cell_m=0.1, x_m=xy[0], y_m=xy[1], heading_rad=heading,
        window_m=min(p.window_m, dist_goal), enlarge_m=vfh.enlarge_m(p),
        a=p.magnitude_a, b=(p.magnitude_a - 1) / p.window_m ** 2, turn_radius_m=turn,
        tau_cell=p.tau_cell, goal_xy=goal, arrive_m=0.4, sectors=p.sectors)
    assert hist.sum() > 0.0
    np.testing.assert_allclose(hist, ref, rtol=1e-12, atol=1e-12)
    assert (pr, pl) == pytest.approx((rr, rl), abs=1e-12)


def test_a_wall_ahead_blocks_the_sectors_it_faces_enlarged_by_the_robot() -> None:
    """A wall of certain cells 1 m ahead (+x), 0.6 m long: its sectors are blocked, out to
    the enlargement angle past its ends; the sectors behind the robot are free."""
    m_o = np.zeros((40, 40))
    m_o[17:23, 30] = 1.0  # x = 3.05, y 1.7..2.3
    obs = grid_obs(m_o, cell_m=0.1, xy=(2.0, 2.0), heading_rad=0.0, goal_xy=(3.9, 3.9))
    p = vfh.VFHParams()
    hist, _, _ = vfh.polar_histogram(obs, p, 0.0)
    deg = np.degrees(np.arange(p.sectors) * 2 * math.pi / p.sectors)
    half_wall = math.degrees(math.atan2(0.3, 1.05))
    gamma = math.degrees(math.asin(vfh.enlarge_m(p) / 1.05))
    assert hist[0] > p.tau_high
    assert np.all(hist[(deg > half_wall + gamma + 5) & (deg < 360 - half_wall - gamma - 5)]
                  == 0.0)


def test_candidates_narrow_valley_middle_wide_valley_edges_and_target() -> None:
    free = np.zeros(72, dtype=bool)
    free[10:15] = True  # narrow (5 sectors): its middle, 12
    free[30:60] = True  # wide (30 sectors): 38 and 51, and the target 45 between
    assert vfh.candidate_sectors(free, target=45, s_max=16) == [12, 38, 51, 45]
    assert vfh.candidate_sectors(free, target=33, s_max=16) == [12, 38, 51]
    assert vfh.candidate_sectors(np.ones(72, dtype=bool), target=7, s_max=16) == [7]
    assert vfh.candidate_sectors(np.zeros(72, dtype=bool), target=7, s_max=16) == []
    wrap = np.zeros(72, dtype=bool)
    wrap[[70, 71, 0, 1, 2]] = True  # one valley across sector 0: its middle, 0
    assert vfh.candidate_sectors(wrap, target=30, s_max=16) == [0]


def test_the_binary_histogram_keeps_its_state_between_the_thresholds() -> None:
    """A density between tau_low and tau_high leaves a sector as it was: blocked after a
    denser step, free after a clear one."""
    ctl = control.make("vfh")
    p = ctl.p
    m_o = np.zeros((40, 40))
    strong = grid_obs(np.where(np.arange(40)[None, :] == 30, 1.0, 0.0) * np.ones((40, 1)),
                      cell_m=0.1, xy=(2.0, 2.0), heading_rad=0.0, goal_xy=(3.9, 2.0))
    ctl(strong)
    assert ctl.binary[0]
    # The same wall at a mass whose density lies between the thresholds.
    hist, _, _ = vfh.polar_histogram(strong, p, 0.0)
    scale = math.sqrt((p.tau_low + p.tau_high) / 2 / hist[0])
    m_o[:, 30] = scale
    mid = grid_obs(m_o, cell_m=0.1, xy=(2.0, 2.0), heading_rad=0.0, goal_xy=(3.9, 2.0))
    h_mid, _, _ = vfh.polar_histogram(mid, p, 0.0)
    assert p.tau_low < h_mid[0] < p.tau_high
    ctl(mid)
    assert ctl.binary[0]
    fresh = control.make("vfh")
    fresh(mid)
    assert not fresh.binary[0]


def test_vfh_params_are_checked() -> None:
    with pytest.raises(ValueError, match="tau_low"):
        control.make("vfh", {"tau_low": 5.0, "tau_high": 1.0})
    with pytest.raises(ValueError, match="unknown parameter"):
        control.make("vfh", {"window": 2.0})


def test_vfh_drives_round_the_papers_straight_wall() -> None:
    world = load_world(bundled_root() / "paper" / "03_straight_wall.yaml").with_overrides(
        controller="vfh")
    r = sim.run(world)
    assert r.cell_size_m == 0.1
    assert r.success, (r.outcome, r.reason)


@pytest.mark.parametrize("seed", range(8))
def test_the_compiled_selection_equals_its_numpy_twin(seed: int) -> None:
    """Thresholds, mask, valleys and cost: the same sector and the same binary histogram."""
    rng = np.random.default_rng(seed)
    p = vfh.VFHParams()
    a, b = control.make("vfh"), control.make("vfh")
    obs = grid_obs(np.zeros((10, 10)), cell_m=0.1, xy=(0.5, 0.5),
                   heading_rad=float(rng.uniform(-3, 3)), goal_xy=(0.9, 0.9))
    for _ in range(5):  # a few steps, so that the hysteresis carries state
        hist = np.where(rng.random(p.sectors) < 0.5, rng.uniform(0, 2 * p.tau_high, p.sectors),
                        0.0)
        phi_r, phi_l = -float(rng.uniform(0.5, math.pi)), float(rng.uniform(0.5, math.pi))
        target, heading, prev = (int(v) for v in rng.integers(0, p.sectors, 3))
        want = b.select_numpy(obs, hist, phi_r, phi_l, target, heading, prev)
        got = vfh._select_kernel(hist, a.binary, obs.heading_rad, phi_r, phi_l, p.tau_low,
                                 p.tau_high, target, heading, prev, p.s_max, p.mu_target,
                                 p.mu_heading, p.mu_previous, a._cands)
        assert got == want
        np.testing.assert_array_equal(a.binary, b.binary)


@pytest.mark.parametrize("seed", range(6))
def test_one_compiled_step_is_the_histogram_the_selection_and_the_command(seed: int) -> None:
    """The controller's one compiled call (sectors, histogram, selection, command) decides as
    its parts and the plain command do, bit for bit, over a few steps of carried state."""
    rng = np.random.default_rng(seed)
    p = vfh.VFHParams()
    a, b = control.make("vfh"), control.make("vfh")
    m_o = np.where(rng.random((60, 70)) < 0.03, rng.random((60, 70)), 0.0)
    chosen = 0
    for _ in range(6):
        xy = (float(rng.uniform(1, 6)), float(rng.uniform(1, 5)))
        goal = (float(rng.uniform(0, 7)), float(rng.uniform(0, 6)))
        obs = grid_obs(m_o, cell_m=0.1, xy=xy, heading_rad=float(rng.uniform(-7, 7)),
                       goal_xy=goal, v_mps=float(rng.uniform(0.0, 0.5)))
        got = a(obs)
        turn = abs(obs.v_mps) / obs.max_turn_rate_radps
        hist, phi_r, phi_l = vfh.polar_histogram(obs, p, turn)
        target = b.sector_of(math.atan2(goal[1] - xy[1], goal[0] - xy[0]))
        heading = b.sector_of(obs.heading_rad)
        prev = heading if b.previous is None else b.previous
        best = b.select_numpy(obs, hist, phi_r, phi_l, target, heading, prev)
        np.testing.assert_array_equal(a._hist, hist)
        np.testing.assert_array_equal(a.binary, b.binary)
        if best < 0:
            assert a.previous is None
            b.previous = None
            continue
        chosen += 1
        b.previous = best
        assert a.previous == best
        want = b.command_numpy(obs, hist, best)
        assert (got.v_mps, got.omega_radps) == (want.v_mps, want.omega_radps)
        assert math.copysign(1.0, got.v_mps) == math.copysign(1.0, want.v_mps)
    assert chosen > 0
