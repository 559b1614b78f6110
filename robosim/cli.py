"""The command line: ``robosim run``, ``robosim replay``, ``robosim map``, ``robosim view``,
``robosim table1``,
``robosim compare``, ``robosim worlds``, ``robosim bench movingai|barn``, ``robosim sweep``,
``robosim report``, ``robosim limits``, ``robosim --version``.

Bad input (a world file, an argument) gets one message on stderr naming what is wrong and where,
and exit status 2; no traceback. Ctrl-C exits with status 130 and leaves no partial output file.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from robosim import argtypes, control, evidence

# The shared numeric types (robosim.argtypes), under this module's own names.
_finite_float = argtypes.finite_float
_positive_float = argtypes.positive_float
_positive_int = argtypes.positive_int
_seed = argtypes.seed


def _rule(text: str) -> str:
    try:
        return evidence.canonical_rule(text)  # once, here: past the edge names are canonical
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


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


#: The size over which a GIF written gets a warning naming the ``--every`` that fits, bytes (a
#: 300 s run at --every 2 made 1,500 frames, 7.5 MB).
GIF_BYTES_BUDGET = 3_000_000


def _add_video_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--every", type=_positive_int, default=None, metavar="N",
                   help="record every N-th control step (default 2; a GIF over "
                        f"{GIF_BYTES_BUDGET // 1_000_000} MB gets a warning naming the N that "
                        "fits)")
    p.add_argument("--layer", choices=("masses", "betp", "decisions"), default="masses",
                   help="what the recorded grid shows: masses (shade = strength of belief, "
                        "default), betp (BetP(O)) or decisions")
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
    _add_set_option(run)
    _add_map_output_options(run)
    _add_bag_options(run)

    vw = sub.add_parser("view", help="the run in a live window (needs a display)")
    vw.add_argument("world", type=Path, help="a world file or a bundled world by name")
    _add_run_options(vw)
    _add_set_option(vw)
    vw.add_argument("--layer", choices=("masses", "betp", "decisions"), default="masses",
                    help="what the grid shows at first (keys m, b, d switch)")
    vw.add_argument("--width", type=_positive_int, default=700, metavar="PX",
                    help="window width in pixels (default 700)")

    rp = sub.add_parser("replay", help="a saved trace (run --save-trace) as an HTML replay")
    rp.add_argument("trace", type=Path, help="a trace file from robosim run --save-trace")
    rp.add_argument("--rules", type=_rule_list, metavar="RULES",
                    help="comma-separated fusion rules side by side on the same readings, e.g. "
                         "dsmh,dempster (default: the run's)")
    _add_html_options(rp)
    _add_bag_options(rp)

    t1 = sub.add_parser("table1", help="reproduce the paper's Table 1 (the eleven scenes)")
    _add_run_options(t1)
    t1.add_argument("--worlds-dir", type=Path, metavar="DIR",
                    help="folder of the eleven scene files (default: the bundled paper/)")
    t1.add_argument("--gif-dir", type=Path, metavar="DIR", help="write one GIF per scene here")
    _add_video_options(t1)

    _add_compare_parser(sub)
    _add_map_parser(sub)
    _add_grid_parser(sub)

    sub.add_parser("worlds", help="list the bundled worlds, which run by name")
    sub.add_parser("limits", help="the sizes robosim allows, in force, and how to raise each")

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
    barn.add_argument("--movers", type=argtypes.int_at_least(0, "a number of movers"),
                      default=0, metavar="N",
                      help="add N moving discs to each world, crossing the field "
                           "(docs/dynamic.md; default 0)")
    barn.add_argument("--json", action="store_true")

    dyn = bsub.add_parser("dynabarn", help="DynaBARN: cylinders on polynomial trajectories, "
                                           "generated from a seed (docs/dynamic.md)")
    dyn.add_argument("--seed", type=_seed, default=0, help="the generator's seed (default 0)")
    dyn.add_argument("--worlds", type=_positive_int, default=20, metavar="N",
                     help="worlds per tier (default 20)")
    dyn.add_argument("--tier", choices=("slower", "same", "faster", "all"), default="all",
                     help="the movers' speed against the robot's top speed (default all)")
    dyn.add_argument("--runs", type=_positive_int, default=1, metavar="N",
                     help="runs per world, seeds 0..N-1 (default 1)")
    dyn.add_argument("--controller", type=_controller, default="planner",
                     help="controller (default planner)")
    dyn.add_argument("--cell-size", type=_positive_float, metavar="M",
                     help="grid cell size in metres (default: the controller's, 0.2 for the "
                          "planner, 0.8 for reactive)")
    dyn.add_argument("--json", action="store_true")
    _add_engine_options(mai)  # robosim.experiments: the benchmarks run as sweeps
    _add_engine_options(barn)
    _add_engine_options(dyn)
    for p in (mai, barn, dyn):
        _add_set_option(p)
        p.add_argument("--rule", type=_rule,  # swept as the sweep's rules: a store column
                       help="fusion rule: dsmh (yager), dempster, pcr5, logodds (default: the "
                            "world's, dsmh); --set grid.rule=R says the same")

    _add_sweep_parsers(sub)
    _add_rank_parser(sub)
    return parser


# --- run ----------------------------------------------------------------------------------------


def _load(path: Path, args: argparse.Namespace):
    """The world file with its ``--set`` overrides, then the named options (which win); a
    Stage world file (``.world``) with its ``--start``, ``--goal`` and ``--robot``."""
    from robosim.errors import UsageError
    from robosim.world.loading import load_stage_world, resolve_world_path
    from robosim.world.overrides import load_world_with_sets

    start = getattr(args, "start", None)
    goal = getattr(args, "goal", None)
    robot = getattr(args, "robot", None)
    sets = getattr(args, "sets", None) or ()
    start = tuple(start) if start is not None else None
    goal = tuple(goal) if goal is not None else None
    if resolve_world_path(path).suffix.lower() == ".world":
        if sets:
            raise UsageError(f"--set: only for robosim's own world files, not {path}")
        # The Stage loader takes the start and goal itself: its default goal and time limit
        # depend on the start.
        world = load_stage_world(resolve_world_path(path), start=start, goal=goal, robot=robot)
        start = goal = None
    else:
        if robot is not None:
            raise UsageError(f"--robot NAME: only for Stage world files (.world), not {path}")
        world = load_world_with_sets(path, sets)
    return world.with_overrides(seed=args.seed, rule=args.rule, cell_size=args.cell_size,
                                controller=args.controller, start=start, goal=goal)


def _simulate(world, *, gif: Path | None, mp4: Path | None, png: Path | None,
              args: argparse.Namespace, progress: bool | None,
              hooks: Sequence[Callable] = (), track_conflict: bool = False):
    """Run ``world``, recording it if asked; ``hooks``: more ``on_step`` callables (the map
    outputs); returns the RunResult."""
    from robosim.sim.simulation import run

    if not (gif or mp4 or png):
        if not hooks:
            return run(world)

        def each(s) -> None:
            for h in hooks:
                h(s)

        return run(world, on_step=each, track_conflict=track_conflict)
    from robosim.outputs import output_error, outputs_named
    from robosim.viz.renderer import Renderer
    from robosim.viz.writers import Recording

    renderer = Renderer(width_px=args.width, layer=getattr(args, "layer", "masses"))
    every = _frame_every(args)
    frames_max = math.ceil(world.limits.max_time / world.limits.dt / every) + 2
    try:
        with Recording(gif=gif, mp4=mp4, png=png, fps=args.fps, every=every,
                       progress_total=frames_max, progress=progress) as rec:
            last = {}

            def on_step(s) -> None:
                last["sim"] = s
                for h in hooks:
                    h(s)
                rec.offer(s.step, lambda: renderer.draw(s))

            result = run(world, on_step=on_step, track_conflict=track_conflict)
            rec.final(renderer.draw(last["sim"]))
    except OSError as exc:  # disk full, read-only: the Recording has removed its temporaries
        raise output_error(exc, outputs_named(gif=gif, mp4=mp4, png=png)) from None
    _check_gif_size(gif, every)
    return result


def _output_options(args: argparse.Namespace) -> dict:
    """The output options of ``run`` or ``table1`` (those a command lacks: None), as
    :func:`robosim.outputs.check_run_outputs` takes them."""
    names = ("gif", "mp4", "png", "save_grid", "save_trace", "html", "gif_dir", "fps", "every")
    opts = {k: getattr(args, k, None) for k in names}
    opts["width_px"] = getattr(args, "width", None)
    return opts


def _frame_every(args: argparse.Namespace) -> int:
    """``--every`` (default 2)."""
    return 2 if args.every is None else int(args.every)


def _check_gif_size(gif: Path | None, every: int) -> None:
    """Warn on stderr when the GIF written exceeds :data:`GIF_BYTES_BUDGET`, with the
    ``--every`` that would have kept it within (the size scales with the frame count)."""
    if gif is None or not gif.is_file():
        return
    size = gif.stat().st_size
    if size > GIF_BYTES_BUDGET:
        k = math.ceil(every * size / GIF_BYTES_BUDGET)
        print(f"robosim: warning: {gif} is {size / 1e6:.1f} MB, over the "
              f"{GIF_BYTES_BUDGET / 1e6:g} MB budget; --every {k} (or a smaller --width) keeps "
              "it within", file=sys.stderr)


def _say_wrote(path: Path) -> None:
    """One line on stderr (stdout may be JSON) for an output file written whole."""
    print(f"wrote {path}", file=sys.stderr)


def _summary_text(r) -> str:
    ok = "success" if r.success else "failure"
    lines = [
        f"world          {r.world}",
        f"outcome        {r.outcome} ({ok}){': ' + r.reason if r.reason else ''}",
        f"simulated time {r.sim_time_s:.1f} s in {r.steps} steps",
        f"path length    {r.path_length_m:.2f} m",
        f"collisions     {len(r.collisions)}" + (
            f" (walls {sum(c.kind == 'wall' for c in r.collisions)}, movers "
            f"{sum(c.kind == 'mover' for c in r.collisions)}"
            + (f", robots {sum(c.kind == 'robot' for c in r.collisions)}" if r.robots else "")
            + ")" if any(c.kind != "wall" for c in r.collisions) else ""),
        f"min clearance  {r.min_clearance_m:.3f} m",
        *([] if r.robots is None else [_robots_text(r.robots)]),
        f"runtime        {_runtime_text(r)}",
        f"settings       controller {r.controller}, rule {r.rule}, cells {r.cell_size_m:g} m, "
        f"seed {r.seed}",
    ]
    if r.rule == "dempster":
        lines.append(f"note           Dempster's rule: sensor masses capped at kappa = {r.kappa:g} "
                     "so that total conflict cannot occur")
    return "\n".join(lines)


def _robots_text(robots: tuple[dict, ...]) -> str:
    """One line of the further robots' outcomes (robosim.sim.robots), in the world's order."""
    return "other robots   " + ", ".join(
        f"{o['outcome']} at {o['sim_time_s']:.1f} s" + (f" ({o['collisions']} collisions)"
                                                       if o["collisions"] else "")
        for o in robots)


def _runtime_text(r) -> str:
    """The run's wall clock in seconds, and the part of it spent compiling kernels not yet
    in the cache (a first run's)."""
    text = f"{r.runtime_ms / 1e3:.2f} s (wall clock"
    if r.compile_ms > 0.0:
        text += f"; {r.compile_ms / 1e3:.2f} s of it compiling kernels, once"
    return text + ")"


def cmd_run(args: argparse.Namespace) -> int:
    from robosim.outputs import check_not_inputs, check_run_outputs, check_world_frames

    check_run_outputs(**_output_options(args))  # before the world loads: fails at once
    _bag_writer(args, None)
    world = _load(args.world, args)
    check_world_frames(world, video=args.gif is not None or args.mp4 is not None,
                       every=args.every)
    outputs = _MapOutputs(args, world)  # checks the output paths before the run
    check_not_inputs([(f"--{k.replace('_', '-')}", getattr(args, k)) for k in
                      ("gif", "mp4", "png", "save_grid", "save_trace", "html", "bag")])
    bag = _bag_writer(args, world)
    hooks = outputs.hooks if bag is None else [*outputs.hooks, _bag_recorder(bag)]
    try:
        result = _simulate(world, gif=args.gif, mp4=args.mp4, png=args.png, args=args,
                           progress=False if args.json else None, hooks=hooks,
                           track_conflict=outputs.track_conflict)
        if bag is not None:
            bag.close()
    except BaseException as exc:
        if bag is not None:
            bag.abort()
        if bag is not None and isinstance(exc, OSError):  # disk full, read-only: one line
            from robosim.outputs import output_error

            raise output_error(exc, f"the bag {bag.path}") from None
        raise
    if bag is not None:
        _say_wrote(bag.path)
    for path in (args.gif, args.mp4, args.png):  # the recording has closed: each is whole
        if path is not None:
            _say_wrote(path)
    summary = result.summary()
    summary["world_file"] = str(args.world)
    metrics = outputs.finish(on_written=_say_wrote)
    if world.ignored:
        summary["ignored"] = list(world.ignored)
    if args.json:
        if metrics is not None:
            summary.update(_json_numbers(metrics))
        print(json.dumps(summary))
    else:
        text = _summary_text(result)
        if world.ignored:
            text += "\nignored        " + "; ".join(world.ignored)
        print(text if metrics is None else text + "\n" + _metrics_text(metrics))
    return 0


# --- run: --set (world keys from the command line) -----------------------------------------------


def _set_argument(text: str):
    from robosim.world.overrides import set_argument

    return set_argument(text)


def _add_set_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--set", dest="sets", action="append", type=_set_argument,
                   metavar="KEY=VALUE",
                   help="override a world-file key, e.g. --set sonar.dropout=0.05 (dotted "
                        "path, value read as YAML; repeatable; validated as the file is)")


