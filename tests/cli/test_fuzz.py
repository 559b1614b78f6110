"""Fuzzing: random world documents and command lines. Every outcome is a
result or one line and exit status 2, never a traceback, a hang or a file left behind.

Bounded in CI: 50 examples per test (profile ``ci``, the default), 12 per subcommand for the
command lines of every subcommand (about 27 s of CPU in all). The longer run:

    HYPOTHESIS_PROFILE=long python -m pytest tests/cli/test_fuzz.py   # 2,000 each, 400 a subcommand
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests._cli import robosim, world

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

#: The profile tests/conftest.py loaded (``ci`` or ``long``).
PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci")
#: Examples per subcommand in test_every_subcommand (ten subcommands; a valid command line runs
#: for real, up to seconds): 12 in CI, 400 in the long profile, or FUZZ_CLI_EXAMPLES.
CLI_EXAMPLES = int(os.environ.get("FUZZ_CLI_EXAMPLES", "12" if PROFILE == "ci" else "400"))

# Numbers of every kind a file can hold: ordinary, huge, tiny, negative, and text that looks
# like a number.
numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-20, max_value=20),
    st.integers(min_value=-10**20, max_value=10**20),
    st.sampled_from(["1e-1", "4", "", "nan", "1.0e+400"]),
    st.booleans(), st.none(),
)
point = st.lists(numbers, min_size=0, max_size=3)
anything = st.recursive(numbers | st.text(max_size=8),
                        lambda kids: st.lists(kids, max_size=4)
                        | st.dictionaries(st.text(max_size=6), kids, max_size=4),
                        max_leaves=12)


def maybe(strategy):
    return st.one_of(strategy, anything)


wall = st.one_of(
    st.fixed_dictionaries({"points": st.lists(point, max_size=4)},
                          optional={"thickness": numbers, "closed": st.booleans()}),
    st.fixed_dictionaries({"arc": st.fixed_dictionaries(
        {"center": point, "radius": numbers, "start": numbers, "end": numbers})}),
    st.fixed_dictionaries({"circle": st.fixed_dictionaries({"center": point,
                                                            "radius": numbers})}),
    anything,
)
world_doc = st.fixed_dictionaries(
    {"name": maybe(st.just("fuzz"))},
    optional={
        "arena": maybe(st.fixed_dictionaries({"width": numbers, "height": numbers},
                                             optional={"origin": point})),
        "start": maybe(st.fixed_dictionaries({"x": numbers, "y": numbers},
                                             optional={"heading": numbers})),
        "goal": maybe(st.fixed_dictionaries({"x": numbers, "y": numbers})),
        "walls": st.lists(wall, max_size=3),
        "grid": maybe(st.fixed_dictionaries({}, optional={"cell_size": numbers,
                                                          "rule": st.text(max_size=6)})),
        "limits": maybe(st.fixed_dictionaries({}, optional={"dt": numbers,
                                                            "max_time": numbers})),
        "map": maybe(st.fixed_dictionaries({"file": st.sampled_from(["x.npy", "..", "/dev/zero",
                                                                     "../../etc/passwd"])})),
        "sonar": anything, "controller": anything, "seed": numbers,
    },
)


def _dump(doc) -> str:
    def clean(v):  # YAML cannot write NaN keys etc.: keep it a document a user could write
        if isinstance(v, float) and not math.isfinite(v):
            return str(v)
        if isinstance(v, dict):
            return {str(k): clean(x) for k, x in v.items()}
        if isinstance(v, list):
            return [clean(x) for x in v]
        return v

    return yaml.safe_dump(clean(doc))


@given(doc=world_doc)
def test_world_documents(tmp_path_factory, doc):
    """Loading any document gives a World or one RobosimError, quickly."""
    from robosim.errors import RobosimError
    from robosim.world import load_world

    folder = tmp_path_factory.mktemp("w")
    path = folder / "w.yaml"
    path.write_text(_dump(doc))
    try:
        load_world(path)
    except RobosimError as exc:
        assert "\n" not in str(exc) and len(str(exc)) < 2000


@given(text=st.text(max_size=300))
def test_yaml_text(tmp_path_factory, text):
    from robosim.errors import RobosimError
    from robosim.world import load_world

    path = tmp_path_factory.mktemp("t") / "w.yaml"
    path.write_bytes(text.encode("utf-8", "replace"))
    try:
        load_world(path)
    except RobosimError as exc:
        assert "\n" not in str(exc)


SMALL = "name: s\narena: {width: 4, height: 4}\nstart: {x: 1, y: 1}\nlimits: {max_time: 2}\n"
OPTIONS = ["--gif", "--mp4", "--png", "--every", "--fps", "--width", "--seed", "--cell-size",
           "--rule", "--controller", "--start", "--goal", "--json", "--robot", "--debug"]
VALUES = ["a.gif", "a.mp4", "a.png", "a.txt", ".", "/dev/null", "0", "1", "-1", "nan", "1e300",
          "120", "5", "0.5", "planner", "dsmh", "x", "", "2", "3", "1.0"]


@given(argv=st.lists(st.sampled_from(OPTIONS + VALUES), max_size=8))
def test_command_lines(tmp_path_factory, argv, capsys):
    """``robosim run W <random options>``: exit 0 or 2 and one message, nothing left behind."""
    from robosim import cli

    folder = tmp_path_factory.mktemp("c")
    (folder / "w.yaml").write_text(SMALL)
    here = Path.cwd()
    os.chdir(folder)
    try:
        try:
            status = cli.main(["run", "w.yaml", *[a for a in argv if a != "--debug"]])
        except SystemExit as exc:  # argparse
            status = exc.code
    finally:
        os.chdir(here)
    err = capsys.readouterr().err
    assert status in (0, 2), (argv, err)
    assert "Traceback" not in err
    assert not [p for p in folder.iterdir() if ".tmp-" in p.name]


# --- every subcommand's command lines ---------------------------------------------------------
#
# Each subcommand gets random argument lists drawn from its own options and from values of every
# kind (valid, missing, a folder, a device, out of range, not a number). Every example runs in a
# fresh folder holding small valid inputs (a world, a trace, a sweep spec, a results store, a
# two-world BARN npz, a 10 x 10 Moving AI map and scenario), so that valid command lines run
# quickly, and must end in a result (status 0; 1 for a sweep or bench with failed jobs) or one
# line with status 2, with no traceback, within ALARM_S seconds, leaving no temporary file.

ALARM_S = 60
MAI_MAP = "type octile\nheight 10\nwidth 10\nmap\n" + "." * 10 + "\n" + \
    ("." * 10 + "\n") * 8 + "." * 10 + "\n"
MAI_SCEN = "version 1\n0\tm.map\t10\t10\t1\t1\t4\t4\t4.24264069\n" \
           "0\tm.map\t10\t10\t2\t7\t5\t7\t3.00000000\n"
COMMON = ["", "x", "0", "1", "-1", "2", "0.5", "nan", "inf", "1e300", "-1e-300", "0-1", "0,1",
          ".", "/dev/null", "/dev/zero", "missing.yaml", "a.gif", "out", "dsmh", "pcr5",
          "planner", "reactive", "w.yaml", "--debug", "-h"]
SUBCOMMANDS: dict[str, tuple[list[str], list[str], list[str]]] = {
    # name: (positionals, options, values peculiar to it)
    "run": (["w.yaml", "paper/07", "missing.yaml", ".", "/dev/null"],
            ["--controller", "--rule", "--seed", "--cell-size", "--json", "--start", "--goal",
             "--robot", "--gif", "--mp4", "--png", "--every", "--layer", "--fps", "--width",
             "--set", "--metrics", "--save-grid", "--save-trace", "--html", "--html-budget-mb",
             "--bag"],
            ["a.mp4", "a.png", "g.npz", "t.json", "r.html", "betp", "limits.max_time=1",
             "grid.rule=x", "120", "bagdir"]),
    "view": (["w.yaml", "missing.yaml"],
             ["--controller", "--rule", "--seed", "--cell-size", "--json", "--set", "--layer",
              "--width"], ["masses", "120"]),
    "replay": (["t.json", "w.yaml", "missing.json", "."],
               ["--rules", "--html", "--html-budget-mb", "--bag"],
               ["dsmh,pcr5", "r.html", "1", "bagdir"]),
    "table1": ([], ["--controller", "--rule", "--seed", "--cell-size", "--json", "--worlds-dir",
                    "--gif-dir", "--every", "--layer", "--fps", "--width"],
               ["worlds", "gifs", "10", "betp"]),
    "compare": (["w.yaml", "missing.yaml", "."],
                ["--rules", "--seeds", "--controller", "--set", "--replay", "--every",
                 "--workers", "--json", "--csv", "--plot"],
                ["dsmh,pcr5", "t.json", "plots", "limits.max_time=1", "logodds"]),
    "map": (["r.log", "u8", "missing.log", ".", "w.yaml"],
            ["--format", "--rule", "--cell-size", "--set", "--metrics", "--png", "--save-grid",
             "--html", "--html-budget-mb", "--json"],
            ["carmen", "udacity8", "laser.eps=0.1", "sonar.eps=x", "g.npz", "a.png", "r.html",
             "0.2"]),
    "grid": (["g.npz", "t.json", "missing.npz", ".", "w.yaml"], ["--png", "--json"],
             ["a.png", "g.npz", "g.png"]),
    "worlds": ([], [], []),
    "limits": ([], [], []),
    "sweep": (["spec.yaml", "w.yaml", "missing.yaml", "."],
              ["--store", "--workers", "--scheduler", "--retry-failed", "--json"],
              ["new.db", "store.db", "tcp://127.0.0.1:9"]),
    "report": (["store.db", "missing.db", "w.yaml", "."],
               ["--group-by", "--where", "--csv", "--json", "--plot"],
               ["rule", "seed", "rule,seed", "seed=0", "rule == dsmh", "plots"]),
    "bench barn": (["barn.npz", "missing.npz", ".", "w.yaml"],
                   ["--worlds", "--runs", "--controller", "--cell-size", "--workers", "--json",
                    "--store", "--scheduler", "--retry-failed"],
                   ["1", "1-2", "0-99999999999", "new.db", "0.15"]),
    "bench movingai": (["m.map m.scen", "m.scen m.map", "m.map missing.scen", ". m.scen"],
                       ["--cell-size", "--limit", "--min-backtrack", "--controller", "--seed",
                        "--workers", "--json", "--store", "--scheduler", "--retry-failed"],
                       ["1", "3", "new.db"]),
}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> Path:
    """Small valid inputs for every subcommand, made once."""
    import numpy as np

    from robosim import cli

    d = tmp_path_factory.mktemp("inputs")
    (d / "w.yaml").write_text(SMALL)
    (d / "worlds").mkdir()
    (d / "worlds" / "s.yaml").write_text(SMALL)
    (d / "m.map").write_text(MAI_MAP)
    (d / "m.scen").write_text(MAI_SCEN)
    (d / "spec.yaml").write_text("worlds: [w.yaml]\nseeds: '0-1'\nrules: [dsmh, pcr5]\n")
    ranges = " ".join(["2.0"] * 180)  # a laser log of two scans, and an eight-sonar log
    (d / "r.log").write_text("".join(f"FLASER 180 {ranges} {x} 0 0 {x} 0 0 {x} h {x}\n"
                                     for x in (0.0, 0.5)))
    (d / "u8").mkdir()
    (d / "u8" / "measurement.txt").write_text("1000 900 5110 5110 5110 5110 5110 5110 900\n")
    (d / "u8" / "poses.txt").write_text("1000 0 0 0\n")
    here = Path.cwd()
    os.chdir(d)
    try:
        assert cli.main(["run", "w.yaml", "--save-trace", "t.json", "--save-grid", "g.npz"]) == 0
        assert cli.main(["sweep", "spec.yaml", "--store", "store.db"]) == 0
    finally:
        os.chdir(here)
    src = Path(__file__).resolve().parents[3] / "shared" / "datasets" / "barn" / \
        "barn_dev_250.npz"
    if src.is_file():  # two of BARN's worlds; without the data set, barn.npz is missing
        z = np.load(src)
        k = 2
        np.savez(d / "barn.npz", grids=z["grids"][:k], world_ids=z["world_ids"][:k],
                 path_offsets=z["path_offsets"][:k + 1],
                 paths=z["paths"][:z["path_offsets"][k]])
    return d


class _NoAnswer(BaseException):
    """Raised by the alarm. Not an Exception: the CLI turns every Exception into one line and
    status 2 (a TimeoutError, being an OSError, into "robosim: error: ..."), which would pass
    a hang off as an answer."""


def _alarm(signum, frame):
    raise _NoAnswer


#: Frames the live window of a valid ``view`` command line draws before it closes (it stays
#: open until its user quits).
VIEW_FRAMES = 3


@pytest.mark.parametrize("command", list(SUBCOMMANDS))
@settings(max_examples=CLI_EXAMPLES)
@given(data=st.data())
def test_every_subcommand(command, inputs, tmp_path_factory, capsys, monkeypatch, data):
    """Random argument lists for each subcommand: a result or one line and status 2, never a
    traceback, a hang (ALARM_S) or a temporary file."""
    import shutil
    import signal

    from robosim import cli

    if command == "view":
        # The same display in every run, whatever ran before in this process (test_gym.py sets
        # SDL_VIDEODRIVER=dummy when it is imported, and so does the renderer when it first
        # draws): an invisible window, closed after VIEW_FRAMES frames.
        from robosim.viz import live

        monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
        loop = live.Viewer.loop
        monkeypatch.setattr(live.Viewer, "loop", lambda self, max_frames=None, on_frame=None:
                            loop(self, max_frames=VIEW_FRAMES, on_frame=on_frame))

    positionals, options, values = SUBCOMMANDS[command]
    pos = data.draw(st.sampled_from(positionals)) if positionals else ""
    rest = data.draw(st.lists(st.sampled_from(options + values + COMMON), max_size=7))
    argv = [*command.split(), *pos.split(), *[a for a in rest if a != "--debug"]]
    folder = tmp_path_factory.mktemp("sub")
    for p in inputs.iterdir():
        (shutil.copytree if p.is_dir() else shutil.copy2)(p, folder / p.name)
    before = set(folder.rglob("*"))
    here = Path.cwd()
    os.chdir(folder)
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(ALARM_S)
    try:
        try:
            status = cli.main(argv)
        except SystemExit as exc:  # argparse, --help
            status = exc.code
        except _NoAnswer:
            pytest.fail(f"{argv}: no answer within {ALARM_S} s")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
        os.chdir(here)
    err = capsys.readouterr().err
    assert "Traceback" not in err, (argv, err)
    ok = (0, 1) if command in ("sweep", "bench barn", "bench movingai") else (0,)
    assert status in (*ok, 2), (argv, status, err)
    if status == 2:
        lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith(("usage:", " "))]
        assert len(lines) == 1, (argv, err)
    added = set(folder.rglob("*")) - before
    assert not [p for p in added if ".tmp" in p.name or p.name.endswith(("-journal", "-wal"))], \
        (argv, added)


# --- found by the fuzz -----------------------------------------------------------------------

def test_compare_of_a_world_without_a_grid_cell(tmp_path):
    """The map truth took ``grid.cell_size`` (None when the file gives none): exit 70."""
    w = world(tmp_path, SMALL)
    p = robosim("compare", str(w), "--seeds", "0", "--rules", "dsmh", "--json")
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr and "internal error" not in p.stderr


def test_report_leaves_no_wal_files(tmp_path):
    """A read-only reader of a WAL store made DB-wal and DB-shm and could not remove them."""
    world(tmp_path, SMALL)
    (tmp_path / "spec.yaml").write_text("worlds: [w.yaml]\nseeds: '0-1'\n")
    p = robosim("sweep", "spec.yaml", "--store", "s.db", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    p = robosim("report", "s.db", cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    assert sorted(q.name for q in tmp_path.iterdir()) == ["s.db", "spec.yaml", "w.yaml"]



# --- outputs, traces and specs --------------------------------------------------------------------

#: Characters that end or confuse an inline script, a JSON string or a JavaScript line.
HOSTILE = st.text(alphabet=st.sampled_from(list("<>/!-&'\"\\ sScript\u2028\u2029\x00é😀")),
                  min_size=1, max_size=40)


@given(name=HOSTILE)
def test_replay_json_holds_any_name_safely(name):
    """The replay page's inline JSON reads back as given and holds nothing an HTML parser or
    an old JavaScript engine treats specially (the browser test loads such pages)."""
    import json

    from robosim.viz.html import embed_json

    text = embed_json({"meta": {"world": name}})
    assert json.loads(text) == {"meta": {"world": name}}
    assert not set(text) & set("<>&\u2028\u2029")


@given(names=st.lists(st.sampled_from(["a", "b", "x.yaml", "y.txt", ".h", "c1.yaml"]),
                      min_size=1, max_size=4),
       pattern=st.lists(st.sampled_from(["*", "**", "?", "a", "b", "*.yaml", "[ab]", ".h*",
                                         "c?.yaml", "x.yaml"]), min_size=1, max_size=4))
def test_spec_patterns_match_what_glob_matches(tmp_path_factory, names, pattern):
    """A spec's bounded pattern walk finds exactly what Python's glob finds in a tree."""
    import glob

    from robosim.experiments.spec import _pattern_files

    root = tmp_path_factory.mktemp("g")
    for depth in range(len(names)):
        folder = root.joinpath(*names[:depth])
        if any(p.is_file() for p in [folder, *folder.parents] if p != root and p.exists()):
            break
        folder.mkdir(parents=True, exist_ok=True)
        leaf = folder / names[depth]
        if not leaf.exists():
            leaf.write_text("")
    pat = "/".join(pattern)
    if not glob.has_magic(pat):
        pat += "/*"
    want = sorted(p for p in glob.glob(str(root / pat), recursive=True) if os.path.isfile(p))
    got = [str(p) for p in _pattern_files(pat, root, "s.yaml", "worlds[0]")]
    assert got == want


shapes = st.lists(st.integers(min_value=0, max_value=4), min_size=0, max_size=3).map(tuple)
wall_arrays = st.fixed_dictionaries({}, optional={
    k: st.one_of(st.builds(lambda s: np.full(s, 1.0), shapes),
                 st.builds(lambda s: np.full(s, np.nan), shapes),
                 st.builds(lambda s: np.zeros(s, np.float32), shapes),
                 st.just(np.array("text")), st.just(np.array([1, 2]))) for k in
    ("walls_a", "walls_b", "walls_radius")})


@given(walls=wall_arrays, map_file=st.booleans())
def test_traces_with_any_walls_load_or_are_refused_in_one_line(trace_file, tmp_path_factory,
                                                               walls, map_file):
    """A trace's wall keys replaced by arrays of any shape and type: it loads (its walls then
    match its digest) or is refused with one line naming the file; nothing it names is read."""
    import json

    from robosim.errors import UsageError
    from robosim.sim.trace import Trace

    with np.load(trace_file, allow_pickle=False) as z:
        members = {k: z[k] for k in z.files if not k.startswith("walls_") or k == "walls_digest"}
    if map_file:
        w = json.loads(str(members["world_json"]))
        w["map"] = {"file": "/nonexistent/named-by-the-trace.pgm"}
        members["world_json"] = np.array(json.dumps(w))
    members.update(walls)
    out = tmp_path_factory.mktemp("tr") / "t.npz"
    np.savez_compressed(out, **members)
    try:
        trace = Trace.load(out)
    except UsageError as exc:
        assert str(exc).startswith(str(out)) and "\n" not in str(exc)
        assert "named-by-the-trace" not in str(exc)
        return
    trace.to_world()  # self-contained: builds without any file


@pytest.fixture(scope="module")
def trace_file(tmp_path_factory):
    folder = tmp_path_factory.mktemp("trace")
    (folder / "w.yaml").write_text(SMALL)
    assert robosim("run", "w.yaml", "--save-trace", "t.npz", cwd=folder).returncode == 0
    return folder / "t.npz"


@settings(max_examples=12 if PROFILE == "ci" else 200)
@given(option=st.sampled_from(["--html", "--save-trace", "--save-grid", "--png"]),
       name=st.sampled_from(["w.yaml", "./w.yaml", "link.yaml", "hard.yaml", "sub/../w.yaml"]))
def test_no_output_over_the_world_by_any_name(tmp_path_factory, option, name):
    folder = tmp_path_factory.mktemp("o")
    (folder / "sub").mkdir()
    w = folder / "w.yaml"
    w.write_text(SMALL)
    (folder / "link.yaml").symlink_to(w)
    os.link(w, folder / "hard.yaml")
    p = robosim("run", "w.yaml", option, name, cwd=folder)
    assert p.returncode == 2 and "Traceback" not in p.stderr
    assert w.read_text() == SMALL
    assert sorted(x.name for x in folder.iterdir()) == ["hard.yaml", "link.yaml", "sub",
                                                        "w.yaml"]
