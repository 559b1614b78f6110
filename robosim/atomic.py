"""Writing an output file atomically: into a temporary file beside it, renamed over the target
only when complete, so that an interrupted run never leaves a partial file and never destroys
the old output. The base of every writer (:mod:`robosim.viz.gif`, :mod:`robosim.viz.writers`)
and of the trace and grid files (:mod:`robosim.sim.trace`, the command line); at the top level
because stages from ``sim`` down write files."""

from __future__ import annotations

import contextlib
import os
import re
import secrets
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType

import numpy as np

from robosim.signals import raise_if_lost

#: A temporary file of this module: ``.<name>.tmp-<pid>-<8 hex><suffix>``; the pid is the
#: writing process's, so that a later writer can tell a dead writer's leftovers from a live one's.
_TEMP_RE = re.compile(r"^\.(?P<name>.+)\.tmp-(?P<pid>[0-9]+)-[0-9a-f]{8}(?P<suffix>\.[^./]*)?$")


def _pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this machine (another user's counts as alive)."""
    if pid <= 0:
        return True  # not ours to judge
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # EPERM: someone else's process
        return True
    return True


def remove_stale_temporaries(folder: Path) -> list[Path]:
    """Delete the temporary files of writers that died (SIGKILL, power cut) in ``folder``: only
    names of :data:`_TEMP_RE`'s exact pattern whose suffix is the target's and whose pid is no
    longer alive, and only regular files. Returns what was removed; never raises."""
    removed: list[Path] = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for e in entries:
        m = _TEMP_RE.match(e.name)
        if m is None or (m["suffix"] or "") != Path(m["name"]).suffix:
            continue
        if int(m["pid"]) == os.getpid() or _pid_alive(int(m["pid"])):
            continue
        with contextlib.suppress(OSError):
            if e.is_file(follow_symlinks=False):
                os.unlink(e.path)
                removed.append(Path(e.path))
    return removed


def temp_path_for(target: Path) -> Path:
    """A new, unused temporary path beside ``target``: ``.<name>.tmp-<pid>-<hex><suffix>``; the
    file is created empty (exclusively) to reserve the name. Dead writers' temporaries in the
    folder are removed first (:func:`remove_stale_temporaries`)."""
    target = Path(target)
    remove_stale_temporaries(target.parent if str(target.parent) else Path("."))
    while True:
        tmp = target.with_name(
            f".{target.name}.tmp-{os.getpid()}-{secrets.token_hex(4)}{target.suffix}")
        try:
            with open(tmp, "xb"):
                return tmp
        except FileExistsError:  # pragma: no cover - 2**-32
            continue


def fsync_file(path: Path) -> None:
    """Flush a file's data to the disk, so that the rename cannot expose an empty file after a
    crash; skipped where the file system does not support it."""
    with contextlib.suppress(OSError):
        fd = os.open(path, os.O_RDWR)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def check_frame(frame: np.ndarray) -> np.ndarray:
    f = np.asarray(frame)
    if f.ndim != 3 or f.shape[2] != 3 or f.dtype != np.uint8:
        raise ValueError(f"frame must be an (H, W, 3) uint8 RGB array, got {f.dtype} {f.shape}")
    if f.shape[0] < 1 or f.shape[1] < 1:
        raise ValueError(f"frame is empty: {f.shape}")
    return np.ascontiguousarray(f)


class AtomicWriter:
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
            fsync_file(self.tmp_path)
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
            raise_if_lost()  # interrupted, the exception lost in a __del__: nothing replaced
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


def check_output_path(path: str | os.PathLike, *, option: str) -> Path:
    """``path`` as a Path if a file can be written there: its folder exists and it is not a
    symbolic link, a folder, a device or anything but a regular file. Otherwise a
    ``UsageError`` naming ``option``: checked before a run, so that a long run never ends
    unable to save."""
    from robosim.errors import UsageError

    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_symlink():  # the rename would replace the link itself, silently
        raise UsageError(f"{option}: {p}: is a symbolic link; robosim does not replace one "
                         "(give the file it points to)")
    if p.is_dir():
        raise UsageError(f"{option}: {p}: is a folder, expected a file path")
    if p.exists() and not p.is_file():
        raise UsageError(f"{option}: {p}: not a regular file (a device or a pipe?)")
    if not parent.is_dir():
        raise UsageError(f"{option}: {p}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise UsageError(f"{option}: {p}: the folder {parent} is not writable")
    return p


@contextlib.contextmanager
def _replacing(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary file beside ``path`` to write; when the block ends, fsynced and renamed over
    ``path``; on any failure deleted, ``path`` untouched, the error raised."""
    target = Path(path)
    tmp = temp_path_for(target)
    try:
        yield tmp
        fsync_file(tmp)
        raise_if_lost()  # as in AtomicWriter.commit
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically: into a temporary file beside it, fsynced, then
    renamed over ``path``; on any failure the temporary file is deleted and ``path`` is
    untouched. Errors (``OSError`` included) propagate for the caller to word."""
    with _replacing(path) as tmp:
        tmp.write_bytes(data)


def save_npz_atomic(path: str | os.PathLike, arrays: dict[str, np.ndarray]) -> None:
    """Write ``arrays`` as a compressed ``.npz`` at ``path`` (no suffix added) atomically: into a
    temporary file beside it, fsynced, then renamed over ``path``; on any failure the temporary
    file is deleted and ``path`` is untouched."""
    with _replacing(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)
