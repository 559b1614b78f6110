"""The benchmarks' options (robosim.argtypes): a bad value gets one message naming the option and
what it expected, exit status 2 and no traceback, at parse time (no benchmark starts: nothing on
stdout)."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from robosim import argtypes as args

REPO = Path(__file__).resolve().parents[2]
PERF = REPO / "perf"


# --- the types themselves ------------------------------------------------------------------

#: (type, text, the value it reads): values each type takes.
TAKES = [
    ("positive_int", "1", 1), ("positive_int", "7", 7), ("positive_int", "2000", 2000),
    ("positive_int", " 3 ", 3),
    ("seed", "0", 0), ("seed", "1", 1), ("seed", "4294967296", 2 ** 32),
    ("positive_float", "0.1", 0.1), ("positive_float", "2", 2.0),
    ("positive_float", "1e-3", 1e-3), ("positive_float", "0.5", 0.5),
]
#: (type, text, the whole message): values each type refuses.
REFUSES = [
    ("positive_int", "0", "expected a whole number >= 1, got '0'"),
    ("positive_int", "-1", "expected a whole number >= 1, got '-1'"),
    ("positive_int", "1.5", "expected a whole number, got '1.5'"),
    ("positive_int", "nan", "expected a whole number, got 'nan'"),
    ("positive_int", "inf", "expected a whole number, got 'inf'"),
    ("positive_int", "1e3", "expected a whole number, got '1e3'"),
    ("positive_int", "", "expected a whole number, got ''"),
    ("positive_int", "three", "expected a whole number, got 'three'"),
    ("seed", "-1", "expected a seed >= 0, got '-1'"),
    ("seed", "1.5", "expected a whole number, got '1.5'"),
    ("seed", "nan", "expected a whole number, got 'nan'"),
    ("seed", "inf", "expected a whole number, got 'inf'"),
    ("seed", "x", "expected a whole number, got 'x'"),
    ("positive_float", "0", "expected a number > 0, got '0'"),
    ("positive_float", "-0.0", "expected a number > 0, got '-0.0'"),
    ("positive_float", "-1", "expected a number > 0, got '-1'"),
    ("positive_float", "nan", "expected a number > 0, got 'nan'"),
    ("positive_float", "inf", "expected a number > 0, got 'inf'"),
    ("positive_float", "-inf", "expected a number > 0, got '-inf'"),
    ("positive_float", "", "expected a number, got ''"),
    ("positive_float", "0.8m", "expected a number, got '0.8m'"),
]


@pytest.mark.parametrize(("kind", "text", "value"), TAKES)
def test_a_type_takes(kind, text, value):
    assert getattr(args, kind)(text) == value


@pytest.mark.parametrize(("kind", "text", "expected"), REFUSES)
def test_a_type_refuses(kind, text, expected):
    with pytest.raises(argparse.ArgumentTypeError) as exc:
        getattr(args, kind)(text)
    assert str(exc.value) == expected


def test_int_at_least():
    at_least_120 = args.int_at_least(120)
    assert at_least_120("120") == 120 and at_least_120("600") == 600
    with pytest.raises(argparse.ArgumentTypeError, match=r"^expected a whole number >= 120, "
                                                         r"got '119'$"):
        at_least_120("119")
    with pytest.raises(argparse.ArgumentTypeError, match="^expected a whole number, got '1.5'$"):
        at_least_120("1.5")


def test_names_from():
    parse = args.names_from(("clean", "noise"))
    assert parse("clean") == "clean" and parse("noise,clean") == "noise,clean"
    for bad, name in (("fog", "fog"), ("clean,", ""), ("clean,Noise", "Noise")):
        with pytest.raises(argparse.ArgumentTypeError, match=f"^unknown '{name}'; expected "
                                                              "comma-separated names from: "
                                                              "clean, noise$"):
            parse(bad)


def test_controllers_reads_the_registry():
    assert args.controllers("planner,reactive") == "planner,reactive"
    with pytest.raises(argparse.ArgumentTypeError, match="unknown controller 'nope'"):
        args.controllers("planner,nope")


def test_parser_exits_2_with_the_option_named(capsys):
    ap = argparse.ArgumentParser(prog="bench")
    ap.add_argument("--repeat", type=args.positive_int, default=3)
    ap.add_argument("--cell-size", type=args.positive_float)
    assert ap.parse_args([]).repeat == 3
    assert ap.parse_args(["--repeat", "2", "--cell-size", "0.2"]).cell_size == 0.2
    with pytest.raises(SystemExit) as exc:
        ap.parse_args(["--cell-size", "nan"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "argument --cell-size: expected a number > 0, got 'nan'" in err


# --- every benchmark, run as a user runs it (python -m MODULE, from the checkout) ----------

#: (module, its arguments, the option named in the message, what the message says it expected).
BAD = [
    ("perf.bench_control", ["--repeat", "0"], "--repeat", "expected a whole number >= 1, got '0'"),
    ("perf.bench_control", ["--table1-rounds", "0"], "--table1-rounds",
     "expected a whole number >= 1, got '0'"),
    ("perf.bench_sim", ["--repeat", "0"], "--repeat", "expected a whole number >= 1, got '0'"),
    ("perf.bench_fusion", ["--repeat", "0"], "--repeat", "expected a whole number >= 1, got '0'"),
    ("perf.profile_planner", ["--steps", "-3"], "--steps",
     "expected a whole number >= 1, got '-3'"),
    ("perf.bench_render", ["--repeat", "0"], "--repeat", "expected a whole number >= 1, got '0'"),
    ("perf.bench_render", ["--size", "100"], "--size", "expected a whole number >= 120, got '100'"),
    ("perf.bench_sweep", ["--repeat", "0"], "--repeat", "expected a whole number >= 1, got '0'"),
    ("perf.bench_gym", ["--steps", "1.5"], "--steps", "expected a whole number, got '1.5'"),
    ("perf.bench_maps", ["--planner-cell", "nan"], "--planner-cell",
     "expected a number > 0, got 'nan'"),
    ("perf.bench_metrics", ["--every", "0"], "--every", "expected a whole number >= 1, got '0'"),
    ("perf.bench_raycast", ["--seconds", "inf"], "--seconds",
     "expected a number > 0, got 'inf'"),
    ("perf.bench_buildings", ["--seed", "-1"], "--seed", "expected a seed >= 0, got '-1'"),
    ("perf.coldstart", ["--top", "-1"], "--top", "expected a whole number >= 0, got '-1'"),
    ("perf.fingerprint", ["--cell-size", "0"], "--cell-size",
     "expected a number > 0, got '0'"),
    ("perf.maps_experiments", ["rules", "--workers", "0"], "--workers",
     "expected a whole number >= 1, got '0'"),
    ("perf.maps_experiments", ["rules", "--cells", "0.8,nan"], "--cells",
     "expected a number > 0, got 'nan'"),
    ("perf.maps_experiments", ["rules", "--seeds", "3-1"], "--seeds",
     "expected seeds >= 0 and a range running upward"),
    ("perf.maps_experiments", ["rules", "--rules", "dsmh,nope"], "--rules",
     "unknown fusion rule 'nope'"),
    ("perf.maps_experiments", ["rules", "--scenarios", "clean,fog"], "--scenarios",
     "unknown 'fog'; expected comma-separated names from: clean, dropout"),
    ("perf.bench_buildings", ["--cases", "cave,attic"], "--cases", "unknown 'attic'"),
    ("perf.fingerprint", ["--controllers", "reactive,nope"], "--controllers",
     "unknown controller 'nope'"),
    ("perf.real_study", ["--sonar-cell", "0"], "--sonar-cell", "expected a number > 0, got '0'"),
    ("perf.real_study", ["--drift", "--seeds", "0", "-1"], "--seeds",
     "expected a seed >= 0, got '-1'"),
    ("perf.real_study", ["--drift", "--drift-cell", "nan"], "--drift-cell",
     "expected a number > 0, got 'nan'"),
    ("perf.bench_classics", ["--steps", "0"], "--steps", "expected a whole number >= 1, got '0'"),
    ("perf.classics_perception", ["--controllers", "vfh,nope"], "--controllers",
     "unknown controller 'nope'"),
    ("perf.check_classics_identical", ["--cell-size", "0"], "--cell-size",
     "expected a number > 0, got '0'"),
    ("perf.bench_laser", ["--seconds", "inf"], "--seconds", "expected a number > 0, got 'inf'"),
    ("perf.bench_localize", ["--draws", "0"], "--draws", "expected a whole number >= 1, got '0'"),
    ("perf.study_localize", ["--worlds", "stage:attic"], "--worlds",
     "stage:attic: no such case of perf.bench_buildings"),
    ("perf.bench_maps", ["--stage", "/nonexistent"], "--stage",
     "Stage's worlds are not in /nonexistent"),
    ("perf.bench_buildings", ["--stage", "/nonexistent", "--cases", "cave"], "--stage",
     "Stage's worlds are not in /nonexistent (simple.world)"),
    ("perf.mover_cost", ["--repeats", "0"], "--repeats", "expected a whole number >= 1, got '0'"),
    ("perf.mover_fingerprint", ["--max-time", "inf"], "--max-time",
     "expected a number > 0, got 'inf'"),
    ("perf", ["run", "sim", "nope"], "NAME", "unknown benchmark 'nope'; expected names from: "
     "sim, control"),
]


@pytest.mark.parametrize(("module", "argv", "option", "expected"), BAD,
                         ids=[f"{s}{' ' + ' '.join(a)}" for s, a, _, _ in BAD])
def test_benchmark_refuses_a_bad_value(module, argv, option, expected):
    p = subprocess.run([sys.executable, "-m", module, *argv], cwd=REPO,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr, p.stderr
    assert f"error: argument {option}: " in p.stderr, p.stderr
    assert expected in p.stderr, p.stderr
    assert p.stderr.count("error:") == 1, p.stderr
    assert p.stdout == ""  # refused at parse time: no benchmark started


def test_every_benchmark_has_a_bad_value_case():
    """Each module of perf/ with a command line is run above with a bad value; the suite's
    runner (perf.suite) as ``python -m perf``."""
    modules = {"perf" if p.stem == "suite" else f"perf.{p.stem}" for p in PERF.glob("*.py")
               if not p.name.startswith("_")}
    assert modules == {s for s, *_ in BAD}


def test_bench_buildings_imports_when_perf_is_on_sys_path(tmp_path):
    """perf/bench_buildings.py imports as a plain module too (perf/ put on sys.path first, from
    another folder): it imports nothing of perf's, only robosim, so a user can load its cases."""
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import bench_buildings; "
            "print(bench_buildings.positive_float('0.5'))")
    p = subprocess.run([sys.executable, "-c", code, str(PERF)], cwd=tmp_path,
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "0.5"
