"""The wheel works outside the checkout: bundled worlds, the command, its version.

The wheel is built from a copy of this checkout (its sources, without what builds leave) and
installed into a fresh virtual environment, without its dependencies, which the new environment
borrows from the one running the tests (a path line, not the editable install's finder): what
is tested is the wheel's own content and entry point. That the declared dependencies suffice is
what CI's run against the lowest allowed versions checks.
"""

from __future__ import annotations

import fcntl
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

# A wheel built and installed, its numba cache cold; both tests on one worker, which builds it.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("installed-wheel")]

REPO = Path(__file__).resolve().parents[2]
#: What a copy of the checkout leaves out at its top: a checkout's git data, CI's venv, and what
#: builds leave (setuptools' build/ would be packed into the wheel, stale modules included).
NOT_SOURCES = {".git", ".venv", "build", "dist", "out", ".pytest_cache", ".ruff_cache",
               ".hypothesis"}


def _sources(folder: str, names: list[str]) -> set[str]:
    """For ``shutil.copytree``: the names in ``folder`` not to copy."""
    skip = {n for n in names if n == "__pycache__" or n.endswith(".egg-info")}
    if Path(folder) == REPO:
        skip |= NOT_SOURCES & set(names)
    return skip


def _can_build_here() -> bool:
    """Whether this environment has the build backend pyproject.toml asks for (setuptools >=
    77.0.3, which has its own bdist_wheel): then the wheel is built offline, else in pip's
    isolated build environment, which downloads the backend."""
    if importlib.util.find_spec("setuptools") is None:
        return False
    import setuptools

    parts = [int(p) if p.isdigit() else 0 for p in setuptools.__version__.split(".")[:3]]
    return tuple(parts + [0] * (3 - len(parts))) >= (77, 0, 3)


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The ``bin`` folder of a fresh venv holding the wheel of this checkout: made once per test
    session, under pytest-xdist too (its workers' temporary folders share this session's
    parent folder: the first to take the lock builds, the others wait and use it)."""
    base = tmp_path_factory.getbasetemp()
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    with open(shared / "install.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        bin_dir = shared / "install" / "venv" / "bin"
        if not (bin_dir / "robosim").exists():
            shutil.rmtree(shared / "install", ignore_errors=True)  # a build that failed
            (shared / "install").mkdir()
            _install(shared / "install")
        return bin_dir


def _install(root: Path) -> None:
    """Build the wheel from a copy of the checkout and install it into ``root/venv``."""
    dist = root / "dist"
    # Built from a copy: setuptools writes build/ and *.egg-info into the folder it builds,
    # which in the checkout would race with another build and reuse the modules left in
    # build/lib.
    src = root / "src"
    shutil.copytree(REPO, src, ignore=_sources)
    isolation = ["--no-build-isolation"] if _can_build_here() else []
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", *isolation,
                    "-w", str(dist), str(src)], check=True, timeout=600)
    (wheel,) = dist.glob("robosim_dsmt-*.whl")
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
    assert "robosim/data/worlds/paper/07_right_angle_and_z_wall.yaml" in names
    assert not any(n.startswith(("tests/", "perf/", "docs/")) for n in names)
    env = root / "venv"
    venv.EnvBuilder(with_pip=True).create(env)
    py = env / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "--quiet", "--no-deps", "--no-index",
                    str(wheel)], check=True, timeout=600)
    # The dependencies of the running environment, by a plain path line: no editable finder.
    site = subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()"
                           "['purelib'])"], capture_output=True, text=True, check=True)
    deps = sysconfig.get_paths()["purelib"]
    Path(site.stdout.strip(), "zz_test_deps.pth").write_text(deps + "\n")


def robosim(bin_dir: Path, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(bin_dir / "robosim"), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=600)


def test_the_installed_package_is_the_wheel(installed: Path, tmp_path: Path) -> None:
    done = subprocess.run([str(installed / "python"), "-c",
                           "import robosim; print(robosim.__file__); print(robosim.__version__)"],
                          cwd=tmp_path, capture_output=True, text=True, check=True)
    where, version = done.stdout.split()
    assert Path(where).is_relative_to(installed.parent) and not Path(where).is_relative_to(REPO)
    from importlib.metadata import version as meta_version

    assert version == meta_version("robosim-dsmt") != "0+unknown"
    v = robosim(installed, "--version", cwd=tmp_path)
    assert v.returncode == 0 and v.stdout.strip() == f"robosim {version}"


def test_table1_and_a_named_world_run_from_outside_the_checkout(installed: Path,
                                                                tmp_path: Path) -> None:
    t1 = robosim(installed, "table1", "--json", cwd=tmp_path)
    assert t1.returncode == 0, t1.stderr
    rows = json.loads(t1.stdout)
    assert [r["scene"] for r in rows] == list(range(1, 12))
    assert sum(r["success"] for r in rows) == 10 and not rows[9]["success"]  # as the paper
    run = robosim(installed, "run", "paper/07", "--gif", "x.gif", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "outcome        goal (success)" in run.stdout
    assert (tmp_path / "x.gif").read_bytes()[:6] == b"GIF89a"
    listed = robosim(installed, "worlds", cwd=tmp_path)
    assert "paper/07_right_angle_and_z_wall" in listed.stdout.split()
    missing = robosim(installed, "run", "paper/77", cwd=tmp_path)
    assert missing.returncode == 2 and "robosim worlds" in missing.stderr
