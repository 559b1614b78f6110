"""A live pygame window that shows RGB frames (what :class:`~robosim.viz.renderer.Renderer`
draws) as they come, at most ``fps`` a second: the ``"human"`` render mode of ``robosim.gym``.

Where no display exists, opening one fails at once with a :class:`~robosim.errors.UsageError`
that says so, instead of later inside SDL. A video driver the user chose (``SDL_VIDEODRIVER``)
is used as given: ``SDL_VIDEODRIVER=dummy`` opens an invisible window, as it does for every
pygame program (Gymnasium's own checks of ``"human"`` modes run that way on headless machines).
"""

from __future__ import annotations

import os
import sys
import warnings
from typing import Any

import numpy as np

from robosim.errors import UsageError

__all__ = ["Window", "display_problem"]


def display_problem() -> str | None:
    """Why no window can open here, or ``None`` when one may: a Linux or BSD session with
    neither ``DISPLAY`` (X11) nor ``WAYLAND_DISPLAY`` set and no video driver chosen."""
    from robosim.viz.renderer import dummy_video_set_here

    driver = None if dummy_video_set_here() else os.environ.get("SDL_VIDEODRIVER")
    if driver:
        return None  # the user's choice: SDL reports a driver it cannot open
    unix_desktop = sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd"))
    if unix_desktop and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return ("no display: DISPLAY and WAYLAND_DISPLAY are unset (use render_mode='rgb_array', "
                "or SDL_VIDEODRIVER=dummy for an invisible window)")
    return None


class Window:
    """A pygame window titled ``title`` showing one frame after another, at most ``fps``
    frames a second (s^-1; the simulation's control rate shows it in real time). The window
    takes each frame's size. Closing it by hand hides it until the next frame."""

    def __init__(self, *, title: str, fps: float) -> None:
        problem = display_problem()
        if problem is not None:
            raise UsageError(f"render_mode='human': {problem}")
        from robosim.viz.renderer import dummy_video_set_here

        if dummy_video_set_here():
            # The off-screen renderer's headless default, not the user's: let SDL pick the
            # display's own driver (SDL reads the variable when the display starts).
            del os.environ["SDL_VIDEODRIVER"]
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        with warnings.catch_warnings():  # e.g. pkg_resources deprecation from pygame.pkgdata
            warnings.simplefilter("ignore")
            import pygame
        self._pg: Any = pygame
        try:
            pygame.display.init()
        except pygame.error as exc:
            raise UsageError(f"render_mode='human': cannot open a window: {exc}") from None
        self.title = title
        self.fps = float(fps)
        self._screen: Any = None
        self._clock = pygame.time.Clock()

    def show(self, frame: np.ndarray) -> None:
        """Show ``frame``, an RGB ``(H, W, 3)`` uint8 array, then wait out the frame's time."""
        pg = self._pg
        h, w = frame.shape[:2]
        if self._screen is None or self._screen.get_size() != (w, h):
            self._screen = pg.display.set_mode((w, h))
            pg.display.set_caption(self.title)
        image = pg.image.frombuffer(np.ascontiguousarray(frame).tobytes(), (w, h), "RGB")
        self._screen.blit(image, (0, 0))
        for event in pg.event.get():  # a window that is not pumped stops answering
            if event.type == pg.QUIT:
                self.close()
                return
        pg.display.flip()
        self._clock.tick(self.fps)

    def close(self) -> None:
        """Close the window (again: nothing)."""
        if self._screen is not None:
            self._pg.display.quit()
            self._screen = None