# --- run: map outputs, --metrics, --save-grid, --save-trace ---------------------------------------


def _add_map_output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--metrics", action="store_true",
                   help="score the final map against the ground truth (docs/maps.md)")
    p.add_argument("--save-grid", type=Path, metavar="PATH",
                   help="write the final masses, decisions and truth to an .npz file")
    p.add_argument("--save-trace", type=Path, metavar="PATH",
                   help="write every step's pose, readings and command to an .npz file "
                        "(robosim compare --replay drives it again)")
    _add_html_options(p)


def _add_html_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--html", type=Path, metavar="PATH",
                   help="write a self-contained HTML replay (open it in any browser; "
                        "docs/replay.md)")
    p.add_argument("--html-budget-mb", type=_positive_float, default=3.0, metavar="MB",
                   help="size budget of the HTML replay; longer runs keep fewer frames "
                        "(default 3)")


def _add_bag_options(p: argparse.ArgumentParser) -> None:
    from robosim.viz.bag import DEFAULT_MAP_RATE_HZ  # numpy only; rosbags loads with a bag

    p.add_argument("--bag", type=Path, metavar="PATH",
                   help="write the run as a ROS 2 bag (MCAP, .mcap; needs "
                        "pip install 'robosim-dsmt[ros]'; docs/ros.md)")
    p.add_argument("--bag-map-rate", type=_positive_float, metavar="HZ",
                   help="/map and /belief messages per simulated second in the bag "
                        f"(default {DEFAULT_MAP_RATE_HZ:g})")


