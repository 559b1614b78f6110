"""robosim._jit: an edit to any file of the package invalidates the compiled-code cache.

A copy of the package gets two probe modules: ``_probe_a`` holds a constant and a compiled
function that reads it, ``_probe_b`` a compiled function that calls the first. numba freezes
the constant into ``_probe_b``'s machine code, so only a cache stamped with the whole package
notices an edit to ``_probe_a``. The same pair compiled with plain ``numba.njit(cache=True)``
is the control: it must come back stale, or the test could not tell the two apart.

A first ``robosim run`` from a fresh copy says, once, that it compiles, and its summary tells
compiling from running; the next run, from the cache, says nothing; nor does a library's use.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import robosim
from robosim import _jit

PROBE_A = """\
import numba

from robosim._jit import njit

SCALE = {scale}


@njit(cache=True)
def scaled(x):
    return x * SCALE


@numba.njit(cache=True)
def scaled_plain(x):
    return x * SCALE
"""

PROBE_B = """\
import numba

from robosim._jit import njit
from robosim._probe_a import scaled, scaled_plain


@njit(cache=True)
def probe(x):
    return scaled(x) + 1.0


@numba.njit(cache=True)
def probe_plain(x):
    return scaled_plain(x) + 1.0
"""

# Prints where robosim came from, each probe's value and its dispatcher's cache statistics.
SCRIPT = """\
import json

import robosim
from robosim import _probe_b

out = {"file": robosim.__file__}
for name in ("probe", "probe_plain"):
    disp = getattr(_probe_b, name)
    value = disp(10.0)
    stats = disp.stats
    out[name] = {
        "value": value,
        "hits": sum(stats.cache_hits.values()),
        "misses": sum(stats.cache_misses.values()),
        "path": stats.cache_path,
    }
out["compile_s"] = robosim._jit.compile_seconds()
print(json.dumps(out))
"""


def _fresh_copy(tmp_path: Path) -> Path:
    """A copy of the package under ``tmp_path`` without its compiled-code cache."""
    package = tmp_path / "robosim"
    shutil.copytree(
        Path(robosim.__file__).parent, package, ignore=shutil.ignore_patterns("__pycache__")
    )
    return package


def _env(root: Path) -> dict[str, str]:
    """The environment of a process that imports the copy under ``root``, caching in it."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env["PYTHONPATH"] = str(root)
    return env


def _run(root: Path) -> dict:
    """Run SCRIPT in a new interpreter that imports the copy of robosim under ``root``; its
    stderr as ``"stderr"``."""
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT],
        env=_env(root),
        cwd=root,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return {**json.loads(done.stdout.splitlines()[-1]), "stderr": done.stderr}


@pytest.mark.slow
def test_an_edit_to_another_module_recompiles_and_nothing_else_does(tmp_path: Path) -> None:
    package = _fresh_copy(tmp_path)
    probe_a = package / "_probe_a.py"
    probe_a.write_text(PROBE_A.format(scale=2.0))
    (package / "_probe_b.py").write_text(PROBE_B)

    first = _run(tmp_path)
    assert Path(first["file"]).parent == package  # the copy, not the installed package
    assert first["probe"]["path"] == str(package / "__pycache__")
    for name in ("probe", "probe_plain"):
        assert first[name]["value"] == 21.0
        assert (first[name]["hits"], first[name]["misses"]) == (0, 1), first[name]
    assert list((package / "__pycache__").glob("_probe_b.probe-*.nbi"))
    # A library's use compiles without a word; the time it took is counted all the same.
    assert first["stderr"] == "" and first["compile_s"] > 0.0

    # Nothing changed: both load from the cache, nothing is compiled.
    second = _run(tmp_path)
    for name in ("probe", "probe_plain"):
        assert second[name]["value"] == 21.0
        assert (second[name]["hits"], second[name]["misses"]) == (1, 0), second[name]
    assert second["compile_s"] == 0.0

    # Another size and content, and a later mtime (Python's own .pyc check is by mtime and size).
    probe_a.write_text(PROBE_A.format(scale=3.25))
    stat = probe_a.stat()
    os.utime(probe_a, ns=(stat.st_atime_ns, stat.st_mtime_ns + 5_000_000_000))

    third = _run(tmp_path)
    assert third["probe"]["value"] == 33.5  # recompiled with the new constant
    assert (third["probe"]["hits"], third["probe"]["misses"]) == (0, 1), third["probe"]
    # The control: numba's per-file stamp sees _probe_b unchanged and loads the old code.
    assert third["probe_plain"]["value"] == 21.0, "plain numba no longer goes stale here"
    assert (third["probe_plain"]["hits"], third["probe_plain"]["misses"]) == (1, 0)


