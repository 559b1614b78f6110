"""Ray casting against capsules: exact geometry (checked against pymunk), the bucket index (equal
to brute force bit for bit) and hand-worked cases."""

from __future__ import annotations

import math
from decimal import Decimal, getcontext

import numpy as np
import pymunk
import pytest

from robosim.geometry import CapsuleIndex, Capsules, RayHits, cast_fans, clearance, ray_cast

TOL_M = 1e-9


# --------------------------------------------------------------------------------------------
# Random worlds and rays
# --------------------------------------------------------------------------------------------


def random_capsules(rng: np.random.Generator, n_walls: int, n_posts: int, size_m: float = 10.0):
    """Walls (random segments, some joined end to end with equal radii: shared end caps make
    exact ties) and posts (a == b) in a ``size_m`` square."""
    a = rng.uniform(0.0, size_m, (n_walls, 2))
    ang = rng.uniform(-math.pi, math.pi, n_walls)
    length = rng.uniform(0.2, 4.0, n_walls)
    b = a + length[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    r = rng.uniform(0.005, 0.2, n_walls)
    # Chain every fourth wall onto the previous one (a corner).
    for i in range(1, n_walls, 4):
        a[i] = b[i - 1]
        r[i] = r[i - 1]
    pa = rng.uniform(0.0, size_m, (n_posts, 2))
    pr = rng.uniform(0.05, 0.5, n_posts)
    return Capsules(np.concatenate([a, pa]), np.concatenate([b, pa]), np.concatenate([r, pr]))


def _unit(theta: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(theta), np.sin(theta)], axis=-1)


def random_rays(rng: np.random.Generator, caps: Capsules, n_each: int):
    """Origins, angles and a maximum range per ray (so misses beyond range occur), of several
    kinds: anywhere; just outside a surface; grazing an end cap or post; shallow on a wall face;
    aimed at an end cap from beyond the end (inside the wall's slab); inside a capsule."""
    m = len(caps)
    origins, angles = [], []

    # 1. anywhere, including outside the world's bounds.
    origins.append(rng.uniform(-3.0, 13.0, (n_each, 2)))
    angles.append(rng.uniform(-math.pi, math.pi, n_each))

    # 2. just outside a surface (offset 1e-7 .. 1e-2 m), any direction.
    j = rng.integers(0, m, n_each)
    s = rng.uniform(0.0, 1.0, n_each)
    centre = caps.a[j] + s[:, None] * (caps.b[j] - caps.a[j])
    out = _unit(rng.uniform(-math.pi, math.pi, n_each))
    delta = 10.0 ** rng.uniform(-7, -2, n_each)
    origins.append(centre + (caps.radius[j] + delta)[:, None] * out)
    angles.append(rng.uniform(-math.pi, math.pi, n_each))

    # 3. grazing an end cap / post: tangent line offset by +-1e-9 .. 1e-5 m.
    j = rng.integers(0, m, n_each)
    end = np.where(rng.random(n_each)[:, None] < 0.5, caps.a[j], caps.b[j])
    th = rng.uniform(-math.pi, math.pi, n_each)
    u = _unit(th)
    perp = np.stack([-u[:, 1], u[:, 0]], axis=1)
    off = caps.radius[j] + rng.choice([-1.0, 1.0], n_each) * 10.0 ** rng.uniform(-9, -5, n_each)
    back = rng.uniform(0.5, 5.0, n_each)
    origins.append(end - back[:, None] * u + off[:, None] * perp)
    angles.append(th)

    # 4. shallow incidence on a wall face (1e-3 .. 0.2 rad).
    walls = np.flatnonzero(np.any(caps.a != caps.b, axis=1))
    j = rng.choice(walls, n_each)
    d = caps.b[j] - caps.a[j]
    wall_ang = np.arctan2(d[:, 1], d[:, 0])
    nrm = np.stack([-np.sin(wall_ang), np.cos(wall_ang)], axis=1)
    side = rng.choice([-1.0, 1.0], n_each)
    height = caps.radius[j] + rng.uniform(0.01, 0.5, n_each)
    graze = rng.uniform(1e-3, 0.2, n_each)
    target = (
        caps.a[j]
        + rng.uniform(0.1, 0.9, n_each)[:, None] * d
        + (side * caps.radius[j])[:, None] * nrm
    )
    along = height / np.tan(graze)
    origins.append(
        target
        - along[:, None] * _unit(wall_ang)
        + (side * (height - caps.radius[j]))[:, None] * nrm
    )
    angles.append(wall_ang - side * graze)

    # 5. aimed at an end cap from beyond the end, offset across the wall by up to 1.5 r.
    j = rng.choice(walls, n_each)
    d = caps.b[j] - caps.a[j]
    ln = np.hypot(d[:, 0], d[:, 1])
    t_hat = d / ln[:, None]
    n_hat = np.stack([-t_hat[:, 1], t_hat[:, 0]], axis=1)
    lat = rng.uniform(-1.5, 1.5, n_each) * caps.radius[j]
    dist = caps.radius[j] + rng.uniform(0.01, 2.0, n_each)
    origins.append(caps.a[j] - dist[:, None] * t_hat + lat[:, None] * n_hat)
    angles.append(np.arctan2(t_hat[:, 1], t_hat[:, 0]) + rng.normal(0.0, 0.3, n_each))

    # 6. inside a capsule.
    j = rng.integers(0, m, n_each)
    s = rng.uniform(0.0, 1.0, n_each)
    centre = caps.a[j] + s[:, None] * (caps.b[j] - caps.a[j])
    inside = rng.uniform(0.0, 0.9, n_each) * caps.radius[j]
    origins.append(centre + inside[:, None] * _unit(rng.uniform(-math.pi, math.pi, n_each)))
    angles.append(rng.uniform(-math.pi, math.pi, n_each))

    o = np.concatenate(origins)
    ang = np.concatenate(angles)
    max_range = rng.uniform(0.3, 12.0, len(ang))
    return o, ang, max_range


