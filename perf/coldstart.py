"""Where a first run's time goes: importing, compiling each kernel, the frames, the run.

Runs the command line in this process, by default ``robosim run paper/07 --gif`` into a
temporary folder (removed after), with numba's cache in a fresh temporary folder
(``NUMBA_CACHE_DIR``), as a first run after installing has it; ``--warm DIR`` keeps the
cache in ``DIR`` instead, so a second call with the same ``DIR`` measures a later run.
Prints wall and CPU seconds (user + sys, of this process) of:

- importing ``robosim.cli``;
- compiling: the outermost compiles (a callee's compile is inside its caller's), and the top
  functions by CPU seconds of their own (their callees' compiles taken out);
- the frames: rendering and GIF encoding, less the compiling done inside them;
- the rest of the run (physics, sensing, fusion, control).

    python perf/coldstart.py                       # paper/07 --gif, cold
    python perf/coldstart.py -- run paper/10 --controller planner

On a shared machine wall times vary with the load; CPU seconds vary less (but they do).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from robosim.argtypes import int_at_least


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--warm", type=Path, metavar="DIR",
                        help="numba's cache folder to use and keep (default: a fresh one)")
    parser.add_argument("--top", type=int_at_least(0), default=12, metavar="N",
                        help="how many functions to list by compile CPU (default 12)")
    parser.add_argument("argv", nargs="*", help="the robosim command line after `--` "
                                               "(default: run paper/07 --gif OUT/a.gif)")
    args = parser.parse_args()
    out = tempfile.mkdtemp(prefix="robosim-coldstart-")
    cache = str(args.warm) if args.warm else os.path.join(out, "numba-cache")
    os.environ["NUMBA_CACHE_DIR"] = cache  # before numba is imported: it reads it then
    argv = args.argv or ["run", "paper/07", "--gif", os.path.join(out, "a.gif")]

    wall, cpu = time.perf_counter, time.process_time
    t0 = (wall(), cpu())
    from numba.core import event

    own: dict[str, list[float]] = {}  # name -> [wall, cpu] less callees' compiles
    total = [0.0, 0.0]
    in_frames = [False]
    compiled_in_frames = [0.0, 0.0]
    stack: list[list] = []

    class Clock(event.Listener):
        def on_start(self, ev: event.Event) -> None:
            f = ev.data["dispatcher"].py_func
            stack.append([f"{f.__module__}.{f.__qualname__}", wall(), cpu(), 0.0, 0.0])

        def on_end(self, ev: event.Event) -> None:
            name, w0, c0, cw, cc = stack.pop()
            w, c = wall() - w0, cpu() - c0
            mine = own.setdefault(name, [0.0, 0.0])
            mine[0] += w - cw
            mine[1] += c - cc
            if stack:
                stack[-1][3] += w
                stack[-1][4] += c
                return
            total[0] += w
            total[1] += c
            if in_frames[0]:
                compiled_in_frames[0] += w
                compiled_in_frames[1] += c

    event.register("numba:compile", Clock())
    from robosim import cli
    from robosim.viz import writers

    t1 = (wall(), cpu())
    frames = [0.0, 0.0]

    def timed(fn):
        def wrapper(*a, **k):
            w0, c0 = wall(), cpu()
            in_frames[0] = True
            try:
                return fn(*a, **k)
            finally:
                in_frames[0] = False
                frames[0] += wall() - w0
                frames[1] += cpu() - c0
        return wrapper

    for name in ("offer", "final", "__exit__"):
        setattr(writers.Recording, name, timed(getattr(writers.Recording, name)))
    try:
        status = cli.main(argv)
    finally:
        t2 = (wall(), cpu())
        shutil.rmtree(out, ignore_errors=True)  # the GIF, and the fresh cache
    fw, fc = frames[0] - compiled_in_frames[0], frames[1] - compiled_in_frames[1]
    rows = [
        ("importing robosim.cli", t1[0] - t0[0], t1[1] - t0[1]),
        (f"compiling ({len(own)} functions)", total[0], total[1]),
        ("frames (render, GIF encode)", fw, fc),
        ("the rest of the run", t2[0] - t1[0] - total[0] - fw, t2[1] - t1[1] - total[1] - fc),
        ("in all", t2[0] - t0[0], t2[1] - t0[1]),
    ]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"robosim {' '.join(argv)}  (cache {cache}; load {load:.1f})", file=sys.stderr)
    print(f"{'':32}{'wall s':>8}{'cpu s':>8}", file=sys.stderr)
    for what, w, c in rows:
        print(f"{what:32}{w:8.2f}{c:8.2f}", file=sys.stderr)
    for name, (_, c) in sorted(own.items(), key=lambda kv: -kv[1][1])[:args.top]:
        print(f"    {c:6.2f} cpu s  {name}", file=sys.stderr)
    return status


if __name__ == "__main__":
    sys.exit(main())
