"""Recording frames to GIF, MP4 and PNG: streamed, and written atomically.

Frames are RGB ``(H, W, 3)`` uint8 arrays, row 0 at the top (what :class:`robosim.render.Renderer`
draws). Each writer streams frames to its encoder as they come (no writer keeps the frames; the
GIF writer keeps only the previous frame's palette indices, to encode what changed, and the last
encoded frame until its delay is known) and writes to a temporary file
beside the target (same folder, ``.<name>.tmp-<random><ext>``, the extension kept so the encoder
picks the format). :meth:`~_AtomicWriter.commit` moves it into place with ``os.replace``;
:meth:`~_AtomicWriter.abort` (on any exception, KeyboardInterrupt included) deletes it, leaving
nothing under the requested name and a file already there untouched.

- :class:`GifWriter`: a streaming GIF89a encoder on Pillow's LZW coder (neither imageio's v3
  pillow plugin nor Pillow's ``save_all`` stream: both hold every frame until the end; and they
  quantise each frame on its own, which is slow and large). Frames are mapped to one
  fixed global palette (by default :func:`robosim.render.gif_palette`, which holds every flat
  colour the renderer uses), and each frame after the first stores only the rectangle that
  changed, unchanged pixels in it transparent; a frame identical to the previous one lengthens
  the previous frame's delay instead of being stored.
- :class:`Mp4Writer`: H.264 (libx264, yuv420p) through imageio's ffmpeg plugin (imageio-ffmpeg
  ships the binary), frames piped to ffmpeg; odd frame sizes are padded to even.
- :class:`PngWriter`: one image (the final frame).
- :class:`Recording`: the three together, with decimation (``every``) and a progress bar.
"""

from __future__ import annotations

import contextlib
import math
import os
import secrets
import struct
import sys
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from numba import njit

__all__ = ["GifWriter", "Mp4Writer", "PngWriter", "Recording", "temp_path_for"]

_TRANSPARENT = 255  # GIF palette index kept for "unchanged since the previous frame"
_MAX_DELAY_CS = 0xFFFF
_NO_PREV = np.zeros((0, 0), np.uint8)


def temp_path_for(target: Path) -> Path:
    """A new, unused temporary path beside ``target``: ``.<name>.tmp-<hex><suffix>``; the file is
    created empty (exclusively) to reserve the name."""
    target = Path(target)
    while True:
        tmp = target.with_name(f".{target.name}.tmp-{secrets.token_hex(4)}{target.suffix}")
        try:
            with open(tmp, "xb"):
                return tmp
        except FileExistsError:  # pragma: no cover - 2**-32
            continue


