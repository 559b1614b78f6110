"""The GIF coder: frames mapped to the renderer's fixed palette (compiled), only the changed
rectangle of each frame stored, written atomically."""

from __future__ import annotations

import math
import os
import struct
from typing import IO, Any

import numpy as np

from robosim._jit import njit
from robosim.atomic import AtomicWriter, check_frame

_TRANSPARENT = 255  # GIF palette index kept for "unchanged since the previous frame"
_MAX_DELAY_CS = 0xFFFF
_NO_PREV = np.zeros((0, 0), np.uint8)


# --- GIF colour mapping (compiled) --------------------------------------------------------------
# A pixel's colour is looked up by its 6-bit-per-channel bin in a table of 2**18 palette indices,
# filled lazily: a bin holding a palette colour maps to it exactly, any other bin to the palette
# colour nearest its centre. The same pass finds the rectangle that changed since the last frame.

_UNSET = 255  # a table entry not computed yet (255 is never a palette index)


def _bin_of(rgb: np.ndarray) -> np.ndarray:
    c = np.asarray(rgb, dtype=np.int64)
    return ((c[..., 0] >> 2) << 12) | ((c[..., 1] >> 2) << 6) | (c[..., 2] >> 2)


def _color_table(palette: np.ndarray) -> np.ndarray:
    """The lazy table for ``palette``: exact entries for the palette's own colours (the first
    wins when two share a bin), the rest unset."""
    lut = np.full(1 << 18, _UNSET, dtype=np.uint8)
    keys = _bin_of(palette)
    for i in range(len(palette) - 1, -1, -1):  # so that the first of a shared bin wins
        lut[keys[i]] = i
    return lut


@njit(cache=True)
def _nearest(pal, r, g, b):  # pragma: no cover - numba
    best, bi = 1 << 30, 0
    for i in range(pal.shape[0]):
        dr = r - np.int64(pal[i, 0])
        dg = g - np.int64(pal[i, 1])
        db = b - np.int64(pal[i, 2])
        d = 2 * dr * dr + 4 * dg * dg + 3 * db * db  # a rough perceptual weighting
        if d < best:
            best, bi = d, i
    return bi


@njit(cache=True)
def _index_frame(frame, lut, pal, prev, out):  # pragma: no cover - numba
    """Palette indices of ``frame (H, W, 3)`` into ``out (H, W)``; returns the changed rectangle
    ``(r0, r1, c0, c1)`` (inclusive) against ``prev`` (ignored unless ``(H, W)``), or r1 < 0."""
    h, w = out.shape
    compare = prev.shape[0] == h and prev.shape[1] == w
    r0, r1, c0, c1 = h, -1, w, -1
    for y in range(h):
        changed = False
        for x in range(w):
            r = np.int64(frame[y, x, 0])
            g = np.int64(frame[y, x, 1])
            b = np.int64(frame[y, x, 2])
            key = ((r >> 2) << 12) | ((g >> 2) << 6) | (b >> 2)
            i = lut[key]
            if i == 255:
                i = _nearest(pal, (r & 252) + 2, (g & 252) + 2, (b & 252) + 2)
                lut[key] = i
            out[y, x] = i
            if compare and i != prev[y, x]:
                changed = True
                if x < c0:
                    c0 = x
                if x > c1:
                    c1 = x
        if changed:
            if y < r0:
                r0 = y
            r1 = y
    return r0, r1, c0, c1


@njit(cache=True)
def _changed_block(idx, prev, r0, r1, c0, c1, transparent):  # pragma: no cover - numba
    """``idx[r0:r1+1, c0:c1+1]`` with the pixels equal to ``prev`` set to ``transparent``."""
    out = np.empty((r1 - r0 + 1, c1 - c0 + 1), np.uint8)
    for y in range(r0, r1 + 1):
        for x in range(c0, c1 + 1):
            v = idx[y, x]
            out[y - r0, x - c0] = transparent if v == prev[y, x] else v
    return out


def _check_palette(palette: np.ndarray) -> np.ndarray:
    pal = np.ascontiguousarray(palette, dtype=np.uint8).reshape(-1, 3)
    if not 1 <= len(pal) <= 255:
        raise ValueError(f"GIF palette: 1 to 255 colours (index 255 is reserved), got {len(pal)}")
    return pal