def pymunk_space(caps: Capsules, *, end_circles: bool) -> tuple[pymunk.Space, dict]:
    """Static pymunk shapes for the capsules: ``Segment`` for walls, ``Circle`` for posts; with
    ``end_circles`` every wall also gets a ``Circle`` at each end (the same set of points)."""
    space = pymunk.Space()
    body = space.static_body
    owner: dict = {}
    for j in range(len(caps)):
        a, b, r = tuple(caps.a[j]), tuple(caps.b[j]), float(caps.radius[j])
        shapes = []
        if a == b:
            shapes.append(pymunk.Circle(body, r, a))
        else:
            shapes.append(pymunk.Segment(body, a, b, r))
            if end_circles:
                shapes += [pymunk.Circle(body, r, a), pymunk.Circle(body, r, b)]
        for s in shapes:
            owner[s] = j
        space.add(*shapes)
    return space, owner


def in_end_slab(caps: Capsules, p: np.ndarray) -> bool:
    """Whether ``p`` lies outside every capsule but within ``r`` of some wall's centre LINE beyond
    that wall's ends (where Chipmunk's segment query can report the exit point, see below)."""
    if clearance(p[None], caps)[0] <= 0.0:
        return False  # inside: a hit at distance 0 in both
    for j in range(len(caps)):
        a, b, r = caps.a[j], caps.b[j], caps.radius[j]
        d = b - a
        ln = math.hypot(*d)
        if ln == 0.0:
            continue
        t_hat = d / ln
        w = p - a
        e = -w[0] * t_hat[1] + w[1] * t_hat[0]
        along = w @ t_hat
        if abs(e) < r and (along < 0.0 or along > ln):
            return True
    return False


