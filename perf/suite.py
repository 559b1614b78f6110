"""The benchmark suite's runner: run every benchmark of ``perf/`` (or some), keep one JSON file per
run, and put two runs side by side.

    python -m perf list
    python -m perf run [NAMES ...] [--smoke] [--out DIR] [--datasets DIR]
                       [--irsim-python PYTHON]
    python -m perf compare A.json B.json

A run's file (``perf/results/YYYYmmddTHHMMSS-COMMIT.json`` unless ``--out`` says otherwise)
holds the commit and whether the work tree had changes, the machine (cores, CPU model, Python,
numpy and numba versions), the load average before and after the run and each benchmark, the
command line, and each benchmark's ``figures`` (rates, times: with their units in their names)
and ``ratios`` (to a baseline measured in the same run: the figures to compare across
machines and busy hours), with its ``info`` (sizes, outcomes, what it skipped and why).

Every benchmark reports ratios to a baseline it measures itself, in the same process, so a
comparison of two runs reads the ratios first; the absolute figures move with the machine's
load, which the file records beside them. ``--smoke`` runs each with tiny sizes: that it runs,
not how fast (its figures mean nothing).
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import json
import math
import os
import platform
import subprocess
import sys
import time
import traceback
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
#: The data sets (Stage's worlds, Moving AI's maps) beside the checkout, as the benchmarks
#: look for them by default.
DATASETS = REPO.parent / "shared" / "datasets"
RESULTS = Path(__file__).resolve().parent / "results"
#: The format of a run's file; a reader refuses another.
FORMAT = 1
#: name: the module measuring it (a ``measure(**options) -> dict`` and a ``SMOKE`` dict).
BENCHMARKS: dict[str, str] = {
    "sim": "perf.bench_sim",
    "control": "perf.bench_control",
    "fusion": "perf.bench_fusion",
    "raycast": "perf.bench_raycast",
    "render": "perf.bench_render",
    "gym": "perf.bench_gym",
    "maps": "perf.bench_maps",
    "metrics": "perf.bench_metrics",
    "sweep": "perf.bench_sweep",
    "buildings": "perf.bench_buildings",
    "profile_planner": "perf.profile_planner",
    "laser": "perf.bench_laser",
    "localize": "perf.bench_localize",
    "classics": "perf.bench_classics",
}
#: name: what it measures, against what (``python -m perf list``).
SUMMARIES: dict[str, str] = {
    "sim": "control steps/s: sonar ring, grid and physics; vs the physics alone",
    "control": "the step with each controller, table1, ir-sim; vs a controller of no cost",
    "fusion": "whole-grid fusion per rule, M cells/s; vs np.copyto; one ring's update",
    "raycast": "rays/s at 50 and 2000 capsules, brute force and indexed; ring reads/s",
    "render": "frames drawn/s, GIF and MP4 recording; vs np.copy of the frames",
    "gym": "robosim/Sonar-v0 env steps/s, wrapped and vectorised; vs Simulation.advance",
    "maps": "Stage's hospital: load time, steps/s vs the 16 x 16 m cave (needs Stage)",
    "metrics": "runs with the map metrics every 10 steps; vs plain runs (CPU time)",
    "sweep": "a sweep's jobs/s: store, local pools, Dask; vs the plain in-process loop",
    "buildings": "a controller through Stage's floor plans; path vs the shortest (needs Stage)",
    "profile_planner": "CPU us per part of the planner's step; vs the reactive step",
    "laser": "the laser's scan and update_scan per step; vs the ring's sense and update",
    "localize": "the sonar pose correction on Stage's odometry drift, offline; vs the step",
    "classics": "CPU us per call of vfh, dwa, bug2; vs the reactive controller's call",
}


class SuiteError(Exception):
    """Bad input to the suite (a name, a file): one line for the user, exit status 2."""


def _git(*args: str) -> str | None:
    try:
        p = subprocess.run(["git", "-C", str(REPO), *args], capture_output=True, text=True,
                           timeout=30)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return p.stdout.strip() if p.returncode == 0 else None


def source_state() -> dict[str, Any]:
    """The checkout's commit (None outside git) and whether its tracked files differ from it
    (untracked files, such as ``perf/results/``, do not count)."""
    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def cpu_model() -> str:
    """The CPU's model name (Linux's /proc/cpuinfo), else what :mod:`platform` says."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> dict[str, Any]:
    """The cores, CPU model, OS, and the Python, numpy and numba versions."""
    import numba
    import numpy

    return {"cpu_count": os.cpu_count(), "cpu_model": cpu_model(), "platform": platform.platform(),
            "python": platform.python_version(), "numpy": numpy.__version__,
            "numba": numba.__version__}