def _bag_writer(args: argparse.Namespace, world):
    """The bag writer of ``--bag`` (None without), its path checked before the run."""
    if getattr(args, "bag", None) is None:
        if getattr(args, "bag_map_rate", None) is not None:
            from robosim.errors import UsageError

            raise UsageError("--bag-map-rate: only with --bag PATH")
        return None
    from robosim.viz.bag import DEFAULT_MAP_RATE_HZ, BagWriter, check_bag_output, check_map_rate

    if args.bag_map_rate is None:
        args.bag_map_rate = DEFAULT_MAP_RATE_HZ

    others = tuple((f"--{k.replace('_', '-')}", getattr(args, k, None))
                   for k in ("gif", "mp4", "png", "save_grid", "save_trace", "html"))
    check_bag_output(args.bag, others=others)
    check_map_rate(args.bag_map_rate)
    if world is None:
        return None
    from robosim.viz.bag import map_rate_warning

    warning = map_rate_warning(world, args.bag_map_rate)
    if warning is not None:
        print(f"robosim: warning: {warning}", file=sys.stderr)
    return BagWriter(args.bag, world=world, map_rate_hz=args.bag_map_rate)


class _MapOutputs:
    """What ``--metrics``, ``--save-grid`` and ``--save-trace`` add to a run: hooks that watch
    it (none when none is asked: the run is then the plain one) and, after it, the metrics and
    the files (written atomically)."""

    def __init__(self, args: argparse.Namespace, world) -> None:
        from robosim.atomic import check_output_path

        self.world = world
        self.metrics = bool(args.metrics)
        self.grid_path = (None if args.save_grid is None
                          else check_output_path(args.save_grid, option="--save-grid"))
        self.trace_path = (None if args.save_trace is None
                           else check_output_path(args.save_trace, option="--save-trace"))
        self.html_path = (None if getattr(args, "html", None) is None
                          else check_output_path(args.html, option="--html"))
        self.html_budget = int(getattr(args, "html_budget_mb", 3.0) * 1e6)
        paths = [q for q in (self.grid_path, self.trace_path, self.html_path) if q is not None]
        if len(set(paths)) != len(paths):
            from robosim.errors import UsageError

            raise UsageError("--save-grid, --save-trace, --html: the same file given to two")
        self.last: dict = {}
        self.recorder = None
        self.hooks: list[Callable] = []
        wants_trace = self.trace_path is not None or self.html_path is not None
        if self.metrics or self.grid_path is not None or wants_trace:
            self.hooks.append(lambda s: self.last.__setitem__("sim", s))
        if wants_trace:
            from robosim.sim.trace import TraceRecorder

            self.recorder = TraceRecorder()
            self.hooks.append(self.recorder)
        #: The planner's cost-to-go after each reading, for the HTML replay (cheap: the planner
        #: keeps its field; a copy is taken only when it changed).
        self.cost_fields: dict[int, np.ndarray] = {}
        if self.html_path is not None:
            self.hooks.append(self._record_cost)
        #: The conflict is recorded only when the metrics are printed (the masses are the same).
        self.track_conflict = self.metrics

    def _record_cost(self, sim) -> None:
        full = getattr(sim.controller, "full_field", None)
        f = None if full is None else full()
        if f is None or sim.readings == 0:
            return
        k = sim.readings - 1
        last = self.cost_fields.get(max(self.cost_fields)) if self.cost_fields else None
        if k not in self.cost_fields and (last is None or not np.array_equal(last, f)):
            self.cost_fields[k] = np.array(f, dtype=np.float64)

    def finish(self, *, on_written: Callable[[Path], None] | None = None) -> dict | None:
        """Write the files asked for, calling ``on_written(path)`` after each is complete; the
        final map metrics if ``--metrics``, else None."""
        said = on_written or (lambda path: None)
        sim = self.last.get("sim")
        if sim is None:
            return None
        truth = None
        if self.metrics or self.grid_path is not None:
            from robosim.world.truth import grid_truth

            truth = grid_truth(self.world, sim.grid)
        if self.grid_path is not None:
            from robosim.atomic import save_npz_atomic

            g = sim.grid
            save_npz_atomic(self.grid_path, {
                "masses": g.copy_masses(), "decisions": np.array(g.decisions()),
                "truth": truth, "x_min_m": np.array(g.x_min_m), "y_min_m": np.array(g.y_min_m),
                "cell_size_m": np.array(g.cell_size_m), "rule": np.array(g.rule),
                "world": np.array(self.world.name),
                "codes": np.array("masses[..., k]: k = 0 m_E, 1 m_O, 2 m_U; decisions: 0 empty, "
                                  "1 obstacle, 2 unknown; truth: 0 free, 1 occupied, "
                                  "2 unobservable; rows along +y from y_min_m"),
            })
            said(self.grid_path)
        if self.recorder is not None:
            trace = self.recorder.trace()
            if self.trace_path is not None:
                trace.save(self.trace_path)
                said(self.trace_path)
            if self.html_path is not None:
                _write_replay(self.html_path, trace, None, self.html_budget,
                              cost_fields=self.cost_fields or None)
                said(self.html_path)
        if not self.metrics:
            return None
        from robosim.sim.evaluation import world_map_metrics

        return world_map_metrics(self.world, sim.grid, sim.time_s, truth)


