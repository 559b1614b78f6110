"""``njit``: numba's ``njit`` whose on-disk cache goes stale when any file of the package changes.

numba's own ``cache=True`` stamps each function's cache with its defining file only. Compiled
code here depends on other files too: a compiled callee from another module is linked or
inlined into its caller, and numba freezes the globals a function reads (constants of other
modules included) into the machine code. An edit to such a file left stale code in use.

With ``cache=True`` this ``njit`` stamps the cache with one digest of every ``.py`` file of the
package (the folder of the top-level package that contains this module, recursively), so an
edit to any of them recompiles every cached function in the next process, and nothing is
recompiled while nothing changes. Without ``cache=True`` it is ``numba.njit`` unchanged.

Nothing is done at import: the digest is computed on the first load or save of a compiled
function, once per process. numba itself is not modified: each function's dispatcher gets its
own cache object, so functions compiled with ``numba.njit`` elsewhere keep numba's behaviour.

Compiling is quiet unless asked: :func:`announce_compiling` names a callable that gets one line
when the first function of a process must be compiled rather than loaded (the command line
prints it on stderr; a library user sees nothing), and :func:`compile_seconds` says how long
compiling has taken, so that a run's summary can tell compiling from running.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import sys
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numba
from numba.core import caching, sigutils, typeinfer
from numba.core import event as numba_event
from numba.core.dispatcher import Dispatcher

from robosim import signals

__all__ = ["announce_compiling", "compile_seconds", "njit"]

#: The line :func:`announce_compiling`'s callable gets when compiled code will be cached, and
#: when no cache folder can be written. The estimate: a first ``robosim run paper/07 --gif``
#: compiles its 29 functions in 11-14 s of CPU, 17-26 s of wall clock on a shared 2-core
#: machine at load 3-5 (``perf/coldstart.py``); a planner run compiles more.
NOTICE = ("robosim: compiling the numerical kernels once (about 10-20 s); later runs load them "
          "from the cache")
NOTICE_UNCACHED = ("robosim: compiling the numerical kernels (about 10-20 s); no folder for "
                   "their cache can be written, so every run compiles them again")


def njit(signature_or_function: Any = None, **options: Any) -> Any:
    """Compile like ``numba.njit``, used bare (``@njit``) or with options (``@njit(...)``).

    Every option goes to ``numba.njit``. ``cache=True`` caches on disk where numba would
    (``NUMBA_CACHE_DIR`` if set, else the module's ``__pycache__``, else the user-wide cache
    folder when the tree is not writable), but a cached function is valid only while no ``.py``
    file of the package has changed. Eager signatures (``@njit("f8(f8)", cache=True)``) work.
    """
    if not options.pop("cache", False):
        return numba.njit(signature_or_function, **options)
    # The same rule as numba.jit for telling signatures from the function to compile.
    if signature_or_function is None:
        sigs = None
    elif isinstance(signature_or_function, list):
        sigs = signature_or_function
    elif sigutils.is_signature(signature_or_function):
        sigs = [signature_or_function]
    else:
        return _compile_cached(signature_or_function, None, options)

    def decorate(py_func: Any) -> Any:
        return _compile_cached(py_func, sigs, options)

    return decorate


def _compile_cached(py_func: Any, sigs: list[Any] | None, options: dict[str, Any]) -> Any:
    """Return the dispatcher of ``py_func`` with the package-stamped cache in place."""
    # No signatures here: numba would compile them before the cache could be swapped in.
    disp = numba.njit(**options)(py_func)
    if not isinstance(disp, Dispatcher):
        return disp  # NUMBA_DISABLE_JIT=1: numba handed back the Python function
    disp._cache = _LazyPackageCache(disp.py_func)
    if sigs is not None:
        # What numba.jit does with eager signatures (register_dispatcher lets a function
        # that calls itself be typed before the decorator has returned).
        with typeinfer.register_dispatcher(disp):
            for sig in sigs:
                disp.compile(sig)
            disp.disable_compile()
    return disp


class _CompileClock(numba_event.Listener):
    """Wall-clock seconds spent in the outermost compiles of this module's functions (a
    callee's compile, and numba's own helpers, happen inside their caller's: counted once)."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._depth = 0
        self._outer = False
        self._t0 = 0.0

    def on_start(self, event: Any) -> None:
        if self._depth == 0:
            disp = event.data.get("dispatcher")
            self._outer = isinstance(getattr(disp, "_cache", None), _LazyPackageCache)
            self._t0 = time.perf_counter()
        self._depth += 1
        signals.compiling[0] += 1

    def on_end(self, event: Any) -> None:
        self._depth -= 1
        signals.compiling[0] -= 1
        if self._depth == 0 and self._outer:
            self.seconds += time.perf_counter() - self._t0
        if self._depth == 0:
            signals.raise_if_lost()  # an interrupt held back while compiling


# numba compiles under one process-wide lock, so the clock sees one compile at a time; this
# lock guards only the announcer's state.
_state_lock = threading.Lock()
_announce: Callable[[str], None] | None = None
_announced = False
_clock: _CompileClock | None = None


