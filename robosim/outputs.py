"""Output files checked before a run starts: where they go, what they are, how big they get.

A run may take minutes; an output it cannot write should be refused before the first step, not
after the last. :func:`check_output_file` refuses a target whose folder is missing or read-only,
a target that is a folder, a device, a FIFO or a symlink (never replaced: running as root,
``--gif /dev/null`` used to turn the device into an empty file), and an extension that does not
match the format. :func:`check_distinct` refuses two outputs on one path, :func:`frames_budget`
a recording with more frames than :data:`MAX_FRAMES`. Writing errors (disk full, read-only)
become one :class:`OutputError` via :func:`output_error`.

Each check raises :class:`OutputError` (a :class:`~robosim.errors.RobosimError`: one line, exit
status 2). Limits and how to raise them: ``robosim limits``.
"""

from __future__ import annotations

import errno
import math
import os
import stat
from pathlib import Path

from robosim.errors import RobosimError
from robosim.limits import default, limit

#: The file extension each output format must have (lower case).
EXTENSIONS: dict[str, str] = {"gif": ".gif", "mp4": ".mp4", "png": ".png"}

#: Frame width, pixels: the renderer needs 120 to draw its legend; 4096 is 4K.
WIDTH_RANGE_PX: tuple[int, int] = (120, 4096)
#: Video frame rate, frames/s: below 0.1 a frame's delay overflows the GIF's 655 s field; above
#: 100 the GIF cannot show it (2 cs per frame at least) and ffmpeg refuses some rates.
FPS_RANGE: tuple[float, float] = (0.1, 100.0)
#: The most frames one recording may take (``ROBOSIM_MAX_FRAMES`` raises it; the default is
#: that of :data:`robosim.limits.LIMITS`): at the default 600 px, 100,000 frames are ~2 hours
#: of video at 10 fps and a GIF of several GB.
MAX_FRAMES_DEFAULT = default("ROBOSIM_MAX_FRAMES")


class OutputError(RobosimError):
    """An output that cannot be written: ``str()`` names the option, the path and the reason."""


def max_frames() -> int:
    """The frame budget of one recording: ``ROBOSIM_MAX_FRAMES`` or :data:`MAX_FRAMES_DEFAULT`
    (read as every limit is: :func:`robosim.limits.limit`)."""
    return limit("ROBOSIM_MAX_FRAMES")


def _writable_dir(folder: Path, option: str, target: Path) -> None:
    if not folder.exists():
        raise OutputError(f"{option} {target}: the folder {folder} does not exist")
    if not folder.is_dir():
        raise OutputError(f"{option} {target}: {folder} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {target}: the folder {folder} is not writable")


def check_output_file(path: Path, kind: str, option: str) -> Path:
    """Check that ``path`` can take output ``kind`` (``gif``, ``mp4``, ``png``) of ``option``
    (``--gif``): its extension, its folder, and that it is absent or a regular file. Returns the
    path; raises :class:`OutputError`."""
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        raise OutputError(f"{option} {path}: cannot examine it: {exc.strerror}") from None
    if st is not None:
        if stat.S_ISLNK(st.st_mode):
            raise OutputError(f"{option} {path}: is a symbolic link; robosim does not replace "
                              "one (give the file it points to)")
        if stat.S_ISDIR(st.st_mode):
            raise OutputError(f"{option} {path}: is a folder, not a file")
        if not stat.S_ISREG(st.st_mode):
            raise OutputError(f"{option} {path}: is not a regular file (a device, FIFO or "
                              "socket); robosim writes only to regular files")
    ext = EXTENSIONS[kind]
    if path.suffix.lower() != ext:
        other = next((k for k, e in EXTENSIONS.items() if e == path.suffix.lower()), None)
        hint = f" (for a {other.upper()} use --{other})" if other else ""
        article = "an" if kind == "mp4" else "a"
        raise OutputError(f"{option} {path}: {article} {kind.upper()} file must end in "
                          f"{ext}{hint}")
    _writable_dir(path.parent if str(path.parent) else Path("."), option, path)
    return path


def check_output_dir(path: Path, option: str) -> Path:
    """Check that ``path`` is a writable folder, or absent with a writable parent (it is then
    made when the run starts). Returns the path; raises :class:`OutputError`."""
    path = Path(path)
    if path.is_symlink() and not path.is_dir():
        raise OutputError(f"{option} {path}: is a symbolic link that leads to no folder")
    if path.exists():
        if not path.is_dir():
            raise OutputError(f"{option} {path}: is a file, not a folder")
        if not os.access(path, os.W_OK | os.X_OK):
            raise OutputError(f"{option} {path}: the folder is not writable")
        return path
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {path}: cannot be made: {parent} is not a writable folder")
    return path


def check_distinct(outputs: list[tuple[str, Path]]) -> None:
    """Refuse two outputs (``(option, path)`` pairs) that name the same file."""
    seen: dict[str, str] = {}
    for option, path in outputs:
        key = os.path.normcase(os.path.abspath(path))
        if key in seen:
            raise OutputError(f"{option} {path}: the same file as {seen[key]}; give each output "
                              "its own path")
        seen[key] = f"{option} {path}"


def check_not_inputs(outputs: list[tuple[str, Path | None]]) -> None:
    """Refuse an output (``(option, path)``; ``None``: not given) that is a file this command
    reads (:func:`robosim.limits.inputs_read`: the world, its includes and map, the trace, the
    spec, the store), by whatever name (links followed, hard links by their inode): writing it
    would destroy the input. Raises :class:`OutputError`."""
    from robosim.limits import inputs_read

    read = inputs_read()
    for option, path in outputs:
        if path is None:
            continue
        try:
            st = os.stat(path)
        except OSError:  # absent (no input is) or unreachable (the writer says so)
            continue
        hit = read.get((st.st_dev, st.st_ino))
        if hit is not None:
            name, what = hit
            same = "" if os.path.abspath(name) == os.path.abspath(path) else f" ({name})"
            raise OutputError(f"{option} {path}: is the {what}{same} this command reads; "
                              "robosim never writes over an input: give another path")


