"""The sonar ring as a sensor: poses, hand-worked ranges, limits, noise, determinism, faults."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim import pioneer
from robosim.geometry import Capsules
from robosim.sensing.base import RingParams
from robosim.sensing.ring import SonarRing, fan_offsets_rad

# shared/notes/pioneer2.md: (x m, y m, heading deg), numbered 0-15 clockwise from the left front.
TABLE = [
    (0.069, 0.136, 90),
    (0.114, 0.119, 50),
    (0.148, 0.078, 30),
    (0.166, 0.027, 10),
    (0.166, -0.027, -10),
    (0.148, -0.078, -30),
    (0.114, -0.119, -50),
    (0.069, -0.136, -90),
    (-0.157, -0.136, -90),
    (-0.203, -0.119, -130),
    (-0.237, -0.078, -150),
    (-0.255, -0.027, -170),
    (-0.255, 0.027, 170),
    (-0.237, 0.078, 150),
    (-0.203, 0.119, 130),
    (-0.157, 0.136, 90),
]

EXACT = RingParams(noise_std_m=0.0)


def square_room(size_m: float, thickness_m: float = 0.1) -> Capsules:
    """Walls whose centre lines are the sides of ``[0, size]^2``; inner faces at
    ``thickness/2`` and ``size - thickness/2``."""
    c = np.array([(0, 0), (size_m, 0), (size_m, size_m), (0, size_m)], float)
    return Capsules(c, np.roll(c, -1, axis=0), np.full(4, thickness_m / 2))


ROOM4 = square_room(4.0)
LONG_WALL = Capsules(np.array([[-50.0, 1.0]]), np.array([[50.0, 1.0]]), np.array([0.05]))


# --------------------------------------------------------------------------------------------
# Geometry
# --------------------------------------------------------------------------------------------


def test_poses_match_the_table() -> None:
    np.testing.assert_array_equal(pioneer.SONAR_POSES, np.array(TABLE, float))
    ring = SonarRing(ROOM4, EXACT)
    poses = ring.world_poses(0.0, 0.0, 0.0)
    np.testing.assert_allclose(poses[:, :2], np.array(TABLE)[:, :2], atol=1e-15)
    np.testing.assert_allclose(poses[:, 2], np.deg2rad(np.array(TABLE)[:, 2]), atol=1e-15)
    # Front headings are the paper's Fig. 4.
    assert sorted(np.array(TABLE)[:8, 2]) == [-90, -50, -30, -10, 10, 30, 50, 90]


def test_numbered_clockwise_from_left_front() -> None:
    h = np.deg2rad(np.array(TABLE)[:, 2])
    step = np.angle(np.exp(1j * (np.roll(h, -1) - h)))  # wrapped heading change to the next
    assert np.all(step[:-1] <= 0.0)  # never counter-clockwise
    assert TABLE[0][1] > 0 and TABLE[0][0] > 0  # 0 is on the left front
    side = [np.sign(y) for _, y, _ in TABLE]
    assert side[:7] == [1, 1, 1, 1, -1, -1, -1]  # left to right across the front
    assert side[8:] == [-1, -1, -1, -1, 1, 1, 1, 1]  # then right to left across the back


def test_world_poses_rotate_and_translate() -> None:
    ring = SonarRing(ROOM4, EXACT)
    p = ring.world_poses(1.0, 2.0, math.pi / 2)
    np.testing.assert_allclose(p[3], [1.0 - 0.027, 2.0 + 0.166, math.radians(100.0)], atol=1e-12)
    np.testing.assert_allclose(
        p, pioneer.sonar_world_poses(1.0, 2.0, math.pi / 2), rtol=0, atol=1e-15
    )


def test_fan_offsets() -> None:
    off = fan_offsets_rad(math.radians(15.0), 11)
    np.testing.assert_allclose(np.rad2deg(off), np.linspace(-7.5, 7.5, 11), atol=1e-12)
    assert off[5] == 0.0  # the axis
    np.testing.assert_array_equal(fan_offsets_rad(0.3, 1), [0.0])


# --------------------------------------------------------------------------------------------
# Hand-worked ranges
# --------------------------------------------------------------------------------------------


def test_hand_worked_ranges_in_square_room() -> None:
    """Robot at the centre of a 4 x 4 room (faces at 0.05 and 3.95), heading 0, no noise.
    The fan spans the heading +-7.5 deg in 1.5 deg steps; against a flat wall the nearest ray is
    the one closest to the wall's normal."""
    ring = SonarRing(ROOM4, EXACT)
    r = ring.read(2.0, 2.0, 0.0, np.random.default_rng(0))
    c25 = math.cos(math.radians(2.5))
    # Sonar 3 at (2.166, 2.027) heading 10: rays 2.5 .. 17.5 deg, the 2.5 deg ray meets x = 3.95.
    assert r[3] == pytest.approx((3.95 - 2.166) / c25, abs=1e-12)
    assert r[4] == pytest.approx((3.95 - 2.166) / c25, abs=1e-12)
    # Sonar 0 at (2.069, 2.136) heading 90: the axis meets y = 3.95.
    assert r[0] == pytest.approx(3.95 - 2.136, abs=1e-12)
    # Sonar 7 at (2.069, 1.864) heading -90: y = 0.05.
    assert r[7] == pytest.approx(1.864 - 0.05, abs=1e-12)
    # Sonar 11 at (1.745, 1.973) heading -170: the -177.5 deg ray meets x = 0.05.
    assert r[11] == pytest.approx((1.745 - 0.05) / c25, abs=1e-12)
    # Sonar 2 at (2.148, 2.078) heading 30: rays 22.5 .. 37.5; the 22.5 deg ray meets x = 3.95
    # at y = 2.078 + 1.802 tan 22.5 (< 3.95), nearer than any ray meets y = 3.95.
    assert r[2] == pytest.approx((3.95 - 2.148) / math.cos(math.radians(22.5)), abs=1e-12)
    assert np.all(np.isfinite(r))


