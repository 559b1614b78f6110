"""The whole control step as a user runs it, with each controller, beside the rest of the step,
every rate measured in the same run (CPU time of this process, best of R rounds; the machine
may be shared: compare the ratios, not the rates).

    python -m perf.bench_control [--steps N] [--repeat R] [--movingai DIR]
                                 [--irsim-python PYTHON] [--table1-rounds K]

1. :mod:`perf.bench_sim`'s room (50 wall segments, the full ring, 0.1 m cells): the step with
   the Circle controller (sensing + fusion + physics alone, a controller of no cost), with
   ``reactive`` and with ``planner``; the controllers' steps over the Circle's.
2. The planner's step beside the reactive step on the same worlds at 0.2 m cells: the room, and
   Moving AI's maze-32-32-4 deep problem 0 at 0.8 m per map cell (a 128 x 128 grid) when the
   data set is found (``--movingai``, default ``../shared/datasets/movingai`` beside the
   checkout).
3. ``robosim table1``: the eleven scenes as the command runs them (reactive, 0.8 m cells), total
   steps over the total CPU time of the runs, beside ir-sim's steps/s with a 16-beam lidar in a
   10 x 10 m world with three obstacles, measured in the same run. ir-sim runs in the Python
   given by ``--irsim-python`` (a virtual environment of its own: ``python -m venv v &&
   v/bin/pip install ir-sim``), else in this one if it imports there (``pip install ir-sim``
   into the benchmark's virtual environment); the benchmark skips it, saying so, if neither.

A run that ends (goal, collision, stuck) is started again until a case has made its steps; the
rates count only control steps (``Simulation.advance``), not building the simulation, except
for table1, which times ``robosim.run`` whole, as the command does.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import robosim
from perf.bench_sim import Circle, room  # the same room and baseline controller
from robosim import control, sim
from robosim.argtypes import positive_int
from robosim.benchmarks.table1 import scene_files
from robosim.world import World, world_from_dict
from robosim.world.bundled import bundled_root

REPO = Path(__file__).resolve().parents[1]
MOVINGAI = REPO.parent / "shared" / "datasets" / "movingai"
#: The suite's smoke sizes (that it runs, not how fast): one table1 scene, no ir-sim unless
#: it imports here.
SMOKE = {"steps": 20, "repeat": 1, "table1_scenes": 1}

#: ir-sim's world: 10 x 10 m, a square block, a post and the four walls, a differential-drive
#: robot dashing to its goal with a 16-beam lidar (5 m) and no display.
IRSIM_WORLD = """\
world:
  height: 10
  width: 10
  step_time: 0.1
  sample_time: 0.1
  offset: [0, 0]
  collision_mode: 'stop'
  control_mode: 'auto'
robot:
  - kinematics: {name: 'diff'}
    shape: {name: 'circle', radius: 0.25}
    state: [1, 1, 0]
    goal: [9, 9, 0]
    behavior: {name: 'dash'}
    vel_max: [0.5, 1.57]
    sensors:
      - name: 'lidar2d'
        range_min: 0
        range_max: 5
        angle_range: 6.283
        number: 16
        noise: false
obstacle:
  - shape: {name: 'polygon', vertices: [[6, 1.5], [7, 1.5], [7, 2.5], [6, 2.5]]}
    state: [0, 0, 0]
  - shape: {name: 'circle', radius: 0.4}
    state: [2, 7, 0]
  - shape: {name: 'linestring', vertices: [[0, 0], [10, 0], [10, 10], [0, 10], [0, 0]]}
    state: [0, 0, 0]
"""

#: Run in ir-sim's Python: steps/s (CPU time) over ``steps`` steps, started again at the goal.
IRSIM_SCRIPT = """\
import json, sys, time
import irsim
env = irsim.make(sys.argv[1], display=False, headless=True, log_level="ERROR")
steps = int(sys.argv[2])
for _ in range(20):
    env.step()
n = 0
t0 = time.process_time()
while n < steps:
    env.step()
    n += 1
    if env.done():
        env.reset()
print(json.dumps({"steps_per_s": n / (time.process_time() - t0),
                  "version": getattr(irsim, "__version__", "?")}))
