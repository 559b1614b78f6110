"""The figures' module draws on matplotlib's object API: importing it chooses no backend and
loads no pyplot, and a figure it saves is a whole PNG."""

from __future__ import annotations

import subprocess
import sys

import pytest

pytest.importorskip("matplotlib")


def test_importing_the_plots_switches_no_backend_and_loads_no_pyplot():
    code = ("import sys, matplotlib; before = matplotlib.rcParams['backend']; "
            "import robosim.viz.plots; "
            "print(matplotlib.rcParams['backend'] == before, 'matplotlib.pyplot' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, env={"MPLBACKEND": "svg", "PATH": ""})
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True", "False"]


def test_a_saved_figure_is_a_png_and_leaves_no_temporary(tmp_path):
    from robosim.viz import plots

    fig = plots.Figure(figsize=(2, 2))
    fig.subplots().plot([0, 1], [1, 0])
    plots.save_png(fig, tmp_path / "f.png")
    assert (tmp_path / "f.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in tmp_path.iterdir()] == ["f.png"]
