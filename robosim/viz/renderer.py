"""Off-screen drawing of a simulation frame with pygame: the evidence grid, the true walls, the
robot, its sonar beams, its path, axes in metres, a legend and a caption.

The renderer reads a :class:`FrameView` (duck typed: the simulation object, or anything with the
same attributes) and returns an RGB image ``(H, W, 3)`` uint8, row 0 at the top, world +y up.

Nothing happens at import time: pygame is imported, headless (SDL's dummy video and audio
drivers, no support prompt), when the first :class:`Renderer` is created, and only its font module
is initialised.

Speed (about 1.3-2 ms a frame at 600 x 600, see ``perf/bench_render.py``): one canvas and the
fonts are reused; the axes, ticks and legend are drawn once per layout around the plot (which is
all a frame redraws); the walls sit on a colour-keyed layer drawn once, to which the path is
added incrementally; the grid is a vectorised colour map of the masses (a lookup table), expanded
to pixels with ``numpy.repeat`` along exact cell edges and written with its cell lines straight
into the canvas's pixels; sonar wedges are a multiply blend (a light-cyan filter, cheap and with
a fixed set of results). The colours are flat and few (see :func:`gif_palette`), so GIFs
compress well and map to their palette exactly.
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from robosim import pioneer
from robosim.viz.base import FrameView
from robosim.viz.colours import (
    BACKGROUND_RGB,
    BEAM_TINT,
    ECHO_RGB,
    EMPTY_RGB,
    FRAME_RGB,
    GOAL_RGB,
    GRIDLINE_RGB,
    LAYERS,
    MOVER_RGB,
    NO_ECHO_RGB,
    OBSTACLE_RGB,
    OTHER_PATH_RGB,
    OTHER_ROBOT_RGB,
    OUTCOME_RGB,
    PATH_RGB,
    RGB,
    ROBOT_EDGE_RGB,
    ROBOT_RGB,
    START_RGB,
    TEXT_RGB,
    UNKNOWN_RGB,
    WALL_RGB,
    layer_codes,
    mass_lut,
    pack_pixels,
)
from robosim.viz.layout import Layout, format_tick, tick_step

__all__ = ["Renderer"]

_KEY_RGB: RGB = (255, 0, 255)  # colour key of the overlay layers (never drawn)
#: The believed path: violet, a colour of the GIF palette's cube, so that adding it changes
#: no palette (and no GIF of a run whose belief is the truth).
ESTIMATE_RGB: RGB = (170, 0, 255)
#: The laser's returns, a dot each: orange, a colour of the GIF palette's cube too.
LASER_RGB: RGB = (255, 85, 0)


# --- pygame, lazily and headless ----------------------------------------------------------------

_PYGAME: Any = None
_FONTS: dict[tuple[int, bool], Any] = {}
#: Whether SDL_VIDEODRIVER=dummy was set here (no driver chosen by the user), so that a live
#: window (:mod:`robosim.viz.window`) opened later in the process may choose the real one.
_DUMMY_VIDEO_SET_HERE = False


def dummy_video_set_here() -> bool:
    """Whether SDL_VIDEODRIVER=dummy in this process is this module's headless default rather
    than the user's choice."""
    return _DUMMY_VIDEO_SET_HERE and os.environ.get("SDL_VIDEODRIVER") == "dummy"


def _pygame() -> Any:
    """Import pygame headless (dummy video and audio drivers, no prompt) and initialise only its
    font module; called when the first Renderer is created."""
    global _PYGAME, _DUMMY_VIDEO_SET_HERE
    if _PYGAME is None:
        if "SDL_VIDEODRIVER" not in os.environ:
            _DUMMY_VIDEO_SET_HERE = True
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        with warnings.catch_warnings():  # e.g. pkg_resources deprecation from pygame.pkgdata
            warnings.simplefilter("ignore")
            import pygame

            if not pygame.font.get_init():
                pygame.font.init()
            pygame.font.Font(None, 12)  # loads the bundled font (through pygame.pkgdata)
        _PYGAME = pygame
    return _PYGAME


def _font(size_px: int, bold: bool = False) -> Any:
    """pygame's bundled font at ``size_px`` (cached across renderers)."""
    key = (size_px, bold)
    if key not in _FONTS:
        f = _pygame().font.Font(None, size_px)
        f.set_bold(bold)
        _FONTS[key] = f
    return _FONTS[key]