def test_noise_free_read_is_true_ranges() -> None:
    ring = SonarRing(ROOM4, EXACT)
    rng = np.random.default_rng(1)
    for heading in (0.0, 0.7, -2.0):
        np.testing.assert_array_equal(
            ring.read(2.0, 1.5, heading, rng), ring.true_ranges(2.0, 1.5, heading)
        )


def test_beyond_max_range_is_inf() -> None:
    ring = SonarRing(square_room(20.0), RingParams(noise_std_m=0.05, noise_prop=0.05))
    r = ring.read(10.0, 10.0, 0.3, np.random.default_rng(2))
    assert r.shape == (16,) and r.dtype == np.float64
    assert np.all(r == math.inf)
    assert np.all(
        SonarRing(Capsules.empty(), EXACT).read(0, 0, 0, np.random.default_rng(2)) == math.inf
    )


def test_noisy_value_at_or_beyond_max_range_is_no_echo() -> None:
    """A wall 4.99 m ahead with 1 m of noise: readings are either < 5 m or inf, never >= 5."""
    wall = Capsules(np.array([[4.99, -30.0]]), np.array([[4.99, 30.0]]), np.array([0.0]))
    ring = SonarRing(
        wall, RingParams(noise_std_m=1.0, rays_per_sonar=1), sonar_poses=np.zeros((1, 3))
    )
    assert ring.true_ranges(0.0, 0.0, 0.0)[0] == pytest.approx(4.99)
    rng = np.random.default_rng(3)
    reads = np.array([ring.read(0.0, 0.0, 0.0, rng)[0] for _ in range(400)])
    finite = reads[np.isfinite(reads)]
    assert 100 < len(finite) < 300  # about half
    assert np.all(finite < 5.0) and np.all(finite >= 0.1)