def announce_compiling(say: Callable[[str], None] | None) -> None:
    """Have ``say`` called with one line (:data:`NOTICE`, or :data:`NOTICE_UNCACHED` when
    nothing can be cached) the first time in this process that a function must be compiled
    instead of loaded from the cache; None: say nothing (the default, for library use). At most
    once per process, whatever is set later."""
    global _announce
    with _state_lock:
        _announce = say


def compile_seconds() -> float:
    """Wall-clock seconds this process has spent compiling this module's functions (loads
    from the cache excluded), counted from the first function it had to compile; 0 while
    everything came from the cache."""
    return 0.0 if _clock is None else _clock.seconds


def _compiling(*, cached: bool) -> None:
    """A function is about to be compiled (its cache had no entry): start the clock and say
    so, once (``cached``: the result will be saved for later processes)."""
    global _announced, _clock
    with _state_lock:
        if _clock is None:
            # Registered here, before the compile begins: numba announces a compile after the
            # cache's miss, so this first compile is timed too.
            _clock = _CompileClock()
            numba_event.register("numba:compile", _clock)
        say = None if _announced else _announce
        if say is not None:
            _announced = True
    if say is not None:
        say(NOTICE if cached else NOTICE_UNCACHED)


@functools.cache
def _package_root() -> str:
    """The folder of the top-level package that contains this module (real path)."""
    top = sys.modules[__name__.partition(".")[0]]
    return os.path.realpath(os.path.dirname(top.__file__ or __file__))


@functools.cache
def _package_digest(root: str) -> str:
    """SHA-256 of the relative path and content of every ``.py`` file under ``root``.

    Contents, not (size, mtime): a checkout, a copy or an install gives the same files new
    mtimes (a stat stamp would recompile for nothing), and an edit that keeps the size and
    lands within the file system's mtime granularity, or a tool that restores mtimes, would
    go unnoticed by a stat stamp. Memoised: once per process, so that every function of a run
    is stamped alike.
    """
    paths = []
    for folder, dirs, files in os.walk(root):
        dirs[:] = [d for d in dirs if d != "__pycache__"]  # never holds sources
        rel = os.path.relpath(folder, root)
        paths.extend(os.path.normpath(os.path.join(rel, f)) for f in files if f.endswith(".py"))
    digest = hashlib.sha256()
    for rel in sorted(p.replace(os.sep, "/") for p in paths):
        try:
            with open(os.path.join(root, rel), "rb") as f:
                data = f.read()
        except OSError:  # removed while we walked: stamp it as gone rather than fail a compile
            data = b"\0unreadable"
        name = rel.encode()
        # Length prefixes, so that no two different trees can feed the same byte stream.
        for part in (name, data):
            digest.update(len(part).to_bytes(8, "little"))
            digest.update(part)
    return digest.hexdigest()


def _numba_locator(name: str) -> type:
    """numba's locator class ``name``: public since numba 0.62, ``_name`` in 0.59 to 0.61."""
    found = getattr(caching, name, None) or getattr(caching, "_" + name, None)
    if found is None:
        raise ImportError(f"numba {numba.__version__} has no cache locator {name}")
    return found


class _PackageStamp:
    """Locator mixin: the source stamp is the package digest, not the defining file's."""

    _py_file: str

    def get_source_stamp(self) -> Any:
        """The package digest; for a function defined outside the package, numba's stamp too."""
        root = _package_root()
        package = _package_digest(root)
        if os.path.realpath(self._py_file).startswith(root + os.sep):
            return package
        return (package, super().get_source_stamp())  # type: ignore[misc]


# The locators numba tries for a plain module, in numba's order: NUMBA_CACHE_DIR if set, the
# module's __pycache__ if writable, else the user-wide cache folder (read-only site-packages).
class _UserProvidedLocator(_PackageStamp, _numba_locator("UserProvidedCacheLocator")):
    """``NUMBA_CACHE_DIR``, stamped with the package digest."""


class _InTreeLocator(_PackageStamp, _numba_locator("InTreeCacheLocator")):
    """The module's ``__pycache__``, stamped with the package digest."""


class _UserWideLocator(_PackageStamp, _numba_locator("UserWideCacheLocator")):
    """The user-wide numba cache folder, stamped with the package digest."""


def _private_temp_cache_dir() -> str | None:
    """``<tmp>/robosim-numba-<uid>``, made private (0700) if absent; None unless it is a real
    folder owned by this user that nobody else can write. The cache holds pickles that numba
    loads: a folder someone else could write to would let them run code in our process."""
    import stat
    import tempfile

    uid = os.getuid() if hasattr(os, "getuid") else None
    path = os.path.join(tempfile.gettempdir(), f"robosim-numba-{uid if uid is not None else 0}")
    try:
        os.makedirs(path, mode=0o700, exist_ok=True)
        st = os.lstat(path)
    except OSError:
        return None
    if not stat.S_ISDIR(st.st_mode):
        return None
    if uid is not None and (st.st_uid != uid or st.st_mode & 0o022):
        return None
    return path


