"""Recording frames to GIF, MP4 and PNG: streamed, and written atomically.

Frames are RGB ``(H, W, 3)`` uint8 arrays, row 0 at the top (what
:class:`robosim.viz.renderer.Renderer` draws). Each writer streams frames to its encoder as they
come (no writer keeps the frames; the GIF writer keeps only the previous frame's palette indices,
to encode what changed, and the last encoded frame until its delay is known) and writes to a
temporary file beside the target (same folder, ``.<name>.tmp-<random><ext>``, the extension kept
so the encoder picks the format). :meth:`~robosim.atomic.AtomicWriter.commit` moves it into
place with ``os.replace``; :meth:`~robosim.atomic.AtomicWriter.abort` (on any exception,
KeyboardInterrupt included) deletes it, leaving nothing under the requested name and a file
already there untouched.

- :class:`~robosim.viz.gif.GifWriter` (:mod:`robosim.viz.gif`): a streaming GIF89a encoder on
  Pillow's LZW coder (neither imageio's v3 pillow plugin nor Pillow's ``save_all`` stream: both
  hold every frame until the end; and they quantise each frame on its own, which is slow and
  large). Frames are mapped to one fixed global palette (by default
  :func:`robosim.viz.colours.gif_palette`, which holds every flat colour the renderer uses), and
  each frame after the first stores only the rectangle that changed, unchanged pixels in it
  transparent; a frame identical to the previous one lengthens the previous frame's delay
  instead of being stored.
- :class:`Mp4Writer`: H.264 (libx264, yuv420p), frames piped to the ffmpeg that imageio-ffmpeg
  ships; odd frame sizes are padded to even; moved into place only when ffmpeg exited with
  status 0 and the file is a complete MP4 container (:func:`check_mp4_container`).
- :class:`PngWriter`: one image (the final frame).
- :class:`Recording`: the three together, with decimation (``every``) and a progress bar.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np

from robosim.atomic import AtomicWriter, check_frame
from robosim.viz.gif import GifWriter

__all__ = ["Mp4Writer", "PngWriter", "Recording"]



def ffmpeg_exe() -> str:
    """The ffmpeg that writes MP4s: the binary imageio-ffmpeg ships (or ``IMAGEIO_FFMPEG_EXE``)."""
    import imageio_ffmpeg

    return imageio_ffmpeg.get_ffmpeg_exe()


#: The top-level boxes a complete MP4 of :class:`Mp4Writer` holds (ISO/IEC 14496-12).
_MP4_NEEDED = (b"ftyp", b"moov", b"mdat")


def check_mp4_container(path: str | os.PathLike) -> str | None:
    """Why the file at ``path`` is no complete MP4 (``None``: it is one): its top-level boxes
    must tile the file exactly, the first be ``ftyp``, and ``moov`` and ``mdat`` be among them.
    A file that ffmpeg cut short (a full disk) fails the tiling; one it never finished lacks
    ``moov``."""
    import struct

    size = os.path.getsize(path)
    seen: list[bytes] = []
    with open(path, "rb") as f:
        at = 0
        while at < size:
            head = f.read(8)
            if len(head) < 8:
                return f"a box header is cut short at byte {at}"
            n, kind = struct.unpack(">I4s", head)
            if n == 1:  # a 64-bit size follows
                ext = f.read(8)
                if len(ext) < 8:
                    return f"a box header is cut short at byte {at}"
                n = struct.unpack(">Q", ext)[0]
            elif n == 0:  # to the end of the file
                n = size - at
            if n < 8 or at + n > size:
                return f"box {kind!r} at byte {at} runs past the end of the file"
            seen.append(kind)
            at += n
            f.seek(at)
    if not seen or seen[0] != b"ftyp":
        return "it does not start with an 'ftyp' box"
    missing = [k.decode() for k in _MP4_NEEDED if k not in seen]
    return f"it has no {', '.join(missing)} box" if missing else None


class Mp4Writer(AtomicWriter):
    """An H.264 MP4 (libx264, yuv420p, ``crf`` quality: 0 lossless .. 51 worst, ``preset`` the
    x264 speed/size trade-off) at ``fps`` frames/s, frames piped to ffmpeg
    (:func:`ffmpeg_exe`) as they come. Frames of odd width or height are padded by one edge
    row/column (yuv420p needs even sizes).

    The file is moved into place only when ffmpeg has exited with status 0 and the file is a
    complete MP4 container (:func:`check_mp4_container`); otherwise an ``OSError`` (``ENOSPC``
    when ffmpeg met a full disk), the temporary file deleted and an earlier file kept. What
    ffmpeg says goes to a temporary file, never to the terminal."""

    def __init__(self, path: str | os.PathLike, *, fps: float = 10.0, crf: int = 23,
                 preset: str = "veryfast") -> None:
        if not (math.isfinite(fps) and fps > 0):
            raise ValueError(f"fps must be a finite number > 0, got {fps}")
        if not 0 <= int(crf) <= 51:
            raise ValueError(f"crf must be in 0..51, got {crf}")
        super().__init__(path)
        self.fps = float(fps)
        self._crf, self._preset = int(crf), str(preset)
        self._proc: Any = None
        self._log: Any = None
        self._size: tuple[int, int] | None = None
        self.frames_in = 0

    def _command(self, w: int, h: int) -> list[str]:
        return [ffmpeg_exe(), "-y", "-f", "rawvideo", "-vcodec", "rawvideo", "-s", f"{w}x{h}",
                "-pix_fmt", "rgb24", "-r", f"{self.fps:g}", "-i", "-", "-an",
                "-vcodec", "libx264", "-pix_fmt", "yuv420p", "-v", "error",
                "-crf", str(self._crf), "-preset", self._preset, "-tune", "animation",
                "-movflags", "+faststart", str(self.tmp_path)]

    def _start(self, w: int, h: int) -> None:
        import subprocess
        import tempfile

        from robosim.signals import signals_deferred

        self._log = tempfile.TemporaryFile()
        # ffmpeg in a process group of its own: the terminal's Ctrl-C reaches robosim, which
        # stops it; a signal between its start and the moment it is held here is deferred.
        with signals_deferred():
            self._proc = subprocess.Popen(self._command(w, h), stdin=subprocess.PIPE,
                                          stdout=subprocess.DEVNULL, stderr=self._log,
                                          start_new_session=True)

    def _failure(self, status: int | None) -> OSError:
        """The OSError for ffmpeg's failure: ENOSPC where it says the disk is full."""
        import errno

        said = ""
        if self._log is not None:
            with contextlib.suppress(OSError, ValueError):
                self._log.seek(0)
                said = self._log.read(4096).decode("utf-8", "replace")
        if "No space left on device" in said:
            return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        last = next((ln.strip() for ln in reversed(said.splitlines()) if ln.strip()), "")
        why = f"ffmpeg ended with status {status}" if status is not None else "ffmpeg stopped"
        return OSError(errno.EIO, why + (f" ({last[:160]})" if last else ""))

    def append(self, frame: np.ndarray) -> None:
        """Add one frame ``(H, W, 3)`` uint8; all frames must have the first one's size."""
        if self._done or self._finished:
            raise ValueError("MP4 writer is closed")
        f = check_frame(frame)
        h, w = f.shape[:2]
        if self._size is None:
            self._size = (w, h)
        elif (w, h) != self._size:
            raise ValueError(f"frame size {w} x {h} differs from the first frame's "
                             f"{self._size[0]} x {self._size[1]}")
        if h % 2 or w % 2:
            f = np.pad(f, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
        if self._proc is None:
            self._start(f.shape[1], f.shape[0])
        try:
            self._proc.stdin.write(np.ascontiguousarray(f).data)
        except (BrokenPipeError, OSError):  # ffmpeg died (a full disk): its reason, not ours
            raise self._failure(self._proc.wait()) from None
        self.frames_in += 1

    def _finish(self) -> None:
        if self._size is None or self._proc is None:
            raise ValueError(f"MP4 {self.path}: no frames were appended")
        try:
            self._proc.stdin.close()
        except OSError:
            pass
        status = self._proc.wait()
        if status != 0:
            raise self._failure(status)
        why = check_mp4_container(self.tmp_path)
        if why is not None:
            import errno

            raise OSError(errno.EIO, f"ffmpeg wrote no complete MP4: {why}")
        self._close_log()

    def _close_log(self) -> None:
        if self._log is not None:
            with contextlib.suppress(OSError):
                self._log.close()
            self._log = None

    def _cleanup(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            with contextlib.suppress(OSError):
                self._proc.kill()
            self._proc.wait()
        if self._proc is not None and self._proc.stdin is not None:
            with contextlib.suppress(OSError):
                self._proc.stdin.close()
        self._close_log()


class PngWriter(AtomicWriter):
    """One PNG image, written by :meth:`write` (a later write replaces the earlier one)."""

    def __init__(self, path: str | os.PathLike) -> None:
        super().__init__(path)
        self._written = False

    def write(self, frame: np.ndarray) -> None:
        """Encode ``frame`` ``(H, W, 3)`` uint8 into the temporary file."""
        if self._done or self._finished:
            raise ValueError("PNG writer is closed")
        import imageio.v3 as iio

        iio.imwrite(self.tmp_path, check_frame(frame), extension=".png")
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
    (default :func:`robosim.viz.colours.gif_palette`).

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
        self._writers: list[AtomicWriter] = []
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
