"""``robosim view WORLD``: the run in a live pygame window, drawn by the same renderer as the
recordings.

Keys: space pause / resume, → (or ``.``) one step while paused, ``+`` / ``-`` speed ×2 / ÷2
(control steps per drawn frame), ``m`` / ``b`` / ``d`` (or ``1`` / ``2`` / ``3``) the layer
(masses, BetP(O), decisions), ``q`` / Esc quit. A click on a cell shows its masses (to 4
decimals) in the status line. With ``--controller teleop`` the arrow keys or WASD drive the
robot while held (:mod:`robosim.control.teleop`), and ``1`` / ``2`` / ``3`` switch the layer.

Without a display (no ``DISPLAY``/``WAYLAND_DISPLAY`` on Linux, and no ``SDL_VIDEODRIVER``
chosen) :func:`display_available` says no and the command exits 2 with one line. Tests use SDL's
dummy driver (``SDL_VIDEODRIVER=dummy``) and post the key and mouse events.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from typing import Any

import numpy as np

from robosim.viz.colours import BACKGROUND_RGB, LAYERS, TEXT_RGB

#: Layer keys (``1`` / ``2`` / ``3`` as well: the ones free while driving with WASD).
LAYER_KEYS = {"m": "masses", "b": "betp", "d": "decisions", "1": "masses", "2": "betp",
              "3": "decisions"}
#: The keys that drive a ``teleop`` controller (arrows or WASD), by pygame's key names.
DRIVE_KEYS = {"up": "forward", "w": "forward", "down": "back", "s": "back", "left": "left",
              "a": "left", "right": "right", "d": "right"}
#: Drawn frames per second (the simulation advances ``speed`` control steps per frame).
FPS = 20


def display_available() -> tuple[bool, str]:
    """(whether a window can open, why not). An explicit ``SDL_VIDEODRIVER`` is trusted (e.g.
    ``dummy`` in tests); on Linux a window needs ``DISPLAY`` or ``WAYLAND_DISPLAY``."""
    if os.environ.get("SDL_VIDEODRIVER"):
        return True, ""
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        return False, ("view: no display (DISPLAY and WAYLAND_DISPLAY are unset); use "
                       "`robosim run WORLD --html run.html` for a replay in a browser")
    return True, ""


class Viewer:
    """A live window over a :class:`~robosim.sim.simulation.Simulation`. ``on_frame(viewer, i)``
    is called before frame ``i`` handles its events (tests post events there)."""

    def __init__(self, sim: Any, *, width_px: int = 700, layer: str = "masses",
                 speed: int = 1) -> None:
        if layer not in LAYERS:
            raise ValueError(f"layer: expected one of {LAYERS}, got {layer!r}")
        if not os.environ.get("SDL_VIDEODRIVER"):
            # The renderer would otherwise pick the dummy driver: choose the real one.
            os.environ["SDL_VIDEODRIVER"] = "wayland" if os.environ.get(
                "WAYLAND_DISPLAY") and not os.environ.get("DISPLAY") else (
                "x11" if sys.platform.startswith("linux") else "")
            if not os.environ["SDL_VIDEODRIVER"]:
                del os.environ["SDL_VIDEODRIVER"]
        from robosim.viz.renderer import Renderer, _font, _pygame

        self.pg = _pygame()
        self.sim = sim
        self.renderer = Renderer(width_px=width_px, layer=layer)
        self.paused = False
        self.speed = int(speed)
        self.selected: tuple[int, int] | None = None
        self.status = ""
        self.running = True
        self._font = _font(18)
        frame = self.renderer.draw(sim)
        self._status_h = self._font.get_linesize() + 8
        self.pg.display.init()
        self.screen = self.pg.display.set_mode((frame.shape[1], frame.shape[0] + self._status_h))
        self.pg.display.set_caption(f"robosim view: {sim.name}")
        self._frame = frame

    @property
    def layer(self) -> str:
        return self.renderer.layer

    def set_layer(self, layer: str) -> None:
        """Switch what the grid shows; the legend is rebuilt for it."""
        r = self.renderer
        r.layer = layer
        r._legend_items = r._make_legend()
        lay = r._layout
        if lay is not None:  # the layers' legends differ in length: lay the new one out
            from robosim.viz.layout import flow_row

            widths = [i.get_width() + 3 + t.get_width() for i, t in r._legend_items]
            lay.legend = flow_row(widths, *lay.legend_x, lay.legend_gap)
        r._static_key = None  # redraw the chrome (legend) and the grid
        r._grid_codes = None

    def cell_at(self, col_px: float, row_px: float) -> tuple[int, int] | None:
        """(row, col) of the grid cell under a window pixel, or None."""
        lay = self.renderer._need_layout()
        px, py, _, ph = lay.plot
        x = lay.view_m[0] + (col_px - px) / lay.scale
        y = lay.view_m[1] + (py + ph - row_px) / lay.scale
        g = self.sim.grid
        r, c = g.cell_of(x, y)
        return (int(r), int(c)) if bool(g.inside(r, c)) else None

    def cell_text(self, cell: tuple[int, int]) -> str:
        """The selected cell's masses, 4 decimals (the grid's own values)."""
        r, c = cell
        me, mo, mu = (float(v) for v in self.sim.grid.masses[r, c])
        return (f"cell ({r}, {c}): m_E {me:.4f}  m_O {mo:.4f}  m_U {mu:.4f}  "
                f"BetP(O) {mo + 0.5 * mu:.4f}")

    def _drive(self, ev: Any) -> bool:
        """A drive key pressed or released, given to a ``teleop`` controller: whether it was."""
        ctl = self.sim.controller
        if not getattr(ctl, "teleop", False) or ev.type not in (self.pg.KEYDOWN, self.pg.KEYUP):
            return False
        direction = DRIVE_KEYS.get(self.pg.key.name(ev.key))
        if direction is None:
            return False
        (ctl.press if ev.type == self.pg.KEYDOWN else ctl.release)(direction)
        return True

    def handle(self, ev: Any) -> None:
        pg = self.pg
        if self._drive(ev):
            return
        if ev.type == pg.QUIT:
            self.running = False
        elif ev.type == pg.KEYDOWN:
            key = ev.unicode.lower() if getattr(ev, "unicode", "") else ""
            if ev.key in (pg.K_ESCAPE, pg.K_q):
                self.running = False
            elif ev.key == pg.K_SPACE:
                self.paused = not self.paused
            elif ev.key in (pg.K_RIGHT, pg.K_PERIOD):
                self.paused = True
                self.sim.advance()
            elif key == "+" or ev.key in (pg.K_PLUS, pg.K_EQUALS, pg.K_KP_PLUS):
                self.speed = min(64, self.speed * 2)
            elif key == "-" or ev.key in (pg.K_MINUS, pg.K_KP_MINUS):
                self.speed = max(1, self.speed // 2)
            else:
                name = pg.key.name(ev.key)
                if name in LAYER_KEYS:
                    self.set_layer(LAYER_KEYS[name])
        elif ev.type == pg.MOUSEBUTTONDOWN and ev.button == 1:
            self.selected = self.cell_at(*ev.pos)

    def draw(self) -> None:
        pg = self.pg
        frame = self.renderer.draw(self.sim)
        self._frame = frame
        surf = pg.surfarray.make_surface(np.ascontiguousarray(frame.transpose(1, 0, 2)))
        self.screen.fill(BACKGROUND_RGB)
        self.screen.blit(surf, (0, 0))
        state = "paused" if self.paused else f"speed x{self.speed}"
        if self.sim.outcome is not None:
            state = f"ended: {self.sim.outcome}"
        cell = self.cell_text(self.selected) if self.selected else "click a cell for its masses"
        self.status = f"{state} | layer {self.layer} | {cell}"
        teleop = getattr(self.sim.controller, "teleop", False)
        keys = ("arrows/WASD drive, 1/2/3, space, +/-, q" if teleop
                else "space, \u2192, +/-, m/b/d, q")
        t = self._font.render(f"{self.status}   ({keys})", True, TEXT_RGB, BACKGROUND_RGB)
        self.screen.blit(t, (6, frame.shape[0] + 4))
        pg.display.flip()

    def loop(self, *, max_frames: int | None = None,
             on_frame: Callable[[Viewer, int], None] | None = None) -> None:
        """Run until quit (or ``max_frames`` frames); the simulation stops advancing at its end
        but the window stays until quit."""
        clock = self.pg.time.Clock()
        i = 0
        while self.running and (max_frames is None or i < max_frames):
            if on_frame is not None:
                on_frame(self, i)
            for ev in self.pg.event.get():
                self.handle(ev)
            if not self.running:
                break
            if not self.paused:
                for _ in range(self.speed):
                    self.sim.advance()
            self.draw()
            if max_frames is None:
                clock.tick(FPS)
            i += 1
        self.pg.display.quit()


def view(world: Any, *, width_px: int = 700, layer: str = "masses",
         max_frames: int | None = None) -> int:
    """Open the window over a new simulation of ``world``; exit status (2 without a display)."""
    ok, why = display_available()
    if not ok:
        print(f"robosim: error: {why}", file=sys.stderr)
        return 2
    from robosim.sim.simulation import Simulation

    v = Viewer(Simulation(world), width_px=width_px, layer=layer)
    v.loop(max_frames=max_frames)
    return 0


__all__ = ["Viewer", "display_available", "view"]
