"""The command line: ``robosim run``, ``robosim table1``, ``robosim worlds``,
``robosim bench movingai|barn``, ``robosim --version``.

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

from robosim import control, evidence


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


def _finite_float(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


_positive_int = _int_at_least(1, "a whole number")
_seed = _int_at_least(0, "a seed")


def _rule(text: str) -> str:
    try:
        evidence.canonical_rule(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _controller(text: str) -> str:
    try:
        control.CONTROLLERS.canonical(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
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
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    parser.add_argument("--debug", action="store_true",
                        help="on an unexpected error, show the full traceback")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="run one world headless and summarise it")
    run.add_argument("world", type=Path,
                     help="a world file (YAML), a Player/Stage world file (.world), or a "
                          "bundled world by name, e.g. paper/07")
    _add_run_options(run)
    run.add_argument("--start", type=_finite_float, nargs=3, metavar=("X", "Y", "HEADING"),
                     help="start pose: metres, metres, degrees (default: the world's; for a "
                          "Stage world, its first Pioneer 2 DX's pose)")
    run.add_argument("--goal", type=_finite_float, nargs=2, metavar=("X", "Y"),
                     help="goal, metres (default: the world's; for a Stage world, the free "
                          "point farthest by path from the start)")
    run.add_argument("--robot", metavar="NAME",
                     help="Stage worlds: start at the pose of the model of this name")
    run.add_argument("--gif", type=Path, metavar="PATH", help="write a GIF of the run")
    run.add_argument("--mp4", type=Path, metavar="PATH", help="write an MP4 of the run")
    run.add_argument("--png", type=Path, metavar="PATH", help="write a PNG of the final frame")
    _add_video_options(run)

    t1 = sub.add_parser("table1", help="reproduce the paper's Table 1 (the eleven scenes)")
    _add_run_options(t1)
    t1.add_argument("--worlds-dir", type=Path, metavar="DIR",
                    help="folder of the eleven scene files (default: the bundled paper/)")
    t1.add_argument("--gif-dir", type=Path, metavar="DIR", help="write one GIF per scene here")
    _add_video_options(t1)

    sub.add_parser("worlds", help="list the bundled worlds, which run by name")

    bench = sub.add_parser("bench", help="benchmarks on worlds nobody here made")
    bsub = bench.add_subparsers(dest="bench", required=True, metavar="SET")
    mai = bsub.add_parser("movingai", help="a Moving AI map and scenario file")
    mai.add_argument("map", type=Path, help="a Moving AI .map file")
    mai.add_argument("scen", type=Path, help="its .scen scenario file")
    mai.add_argument("--cell-size", type=_positive_float, default=1.0, metavar="M",
                     help="metres per map cell (default 1.0)")
    mai.add_argument("--limit", type=_positive_int, metavar="N", help="run the first N problems")

    def _cells(text: str) -> float:  # --min-backtrack: a finite number >= 0
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not (math.isfinite(v) and v >= 0):
            raise argparse.ArgumentTypeError(f"expected a number >= 0, got {text!r}")
        return v

    mai.add_argument("--min-backtrack", type=_cells, metavar="CELLS",
                     help="only the problems whose optimal path backs away from the goal by "
                          "CELLS map cells or more; --limit counts those (default: all)")
    mai.add_argument("--controller", type=_controller, default="planner",
                     help="controller (default planner)")
    mai.add_argument("--seed", type=_seed, default=0)
    mai.add_argument("--workers", type=_positive_int, default=1, metavar="N",
                     help="parallel processes (default 1)")
    mai.add_argument("--json", action="store_true")

    barn = bsub.add_parser("barn", help="BARN worlds, from BARN's own files or an npz")
    barn.add_argument("npz", type=Path, metavar="SOURCE",
                      help="a folder in BARN's published layout (world_files/world_N.world, "
                           "path_files/path_N.npy) or an npz (see docs/benchmarks.md)")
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
    from robosim.errors import UsageError
    from robosim.world.loading import load_world, resolve_world_path

    start = getattr(args, "start", None)
    goal = getattr(args, "goal", None)
    robot = getattr(args, "robot", None)
    start = tuple(start) if start is not None else None
    goal = tuple(goal) if goal is not None else None
    if resolve_world_path(path).suffix.lower() == ".world":
        from robosim.world.loading import load_stage_world

        # The Stage loader takes the start and goal itself: its default goal and time limit
        # depend on the start.
        world = load_stage_world(resolve_world_path(path), start=start, goal=goal, robot=robot)
        start = goal = None
    else:
        if robot is not None:
            raise UsageError(f"--robot NAME: only for Stage world files (.world), not {path}")
        world = load_world(path)
    return world.with_overrides(seed=args.seed, rule=args.rule, cell_size=args.cell_size,
                                controller=args.controller, start=start, goal=goal)


def _simulate(world, *, gif: Path | None, mp4: Path | None, png: Path | None,
              args: argparse.Namespace, progress: bool | None):
    """Run ``world``, recording it if asked; returns the RunResult."""
    from robosim.sim.simulation import run

    if not (gif or mp4 or png):
        return run(world)
    from robosim.outputs import output_error, outputs_named
    from robosim.viz.renderer import Renderer
    from robosim.viz.writers import Recording

    renderer = Renderer(width_px=args.width)
    frames_max = math.ceil(world.limits.max_time / world.limits.dt / args.every) + 2
    try:
        with Recording(gif=gif, mp4=mp4, png=png, fps=args.fps, every=args.every,
                       progress_total=frames_max, progress=progress) as rec:
            last = {}

            def on_step(s) -> None:
                last["sim"] = s
                rec.offer(s.step, lambda: renderer.draw(s))

            result = run(world, on_step=on_step)
            rec.final(renderer.draw(last["sim"]))
    except OSError as exc:  # disk full, read-only: the Recording has removed its temporaries
        raise output_error(exc, outputs_named(gif=gif, mp4=mp4, png=png)) from None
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
    from robosim.outputs import check_run_outputs, check_world_frames

    check_run_outputs(args)  # before the world loads: a bad output path fails at once
    world = _load(args.world, args)
    check_world_frames(world, args)
    result = _simulate(world, gif=args.gif, mp4=args.mp4, png=args.png, args=args,
                       progress=False if args.json else None)
    summary = result.summary()
    summary["world_file"] = str(args.world)
    if world.ignored:
        summary["ignored"] = list(world.ignored)
    text = _summary_text(result)
    if world.ignored:
        text += "\nignored        " + "; ".join(world.ignored)
    print(json.dumps(summary) if args.json else text)
    return 0


# --- table1 -------------------------------------------------------------------------------------

def cmd_table1(args: argparse.Namespace) -> int:
    from robosim.benchmarks.table1 import PAPER_TABLE1, format_table1, scene_files
    from robosim.outputs import check_run_outputs, check_world_frames
    from robosim.world.bundled import bundled_root

    check_run_outputs(args)
    files = scene_files(args.worlds_dir or bundled_root() / "paper")
    worlds = {n: _load(p, args) for n, p in files.items()}  # validate all before running any
    if args.gif_dir is not None:
        for world in worlds.values():
            check_world_frames(world, args)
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


# --- bench --------------------------------------------------------------------------------------


def cmd_bench(args: argparse.Namespace) -> int:
    if args.bench == "movingai":
        from robosim.benchmarks.movingai import main as run_movingai

        return run_movingai(args)
    from robosim.benchmarks.barn_bench import main as run_barn

    return run_barn(args)


def cmd_worlds(args: argparse.Namespace) -> int:
    from robosim.world.bundled import bundled_root, bundled_worlds

    for name in bundled_worlds():
        print(name)
    print(f"({bundled_root()}; run one with `robosim run NAME`, e.g. `robosim run paper/07`)",
          file=sys.stderr)
    return 0


def _version() -> str:
    import robosim

    return str(robosim.__version__)


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "run": cmd_run, "table1": cmd_table1, "worlds": cmd_worlds, "bench": cmd_bench,
}


def main(argv: Sequence[str] | None = None) -> int:
    from robosim.guard import run_guarded

    parser = build_parser()
    try:
        args = parser.parse_args(argv)  # exits 2 with a message on bad arguments
    except KeyboardInterrupt:
        print("robosim: interrupted", file=sys.stderr)
        return 130
    # Bad input, signals, a closed stdout, a bug: each one line and an exit status.
    return run_guarded(COMMANDS[args.command], args, debug=args.debug)


if __name__ == "__main__":
    sys.exit(main())