class GifWriter(AtomicWriter):
    """A streaming animated GIF: frames at ``fps`` (frames/s), colours mapped (nearest, no
    dithering) to ``palette`` ``(n <= 255, 3)`` uint8. ``loop`` is the GIF's loop count: 0 =
    repeat for ever (the default), None = play once.

    Frame delays are whole hundredths of a second; they are distributed so that the total time
    is right (at 30 fps: 3, 4, 3, 3, 4, ... cs), and at least 2 cs (browsers slow shorter delays
    down), so above 50 fps the GIF plays at 50 fps.
    """

    def __init__(self, path: str | os.PathLike, *, fps: float = 10.0, loop: int | None = 0,
                 palette: np.ndarray | None = None) -> None:
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be a finite number > 0, got {fps}")
        if loop is not None and not 0 <= int(loop) <= 0xFFFF:
            raise ValueError(f"loop must be in 0..65535, got {loop}")
        if palette is None:
            from robosim.viz.colours import gif_palette

            palette = gif_palette()
        pal = _check_palette(palette)  # before a file is created
        super().__init__(path)
        self.fps = float(fps)
        self.loop = None if loop is None else int(loop)
        self._palette = pal
        self._lut = _color_table(pal)
        self._fp: IO[bytes] | None = open(self.tmp_path, "wb")  # noqa: SIM115 - closed in finish
        self._size: tuple[int, int] | None = None
        self._prev: np.ndarray | None = None  # palette indices of the previous frame
        self._pending: list[Any] | None = None  # [data bytes, delay cs, transparent?]
        self._time_cs = 0  # total delay written or pending, cs
        self.frames_in = 0  # frames appended
        self.frames_out = 0  # GIF frames stored (identical successive frames merge)

    # -- encoding
    def _header(self, w: int, h: int) -> bytes:
        table = np.zeros((256, 3), np.uint8)
        table[: len(self._palette)] = self._palette
        out = b"GIF89a" + struct.pack("<HHBBB", w, h, 0xF7, 0, 0) + table.tobytes()
        if self.loop is not None:  # NETSCAPE2.0 loop count (0 = for ever); absent = play once
            out += b"\x21\xff\x0bNETSCAPE2.0\x03\x01" + struct.pack("<H", self.loop) + b"\x00"
        return out

    @staticmethod
    def _encode(idx: np.ndarray, x0: int, y0: int) -> bytes:
        """Image descriptor and LZW data of the palette-index block ``idx`` placed at (x0, y0)."""
        from PIL import GifImagePlugin, Image

        im = Image.fromarray(np.ascontiguousarray(idx))  # mode L: the indices as they are
        return b"".join(GifImagePlugin.getdata(im, (x0, y0)))

    def _delay(self) -> int:
        """Delay of the next frame, cs: keeps the total at ``frames * 100 / fps``."""
        n = self.frames_in
        return max(2, int(round(n * 100.0 / self.fps)) - self._time_cs)

    def _flush_pending(self) -> None:
        if self._pending is None:
            return
        data, delay, transparent = self._pending
        assert self._fp is not None
        # Graphic control extension: disposal 1 (leave in place), transparency flag, delay.
        packed = (1 << 2) | (1 if transparent else 0)
        self._fp.write(b"\x21\xf9\x04" + struct.pack("<BHB", packed, delay,
                                                    _TRANSPARENT if transparent else 0)
                       + b"\x00" + data)
        self.frames_out += 1
        self._pending = None

    def append(self, frame: np.ndarray) -> None:
        """Add one frame ``(H, W, 3)`` uint8; all frames must have the first one's size."""
        if self._done or self._finished or self._fp is None:
            raise ValueError("GIF writer is closed")
        f = check_frame(frame)
        h, w = f.shape[:2]
        if self._size is None:
            if w > 0xFFFF or h > 0xFFFF:
                raise ValueError(f"GIF frames are at most 65535 px a side, got {w} x {h}")
            self._size = (w, h)
            self._fp.write(self._header(w, h))
        elif (w, h) != self._size:
            raise ValueError(f"frame size {w} x {h} differs from the first frame's "
                             f"{self._size[0]} x {self._size[1]}")
        prev = self._prev
        idx = np.empty((h, w), np.uint8)
        r0, r1, c0, c1 = _index_frame(f, self._lut, self._palette,
                                      prev if prev is not None else _NO_PREV, idx)
        self.frames_in += 1
        delay = self._delay()
        if prev is None:
            self._pending = [self._encode(idx, 0, 0), delay, False]
        else:
            if r1 < 0:  # identical: show the previous frame longer
                assert self._pending is not None
                if self._pending[1] + delay <= _MAX_DELAY_CS:
                    self._pending[1] += delay
                    self._time_cs += delay
                    return
                r0 = r1 = c0 = c1 = 0  # a 1 x 1 transparent frame carries the delay
            self._flush_pending()
            block = _changed_block(idx, prev, r0, r1, c0, c1, _TRANSPARENT)
            self._pending = [self._encode(block, c0, r0), delay, True]
        self._time_cs += delay
        self._prev = idx

    def _finish(self) -> None:
        if self._size is None:
            raise ValueError(f"GIF {self.path}: no frames were appended")
        assert self._fp is not None
        self._flush_pending()
        self._fp.write(b"\x3b")  # trailer
        self._fp.close()
        self._fp = None
        self._prev = None

    def _cleanup(self) -> None:
        if self._fp is not None:
            self._fp.close()
            self._fp = None
        self._prev = None
        self._pending = None