"""


def step_rate(make_sim: Callable[[], sim.Simulation], steps: int) -> float:
    """Control steps per CPU second over ``steps`` steps of ``make_sim()``'s runs (a run that
    ends is followed by a new one); a short warm-up first (compiled code loaded, caches)."""
    s = make_sim()
    for _ in range(20):
        if s.outcome is not None:
            break
        s.advance()
    done, cpu = 0, 0.0
    while done < steps:
        s = make_sim()
        t0 = time.process_time()
        first = s.step
        while s.step - first < steps - done and s.outcome is None:
            s.advance()
        cpu += time.process_time() - t0
        if s.step == first:
            raise RuntimeError(f"{s.name}: the run ended at its start ({s.outcome} {s.reason})")
        done += s.step - first
    return done / cpu


def with_controller(world: World, name: str | None) -> Callable[[], sim.Simulation]:
    """A maker of simulations of ``world`` with the controller ``name`` (None: Circle)."""
    if name is None:
        return lambda: sim.Simulation(world, controller=Circle())
    return lambda: sim.Simulation(world, controller=control.make(name))


def room_world(cell_m: float) -> World:
    wd = room(50)
    wd["grid"]["cell_size"] = cell_m
    wd["name"] = f"bench room, 50 segments, {cell_m:g} m cells"
    return world_from_dict(wd)


def maze_world(folder: Path, controller: str) -> World | None:
    """Moving AI maze-32-32-4 deep problem 0 at 0.8 m per map cell (0.2 m grid cells), or None
    when the data set is not in ``folder``."""
    from robosim.benchmarks.movingai import problem_world, read_scen
    from robosim.world.maps import read_map

    map_path = folder / "maps" / "maze-32-32-4.map"
    scen = folder / "scen" / "maze-32-32-4-deep.scen"
    if not (map_path.is_file() and scen.is_file()):
        return None
    occ = read_map(map_path, "movingai")
    h, w = occ.shape
    wd = problem_world(map_path, read_scen(scen)[0], 0, height=h, width=w, cell_size_m=0.8,
                       controller=controller, seed=0)
    wd["limits"]["max_time"] = 1e6  # long runs: the rate, not the outcome
    return world_from_dict(wd)


def table1_rate(scenes: int | None = None) -> tuple[float, int, float]:
    """``robosim table1``'s runs (the eleven scenes as their files say: reactive, 0.8 m cells;
    the first ``scenes`` of them when given), each timed whole (``robosim.run``): (steps per
    CPU second, steps, CPU seconds)."""
    steps, cpu = 0, 0.0
    for path in list(scene_files(bundled_root() / "paper").values())[:scenes]:
        world = robosim.load_world(path)
        t0 = time.process_time()
        r = robosim.run(world)
        cpu += time.process_time() - t0
        steps += r.steps
    return steps / cpu, steps, cpu


def irsim_python_for(arg: str | None) -> tuple[str | None, str]:
    """The Python that runs ir-sim and why, or None and why not."""
    if arg:
        return arg, f"ir-sim in {arg}"
    try:
        import irsim  # noqa: F401
    except ImportError:
        return None, ("ir-sim skipped: not installed in this virtual environment "
                      "(pip install ir-sim) and no --irsim-python given")
    return sys.executable, "ir-sim in this virtual environment"


def irsim_rate(python: str, steps: int) -> tuple[float | None, str]:
    """ir-sim's steps/s (CPU time of its own process) and its version, or None and why."""
    with tempfile.TemporaryDirectory() as tmp:
        world = Path(tmp) / "world.yaml"
        script = Path(tmp) / "bench_irsim.py"
        world.write_text(IRSIM_WORLD)
        script.write_text(IRSIM_SCRIPT)
        env = {**os.environ, "MPLBACKEND": "Agg"}
        try:
            out = subprocess.run([python, str(script), str(world), str(steps)], cwd=tmp,
                                 capture_output=True, text=True, timeout=600, env=env)
        except (OSError, subprocess.TimeoutExpired) as exc:
            return None, f"ir-sim did not run: {exc}"
    if out.returncode != 0:
        last = (out.stderr.strip().splitlines() or ["?"])[-1]
        return None, f"ir-sim failed: {last}"
    res = json.loads(out.stdout.strip().splitlines()[-1])
    return float(res["steps_per_s"]), str(res["version"])


