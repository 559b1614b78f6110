"""Ray-casting throughput: one sonar ring's worth of rays (16 sonars x 11 rays = 176) against 50
and 2000 capsules in a 10 x 10 m room, brute force vs the bucket index, all in one run.

Usage: ``python -m perf.bench_raycast [--seconds S]`` (S per measurement, default 0.5; the whole
run, compilation included, stays well under 30 s).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from robosim import pioneer
from robosim.argtypes import positive_float
from robosim.geometry import CapsuleIndex, Capsules, clearance, ray_cast
from robosim.sensing.base import RingParams
from robosim.sensing.ring import SonarRing, fan_offsets_rad

ROOM_M = 10.0
RAYS_PER_SONAR = 11
MAX_RANGE_M = 5.0
#: The suite's smoke sizes: that it runs, not how fast.
SMOKE = {"seconds": 0.01, "poses": 3}


def room(n_caps: int, rng: np.random.Generator) -> Capsules:
    """A 10 x 10 m room (4 walls, 0.1 m thick) holding ``n_caps - 4`` obstacles: 70 % posts
    (radius 3-8 cm), 30 % short walls (0.2-0.6 m long, 4-8 cm thick)."""
    c = np.array([(0, 0), (ROOM_M, 0), (ROOM_M, ROOM_M), (0, ROOM_M)], float)
    walls = Capsules(c, np.roll(c, -1, axis=0), np.full(4, 0.05))
    k = n_caps - 4
    n_posts = int(round(0.7 * k))
    n_short = k - n_posts
    p = rng.uniform(0.2, ROOM_M - 0.2, (n_posts, 2))
    posts = Capsules(p, p, rng.uniform(0.03, 0.08, n_posts))
    a = rng.uniform(0.5, ROOM_M - 0.5, (n_short, 2))
    th = rng.uniform(-math.pi, math.pi, n_short)
    b = a + rng.uniform(0.2, 0.6, n_short)[:, None] * np.stack([np.cos(th), np.sin(th)], 1)
    short = Capsules(a, b, rng.uniform(0.02, 0.04, n_short))
    caps = Capsules.concat([walls, posts, short])
    assert len(caps) == n_caps
    return caps


def robot_rays(caps: Capsules, rng: np.random.Generator, n_poses: int):
    """``n_poses`` robot poses whose centre is clear of every capsule by 0.1 m (the dense room has
    little room for a whole robot) and, for each, the ring's 176 rays."""
    offsets = fan_offsets_rad(math.radians(pioneer.SONAR_DIVERGENCE_DEG), RAYS_PER_SONAR)
    out = []
    while len(out) < n_poses:
        x, y = rng.uniform(0.5, ROOM_M - 0.5, 2)
        if clearance(np.array([[x, y]]), caps)[0] < 0.1:
            continue
        poses = pioneer.sonar_world_poses(x, y, rng.uniform(-math.pi, math.pi))
        origins = np.repeat(poses[:, :2], RAYS_PER_SONAR, axis=0)
        angles = (poses[:, 2:3] + offsets[None, :]).reshape(-1)
        out.append((origins, angles, (x, y)))
    return out


def rate(fn, rays, seconds: float) -> float:
    """Best rays/s over three timed windows of ``seconds / 3`` each."""
    best = 0.0
    for _ in range(3):
        n_calls = 0
        t0 = time.perf_counter()
        while True:
            for origins, angles, _ in rays:
                fn(origins, angles)
            n_calls += len(rays)
            dt = time.perf_counter() - t0
            if dt >= seconds / 3:
                break
        best = max(best, n_calls * len(rays[0][1]) / dt)
    return best