def _bag_recorder(bag):
    from robosim.viz.bag import BagRecorder

    return BagRecorder(bag)


def _json_numbers(d: dict) -> dict:
    return {k: (v if not isinstance(v, float) or math.isfinite(v) else None)
            for k, v in d.items()}


def _metrics_text(m: dict) -> str:
    lines = [f"map            against the ground truth ({m['n_free']} free, {m['n_occupied']} "
             f"occupied, {m['n_unobservable']} unobservable cells; docs/maps.md)"]
    for key in ("coverage", "accuracy", "false_free_rate", "unobservable_decided_empty",
                "false_obstacle_rate", "brier", "log_loss", "mean_conflict", "mean_unknown"):
        v = m[key]
        text = "-" if isinstance(v, float) and not math.isfinite(v) else (
            f"{v}" if isinstance(v, int) else f"{v:.4f}")
        lines.append(f"  {key:<27} {text}")
    if "ghost_rate" in m:
        from robosim.evidence.metrics import DYNAMIC_METRIC_NAMES

        lines.append("  changing world (docs/dynamic.md):")
        for key in DYNAMIC_METRIC_NAMES:
            v = m[key]
            lines.append(f"  {key:<27} {'-' if not math.isfinite(v) else f'{v:.4f}'}")
    return "\n".join(lines)


