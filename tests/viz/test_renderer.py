"""Off-screen frame drawing: headless, and what is drawn lands where the world says."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import dataclass, field, replace

import numpy as np
import pytest

from robosim import evidence, pioneer
from robosim.evidence.grid import EvidenceGrid
from robosim.geometry import Capsules, ray_cast
from robosim.viz import colours, layout
from robosim.viz.base import FrameView
from robosim.viz.colours import mass_colors
from robosim.viz.renderer import Renderer

ARENA = (6.0, 4.0)
POSE = (1.4, 2.0, 0.3)
START = (0.6, 0.6)
GOAL = (5.2, 3.3)


def room() -> Capsules:
    """A 6 x 4 m box split by a full-height wall at x = 3 (walls 0.1 m thick)."""
    segs = [((0, 0), (6, 0)), ((6, 0), (6, 4)), ((6, 4), (0, 4)), ((0, 4), (0, 0)),
            ((3, 0), (3, 4))]
    return Capsules(np.array([s[0] for s in segs], float), np.array([s[1] for s in segs], float),
                    np.full(len(segs), 0.05))


def readings(caps: Capsules, x: float, y: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    sp = pioneer.sonar_world_poses(x, y, h)
    hits = ray_cast(caps, sp[:, :2], sp[:, 2], max_range_m=pioneer.SONAR_MAX_RANGE_M)
    return sp, np.maximum(hits.dist_m, pioneer.SONAR_MIN_RANGE_M)


@dataclass
class FakeView:
    name: str = "test-room"
    arena_size_m: tuple[float, float] = ARENA
    caps: Capsules = field(default_factory=room)
    grid: EvidenceGrid | None = None
    pose: tuple[float, float, float] = POSE
    sonar_poses: np.ndarray | None = None
    ranges_m: np.ndarray | None = None
    divergence_rad: float = math.radians(pioneer.SONAR_DIVERGENCE_DEG)
    max_range_m: float = pioneer.SONAR_MAX_RANGE_M
    trace: np.ndarray = field(default_factory=lambda: np.array([START, (1.0, 1.5), POSE[:2]]))
    start_xy: tuple[float, float] = START
    goal_xy: tuple[float, float] = GOAL
    time_s: float = 12.5
    step: int = 125
    rule: str = "dsmh"
    controller_name: str = "reactive"
    outcome: str | None = None


def make_view(**kw) -> FakeView:
    """A view whose grid has fused a few readings taken along the trace (empty and obstacle
    cells in the left room; the right room never seen)."""
    v = FakeView(**kw)
    grid = EvidenceGrid(width_m=ARENA[0], height_m=ARENA[1], cell_size_m=0.4)
    for x, y, h in [(0.6, 0.6, 0.8), (1.0, 1.5, 1.2), POSE, POSE]:
        sp, r = readings(v.caps, x, y, h)
        grid.update(sp, r)
    sp, r = readings(v.caps, *v.pose)
    return replace(v, grid=grid, sonar_poses=sp, ranges_m=r)


def px_at(frame: np.ndarray, rnd: Renderer, x: float, y: float) -> np.ndarray:
    c, r = rnd.world_to_px(x, y)
    return frame[int(math.floor(float(r))), int(math.floor(float(c)))]


def near(frame: np.ndarray, rnd: Renderer, x: float, y: float, rgb, radius: int = 1) -> bool:
    """Whether some pixel within ``radius`` px of the world point has colour ``rgb``."""
    c, r = rnd.world_to_px(x, y)
    c, r = int(math.floor(float(c))), int(math.floor(float(r)))
    patch = frame[r - radius:r + radius + 1, c - radius:c + radius + 1]
    return bool(np.any(np.all(patch == np.array(rgb, np.uint8), axis=-1)))


@pytest.fixture(scope="module")
def drawn() -> tuple[Renderer, FakeView, np.ndarray]:
    rnd = Renderer(width_px=600)
    view = make_view()
    return rnd, view, rnd.draw(view)


# --- the colour map -----------------------------------------------------------------------------


def test_mass_colors_of_categorical_masses_are_the_three_legend_colours():
    m = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    c = mass_colors(m)
    assert c.dtype == np.uint8 and c.shape == (3, 3)
    assert tuple(c[0]) == colours.EMPTY_RGB
    assert tuple(c[1]) == colours.OBSTACLE_RGB
    assert tuple(c[2]) == colours.UNKNOWN_RGB
    assert len({tuple(v) for v in c}) == 3
    # Lightness orders empty > unknown > obstacle.
    assert c[0].sum() > c[2].sum() > c[1].sum()


def test_mass_colors_blend_and_keep_the_shape():
    m = np.zeros((2, 5, 3))
    m[..., 2] = 1.0
    m[1, 2] = (0.5, 0.0, 0.5)
    c = mass_colors(m)
    assert c.shape == (2, 5, 3)
    want = np.rint((np.array(colours.EMPTY_RGB) + np.array(colours.UNKNOWN_RGB)) / 2)
    np.testing.assert_allclose(c[1, 2], want, atol=1)
    assert np.all(c[0] == colours.UNKNOWN_RGB)
    # Rounded to steps of 1/MASS_LEVELS: a few flat colours, whatever the masses.
    rng = np.random.default_rng(0)
    d = rng.dirichlet([1.0, 1.0, 1.0], size=5000)
    assert len(np.unique(mass_colors(d), axis=0)) <= (colours.MASS_LEVELS + 1) * (
        colours.MASS_LEVELS + 2) // 2
    with pytest.raises(ValueError):
        mass_colors(np.zeros((4, 2)))


def test_palette_fits_a_gif_and_holds_the_map_colours():
    pal = colours.gif_palette()
    assert pal.dtype == np.uint8 and pal.shape[1] == 3 and len(pal) <= 255
    assert len(np.unique(pal, axis=0)) == len(pal)
    have = {tuple(c) for c in pal}
    codes = np.unique(colours.mass_lut(), axis=0)
    assert all(tuple(c) in have for c in codes)
    assert all(tuple(c) in have for c in colours.tint_colors(codes))
    for c in (colours.WALL_RGB, colours.PATH_RGB, colours.ROBOT_RGB, colours.BACKGROUND_RGB):
        assert c in have


# --- headless -----------------------------------------------------------------------------------


def test_import_does_nothing_and_renderer_prints_nothing_without_a_display():
    code = (
        "import sys\n"
        "import robosim.viz.renderer as r\n"
        "assert 'pygame' not in sys.modules, 'pygame imported at import time'\n"
        "rnd = r.Renderer(width_px=300)\n"
        "assert 'pygame' in sys.modules\n"
        "import pygame\n"
        "assert not pygame.display.get_init() and not pygame.mixer.get_init()\n"
    )
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER", "SDL_AUDIODRIVER",
                        "PYGAME_HIDE_SUPPORT_PROMPT")}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout == "" and out.stderr == ""


def test_creating_and_drawing_print_nothing(capfd):
    rnd = Renderer(width_px=240, height_px=200)
    rnd.draw(make_view())
    got = capfd.readouterr()
    assert got.out == "" and got.err == ""


# --- the frame ----------------------------------------------------------------------------------


def test_frame_shape_dtype_and_size(drawn):
    rnd, view, frame = drawn
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.flags.c_contiguous and frame.flags.writeable
    w, h = rnd.size
    assert frame.shape == (h, w, 3) and w == 600
    assert h < w  # a 6 x 4 m arena: the height follows the aspect
    assert FrameView is not None and isinstance(view, FrameView)
    fixed = Renderer(width_px=320, height_px=300)
    assert fixed.draw(view).shape == (300, 320, 3)


def test_robot_is_drawn_at_its_pose(drawn):
    rnd, view, frame = drawn
    x, y, h = view.pose
    c, s = math.cos(h), math.sin(h)
    for fx, fy in [(-0.15, 0.1), (-0.15, -0.1), (0.05, 0.12), (-0.2, 0.0)]:
        wx, wy = x + c * fx - s * fy, y + s * fx + c * fy
        assert tuple(px_at(frame, rnd, wx, wy)) == colours.ROBOT_RGB, (fx, fy)
    # and nowhere near the goal
    assert not near(frame, rnd, *view.goal_xy, colours.ROBOT_RGB, radius=6)


def test_walls_are_drawn_along_their_centre_lines(drawn):
    rnd, view, frame = drawn
    for y in np.linspace(0.3, 3.7, 12):
        assert near(frame, rnd, 3.0, float(y), colours.WALL_RGB), y
        assert near(frame, rnd, 6.0, float(y), colours.WALL_RGB), y
    for x in np.linspace(3.5, 5.5, 6):  # the walls of the unseen room
        assert near(frame, rnd, float(x), 0.0, colours.WALL_RGB), x
        assert near(frame, rnd, float(x), 4.0, colours.WALL_RGB), x
    # no wall colour in the middle of the right room
    assert not near(frame, rnd, 4.5, 2.0, colours.WALL_RGB, radius=10)


def test_unseen_cells_show_unknown_and_page_is_background(drawn):
    rnd, view, frame = drawn
    g = view.grid
    r, c = g.cell_of(4.6, 2.2)
    assert np.all(g.masses[r, c] == (0.0, 0.0, 1.0))  # never touched by a beam
    assert tuple(px_at(frame, rnd, 4.6, 2.2)) == colours.UNKNOWN_RGB
    px, py, pw, ph = rnd.plot_rect
    assert tuple(frame[py + ph // 2, 2 * rnd.margin_px // 3]) == colours.BACKGROUND_RGB
    assert tuple(frame[-1, -1]) == colours.BACKGROUND_RGB


def test_each_cell_is_painted_with_its_own_mass_colour(drawn):
    """Rows run along +y: a flipped or shifted grid would fail most cells."""
    rnd, view, frame = drawn
    g = view.grid
    ny, nx = g.shape
    rows, cols = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    cx, cy = g.cell_center(rows.ravel(), cols.ravel())
    want = mass_colors(g.masses).reshape(-1, 3)
    tinted = colours.tint_colors(want)
    got = np.array([px_at(frame, rnd, float(a), float(b)) for a, b in zip(cx, cy, strict=True)])
    ok = np.all(got == want, axis=1) | np.all(got == tinted, axis=1)
    assert ok.mean() > 0.85
    dec = g.decisions().ravel()
    assert np.any(dec == evidence.OBSTACLE) and np.any(dec == evidence.EMPTY)
    # the obstacle cells found in the map show as obstacles
    obst = (dec == evidence.OBSTACLE) & ok
    assert np.all(got[obst].sum(axis=1) < 3 * 200)


def test_path_start_goal_and_beams(drawn):
    rnd, view, frame = drawn
    assert near(frame, rnd, 0.8, 1.05, colours.PATH_RGB, radius=2)  # on START -> (1.0, 1.5)
    assert near(frame, rnd, *view.goal_xy, colours.GOAL_RGB, radius=3)
    assert near(frame, rnd, *view.start_xy, colours.START_RGB, radius=1)
    # a sonar wedge tints the cells between the robot and the wall it faces
    x, y, h = view.pose
    sp = view.sonar_poses[3]  # front, 10 deg left
    p = sp[:2] + 0.5 * view.ranges_m[3] * np.array([math.cos(sp[2]), math.sin(sp[2])])
    g = view.grid
    cell = g.cell_of(p[0], p[1])
    under = mass_colors(g.masses[cell[0], cell[1]])
    assert tuple(px_at(frame, rnd, *p)) == tuple(colours.tint_colors(under))


def test_caption_changes_with_the_state(drawn):
    rnd, view, frame = drawn
    px, py, pw, ph = rnd.plot_rect
    cap = frame[:py]
    assert np.any(np.all(cap == colours.TEXT_RGB, axis=-1))  # text was drawn above the plot
    later = rnd.draw(replace(view, time_s=99.0, step=990, outcome="collision"))
    assert not np.array_equal(later[:py], cap)
    assert np.any(np.all(later[:py] == colours.OUTCOME_RGB["collision"], axis=-1))
    np.testing.assert_array_equal(later[py:py + ph], frame[py:py + ph])  # plot unchanged


def test_redraw_is_deterministic_and_trace_can_restart(drawn):
    rnd, view, frame = drawn
    np.testing.assert_array_equal(rnd.draw(view), frame)
    short = replace(view, trace=np.array([view.start_xy]))
    f2 = rnd.draw(short)
    assert not near(f2, rnd, 0.8, 1.05, colours.PATH_RGB, radius=2)  # the old path is gone
    np.testing.assert_array_equal(rnd.draw(view), frame)


def test_world_to_px_maps_the_arena_into_the_plot(drawn):
    rnd, _, _ = drawn
    px, py, pw, ph = rnd.plot_rect
    c0, r0 = rnd.world_to_px(0.0, 0.0)
    c1, r1 = rnd.world_to_px(*ARENA)
    assert px < c0 < c1 < px + pw and py < r1 < r0 < py + ph  # +y up
    assert c1 - c0 == pytest.approx(ARENA[0] * rnd.scale_px_per_m)
    assert r0 - r1 == pytest.approx(ARENA[1] * rnd.scale_px_per_m)
    with pytest.raises(RuntimeError):
        Renderer().world_to_px(0.0, 0.0)


def test_no_echo_and_empty_readings_are_drawn_without_error():
    rnd = Renderer(width_px=300, height_px=240)
    v = make_view()
    ranges = np.full(16, np.inf)
    f = rnd.draw(replace(v, ranges_m=ranges, trace=np.zeros((0, 2))))
    assert np.any(np.all(f == colours.NO_ECHO_RGB, axis=-1))
    rnd.draw(replace(v, sonar_poses=np.zeros((0, 3)), ranges_m=np.zeros(0)))


def test_a_different_arena_is_laid_out_again_on_the_same_canvas():
    rnd = Renderer(width_px=400)
    f1 = rnd.draw(make_view())
    big = replace(make_view(), arena_size_m=(16.0, 12.0),
                  grid=EvidenceGrid(width_m=16.0, height_m=12.0, cell_size_m=0.8))
    f2 = rnd.draw(big)
    assert f2.shape == f1.shape  # the canvas keeps its size
    c1, _ = rnd.world_to_px(16.0, 0.0)
    px, _, pw, _ = rnd.plot_rect
    assert c1 < px + pw


def test_tick_steps_are_1_2_or_5():
    assert layout.tick_step(16.0, 9) == 2.0
    assert layout.tick_step(6.0, 10) == 1.0
    assert layout.tick_step(60.0, 10) == 10.0
    assert layout.tick_step(40.0, 9) == 5.0
    assert layout.tick_step(0.9, 5) == 0.2
