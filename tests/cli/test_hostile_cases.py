"""The hostile and careless inputs robosim must answer: every case of the classes that a user,
a shared lab folder or a crafted file brings (outputs over inputs, files a trace or a spec
names, counts expanded before bounded, loaded data unchecked, lenient answers), each run as
the command line runs it (in this process, ``tests._cli.robosim``) in a folder of small valid
inputs, and checked alike: a result (status 0) or one line and status 2, no traceback, no
internal error, no file left behind, no input changed.

Where a case needs what this table cannot give (a full disk, a closed stdout, a signal, the
Python API of Gymnasium), the test that covers it is named in ``ELSEWHERE`` below. Time and
memory of the large inputs are measured with ``/usr/bin/time`` (docs/limits.md), not here.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from tests._cli import robosim

SMALL = "name: s\narena: {width: 4, height: 4}\nstart: {x: 1, y: 1}\nlimits: {max_time: 1}\n"
MAI_MAP = "type octile\nheight 10\nwidth 10\nmap\n" + ("." * 10 + "\n") * 10
MAI_SCEN = "version 1\n0\tm.map\t10\t10\t1\t1\t4\t4\t4.24264069\n"
DIGITS_23 = "12345678901234567890123"

#: Cases covered by a test of their own, which this table cannot run (or runs only in part).
ELSEWHERE = {
    "--mp4 on a full disk": "tests/cli/test_outputs.py::test_mp4_on_a_full_disk_keeps_the_"
                            "earlier_file (a real tiny tmpfs)",
    "report --plot DIR through a link, a FIFO, a full disk":
        "tests/viz/test_plots.py::test_report_plot_never_writes_through_a_link_or_into_a_fifo",
    "table1 --gif-dir replacing a FIFO":
        "tests/cli/test_outputs.py::test_table1_gif_dir_with_a_fifo_inside",
    "a closed stdout": "tests/cli/test_echo.py::test_closed_stdout_refused_at_once, "
                       "tests/cli/test_outputs.py::test_full_and_closed_stdout (processes)",
    "Gymnasium: max_time_s=1e300, a dict action, True as a discrete action, "
    "render_width_px=200000": "tests/gym/test_env_bounds.py",
    "a crafted trace's walls of any shape": "tests/cli/test_fuzz.py::test_traces_with_any_"
                                            "walls_load_or_are_refused_in_one_line",
    "an output over the world by any name (links, hard links, ./)":
        "tests/cli/test_fuzz.py::test_no_output_over_the_world_by_any_name",
    "an HTML replay's names of any content": "tests/cli/test_fuzz.py::test_replay_json_holds_"
                                             "any_name_safely (and the case below)",
    "a 20 MB flat YAML list, an 11 MB or 61 MB Stage world (sizes)":
        "tests/world/test_bounds.py (the counts, at lowered limits); docs/limits.md (times)",
    "a 300,000-reading trace": "the case below at a lowered ROBOSIM_MAX_TRACE_READINGS",
    "flipped bytes anywhere in a store": "tests/experiments/test_store_bounds.py::test_any_"
                                         "damage_is_a_store_error_or_a_store",
    "--workers above the cores (capped, with a note)":
        "tests/experiments/test_engine_bounds.py",
}


@dataclass(frozen=True)
class Case:
    """One hostile input: ``argv`` run in a copy of the inputs after ``setup(folder)``, with
    ``env`` added; ``status`` expected (``None``: 0 or 2); ``needle`` in the one line of a
    refusal; ``outputs``: the files a successful run may add."""

    name: str
    argv: tuple[str, ...]
    setup: Callable[[Path], None] | None = None
    env: dict[str, str] = field(default_factory=dict)
    status: int | None = 2
    needle: str = ""
    outputs: tuple[str, ...] = ()
    unread: tuple[str, ...] = ()  #: text no message may quote (a file's content)


# --- setups -------------------------------------------------------------------------------------


def _write(name: str, text: str) -> Callable[[Path], None]:
    def setup(d: Path) -> None:
        (d / name).parent.mkdir(parents=True, exist_ok=True)
        (d / name).write_text(text)
    return setup


def _trace_with(**changes: object) -> Callable[[Path], None]:
    """t.npz with members replaced (``None``: removed), e.g. a crafted or damaged trace."""
    def setup(d: Path) -> None:
        with np.load(d / "t.npz", allow_pickle=False) as z:
            members = {k: z[k] for k in z.files}
        for key, value in changes.items():
            if value is None:
                members.pop(key, None)
            else:
                members[key] = value(members) if callable(value) else value
        np.savez_compressed(d / "t.npz", **members)
    return setup


def _trace_naming(path: str) -> Callable[[Path], None]:
    """A crafted trace: its world names a system file as its map, and it holds no walls."""
    def world(m: dict) -> np.ndarray:
        w = json.loads(str(m["world_json"]))
        w["map"] = {"file": path}
        return np.array(json.dumps(w))
    return _trace_with(world_json=world, walls_a=None, walls_b=None, walls_radius=None)


def _huge_header(d: Path) -> None:
    """t.npz whose ranges_m header declares 10**7 x 16 readings over a few bytes."""
    import zipfile

    with np.load(d / "t.npz", allow_pickle=False) as z:
        members = {k: z[k] for k in z.files}
    with zipfile.ZipFile(d / "t.npz", "w") as out:
        for name, a in members.items():
            with out.open(f"{name}.npy", "w") as f:
                if name == "ranges_m":
                    np.lib.format.write_array_header_1_0(
                        f, {"descr": "<f8", "fortran_order": False, "shape": (10**7, 16)})
                    f.write(b"\0" * 64)
                else:
                    np.lib.format.write_array(f, a)


def _store_sql(*statements: str) -> Callable[[Path], None]:
    def setup(d: Path) -> None:
        import sqlite3

        conn = sqlite3.connect(d / "store.db")
        for s in statements:
            conn.execute(s)
        conn.commit()
        conn.close()
    return setup


def _flip_store_bytes(d: Path) -> None:
    data = bytearray((d / "store.db").read_bytes())
    data[100:4096] = b"\xa5" * (4096 - 100)  # the schema's page, past the file header
    (d / "store.db").write_bytes(bytes(data))


def _ros_world(resolution: str) -> Callable[[Path], None]:
    def setup(d: Path) -> None:
        from tests.world.test_ros import room_pixels, ros_map

        ros_map(d, room_pixels(), res=float("nan") if resolution == "nan" else 0.1)
        y = d / "building.yaml"
        y.write_text(y.read_text().replace("resolution: 0.1", f"resolution: {resolution}"))
        (d / "r.yaml").write_text("name: ros\nstart: {x: 0.5, y: 0.5}\n"
                                  "map: {file: building.yaml}\n")
    return setup


def _ros_room(d: Path) -> None:
    _ros_world("0.1")(d)


def _stage(body: str) -> Callable[[Path], None]:
    def setup(d: Path) -> None:
        (d / "w.world").write_text(body)
    return setup


def _nested_includes(d: Path) -> None:
    for i in range(15):
        (d / f"f{i}.inc").write_text(f'include "f{i + 1}.inc"\n' * 10)
    (d / "f15.inc").write_text("x 1\n")
    (d / "w.world").write_text('include "f0.inc"\n' + PLAN)


def _nested_defines(d: Path) -> None:
    lines = ["define d0 model ( size [1 1 1] )"]
    lines += [f"define d{i} model ( d{i - 1} ( ) d{i - 1} ( ) )" for i in range(1, 41)]
    (d / "w.world").write_text("\n".join(lines) + "\nd40 ( )\n" + PLAN)


def _symlink_loop(d: Path) -> None:
    os.symlink("loop2.npy", d / "loop1.npy")
    os.symlink("loop1.npy", d / "loop2.npy")
    (d / "l.yaml").write_text(SMALL + "map: {file: loop1.npy, cell_size: 0.1}\n")


def _literal_pattern_name(d: Path) -> None:
    (d / "w[1].yaml").write_text(SMALL.replace("name: s", "name: bracketed"))
    (d / "w1.yaml").write_text(SMALL.replace("name: s", "name: plain"))
    (d / "lit.yaml").write_text("worlds: ['w[1].yaml']\n")


def _script_name(d: Path) -> None:
    (d / "x.yaml").write_text(SMALL.replace("name: s", "name: '<!--<script></script>'"))


PLAN = 'floorplan ( bitmap "room.png" size [4 4 1] pose [2 2 0 0] )\n' \
       'pioneer2dx ( name "r" pose [1 1 0 0] )\n'
BIG_SET = "worlds: [w.yaml]\nset: {" + ", ".join(
    f"sonar.{k}: [" + ", ".join(f"{0.01 * (j + 1):.2f}" for j in range(10)) + "]"
    for k in ("dropout", "noise_std", "noise_prop")) + ", " + ", ".join(
    f"limits.{k}: [" + ", ".join(str(j + 1) for j in range(10)) + "]"
    for k in ("max_time",)) + ", grid.cell_size: [" + ", ".join(
    f"{0.1 + 0.01 * j:.2f}" for j in range(10)) + "], start.heading: [" + ", ".join(
    str(j) for j in range(10)) + "], start.x: [" + ", ".join(
    f"{1 + 0.01 * j:.2f}" for j in range(10)) + "], start.y: [" + ", ".join(
    f"{1 + 0.01 * j:.2f}" for j in range(10)) + "], goal.x: [" + ", ".join(
    f"{3 + 0.01 * j:.2f}" for j in range(10)) + "]}\n"


CASES: list[Case] = [
    # --- an output can destroy an input ---------------------------------------------------------
    Case("run --html over the world", ("run", "w.yaml", "--html", "w.yaml"),
         needle="robosim never writes over an input"),
    Case("run --save-trace over the world", ("run", "w.yaml", "--save-trace", "w.yaml"),
         needle="robosim never writes over an input"),
    Case("run --save-grid over the map's image",
         ("run", "r.yaml", "--save-grid", "building.pgm"), setup=_ros_room,
         needle="robosim never writes over an input"),
    Case("replay --html over the trace", ("replay", "t.npz", "--html", "t.npz"),
         needle="robosim never writes over an input"),
    Case("sweep --store :memory:", ("sweep", "spec.yaml", "--store", ":memory:"),
         needle="SQLite reads it as no file"),
    Case("sweep --store over its spec", ("sweep", "spec.yaml", "--store", "spec.yaml"),
         needle="spec file"),
    Case("grid --png over the grid itself", ("grid", "g.png", "--png", "g.png"),
         setup=lambda d: shutil.copy(d / "g.npz", d / "g.png"),
         needle="robosim never writes over an input"),
    # --- a trace or a spec reads what it likes ----------------------------------------------------
    Case("a trace naming /etc/passwd as its map", ("replay", "t.npz", "--html", "r.html"),
         setup=_trace_naming("/etc/passwd"), needle="robosim never reads a file a trace names",
         unread=("root:",)),
    Case("a trace naming an image outside", ("replay", "t.npz", "--html", "r.html"),
         setup=_trace_naming("../../../../usr/share/pixmaps/debian-logo.png"),
         needle="robosim never reads a file a trace names"),
    Case("a spec's worlds outside its folder", ("sweep", "o.yaml", "--store", "n.db"),
         setup=_write("o.yaml", "worlds: [/etc/passwd]\n"),
         needle="outside the spec file's folder", unread=("root:",)),
    Case("a spec's set map.file outside", ("sweep", "o.yaml", "--store", "n.db"),
         setup=_write("o.yaml", "worlds: [w.yaml]\nset: {map.file: [/etc/passwd]}\n"),
         needle="set.map.file", unread=("root:",)),
    Case("a spec's movingai.map outside", ("sweep", "o.yaml", "--store", "n.db"),
         setup=_write("o.yaml", "movingai: {map: ../../../etc/passwd, scen: m.scen}\n"),
         needle="movingai.map", unread=("root:",)),
    Case("a spec pattern /**/*.x", ("sweep", "o.yaml", "--store", "n.db"),
         setup=_write("o.yaml", "worlds: ['/**/*.x']\n"), needle="outside"),
    Case("a spec pattern /**/*.x, allowed outside, bounded walk",
         ("sweep", "o.yaml", "--store", "n.db"), setup=_write("o.yaml", "worlds: ['/**/*.x']\n"),
         env={"ROBOSIM_ALLOW_MAP_OUTSIDE": "1", "ROBOSIM_MAX_GLOB_ENTRIES": "2000"},
         needle="ROBOSIM_MAX_GLOB_ENTRIES"),
    Case("a spec naming w[1].yaml literally", ("sweep", "lit.yaml", "--store", "n.db"),
         setup=_literal_pattern_name, status=0, outputs=("n.db",)),
    Case("a world named <!--<script> in an HTML replay", ("run", "x.yaml", "--html", "x.html"),
         setup=_script_name, status=0, outputs=("x.html",)),
    # --- counts and sizes expanded before they are bounded -------------------------------------
    Case("a 1 KB Stage world of nested includes", ("run", "w.world"), setup=_nested_includes,
         needle="ROBOSIM_MAX_STAGE_TOKENS"),
    Case("nested Stage defines", ("run", "w.world"), setup=_nested_defines,
         needle="ROBOSIM_MAX_STAGE_MODELS"),
    Case("a large Stage world (its tokens, at a lowered limit)", ("run", "w.world"),
         setup=_stage(PLAN + "block ( pose [1 2 0 0] )\n" * 300),
         env={"ROBOSIM_MAX_STAGE_TOKENS": "1000"}, needle="ROBOSIM_MAX_STAGE_TOKENS"),
    Case("a flat YAML list (at a lowered limit)", ("run", "f.yaml"),
         setup=_write("f.yaml", "name: f\nwalls: [" + ", ".join(["1"] * 5000) + "]\n"),
         env={"ROBOSIM_MAX_YAML_NODES": "1000"}, needle="refused at line"),
    Case("a sweep whose set product is 10^9 jobs", ("sweep", "big.yaml", "--store", "n.db"),
         setup=_write("big.yaml", BIG_SET), needle="ROBOSIM_MAX_JOBS"),
    Case("spec seeds: '0-99999999'", ("sweep", "s8.yaml", "--store", "n.db"),
         setup=_write("s8.yaml", "worlds: [w.yaml]\nseeds: '0-99999999'\n"),
         needle="ROBOSIM_MAX_JOBS"),
    Case("compare --seeds 0-99999999", ("compare", "w.yaml", "--seeds", "0-99999999"),
         needle="ROBOSIM_MAX_JOBS"),
    Case("compare --seeds 0-999999", ("compare", "w.yaml", "--seeds", "0-999999"),
         needle="ROBOSIM_MAX_JOBS"),
    Case("bench barn --runs 100000000", ("bench", "barn", "barn.npz", "--runs", "100000000"),
         needle="ROBOSIM_MAX_JOBS"),
    Case("--set sonar.rays=1000000000", ("run", "w.yaml", "--set", "sonar.rays=1000000000"),
         needle="ROBOSIM_MAX_RAYS"),
    Case("a Stage size of 9e7 m", ("run", "w.world"),
         setup=_stage(PLAN.replace("size [4 4 1]", "size [90000000 90000000 1]")), needle="1e+07"),
    Case("a 3 km Stage plan (its reach raster)", ("run", "w.world"),
         setup=_stage(PLAN.replace("size [4 4 1]", "size [3000 3000 1]").replace(
             "pose [2 2 0 0]", "pose [1500 1500 0 0]")), needle="ROBOSIM_MAX_GRID_CELLS"),
    Case("bench movingai --cell-size 1e-9",
         ("bench", "movingai", "m.map", "m.scen", "--cell-size", "1e-9"),
         needle="ROBOSIM_MAX_GRID_CELLS"),
    Case("an npz member whose header declares a huge shape", ("replay", "t.npz", "--html",
                                                              "r.html"),
         setup=_huge_header, needle="a damaged or crafted file"),
    Case("a trace of more readings than the limit", ("replay", "t.npz", "--html", "r.html"),
         env={"ROBOSIM_MAX_TRACE_READINGS": "3"}, needle="ROBOSIM_MAX_TRACE_READINGS"),
    # --- what is loaded is not checked ------------------------------------------------------------
    Case("a spec seed of 2^63", ("sweep", "s63.yaml", "--store", "n.db"),
         setup=_write("s63.yaml", "worlds: [w.yaml]\nseeds: [9223372036854775808]\n"),
         needle="64 bits"),
    Case("a .scen bucket of 10^29", ("bench", "movingai", "m.map", "b.scen"),
         setup=_write("b.scen", "version 1\n" + "1" + "0" * 29 +
                      "\tm.map\t10\t10\t1\t1\t4\t4\t4.24264069\n"), needle="64-bit"),
    Case("report --where seed=<23 digits>", ("report", "store.db", "--where",
                                             f"seed={DIGITS_23}"), needle="64 bits"),
    Case("a store with flipped bytes", ("report", "store.db"), setup=_flip_store_bytes,
         needle="store.db"),
    Case("a runs table without job_index", ("report", "store.db"),
         setup=_store_sql("ALTER TABLE runs DROP COLUMN job_index"), needle="job_index"),
    Case("invalid params JSON in a row report reads as a result", ("report", "store.db"),
         setup=_store_sql("UPDATE runs SET params = '{not json' WHERE rowid = 1"),
         status=0),  # an ok row's parameters are read from their own columns
    Case("invalid params JSON in a failed row", ("report", "store.db"),
         setup=_store_sql("UPDATE runs SET params = '{not json', status = 'failed' "
                          "WHERE rowid = 1"), needle="params"),
    Case("text in a measure column", ("report", "store.db"),
         setup=_store_sql("UPDATE runs SET sim_time_s = 'fast' WHERE rowid = 1"),
         needle="sim_time_s: 'fast' is not a number"),
    Case("a trace whose format is a vector", ("replay", "t.npz", "--html", "r.html"),
         setup=_trace_with(format=np.array([1, 1])), needle="format"),
    Case("a trace whose sim_time_s is a vector", ("replay", "t.npz", "--html", "r.html"),
         setup=_trace_with(sim_time_s=np.array([1.0, 2.0])), needle="sim_time_s"),
    Case("sonar_poses of (n, 16, 2)", ("replay", "t.npz", "--html", "r.html"),
         setup=_trace_with(sonar_poses=lambda m: m["sonar_poses"][..., :2]),
         needle="sonar_poses"),
    Case("ranges_m as strings", ("replay", "t.npz", "--html", "r.html"),
         setup=_trace_with(ranges_m=lambda m: m["ranges_m"].astype(str)), needle="ranges_m"),
    Case("ranges_m a scalar", ("replay", "t.npz", "--html", "r.html"),
         setup=_trace_with(ranges_m=np.array(1.0)), needle="ranges_m"),
    Case("ranges_m shorter than the poses", ("replay", "t.npz", "--html", "r.html"),
         setup=_trace_with(ranges_m=lambda m: m["ranges_m"][:-1]), needle="ranges_m"),
    Case("a ROS resolution of 1e-300", ("run", "r.yaml"), setup=_ros_world("1.0e-300"),
         needle="resolution"),
    Case("a ROS resolution of 1e-160", ("run", "r.yaml"), setup=_ros_world("1.0e-160"),
         needle="resolution"),
    Case("--cell-size 5e-324", ("run", "w.yaml", "--cell-size", "5e-324"), needle="cell"),
    Case("a loop of symbolic links as map.file", ("run", "l.yaml"), setup=_symlink_loop,
         needle="map.file"),
    # --- other lenient or unclear answers -------------------------------------------------------
    Case("--scheduler 'not an address'", ("sweep", "spec.yaml", "--store", "n.db",
                                          "--scheduler", "not an address"),
         needle="--scheduler"),
    Case("--scheduler inproc://x", ("sweep", "spec.yaml", "--store", "n.db", "--scheduler",
                                    "inproc://x"), needle="inproc"),
    Case("--scheduler ''", ("sweep", "spec.yaml", "--store", "n.db", "--scheduler", ""),
         needle="--scheduler"),
    Case("an arc wholly outside a 4 m arena", ("run", "a.yaml"),
         setup=_write("a.yaml", SMALL + "walls: [{arc: {center: [100, 100], radius: 1, "
                                        "start: 0, end: 90}}]\n"), needle="walls[0]"),
    Case("a Moving AI header height 0_8", ("bench", "movingai", "h.map", "m.scen"),
         setup=_write("h.map", MAI_MAP.replace("height 10", "height 0_8")), needle="height"),
    Case("ROBOSIM_MAX_FRAMES=1e5", ("limits",), env={"ROBOSIM_MAX_FRAMES": "1e5"}, status=0),
    Case("ROBOSIM_MAX_FRAMES=1.5", ("limits",), env={"ROBOSIM_MAX_FRAMES": "1.5"},
         needle="ROBOSIM_MAX_FRAMES"),
    Case("a 100 kB path echoed", ("run", "a" * 100_000 + ".yaml"), needle="characters"),
    Case("a 100 kB --set value echoed", ("run", "w.yaml", "--set", "name=" + "x" * 100_000),
         status=None),
    Case("a saved grid with masses that do not sum to 1", ("grid", "g.npz"),
         setup=lambda d: np.savez(d / "g.npz", **{
             **dict(np.load(d / "g.npz")), "masses": np.full(np.load(d / "g.npz")["masses"]
                                                              .shape, 0.5)}),
         needle="sum"),
]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    """Small valid inputs every case starts from: a world, its trace and saved grid, a spec
    and its store, a Moving AI map and scenario, a room image for Stage plans, two BARN
    worlds where the data set is at hand."""
    import imageio.v3 as iio

    d = tmp_path_factory.mktemp("inputs")
    (d / "w.yaml").write_text(SMALL)
    (d / "spec.yaml").write_text("worlds: [w.yaml]\nseeds: '0-1'\n")
    (d / "m.map").write_text(MAI_MAP)
    (d / "m.scen").write_text(MAI_SCEN)
    img = np.full((20, 20), 255, np.uint8)
    img[0, :] = img[-1, :] = img[:, 0] = img[:, -1] = 0
    iio.imwrite(d / "room.png", img)
    assert robosim("run", "w.yaml", "--save-trace", "t.npz", "--save-grid", "g.npz",
                   cwd=d).returncode == 0
    p = robosim("sweep", "spec.yaml", "--store", "store.db", cwd=d)
    assert p.returncode == 0, p.stderr
    data = os.environ.get("ROBOSIM_DATA") or \
        str(Path(__file__).resolve().parents[3] / "shared" / "datasets")
    src = Path(data) / "barn" / "barn_dev_250.npz"
    if src.is_file():
        z = np.load(src)
        np.savez(d / "barn.npz", grids=z["grids"][:2], world_ids=z["world_ids"][:2],
                 path_offsets=z["path_offsets"][:3], paths=z["paths"][:z["path_offsets"][2]])
    return d


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*")
            if p.is_file() and not p.is_symlink()}


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_hostile_case(case: Case, inputs: Path, tmp_path: Path) -> None:
    if case.argv[:2] == ("bench", "barn") and not (inputs / "barn.npz").is_file():
        pytest.skip("the BARN data set is not at hand")
    folder = tmp_path / "in"
    shutil.copytree(inputs, folder)
    if case.setup is not None:
        case.setup(folder)
    before = _snapshot(folder)
    env = {**os.environ, **case.env}
    p = robosim(*case.argv, cwd=folder, env=env)
    assert "Traceback" not in p.stderr and "internal error" not in p.stderr, p.stderr
    expected = (0, 2) if case.status is None else (case.status,)
    assert p.returncode in expected, (p.returncode, p.stderr)
    if p.returncode == 2:
        # argparse's own refusals come after its usage lines, as everywhere in robosim
        lines = [ln for ln in p.stderr.splitlines()
                 if ln.strip() and not ln.startswith(("usage:", " "))]
        assert len(lines) == 1 and len(lines[0]) < 1200, p.stderr
        assert case.needle in lines[0], lines[0]
    for text in case.unread:
        assert text not in p.stderr and text not in p.stdout
    after = _snapshot(folder)
    changed = [k for k, v in before.items() if after.get(k) != v]
    assert not changed, f"inputs changed: {changed}"
    added = set(after) - set(before)
    allowed = set(case.outputs) if p.returncode == 0 else set()
    stray = [a for a in added if a.split("/")[0] not in allowed]
    assert not stray, f"files left behind: {stray}"
    assert not [q for q in folder.rglob("*") if ".tmp-" in q.name]
    if case.name.startswith("a world named <!--<script>"):
        page = (folder / "x.html").read_text()
        data = page[page.index('type="application/json"'):]
        assert "<!--<script>" not in data.split("</script>")[0]
    if case.name.startswith("a spec naming w[1].yaml"):
        import sqlite3

        conn = sqlite3.connect(folder / "n.db")
        worlds = {r[0] for r in conn.execute("SELECT params FROM runs")}
        conn.close()
        assert {json.loads(w)["world"] for w in worlds} == {"w[1].yaml"}


def test_every_elsewhere_test_exists() -> None:
    """The tests ``ELSEWHERE`` points to are there (a rename would leave the pointer stale)."""
    root = Path(__file__).resolve().parents[2]
    for where in ELSEWHERE.values():
        for ref in where.replace(",", " ").split():
            if ref.startswith("tests/"):
                path, _, name = ref.partition("::")
                assert (root / path).is_file(), ref
                if name:
                    assert f"def {name}(" in (root / path).read_text(), ref