# --- replay: a saved trace to HTML ---------------------------------------------------------------


def _write_replay(path: Path, trace, rules: list[str] | None, budget_bytes: int,
                  cost_fields: dict | None = None, truth: np.ndarray | None = None) -> dict:
    """Write a trace's HTML replay (:func:`robosim.viz.html.write_html`)."""
    from robosim.viz.html import write_html

    return _page_said(write_html, path, trace, rules, budget_bytes=budget_bytes,
                      cost_fields=cost_fields, truth=truth)


def _write_laser_replay(path: Path, *args, **kwargs) -> dict:
    """A laser log's HTML replay (:func:`robosim.logs.laser_replay.write_laser_html`)."""
    from robosim.logs.laser_replay import write_laser_html

    return _page_said(write_laser_html, path, *args, **kwargs)


def _page_said(write, path: Path, *args, **kwargs) -> dict:
    """``write(path, ...)``, a replay page's writer: its warnings (decimation) printed as one
    line each on stderr, a page over its budget a usage error naming ``--html``."""
    import warnings

    from robosim.viz.html import ReplayTooLarge

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            info = write(path, *args, **kwargs)
        except ReplayTooLarge as exc:
            from robosim.errors import UsageError

            raise UsageError(f"--html: {exc}") from None
    for w in caught:
        print(f"robosim: warning: {w.message}", file=sys.stderr)
    return info


def cmd_view(args: argparse.Namespace) -> int:
    from robosim.viz.live import display_available, view

    ok, why = display_available()  # before loading anything: one line, exit 2
    if not ok:
        from robosim.errors import EXIT_BAD_INPUT

        print(f"robosim: error: {why}", file=sys.stderr)
        return EXIT_BAD_INPUT
    from robosim.outputs import check_width

    check_width(args.width)  # the renderer's range, before the world is loaded
    return view(_load(args.world, args), width_px=args.width, layer=args.layer)


def cmd_replay(args: argparse.Namespace) -> int:
    from robosim.atomic import check_output_path
    from robosim.outputs import check_not_inputs
    from robosim.sim.trace import Trace

    if args.html is None and args.bag is None:
        from robosim.errors import UsageError

        raise UsageError("replay: nothing to write; give --html PATH or --bag PATH")
    path = None if args.html is None else check_output_path(args.html, option="--html")
    _bag_writer(args, None)  # the bag's path checked before the trace loads (its rate set)
    trace = Trace.load(args.trace)
    check_not_inputs([("--html", path), ("--bag", args.bag)])
    if args.bag is not None:
        from robosim.viz.bag import write_trace_bag

        try:
            write_trace_bag(args.bag, trace, rule=args.rules[0] if args.rules else None,
                            map_rate_hz=args.bag_map_rate)
        except OSError as exc:  # disk full, read-only: the writer has removed its temporaries
            from robosim.outputs import output_error

            raise output_error(exc, f"the bag {args.bag}") from None
        _say_wrote(args.bag)
    if path is None:
        return 0
    info = _write_replay(path, trace, args.rules, int(args.html_budget_mb * 1e6))
    frames = "every reading" if info["every"] == 1 else f"every {info['every']}th reading"
    print(f"wrote {path} ({info['bytes'] / 1e6:.2f} MB; rules {', '.join(info['rules'])}; "
          f"{frames}{'' if info['exact'] else '; no exact cell panel'})")
    return 0


# --- table1 -------------------------------------------------------------------------------------

def cmd_table1(args: argparse.Namespace) -> int:
    from robosim.benchmarks.table1 import PAPER_TABLE1, format_table1, scene_files
    from robosim.outputs import (
        check_not_inputs,
        check_output_file,
        check_run_outputs,
        check_world_frames,
    )
    from robosim.world.bundled import bundled_root

    check_run_outputs(**_output_options(args))
    files = scene_files(args.worlds_dir or bundled_root() / "paper")
    worlds = {n: _load(p, args) for n, p in files.items()}  # validate all before running any
    if args.gif_dir is not None:
        for n, world in worlds.items():
            check_world_frames(world, video=True, every=args.every)
            if not args.gif_dir.is_dir():  # made below: no file there yet to refuse
                continue
            gif = args.gif_dir / f"{files[n].stem}.gif"  # a FIFO or an input there: refused
            check_output_file(gif, "gif", "--gif-dir")
            check_not_inputs([("--gif-dir", gif)])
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