class _TempDirLocator(_PackageStamp, _numba_locator("UserWideCacheLocator")):
    """The last resort, when neither the package's folder nor the home folder can be written
    (a read-only install, no ``HOME``): a private folder under the system's temporary folder."""

    def __init__(self, py_func: Any, py_file: str) -> None:
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        root = _private_temp_cache_dir() or os.path.join(os.sep, "nonexistent-robosim-cache")
        self._cache_path = os.path.join(root, self.get_suitable_cache_subpath(py_file))

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if _private_temp_cache_dir() is None:
            return None
        return super().from_function(py_func, py_file)


class _PackageCacheImpl(caching.CompileResultCacheImpl):
    """numba's compile-result cache, with the package-stamped locators only."""

    # numba >= 0.62 lets NUMBA_CACHE_LOCATOR_CLASSES replace this list; whoever sets it gets
    # the stamps of the locators named there.
    _locator_classes = [_UserProvidedLocator, _InTreeLocator, _UserWideLocator, _TempDirLocator]


class _PackageFunctionCache(caching.FunctionCache):
    """numba's function cache (index and data files), located by the locators above."""

    _impl_class = _PackageCacheImpl


class _LazyPackageCache(caching._Cache):
    """Opens a function's ``_PackageFunctionCache`` on its first use.

    numba opens a cache when the function is decorated: it creates the cache folder and
    computes the stamp, i.e. at import. Deferring it keeps importing a module free of file
    system work and of the package digest until a compiled function is first called.
    """

    def __init__(self, py_func: Any) -> None:
        self._py_func = py_func
        self._opened: Any = None
        self._enabled = True

    def _open(self) -> Any:
        if self._opened is None:
            try:
                self._opened = _PackageFunctionCache(self._py_func)
            except RuntimeError:
                # No folder anywhere can be written ("no locator available"): compile in
                # every process rather than fail.
                self._opened = caching.NullCache()
            if not self._enabled:
                self._opened.disable()
        return self._opened

    @property
    def cache_path(self) -> str:
        """The folder that holds this function's index and data files."""
        return self._open().cache_path

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        """The cached compile result for ``sig``, or None (read under a shared lock)."""
        opened = self._open()
        with _locked(self._lock_path(opened, create=False), exclusive=False):
            found = opened.load_overload(sig, target_context)
        if found is None:  # numba compiles it next
            _compiling(cached=self._enabled and isinstance(opened, _PackageFunctionCache))
        return found

    def save_overload(self, sig: Any, data: Any) -> None:
        """Store the compile result for ``sig`` (under an exclusive lock)."""
        opened = self._open()
        with _locked(self._lock_path(opened, create=True), exclusive=True):
            opened.save_overload(sig, data)

    @staticmethod
    def _lock_path(opened: Any, *, create: bool) -> str | None:
        """The lock file beside the function's index (``<index name>.lock``), or None for no
        cache. ``create``: make the cache folder if absent (numba makes it when it opens the cache,
        but it may have been removed since).

        Why a lock: numba writes each file whole (a temporary file, then a rename), but a save
        is three steps (read the index, write the index, write the data file) and a load two.
        Two processes compiling one function at once (pytest-xdist's workers, ``--workers
        2``) can leave an index that names another signature's data, and a load between the
        index and the data write reads a data file left from an older numba or package (its
        numbers are reused): wrong machine code, or a failed unpickle."""
        if not isinstance(opened, _PackageFunctionCache):
            return None
        if create:
            try:
                opened._impl.locator.ensure_cache_path()
            except OSError:
                return None  # numba's own save reports it
        return os.path.join(opened.cache_path, opened._impl.filename_base + ".lock")

    def enable(self) -> None:
        """Use the cache again."""
        self._enabled = True
        if self._opened is not None:
            self._opened.enable()

    def disable(self) -> None:
        """Neither load from nor save to the cache."""
        self._enabled = False
        if self._opened is not None:
            self._opened.disable()

    def flush(self) -> None:
        """Empty this function's index."""
        self._open().flush()


@contextlib.contextmanager
def _locked(path: str | None, *, exclusive: bool) -> Iterator[None]:
    """Hold an advisory lock (``flock``) on the file ``path``, exclusive or shared, made if
    absent; no lock where there is none to take (no ``fcntl``, as on Windows, where numba's
    own behaviour stays; a folder that cannot be written, where no process can save either;
    ``path`` None)."""
    try:
        import fcntl
    except ImportError:
        fcntl = None
    fd = None
    if fcntl is not None and path is not None:
        for flags in (os.O_RDWR | os.O_CREAT, os.O_RDONLY):
            try:
                fd = os.open(path, flags, 0o600)
                break
            except OSError:
                continue
    if fd is None:
        yield
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        yield
    finally:
        os.close(fd)  # releases the lock