def assert_matches_pymunk(caps, origins, angles, max_range, space, owner) -> int:
    """Compare each ray with ``space.segment_query_first``; returns the number of hits."""
    n_hits = 0
    filt = pymunk.ShapeFilter()
    for i in range(len(angles)):
        o = origins[i]
        u = np.array([math.cos(angles[i]), math.sin(angles[i])])
        end = o + max_range[i] * u
        q = space.segment_query_first(tuple(o), tuple(end), 0.0, filt)
        hit = ray_cast(caps, o[None], angles[i : i + 1], max_range_m=max_range[i])
        ctx = f"ray {i}: origin {tuple(o)}, angle {angles[i]!r}, range {max_range[i]!r}"
        if q is None:
            assert hit.capsule[0] == -1, ctx
            assert hit.dist_m[0] == math.inf and math.isnan(hit.cos_incidence[0]), ctx
            continue
        n_hits += 1
        assert hit.capsule[0] >= 0, ctx
        d_pm = q.alpha * max_range[i]
        assert abs(hit.dist_m[0] - d_pm) <= TOL_M, ctx
        # The capsule pymunk names is hit at that same distance (ties: another may be chosen).
        j = owner[q.shape]
        sub = Capsules(caps.a[j : j + 1], caps.b[j : j + 1], caps.radius[j : j + 1])
        d_j = ray_cast(sub, o[None], angles[i : i + 1], max_range_m=max_range[i]).dist_m[0]
        assert abs(d_j - d_pm) <= TOL_M, ctx
        if d_pm > 0.0:  # at alpha 0 (origin inside) pymunk's normal is not the surface's
            # pymunk's cap normal comes from its hit point: a point error of 1e-9 m turns it by
            # up to 1e-9 / r rad (it matters when grazing; see test_grazing_cap_is_exact).
            cos_pm = abs(u @ np.array(q.normal))
            tol = TOL_M * max(1.0, 1.0 / caps.radius[hit.capsule[0]])
            assert abs(hit.cos_incidence[0] - cos_pm) <= tol, ctx
    return n_hits


# --------------------------------------------------------------------------------------------
# Agreement with pymunk
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_agrees_with_pymunk_segment_and_circle(seed: int) -> None:
    """Against pymunk's own ``Segment``/``Circle`` shapes, for every ray whose origin is not in a
    wall's end slab (Chipmunk's one inexact case, covered by the next test)."""
    rng = np.random.default_rng(seed)
    caps = random_capsules(rng, 24, 12)
    o, ang, rmax = random_rays(rng, caps, 150)
    keep = np.array([not in_end_slab(caps, p) for p in o])
    assert keep.mean() > 0.7
    space, owner = pymunk_space(caps, end_circles=False)
    n_hits = assert_matches_pymunk(caps, o[keep], ang[keep], rmax[keep], space, owner)
    assert 0.3 * keep.sum() < n_hits < keep.sum()  # both hits and misses were exercised


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_agrees_with_pymunk_all_rays(seed: int) -> None:
    """All rays, with each wall given to pymunk as a ``Segment`` plus a ``Circle`` at each end
    (the same point set; the first hit of the union is then exact in Chipmunk too)."""
    rng = np.random.default_rng(seed)
    caps = random_capsules(rng, 24, 12)
    o, ang, rmax = random_rays(rng, caps, 150)
    space, owner = pymunk_space(caps, end_circles=True)
    n_hits = assert_matches_pymunk(caps, o, ang, rmax, space, owner)
    assert 0.3 * len(ang) < n_hits < len(ang)


def test_ray_from_end_slab_enters_through_the_cap() -> None:
    """A ray starting beside a wall's end line (within r of the centre line, beyond the end)
    enters through the end cap. Chipmunk's ``cpSegmentShapeSegmentQuery`` only tests the side line
    on the origin's side, and here reports where the ray LEAVES through it (x = 3.33); the entry
    through the cap disc is computed by hand."""
    caps = Capsules(np.array([[0.0, 0.0]]), np.array([[10.0, 0.0]]), np.array([1.0]))
    o = np.array([-5.0, 0.5])
    u = np.array([1.0, 0.06]) / math.hypot(1.0, 0.06)
    hit = ray_cast(caps, o[None], np.array([math.atan2(u[1], u[0])]), max_range_m=20.0)
    # |o + t u|^2 = 1: t = (o.u) negated minus the half chord.
    tc = -(o @ u)
    half = math.sqrt(1.0 - (o @ o - tc * tc))
    assert hit.dist_m[0] == pytest.approx(tc - half, abs=1e-12)
    assert hit.cos_incidence[0] == pytest.approx(half, abs=1e-12)
    assert (o + hit.dist_m[0] * u)[0] < 0.0  # on the cap, not the side face