# --- compare ------------------------------------------------------------------------------------


def _add_compare_parser(sub) -> None:
    cmp = sub.add_parser(
        "compare", help="fusion rules side by side over worlds and seeds: navigation outcomes "
                        "and map quality, with 95%% confidence intervals")
    cmp.add_argument("worlds", type=Path, nargs="+", metavar="WORLD",
                     help="world files or bundled worlds by name")
    cmp.add_argument("--rules", type=_rule_list, default="dsmh,dempster,pcr5,logodds",
                     help="comma-separated fusion rules (default dsmh,dempster,pcr5,logodds)")
    cmp.add_argument("--seeds", type=_seed_list, default="0-9", metavar="SPEC",
                     help="seeds, e.g. 0-9 or 0,3,5-7 (default 0-9)")
    cmp.add_argument("--controller", type=_controller,
                     help="controller (default: each world's)")
    _add_set_option(cmp)
    cmp.add_argument("--replay", type=Path, metavar="TRACE",
                     help="drive every rule along this recorded trajectory (robosim run "
                          "--save-trace), the sonars read again with each seed")
    cmp.add_argument("--every", type=_positive_int, default=10, metavar="N",
                     help="sample the map metrics every N control steps (default 10)")
    _add_engine_options(cmp, store=False)
    fmt = cmp.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="print JSON instead of tables")
    fmt.add_argument("--csv", action="store_true", help="print CSV instead of tables")
    cmp.add_argument("--plot", type=Path, metavar="DIR",
                     help="write figures here (needs matplotlib: the 'plot' extra)")


def _rule_list(text: str) -> list[str]:
    from robosim.experiments.compare import parse_rules

    try:
        return parse_rules(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _seed_list(text: str) -> list[int]:
    from robosim.experiments.spec import parse_seeds

    try:
        return parse_seeds(text, unique=True)  # bounded (ROBOSIM_MAX_JOBS) before expanding
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _output(args: argparse.Namespace) -> str:
    """``--json`` / ``--csv`` (a command without one reads as not given): "json", "csv" or
    "text"."""
    return "json" if args.json else "csv" if getattr(args, "csv", False) else "text"


def cmd_compare(args: argparse.Namespace) -> int:
    from robosim.experiments.compare import compare_command

    return compare_command(worlds=args.worlds, rules=args.rules, seeds=args.seeds,
                           controller=args.controller, sets=args.sets or (),
                           replay=args.replay, every=args.every, engine=_engine(args),
                           output=_output(args), plot_dir=args.plot)


# --- bench --------------------------------------------------------------------------------------


def cmd_bench(args: argparse.Namespace) -> int:
    from robosim.experiments.bench import barn_command, dynabarn_command, movingai_command

    if args.bench == "dynabarn":
        return dynabarn_command(seed=args.seed, n_worlds=args.worlds, tier=args.tier,
                                runs=args.runs, controller=args.controller,
                                cell_size_m=args.cell_size, engine=_engine(args),
                                as_json=args.json, sets=args.sets or (), rule=args.rule)
    if args.bench == "movingai":
        return movingai_command(map_file=args.map, scen=args.scen, limit=args.limit,
                                cell_size_m=args.cell_size, min_backtrack=args.min_backtrack,
                                controller=args.controller, seed=args.seed,
                                engine=_engine(args), as_json=args.json,
                                sets=args.sets or (), rule=args.rule)
    return barn_command(source=args.npz, worlds=args.worlds, runs=args.runs,
                        controller=args.controller, cell_size_m=args.cell_size,
                        engine=_engine(args), as_json=args.json, movers=args.movers,
                        sets=args.sets or (), rule=args.rule)


# --- map: a recorded robot log into the evidence grid --------------------------------------------


def _add_map_parser(sub) -> None:
    mp = sub.add_parser("map", help="map a recorded robot log (CARMEN, Udacity's eight sonars, "
                                    "a ROS 2 bag) into the evidence grid (docs/real.md)")
    mp.add_argument("log", type=Path, help="the log: a CARMEN .log or .log.gz, the folder "
                                           "of an eight-sonar log or of a ROS 2 bag")
    mp.add_argument("--format", dest="log_format", default="auto", metavar="F",
                    help="the log's format: auto (by its name), carmen, udacity8, ros2")
    mp.add_argument("--rule", type=_rule,
                    help="fusion rule: dsmh (yager), dempster, pcr5, logodds (default dsmh)")
    mp.add_argument("--cell-size", type=_positive_float, metavar="M",
                    help="grid cell size in metres (default 0.1)")
    mp.add_argument("--set", dest="sets", action="append", type=_set_argument,
                    metavar="KEY=VALUE",
                    help="a sensor model's option, e.g. --set sonar.eps=0.1, --set "
                         "laser.free_mass=0.4 (repeatable; docs/real.md lists the keys)")
    mp.add_argument("--metrics", action="store_true",
                    help="score the map against the log's yardstick (laser logs; docs/real.md)")
    mp.add_argument("--png", type=Path, metavar="PATH", help="write the map as a PNG")
    mp.add_argument("--save-grid", type=Path, metavar="PATH",
                    help="write the masses, decisions and yardstick to an .npz file")
    _add_html_options(mp)
    mp.add_argument("--json", action="store_true", help="print JSON instead of text")


def cmd_map(args: argparse.Namespace) -> int:
    from robosim.logs.command import map_command, map_text

    def said(path: Path) -> None:
        print(f"robosim: wrote {path}", file=sys.stderr)

    budget = int(args.html_budget_mb * 1e6)
    out = map_command(
        log=args.log, fmt=args.log_format, rule=args.rule, cell_size_m=args.cell_size,
        sets=args.sets or (), png=args.png, html=args.html, html_budget_bytes=budget,
        save_grid=args.save_grid, metrics=args.metrics, on_written=said,
        write_replay=lambda path, trace, truth: _write_replay(path, trace, None, budget,
                                                              truth=truth),
        write_laser=_write_laser_replay)
    if args.json:
        out = dict(out)
        if "metrics" in out:
            out["metrics"] = _json_numbers(out["metrics"])
        print(json.dumps(out, indent=2))
    else:
        text = map_text(out)
        if "metrics" in out:  # the same table as run --metrics, against the yardstick
            scores = _metrics_text(out["metrics"]).replace("the ground truth",
                                                            "the log's yardstick", 1)
            text += "\n" + scores
        print(text)
    return 0


def _add_grid_parser(sub) -> None:
    gp = sub.add_parser("grid", help="a saved grid (run/map --save-grid) checked, summarised "
                                     "and drawn")
    gp.add_argument("grid", type=Path, help="an .npz from robosim run or map --save-grid")
    gp.add_argument("--png", type=Path, metavar="PATH", help="write the grid's masses as a PNG")
    gp.add_argument("--json", action="store_true", help="print JSON instead of text")


def cmd_grid(args: argparse.Namespace) -> int:
    from robosim.viz.grid_view import grid_command, grid_text

    out = grid_command(grid=args.grid, png=args.png, on_written=_say_wrote)
    print(json.dumps(out, indent=2) if args.json else grid_text(out))
    return 0


def cmd_worlds(args: argparse.Namespace) -> int:
    from robosim.world.bundled import bundled_root, bundled_worlds

    for name in bundled_worlds():
        print(name)
    print(f"({bundled_root()}; run one with `robosim run NAME`, e.g. `robosim run paper/07`)",
          file=sys.stderr)
    return 0


def cmd_limits(args: argparse.Namespace) -> int:
    """The table of limits with the values in force (a variable that is not a whole number:
    one line, status 2)."""
    from robosim.limits import limits_table

    print(limits_table())
    return 0


# --- sweep, report (robosim.experiments) ---------------------------------------------------------


def _add_engine_options(p: argparse.ArgumentParser, *, store: bool = True,
                        store_required: bool = False) -> None:
    """The engine's options (robosim.experiments.runner.EngineOptions), the same on every
    command that runs many jobs: local workers or a Dask scheduler, and (with ``store``) the
    results store and ``--retry-failed``. Read by :func:`_engine` alone."""
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=_positive_int, default=1, metavar="N",
                       help="local worker processes (default 1: in this process)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on a Dask cluster, e.g. tcp://10.0.0.1:8786 (the 'dask' extra)")
    if not store:
        return
    p.add_argument("--store", type=Path, metavar="DB", required=store_required,
                   help="the results store, an SQLite file (made if absent): each run a row as "
                        "it completes; run again to run only what has no row (docs/scale.md)")
    p.add_argument("--retry-failed", action="store_true",
                   help="run again the jobs the store holds as failed")