def measure(*, seconds: float = 0.5, poses: int = 50) -> dict:
    """Rays per second, brute force and indexed, and ring reads per second, at 50 and 2000
    capsules (``poses`` robot poses, ``seconds`` per measurement), with the 2000-capsule
    rates over the 50-capsule ones and the index's gain at 2000."""
    rng = np.random.default_rng(2024)
    t0 = time.perf_counter()
    warm = room(50, rng)
    ray_cast(warm, np.zeros((1, 2)), np.zeros(1), max_range_m=1.0)
    ray_cast(warm, np.zeros((1, 2)), np.zeros(1), max_range_m=1.0, index=CapsuleIndex.build(warm))
    figures: dict[str, float] = {"numba compile/load: s": time.perf_counter() - t0}
    info: dict = {"seconds": seconds, "poses": poses, "clock": "wall"}
    results: dict[tuple[int, str], float] = {}
    for n_caps in (50, 2000):
        caps = room(n_caps, rng)
        rays = robot_rays(caps, rng, poses)
        t0 = time.perf_counter()
        idx = CapsuleIndex.build(caps)
        figures[f"{n_caps} capsules, index build: ms"] = (time.perf_counter() - t0) * 1e3
        dists = []
        for origins, angles, _ in rays:  # the two paths agree
            h1 = ray_cast(caps, origins, angles, max_range_m=MAX_RANGE_M)
            h2 = ray_cast(caps, origins, angles, max_range_m=MAX_RANGE_M, index=idx)
            if not (np.array_equal(h1.dist_m, h2.dist_m)
                    and np.array_equal(h1.capsule, h2.capsule)):
                raise RuntimeError(f"{n_caps} capsules: the indexed cast differs from brute force")
            dists.append(h1.dist_m)
        d = np.concatenate(dists)
        results[n_caps, "brute"] = rate(
            lambda o, a, c=caps: ray_cast(c, o, a, max_range_m=MAX_RANGE_M), rays, seconds
        )
        results[n_caps, "indexed"] = rate(
            lambda o, a, c=caps, i=idx: ray_cast(c, o, a, max_range_m=MAX_RANGE_M, index=i),
            rays,
            seconds,
        )
        ring = SonarRing(caps, RingParams(), index=idx)
        ring_rng = np.random.default_rng(0)
        n_reads, t0 = 0, time.perf_counter()
        while True:
            for _, _, (x, y) in rays:
                ring.read(x, y, 0.0, ring_rng)
            n_reads += len(rays)
            if time.perf_counter() - t0 >= seconds / 2:
                break
        results[n_caps, "ring"] = n_reads / (time.perf_counter() - t0)
        hits = d[np.isfinite(d)]
        info[f"{n_caps} capsules"] = (
            f"index {idx.nx}x{idx.ny} buckets of {idx.bucket_m} m, "
            f"{len(idx.items) / len(caps):.1f} buckets/capsule; rays: {np.mean(np.isinf(d)):.0%} "
            f"no hit, median hit {np.median(hits) if hits.size else float('nan'):.2f} m")
    ratios: dict[str, float] = {}
    for kind, what in (("brute", "rays/s"), ("indexed", "rays/s"), ("ring", "reads/s")):
        for n_caps in (50, 2000):
            figures[f"{kind}, {n_caps} capsules: {what}"] = results[n_caps, kind]
        ratios[f"{kind}, 2000 / 50 capsules"] = results[2000, kind] / results[50, kind]
    ratios["indexed / brute, 2000 capsules"] = results[2000, "indexed"] / results[2000, "brute"]
    return {"figures": figures, "ratios": ratios, "info": info}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=positive_float, default=0.5, help="time per measurement, s")
    args = ap.parse_args(argv)
    res = measure(seconds=args.seconds)
    f, r, info = res["figures"], res["ratios"], res["info"]
    print(f"numba compile/load: {f['numba compile/load: s']:.2f} s")
    for n_caps in (50, 2000):
        print(f"{n_caps:5d} capsules: {info[f'{n_caps} capsules']}, built in "
              f"{f[f'{n_caps} capsules, index build: ms']:.1f} ms")
    print()
    print(f"{'rays/s (176 per call)':<24}{'50 capsules':>14}{'2000 capsules':>16}{'2000/50':>10}")
    for kind, label in (("brute", "brute"), ("indexed", "indexed"),
                        ("ring", "SonarRing.read /s")):
        what = "reads/s" if kind == "ring" else "rays/s"
        print(f"{label:<24}{f[f'{kind}, 50 capsules: {what}']:>14,.0f}"
              f"{f[f'{kind}, 2000 capsules: {what}']:>16,.0f}"
              f"{r[f'{kind}, 2000 / 50 capsules']:>10.3f}")
    print(f"indexed / brute at 2000 capsules: {r['indexed / brute, 2000 capsules']:.1f}x")


if __name__ == "__main__":
    main()