def test_grazing_cap_is_exact() -> None:
    """Near-tangent rays on posts against a 60-digit decimal reference, to within what the
    problem's conditioning allows: the ray's offset h from the centre is only known to ~eps |c-o|
    once rounded, and the half chord sqrt(r^2 - h^2) amplifies that by h / half (Chipmunk's
    quadratic loses far more here, see the cos tolerance in assert_matches_pymunk)."""
    getcontext().prec = 60
    rng = np.random.default_rng(7)
    n = 200
    c = rng.uniform(0.0, 10.0, (n, 2))
    r = rng.uniform(0.005, 0.5, n)
    th = rng.uniform(-math.pi, math.pi, n)
    u = _unit(th)
    perp = np.stack([-u[:, 1], u[:, 0]], axis=1)
    off = r * (1.0 - 10.0 ** rng.uniform(-12, -2, n))
    o = c - rng.uniform(0.5, 5.0, n)[:, None] * u + off[:, None] * perp
    for i in range(n):
        cap = Capsules(c[i : i + 1], c[i : i + 1], r[i : i + 1])
        h = ray_cast(cap, o[i : i + 1], th[i : i + 1], max_range_m=10.0)
        ux, uy = Decimal(math.cos(th[i])), Decimal(math.sin(th[i]))
        cx, cy = Decimal(c[i, 0]) - Decimal(o[i, 0]), Decimal(c[i, 1]) - Decimal(o[i, 1])
        hh, rr = abs(ux * cy - uy * cx), Decimal(r[i])
        assert hh <= rr
        half = (rr * rr - hh * hh).sqrt()
        dh = 8 * 2.0**-53 * float(abs(cx) + abs(cy))  # rounding of h
        amp = float(hh / half)
        assert abs(h.dist_m[0] - float(cx * ux + cy * uy - half)) <= 1e-14 + dh * (1 + amp)
        assert abs(h.cos_incidence[0] - float(half / rr)) <= 1e-15 + dh * amp / r[i]


# --------------------------------------------------------------------------------------------
# The index
# --------------------------------------------------------------------------------------------


def assert_same(h1: RayHits, h2: RayHits) -> None:
    np.testing.assert_array_equal(h1.dist_m, h2.dist_m)
    np.testing.assert_array_equal(h1.capsule, h2.capsule)
    np.testing.assert_array_equal(h1.cos_incidence, h2.cos_incidence)  # nan == nan here


@pytest.mark.parametrize("bucket_m", [0.1, 0.37, 0.5, 1.0, 4.0, 50.0])
@pytest.mark.parametrize("seed", [10, 11])
def test_index_equals_brute_force(seed: int, bucket_m: float) -> None:
    rng = np.random.default_rng(seed)
    caps = random_capsules(rng, 60, 40)
    o, ang, rmax = random_rays(rng, caps, 300)
    idx = CapsuleIndex.build(caps, bucket_m=bucket_m)
    for max_range in (0.05, 1.0, 5.0, 30.0, math.inf):
        assert_same(
            ray_cast(caps, o, ang, max_range_m=max_range, index=idx),
            ray_cast(caps, o, ang, max_range_m=max_range),
        )