def test_min_range_clamps() -> None:
    """The front sonars 0.05 m from a wall report min_range, with or without noise."""
    wall_x = 1.0 + 0.166 + 0.05 + 0.05  # face 0.05 ahead of sonars 3 and 4 (robot at x = 1)
    wall = Capsules(np.array([[wall_x, -10.0]]), np.array([[wall_x, 10.0]]), np.array([0.05]))
    for params in (EXACT, RingParams(noise_std_m=0.02, noise_prop=0.1)):
        ring = SonarRing(wall, params)
        rng = np.random.default_rng(4)
        for _ in range(20):
            r = ring.read(1.0, 0.0, 0.0, rng)
            assert r[3] == r[4] == params.min_range_m
            assert np.all(r >= params.min_range_m)


def test_readings_never_below_min_range_under_heavy_noise() -> None:
    ring = SonarRing(ROOM4, RingParams(noise_std_m=1.0, noise_prop=0.5))
    rng = np.random.default_rng(5)
    r = np.array([ring.read(2.0, 2.0, 0.1, rng) for _ in range(200)])
    assert np.all(r >= 0.1) and not np.any(np.isnan(r))
    assert np.all((r < 5.0) | (r == math.inf))


def test_noise_statistics() -> None:
    """Gaussian noise: mean ~0, std ~noise_std_m; proportional noise: within r * prop."""
    rng = np.random.default_rng(6)
    true = SonarRing(ROOM4, EXACT).true_ranges(2.0, 2.0, 0.0)
    ring = SonarRing(ROOM4, RingParams(noise_std_m=0.01))
    err = np.array([ring.read(2.0, 2.0, 0.0, rng) for _ in range(500)]) - true
    n = err.size
    assert abs(err.mean()) < 5 * 0.01 / math.sqrt(n)
    assert err.std() == pytest.approx(0.01, rel=0.05)
    ring = SonarRing(ROOM4, RingParams(noise_std_m=0.0, noise_prop=0.1))
    rel = np.array([ring.read(2.0, 2.0, 0.0, rng) for _ in range(500)]) / true - 1.0
    assert np.all(np.abs(rel) <= 0.1 + 1e-12) and rel.max() > 0.09 and rel.min() < -0.09


# --------------------------------------------------------------------------------------------
# Randomness
# --------------------------------------------------------------------------------------------

NOISY = RingParams(noise_std_m=0.02, noise_prop=0.02, dropout_prob=0.1)


def test_deterministic_for_a_seed() -> None:
    ring = SonarRing(ROOM4, NOISY)
    poses = [(2.0, 2.0, 0.0), (1.0, 3.0, 1.0), (3.2, 0.7, -2.5)]

    def run(seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        return np.array([ring.read(*p, rng) for p in poses * 5])

    a, b = run(42), run(42)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, run(43))


def test_fixed_number_of_draws() -> None:
    """Two generators with one seed stay in lockstep after reads with different hit patterns
    (all echoes, none, some) and different fault settings."""
    rings = [
        SonarRing(ROOM4, NOISY),
        SonarRing(Capsules.empty(), NOISY),
        SonarRing(LONG_WALL, RingParams(specular=True, dropout_prob=0.9, noise_std_m=0.0)),
        SonarRing(square_room(20.0), EXACT),
    ]
    rng1, rng2 = np.random.default_rng(7), np.random.default_rng(7)
    for _ in range(10):
        rings[0].read(2.0, 2.0, 0.3, rng1)
        rings[0].read(1.0, 1.0, 2.0, rng1)
        rings[1].read(2.0, 2.0, 0.3, rng2)
        rings[2].read(0.0, 0.0, 0.0, rng2)
    for ring in rings[2:]:
        ring.read(10.0, 10.0, 0.0, rng1)
    rings[3].read(10.0, 10.0, 0.0, rng2)
    rings[0].read(2.0, 2.0, 0.0, rng2)
    assert rng1.bit_generator.state == rng2.bit_generator.state
    assert rng1.random() == rng2.random()


# --------------------------------------------------------------------------------------------
# Faults
# --------------------------------------------------------------------------------------------