class Renderer:
    """Draws :class:`FrameView` frames to RGB arrays, off screen.

    ``width_px`` x ``height_px`` is the canvas; with ``height_px=None`` the height follows from the
    first arena drawn (its aspect ratio, plus room for the caption, axes and legend). The arena
    (plus a 2 % margin) is fitted inside keeping its aspect. The canvas size is fixed by the
    first :meth:`draw` and kept afterwards (a video needs one size). One surface, the fonts and
    the static layers are reused across frames; a renderer is not thread-safe.

    Layers, bottom up: the grid's colour map and its cell lines (written straight into the
    canvas's pixels), sonar wedges (a multiply blend), beams without echo, walls and the path (a
    colour-keyed layer; the path is added to it incrementally), start and goal, the robot; the
    axes, ticks and legend around the plot are drawn once per layout, the caption every frame.
    """

    def __init__(self, *, width_px: int = 600, height_px: int | None = None,
                 margin_px: int = 8, layer: str = "masses") -> None:
        if layer not in LAYERS:
            raise ValueError(f"layer: expected one of {LAYERS}, got {layer!r}")
        #: What the grid shows (:data:`robosim.viz.colours.LAYERS`).
        self.layer = layer
        if width_px < 120 or (height_px is not None and height_px < 120):
            raise ValueError(f"canvas too small: {width_px} x {height_px} px (>= 120 each)")
        if margin_px < 0:
            raise ValueError(f"margin_px must be >= 0, got {margin_px}")
        self._pg = _pygame()
        self.width_px = int(width_px)
        self.height_px = None if height_px is None else int(height_px)
        self.margin_px = int(margin_px)
        k = min(2.0, max(0.75, self.width_px / 600.0))
        self._cap_font = _font(int(round(22 * k)))
        self._small = _font(int(round(18 * k)))
        self._legend_items = self._make_legend()
        self._layout: Layout | None = None
        self._surface: Any = None
        self._overlay: Any = None  # walls and path (colour keyed)
        self._mask: Any = None  # sonar wedges: white = no change
        self._static_key: tuple | None = None
        self._caps: Any = None
        self._lut32 = pack_pixels(mass_lut())
        self._grid_codes: np.ndarray | None = None
        self._grid_img: np.ndarray | None = None
        self._grid_box: tuple[int, int, int, int] = (0, 0, 0, 0)  # y0, y1, x0, x1 on the canvas
        self._grid_counts: tuple[np.ndarray, np.ndarray] = (np.zeros(0, int), np.zeros(0, int))
        self._grid_lines: tuple[np.ndarray, np.ndarray] | None = None
        self._path_n = 0
        self._path_last: tuple[float, float] | None = None
        self._mask_rect: Any = None
        self._rgb_surface: Any = None

    # -- geometry ---------------------------------------------------------------------------------
    @property
    def size(self) -> tuple[int, int] | None:
        """(width, height) of the canvas in pixels; None until the first draw when the height
        comes from the arena's aspect."""
        if self._layout is not None:
            return self._layout.size
        return None if self.height_px is None else (self.width_px, self.height_px)

    @property
    def plot_rect(self) -> tuple[int, int, int, int]:
        """(x, y, w, h) in pixels of the plot area (the arena plus a 2 % margin)."""
        return self._need_layout().plot

    @property
    def scale_px_per_m(self) -> float:
        """Pixels per metre in the plot."""
        return self._need_layout().scale

    def world_to_px(self, x_m: np.ndarray | float, y_m: np.ndarray | float
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Pixel (column, row) of world points (metres), continuous: the point lies in pixel
        ``(floor(col), floor(row))`` of the frame, i.e. ``frame[floor(row), floor(col)]``. Valid
        once a frame has been drawn (or :meth:`prepare` called)."""
        return self._need_layout().to_px(x_m, y_m)

    def _need_layout(self) -> Layout:
        if self._layout is None:
            raise RuntimeError("no layout yet: draw a frame (or call prepare(view)) first")
        return self._layout

    def prepare(self, view: FrameView) -> None:
        """Lay out the canvas and build the static layers for ``view`` (draw does it too)."""
        self._ensure_static(view)

    # -- static layers ----------------------------------------------------------------------------
    def _make_legend(self) -> list[tuple[Any, Any]]:
        """(icon, label) surfaces of the legend."""
        pg = self._pg
        small = self._small
        lh = small.get_linesize()
        sw = max(8, lh - 2)  # swatch size

        def blank(w: int) -> Any:
            s = pg.Surface((w, sw))
            s.fill(BACKGROUND_RGB)
            return s

        def swatch(rgb: RGB) -> Any:
            s = blank(sw)
            s.fill(rgb)
            pg.draw.rect(s, FRAME_RGB, (0, 0, sw, sw), 1)
            return s

        def line(rgb: RGB) -> Any:
            s = blank(2 * sw)
            pg.draw.line(s, rgb, (0, sw // 2), (2 * sw - 1, sw // 2), 2)
            return s

        c, r = (sw // 2, sw // 2), sw // 2 - 1
        robot, start, goal = blank(sw), blank(sw), blank(sw)
        pg.draw.circle(robot, ROBOT_RGB, c, r)
        pg.draw.circle(robot, ROBOT_EDGE_RGB, c, r, 1)
        pg.draw.circle(start, START_RGB, c, r)
        _draw_goal(pg, goal, c, r)
        wedge = blank(2 * sw)
        pg.draw.polygon(wedge, BEAM_TINT, [(0, sw // 2), (2 * sw - 1, 0), (2 * sw - 1, sw - 1)])
        pg.draw.line(wedge, ECHO_RGB, (2 * sw - 2, 0), (2 * sw - 2, sw - 1), 2)
        no_echo = blank(2 * sw)
        for k in range(0, sw, 3):  # the dotted arc of a reading without echo
            no_echo.set_at((2 * sw - 3, k), NO_ECHO_RGB)
            no_echo.set_at((2 * sw - 4, k), NO_ECHO_RGB)

        def ramp(cols: list[RGB]) -> Any:
            # A small colour bar: what the shade of a cell means.
            s = blank(3 * sw)
            w = 3 * sw
            for x in range(w):
                t = x / (w - 1) * (len(cols) - 1)
                i = min(int(t), len(cols) - 2)
                f = t - i
                c = tuple(int(round(a + (b - a) * f)) for a, b in zip(cols[i], cols[i + 1],
                                                                          strict=True))
                pg.draw.line(s, c, (x, 0), (x, sw - 1))
            pg.draw.rect(s, FRAME_RGB, (0, 0, w, sw), 1)
            return s

        if self.layer == "masses":
            cells = [(ramp([EMPTY_RGB, UNKNOWN_RGB, OBSTACLE_RGB]),
                      "shade = strength of belief: empty / unknown / obstacle")]
        elif self.layer == "betp":
            cells = [(ramp([EMPTY_RGB, OBSTACLE_RGB]), "BetP(O) from 0 to 1")]
        else:
            cells = [(swatch(EMPTY_RGB), "empty"), (swatch(OBSTACLE_RGB), "obstacle"),
                     (swatch(UNKNOWN_RGB), "unknown (decided)")]
        items = [
            *cells, (line(WALL_RGB), "wall"), (line(PATH_RGB), "path"),
            (robot, "robot"), (wedge, "echo"), (no_echo, "no echo"), (start, "start"),
            (goal, "goal"),
        ]
        return [(icon, small.render(text, True, TEXT_RGB, BACKGROUND_RGB)) for icon, text in items]

    def _ensure_static(self, view: FrameView) -> None:
        pg = self._pg
        arena = (float(view.arena_size_m[0]), float(view.arena_size_m[1]))
        origin = tuple(float(v) for v in getattr(view, "arena_origin_m", (0.0, 0.0)))
        g = view.grid
        geom = (tuple(g.shape), float(g.cell_size_m), float(g.x_min_m), float(g.y_min_m))
        caps = view.caps
        same_caps = caps is self._caps or (
            self._caps is not None and len(caps) == len(self._caps)
            and np.array_equal(caps.a, self._caps.a) and np.array_equal(caps.b, self._caps.b)
            and np.array_equal(caps.radius, self._caps.radius))
        key = (arena, origin, geom)
        if same_caps and key == self._static_key:
            return
        if (self._layout is None or arena != self._layout.arena_m
                or origin != self._layout.origin_m):
            height = self.height_px if self._layout is None else self._layout.size[1]
            widths = [i.get_width() + 3 + t.get_width() for i, t in self._legend_items]
            self._layout = Layout(self.width_px, height, self.margin_px, arena,
                                   self._cap_font, self._small, widths, origin_m=origin)
        lay = self._layout
        if self._surface is None or self._surface.get_size() != lay.size:
            self._surface = pg.Surface(lay.size, 0, 32, (0xFF0000, 0xFF00, 0xFF, 0))
        self._draw_chrome(self._surface)
        self._caps = caps
        self._build_overlay(view)
        _, _, pw, ph = lay.plot
        self._mask = pg.Surface((pw, ph), 0, 32, (0xFF0000, 0xFF00, 0xFF, 0))
        self._mask.fill((255, 255, 255))
        self._mask_rect = None
        self._grid_geometry(g)
        self._grid_codes = None
        self._static_key = key

    def _draw_chrome(self, surf: Any) -> None:
        """Page background, axes box, ticks in metres, axis titles and the legend."""
        pg = self._pg
        lay = self._layout
        assert lay is not None
        surf.fill(BACKGROUND_RGB)
        small = self._small
        px, py, pw, ph = lay.plot
        pg.draw.rect(surf, FRAME_RGB, (px - 1, py - 1, pw + 2, ph + 2), 1)
        w_m, h_m = lay.arena_m
        x0, y0 = lay.origin_m
        label_w = small.size("00.0")[0] + 8
        step = max(tick_step(w_m, max(1, int(pw // max(40, 1.6 * label_w)))),
                   tick_step(h_m, max(1, int(ph // 40))))
        tl = lay.tick_len
        # Ticks at the multiples of the step inside the arena (from 0 when it starts at 0).
        for v in step * np.arange(math.ceil(x0 / step - 1e-9), (x0 + w_m) / step + 1e-9):
            c = int(round(float(lay.to_px(v, 0.0)[0])))
            pg.draw.line(surf, FRAME_RGB, (c, py + ph), (c, py + ph + tl))
            t = small.render(format_tick(v, step), True, TEXT_RGB, BACKGROUND_RGB)
            surf.blit(t, (c - t.get_width() // 2, py + ph + tl + 3))
        for v in step * np.arange(math.ceil(y0 / step - 1e-9), (y0 + h_m) / step + 1e-9):
            r = int(round(float(lay.to_px(0.0, v)[1])))
            pg.draw.line(surf, FRAME_RGB, (px - 1 - tl, r), (px - 1, r))
            t = small.render(format_tick(v, step), True, TEXT_RGB, BACKGROUND_RGB)
            surf.blit(t, (px - tl - 4 - t.get_width(), r - t.get_height() // 2))
        lh = lay.line_h
        xt = small.render("x (m)", True, TEXT_RGB, BACKGROUND_RGB)
        xt_y = py + ph + tl + 3 + lh + 2
        surf.blit(xt, (px + pw // 2 - xt.get_width() // 2, xt_y))
        yt = pg.transform.rotate(small.render("y (m)", True, TEXT_RGB, BACKGROUND_RGB), 90)
        surf.blit(yt, (lay.margin_px, py + ph // 2 - yt.get_height() // 2))
        top = xt_y + lh + 6
        for (icon, text), (x, row) in zip(self._legend_items, lay.legend, strict=True):
            y = top + row * (lh + 4)
            if y + lh > lay.size[1]:
                break  # no room left on a small canvas
            surf.blit(icon, (x, y + (lh - icon.get_height()) // 2))
            surf.blit(text, (x + icon.get_width() + 3, y + (lh - text.get_height()) // 2 + 1))

    def _build_overlay(self, view: FrameView) -> None:
        """Walls (centre lines; posts as discs) on a colour-keyed layer the size of the plot;
        the path is added to it by :meth:`_update_path`."""
        pg = self._pg
        lay = self._layout
        assert lay is not None
        px, py, pw, ph = lay.plot
        ov = pg.Surface((pw, ph), 0, 32, (0xFF0000, 0xFF00, 0xFF, 0))
        ov.fill(_KEY_RGB)
        ov.set_colorkey(_KEY_RGB)
        caps = view.caps
        if len(caps):
            ax, ay = lay.to_px(caps.a[:, 0], caps.a[:, 1])
            bx, by = lay.to_px(caps.b[:, 0], caps.b[:, 1])
            pts = np.stack([ax - px, ay - py, bx - px, by - py], axis=1)
            post = np.all(caps.a == caps.b, axis=1)
            width = 2 if lay.scale >= 20.0 else 1
            for (a0, a1, b0, b1), is_post, r in zip(pts.tolist(), post.tolist(),
                                                    caps.radius.tolist(), strict=True):
                if is_post:
                    pg.draw.circle(ov, WALL_RGB, (round(a0), round(a1)),
                                   max(2, int(round(r * lay.scale))))
                else:
                    pg.draw.line(ov, WALL_RGB, (round(a0), round(a1)), (round(b0), round(b1)),
                                 width)
        self._overlay = ov
        self._path_n = 0
        self._path_last = None

    def _grid_geometry(self, g: Any) -> None:
        """Pixel extent of each grid column (left to right) and row (top to bottom, i.e. from the
        last row), cut at the plot's edges, and where the cell lines go (cells >= 6 px)."""
        lay = self._layout
        assert lay is not None
        px, py, pw, ph = lay.plot
        ny, nx = g.shape
        cs = float(g.cell_size_m)
        cx, _ = lay.to_px(g.x_min_m + cs * np.arange(nx + 1), 0.0)
        _, ry = lay.to_px(0.0, g.y_min_m + cs * np.arange(ny + 1))
        ex = np.clip(np.rint(cx).astype(np.int64), px, px + pw)
        ey = np.clip(np.rint(ry[::-1]).astype(np.int64), py, py + ph)  # top edge first
        self._grid_box = (int(ey[0]), int(ey[-1]), int(ex[0]), int(ex[-1]))
        self._grid_counts = (np.diff(ex), np.diff(ey))
        self._grid_lines = None
        if cs * lay.scale >= 6.0:
            # A line on each cell edge: the first pixel column (row) right of (below) it, the
            # closing edges just outside the grid; only those inside the plot.
            cols = np.rint(cx).astype(np.int64)
            rows = np.rint(ry).astype(np.int64)
            cols = cols[(cols >= px) & (cols < px + pw)]
            rows = rows[(rows >= py) & (rows < py + ph)]
            self._grid_lines = (rows, cols)

    # -- per frame --------------------------------------------------------------------------------
    def _pixels(self) -> tuple[Any, np.ndarray]:
        """(buffer, (H, W) uint32 view) of the canvas's pixels; delete both before blitting."""
        surf = self._surface
        buf = surf.get_buffer()
        w, h = surf.get_size()
        v = np.frombuffer(buf, dtype=np.uint32).reshape(h, surf.get_pitch() // 4)[:, :w]
        return buf, v

    def _paint_grid(self, g: Any) -> None:
        """The plot background, the grid's colours and the cell lines, into the canvas."""
        lay = self._layout
        assert lay is not None
        codes = layer_codes(g.masses, self.layer)
        if self._grid_img is None or self._grid_codes is None or not np.array_equal(
                codes, self._grid_codes):
            counts_x, counts_y = self._grid_counts
            img = np.repeat(self._lut32[codes[::-1]], counts_x, axis=1)
            self._grid_img = np.repeat(img, counts_y, axis=0)
            self._grid_codes = codes
        px, py, pw, ph = lay.plot
        y0, y1, x0, x1 = self._grid_box
        buf, v = self._pixels()
        try:
            v[py:py + ph, px:px + pw] = _BG32
            if y1 > y0 and x1 > x0:
                v[y0:y1, x0:x1] = self._grid_img
            if self._grid_lines is not None:
                rows, cols = self._grid_lines
                gy0, gy1 = max(py, y0), min(py + ph, y1 + 1)
                gx0, gx1 = max(px, x0), min(px + pw, x1 + 1)
                v[gy0:gy1, cols[(cols >= gx0) & (cols < gx1)]] = _GRIDLINE32
                v[rows[(rows >= gy0) & (rows < gy1)], gx0:gx1] = _GRIDLINE32
        finally:
            del v, buf

    def _draw_beams(self, surf: Any, view: FrameView) -> None:
        pg = self._pg
        lay = self._layout
        assert lay is not None
        px, py, _, _ = lay.plot
        poses = np.asarray(view.sonar_poses, dtype=float).reshape(-1, 3)
        ranges = np.asarray(view.ranges_m, dtype=float).reshape(-1)
        n = min(len(poses), len(ranges))
        poses, ranges = poses[:n], ranges[:n]
        ok = np.all(np.isfinite(poses), axis=1) & ~np.isnan(ranges) & (ranges > 0)
        poses, ranges = poses[ok], ranges[ok]
        if len(ranges) == 0:
            return
        rmax = float(view.max_range_m)
        half = 0.5 * float(view.divergence_rad)
        echo = np.isfinite(ranges) & (ranges < rmax)
        if np.any(echo):
            # Echo: a wedge of the beam's opening to the measured range (filtering what is under
            # it), and its far arc.
            p, r = poses[echo], ranges[echo]
            ang = p[:, 2:3] + _ARC_T[None, :] * half
            arx, ary = lay.to_px(p[:, 0:1] + r[:, None] * np.cos(ang),
                                 p[:, 1:2] + r[:, None] * np.sin(ang))
            ox, oy = lay.to_px(p[:, 0], p[:, 1])
            arcs = np.stack([arx, ary], axis=2)  # (m, k, 2) canvas px
            wedges = np.concatenate([np.stack([ox, oy], axis=1)[:, None, :], arcs], axis=1)
            wedges -= (px, py)
            mask = self._mask
            if self._mask_rect is not None:
                _fill(mask, self._mask_rect, 0xFFFFFF)
            rect = None
            for wedge in wedges.tolist():
                box = pg.draw.polygon(mask, BEAM_TINT, wedge)
                rect = box if rect is None else rect.union(box)
            rect = rect.clip(mask.get_rect())
            surf.blit(mask, (px + rect.x, py + rect.y), rect, special_flags=pg.BLEND_RGB_MULT)
            self._mask_rect = rect
            for arc in arcs.tolist():
                pg.draw.lines(surf, ECHO_RGB, False, arc, 2)
        if not np.all(echo):
            # No echo: only a dotted arc at the maximum range, no line from the sonar, so that
            # a reading that found nothing does not look like a ray that hit something.
            p = poses[~echo]
            n_dots = max(3, int(rmax * 2.0 * half * lay.scale / 5.0))  # a dot every ~5 px
            t = np.linspace(-1.0, 1.0, n_dots)
            ang = p[:, 2:3] + t[None, :] * half
            dx, dy = lay.to_px(p[:, 0:1] + rmax * np.cos(ang), p[:, 1:2] + rmax * np.sin(ang))
            for x, y in zip(dx.ravel().tolist(), dy.ravel().tolist(), strict=True):
                pg.draw.rect(surf, NO_ECHO_RGB, (int(x), int(y), 2, 2))

    def _update_path(self, view: FrameView) -> None:
        """Draw the new part of the path on the overlay (all of it again if it changed)."""
        lay = self._layout
        assert lay is not None
        tr = np.asarray(view.trace, dtype=float).reshape(-1, 2)
        tr = tr[np.all(np.isfinite(tr), axis=1)]
        n = len(tr)
        if self._path_n and (n < self._path_n or
                             tuple(tr[self._path_n - 1].tolist()) != self._path_last):
            self._build_overlay(view)  # a new or rewritten trace: start again
        start = max(0, self._path_n - 1)
        if n - start >= 2:
            px, py, _, _ = lay.plot
            x, y = lay.to_px(tr[start:, 0], tr[start:, 1])
            pts = np.stack([x - px, y - py], axis=1).tolist()
            self._pg.draw.lines(self._overlay, PATH_RGB, False, pts, 2)
        if n:
            self._path_n = n
            self._path_last = tuple(tr[-1].tolist())

    def _draw_estimated_path(self, surf: Any, view: FrameView) -> None:
        """The path the robot believes it drove (``estimated_trace``, when the view has one:
        a simulation whose localization is not the truth), over the true one."""
        est = getattr(view, "estimated_trace", None)
        if est is None:
            return
        tr = np.asarray(est, dtype=float).reshape(-1, 2)
        tr = tr[np.all(np.isfinite(tr), axis=1)]
        if len(tr) >= 2:
            lay = self._layout
            assert lay is not None
            x, y = lay.to_px(tr[:, 0], tr[:, 1])
            self._pg.draw.lines(surf, ESTIMATE_RGB, False, np.stack([x, y], axis=1).tolist(), 1)

    def _draw_scan(self, surf: Any, view: FrameView) -> None:
        """The laser's last returns (``laser``, a ``robosim.sim.scanning.LaserRig``, when the
        view has one), a dot each where the robot believed it was."""
        rig = getattr(view, "laser", None)
        if rig is None:
            return
        r = np.asarray(rig.ranges_m, dtype=float)
        ok = np.isfinite(r)
        x0, y0, th = rig.pose
        if not (np.any(ok) and math.isfinite(x0) and math.isfinite(y0) and math.isfinite(th)):
            return
        lay = self._layout
        assert lay is not None
        a = th + np.asarray(rig.laser.angles_rad)[ok]
        x, y = lay.to_px(x0 + r[ok] * np.cos(a), y0 + r[ok] * np.sin(a))
        for p in np.stack([x, y], axis=1).tolist():
            self._pg.draw.circle(surf, LASER_RGB, p, 1)

    def _draw_robot(self, surf: Any, view: FrameView) -> None:
        pg = self._pg
        lay = self._layout
        assert lay is not None
        x, y, h = (float(v) for v in view.pose)
        # A robot of one's own (``footprint_m``, robot frame), else the Pioneer 2 DX.
        local = getattr(view, "footprint_m", None)
        local = pioneer.FOOTPRINT_M if local is None else np.asarray(local, dtype=float)
        c, si = np.cos(h), np.sin(h)
        fp = np.stack([x + c * local[:, 0] - si * local[:, 1],
                       y + si * local[:, 0] + c * local[:, 1]], axis=1)
        fx, fy = lay.to_px(fp[:, 0], fp[:, 1])
        poly = np.stack([fx, fy], axis=1).tolist()
        pg.draw.polygon(surf, ROBOT_RGB, poly)
        pg.draw.polygon(surf, ROBOT_EDGE_RGB, poly, 1)
        nose = float(local[:, 0].max())
        cx, cy = lay.to_px(x, y)
        hx, hy = lay.to_px(x + nose * math.cos(h), y + nose * math.sin(h))
        pg.draw.line(surf, ROBOT_EDGE_RGB, (float(cx), float(cy)), (float(hx), float(hy)),
                     2 if lay.scale >= 20 else 1)

    def _draw_movers(self, surf: Any, view: FrameView) -> None:
        """The movers (the view's optional ``mover_caps``): discs filled, boxes (four sides
        in a row, zero radius) as filled polygons."""
        caps = getattr(view, "mover_caps", None)
        if caps is None or len(caps) == 0:
            return
        pg, lay = self._pg, self._layout
        assert lay is not None
        ax, ay = lay.to_px(caps.a[:, 0], caps.a[:, 1])
        disc = np.all(caps.a == caps.b, axis=1)
        for i in np.flatnonzero(disc):
            pg.draw.circle(surf, MOVER_RGB, (round(float(ax[i])), round(float(ay[i]))),
                           max(2, round(float(caps.radius[i]) * lay.scale)))
        sides = np.flatnonzero(~disc)
        for k in range(0, len(sides) - 3, 4):
            poly = [(float(ax[j]), float(ay[j])) for j in sides[k:k + 4]]
            pg.draw.polygon(surf, MOVER_RGB, poly)

    def _draw_robots(self, surf: Any, view: FrameView) -> None:
        """The further robots (the view's optional ``robots``, each with ``pose``,
        ``footprint_m``, ``trace`` and ``goal_xy``): path, goal and body, in their colour."""
        pg, lay = self._pg, self._layout
        assert lay is not None
        rad = max(4, int(round(0.17 * lay.scale)))
        for r in getattr(view, "robots", None) or ():
            tr = np.asarray(r.trace, dtype=float).reshape(-1, 2)
            if len(tr) >= 2:
                x, y = lay.to_px(tr[:, 0], tr[:, 1])
                pg.draw.lines(surf, OTHER_PATH_RGB, False, np.stack([x, y], axis=1).tolist(), 1)
            gx, gy = lay.to_px(r.goal_xy[0], r.goal_xy[1])
            g = (round(float(gx)), round(float(gy)))
            pg.draw.circle(surf, OTHER_ROBOT_RGB, g, rad, 1)
            pg.draw.line(surf, OTHER_ROBOT_RGB, (g[0] - rad, g[1]), (g[0] + rad, g[1]), 1)
            pg.draw.line(surf, OTHER_ROBOT_RGB, (g[0], g[1] - rad), (g[0], g[1] + rad), 1)
            x, y, h = (float(v) for v in r.pose)
            local = np.asarray(r.footprint_m, dtype=float)
            c, si = math.cos(h), math.sin(h)
            fx, fy = lay.to_px(x + c * local[:, 0] - si * local[:, 1],
                               y + si * local[:, 0] + c * local[:, 1])
            poly = np.stack([fx, fy], axis=1).tolist()
            pg.draw.polygon(surf, OTHER_ROBOT_RGB, poly)
            pg.draw.polygon(surf, ROBOT_EDGE_RGB, poly, 1)
            nose = float(local[:, 0].max())
            cx, cy = lay.to_px(x, y)
            hx, hy = lay.to_px(x + nose * c, y + nose * si)
            pg.draw.line(surf, ROBOT_EDGE_RGB, (float(cx), float(cy)), (float(hx), float(hy)),
                         2 if lay.scale >= 20 else 1)

    def _draw_markers(self, surf: Any, view: FrameView) -> None:
        pg = self._pg
        lay = self._layout
        assert lay is not None
        rad = max(3, int(round(0.12 * lay.scale)))
        sx, sy = lay.to_px(view.start_xy[0], view.start_xy[1])
        pg.draw.circle(surf, START_RGB, (round(float(sx)), round(float(sy))), rad)
        gx, gy = lay.to_px(view.goal_xy[0], view.goal_xy[1])
        _draw_goal(pg, surf, (round(float(gx)), round(float(gy))), max(4, int(1.4 * rad)))

    def _draw_caption(self, surf: Any, view: FrameView) -> None:
        lay = self._layout
        assert lay is not None
        m, top = lay.margin_px, lay.caption_y
        surf.fill(BACKGROUND_RGB, (0, top, lay.size[0], lay.caption_h))
        name = str(view.name)
        t_s, step = float(view.time_s), int(view.step)
        rest = (f"   t = {t_s:.1f} s   step {step}   rule {view.rule}   "
                f"controller {view.controller_name}")
        outcome = f"   {view.outcome}" if view.outcome else ""
        room = lay.size[0] - 2 * m
        f = self._cap_font
        if f.size(name + rest + outcome)[0] > room:  # too long: smaller, compact, cut the name
            f = self._small
            if f.size(name + rest + outcome)[0] > room:
                rest = f"  t={t_s:.1f}s  step {step}  {view.rule}/{view.controller_name}"
                outcome = outcome.replace("   ", "  ")
            while len(name) > 1 and f.size(name + rest + outcome)[0] > room:
                name = name[:-2] + "\u2026"
        t = f.render(name + rest, True, TEXT_RGB, BACKGROUND_RGB)
        surf.blit(t, (m, top))
        if outcome:
            o = f.render(outcome, True, OUTCOME_RGB.get(str(view.outcome), TEXT_RGB),
                         BACKGROUND_RGB)
            surf.blit(o, (m + t.get_width(), top))

    def draw(self, view: FrameView) -> np.ndarray:
        """The frame for ``view``: RGB ``(H, W, 3)`` uint8, row 0 at the top (a new array)."""
        self._ensure_static(view)
        lay = self._layout
        assert lay is not None
        surf = self._surface
        px, py, pw, ph = lay.plot
        self._paint_grid(view.grid)
        surf.set_clip((px, py, pw, ph))
        try:
            self._draw_beams(surf, view)
            self._update_path(view)
            surf.blit(self._overlay, (px, py))
            self._draw_scan(surf, view)
            self._draw_estimated_path(surf, view)
            self._draw_markers(surf, view)
            self._draw_movers(surf, view)
            self._draw_robots(surf, view)
            self._draw_robot(surf, view)
        finally:
            surf.set_clip(None)
        self._draw_caption(surf, view)
        return self._rgb()

    def _rgb(self) -> np.ndarray:
        """The canvas as a new RGB ``(H, W, 3)`` uint8 array (through a 24-bit surface whose
        bytes are R, G, B: one blit and one copy)."""
        w, h = self._surface.get_size()
        if self._rgb_surface is None or self._rgb_surface.get_size() != (w, h):
            masks = (0xFF, 0xFF00, 0xFF0000, 0) if sys.byteorder == "little" else (
                0xFF0000, 0xFF00, 0xFF, 0)
            self._rgb_surface = self._pg.Surface((w, h), 0, 24, masks)
        rs = self._rgb_surface
        rs.blit(self._surface, (0, 0))
        buf = rs.get_buffer()
        rows = None
        try:
            rows = np.frombuffer(buf, dtype=np.uint8).reshape(h, rs.get_pitch())
            out = rows[:, : 3 * w].reshape(h, w, 3).copy()
        finally:
            del rows, buf
        return out


_ARC_T = np.linspace(-1.0, 1.0, 7)  # points along a wedge's arc, in half-openings


def _fill(surf: Any, rect: Any, pixel: int) -> None:
    """Fill ``rect`` of a 32-bit surface with the raw ``pixel`` value (faster than fill)."""
    x, y, w, h = rect
    if w <= 0 or h <= 0:
        return
    buf = surf.get_buffer()  # the surface stays locked while buf or a view of it lives
    v = None
    try:
        v = np.frombuffer(buf, dtype=np.uint32).reshape(-1, surf.get_pitch() // 4)
        v[y:y + h, x:x + w] = pixel
    finally:
        del v, buf


_BG32 = int(pack_pixels(np.array(BACKGROUND_RGB)))
_GRIDLINE32 = int(pack_pixels(np.array(GRIDLINE_RGB)))


def _draw_goal(pg: Any, surf: Any, c: Sequence[int], r: int) -> None:
    """A target: a ring with a cross."""
    pg.draw.circle(surf, GOAL_RGB, c, r, 2)
    pg.draw.line(surf, GOAL_RGB, (c[0] - r, c[1]), (c[0] + r, c[1]), 1)
    pg.draw.line(surf, GOAL_RGB, (c[0], c[1] - r), (c[0], c[1] + r), 1)