def test_index_equals_brute_force_awkward_rays() -> None:
    """Rays from far outside the index, along bucket boundaries, axis-aligned, and ties at
    shared end caps (room corners)."""
    rng = np.random.default_rng(12)
    room = square_room(0.0, 0.0, 4.0, 4.0, 0.1)
    posts = random_capsules(rng, 0, 30, size_m=4.0)
    caps = Capsules.concat([room, posts])
    idx = CapsuleIndex.build(caps, bucket_m=0.5)
    o = np.concatenate(
        [
            rng.uniform(-50.0, 50.0, (400, 2)),
            idx.x0_m + idx.bucket_m * rng.integers(-3, 12, (400, 2)).astype(float),
            np.zeros((8, 2)),
            np.full((8, 2), 2.0),
        ]
    )
    ang = np.concatenate(
        [
            rng.uniform(-math.pi, math.pi, 400),
            rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2, math.pi / 4], 400),
            np.linspace(0, 2 * math.pi, 8, endpoint=False),
            np.linspace(0, 2 * math.pi, 8, endpoint=False) + math.pi / 4,  # into the corners
        ]
    )
    for max_range in (3.0, 100.0, math.inf):
        h_idx = ray_cast(caps, o, ang, max_range_m=max_range, index=idx)
        assert_same(h_idx, ray_cast(caps, o, ang, max_range_m=max_range))
    assert np.count_nonzero(h_idx.capsule >= 0) > 200


def test_index_dense_world_equals_brute_force() -> None:
    rng = np.random.default_rng(13)
    caps = Capsules.concat([square_room(0, 0, 10, 10, 0.1), random_capsules(rng, 1000, 996)])
    assert len(caps) == 2000
    o = rng.uniform(0.5, 9.5, (2000, 2))
    ang = rng.uniform(-math.pi, math.pi, 2000)
    idx = CapsuleIndex.build(caps)
    assert_same(
        ray_cast(caps, o, ang, max_range_m=5.0, index=idx), ray_cast(caps, o, ang, max_range_m=5.0)
    )


def _fans(o: np.ndarray, ang: np.ndarray, k: int, rng: np.random.Generator):
    """Fans of ``k`` rays, one per (origin, angle): the origin repeated, the angles spread over
    up to 0.5 rad about it (a sonar's fan); the last fan's last ray from another origin."""
    fo = np.repeat(o, k, axis=0)
    spread = rng.uniform(0.0, 0.5, len(ang))
    fa = (ang[:, None] + spread[:, None] * np.linspace(-0.5, 0.5, k)[None, :]).reshape(-1)
    fo[-1] += 0.25
    return fo, fa


@pytest.mark.parametrize("k", [1, 3, 11])
@pytest.mark.parametrize("seed", [20, 21])
def test_cast_fans_equals_brute_force(seed: int, k: int) -> None:
    """``cast_fans`` (the capsules out of range dropped per fan, sure misses skipped) gives
    bit for bit the hits of the brute-force search, on random worlds, for every kind of ray of
    ``random_rays``, at ranges that cut through the world and at a range equal to a hit's
    distance (the boundary of ``<= max_range``)."""
    rng = np.random.default_rng(seed)
    caps = Capsules.concat([square_room(-1.0, -1.0, 11.0, 11.0, 0.1),
                            random_capsules(rng, 30, 20)])
    o, ang, _ = random_rays(rng, caps, 40)
    fo, fa = _fans(o, ang, k, rng)
    full = ray_cast(caps, fo, fa, max_range_m=math.inf)
    hit = full.dist_m[np.isfinite(full.dist_m)]
    assert len(hit) > len(fa) // 2
    for max_range in (0.0, 0.3, 2.0, 5.0, float(np.median(hit)), math.inf):
        d, c = np.empty(len(fa)), np.empty(len(fa))
        cast_fans(fo, fa, k, caps.a, caps.b, caps.radius, max_range, d, c)
        ref = ray_cast(caps, fo, fa, max_range_m=max_range)
        np.testing.assert_array_equal(d, ref.dist_m)
        np.testing.assert_array_equal(c, ref.cos_incidence)


