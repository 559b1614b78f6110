"""The benchmark suite (perf/): every benchmark's smoke run through the runner, in one process
(``python -m perf run --smoke``), its JSON file, and ``python -m perf compare`` of two files.
The smoke sizes are tiny: this checks that each benchmark runs and reports, not how fast."""

from __future__ import annotations

import copy
import json
import math
import platform
import subprocess
import sys
from pathlib import Path

import numba
import numpy
import pytest

REPO = Path(__file__).resolve().parents[2]
#: Every benchmark the suite runs (perf.suite.BENCHMARKS), in its order.
NAMES = ["sim", "control", "fusion", "raycast", "render", "gym", "maps", "metrics", "sweep",
         "buildings", "profile_planner", "laser", "localize", "classics"]


def perf(*argv: str, timeout: float = 60) -> subprocess.CompletedProcess:
    """``python -m perf ARGV...`` from the checkout (where ``perf`` imports)."""
    return subprocess.run([sys.executable, "-m", "perf", *argv], cwd=REPO, capture_output=True,
                          text=True, timeout=timeout)


def _is_load(v) -> bool:
    return isinstance(v, list) and len(v) == 3 and all(isinstance(x, float) and x >= 0
                                                       for x in v)


def test_smoke_run_of_every_benchmark_and_its_comparison(tmp_path):
    """One smoke run of every benchmark (one test, so that one process runs it under
    pytest-xdist too): its file, then ``compare`` of it with an altered copy."""
    out = tmp_path / "results"
    p = perf("run", "--smoke", "--out", str(out), timeout=600)
    assert p.returncode == 0, p.stderr
    files = list(out.glob("*.json"))
    assert [str(f) for f in files] == [p.stdout.strip()]
    path, rec = files[0], json.loads(files[0].read_text())
    _check_the_run(path, rec)
    _check_the_benchmarks(rec)
    _check_compare(path, rec, tmp_path)


def _check_the_run(path: Path, rec: dict) -> None:
    """The file says where, when and what ran."""
    assert rec["format"] == 1 and rec["smoke"] is True
    assert path.name.endswith("-smoke.json")
    commit = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    if commit:  # a git checkout
        assert rec["commit"] == commit and isinstance(rec["dirty"], bool)
        assert path.name.split("-")[1] == commit[:9]
    m = rec["machine"]
    assert m["python"] == platform.python_version()
    assert m["numpy"] == numpy.__version__ and m["numba"] == numba.__version__
    assert isinstance(m["cpu_count"], int) and m["cpu_count"] >= 1 and m["cpu_model"]
    assert _is_load(rec["load_before"]) and _is_load(rec["load_after"])
    assert rec["command"][1:] == ["-m", "perf", "run", "--smoke", "--out", str(path.parent)]
    assert rec["started"] <= rec["finished"]


def _check_the_benchmarks(rec: dict) -> None:
    """Every benchmark ran without error and reported finite figures and ratios."""
    assert list(rec["benchmarks"]) == NAMES
    for name, e in rec["benchmarks"].items():
        assert "error" not in e, (name, e.get("error"))
        assert e["module"].startswith("perf.")
        assert _is_load(e["load_before"]) and _is_load(e["load_after"]), name
        assert e["wall_s"] >= 0 and e["cpu_s"] >= 0, name
        for kind in ("figures", "ratios"):
            assert all(isinstance(v, float) and math.isfinite(v)
                       for v in e[kind].values()), (name, kind)
        if "skipped" in e["info"]:  # a data set not on this machine
            assert name in ("maps", "buildings") and not e["figures"], name
            continue
        assert e["figures"], name
        if name != "buildings":  # its ratios need a run that reaches the goal
            assert e["ratios"], name
            assert all(v > 0 for v in e["ratios"].values()), name


