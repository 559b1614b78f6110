"""Sonar as it fails: the specular bounce's long reading, crosstalk, the ring fired in sequence,
the pioneer preset; each kernel against its numpy twin, each off by default."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robosim import control
from robosim.geometry import Capsules
from robosim.sensing.base import RingParams
from robosim.sensing.failures import (
    PRESETS,
    FiringSchedule,
    crosstalk,
    crosstalk_numpy,
    reflect_ranges,
    reflect_ranges_numpy,
)
from robosim.sensing.ring import SonarRing
from robosim.sim.simulation import Simulation, run
from robosim.sim.trace import TraceRecorder, replay_grid
from robosim.world import world_from_dict


def caps(*segs, radius=0.01):
    a = np.array([s[0] for s in segs], dtype=np.float64)
    b = np.array([s[1] for s in segs], dtype=np.float64)
    return Capsules(a, b, np.full(len(segs), radius))


def clutter():
    """A room with slanted walls and a post: many specular rays, many bounces."""
    return caps(((0, 0), (6, 0)), ((6, 0), (6, 6)), ((6, 6), (0, 6)), ((0, 6), (0, 0)),
                ((1.5, 4.0), (3.0, 5.2)), ((4.0, 1.0), (5.2, 2.6)), ((2.0, 2.0), (2.0, 2.0)))


MIRROR = caps(((1.5, -0.5), (2.5, 0.5)), ((1.0, 3.0), (3.0, 3.0)))
ONE_RAY = np.array([[0.0, 0.0, 0.0]])


def test_a_specular_wall_sends_back_the_long_path_of_its_bounce() -> None:
    p = RingParams(rays_per_sonar=1, noise_std_m=0.0, max_range_m=6.0, specular=True,
                   specular_max_incidence_rad=math.radians(30), specular_bounce=True)
    ring = SonarRing(MIRROR, p, sonar_poses=ONE_RAY)
    # 45 degrees on the mirror at about 2 m, mirrored up to the wall at y = 3: about 5 m
    r = ring.read(0.0, 0.0, 0.0, np.random.default_rng(0))[0]
    assert r == pytest.approx(2.0 + 3.0, abs=0.05)
    assert ring.true_ranges(0.0, 0.0, 0.0)[0] == pytest.approx(r, abs=1e-12)  # the twin
    miss = SonarRing(MIRROR, RingParams(**{**p.__dict__, "specular_bounce": False}),
                     sonar_poses=ONE_RAY)
    assert miss.read(0.0, 0.0, 0.0, np.random.default_rng(0))[0] == math.inf
    short = SonarRing(MIRROR, RingParams(**{**p.__dict__, "max_range_m": 4.5}),
                      sonar_poses=ONE_RAY)
    assert short.read(0.0, 0.0, 0.0, np.random.default_rng(0))[0] == math.inf  # out of range


def test_reflect_ranges_equals_its_numpy_twin() -> None:
    c = clutter()
    rng = np.random.default_rng(2)
    m = 400
    o = rng.uniform(0.4, 5.6, (m, 2))
    ang = rng.uniform(-math.pi, math.pi, m)
    from robosim.geometry import ray_cast

    hits = ray_cast(c, o, ang, max_range_m=5.0)
    cos_s = math.cos(math.radians(30))
    out = np.empty(m)
    reflect_ranges(o, ang, hits.dist_m, hits.cos_incidence, c.a, c.b, c.radius, 5.0, cos_s,
                   out)
    ref = reflect_ranges_numpy(o, ang, hits.dist_m, hits.cos_incidence, c.a, c.b, c.radius,
                               5.0, cos_s)
    assert np.sum(np.isfinite(out)) > 20  # bounces were found
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-9)
    assert np.array_equal(np.isfinite(out), np.isfinite(ref))


@pytest.mark.parametrize("fans", [True, False])
def test_sense_with_bounce_equals_true_ranges(fans: bool) -> None:
    p = RingParams(noise_std_m=0.0, specular=True, specular_bounce=True,
                   specular_max_incidence_rad=math.radians(30))
    ring = SonarRing(clutter(), p, fans=fans)
    prng = np.random.default_rng(5)
    longer = 0
    for _ in range(40):
        x, y = prng.uniform(0.5, 5.5, 2)
        th = prng.uniform(-math.pi, math.pi)
        r = ring.read(x, y, th, np.random.default_rng(0))
        np.testing.assert_allclose(r, np.maximum(ring.true_ranges(x, y, th), p.min_range_m),
                                   rtol=0, atol=1e-9)
        plain = SonarRing(clutter(), RingParams(**{**p.__dict__, "specular_bounce": False}))
        longer += int(np.sum(np.isfinite(r) & ~np.isfinite(plain.true_ranges(x, y, th))))
    assert longer > 0  # some misses became long readings


def test_the_draws_are_unchanged_unless_crosstalk_is_on() -> None:
    for p, extra in ((RingParams(specular=True, specular_bounce=True), 0),
                     (RingParams(crosstalk_prob=0.1), 2)):
        ring = SonarRing(clutter(), p)
        n = ring.n_sonars
        a, b = np.random.default_rng(1), np.random.default_rng(1)
        ring.sense(3.0, 3.0, 0.3, a)
        b.random(n), b.standard_normal(n), b.random(n)  # what the ring draws today
        for _ in range(extra):
            b.random(n)
        assert a.random() == b.random()


def test_crosstalk_equals_its_numpy_twin_and_hears_a_nearer_echo() -> None:
    rng = np.random.default_rng(3)
    n = 16
    poses = np.column_stack([rng.uniform(0, 1, n), rng.uniform(0, 1, n),
                             rng.uniform(-3, 3, n)])
    ranges = rng.uniform(0.2, 4.0, n)
    ranges[[2, 7]] = math.inf
    happen, which = rng.random(n), rng.random(n)
    out = np.empty(n)
    crosstalk(poses, ranges, happen, which, 0.5, 0.1, out)
    np.testing.assert_allclose(out, crosstalk_numpy(poses, ranges, happen, which, 0.5, 0.1),
                               rtol=0, atol=1e-12)
    assert np.any(out < ranges) and np.all(out <= ranges)
    # two sonars side by side facing a wall 1 m off: i hears j's echo at the same range
    poses = np.array([[0.0, 0.0, 0.0], [0.0, 0.2, 0.0]])
    got = np.empty(2)
    crosstalk(poses, np.array([math.inf, 1.0]), np.array([0.0, 1.0]), np.array([0.9, 0.0]),
              0.5, 0.1, got)
    assert got[0] == pytest.approx(0.5 * (1.0 + math.hypot(1.0, 0.2)))
    assert got[1] == 1.0


def test_the_pioneer_schedule_fires_front_and_rear_in_parallel() -> None:
    s = FiringSchedule(n_sonars=16, interval_s=0.04, arrays=2)
    fires = s.firings(0.0, 0.32)
    assert [round(t, 6) for t, _ in fires] == [round(0.04 * k, 6) for k in range(8)]
    assert [list(i) for _, i in fires] == [[k, k + 8] for k in range(8)]
    assert [round(t, 6) for t, _ in s.firings(0.1, 0.2)] == [0.12, 0.16]  # 0.2: the next
    with pytest.raises(ValueError):
        FiringSchedule(n_sonars=16, interval_s=0.0, arrays=2)


def room(**sonar):
    return world_from_dict({
        "name": "failures room", "arena": {"width": 8.0, "height": 6.0},
        "start": {"x": 1.0, "y": 1.5, "heading": 20}, "goal": {"x": 7.0, "y": 5.0},
        "walls": [{"points": [[4.0, 0.5], [5.0, 3.0]]}], "seed": 2,
        "grid": {"cell_size": 0.4}, "limits": {"max_time": 6.0}, "sonar": sonar})


class Arc:
    name = "arc"

    def __call__(self, obs: control.Observation) -> control.Command:
        return control.Command(0.3, 0.2)


def test_a_ring_fired_in_sequence_fuses_only_what_fired_and_replays() -> None:
    rec = TraceRecorder()
    box = []

    def on_step(s):
        rec(s)
        box.append(int(s.fired.sum()))

    run(room(fire_interval=0.04, fire_arrays=2), controller=Arc(), on_step=on_step)
    tr = rec.trace()
    assert tr.fired is not None
    per = tr.fired.sum(axis=1)
    assert set(per.tolist()) <= {4, 6} and 4 in per and 6 in per  # 2-3 slots of 2 a step
    sim = rec.sim
    np.testing.assert_array_equal(replay_grid(tr).masses, sim.grid.masses)
    allatonce = Simulation(room(), controller=Arc())
    allatonce.advance()
    assert allatonce.fired.all()


def test_the_pioneer_preset_sets_its_keys_and_a_key_beside_it_wins() -> None:
    w = room(preset="pioneer", specular_angle=45)
    s = w.sonar
    for k, v in PRESETS["pioneer"].items():
        if k != "specular_angle":
            assert getattr(s, k) == v
    assert s.specular_angle == 45
    assert room().sonar.fire_interval == 0.0 and not room().sonar.specular
    r = run(room(preset="pioneer"), controller=Arc())
    assert r.steps > 0


def test_the_preset_applies_to_a_validated_worlds_dump_too() -> None:
    """A benchmark's world dict holds every key at its default: the preset still applies,
    and a dumped preset world validates to itself."""
    d = room().model_dump(exclude_none=True)
    d["sonar"]["preset"] = "pioneer"
    w = world_from_dict(d)
    assert w.sonar.specular and w.sonar.fire_interval == PRESETS["pioneer"]["fire_interval"]
    again = world_from_dict(w.model_dump(exclude_none=True))
    assert again.sonar == w.sonar