def test_cast_fans_awkward_rays() -> None:
    """Fans along bucket-like lines, axis-aligned, into room corners (ties at shared end
    caps), from inside walls and from far outside the room."""
    rng = np.random.default_rng(22)
    caps = Capsules.concat([square_room(0.0, 0.0, 4.0, 4.0, 0.1),
                            random_capsules(rng, 0, 10, size_m=4.0)])
    o = np.concatenate([rng.uniform(-20.0, 20.0, (100, 2)), np.zeros((8, 2)),
                        np.full((8, 2), 2.0), np.array([[0.0, 2.0], [4.0, 1.0]])])
    ang = np.concatenate([rng.choice([0.0, math.pi / 2, math.pi, -math.pi / 2], 100),
                          np.linspace(0, 2 * math.pi, 8, endpoint=False),
                          np.linspace(0, 2 * math.pi, 8, endpoint=False) + math.pi / 4,
                          np.array([0.0, math.pi])])
    for k in (1, 5):
        fo, fa = _fans(o, ang, k, rng)
        for max_range in (3.0, 100.0, math.inf):
            d, c = np.empty(len(fa)), np.empty(len(fa))
            cast_fans(fo, fa, k, caps.a, caps.b, caps.radius, max_range, d, c)
            ref = ray_cast(caps, fo, fa, max_range_m=max_range)
            np.testing.assert_array_equal(d, ref.dist_m)
            np.testing.assert_array_equal(c, ref.cos_incidence)
            assert np.count_nonzero(d == 0.0) >= 2  # the origins on the walls


def test_index_lists_each_capsule_once_per_bucket_and_covers_it() -> None:
    rng = np.random.default_rng(14)
    caps = random_capsules(rng, 30, 20)
    idx = CapsuleIndex.build(caps, bucket_m=0.7)
    assert idx.starts[0] == 0 and idx.starts[-1] == len(idx.items)
    assert np.all(np.diff(idx.starts) >= 0)
    seen = np.zeros(len(caps), bool)
    for c in range(idx.nx * idx.ny):
        ids = idx.items[idx.starts[c] : idx.starts[c + 1]]
        assert len(np.unique(ids)) == len(ids)
        seen[ids] = True
    assert seen.all()
    x_lo, y_lo, x_hi, y_hi = caps.bounds()
    assert idx.x0_m <= x_lo and idx.y0_m <= y_lo
    assert idx.x0_m + idx.nx * idx.bucket_m >= x_hi and idx.y0_m + idx.ny * idx.bucket_m >= y_hi


def test_index_bucket_count_is_capped() -> None:
    caps = Capsules(np.array([[0.0, 0.0]]), np.array([[1e4, 1e4]]), np.array([0.1]))
    idx = CapsuleIndex.build(caps, bucket_m=0.01)
    assert idx.nx * idx.ny <= CapsuleIndex.MAX_BUCKETS
    hits = ray_cast(
        caps, np.array([[5e3, 0.0]]), np.array([math.pi / 2]), max_range_m=1e5, index=idx
    )
    assert hits.dist_m[0] == pytest.approx(5e3 - 0.1 * math.sqrt(2), abs=1e-6)


def test_empty_world() -> None:
    caps = Capsules.empty()
    o = np.zeros((3, 2))
    ang = np.array([0.0, 1.0, 2.0])
    for index in (None, CapsuleIndex.build(caps)):
        h = ray_cast(caps, o, ang, max_range_m=5.0, index=index)
        assert np.all(h.dist_m == math.inf) and np.all(h.capsule == -1)
        assert np.all(np.isnan(h.cos_incidence))
        assert h.dist_m.dtype == np.float64 and h.capsule.dtype == np.int64


# --------------------------------------------------------------------------------------------
# Hand-worked cases
# --------------------------------------------------------------------------------------------


def square_room(x0: float, y0: float, x1: float, y1: float, thickness: float) -> Capsules:
    """Four walls whose centre lines are the rectangle's sides (joined at the corners)."""
    corners = np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], float)
    return Capsules(corners, np.roll(corners, -1, axis=0), np.full(4, thickness / 2))


WALL = Capsules(np.array([[-5.0, 2.0]]), np.array([[5.0, 2.0]]), np.array([0.05]))
POST = Capsules(np.array([[3.0, 0.0]]), np.array([[3.0, 0.0]]), np.array([0.3]))