def test_cache_files_are_read_under_a_shared_lock_and_written_under_an_exclusive_one(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Two processes (pytest-xdist's workers, ``--workers 2``) compiling one function at once
    must not interleave numba's index and data writes: a save holds the function's lock file
    exclusively, a load holds it shared (others may load, nobody may save)."""
    fcntl = pytest.importorskip("fcntl")  # no lock without it (Windows): numba's own way
    import numba
    from numba.core import caching

    from robosim._jit import njit

    monkeypatch.setattr(numba.config, "CACHE_DIR", str(tmp_path))
    seen: list[tuple[str, bool | None, bool | None]] = []

    def probe(what: str) -> None:
        """(what, could another file description share the lock, could it take it whole)."""
        locks = list(tmp_path.rglob("*.lock"))
        if not locks:
            seen.append((what, None, None))
            return
        (lock,) = locks
        fd = os.open(lock, os.O_RDONLY)
        try:
            free = []
            for mode in (fcntl.LOCK_SH, fcntl.LOCK_EX):
                try:
                    fcntl.flock(fd, mode | fcntl.LOCK_NB)
                    fcntl.flock(fd, fcntl.LOCK_UN)
                    free.append(True)
                except BlockingIOError:
                    free.append(False)
            seen.append((what, *free))
        finally:
            os.close(fd)

    real_save, real_load = caching.IndexDataCacheFile.save, caching.IndexDataCacheFile.load

    def save(self, key, data):
        probe("save")
        return real_save(self, key, data)

    def load(self, key):
        probe("load")
        return real_load(self, key)

    monkeypatch.setattr(caching.IndexDataCacheFile, "save", save)
    monkeypatch.setattr(caching.IndexDataCacheFile, "load", load)

    def twice(x):
        return 2.0 * x

    assert njit(cache=True)(twice)(1.5) == 3.0  # nothing cached: compiled, then saved
    again = njit(cache=True)(twice)  # a new dispatcher, as in the next process
    assert again(1.5) == 3.0
    assert sum(again.stats.cache_hits.values()) == 1
    # numba makes the cache folder when it opens the cache, so even the first load is locked.
    assert seen == [("load", True, False), ("save", False, False), ("load", True, False)]


def _run_on_a_terminal(args: list[str], *, root: Path) -> tuple[int, str, str]:
    """``python -m robosim ARGS`` importing the copy under ``root``, its stderr a terminal (a
    pseudo-terminal) as a user's is: (status, stdout, stderr)."""
    pty = pytest.importorskip("pty")
    master, slave = pty.openpty()
    try:
        done = subprocess.run([sys.executable, "-m", "robosim", *args], env=_env(root),
                              cwd=root, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                              stderr=slave, text=True, timeout=900, check=False)
    finally:
        os.close(slave)
    err = b""
    try:
        while chunk := os.read(master, 4096):  # what the process wrote stays until read
            err += chunk
    except OSError:  # EIO: every writer has closed the terminal and all was read
        pass
    finally:
        os.close(master)
    return done.returncode, done.stdout, err.decode().replace("\r\n", "\n")


def test_a_first_run_says_once_that_it_compiles_and_a_later_run_says_nothing(
        tmp_path: Path) -> None:
    """The command line's notice on a terminal's stderr, and the summary's compile time: a cold
    cache (a fresh copy, as after installing), then a warm one; a stderr that is no terminal
    (a log, a pipe) gets no notice, whatever is compiled."""
    package = _fresh_copy(tmp_path)
    args = ["run", "paper/07", "--set", "limits.max_time=1"]

    def runtime(out: str) -> str:
        (line,) = [ln for ln in out.splitlines() if ln.startswith("runtime")]
        return line

    status, out, err = _run_on_a_terminal(args, root=tmp_path)
    assert status == 0, err
    assert list((package / "__pycache__").glob("*.nbi"))  # the copy's, not the checkout's
    assert err.splitlines() == [_jit.NOTICE]
    assert re.fullmatch(r"runtime +\d+\.\d\d s \(wall clock; \d+\.\d\d s of it compiling "
                        r"kernels, once\)", runtime(out)), out
    status, out, err = _run_on_a_terminal(args, root=tmp_path)
    assert status == 0, err
    assert err == ""
    assert re.fullmatch(r"runtime +\d+\.\d\d s \(wall clock\)", runtime(out)), out

    # A rule not run yet compiles its own update, stderr a pipe (a log): without a word.
    piped = subprocess.run([sys.executable, "-m", "robosim", *args, "--rule", "dempster"],
                           env=_env(tmp_path), cwd=tmp_path, capture_output=True, text=True,
                           timeout=900, check=False)
    assert piped.returncode == 0, piped.stderr
    assert piped.stderr == ""
    assert "s of it compiling kernels" in runtime(piped.stdout), piped.stdout