def test_specular_rejection_at_grazing_incidence() -> None:
    """A long wall along y = 1 (face at 0.95), robot at the origin heading 0.
    Sonar 3 (heading 10) meets it at 72.5 .. 87.5 deg from the normal: all rays rejected.
    Sonar 2 (heading 30): 52.5 .. 67.5 deg, all echo. Sonar 0 (heading 90): head-on."""
    rng = np.random.default_rng(8)
    plain = SonarRing(LONG_WALL, EXACT).read(0.0, 0.0, 0.0, rng)
    spec = SonarRing(LONG_WALL, RingParams(noise_std_m=0.0, specular=True)).read(0, 0, 0, rng)
    assert plain[3] == pytest.approx((0.95 - 0.027) / math.sin(math.radians(17.5)), abs=1e-12)
    assert spec[3] == math.inf
    assert plain[2] == pytest.approx((0.95 - 0.078) / math.sin(math.radians(37.5)), abs=1e-12)
    assert spec[2] == plain[2]
    assert spec[0] == plain[0] == pytest.approx(0.95 - 0.136, abs=1e-12)
    # A wider acceptance (75 deg) lets sonar 3's steepest rays (72.5, 74 deg) echo again.
    wide = RingParams(noise_std_m=0.0, specular=True, specular_max_incidence_rad=math.radians(75))
    assert SonarRing(LONG_WALL, wide).read(0, 0, 0, rng)[3] == plain[3]


def test_specular_falls_back_to_a_farther_accepted_ray() -> None:
    """A post grazed by the fan's edge ray at close range, a wall behind it head-on: with
    specular rejection the reading is the wall, not the post."""
    # Sonar 3 at (0.166, 0.027) heading 10 deg: its +7.5 deg edge ray (17.5 deg) just clips a post.
    ang = math.radians(17.5)
    u = np.array([math.cos(ang), math.sin(ang)])
    n = np.array([-u[1], u[0]])
    origin = np.array([0.166, 0.027])
    post_r = 0.2
    centre = origin + 1.0 * u + (post_r - 0.002) * n  # the ray enters 0.002 m inside its edge
    caps = Capsules(
        np.array([centre, [3.0, -10.0]]), np.array([centre, [3.0, 10.0]]), np.array([post_r, 0.05])
    )
    rng = np.random.default_rng(9)
    plain = SonarRing(caps, EXACT).read(0.0, 0.0, 0.0, rng)
    spec = SonarRing(caps, RingParams(noise_std_m=0.0, specular=True)).read(0.0, 0.0, 0.0, rng)
    assert plain[3] < 1.0  # the post
    wall = (2.95 - 0.166) / math.cos(math.radians(2.5))  # the 2.5 deg ray on the wall's face
    assert spec[3] == pytest.approx(wall, abs=1e-12)


def test_dropout_rate() -> None:
    p = 0.25
    ring = SonarRing(ROOM4, RingParams(noise_std_m=0.0, dropout_prob=p))
    assert np.all(np.isfinite(SonarRing(ROOM4, EXACT).true_ranges(2.0, 2.0, 0.0)))
    rng = np.random.default_rng(10)
    r = np.array([ring.read(2.0, 2.0, 0.0, rng) for _ in range(600)])
    n = r.size
    frac = np.mean(r == math.inf)
    assert abs(frac - p) < 5 * math.sqrt(p * (1 - p) / n)
    # The losses are independent of the sonar.
    per_sonar = np.mean(r == math.inf, axis=0)
    assert np.all(np.abs(per_sonar - p) < 5 * math.sqrt(p * (1 - p) / len(r)))
    all_lost = SonarRing(ROOM4, RingParams(dropout_prob=1.0)).read(2.0, 2.0, 0.0, rng)
    assert np.all(all_lost == math.inf)


