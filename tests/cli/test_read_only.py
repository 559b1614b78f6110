"""robosim installed where nothing can be written (the package folder, the home, perhaps
the temporary folder): a run still works, caching its compiled code only where it can."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from tests._cli import SMALL, robosim_process, world
from tests.conftest import PAPER

pytestmark = pytest.mark.slow  # nothing cached: every kernel compiled in the run

SCENE = PAPER / "07_right_angle_and_z_wall.yaml"
DEEP = PAPER / "10_deep_u_trap.yaml"


@pytest.fixture
def read_only_copy(tmp_path):
    """A copy of the package on a read-only bind mount (root and mount rights), else a skip."""
    import shutil

    src = tmp_path / "src"
    shutil.copytree(Path(__file__).resolve().parents[2] / "robosim", src / "robosim",
                    ignore=shutil.ignore_patterns("__pycache__"))
    ro = tmp_path / "ro"
    ro.mkdir()
    if subprocess.run(["mount", "--bind", str(src), str(ro)], capture_output=True).returncode:
        pytest.skip("cannot bind-mount here")
    try:
        subprocess.run(["mount", "-o", "remount,bind,ro", str(ro)], check=True,
                       capture_output=True)
        yield ro
    finally:
        subprocess.run(["umount", str(ro)], capture_output=True)


@pytest.mark.parametrize("tmpdir_writable", [True, False])
def test_runs_with_nothing_writable(tmp_path, read_only_copy, tmpdir_writable):
    w = world(tmp_path, SMALL + "limits: {max_time: 1}\n")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {k: v for k, v in os.environ.items()
           if k not in ("HOME", "XDG_CACHE_HOME", "NUMBA_CACHE_DIR")}
    env.update(PYTHONPATH=str(read_only_copy), PYTHONDONTWRITEBYTECODE="1",
               HOME=str(read_only_copy),  # exists, and cannot be written
               TMPDIR=str(tmp if tmpdir_writable else read_only_copy))
    p = robosim_process("run", str(w), "--json", env=env, cwd=tmp_path, timeout_s=300)
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr
    cached = tmp / f"robosim-numba-{os.getuid()}"
    assert cached.is_dir() == tmpdir_writable

