"""Counts an input controls, bounded before they are expanded: a YAML document's values counted
while it is read, a Stage world's tokens over its include graph and its models over its defines,
computed arithmetically and checked against their limits (``robosim.limits``)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from robosim.errors import WorldError
from robosim.world.loading import parse_yaml
from robosim.world.stage import _Tokenizer, parse_stage

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

FAST = settings(max_examples=40, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


# --- YAML values counted while reading ----------------------------------------------------------


@pytest.fixture(params=["libyaml", "python"])
def reader(request, monkeypatch) -> str:
    """Both YAML readers: libyaml's events counted before composing, and the pure-Python
    reader alone (as where PyYAML is built without libyaml), bounded while composing."""
    import yaml

    if request.param == "libyaml" and not yaml.__with_libyaml__:
        pytest.skip("PyYAML without libyaml here")
    if request.param == "python":
        monkeypatch.setattr(yaml, "__with_libyaml__", False)
    return request.param


def test_flat_list_refused_while_read(monkeypatch, reader):
    """A flat list over the limit is refused by the count of values as they are read (the
    message names the line reached), not by the expansion check after composing."""
    monkeypatch.setenv("ROBOSIM_MAX_YAML_NODES", "1000")
    text = "walls:\n" + "- 1\n" * 5000
    with pytest.raises(WorldError, match=r"holds more than 1,000 values \(refused at line "
                                         r"999\).*ROBOSIM_MAX_YAML_NODES"):
        parse_yaml(text, "w.yaml")


def test_pure_python_reader_stops_composing_at_the_limit(monkeypatch):
    """Without libyaml, a flat list of 200,000 items is composed only up to the limit: the
    composer is asked for at most limit + 1 nodes, not 200,000."""
    import yaml

    from robosim.world import loading

    monkeypatch.setattr(yaml, "__with_libyaml__", False)
    monkeypatch.setenv("ROBOSIM_MAX_YAML_NODES", "1000")
    calls = []
    compose = loading._Loader.compose_node

    def counted(self, parent, index):
        calls.append(1)
        return compose(self, parent, index)

    monkeypatch.setattr(loading._Loader, "compose_node", counted)
    with pytest.raises(WorldError, match="holds more than 1,000 values"):
        parse_yaml("walls: [" + ", ".join(["1"] * 200_000) + "]\n", "w.yaml")
    assert len(calls) == 1001


def test_deep_nesting_refused_while_composing(monkeypatch, reader):
    """100,000 levels of nesting: refused at the depth limit, not by a RecursionError."""
    with pytest.raises(WorldError, match="nests deeper than 64 levels.*ROBOSIM_MAX_YAML_DEPTH"):
        parse_yaml("a: " + "[" * 100_000 + "]" * 100_000 + "\n", "w.yaml")


def test_values_at_the_limit_are_read(monkeypatch, reader):
    """The mapping, the key, the list and its items: 3 + n values; exactly at the limit reads."""
    monkeypatch.setenv("ROBOSIM_MAX_YAML_NODES", "103")
    assert parse_yaml("walls:\n" + "- 1\n" * 100, "w.yaml") == {"walls": [1] * 100}
    monkeypatch.setenv("ROBOSIM_MAX_YAML_NODES", "102")
    with pytest.raises(WorldError, match="holds more than 102 values"):
        parse_yaml("walls:\n" + "- 1\n" * 100, "w.yaml")


# --- Stage: tokens over the include graph -------------------------------------------------------

PLAN = 'floorplan ( bitmap "b.png" size [10 10 1] )\n'


@st.composite
def include_graphs(draw):
    """Files f0..fn-1: file i holds some number tokens and includes later files (a DAG),
    each some number of times; f0 is the world."""
    n = draw(st.integers(1, 5))
    own = [draw(st.integers(0, 6)) for _ in range(n)]
    inc = [[draw(st.integers(0, 3)) for _ in range(i + 1, n)] for i in range(n)]
    return own, inc


def _write_graph(folder: Path, own: list[int], inc: list[list[int]]) -> Path:
    n = len(own)
    for i in range(n):
        lines = ["x [" + " 1" * own[i] + " ]"] if own[i] else []
        for j, times in zip(range(i + 1, n), inc[i], strict=True):
            lines += [f'include "f{j}.inc"'] * times
        name = "w.world" if i == 0 else f"f{i}.inc"
        (folder / name).write_text("\n".join(lines) + "\n")
    return folder / "w.world"


@given(graph=include_graphs())
@FAST
def test_stage_token_estimate_matches_the_splice(tmp_path_factory, graph):
    """The estimate computed on the include graph equals the tokens the tokenizer splices in,
    plus two for every ``include "FILE"`` it expanded: counted without expanding anything."""
    own, inc = graph
    main = _write_graph(tmp_path_factory.mktemp("g"), own, inc)
    n = len(own)
    tokens, includes = [0] * n, [0] * n  # per file, everything it splices in
    for i in reversed(range(n)):
        tokens[i] = (own[i] + 3 if own[i] else 0) + sum(
            t * tokens[j] for j, t in zip(range(i + 1, n), inc[i], strict=True))
        includes[i] = sum(t * (1 + includes[j]) for j, t in zip(range(i + 1, n), inc[i],
                                                                  strict=True))
    tz = _Tokenizer(main)
    assert len(tz.tokens(main)) == tokens[0]
    assert _Tokenizer(main).check_size() == tokens[0] + 2 * includes[0]


def test_nested_includes_refused_at_once(tmp_path):
    """Fifteen files each including the next ten times: 10**15 tokens, under 1 KB of files,
    refused before one token is built."""
    for i in range(15):
        (tmp_path / f"f{i}.inc").write_text(f'include "f{i + 1}.inc"\n' * 10)
    (tmp_path / "f15.inc").write_text("x 1\n")
    (tmp_path / "w.world").write_text('include "f0.inc"\n' + PLAN)
    with pytest.raises(WorldError, match=r"includes spliced in\) of at least .* tokens; the "
                                         r"limit is 500,000.*ROBOSIM_MAX_STAGE_TOKENS"):
        parse_stage(tmp_path / "w.world")


def test_large_world_refused_by_its_count(tmp_path, monkeypatch):
    monkeypatch.setenv("ROBOSIM_MAX_STAGE_TOKENS", "1000")
    (tmp_path / "w.world").write_text(PLAN + "block ( pose [1 2 0 0] )\n" * 200)
    with pytest.raises(WorldError, match="ROBOSIM_MAX_STAGE_TOKENS"):
        parse_stage(tmp_path / "w.world")
    monkeypatch.setenv("ROBOSIM_MAX_STAGE_TOKENS", "5000")
    assert len(parse_stage(tmp_path / "w.world").models) == 201


# --- Stage: models over the defines -------------------------------------------------------------


@st.composite
def define_graphs(draw):
    """Defines d0..dn-1, each from model or an earlier define, with nested uses of earlier
    defines; then top-level uses."""
    n = draw(st.integers(1, 6))
    lines = []
    for i in range(n):
        parent = draw(st.sampled_from(["model"] + [f"d{j}" for j in range(i)]))
        kids = draw(st.lists(st.sampled_from(["model"] + [f"d{j}" for j in range(i)]),
                             max_size=3))
        lines.append(f"define d{i} {parent} ( size [1 1 1] " +
                     " ".join(f"{k} ( )" for k in kids) + " )")
    uses = draw(st.lists(st.sampled_from([f"d{j}" for j in range(n)]), min_size=1, max_size=3))
    return "\n".join(lines + [f"{u} ( )" for u in uses]) + "\n"


def _models(ms) -> int:
    return sum(1 + _models(m.children) for m in ms)


@given(text=define_graphs())
@FAST
def test_stage_model_count_matches_the_expansion(tmp_path_factory, monkeypatch, text):
    """The count the limit is checked against is the number of models expansion builds: at a
    limit of exactly that, the world parses; one less, it is refused."""
    path = tmp_path_factory.mktemp("d") / "w.world"
    path.write_text(text)
    monkeypatch.delenv("ROBOSIM_MAX_STAGE_MODELS", raising=False)
    built = _models(parse_stage(path).models)
    monkeypatch.setenv("ROBOSIM_MAX_STAGE_MODELS", str(built))
    parse_stage(path)
    if built > 1:
        monkeypatch.setenv("ROBOSIM_MAX_STAGE_MODELS", str(built - 1))
        with pytest.raises(WorldError, match="ROBOSIM_MAX_STAGE_MODELS"):
            parse_stage(path)


def test_nested_defines_refused_at_once(tmp_path):
    """Each define holding two of the one before: 2**40 models, refused from the count."""
    lines = ["define d0 model ( size [1 1 1] )"]
    lines += [f"define d{i} model ( d{i - 1} ( ) d{i - 1} ( ) )" for i in range(1, 41)]
    (tmp_path / "w.world").write_text("\n".join(lines) + "\nd40 ( )\n" + PLAN)
    with pytest.raises(WorldError, match=r"defines expand to 2.2e\+12 models; the limit is "
                                         r"100,000.*ROBOSIM_MAX_STAGE_MODELS"):
        parse_stage(tmp_path / "w.world")


# --- rasters, rays --------------------------------------------------------------------------------

SMALL = {"name": "s", "arena": {"width": 4, "height": 4}, "start": {"x": 1, "y": 1}}


@given(w=st.floats(0, 1e7), h=st.floats(0, 1e7),
       cell=st.floats(min_value=5e-324, max_value=1e7, allow_subnormal=True))
@FAST
def test_raster_cells_never_overflow(w, h, cell):
    """The count is the product of the ceilings, or inf when it cannot be held: never an
    OverflowError, whatever the cell."""
    from robosim.limits import raster_cells

    n = raster_cells(width_m=w, height_m=h, cell_m=cell)
    if math.isfinite(w / cell) and math.isfinite(h / cell):
        assert n == float(math.ceil(w / cell)) * float(math.ceil(h / cell))
    else:
        assert n == math.inf


@pytest.mark.parametrize("cell", [5e-324, 1e-300, 9e-7])
def test_grid_cell_below_a_micrometre_refused(cell):
    from robosim.world import world_from_dict

    with pytest.raises(WorldError, match=r"grid.cell_size: .*below the smallest robosim takes, "
                                         r"1e-06 m"):
        world_from_dict({**SMALL, "grid": {"cell_size": cell}})


def test_rays_bounded():
    from robosim.world import world_from_dict

    with pytest.raises(WorldError, match=r"sonar.rays: a ring cast of 1.6e\+10 rays would need "
                                         r".*ROBOSIM_MAX_RAYS"):
        world_from_dict({**SMALL, "sonar": {"rays": 10**9}})
    world_from_dict({**SMALL, "sonar": {"rays": 6000}})  # 96,000 rays: within


@pytest.mark.parametrize("resolution", ["1.0e-300", "1.0e-160", "1.0e-7"])
def test_ros_resolution_below_a_micrometre_refused(tmp_path, resolution):
    import numpy as np
    from PIL import Image

    from robosim.errors import MapError
    from robosim.world.ros import read_ros_map
    from tests.world.test_ros import YAML

    Image.fromarray(np.full((8, 8), 254, np.uint8)).save(tmp_path / "m.pgm")
    y = tmp_path / "m.yaml"
    y.write_text(YAML.format(image="m.pgm", res=resolution, origin="[0, 0, 0]", negate=0))
    with pytest.raises(MapError, match=r"m.yaml: resolution: cells of .* below the smallest"):
        read_ros_map(y)


def _plan(tmp_path: Path, size: str) -> Path:
    import numpy as np
    from PIL import Image

    a = np.full((40, 40), 255, np.uint8)
    a[0, :] = a[-1, :] = a[:, 0] = a[:, -1] = 0
    Image.fromarray(a).save(tmp_path / "b.png")
    w = tmp_path / "w.world"
    w.write_text(f'define floorplan model ( boundary 1 )\nfloorplan ( bitmap "b.png" '
                 f"size [{size} 1] )\n")
    return w


def test_stage_plan_reach_raster_bounded(tmp_path):
    """A 3 km plan: 9e8 cells of 0.1 m for the default goal's path lengths, refused before
    the raster is built (it took 14 GB)."""
    from robosim.world.loading import load_stage_world

    w = _plan(tmp_path, "3000 3000")
    with pytest.raises(WorldError, match=r"floorplan.size: the reach raster: a raster of "
                                         r"9e\+08 cells.*ROBOSIM_MAX_GRID_CELLS"):
        load_stage_world(w, start=(5.0, 5.0, 0.0))


def test_stage_plan_beyond_coordinates_refused(tmp_path):
    from robosim.world.loading import load_stage_world

    w = _plan(tmp_path, "90000000 90000000")
    with pytest.raises(WorldError, match=r"floorplan.size: \[9e\+07 9e\+07\] m is beyond"):
        load_stage_world(w, start=(5.0, 5.0, 0.0))


def test_explorer_sight_table_bounded():
    """``bench movingai --cell-size 1e-9``: a sight of 5e9 cells, refused from its count."""
    from robosim.benchmarks.explorer import visible_offsets
    from robosim.limits import LimitError

    with pytest.raises(LimitError, match="sight table of .* entries"):
        visible_offsets(5e9)
    assert len(visible_offsets(5.0)[0]) == 81


# --- one number parser ----------------------------------------------------------------------------


@given(text=st.text(max_size=12))
@FAST
def test_parse_int_takes_only_decimal_digits(text):
    """Python's int takes '0_8', ' 8 ', Arabic-Indic digits; the shared parser only an
    optional sign and ASCII digits (spaces round them), within 64 bits."""
    import re

    from robosim.limits import INT64_MAX, INT64_MIN, parse_int

    plain = re.fullmatch(r"[-+]?[0-9]+", text.strip()) is not None
    try:
        v = parse_int(text)
    except ValueError:
        assert not plain or not INT64_MIN <= int(text) <= INT64_MAX
    else:
        assert plain and v == int(text)


@pytest.mark.parametrize("text, ok", [("1e5", 100000.0), ("-2.5", -2.5), (".5", 0.5),
                                      ("inf", math.inf), ("1_0", None), ("0x10", None),
                                      ("", None), ("1e", None), ("١", None)])
def test_parse_float(text, ok):
    from robosim.limits import parse_float

    if ok is None:
        with pytest.raises(ValueError):
            parse_float(text)
    else:
        assert parse_float(text) == ok


def test_movingai_header_and_scenario_numbers(tmp_path):
    from robosim.errors import MapError
    from robosim.world.maps import read_movingai, read_scen

    m = tmp_path / "m.map"
    m.write_text("type octile\nheight 0_8\nwidth 8\nmap\n" + "." * 8 + "\n")
    with pytest.raises(MapError, match="height must be an integer, got '0_8'"):
        read_movingai(m)
    s = tmp_path / "m.scen"
    s.write_text("version 1\n" + "\t".join([str(10**29), "m.map", "8", "8", "0", "0", "1",
                                           "1", "1.4"]) + "\n")
    with pytest.raises(MapError, match=r"bucket must be an integer \(64-bit\)"):
        read_scen(s)


@pytest.mark.parametrize("text, value", [("1e5", 100000), ("100000", 100000), ("2.0e3", 2000)])
def test_limits_parsed_alike(monkeypatch, text, value):
    from robosim.limits import LIMITS, limit

    for lim in LIMITS:
        monkeypatch.setenv(lim.variable, text)
        assert limit(lim.variable) == value


@pytest.mark.parametrize("text", ["1_0", "1.5", "nan", "x"])
def test_limits_refuse_alike(monkeypatch, text):
    from robosim.limits import LIMITS, LimitError, limit

    for lim in LIMITS:
        monkeypatch.setenv(lim.variable, text)
        with pytest.raises(LimitError, match=f"{lim.variable}: expected a whole number"):
            limit(lim.variable)


# --- the arena rule for arcs, before their chords ------------------------------------------------


@given(cx=st.floats(-50, 50), cy=st.floats(-50, 50), r=st.floats(0.05, 30),
       start=st.floats(-720, 720), end=st.floats(-720, 720))
@FAST
def test_arc_extent_is_its_chords_box(cx, cy, r, start, end):
    """The extent computed from the arc's parameters holds every chord end and is no larger
    than their box by more than the chords' sagitta: the rule refuses what the built walls'
    rule would, before building them."""
    from robosim.world.checks import arc_extent
    from robosim.world.schema import Arc
    from robosim.world.walls import ARC_SAGITTA_M, arc_points, arc_span_rad

    arc = Arc(center=(cx, cy), radius=r, start=start, end=end, thickness=0.1)
    if arc_span_rad(arc) == 0.0:
        return
    pts = arc_points(arc)
    lo_x, lo_y, hi_x, hi_y = arc_extent(arc)
    tol = 1e-9 * (1 + abs(cx) + abs(cy) + r)
    box = (pts[:, 0].min() - 0.05, pts[:, 1].min() - 0.05, pts[:, 0].max() + 0.05,
           pts[:, 1].max() + 0.05)
    assert lo_x <= box[0] + tol and lo_y <= box[1] + tol
    assert hi_x >= box[2] - tol and hi_y >= box[3] - tol
    slack = ARC_SAGITTA_M + r * (1 - math.cos(math.pi / 4)) + tol  # a quarter-turn chord at most
    assert box[0] - lo_x <= slack and hi_x - box[2] <= slack


def test_arc_wholly_outside_refused_before_its_chords(monkeypatch):
    """An arc of radius 1e6 m far outside a 4 m arena: refused from its extent; building its
    two million chords is never reached."""
    import robosim.world.checks as checks
    from robosim.world import world_from_dict

    def built(*_a, **_k):
        raise AssertionError("the geometry was built")

    monkeypatch.setattr(checks, "build_geometry", built)
    arc = {"arc": {"center": [5.0e6, 5.0e6], "radius": 1.0e6, "start": 0, "end": 359}}
    with pytest.raises(WorldError, match=r"walls\[0\]: lies wholly outside the arena"):
        world_from_dict({**SMALL, "walls": [arc]})


# --- a loop of symbolic links ---------------------------------------------------------------------


@pytest.mark.parametrize("arena", [True, False])
@pytest.mark.parametrize("allow", ["", "1"])
def test_symlink_loop_as_map_file(tmp_path, monkeypatch, arena, allow):
    """One line naming the world, the key and the file, whether or not the world may read
    outside its folder, with or without an arena."""
    from robosim.world import load_world

    (tmp_path / "a").symlink_to("b")
    (tmp_path / "b").symlink_to("a")
    text = "name: l\nmap: {file: a}\n" + ("arena: {width: 4, height: 4}\nstart: {x: 1, y: 1}\n"
                                          if arena else "")
    (tmp_path / "w.yaml").write_text(text)
    monkeypatch.setenv("ROBOSIM_ALLOW_MAP_OUTSIDE", allow)
    with pytest.raises(WorldError, match=r"w.yaml: map.file: a (loop of symbolic links|symbolic "
                                         r"link to no file)"):
        load_world(tmp_path / "w.yaml")
