"""World files: the schema, its error messages, defaults and the wall geometry."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from robosim import geometry, pioneer
from robosim.world import World, WorldError, load_world, world_from_dict
from robosim.world.walls import ARC_SAGITTA_M, BORDER_RADIUS_M

WORLDS = Path(__file__).resolve().parents[2] / "robosim" / "data" / "worlds"

MINIMAL = """\
name: test room
arena: {width: 8.0, height: 6.0}
start: {x: 1.0, y: 1.0}
"""


def write(tmp_path: Path, text: str, name: str = "w.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def load_error(tmp_path: Path, text: str) -> str:
    """Load ``text`` as a world file; return the WorldError message (it must fail)."""
    path = write(tmp_path, text)
    with pytest.raises(WorldError) as info:
        load_world(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: "), msg
    assert "Traceback" not in msg
    return msg


def base(**extra) -> dict:
    data = {"name": "t", "arena": {"width": 8.0, "height": 6.0}, "start": {"x": 1.0, "y": 1.0}}
    data.update(extra)
    return data


# ------------------------------------------------------------------------------ bad input


def test_unknown_key_suggests_nearest(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "sonar: {divergense: 20}\n")
    assert "sonar.divergense: unknown key; did you mean 'divergence'?" in msg


def test_unknown_top_level_and_wall_keys(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "wals: []\n")
    assert "wals: unknown key; did you mean 'walls'?" in msg
    text = MINIMAL + "walls:\n  - points: [[3, 3], [4, 3]]\n  - points: [[5, 5], [6, 5]]\n"
    msg = load_error(tmp_path, text + "    thicknes: 0.2\n")
    assert "walls[1].thicknes: unknown key; did you mean 'thickness'?" in msg


def test_wrong_type_is_not_coerced(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "sonar: {rays: many}\n")
    assert "sonar.rays:" in msg and "integer" in msg and "'many'" in msg
    msg = load_error(tmp_path, MINIMAL.replace("{x: 1.0, y: 1.0}", "{x: 1.0, y: '1.0'}"))
    assert "start.y:" in msg and "number" in msg
    assert "seed:" in load_error(tmp_path, MINIMAL + "seed: 1.5\n")
    assert "sonar.specular:" in load_error(tmp_path, MINIMAL + "sonar: {specular: 1}\n")
    assert "sonar.max_range:" in load_error(tmp_path, MINIMAL + "sonar: {max_range: true}\n")
    assert "grid: expected a mapping" in load_error(tmp_path, MINIMAL + "grid: 0.8\n")


def test_negative_size(tmp_path):
    msg = load_error(tmp_path, MINIMAL.replace("width: 8.0", "width: -8.0"))
    assert "arena.width: should be greater than 0" in msg


def test_start_inside_a_wall(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "walls:\n  - points: [[1.1, 0.5], [1.1, 2.0]]\n")
    assert "start: the robot's footprint" in msg and "walls[0]" in msg


def test_start_on_a_post_wholly_inside_the_footprint(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "walls:\n  - circle: {center: [1.0, 1.0], radius: 0.05}\n")
    assert "start:" in msg and "walls[0]" in msg


def test_start_too_close_to_the_border(tmp_path):
    msg = load_error(tmp_path, MINIMAL.replace("{x: 1.0, y: 1.0}", "{x: 0.2, y: 1.0}"))
    assert "start:" in msg and "border" in msg


def test_start_outside_arena(tmp_path):
    msg = load_error(tmp_path, MINIMAL.replace("{x: 1.0, y: 1.0}", "{x: 9.0, y: 1.0}"))
    assert "start: (9.0, 1.0) lies outside the arena" in msg


def test_goal_inside_a_wall(tmp_path):
    text = MINIMAL + "goal: {x: 5.0, y: 3.0}\n"
    text += "walls:\n  - circle: {center: [5.0, 3.0], radius: 0.5}\n"
    msg = load_error(tmp_path, text)
    assert "goal: (5.0, 3.0) lies inside walls[0]" in msg


def test_default_goal_inside_a_wall(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "walls:\n  - circle: {center: [7.6, 5.6], radius: 0.2}\n")
    assert "goal: the default goal (7.6, 5.6)" in msg and "walls[0]" in msg


def test_goal_outside_arena(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "goal: {x: 3.0, y: -1.0}\n")
    assert "goal: (3.0, -1.0) lies outside the arena" in msg


def test_degenerate_polyline(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "walls:\n  - points: [[3.0, 3.0]]\n")
    assert "walls[0].points: a polyline needs at least 2 points, got 1" in msg


def test_zero_length_segment(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "walls:\n  - points: [[3, 3], [4, 3], [4, 3], [4, 4]]\n")
    assert "walls[0].points[2]: zero-length segment" in msg
    closed = "walls:\n  - {points: [[3, 3], [4, 3], [4, 4], [3, 3]], closed: true}\n"
    assert "walls[0].points[0]: zero-length segment" in load_error(tmp_path, MINIMAL + closed)


def test_empty_arc_and_bad_radii(tmp_path):
    arc = "walls:\n  - arc: {center: [4, 3], radius: 1, start: 30, end: 30}\n"
    assert "walls[0].arc.end: equals start" in load_error(tmp_path, MINIMAL + arc)
    arc = "walls:\n  - arc: {center: [4, 3], radius: 0, start: 0, end: 90}\n"
    assert "walls[0].arc.radius: should be greater than 0" in load_error(tmp_path, MINIMAL + arc)
    post = "walls:\n  - circle: {center: [4, 3], radius: -0.1}\n"
    assert "walls[0].circle.radius: should be greater than" in load_error(tmp_path, MINIMAL + post)


def test_wall_needs_exactly_one_kind(tmp_path):
    both = "walls:\n  - {points: [[3, 3], [4, 3]], circle: {center: [5, 3], radius: 0.2}}\n"
    assert "walls[0]: expected exactly one of" in load_error(tmp_path, MINIMAL + both)
    arc = "walls:\n  - arc: {center: [4, 3], radius: 1, start: 0, end: 90}\n    thickness: 0.2\n"
    assert "walls[0]: 'thickness' belongs to a polyline" in load_error(tmp_path, MINIMAL + arc)


def test_bad_rule_name(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "grid: {rule: dsmt}\n")
    assert "grid.rule: unknown fusion rule 'dsmt'" in msg and "pcr5" in msg


def test_a_rule_alias_in_a_world_file_comes_out_canonical(tmp_path):
    world = load_world(write(tmp_path, MINIMAL + "grid: {rule: yager}\n"))
    assert world.grid.rule == "dsmh" and world.model_dump()["grid"]["rule"] == "dsmh"
    assert world.with_overrides(rule="pcr5").with_overrides(rule="yager").grid.rule == "dsmh"


def test_min_range_not_below_max_range(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "sonar: {min_range: 5.0, max_range: 5.0}\n")
    assert "sonar.min_range: must be less than sonar.max_range" in msg


def test_controller_params_must_be_numbers_or_bools(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "controller: {type: reactive, params: {gain: high}}\n")
    assert "controller.params.gain:" in msg
    world = world_from_dict(
        base(controller={"type": "reactive", "params": {"lookahead_m": 2, "directions": 36}})
    )
    assert world.controller.params == {"lookahead_m": 2, "directions": 36}


def test_controller_checked_by_the_registry():
    with pytest.raises(WorldError, match=r"controller\.type: unknown controller 'planer'; "
                                         r"did you mean 'planner'\?"):
        world_from_dict(base(controller={"type": "planer"}))
    with pytest.raises(WorldError, match=r"controller\.params\.lookahed_m: unknown parameter "
                                         r"of 'reactive'; did you mean 'lookahead_m'\?"):
        world_from_dict(base(controller={"type": "reactive", "params": {"lookahed_m": 2.0}}))
    with pytest.raises(WorldError, match=r"controller\.params\.slow_m: must be > 0"):
        world_from_dict(base(controller={"type": "reactive", "params": {"slow_m": -1.0}}))


def test_yaml_syntax_error_names_file_and_line(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "sonar: {rays: 3\ngrid: {}\n")
    assert "line 5" in msg and "flow mapping at line 4" in msg and "invalid YAML" in msg
    msg = load_error(tmp_path, MINIMAL + "  bad: indent: here\n")
    assert "line 4" in msg


def test_duplicate_yaml_key(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "seed: 1\nseed: 2\n")
    assert "duplicate key 'seed'" in msg and "line 5" in msg


def test_missing_file(tmp_path):
    path = tmp_path / "nowhere.yaml"
    with pytest.raises(WorldError, match="nowhere.yaml: world file not found"):
        load_world(path)


def test_missing_required_key(tmp_path):
    msg = load_error(tmp_path, "name: x\narena: {width: 8.0, height: 6.0}\n")
    assert "start: required key missing" in msg
    assert "arena.height: required key missing" in load_error(
        tmp_path, "name: x\narena: {width: 8.0}\nstart: {x: 1, y: 1}\n"
    )


def test_top_level_not_a_mapping(tmp_path):
    assert "expected a mapping" in load_error(tmp_path, "- 1\n- 2\n")
    assert "expected a mapping" in load_error(tmp_path, "")


def test_several_errors_report_the_first(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "sonar: {rays: 0, dropout: 2}\n")
    assert "sonar.rays:" in msg and "(and 1 more)" in msg


def test_missing_map_file(tmp_path):
    msg = load_error(tmp_path, MINIMAL + "map: {file: maps/none.map}\n")
    assert "map.file: map file not found" in msg and "none.map" in msg


def test_world_from_dict_names_its_source():
    with pytest.raises(WorldError, match=r"^bench:7: grid\.cell_size: should be greater than 0"):
        world_from_dict(base(grid={"cell_size": 0}), source="bench:7")
    with pytest.raises(WorldError, match="^<dict>: name: required key missing"):
        world_from_dict({"arena": {"width": 1, "height": 1}, "start": {"x": 0.5, "y": 0.5}})


def test_world_error_is_a_value_error():
    assert issubclass(WorldError, ValueError)


# ------------------------------------------------------------------------------- defaults


def test_defaults_applied(tmp_path):
    world = load_world(write(tmp_path, MINIMAL))
    assert isinstance(world, World)
    assert world.source == str(tmp_path / "w.yaml") and world.base_dir == tmp_path
    assert world.goal is None and world.goal_xy == pytest.approx((7.6, 5.6))
    assert world.start_pose == (1.0, 1.0, 0.0)
    assert world.arena.border is True and world.walls == [] and world.map is None
    assert world.seed == 0
    assert (world.robot.max_speed, world.robot.max_turn_rate) == (0.5, 90.0)
    assert (world.robot.max_accel, world.robot.max_turn_accel) == (1.0, 360.0)
    s = world.sonar
    assert (s.divergence, s.rays, s.min_range, s.max_range) == (15.0, 11, 0.1, 5.0)
    assert (s.noise_std, s.noise_prop, s.dropout, s.specular, s.specular_angle) == (
        0.01,
        0.0,
        0.0,
        False,
        70.0,
    )
    g = world.grid
    # No cell size given: the controller's default, the paper's 0.8 m for reactive, 0.2 m for
    # the planner (robosim.control.default_cell_size_m).
    assert world.grid_cell_m == 0.8
    assert world.with_overrides(controller="planner").grid_cell_m == 0.2
    assert (g.cell_size, g.rule, g.eps, g.kappa, g.variant, g.angular_weighting) == (
        None,
        "dsmh",
        0.2,
        1.0,
        "corrected",
        False,
    )
    assert (world.controller.type, world.controller.params) == ("reactive", {})
    assert (world.limits.max_time, world.limits.dt, world.limits.goal_tolerance) == (300, 0.1, 0.4)


def test_heading_in_degrees_becomes_radians():
    world = world_from_dict(base(start={"x": 1.0, "y": 1.0, "heading": 90}))
    assert world.start_pose[2] == pytest.approx(math.pi / 2)


def test_world_is_frozen():
    world = world_from_dict(base())
    with pytest.raises(Exception):  # noqa: B017 (pydantic's ValidationError)
        world.seed = 3
    with pytest.raises(Exception):  # noqa: B017
        world.sonar.rays = 3


# ------------------------------------------------------------------------------- geometry


def test_u_trap_loads():
    world = load_world(WORLDS / "u_trap.yaml")
    assert world.name == "A shallow U-shaped trap"
    assert world.goal_xy == (15.6, 11.6) and world.seed == 7
    fp = pioneer.footprint_world(*world.start_pose)
    assert geometry.polygon_clearance(fp, world.capsules()) > 0


def test_capsules_of_a_known_world():
    world = load_world(WORLDS / "u_trap.yaml")
    caps = world.capsules()
    assert caps is world.capsules()  # computed once
    arc = world.walls[1].arc
    n_arc = len(caps) - 4 - 3 - 1  # border, U (3 segments), post
    assert n_arc >= 1 and len(caps) == 4 + 3 + n_arc + 1
    # Border: four segments lying on the arena edges.
    w, h = world.arena.width, world.arena.height
    edges = {tuple(map(tuple, np.round([caps.a[k], caps.b[k]], 9))) for k in range(4)}
    assert edges == {((0, 0), (w, 0)), ((w, 0), (w, h)), ((w, h), (0, h)), ((0, h), (0, 0))}
    assert np.all(caps.radius[:4] == BORDER_RADIUS_M)
    # The U: its three segments, radius half the default thickness.
    assert np.allclose(caps.a[4:7], [(5.6, 7.2), (8.0, 7.2), (8.0, 3.2)])
    assert np.allclose(caps.b[4:7], [(8.0, 7.2), (8.0, 3.2), (5.6, 3.2)])
    assert np.all(caps.radius[4:7] == 0.05)
    # The arc: chords end on the circle, cover 0..120 degrees, sagitta <= 1 cm.
    a, b = caps.a[7 : 7 + n_arc], caps.b[7 : 7 + n_arc]
    c = np.array(arc.center)
    assert np.allclose(np.hypot(*(a - c).T), arc.radius) and np.allclose(a[1:], b[:-1])
    assert np.allclose(a[0], c + (arc.radius, 0.0))
    end = np.radians(arc.end)
    assert np.allclose(b[-1], c + arc.radius * np.array([np.cos(end), np.sin(end)]))
    half = np.hypot(*(b - a).T) / 2
    sagitta = arc.radius - np.sqrt(arc.radius**2 - half**2)
    assert sagitta.max() <= ARC_SAGITTA_M + 1e-12
    assert np.all(caps.radius[7 : 7 + n_arc] == arc.thickness / 2)
    # The post: a capsule with a == b.
    assert np.array_equal(caps.a[-1], caps.b[-1]) and np.allclose(caps.a[-1], (3.0, 8.0))
    assert caps.radius[-1] == 0.3
    assert world.wall_label(0) == "the arena border" and world.wall_label(len(caps) - 1) == (
        "walls[2]"
    )


def test_no_border_closed_polyline_and_full_ring():
    world = world_from_dict(
        base(
            arena={"width": 8.0, "height": 6.0, "border": False},
            walls=[
                {"points": [[3, 3], [4, 3], [4, 4]], "closed": True, "thickness": 0.2},
                {"arc": {"center": [6, 3], "radius": 0.5, "start": 90, "end": 450}},
            ],
        )
    )
    caps = world.capsules()
    assert np.allclose(caps.a[:3], [(3, 3), (4, 3), (4, 4)])
    assert np.allclose(caps.b[:3], [(4, 3), (4, 4), (3, 3)]) and np.all(caps.radius[:3] == 0.1)
    ring_a, ring_b = caps.a[3:], caps.b[3:]
    assert np.allclose(ring_a[0], ring_b[-1])  # a full ring closes
    assert len(ring_a) >= 4


def test_arc_runs_counter_clockwise_through_zero():
    world = world_from_dict(
        base(walls=[{"arc": {"center": [4, 3], "radius": 1.0, "start": 300, "end": 60}}])
    )
    caps = world.capsules()
    mids = (caps.a[4:] + caps.b[4:]) / 2 - (4, 3)
    assert np.all(mids[:, 0] > 0)  # the 120-degree arc on the +x side


# ------------------------------------------------------------------------------ overrides


def test_with_overrides_applies_and_validates():
    world = load_world(WORLDS / "u_trap.yaml")
    new = world.with_overrides(seed=3, rule="pcr5", cell_size=0.5, controller="planner")
    assert (new.seed, new.grid.rule, new.grid.cell_size) == (3, "pcr5", 0.5)
    assert (new.controller.type, new.controller.params) == ("planner", {})
    assert new.goal_xy == world.goal_xy and new.walls == world.walls
    assert new.capsules() is world.capsules()
    assert world.seed == 7 and world.grid.rule == "dsmh"  # the original is untouched
    assert world.with_overrides() == world
    with pytest.raises(WorldError, match=r"u_trap\.yaml.*grid\.rule: unknown fusion rule"):
        world.with_overrides(rule="bogus")
    with pytest.raises(WorldError, match=r"grid\.cell_size: should be greater than 0"):
        world.with_overrides(cell_size=-1.0)
    with pytest.raises(WorldError, match=r"seed: should be greater than or equal to 0"):
        world.with_overrides(seed=-1)
    assert world.with_overrides(max_time=12.5).limits.max_time == 12.5
    with pytest.raises(WorldError, match=r"limits\.max_time: should be greater than 0"):
        world.with_overrides(max_time=0.0)


def test_default_goal_is_the_upper_right_80cm_cell_or_the_coarser_grid_cell():
    world = world_from_dict(base())
    # A finer grid keeps the paper's 80 cm corner cell (not one hugging the border wall)...
    assert world.with_overrides(cell_size=0.1).goal_xy == pytest.approx((7.6, 5.6))
    # ...a coarser one uses its own upper-right cell.
    assert world.with_overrides(cell_size=1.0).goal_xy == pytest.approx((7.5, 5.5))


# ------------------------------------------------------------------------------------ map


def test_map_walls_join_the_capsules(tmp_path):
    occ = np.zeros((4, 6), dtype=bool)
    occ[0, 5] = True  # the top-right map cell
    np.save(tmp_path / "m.npy", occ)
    text = MINIMAL + "map: {file: m.npy, cell_size: 0.5, origin: [1.0, 2.0]}\n"
    world = load_world(write(tmp_path, text))
    caps = world.capsules()
    assert len(caps) == 4 + 4  # border + the four sides of the blocked cell
    x0, y0, x1, y1 = geometry.Capsules(caps.a[4:], caps.b[4:], np.zeros(4)).bounds()
    assert (x0, y0, x1, y1) == pytest.approx((3.5, 3.5, 4.0, 4.0))
    assert world.wall_label(4).startswith("the map")


def test_start_and_goal_in_a_blocked_map_cell(tmp_path):
    np.save(tmp_path / "m.npy", np.ones((3, 3), dtype=np.int8))
    text = MINIMAL + "map: {file: m.npy, cell_size: 1.0, origin: [3.0, 2.0]}\n"
    msg = load_error(tmp_path, text.replace("{x: 1.0, y: 1.0}", "{x: 4.5, y: 3.5}"))
    assert "start:" in msg and "map" in msg
    msg = load_error(tmp_path, text + "goal: {x: 4.5, y: 3.5}\n")
    assert "goal: (4.5, 3.5) lies in a blocked cell of the map" in msg


def test_unreadable_map(tmp_path):
    (tmp_path / "m.txt").write_text("nonsense\n")
    msg = load_error(tmp_path, MINIMAL + "map: {file: m.txt}\n")
    assert "map.file:" in msg and "m.txt" in msg


def test_size_and_wall_checks_over_many_walls():
    """The checks made over all of a world's numbers and walls at once (check_sizes'
    largest magnitude, _check_walls_inside's runs) name the first offender, as the item-by-item
    checks did."""
    from robosim.world.checks import _max_abs, _numbers

    rng = np.random.default_rng(3)
    for _ in range(50):
        v = {"a": [float(x) for x in rng.normal(0, 10, 5)],
             "b": {"c": [[int(rng.integers(-50, 50)), float(rng.normal())] for _ in range(3)],
                   "d": True}}
        assert _max_abs(v) == max(abs(x) for _, x in _numbers("", v))
    walls = [{"points": [[1, 1], [2, 1]]}, {"points": [[1, 3], [1, 3.5]]},
             {"points": [[50, 50], [60, 50]]}, {"points": [[70, 1], [80, 1]]}]
    with pytest.raises(WorldError, match=r"walls\[2\].*wholly outside"):
        world_from_dict({"name": "x", "arena": {"width": 4, "height": 4}, "walls": walls,
                         "start": {"x": 3, "y": 2}, "goal": {"x": 3.5, "y": 3.5}})
    with pytest.raises(WorldError, match=r"walls\[1\].*beyond the largest coordinate"):
        world_from_dict({"name": "x", "arena": {"width": 4, "height": 4},
                         "walls": [walls[0], {"points": [[1, 1], [1e12, 1]]}],
                         "start": {"x": 3, "y": 2}, "goal": {"x": 3.5, "y": 3.5}})


def test_heading_normalised():
    from robosim.world import world_from_dict

    w = world_from_dict({"name": "x", "arena": {"width": 4, "height": 4},
                         "start": {"x": 1, "y": 1, "heading": 1e17}})
    assert -360 < w.start.heading < 360
    w = world_from_dict({"name": "x", "arena": {"width": 4, "height": 4},
                         "start": {"x": 1, "y": 1, "heading": 270.5}})
    assert w.start.heading == 270.5  # below 360: kept exactly (runs unchanged)



def test_a_world_with_no_wall_at_all_loads():
    """An arena without its border and no walls: nothing to check inside the arena, a world."""
    w = world_from_dict({"name": "open", "arena": {"width": 4, "height": 4, "border": False},
                         "start": {"x": 1, "y": 1}})
    assert len(w.capsules()) == 0
