"""Benchmark of frame drawing and recording (robosim.render, robosim.record).

Builds a paper-like scene (a 16 m x 12 m arena with a few walls, an 0.8 m evidence grid filled by
the robot's own sonar readings, a robot driving a loop), precomputes 200 frames' states (so that
only drawing and encoding are timed, not the simulation), then prints:

- frames/s of rendering alone at 600 x 600,
- seconds to record a 200-frame GIF and a 200-frame MP4 at 600 x 600 (drawing + encoding, the
  files written and moved into place), and the GIF's size,
- the same for encoding alone (frames drawn beforehand),
- as a same-run baseline, the seconds to ``np.copy`` 200 frames, and the ratios to it;
- with ``--imageio-baseline``, also the naive way: the same frames written one by one through
  imageio's v3 pillow plugin (which holds every frame until close, then lets Pillow quantise
  each and optimise).

Timings are the best of ``--repeat`` runs (the machine may be shared).

Run: ``python -m perf.bench_render [--frames 200] [--out DIR] [--keep]
[--imageio-baseline]`` (``--json`` prints the numbers as one JSON object instead).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from robosim import pioneer
from robosim.argtypes import int_at_least, positive_int
from robosim.evidence.grid import EvidenceGrid
from robosim.geometry import Capsules, ray_cast
from robosim.viz.renderer import Renderer
from robosim.viz.writers import Recording

IR_SIM_GIF_200_S = 19.0  # ir-sim, 200-frame GIF (the comparison in the brief)
GOAL_S = IR_SIM_GIF_200_S / 20.0
#: The suite's smoke sizes: that it runs, not how fast.
SMOKE = {"frames": 3, "size": 120, "repeat": 1}


@dataclass
class View:
    """A FrameView (see robosim.render) as plain data."""

    name: str
    arena_size_m: tuple[float, float]
    caps: Capsules
    grid: EvidenceGrid
    pose: tuple[float, float, float]
    sonar_poses: np.ndarray
    ranges_m: np.ndarray
    trace: np.ndarray
    start_xy: tuple[float, float]
    goal_xy: tuple[float, float]
    time_s: float
    step: int
    divergence_rad: float = math.radians(pioneer.SONAR_DIVERGENCE_DEG)
    max_range_m: float = pioneer.SONAR_MAX_RANGE_M
    rule: str = "dsmh"
    controller_name: str = "reactive"
    outcome: str | None = None
    extra: dict = field(default_factory=dict)


def paper_walls() -> Capsules:
    """A 16 x 12 m room with a few interior walls and two posts (walls 0.1 m thick)."""
    segs = [
        ((0, 0), (16, 0)), ((16, 0), (16, 12)), ((16, 12), (0, 12)), ((0, 12), (0, 0)),
        ((4, 0), (4, 7)), ((8, 12), (8, 5)), ((12, 0), (12, 6)), ((12, 9), (16, 9)),
        ((4, 9.5), (6, 9.5)),
    ]
    posts = [(9.0, 3.0), (2.0, 4.0)]
    a = [s[0] for s in segs] + posts
    b = [s[1] for s in segs] + posts
    r = [0.05] * len(segs) + [0.15] * len(posts)
    return Capsules(np.array(a, float), np.array(b, float), np.array(r, float))


def paper_scene(n_frames: int = 200, *, cell_size_m: float = 0.8) -> list[View]:
    """``n_frames`` states of a robot driving through :func:`paper_walls`, fusing its sonars."""
    caps = paper_walls()
    grid = EvidenceGrid(width_m=16.0, height_m=12.0, cell_size_m=cell_size_m)
    way = np.array([(2.0, 1.5), (2.0, 10.5), (6.0, 11.0), (6.0, 2.0), (10.0, 1.2), (10.0, 4.5),
                    (14.0, 4.0), (14.0, 7.5), (10.0, 8.0), (10.0, 11.0), (14.5, 10.8)])
    seg = np.diff(way, axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    s = np.linspace(0.0, cum[-1], n_frames)
    views = []
    trace: list[tuple[float, float]] = []
    for k, sk in enumerate(s):
        i = min(int(np.searchsorted(cum, sk, side="right")) - 1, len(seg) - 1)
        t = (sk - cum[i]) / seg_len[i]
        x, y = way[i] + t * seg[i]
        h = math.atan2(seg[i, 1], seg[i, 0])
        sp = pioneer.sonar_world_poses(x, y, h)
        hits = ray_cast(caps, sp[:, :2], sp[:, 2], max_range_m=pioneer.SONAR_MAX_RANGE_M)
        ranges = np.where(hits.dist_m < pioneer.SONAR_MAX_RANGE_M, hits.dist_m, np.inf)
        ranges = np.maximum(ranges, pioneer.SONAR_MIN_RANGE_M)
        grid.update(sp, ranges)
        trace.append((x, y))
        views.append(View(
            name="paper-fig5", arena_size_m=(16.0, 12.0), caps=caps, grid=copy.deepcopy(grid),
            pose=(float(x), float(y), h), sonar_poses=sp, ranges_m=ranges,
            trace=np.array(trace), start_xy=tuple(way[0]), goal_xy=tuple(way[-1]),
            time_s=0.1 * k * 5, step=5 * k,
            outcome="goal" if k == n_frames - 1 else None))
    return views


def _best(fn, repeat: int) -> float:
    """The fastest of ``repeat`` wall-clock timings of ``fn()``, seconds."""
    return _best2(fn, repeat)[0]


def _best2(fn, repeat: int) -> tuple[float, float]:
    """The fastest of ``repeat`` timings of ``fn()``: (wall s, this process's CPU s)."""
    best, cpu = math.inf, math.inf
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        best = min(best, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    return best, cpu


def measure(*, frames: int = 200, size: int = 600, repeat: int = 3,
            out_dir: Path | None = None, keep: bool = False,
            imageio_baseline: bool = False) -> dict:
    """Seconds to render ``frames`` frames of ``size`` x ``size`` px, to record them as a GIF
    and an MP4 (drawing and encoding, and encoding alone), the files' sizes, and each time over
    ``np.copy`` of the frames (the same-run baseline); best of ``repeat``. The files go to a
    temporary folder, or ``out_dir`` (deleted unless ``keep``)."""
    n = frames
    views = paper_scene(n)
    rnd = Renderer(width_px=size, height_px=size)
    rnd.draw(views[0])  # layout, static layers, first-use costs

    def render_all() -> list[np.ndarray]:
        return [rnd.draw(v) for v in views]

    t_render = _best(render_all, repeat)
    frames = render_all()

    def copy_all() -> None:
        for f in frames:
            np.copy(f)

    t_copy = _best(copy_all, repeat)

    tmp = tempfile.TemporaryDirectory() if out_dir is None else None
    out = Path(tmp.name) if tmp else Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    gif, mp4, png = out / "bench.gif", out / "bench.mp4", out / "bench.png"

    def record(kind: str, draw: bool) -> None:
        paths = {"gif": gif if kind == "gif" else None, "mp4": mp4 if kind == "mp4" else None}
        with Recording(**paths, png=None, fps=10, progress=False) as rec:
            for k, v in enumerate(views[:-1]):
                rec.offer(k, (lambda v=v: rnd.draw(v)) if draw else (lambda k=k: frames[k]))
            rec.final(rnd.draw(views[-1]) if draw else frames[-1])

    gif_s, gif_cpu_s = _best2(lambda: record("gif", True), repeat)
    res = {
        "frames": n, "size_px": [size, size],
        "render_fps": n / t_render, "render_s": t_render, "copy_s": t_copy,
        "gif_s": gif_s, "gif_cpu_s": gif_cpu_s,
        "gif_encode_only_s": _best(lambda: record("gif", False), repeat),
        "gif_mb": gif.stat().st_size / 1e6,
        "mp4_s": _best(lambda: record("mp4", True), repeat),
        "mp4_encode_only_s": _best(lambda: record("mp4", False), repeat),
        "mp4_mb": mp4.stat().st_size / 1e6,
    }
    with Recording(gif=None, mp4=None, png=png, progress=False) as rec:
        rec.final(frames[-1])
    res["png_kb"] = png.stat().st_size / 1e3
    if imageio_baseline:
        import imageio.v3 as iio

        naive = out / "bench-imageio.gif"

        def imageio_gif() -> None:
            with iio.imopen(naive, "w", plugin="pillow") as f:
                for fr in frames:
                    f.write(fr, duration=100, loop=0)

        res["imageio_gif_encode_only_s"] = _best(imageio_gif, 1)
        res["imageio_gif_mb"] = naive.stat().st_size / 1e6
        naive.unlink()
    res["gif_vs_ir_sim"] = IR_SIM_GIF_200_S / res["gif_s"]
    if tmp is not None:
        tmp.cleanup()
    elif not keep:
        for p in (gif, mp4, png):
            p.unlink(missing_ok=True)

    c = res["copy_s"]
    figures = {"render: frames/s": res["render_fps"], "render: s": res["render_s"],
               "np.copy of the frames: s": c, "GIF record: s": res["gif_s"],
               "GIF record: CPU s": res["gif_cpu_s"],
               "GIF encode only: s": res["gif_encode_only_s"], "GIF: MB": res["gif_mb"],
               "MP4 record: s": res["mp4_s"], "MP4 encode only: s": res["mp4_encode_only_s"],
               "MP4: MB": res["mp4_mb"], "PNG of the final frame: kB": res["png_kb"],
               "GIF record, ir-sim's quoted 19 s over it: x": res["gif_vs_ir_sim"]}
    ratios = {"render / copy": res["render_s"] / c, "GIF record / copy": res["gif_s"] / c,
              "GIF encode only / copy": res["gif_encode_only_s"] / c,
              "MP4 record / copy": res["mp4_s"] / c,
              "MP4 encode only / copy": res["mp4_encode_only_s"] / c}
    if "imageio_gif_mb" in res:
        figures["imageio v3 pillow GIF, encode only: s"] = res["imageio_gif_encode_only_s"]
        figures["imageio v3 pillow GIF: MB"] = res["imageio_gif_mb"]
        ratios["imageio v3 pillow GIF, encode only / copy"] = res["imageio_gif_encode_only_s"] / c
    return {"figures": figures, "ratios": ratios,
            "info": {"frames": n, "size_px": [size, size], "repeat": repeat, "clock": "wall",
                     "raw": res}}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=positive_int, default=200)
    # The renderer refuses a canvas under 120 px a side (robosim/viz/renderer.py): refused
    # here too, at parse time, rather than with a traceback after the scene is built.
    ap.add_argument("--size", type=int_at_least(120), default=600,
                    help="canvas width and height, px (>= 120)")
    ap.add_argument("--repeat", type=positive_int, default=3, help="timings repeated, best kept")
    ap.add_argument("--out", type=Path, default=None, help="folder for the files (default: tmp)")
    ap.add_argument("--keep", action="store_true", help="keep the files (with --out)")
    ap.add_argument("--imageio-baseline", action="store_true",
                    help="also time imageio's v3 pillow plugin writing the same GIF")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    res = measure(frames=args.frames, size=args.size, repeat=args.repeat, out_dir=args.out,
                  keep=args.keep, imageio_baseline=args.imageio_baseline)["info"]["raw"]
    n, size, t_render = args.frames, args.size, res["render_s"]
    if args.json:
        print(json.dumps(res, indent=1))
        return 0
    c = res["copy_s"]
    print(f"scene: 16 x 12 m, 0.8 m grid, {n} frames at {size} x {size} px")
    print(f"np.copy of {n} frames (baseline):  {c:8.4f} s")
    print(f"render alone:                      {t_render:8.3f} s  = {res['render_fps']:7.1f} "
          f"frames/s  ({t_render / c:6.0f} x copy)")
    for kind in ("gif", "mp4"):
        s, e = res[f"{kind}_s"], res[f"{kind}_encode_only_s"]
        print(f"{kind.upper()} record (draw + encode):     {s:8.3f} s  ({s / c:6.0f} x copy), "
              f"encode only {e:.3f} s, file {res[f'{kind}_mb']:.2f} MB")
        if kind == "gif":
            print(f"  (GIF record, CPU time of this process: {res['gif_cpu_s']:.3f} s)")
    print(f"PNG of the final frame:            {res['png_kb']:8.1f} kB")
    if "imageio_gif_mb" in res:
        e = res["imageio_gif_encode_only_s"]
        print(f"imageio v3 pillow GIF, encode only: {e:7.3f} s  ({e / c:6.0f} x copy), "
              f"file {res['imageio_gif_mb']:.2f} MB")
    ok = "meets" if res["gif_s"] < GOAL_S and res["gif_mb"] < 2.0 else "MISSES"
    print(f"GIF vs ir-sim's ~{IR_SIM_GIF_200_S:.0f} s: {res['gif_vs_ir_sim']:.1f}x faster; "
          f"{ok} the goal (< {GOAL_S:.2f} s and < 2 MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