def load_average() -> list[float] | None:
    """The 1, 5 and 15 minute load averages (None where the OS has none)."""
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def check_names(names: list[str]) -> list[str]:
    """``names`` (every benchmark when empty), each known, in the suite's order."""
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        raise SuiteError(f"unknown benchmark {unknown[0]!r}; expected names from: "
                         f"{', '.join(BENCHMARKS)}")
    return [n for n in BENCHMARKS if n in names] if names else list(BENCHMARKS)


def benchmark_name(text: str) -> str:
    """``type=`` for a benchmark's name: the name, else :class:`argparse.ArgumentTypeError`."""
    try:
        check_names([text])
    except SuiteError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _finite_numbers(what: str, values: object) -> dict[str, float]:
    if not isinstance(values, dict):
        raise TypeError(f"{what} is not a dict")
    out = {}
    for key, v in values.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{what}[{key!r}] is not a finite number: {v!r}")
        out[str(key)] = float(v)
    return out


def _children_cpu_s() -> float:
    """CPU seconds of this process's ended child processes (worker pools, Dask), where the
    OS counts them (0 elsewhere)."""
    try:
        import resource
    except ImportError:
        return 0.0
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def data_options(datasets: Path) -> dict[str, dict[str, Any]]:
    """Each benchmark's options pointing at the data sets in ``datasets`` (``stage/worlds``,
    ``movingai``)."""
    stage, movingai = datasets / "stage" / "worlds", datasets / "movingai"
    return {"control": {"movingai": movingai}, "profile_planner": {"movingai": movingai},
            "maps": {"stage": stage}, "buildings": {"stage": stage}}


def run_one(name: str, *, smoke: bool, options: dict[str, Any] | None = None) -> dict[str, Any]:
    """Benchmark ``name`` (its ``SMOKE`` sizes with ``smoke``), with the wall time and the
    load average around it; an exception becomes ``error`` (the run goes on)."""
    mod = importlib.import_module(BENCHMARKS[name])
    kwargs = {**(mod.SMOKE if smoke else {}), **(options or {})}
    entry: dict[str, Any] = {"module": BENCHMARKS[name],
                             "options": json.loads(json.dumps(kwargs, default=str)),
                             "load_before": load_average()}
    t0, c0, k0 = time.perf_counter(), time.process_time(), _children_cpu_s()
    try:
        res = mod.measure(**kwargs)
        entry["figures"] = _finite_numbers("figures", res.get("figures", {}))
        entry["ratios"] = _finite_numbers("ratios", res.get("ratios", {}))
        entry["info"] = res.get("info", {})
    except Exception as exc:  # noqa: BLE001  (one benchmark failing must not lose the others)
        entry["error"] = f"{type(exc).__name__}: {exc}"
        # A benchmark that fails is a bug to fix: where it failed, on stderr.
        traceback.print_exc(file=sys.stderr)
    entry["wall_s"] = round(time.perf_counter() - t0, 3)
    entry["cpu_s"] = round(time.process_time() - c0, 3)
    entry["children_cpu_s"] = round(_children_cpu_s() - k0, 3)
    entry["load_after"] = load_average()
    return entry


def run_suite(names: list[str], *, smoke: bool = False, command: list[str] | None = None,
              options: dict[str, dict[str, Any]] | None = None,
              progress: bool = True) -> dict[str, Any]:
    """A run of the benchmarks ``names`` (all when empty): the record written to its file.
    ``options``: per benchmark, keyword options for its ``measure`` beyond the defaults."""
    names = check_names(names)
    record: dict[str, Any] = {
        "format": FORMAT, "smoke": smoke,
        "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        **source_state(), "machine": machine(),
        "command": command if command is not None else [sys.executable, *sys.argv],
        "load_before": load_average(), "benchmarks": {}}
    for name in names:
        if progress:
            print(f"{name} ...", file=sys.stderr, flush=True)
        entry = run_one(name, smoke=smoke, options=(options or {}).get(name))
        record["benchmarks"][name] = entry
        if progress:
            state = entry.get("error") or f"{len(entry['figures'])} figures, " \
                                          f"{len(entry['ratios'])} ratios"
            print(f"{name}: {state} ({entry['wall_s']:.1f} s)", file=sys.stderr, flush=True)
    record["load_after"] = load_average()
    record["finished"] = datetime.datetime.now(datetime.timezone.utc).isoformat(
        timespec="seconds")
    return record


def result_path(record: dict[str, Any], folder: Path) -> Path:
    """Where ``record`` is kept: ``folder/<start, UTC>-<commit>[-dirty][-smoke].json``."""
    stamp = datetime.datetime.fromisoformat(record["started"]).strftime("%Y%m%dT%H%M%S")
    tail = (record["commit"] or "nogit")[:9] + ("-dirty" if record["dirty"] else "") + (
        "-smoke" if record["smoke"] else "")
    path = folder / f"{stamp}-{tail}.json"
    k = 2
    while path.exists():  # two runs in one second
        path = folder / f"{stamp}-{tail}-{k}.json"
        k += 1
    return path