def check_target(path: Path, option: str) -> Path:
    """At the moment of writing ``path``: refuse a symbolic link or anything but a regular
    file there (a FIFO, a device, a folder: never replaced) and an input of the command
    (:func:`check_not_inputs`). Returns the path; raises :class:`OutputError`."""
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return path
    except OSError as exc:
        raise OutputError(f"{option} {path}: cannot examine it: {exc.strerror}") from None
    if stat.S_ISLNK(st.st_mode):
        raise OutputError(f"{option} {path}: is a symbolic link; robosim does not replace one "
                          "(remove it, or write elsewhere)")
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(f"{option} {path}: is not a regular file (a folder, device, FIFO or "
                          "socket); robosim writes only to regular files")
    check_not_inputs([(option, path)])
    return path


def check_width(width: int) -> int:
    """``width`` (pixels) within :data:`WIDTH_RANGE_PX`, else :class:`OutputError`."""
    lo, hi = WIDTH_RANGE_PX
    if not lo <= width <= hi:
        raise OutputError(f"--width: expected {lo}..{hi} pixels, got {width}")
    return width


def check_fps(fps: float) -> float:
    """``fps`` (frames/s) within :data:`FPS_RANGE`, else :class:`OutputError`."""
    lo, hi = FPS_RANGE
    if not (math.isfinite(fps) and lo <= fps <= hi):
        raise OutputError(f"--fps: expected {lo:g}..{hi:g} frames/s, got {fps:g}")
    return fps


def frames_budget(max_time_s: float, dt_s: float, every: int, *, where: str) -> int:
    """The most frames a run of ``max_time_s`` at control step ``dt_s`` recording every
    ``every``-th step can take; raises :class:`OutputError` above :func:`max_frames`."""
    steps = max_time_s / dt_s
    frames = steps / every + 2
    limit = max_frames()
    if not math.isfinite(frames) or frames > limit:
        need = steps / max(limit - 2, 1)
        often = f"record less often (--every {math.ceil(need)}), " if need < 1e9 else ""
        raise OutputError(
            f"{where}: a recording of up to {frames:.3g} frames ({max_time_s:g} s at "
            f"{dt_s:g} s per step, every {every}); the limit is {limit} frames: {often}"
            "lower limits.max_time, or raise ROBOSIM_MAX_FRAMES")
    return math.ceil(frames)


def output_error(exc: OSError, what: str) -> OutputError:
    """One line for an OSError met while writing ``what`` (disk full, read-only, quota)."""
    reason = {errno.ENOSPC: "no space left on the device",
              errno.EROFS: "the file system is read-only",
              errno.EDQUOT: "disk quota exceeded",
              errno.EACCES: "permission denied"}.get(exc.errno or 0, exc.strerror or str(exc))
    return OutputError(f"cannot write {what}: {reason}; nothing was written and any earlier "
                       "file there is unchanged")


def check_run_outputs(*, gif: Path | None = None, mp4: Path | None = None,
                      png: Path | None = None, save_grid: Path | None = None,
                      save_trace: Path | None = None, html: Path | None = None,
                      gif_dir: Path | None = None, width_px: int | None = None,
                      fps: float | None = None, every: int | None = None) -> None:
    """All output options of a command (``run``'s ``--gif``/``--mp4``/``--png``, ``table1``'s
    ``--gif-dir``, and the recording options ``--width`` (``width_px``), ``--fps``,
    ``--every``) checked together, before anything runs, and no two of them, nor
    ``--save-grid``, ``--save-trace`` or ``--html``, on one path. ``None``: not given."""
    given = {"gif": gif, "mp4": mp4, "png": png}
    files = [(f"--{k}", Path(p), k) for k, p in given.items() if p is not None]
    for opt, p, k in files:
        check_output_file(p, k, opt)
    # run's other outputs too: --save-trace a.gif beside --gif a.gif kept only one of them
    saved = [(opt, Path(v)) for opt, v in (("--save-grid", save_grid),
                                           ("--save-trace", save_trace), ("--html", html))
             if v is not None]
    check_distinct([(opt, p) for opt, p, _ in files] + saved)
    if gif_dir is not None:
        check_output_dir(Path(gif_dir), "--gif-dir")
    if files or gif_dir is not None:
        if width_px is not None:
            check_width(int(width_px))
        if fps is not None:
            check_fps(float(fps))
        if every is not None and int(every) < 1:
            raise OutputError(f"--every: expected a whole number >= 1, got {every}")


def check_world_frames(world: object, *, video: bool, every: int | None = None) -> None:
    """The frame budget (:func:`frames_budget`) of recording ``world`` every ``every`` steps
    (``None``: the recording's default, every 2nd); nothing unless a ``video`` (GIF or MP4)
    is asked for (a PNG is one frame)."""
    if not video:
        return
    lim = world.limits  # type: ignore[attr-defined]
    frames_budget(lim.max_time, lim.dt, 2 if every is None else int(every),
                  where=f"{world.source}: limits.max_time")  # type: ignore[attr-defined]


def outputs_named(**paths: Path | None) -> str:
    """``"GIF a.gif, MP4 a.mp4"`` for the outputs given (for messages)."""
    return ", ".join(f"{k.upper()} {p}" for k, p in paths.items() if p is not None) or "output"