def _engine(args: argparse.Namespace):
    """The engine options of a command's arguments (:func:`_add_engine_options`)."""
    from robosim.experiments.runner import EngineOptions

    return EngineOptions(workers=args.workers, scheduler=args.scheduler,
                         store=getattr(args, "store", None),
                         retry_failed=getattr(args, "retry_failed", False))


def _add_sweep_parsers(sub) -> None:
    sw = sub.add_parser("sweep", help="run worlds x controllers x rules x settings x seeds into "
                                      "a results store, resumable, locally or on Dask")
    sw.add_argument("spec", type=Path, metavar="SPEC.yaml", help="the sweep spec (docs/scale.md)")
    _add_engine_options(sw, store_required=True)
    _add_set_option(sw)
    sw.add_argument("--json", action="store_true",
                    help="print one JSON line per finished job instead of a progress bar")

    rep = sub.add_parser("report", help="tables and plots from a results store (runs nothing)")
    rep.add_argument("store", type=Path, metavar="DB", help="a results store (robosim sweep)")
    rep.add_argument("--group-by", metavar="KEYS",
                     help="comma-separated columns or parameters to group by (default: rule, "
                          "controller, world and every swept 'set' key)")
    rep.add_argument("--where", action="append", metavar="COND",
                     help="keep the rows where COND holds: NAME=VALUE, NAME!=VALUE, NAME<VALUE, "
                          "<=, >, >= (repeatable: all must hold)")
    fmt = rep.add_mutually_exclusive_group()
    fmt.add_argument("--csv", action="store_true", help="print CSV instead of tables")
    fmt.add_argument("--json", action="store_true", help="print JSON instead of tables")
    rep.add_argument("--plot", type=Path, metavar="DIR",
                     help="write a figure per measure here (needs matplotlib: the 'plot' extra)")


def cmd_sweep(args: argparse.Namespace) -> int:
    from robosim.experiments.runner import sweep_command

    return sweep_command(spec=args.spec, engine=_engine(args), json_lines=args.json,
                         sets=args.sets or ())