def load_result(path: Path) -> dict[str, Any]:
    """A run's record from ``path``; :class:`SuiteError` if it is not one."""
    try:
        record = json.loads(Path(path).read_text())
    except OSError as exc:
        raise SuiteError(f"cannot read {path}: {exc.strerror or exc}") from None
    except ValueError as exc:
        raise SuiteError(f"{path} is not JSON: {exc}") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT or not isinstance(
            record.get("benchmarks"), dict):
        raise SuiteError(f"{path} is not a perf suite result (format {FORMAT})")
    return record


def _num(v: float | None) -> str:
    if v is None:
        return "-"
    return f"{v:.4g}" if abs(v) < 1e3 else f"{v:,.0f}"  # 4 digits, no exponent above 1000


def compare(a: dict[str, Any], b: dict[str, Any]) -> list[str]:
    """The lines of a table of every figure and ratio of the runs ``a`` and ``b`` side by side,
    benchmark by benchmark, ratios first, with the change from ``a`` to ``b`` in percent."""
    def head(r: dict[str, Any]) -> str:
        load = r.get("load_before") or ["?"]
        return (f"{(r.get('commit') or 'nogit')[:9]}{'+' if r.get('dirty') else ''} "
                f"{r.get('started', '?')}, {r.get('machine', {}).get('cpu_count')} cores, load "
                f"{load[0]}{', smoke' if r.get('smoke') else ''}")

    lines = [f"A: {head(a)}", f"B: {head(b)}"]
    names = list(a["benchmarks"]) + [n for n in b["benchmarks"] if n not in a["benchmarks"]]
    for name in names:
        ea, eb = a["benchmarks"].get(name, {}), b["benchmarks"].get(name, {})
        lines.append("")
        lines.append(f"== {name}")
        for side, e in (("A", ea), ("B", eb)):
            if not e:
                lines.append(f"  ({side}: not run)")
            elif "error" in e:
                lines.append(f"  ({side}: failed: {e['error']})")
        for kind in ("ratios", "figures"):
            da, db = ea.get(kind, {}), eb.get(kind, {})
            keys = list(da) + [k for k in db if k not in da]
            if not keys:
                continue
            width = max(40, *(len(k) for k in keys))
            lines.append(f"  {kind:<{width}} {'A':>12} {'B':>12} {'change':>8}")
            for k in keys:
                va, vb = da.get(k), db.get(k)
                change = (f"{vb / va - 1:+8.1%}" if va is not None and vb is not None and va
                          else f"{'-':>8}")
                lines.append(f"  {k:<{width}} {_num(va):>12} {_num(vb):>12} {change}")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m perf", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="name every benchmark and what it measures")
    run_p = sub.add_parser("run", help="run the benchmarks (all, or those named)")
    run_p.add_argument("names", nargs="*", metavar="NAME", type=benchmark_name,
                       help="benchmarks (default: all)")
    run_p.add_argument("--smoke", action="store_true",
                       help="tiny sizes: that each runs, not how fast")
    run_p.add_argument("--out", type=Path, default=RESULTS,
                       help="the folder for the run's JSON file (default perf/results)")
    run_p.add_argument("--datasets", type=Path, metavar="DIR",
                       help="the data sets' folder (stage/worlds, movingai; default "
                            "../shared/datasets beside the checkout)")
    run_p.add_argument("--irsim-python", metavar="PYTHON",
                       help="a Python with ir-sim installed, for the control benchmark")
    cmp_p = sub.add_parser("compare", help="two runs' figures and ratios side by side")
    cmp_p.add_argument("a", type=Path, metavar="A.json")
    cmp_p.add_argument("b", type=Path, metavar="B.json")
    args = ap.parse_args(argv)
    try:
        if args.command == "list":
            for name in BENCHMARKS:
                print(f"{name:<16} {SUMMARIES[name]}")
            return 0
        if args.command == "compare":
            print("\n".join(compare(load_result(args.a), load_result(args.b))))
            return 0
        names = check_names(args.names)
        args.out.mkdir(parents=True, exist_ok=True)
        if not os.access(args.out, os.W_OK):  # found now, not after a long run
            raise SuiteError(f"cannot write in {args.out}")
        options = data_options(args.datasets) if args.datasets else {}
        if args.irsim_python:
            options.setdefault("control", {})["irsim_python"] = args.irsim_python
        record = run_suite(names, smoke=args.smoke, options=options,
                           command=[sys.executable, "-m", "perf",
                                    *(sys.argv[1:] if argv is None else argv)])
    except SuiteError as exc:
        ap.exit(2, f"{ap.prog}: error: {exc}\n")
    except OSError as exc:
        ap.exit(2, f"{ap.prog}: error: {exc}\n")
    path = result_path(record, args.out)
    path.write_text(json.dumps(record, indent=1, default=str) + "\n")  # str: a Path in info
    print(path)
    failed = [n for n, e in record["benchmarks"].items() if "error" in e]
    if failed:
        print(f"failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0