def cast1(caps: Capsules, x: float, y: float, ang: float, max_range: float = 10.0) -> RayHits:
    hits = ray_cast(caps, np.array([[x, y]]), np.array([ang]), max_range_m=max_range)
    idx_hits = ray_cast(
        caps,
        np.array([[x, y]]),
        np.array([ang]),
        max_range_m=max_range,
        index=CapsuleIndex.build(caps),
    )
    assert_same(hits, idx_hits)
    return hits


def test_perpendicular_to_wall() -> None:
    """Wall centre line y = 2, thickness 0.1: its face is at y = 1.95."""
    h = cast1(WALL, 0.0, 0.0, math.pi / 2)
    assert h.dist_m[0] == pytest.approx(1.95, abs=1e-12)
    assert h.capsule[0] == 0 and h.cos_incidence[0] == pytest.approx(1.0, abs=1e-12)
    # From the far side, heading down: the upper face at y = 2.05.
    h = cast1(WALL, 1.0, 3.0, -math.pi / 2)
    assert h.dist_m[0] == pytest.approx(0.95, abs=1e-12)


def test_oblique_on_wall() -> None:
    """30 degrees off the normal: distance 1.95 / cos 30, cos_incidence cos 30."""
    h = cast1(WALL, 0.0, 0.0, math.radians(60.0))
    assert h.dist_m[0] == pytest.approx(1.95 / math.cos(math.radians(30.0)), abs=1e-12)
    assert h.cos_incidence[0] == pytest.approx(math.cos(math.radians(30.0)), abs=1e-12)


def test_post_head_on_and_off_centre() -> None:
    h = cast1(POST, 0.0, 0.0, 0.0)
    assert h.dist_m[0] == pytest.approx(2.7, abs=1e-12)
    assert h.cos_incidence[0] == pytest.approx(1.0, abs=1e-12)
    # Offset 0.15 = r/2 across: enters at x = 3 - sqrt(0.3^2 - 0.15^2), where the normal is
    # asin(1/2) = 30 degrees off the ray.
    h = cast1(POST, 0.0, 0.15, 0.0)
    assert h.dist_m[0] == pytest.approx(3.0 - math.sqrt(0.09 - 0.0225), abs=1e-12)
    assert h.cos_incidence[0] == pytest.approx(math.cos(math.radians(30.0)), abs=1e-12)
    # From the far side.
    h = cast1(POST, 5.0, 0.0, math.pi)
    assert h.dist_m[0] == pytest.approx(1.7, abs=1e-12)


def test_grazing() -> None:
    # Tangent to the post: a hit at the tangent point with cos_incidence 0.
    h = cast1(POST, 0.0, 0.3, 0.0)
    assert h.dist_m[0] == pytest.approx(3.0, abs=1e-12) and h.cos_incidence[0] == 0.0
    # A hair outside misses; a hair inside hits just before the tangent point.
    assert cast1(POST, 0.0, 0.3 + 1e-9, 0.0).capsule[0] == -1
    h = cast1(POST, 0.0, 0.3 - 1e-9, 0.0)
    assert h.dist_m[0] == pytest.approx(3.0 - math.sqrt(0.3**2 - (0.3 - 1e-9) ** 2), abs=1e-12)
    assert 0.0 < h.cos_incidence[0] < 1e-3
    # Parallel to the wall's face, outside it: no hit (it never reaches the end caps either).
    assert cast1(WALL, -6.0, 1.9, 0.0).capsule[0] == -1
    # Parallel, within its thickness: enters through the end cap at x = -5 - sqrt(r^2 - 0.03^2).
    h = cast1(WALL, -6.0, 1.97, 0.0)
    assert h.dist_m[0] == pytest.approx(1.0 - math.sqrt(0.05**2 - 0.03**2), abs=1e-12)
    assert h.cos_incidence[0] == pytest.approx(math.sqrt(0.05**2 - 0.03**2) / 0.05, abs=1e-12)
    # Shallow (1 degree) on the face: distance 0.05 / sin(1 deg), cos_incidence sin(1 deg).
    h = cast1(WALL, 0.0, 1.9, math.radians(1.0), max_range=20.0)
    assert h.dist_m[0] == pytest.approx(0.05 / math.sin(math.radians(1.0)), abs=1e-12)
    assert h.cos_incidence[0] == pytest.approx(math.sin(math.radians(1.0)), abs=1e-12)