def cmd_report(args: argparse.Namespace) -> int:
    from robosim.experiments.report import report_command

    return report_command(store=args.store, group_by=args.group_by, where=args.where or (),
                          output=_output(args), plot_dir=args.plot)


def _names(choices: Sequence[str], what: str) -> Callable[[str], tuple[str, ...]]:
    def parse(text: str) -> tuple[str, ...]:
        names = tuple(t.strip() for t in text.split(",") if t.strip())
        bad = [n for n in names if n not in choices]
        if bad or not names:
            raise argparse.ArgumentTypeError(
                f"{what}: expected a comma-separated list of {', '.join(choices)}, got {text!r}")
        return names
    return parse


def _seed_list(text: str) -> tuple[int, ...]:
    from robosim.experiments.spec import parse_seeds

    try:
        return tuple(parse_seeds(text, unique=True))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _add_rank_parser(sub) -> None:
    from robosim.experiments.rank import RANKED, STAGE_CASES, SUITES

    rk = sub.add_parser("rank", help="every controller over the paper's scenes, the bundled "
                                     "worlds, Stage's plans, BARN, Moving AI's deep mazes and "
                                     "DynaBARN, ranked")
    rk.add_argument("--suites", type=_names(SUITES, "--suites"), default=SUITES,
                    help=f"comma-separated suites (default {','.join(SUITES)})")
    rk.add_argument("--controllers", type=_names(tuple(control.CONTROLLERS.names()),
                                                 "--controllers"),
                    default=RANKED, help=f"comma-separated (default {','.join(RANKED)})")
    rk.add_argument("--seeds", type=_seed_list, default=tuple(range(10)),
                    help="seeds, e.g. 0-9 (default) or 0,3,5")
    rk.add_argument("--barn-worlds", metavar="IDS", help="BARN's worlds, e.g. 0-24 (default all)")
    rk.add_argument("--movingai-limit", type=_positive_int, metavar="N",
                    help="the first N deep maze problems (default all 90)")
    rk.add_argument("--stage-cases", type=_names(tuple(STAGE_CASES), "--stage-cases"),
                    metavar="NAMES", help=f"Stage's runs (default all: {','.join(STAGE_CASES)})")
    rk.add_argument("--dynabarn-worlds", type=_positive_int, default=20, metavar="N",
                    help="DynaBARN's worlds per tier (default 20)")
    rk.add_argument("--datasets", type=Path, default=Path("../shared/datasets"), metavar="DIR",
                    help="the folder holding barn/, movingai/ and stage/ (default "
                         "../shared/datasets)")
    _add_set_option(rk)
    rk.add_argument("--plot", type=Path, metavar="PNG", help="success per suite, a PNG")
    rk.add_argument("--json", action="store_true", help="print JSON instead of the table")
    _add_engine_options(rk, store_required=True)


def cmd_rank(args: argparse.Namespace) -> int:
    from robosim.experiments.rank import RankOptions, rank_command

    opts = RankOptions(suites=args.suites, controllers=args.controllers, seeds=args.seeds,
                       barn_worlds=args.barn_worlds, movingai_limit=args.movingai_limit,
                       stage_cases=args.stage_cases, dynabarn_worlds=args.dynabarn_worlds,
                       datasets=args.datasets, sets=tuple(args.sets or ()))
    return rank_command(opts=opts, store=args.store, workers=args.workers, plot=args.plot,
                        as_json=args.json)


# -------------------------------------------------------------------------------------------------


def _version() -> str:
    import robosim

    return str(robosim.__version__)


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "run": cmd_run, "table1": cmd_table1, "worlds": cmd_worlds, "bench": cmd_bench,
    "sweep": cmd_sweep, "report": cmd_report, "compare": cmd_compare, "replay": cmd_replay,
    "view": cmd_view, "limits": cmd_limits, "map": cmd_map, "rank": cmd_rank,
    "grid": cmd_grid,
}


def _say_compiling(text: str) -> None:
    """The compile notice on stderr (a terminal), above a progress bar if one is showing."""
    try:
        if "tqdm" in sys.modules:
            from tqdm import tqdm

            tqdm.write(text, file=sys.stderr)
        else:
            print(text, file=sys.stderr, flush=True)
    except (OSError, ValueError):  # stderr closed: the notice is not worth failing for
        pass


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, OSError, ValueError):  # replaced, or closed
        return False


def main(argv: Sequence[str] | None = None) -> int:
    from robosim import _jit
    from robosim.guard import run_guarded

    # For someone waiting at a terminal, as the progress bars are: a log or a test's captured
    # stderr gets no line that is neither a result nor an error.
    if _isatty(sys.stderr):
        _jit.announce_compiling(_say_compiling)

    try:
        parser = build_parser()
        args = parser.parse_args(argv)  # exits 2 with a message on bad arguments
    except KeyboardInterrupt:
        print("robosim: interrupted", file=sys.stderr)
        return 130
    # Bad input, signals, a closed stdout, a bug: each one line and an exit status.
    from robosim.limits import inputs_recorded

    with inputs_recorded():  # what the command reads, so that no output overwrites it
        return run_guarded(functools.partial(COMMANDS[args.command], args), debug=args.debug)


if __name__ == "__main__":
    sys.exit(main())
