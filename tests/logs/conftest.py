"""Synthetic logs: a robot in a walled rectangle, its laser ranges computed exactly."""

from __future__ import annotations

import gzip
import math
from pathlib import Path

import numpy as np
import pytest

#: The room, metres: walls along x = 0, x = ROOM_W, y = 0, y = ROOM_H.
ROOM_W, ROOM_H = 6.0, 4.0


def box_range(x: float, y: float, a: float) -> float:
    """Distance from (x, y) inside the room along direction ``a`` to its nearest wall."""
    c, s = math.cos(a), math.sin(a)
    ts = []
    if c > 1e-12:
        ts.append((ROOM_W - x) / c)
    if c < -1e-12:
        ts.append(-x / c)
    if s > 1e-12:
        ts.append((ROOM_H - y) / s)
    if s < -1e-12:
        ts.append(-y / s)
    return min(ts)


def flaser_line(x: float, y: float, th: float, t: float, *, n: int = 180,
                offset_m: float = 0.0) -> str:
    """An FLASER line of a laser ``offset_m`` ahead of a robot at (x, y, th) in the room."""
    step = math.radians({180: 179.0, 360: 179.5}[n]) / (n - 1)
    lx, ly = x + offset_m * math.cos(th), y + offset_m * math.sin(th)
    r = [box_range(lx, ly, th - math.pi / 2 + i * step) for i in range(n)]
    pose = f"{x:.6f} {y:.6f} {th:.6f}"
    return (f"FLASER {n} " + " ".join(f"{v:.4f}" for v in r) + f" {pose} {pose} {t:.3f} "
            f"host {t:.3f}")


def poses(k: int = 12) -> list[tuple[float, float, float]]:
    """A path along the room's middle, turning as it goes."""
    return [(1.0 + 4.0 * i / (k - 1), 2.0 + 0.3 * math.sin(i), 0.5 * i) for i in range(k)]


def room_log(path: Path, *, k: int = 12, offset_m: float = 0.0, repeat: int = 1) -> Path:
    lines = ["# message formats defined: PARAM SYNC ODOM FLASER",
             f"PARAM robot_frontlaser_offset {offset_m} nohost 0"]
    t = 0.0
    for _ in range(repeat):
        for x, y, th in poses(k):
            lines.append(f"ODOM {x:.6f} {y:.6f} {th:.6f} 0 0 0 {t:.3f} host {t:.3f}")
            lines.append(flaser_line(x, y, th, t + 0.01, offset_m=offset_m))
            lines.append("NEFF 10")
            t += 0.5
    text = "\n".join(lines) + "\n"
    if path.suffix == ".gz":
        with gzip.open(path, "wt") as f:
            f.write(text)
    else:
        path.write_text(text)
    return path


@pytest.fixture
def room(tmp_path: Path) -> Path:
    return room_log(tmp_path / "room.log")


def sonar8_folder(folder: Path, rows: list[tuple[int, list[int], tuple[int, int, int]]]) -> Path:
    """An eight-sonar log: rows of (t_ms, 8 ranges in mm, (x_mm, y_mm, theta in 0.1 deg))."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "measurement.txt").write_text(
        "".join(f"{t} " + " ".join(map(str, z)) + "\n" for t, z, _ in rows))
    (folder / "poses.txt").write_text(
        "".join(f"{t} {p[0]} {p[1]} {p[2]}\n" for t, _, p in rows))
    return folder


def corridor_rows(n: int = 20) -> list[tuple[int, list[int], tuple[int, int, int]]]:
    """A robot driving along +x in a corridor 2 m wide (walls at y = -1 and y = +1 m): the side
    sonars (+-90 degrees) read 1000 mm, the others no echo (5110)."""
    rows = []
    for i in range(n):
        rows.append((1000 + 250 * i, [1000, 5110, 5110, 5110, 5110, 5110, 5110, 1000],
                     (200 * i, 0, 0)))
    return rows


def rng_beams(seed: int, n: int, extent: float) -> tuple[np.ndarray, np.ndarray]:
    g = np.random.default_rng(seed)
    return g.uniform(0.13, extent, (n, 2)), g.uniform(0.17, extent, (n, 2))