def test_max_range_and_misses() -> None:
    h = cast1(POST, 0.0, 0.0, 0.0, max_range=2.69)
    assert h.dist_m[0] == math.inf and h.capsule[0] == -1 and math.isnan(h.cos_incidence[0])
    assert cast1(POST, 0.0, 0.0, 0.0, max_range=2.71).dist_m[0] == pytest.approx(2.7)
    assert cast1(POST, 0.0, 0.0, math.pi).capsule[0] == -1  # pointing away
    assert cast1(WALL, 0.0, 0.0, -math.pi / 2).capsule[0] == -1


def test_origin_near_and_inside() -> None:
    h = cast1(WALL, 0.0, 1.95 - 1e-7, math.pi / 2)
    assert h.dist_m[0] == pytest.approx(1e-7, abs=1e-12)
    h = cast1(WALL, 0.0, 1.99, math.pi / 2)  # inside the wall
    assert h.dist_m[0] == 0.0 and h.capsule[0] == 0 and h.cos_incidence[0] == pytest.approx(1.0)
    h = cast1(POST, 3.0, 0.0, 0.0)  # at the post's centre
    assert h.dist_m[0] == 0.0 and h.capsule[0] == 0


def test_nearest_of_several_and_ties() -> None:
    caps = Capsules.concat(
        [POST, WALL, Capsules(np.array([[1.0, 0.0]]), np.array([[1.0, 0.0]]), np.array([0.1]))]
    )
    h = ray_cast(caps, np.zeros((3, 2)), np.array([0.0, math.pi / 2, math.pi]), max_range_m=9.0)
    np.testing.assert_array_equal(h.capsule, [2, 1, -1])
    np.testing.assert_allclose(h.dist_m[:2], [0.9, 1.95], atol=1e-12)
    # A room's corner: two walls share the end cap; the smaller index wins on both paths.
    room = square_room(0.0, 0.0, 4.0, 4.0, 0.2)
    o = np.array([[6.0, -2.0]])
    ang = np.array([math.atan2(2.0, -2.0)])  # from outside the room straight at corner (4, 0)
    h1 = ray_cast(room, o, ang, max_range_m=10.0)
    h2 = ray_cast(room, o, ang, max_range_m=10.0, index=CapsuleIndex.build(room))
    assert_same(h1, h2)
    assert h1.dist_m[0] == pytest.approx(math.hypot(2.0, 2.0) - 0.1, abs=1e-12)
    assert h1.capsule[0] == 0 and h1.cos_incidence[0] == pytest.approx(1.0)


def test_input_validation() -> None:
    with pytest.raises(ValueError):
        ray_cast(POST, np.zeros((2, 2)), np.zeros(3), max_range_m=1.0)
    with pytest.raises(ValueError):
        ray_cast(POST, np.zeros((1, 2)), np.zeros(1), max_range_m=-1.0)
    with pytest.raises(ValueError):
        ray_cast(POST, np.full((1, 2), np.nan), np.zeros(1), max_range_m=1.0)
    with pytest.raises(ValueError):
        ray_cast(
            WALL,
            np.zeros((1, 2)),
            np.zeros(1),
            max_range_m=1.0,
            index=CapsuleIndex.build(Capsules.concat([WALL, POST])),
        )
    with pytest.raises(ValueError):
        CapsuleIndex.build(POST, bucket_m=0.0)


def test_scalar_output_shapes() -> None:
    h = ray_cast(POST, np.zeros((0, 2)), np.zeros(0), max_range_m=1.0)
    assert h.dist_m.shape == h.capsule.shape == h.cos_incidence.shape == (0,)
