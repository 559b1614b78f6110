"""The command line: ``robosim run``, ``robosim table1``, ``robosim bench movingai|barn``.

Bad input (a world file, an argument) gets one message on stderr naming what is wrong and where,
and exit status 2; no traceback. Ctrl-C exits with status 130 and leaves no partial output file.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from . import control, evidence

EXIT_BAD_INPUT = 2
#: The bundled worlds (``worlds/`` beside the package in a checkout).
WORLDS_DIR = Path(__file__).resolve().parents[1] / "worlds"


class UsageError(Exception):
    """Bad input found after argument parsing; its message is shown as is."""


def _positive_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return v


def _int_at_least(minimum: int, what: str) -> Callable[[str], int]:
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"expected {what} >= {minimum}, got {text!r}")
        return v

    return parse


_positive_int = _int_at_least(1, "a whole number")
_seed = _int_at_least(0, "a seed")


def _rule(text: str) -> str:
    try:
        evidence.canonical_rule(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _controller(text: str) -> str:
    control._ensure_registered()
    if text not in control.CONTROLLERS:
        known = ", ".join(sorted(control.CONTROLLERS))
        raise argparse.ArgumentTypeError(f"unknown controller {text!r} (known: {known})")
    return text


def _add_run_options(p: argparse.ArgumentParser, *, cell_default: str = "the world's") -> None:
    p.add_argument("--controller", type=_controller, help="controller (default: the world's)")
    p.add_argument("--rule", type=_rule,
                   help="fusion rule: dsmh (yager), dempster, pcr5, logodds (default: the world's)")
    p.add_argument("--seed", type=_seed, help="random seed (default: the world's)")
    p.add_argument("--cell-size", type=_positive_float, metavar="M",
                   help=f"grid cell size in metres (default: {cell_default})")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")


def _add_video_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--every", type=_positive_int, default=2, metavar="N",
                   help="record every N-th control step (default 2)")
    p.add_argument("--fps", type=_positive_float, default=10.0,
                   help="frames per second of GIF/MP4 (default 10)")
    p.add_argument("--width", type=_positive_int, default=600, metavar="PX",
                   help="frame width in pixels (default 600)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="robosim",
        description="Evidential (DSmT) sonar mapping and obstacle avoidance for a simulated "
                    "Pioneer 2 DX.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="run one world headless and summarise it")
    run.add_argument("world", type=Path, help="a world file (YAML)")
    _add_run_options(run)
    run.add_argument("--gif", type=Path, metavar="PATH", help="write a GIF of the run")
    run.add_argument("--mp4", type=Path, metavar="PATH", help="write an MP4 of the run")
    run.add_argument("--png", type=Path, metavar="PATH", help="write a PNG of the final frame")
    _add_video_options(run)

    t1 = sub.add_parser("table1", help="reproduce the paper's Table 1 (the eleven scenes)")
    _add_run_options(t1)
    t1.add_argument("--worlds-dir", type=Path, default=WORLDS_DIR / "paper", metavar="DIR",
                    help="folder of the eleven scene files (default: the bundled worlds/paper)")
    t1.add_argument("--gif-dir", type=Path, metavar="DIR", help="write one GIF per scene here")
    _add_video_options(t1)

    bench = sub.add_parser("bench", help="benchmarks on worlds nobody here made")
    bsub = bench.add_subparsers(dest="bench", required=True, metavar="SET")
    mai = bsub.add_parser("movingai", help="a Moving AI map and scenario file")
    mai.add_argument("map", type=Path, help="a Moving AI .map file")
    mai.add_argument("scen", type=Path, help="its .scen scenario file")
    mai.add_argument("--cell-size", type=_positive_float, default=1.0, metavar="M",
                     help="metres per map cell (default 1.0)")
    mai.add_argument("--limit", type=_positive_int, metavar="N", help="run the first N problems")
    mai.add_argument("--controller", type=_controller, default="planner",
                     help="controller (default planner)")
    mai.add_argument("--seed", type=_seed, default=0)
    mai.add_argument("--workers", type=_positive_int, default=1, metavar="N",
                     help="parallel processes (default 1)")
    mai.add_argument("--json", action="store_true")

    barn = bsub.add_parser("barn", help="BARN worlds from an npz file")
    barn.add_argument("npz", type=Path, help="a BARN npz file (the format of shared/datasets/barn)")
    barn.add_argument("--worlds", metavar="SPEC",
                      help="BARN world numbers (not indices into the file), e.g. '0-49,120'; a "
                           "range takes the numbers the file holds (default: every world)")
    barn.add_argument("--runs", type=_positive_int, default=1, metavar="N",
                      help="runs per world, seeds 0..N-1 (default 1)")
    barn.add_argument("--controller", type=_controller, default="planner",
                      help="controller (default planner)")
    barn.add_argument("--cell-size", type=_positive_float, default=0.15, metavar="M",
                      help="grid cell size in metres (default 0.15)")
    barn.add_argument("--workers", type=_positive_int, default=1, metavar="N",
                      help="parallel processes (default 1)")
    barn.add_argument("--json", action="store_true")
    return parser


# --- run ----------------------------------------------------------------------------------------


def _load(path: Path, args: argparse.Namespace):
    from .world import load_world

    world = load_world(path)
    return world.with_overrides(seed=args.seed, rule=args.rule, cell_size=args.cell_size,
                                controller=args.controller)


def _simulate(world, *, gif: Path | None, mp4: Path | None, png: Path | None,
              args: argparse.Namespace, progress: bool | None):
    """Run ``world``, recording it if asked; returns the RunResult."""
    from . import sim

    if not (gif or mp4 or png):
        return sim.run(world)
    from .record import Recording
    from .render import Renderer

    renderer = Renderer(width_px=args.width)
    frames_max = math.ceil(world.limits.max_time / world.limits.dt / args.every) + 2
    with Recording(gif=gif, mp4=mp4, png=png, fps=args.fps, every=args.every,
                   progress_total=frames_max, progress=progress) as rec:
        last = {}

        def on_step(s) -> None:
            last["sim"] = s
            rec.offer(s.step, lambda: renderer.draw(s))

        result = sim.run(world, on_step=on_step)
        rec.final(renderer.draw(last["sim"]))
    return result


def _summary_text(r) -> str:
    ok = "success" if r.success else "failure"
    lines = [
        f"world          {r.world}",
        f"outcome        {r.outcome} ({ok}){': ' + r.reason if r.reason else ''}",
        f"simulated time {r.sim_time_s:.1f} s in {r.steps} steps",
        f"path length    {r.path_length_m:.2f} m",
        f"collisions     {len(r.collisions)}",
        f"min clearance  {r.min_clearance_m:.3f} m",
        f"runtime        {r.runtime_ms:.0f} ms (wall clock)",
        f"settings       controller {r.controller}, rule {r.rule}, cells {r.cell_size_m:g} m, "
        f"seed {r.seed}",
    ]
    if r.rule == "dempster":
        lines.append(f"note           Dempster's rule: sensor masses capped at kappa = {r.kappa:g} "
                     "so that total conflict cannot occur")
    return "\n".join(lines)


def cmd_run(args: argparse.Namespace) -> int:
    world = _load(args.world, args)
    result = _simulate(world, gif=args.gif, mp4=args.mp4, png=args.png, args=args,
                       progress=False if args.json else None)
    summary = result.summary()
    summary["world_file"] = str(args.world)
    print(json.dumps(summary) if args.json else _summary_text(result))
    return 0


# --- table1 -------------------------------------------------------------------------------------

#: The paper's Table 1: runtime in ms (None = failure) and the scene's description.
PAPER_TABLE1: dict[int, tuple[int | None, str]] = {
    1: (640, "Wall with a right angle: 2 (number)"),
    2: (375, "A wall with two right angles"),
    3: (328, "A straight wall"),
    4: (453, "A wall with a certain curved shape"),
    5: (328, "A straight wall; a wall with a right angle (adjacent)"),
    6: (313, "A straight wall; a wall with an angle of about 45 degrees (adjacent)"),
    7: (688, "A wall with a right angle; a Z-shaped wall"),
    8: (359, "A shallow U-shaped trap"),
    9: (469, "A shallow U-shaped trap"),
    10: (None, "A deep U-shaped trap"),
    11: (454, "A shallow U-shaped trap; a straight wall"),
}


def scene_files(folder: Path) -> dict[int, Path]:
    """The scene files ``NN_*.yaml`` of ``folder`` by number; ``UsageError`` if any is missing."""
    if not folder.is_dir():
        raise UsageError(f"--worlds-dir: {folder}: not a folder")
    found: dict[int, Path] = {}
    for p in sorted(folder.glob("*.yaml")):
        head = p.name.split("_", 1)[0]
        if head.isdigit() and int(head) in PAPER_TABLE1:
            found[int(head)] = p
    missing = sorted(set(PAPER_TABLE1) - set(found))
    if missing:
        raise UsageError(f"--worlds-dir: {folder}: no scene file for scene(s) "
                         f"{', '.join(map(str, missing))} (expected NN_name.yaml)")
    return found


def cmd_table1(args: argparse.Namespace) -> int:
    files = scene_files(args.worlds_dir)
    worlds = {n: _load(p, args) for n, p in files.items()}  # validate all before running any
    if args.gif_dir is not None:
        args.gif_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for n, world in worlds.items():
        gif = args.gif_dir / f"{files[n].stem}.gif" if args.gif_dir is not None else None
        r = _simulate(world, gif=gif, mp4=None, png=None, args=args, progress=False)
        paper_ms, desc = PAPER_TABLE1[n]
        row = r.summary()
        row.update(scene=n, description=desc, world_file=str(files[n]),
                   paper_runtime_ms=paper_ms, paper_success=paper_ms is not None)
        rows.append(row)
    if args.json:
        print(json.dumps(rows))
        return 0
    print(format_table1(rows))
    return 0


def format_table1(rows: list[dict]) -> str:
    head = (f"{'scene':>5}  {'description':<62} {'outcome':<9} {'ours ms':>8} {'paper ms':>8} "
            f"{'steps':>6} {'path m':>7} {'coll':>4}")
    out = [head, "-" * len(head)]
    for r in rows:
        paper = "failure" if r["paper_runtime_ms"] is None else str(r["paper_runtime_ms"])
        out.append(f"{r['scene']:>5}  {r['description'][:62]:<62} {r['outcome']:<9} "
                   f"{r['runtime_ms']:>8.0f} {paper:>8} {r['steps']:>6} "
                   f"{r['path_length_m']:>7.2f} {r['collisions']:>4}")
    ours = sum(r["success"] for r in rows)
    paper = sum(r["paper_success"] for r in rows)
    agree = sum(r["success"] == r["paper_success"] for r in rows)
    ctrl = rows[0]["controller"] if rows else "?"
    out.append(f"succeeded: {ours} of {len(rows)} with {ctrl} (the paper: {paper} of "
               f"{len(PAPER_TABLE1)}, scene 10 failing); outcome as the paper's in {agree} of "
               f"{len(rows)}. Our runtime is wall-clock ms on this machine; the paper's was "
               f"measured on its own (unknown) hardware.")
    return "\n".join(out)


# --- bench --------------------------------------------------------------------------------------


def cmd_bench(args: argparse.Namespace) -> int:
    if args.bench == "movingai":
        from .bench_movingai import main as run_movingai

        return run_movingai(args)
    from .bench_barn import main as run_barn

    return run_barn(args)


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "run": cmd_run, "table1": cmd_table1, "bench": cmd_bench,
}


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)  # exits 2 with a message on bad arguments
    from .barn import BarnError
    from .maps import MapError
    from .world import WorldError

    try:
        return COMMANDS[args.command](args)
    except (WorldError, MapError, BarnError, UsageError) as exc:
        print(f"robosim: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("robosim: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