def _fsync(path: Path) -> None:
    """Flush a file's data to the disk, so that the rename cannot expose an empty file after a
    crash; skipped where the file system does not support it."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDWR)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _check_frame(frame: np.ndarray) -> np.ndarray:
    f = np.asarray(frame)
    if f.ndim != 3 or f.shape[2] != 3 or f.dtype != np.uint8:
        raise ValueError(f"frame must be an (H, W, 3) uint8 RGB array, got {f.dtype} {f.shape}")
    if f.shape[0] < 1 or f.shape[1] < 1:
        raise ValueError(f"frame is empty: {f.shape}")
    return np.ascontiguousarray(f)


class _AtomicWriter:
    """Base of the writers: a temporary file beside ``path``, moved into place by :meth:`commit`.

    Life cycle: ``append``/``write`` frames, then :meth:`finish` (complete the temporary file) and
    :meth:`commit` (``os.replace`` onto the target), or :meth:`abort` at any point. :meth:`close`
    is finish + commit. As a context manager it closes on success and aborts on an exception.
    """

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self.tmp_path: Path | None = temp_path_for(self.path)
        self._finished = False
        self._done = False

    def _finish(self) -> None:  # pragma: no cover - overridden
        pass

    def _cleanup(self) -> None:
        """Release the encoder after an abort (must not raise)."""

    def finish(self) -> None:
        """Complete the temporary file (flush, close, fsync); on failure the writer aborts."""
        if self._done or self._finished:
            return
        try:
            self._finish()
            assert self.tmp_path is not None
            _fsync(self.tmp_path)
        except BaseException:
            self.abort()
            raise
        self._finished = True

    def commit(self) -> None:
        """Move the finished temporary file onto the target, atomically."""
        if self._done:
            return
        self.finish()
        assert self.tmp_path is not None
        try:
            os.replace(self.tmp_path, self.path)
        except BaseException:
            self.abort()
            raise
        self.tmp_path = None
        self._done = True

    def close(self) -> None:
        """Finish and commit."""
        self.finish()
        self.commit()

    def abort(self) -> None:
        """Stop and delete the temporary file; the target is not touched. Never raises."""
        if self._done:
            return
        self._done = True
        with contextlib.suppress(BaseException):  # best effort: the file goes anyway
            self._cleanup()
        if self.tmp_path is not None:
            with contextlib.suppress(OSError):
                self.tmp_path.unlink(missing_ok=True)
            self.tmp_path = None

    @property
    def closed(self) -> bool:
        return self._done

    def __enter__(self):
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __del__(self) -> None:  # an abandoned writer leaves no temporary file
        with contextlib.suppress(Exception):  # also when __init__ failed half way
            if not self._done:
                self.abort()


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


class GifWriter(_AtomicWriter):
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
            from .render import gif_palette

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
        f = _check_frame(frame)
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


class Mp4Writer(_AtomicWriter):
    """An H.264 MP4 (libx264, yuv420p, ``crf`` quality: 0 lossless .. 51 worst, ``preset`` the
    x264 speed/size trade-off) at ``fps`` frames/s, frames piped to ffmpeg as they come. Frames
    of odd width or height are padded by one edge row/column (yuv420p needs even sizes)."""

    def __init__(self, path: str | os.PathLike, *, fps: float = 10.0, crf: int = 23,
                 preset: str = "veryfast") -> None:
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be a finite number > 0, got {fps}")
        if not 0 <= int(crf) <= 51:
            raise ValueError(f"crf must be in 0..51, got {crf}")
        super().__init__(path)
        import imageio.v2 as iio

        self.fps = float(fps)
        try:
            self._w = iio.get_writer(
                self.tmp_path, format="FFMPEG", mode="I", fps=self.fps, codec="libx264",
                pixelformat="yuv420p", quality=None, macro_block_size=1,
                ffmpeg_log_level="error",
                output_params=["-crf", str(int(crf)), "-preset", str(preset),
                               "-tune", "animation", "-movflags", "+faststart"])
        except BaseException:
            self.abort()
            raise
        self._size: tuple[int, int] | None = None
        self.frames_in = 0

    def append(self, frame: np.ndarray) -> None:
        """Add one frame ``(H, W, 3)`` uint8; all frames must have the first one's size."""
        if self._done or self._finished:
            raise ValueError("MP4 writer is closed")
        f = _check_frame(frame)
        h, w = f.shape[:2]
        if self._size is None:
            self._size = (w, h)
        elif (w, h) != self._size:
            raise ValueError(f"frame size {w} x {h} differs from the first frame's "
                             f"{self._size[0]} x {self._size[1]}")
        if h % 2 or w % 2:
            f = np.pad(f, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
        self._w.append_data(f)
        self.frames_in += 1

    def _finish(self) -> None:
        if self._size is None:
            raise ValueError(f"MP4 {self.path}: no frames were appended")
        self._w.close()

    def _cleanup(self) -> None:
        self._w.close()  # waits for ffmpeg (briefly) so that the file can go


class PngWriter(_AtomicWriter):
    """One PNG image, written by :meth:`write` (a later write replaces the earlier one)."""

    def __init__(self, path: str | os.PathLike) -> None:
        super().__init__(path)
        self._written = False

    def write(self, frame: np.ndarray) -> None:
        """Encode ``frame`` ``(H, W, 3)`` uint8 into the temporary file."""
        if self._done or self._finished:
            raise ValueError("PNG writer is closed")
        import imageio.v3 as iio

        iio.imwrite(self.tmp_path, _check_frame(frame), extension=".png")
        self._written = True

    def _finish(self) -> None:
        if not self._written:
            raise ValueError(f"PNG {self.path}: no frame was written")


def _progress_wanted(progress: bool | None, total: int | None, fps: float) -> bool:
    """Whether to show the bar: never unless stderr is a terminal; then when asked
    (``progress=True``) or, by default, when the video will last more than ~3 s."""
    try:
        tty = sys.stderr is not None and sys.stderr.isatty()
    except (AttributeError, ValueError):
        tty = False
    if not tty or progress is False:
        return False
    if progress:
        return True
    return total is not None and total > 3.0 * fps


class Recording:
    """GIF, MP4 and PNG outputs of one run, as a context manager.

    ``gif``, ``mp4``, ``png``: target paths (None: not written). ``fps``: video frame rate
    (frames/s). ``every``: record every N-th step (steps 0, N, 2N, ...). ``progress_total``: the
    number of frames expected (sizes the progress bar), ``progress``: True / False / None (auto,
    see :func:`_progress_wanted`); the bar goes to stderr via tqdm. ``palette``: the GIF palette
    (default :func:`robosim.render.gif_palette`).

    In the ``with`` block call :meth:`offer` at each step and :meth:`final` once with the last
    frame. On leaving without an exception every output is finished and then all are moved into
    place; on an exception (KeyboardInterrupt included) every temporary file is deleted and no
    target is created or changed. Frames are streamed, never accumulated.
    """

    def __init__(self, *, gif: str | os.PathLike | None = None,
                 mp4: str | os.PathLike | None = None, png: str | os.PathLike | None = None,
                 fps: float = 10.0, every: int = 1, progress_total: int | None = None,
                 progress: bool | None = None, palette: np.ndarray | None = None) -> None:
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be a finite number > 0, got {fps}")
        if int(every) != every or every < 1:
            raise ValueError(f"every must be an integer >= 1, got {every}")
        self.gif_path = None if gif is None else Path(gif)
        self.mp4_path = None if mp4 is None else Path(mp4)
        self.png_path = None if png is None else Path(png)
        self.fps = float(fps)
        self.every = int(every)
        self.progress_total = progress_total
        self.progress = progress
        self._palette = palette
        self._writers: list[_AtomicWriter] = []
        self._gif: GifWriter | None = None
        self._mp4: Mp4Writer | None = None
        self._png: PngWriter | None = None
        self._bar: Any = None
        self._last: np.ndarray | None = None
        self._final_done = False
        self._open = False
        self.frames = 0  # frames sent to the videos (final included)
        self.renders = 0  # render callables called

    @property
    def active(self) -> bool:
        """Whether anything is recorded at all."""
        return any(p is not None for p in (self.gif_path, self.mp4_path, self.png_path))

    @property
    def _videos(self) -> list[Any]:
        return [w for w in (self._gif, self._mp4) if w is not None]

    def __enter__(self) -> Recording:
        try:
            if self.gif_path is not None:
                self._gif = GifWriter(self.gif_path, fps=self.fps, palette=self._palette)
                self._writers.append(self._gif)
            if self.mp4_path is not None:
                self._mp4 = Mp4Writer(self.mp4_path, fps=self.fps)
                self._writers.append(self._mp4)
            if self.png_path is not None:
                self._png = PngWriter(self.png_path)
                self._writers.append(self._png)
        except BaseException:
            self._abort()
            raise
        if self._videos and _progress_wanted(self.progress, self.progress_total, self.fps):
            from tqdm import tqdm

            self._bar = tqdm(total=self.progress_total, unit="frame", desc="recording",
                             file=sys.stderr, leave=False, dynamic_ncols=True)
        self._open = True
        return self

    def _need_open(self) -> None:
        if not self._open:
            raise RuntimeError("Recording is not open: use it as a context manager")

    def _append(self, frame: np.ndarray) -> None:
        for w in self._videos:
            w.append(frame)
        self.frames += 1
        if self._bar is not None:
            self._bar.update(1)

    def wants(self, step: int) -> bool:
        """Whether :meth:`offer` would record ``step``."""
        return bool(self._videos) and step % self.every == 0

    def offer(self, step: int, render: Callable[[], np.ndarray]) -> bool:
        """Record step ``step`` if it is a multiple of ``every`` (and a video is being written):
        only then is ``render()`` called, and its frame appended. Returns whether it was."""
        self._need_open()
        if self._final_done:
            raise RuntimeError("offer() after final()")
        if not self.wants(step):
            return False
        frame = render()
        self.renders += 1
        self._append(frame)
        self._last = frame
        return True

    def final(self, frame: np.ndarray) -> None:
        """The run's last frame: appended to the videos (so the end shows) and written as the
        PNG. Call once."""
        self._need_open()
        if self._final_done:
            raise RuntimeError("final() was already called")
        self._final_done = True
        if self._videos:
            self._append(frame)
        if self._png is not None:
            self._png.write(frame)
        self._last = None

    def _abort(self) -> None:
        for w in self._writers:
            w.abort()
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self._open = False
        if exc_type is not None:
            self._abort()
            return
        try:
            if self._png is not None and not self._final_done and self._last is not None:
                self._png.write(self._last)  # no final(): the last recorded frame
            for w in self._writers:  # all complete before any replaces its target
                w.finish()
            for w in self._writers:
                w.commit()
        except BaseException:
            self._abort()
            raise
        finally:
            if self._bar is not None:
                self._bar.close()
                self._bar = None