def _check_compare(path: Path, rec: dict, tmp_path: Path) -> None:
    """``compare`` of the run with a copy in which one ratio doubled and a benchmark is gone."""
    other = copy.deepcopy(rec)
    key = next(iter(other["benchmarks"]["sim"]["ratios"]))
    other["benchmarks"]["sim"]["ratios"][key] *= 2
    del other["benchmarks"]["fusion"]
    b = tmp_path / "b.json"
    b.write_text(json.dumps(other))
    p = perf("compare", str(path), str(b))
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    assert lines[0].startswith("A: ") and lines[1].startswith("B: ")
    for name in NAMES:
        assert f"== {name}" in lines
    row = next(line for line in lines if line.strip().startswith(key))
    assert row.split()[-1] == "+100.0%"
    sim = lines[lines.index("== sim"):lines.index("== control")]
    rows = [line for line in sim if line.endswith("%")]
    assert len(rows) == len(rec["benchmarks"]["sim"]["ratios"]) + len(
        rec["benchmarks"]["sim"]["figures"])
    assert sum(r.endswith("+0.0%") for r in rows) == len(rows) - 1
    fusion = lines[lines.index("== fusion"):lines.index("== raycast")]
    assert "  (B: not run)" in fusion


@pytest.mark.parametrize("what", ["missing", "not json", "not a result"])
def test_compare_refuses_what_is_not_a_result(tmp_path, what):
    good = tmp_path / "good.json"
    good.write_text(json.dumps({"format": 1, "machine": {}, "benchmarks": {}}))
    assert perf("compare", str(good), str(good)).returncode == 0
    bad = tmp_path / "bad.json"
    if what == "not json":
        bad.write_text("{")
    elif what == "not a result":
        bad.write_text(json.dumps([{"rule": "dsmh"}]))  # a maps_experiments cache file
    p = perf("compare", str(good), str(bad))
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and p.stdout == ""
    assert p.stderr.count("\n") == 1 and str(bad) in p.stderr, p.stderr


def test_list_names_every_benchmark():
    p = perf("list")
    assert p.returncode == 0, p.stderr
    assert [line.split()[0] for line in p.stdout.splitlines()] == NAMES


# --- the public names the benchmarks read -----------------------------------------------------

def test_a_worlds_placed_map_and_its_raster(tmp_path):
    """World.placed_map and reach.blocked_raster (bench_buildings, bench_maps): a 3 x 2 m room
    of 0.1 m pixels, walls one pixel thick round it, a post of 2 x 2 pixels inside."""
    from PIL import Image

    from robosim.world import world_from_dict
    from robosim.world.reach import blocked_raster, closed_raster

    img = numpy.full((20, 30), 254, numpy.uint8)
    img[0, :] = img[-1, :] = img[:, 0] = img[:, -1] = 0
    img[4:6, 10:12] = 0  # the post: x 1.0-1.2 m, y 1.4-1.6 m (row 0 at the top)
    Image.fromarray(img).save(tmp_path / "room.pgm")
    (tmp_path / "room.yaml").write_text(
        "image: room.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    world = world_from_dict({"name": "x", "start": {"x": 2.0, "y": 0.5},
                             "map": {"file": "room.yaml"}}, base_dir=tmp_path)
    placed = world.placed_map
    assert placed.blocked_at(1.1, 1.5) and not placed.blocked_at(2.0, 1.0)
    raster = blocked_raster(placed, step_m=0.1)
    assert raster.shape == (20, 30)
    numpy.testing.assert_array_equal(raster, img == 0)
    assert raster.sum() < closed_raster(placed, step_m=0.1).sum()  # not grown by the robot
    assert blocked_raster(placed, step_m=0.2).shape == (10, 15)
    assert world_from_dict({"name": "y", "arena": {"width": 3.0, "height": 2.0},
                            "start": {"x": 1.0, "y": 1.0}}).placed_map is None


def test_the_planners_profiled_parts_exist():
    """robosim.sim.profiling names real functions (perf.profile_planner wraps them)."""
    from robosim.sim import profiling

    for owner, name, label in profiling.PARTS + profiling.KERNELS:
        assert callable(getattr(owner, name)), label
    labels = [label for *_, label in profiling.PARTS]
    assert labels[0] == profiling.WHOLE_STEP and profiling.UPKEEP in labels
    assert {label for *_, label in profiling.KERNELS} == {profiling.FIELD_KERNELS,
                                                          profiling.STEER_KERNELS}
