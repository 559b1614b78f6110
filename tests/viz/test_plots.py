"""The figures' module draws on matplotlib's object API: importing it chooses no backend and
loads no pyplot, and a figure it saves is a whole PNG."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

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


# --- what a figure may be written over ----------------------------------------------------------


def _report_store(folder: Path) -> Path:
    from tests._cli import SMALL, robosim

    (folder / "w.yaml").write_text(SMALL + "limits: {max_time: 1}\n")
    (folder / "s.yaml").write_text("worlds: [w.yaml]\nseeds: [0, 1]\n")
    r = robosim("sweep", str(folder / "s.yaml"), "--store", str(folder / "r.db"))
    assert r.returncode == 0, r.stderr
    return folder / "r.db"


@pytest.mark.parametrize("kind", ["symlink", "fifo"])
def test_report_plot_never_writes_through_a_link_or_into_a_fifo(tmp_path, kind):
    pytest.importorskip("matplotlib")
    from robosim.experiments.report import MEASURES
    from tests._cli import one_line_error, robosim

    db = _report_store(tmp_path)
    out = tmp_path / "plots"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    for m in MEASURES:
        if kind == "symlink":
            (out / f"{m}.png").symlink_to(victim)
        else:
            os.mkfifo(out / f"{m}.png")
    p = robosim("report", str(db), "--plot", str(out))
    one_line_error(p, "--plot", "symbolic link" if kind == "symlink" else "not a regular file")
    assert p.stdout == ""  # refused before the table: every target is checked first
    assert victim.read_text() == "keep me"
    assert all((out / f"{m}.png").is_symlink() if kind == "symlink"
               else (out / f"{m}.png").is_fifo() for m in MEASURES)
    assert sorted(x.name for x in out.iterdir()) == sorted(f"{m}.png" for m in MEASURES)


def test_a_figure_on_a_full_disk_is_one_error_and_keeps_the_earlier_file(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    import errno

    from robosim.outputs import OutputError
    from robosim.viz import plots

    path = tmp_path / "a.png"
    path.write_bytes(b"earlier")

    def full(self, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(Path, "write_bytes", full)
    fig = plots.Figure(figsize=(2, 2))
    fig.subplots().plot([0, 1], [0, 1])
    with pytest.raises(OutputError, match=r"cannot write --plot .*a\.png: no space left"):
        plots.save_png(fig, path)
    monkeypatch.undo()
    assert path.read_bytes() == b"earlier"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.png"]


def test_compare_plot_checks_every_target_before_the_runs(tmp_path):
    """A link at the second world's figure is refused before any run: nothing printed, no
    figure written, the link's target as it was."""
    pytest.importorskip("matplotlib")
    from robosim.viz.plots import plot_paths
    from tests._cli import one_line_error, robosim

    out = tmp_path / "plots"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    worlds = ["paper/01", "paper/07"]
    paths = plot_paths(worlds, out)
    paths["paper/07"]["maps"].symlink_to(victim)
    p = robosim("compare", *worlds, "--seeds", "0", "--rules", "dsmh", "--plot", str(out))
    one_line_error(p, "--plot", "symbolic link")
    assert p.stdout == ""
    assert [x.name for x in out.iterdir()] == [paths["paper/07"]["maps"].name]
    assert victim.read_text() == "keep me"


def test_plot_paths_are_the_files_write_plots_writes():
    from robosim.viz.plots import plot_paths

    got = plot_paths(["a/w.yaml", "b/w.yaml", "a/w.yaml"], Path("out"))
    assert list(got) == ["a/w.yaml", "b/w.yaml"]
    names = [p.name for kinds in got.values() for p in kinds.values()]
    assert len(set(names)) == 4  # two worlds of one name still get files of their own