def measure(*, steps: int = 2000, repeat: int = 3, movingai: Path = MOVINGAI,
            irsim_python: str | None = None, table1_rounds: int = 1,
            table1_scenes: int | None = None) -> dict:
    """Each case's control steps per CPU second (best of ``repeat`` rounds of ``steps``), the
    table1 rate (``table1_rounds`` runs a round, of its first ``table1_scenes`` scenes when
    given) and ir-sim's when it runs, with the ratios of section 1-3 of the module's
    docstring."""
    movingai = Path(movingai)
    cases: list[tuple[str, Callable[[], sim.Simulation]]] = []
    r01 = room_world(0.1)
    for label, name in (("circle", None), ("reactive", "reactive"), ("planner", "planner")):
        cases.append((f"room 0.1 m, {label}", with_controller(r01, name)))
    r02 = room_world(0.2)
    for name in ("reactive", "planner"):
        cases.append((f"room 0.2 m, {name}", with_controller(r02, name)))
    maze = {name: maze_world(movingai, name) for name in ("reactive", "planner")}
    if maze["planner"] is not None:
        for name in ("reactive", "planner"):
            # The world's own controller (the problem's world names it).
            cases.append((f"maze 0.2 m, {name}", lambda w=maze[name]: sim.Simulation(w)))
    py, irsim_note = irsim_python_for(irsim_python)

    best: dict[str, float] = {}
    t1_best = 0.0
    t1_steps = 0
    irsim_best: float | None = None
    irsim_version = ""
    for _ in range(repeat):
        for label, make_sim in cases:
            best[label] = max(best.get(label, 0.0), step_rate(make_sim, steps))
        for _ in range(table1_rounds):
            rate, t1_steps, _cpu = table1_rate(table1_scenes)
            t1_best = max(t1_best, rate)
        if py is not None:
            rate_or_none, info = irsim_rate(py, steps)
            if rate_or_none is None:
                irsim_note, py = info, None
            else:
                irsim_best = max(irsim_best or 0.0, rate_or_none)
                irsim_version = info
    figures = {f"{label}: steps/s": r for label, r in best.items()}
    figures["table1: steps/s"] = t1_best
    ratios = {f"room 0.1 m, {c} / circle": best[f"room 0.1 m, {c}"] / best["room 0.1 m, circle"]
              for c in ("reactive", "planner")}
    for where in ("room", "maze"):
        if f"{where} 0.2 m, planner" in best:
            ratios[f"{where} 0.2 m, planner / reactive"] = (
                best[f"{where} 0.2 m, planner"] / best[f"{where} 0.2 m, reactive"])
    info: dict = {"steps": steps, "repeat": repeat, "clock": "cpu", "table1_steps": t1_steps,
                  "table1_scenes": table1_scenes or 11, "irsim": irsim_note}
    if "maze 0.2 m, planner" not in best:
        info["maze"] = f"skipped: no maze-32-32-4 in {movingai}"
    if irsim_best is not None:
        figures["ir-sim, 16-beam lidar: steps/s"] = irsim_best
        ratios["table1 / ir-sim"] = t1_best / irsim_best
        info["irsim_version"] = irsim_version
    return {"figures": figures, "ratios": ratios, "info": info}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=positive_int, default=2000,
                    help="control steps per case (2000)")
    ap.add_argument("--repeat", type=positive_int, default=3, help="rounds; the best of each (3)")
    ap.add_argument("--movingai", type=Path, default=MOVINGAI,
                    help="Moving AI data set folder (maps/, scen/)")
    ap.add_argument("--irsim-python", help="a Python with ir-sim installed (its own venv)")
    ap.add_argument("--table1-rounds", type=positive_int, default=1,
                    help="table1 runs per round (1: ~11,000 steps)")
    a = ap.parse_args(argv)
    res = measure(steps=a.steps, repeat=a.repeat, movingai=a.movingai,
                  irsim_python=a.irsim_python, table1_rounds=a.table1_rounds)
    best = {k.removesuffix(": steps/s"): v for k, v in res["figures"].items()}
    info = res["info"]

    def show(label: str, rate: float, ref: str | None = None) -> None:
        ratio = f"{rate / best[ref]:8.3f}x {ref}" if ref else ""
        print(f"  {label:<28} {rate:>9.0f} steps/s  {ratio}")

    print(f"CPU time, best of {a.repeat} rounds of {a.steps} control steps per case")
    print("1. the whole step beside sensing + fusion + physics (the Circle controller)")
    for label in ("room 0.1 m, circle", "room 0.1 m, reactive", "room 0.1 m, planner"):
        show(label, best[label], None if label.endswith("circle") else "room 0.1 m, circle")
    print("2. the planner's step beside the reactive step, 0.2 m cells")
    show("room 0.2 m, reactive", best["room 0.2 m, reactive"])
    show("room 0.2 m, planner", best["room 0.2 m, planner"], "room 0.2 m, reactive")
    if "maze" in info:
        print(f"  maze {info['maze']}")
    else:
        show("maze 0.2 m, reactive", best["maze 0.2 m, reactive"])
        show("maze 0.2 m, planner", best["maze 0.2 m, planner"], "maze 0.2 m, reactive")
    print("3. robosim table1 (11 scenes, reactive, 0.8 m cells), steps over run time")
    t1 = best["table1"]
    print(f"  {'table1':<28} {t1:>9.0f} steps/s  ({info['table1_steps']} steps a round)")
    if "irsim_version" in info:
        ir = best["ir-sim, 16-beam lidar"]
        print(f"  {'ir-sim ' + info['irsim_version'] + ', 16-beam lidar':<28} {ir:>9.0f} "
              f"steps/s  table1 / ir-sim = {t1 / ir:.2f}x  ({info['irsim']})")
    else:
        print(f"  {info['irsim']}")
    print("goals: reactive >= 0.5x circle; planner >= 0.5x reactive at 0.2 m; "
          "table1 >= 6x ir-sim")


if __name__ == "__main__":
    main()