# --------------------------------------------------------------------------------------------
# Parameters and other rings
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        {"rays_per_sonar": 0},
        {"rays_per_sonar": 2.5},
        {"min_range_m": 0.0},
        {"min_range_m": 6.0},
        {"max_range_m": math.inf},
        {"noise_std_m": -0.1},
        {"noise_prop": -1.0},
        {"dropout_prob": 1.5},
        {"divergence_rad": -0.1},
        {"specular_max_incidence_rad": 2.0},
    ],
)
def test_params_validated(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        RingParams(**kwargs)


def test_custom_sonar_poses_and_single_ray() -> None:
    poses = np.array([(0.0, 0.0, 0.0), (0.0, 0.0, 180.0)])
    ring = SonarRing(ROOM4, RingParams(noise_std_m=0.0, rays_per_sonar=1), sonar_poses=poses)
    r = ring.read(1.0, 2.0, 0.0, np.random.default_rng(11))
    np.testing.assert_allclose(r, [2.95, 0.95], atol=1e-12)
    assert ring.world_poses(1.0, 2.0, 0.0).shape == (2, 3)


def _reference_read(ring: SonarRing, x: float, y: float, th: float,
                    rng: np.random.Generator, dynamic: Capsules | None = None) -> np.ndarray:
    """The noise model of the ring's docstring in plain numpy, from the noise-free ranges."""
    p = ring.params
    true = ring.true_ranges(x, y, th, dynamic=dynamic)
    n = ring.n_sonars
    u, g = rng.uniform(-1.0, 1.0, n), rng.standard_normal(n)
    lost = rng.random(n) < p.dropout_prob
    echo = np.isfinite(true)
    t = np.where(echo, true, 0.0)
    noisy = t + t * p.noise_prop * u + p.noise_std_m * g
    out = np.maximum(noisy, p.min_range_m)
    out[noisy >= p.max_range_m] = math.inf
    out[t < p.min_range_m] = p.min_range_m
    out[~echo | lost] = math.inf
    return out


@pytest.mark.parametrize("params", [
    RingParams(noise_std_m=0.05, noise_prop=0.1, dropout_prob=0.2),
    RingParams(specular=True, noise_std_m=0.02, specular_max_incidence_rad=math.radians(40)),
])
def test_compiled_sense_equals_the_numpy_reference(params: RingParams) -> None:
    """``sense`` (one compiled pass) gives bit for bit the poses of ``world_poses`` and the
    readings of the noise model applied to ``true_ranges``, with the same draws."""
    ring = SonarRing(square_room(6.0), params)
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    poses_rng = np.random.default_rng(4)
    for _ in range(50):
        x, y = poses_rng.uniform(0.3, 5.7, 2)
        th = poses_rng.uniform(-math.pi, math.pi)
        poses, ranges = ring.sense(x, y, th, rng_a)
        np.testing.assert_array_equal(poses, ring.world_poses(x, y, th))
        np.testing.assert_array_equal(ranges, _reference_read(ring, x, y, th, rng_b))


def test_sense_rejects_a_non_finite_pose() -> None:
    ring = SonarRing(ROOM4, EXACT)
    with pytest.raises(ValueError, match="pose must be finite"):
        ring.sense(math.nan, 1.0, 0.0, np.random.default_rng(0))


def test_sense_by_fans_equals_sense_through_the_index() -> None:
    """Cast by ``cast_fans`` or through the index: on the same world and draws, both give
    the same poses and readings, bit for bit."""
    rng = np.random.default_rng(30)
    a = rng.uniform(0.0, 8.0, (40, 2))
    b = a + rng.uniform(-2.0, 2.0, (40, 2))
    caps = Capsules.concat([square_room(8.0), Capsules(a, b, rng.uniform(0.01, 0.2, 40))])
    params = RingParams(noise_std_m=0.03, noise_prop=0.05, dropout_prob=0.1, specular=True)
    fans, indexed = SonarRing(caps, params, fans=True), SonarRing(caps, params, fans=False)
    assert fans.fans and not indexed.fans
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    echoes = 0
    for _ in range(200):
        x, y = rng.uniform(0.2, 7.8, 2)
        th = rng.uniform(-math.pi, math.pi)
        pa, ra = fans.sense(x, y, th, rng_a)
        pb, rb = indexed.sense(x, y, th, rng_b)
        np.testing.assert_array_equal(pa, pb)
        np.testing.assert_array_equal(ra, rb)
        echoes += int(np.isfinite(ra).sum())
    assert echoes > 1000
    # By default, by the number of capsules: the fans on a small world, the index on a large.
    assert SonarRing(square_room(8.0), params).fans
    big = Capsules(np.zeros((100, 2)), np.ones((100, 2)), np.full(100, 0.1))
    assert not SonarRing(big, params).fans


@pytest.mark.parametrize("fans", [True, False])
def test_dynamic_capsules_are_sensed_as_the_rings_own(fans: bool) -> None:
    """Capsules given to ``sense`` as ``dynamic`` (movers now) give bit for bit the readings of
    a ring built over the static and dynamic capsules together, by the fans or the index, and
    the numpy reference's; with none, the ring's own readings."""
    rng = np.random.default_rng(8)
    room = square_room(6.0)
    params = RingParams(noise_std_m=0.02, noise_prop=0.05, dropout_prob=0.1, specular=True)
    ring = SonarRing(room, params, fans=fans)
    rng_a, rng_b, rng_c = (np.random.default_rng(9) for _ in range(3))
    nearer = 0
    for _ in range(60):
        centres = rng.uniform(0.5, 5.5, (3, 2))
        dyn = Capsules(centres, centres + rng.uniform(-0.3, 0.3, (3, 2)),
                       rng.uniform(0.1, 0.4, 3))
        both = SonarRing(Capsules.concat([room, dyn]), params, fans=fans)
        x, y = rng.uniform(0.3, 5.7, 2)
        th = rng.uniform(-math.pi, math.pi)
        pa, ra = ring.sense(x, y, th, rng_a, dynamic=dyn)
        pb, rb = both.sense(x, y, th, rng_b)
        np.testing.assert_array_equal(pa, pb)
        np.testing.assert_array_equal(ra, rb)
        np.testing.assert_array_equal(ra, _reference_read(ring, x, y, th, rng_c, dyn))
        nearer += int(np.sum(ring.true_ranges(x, y, th, dynamic=dyn) < ring.true_ranges(x, y, th)))
    assert nearer > 50  # the dynamic capsules were in sight, not only behind the walls
    empty = ring.sense(1.0, 1.0, 0.0, np.random.default_rng(1), dynamic=Capsules.empty())
    plain = ring.sense(1.0, 1.0, 0.0, np.random.default_rng(1))
    np.testing.assert_array_equal(empty[1], plain[1])


def test_dynamic_capsules_of_changing_count_are_cast_with_the_walls_each_time() -> None:
    """The fans cast the walls and the dynamic capsules together, in buffers of the ring's
    own: a reading among 3, then 5, then 2, then 3 capsules reads as a ring built over the
    walls and those capsules, and the walls' own readings stay the ring's."""
    rng = np.random.default_rng(4)
    room = square_room(6.0)
    params = RingParams()
    ring = SonarRing(room, params, fans=True)
    alone = SonarRing(room, params, fans=True)
    for count in (3, 5, 2, 3, 5):
        centres = rng.uniform(1.0, 5.0, (count, 2))
        dyn = Capsules(centres, centres, rng.uniform(0.2, 0.5, count))
        x, y = rng.uniform(0.5, 5.5, 2)
        th = rng.uniform(-math.pi, math.pi)
        _, got = ring.sense(x, y, th, np.random.default_rng(1), dynamic=dyn)
        _, want = SonarRing(Capsules.concat([room, dyn]), params, fans=True).sense(
            x, y, th, np.random.default_rng(1))
        np.testing.assert_array_equal(got, want)
        _, own = ring.sense(x, y, th, np.random.default_rng(1))
        np.testing.assert_array_equal(own, alone.sense(x, y, th, np.random.default_rng(1))[1])
