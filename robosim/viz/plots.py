"""Figures of ``robosim compare --plot DIR`` and ``robosim report --plot`` (matplotlib, the
optional ``plot`` extra). Imported only when figures are asked for: matplotlib is not needed
otherwise.

Per world two PNG files: ``<world>_metrics.png``, each map metric over simulated time, one line
per rule (the mean over the seeds still running at that time; thin lines: each seed), and
``<world>_maps.png``, the ground truth beside each rule's final map for the first seed, the
false-free cells (occupied, decided empty) marked with red crosses.
"""

from __future__ import annotations

import io
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

try:
    # The figures are drawn on matplotlib's object API, never pyplot: no backend is chosen or
    # switched (savefig picks the PNG canvas itself), and no window can open.
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
except ImportError as exc:  # pragma: no cover - depends on the installation
    from robosim.errors import UsageError

    raise UsageError("--plot needs matplotlib: pip install 'robosim-dsmt[plot]'") from exc

from robosim.atomic import write_bytes_atomic
from robosim.evidence.base import EMPTY
from robosim.evidence.metrics import FREE, METRIC_NAMES, OCCUPIED, UNOBSERVABLE
from robosim.viz.colours import mass_colors

#: Titles of the metric panels.
TITLES = {
    "coverage": "coverage (free cells decided)", "accuracy": "accuracy (decided cells)",
    "false_free_rate": "false-free rate (occupied decided empty)",
    "unobservable_decided_empty": "unobservable cells decided empty",
    "false_obstacle_rate": "false-obstacle rate", "brier": "Brier score of BetP(O)",
    "log_loss": "log loss of BetP(O), nats", "mean_conflict": "mean conflict of the fusions",
    "mean_unknown": "mean unknown mass m_U",
}
RULE_COLOURS = {"dsmh": "#1f77b4", "dempster": "#d62728", "pcr5": "#2ca02c",
                "logodds": "#9467bd"}


def _slug(label: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", Path(label).stem).strip("_") or "world"


def save_png(fig: Any, path: Path, *, dpi: int = 110, option: str = "--plot") -> None:
    """Write the figure as PNG atomically (temporary file beside it, then renamed). A symbolic
    link, a FIFO or any other non-regular file at ``path``, or a file the command reads, is
    refused, and a write that fails (a full disk) leaves no file and the earlier one there:
    :class:`~robosim.outputs.OutputError` naming ``option`` and the path."""
    from robosim.outputs import check_target, output_error

    check_target(path, option)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    try:
        write_bytes_atomic(path, buf.getvalue())
    except OSError as exc:
        raise output_error(exc, f"{option} {path}") from None


def _mean_by_step(series: list[dict[str, list[float]]], name: str) -> tuple[np.ndarray,
                                                                           np.ndarray]:
    """Times and the mean of ``name`` over the runs that have a sample at each time."""
    acc: dict[float, list[float]] = {}
    for s in series:
        for t, v in zip(s["time_s"], s[name], strict=True):
            if v is not None and np.isfinite(v):
                acc.setdefault(float(t), []).append(float(v))
    ts = np.array(sorted(acc))
    return ts, np.array([np.mean(acc[t]) for t in ts])


def metrics_figure(runs: list[dict[str, Any]], title: str) -> Any:
    """Each metric over time, one line per rule (mean over seeds) and thin lines per seed."""
    fig = Figure(figsize=(13, 9.5))
    axes = fig.subplots(3, 3, sharex=True)
    rules = list(dict.fromkeys(r["rule"] for r in runs))
    for ax, name in zip(axes.flat, METRIC_NAMES, strict=True):
        for rule in rules:
            rs = [r["series"] for r in runs if r["rule"] == rule]
            colour = RULE_COLOURS.get(rule)
            for s in rs:
                ax.plot(s["time_s"], [np.nan if v is None else v for v in s[name]],
                        color=colour, alpha=0.15, lw=0.7)
            t, m = _mean_by_step(rs, name)
            ax.plot(t, m, color=colour, lw=1.8, label=rule)
        ax.set_title(TITLES[name], fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("simulated time, s")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(title + " — mean over seeds (thin: each seed)", fontsize=11)
    return fig


def _extent(run: dict[str, Any]) -> tuple[float, float, float, float]:
    ny, nx = run["truth"].shape
    cs = run["cell_size_m"]
    x0, y0 = run["x_min_m"], run["y_min_m"]
    return (x0, x0 + nx * cs, y0, y0 + ny * cs)


def maps_figure(runs: list[dict[str, Any]], title: str) -> Any:
    """The truth beside each rule's final map (the first seed of each rule), false-free cells
    marked."""
    firsts: dict[str, dict[str, Any]] = {}
    for r in runs:
        firsts.setdefault(r["rule"], r)
    n = len(firsts) + 1
    fig = Figure(figsize=(3.6 * n, 3.4))
    axes = fig.subplots(1, n, squeeze=False)
    any_run = next(iter(firsts.values()))
    truth = any_run["truth"]
    ext = _extent(any_run)
    cmap = ListedColormap(["#ffffff", "#701014", "#9fb3c8"])  # free, occupied, unobservable
    ax = axes[0, 0]
    ax.imshow(truth, origin="lower", extent=ext, cmap=cmap, vmin=0, vmax=2,
              interpolation="nearest")
    ax.set_title(f"truth: {int(np.sum(truth == FREE))} free, {int(np.sum(truth == OCCUPIED))} "
                 f"occupied,\n{int(np.sum(truth == UNOBSERVABLE))} unobservable (blue-grey)",
                 fontsize=8)
    for ax, (rule, r) in zip(axes[0, 1:], firsts.items(), strict=True):
        ax.imshow(mass_colors(r["masses"]), origin="lower", extent=ext,
                  interpolation="nearest")
        dec = _decide(r["masses"])
        ff = (r["truth"] == OCCUPIED) & (dec == EMPTY)
        rows, cols = np.nonzero(ff)
        cs = r["cell_size_m"]
        ax.plot(r["x_min_m"] + (cols + 0.5) * cs, r["y_min_m"] + (rows + 0.5) * cs, "x",
                color="red", ms=4, mew=1.2)
        f = r["final"]
        ax.set_title(f"{rule}, seed {r['seed']}: {len(rows)} false-free cells\ncoverage "
                     f"{f['coverage']:.2f}, false-free rate {f['false_free_rate']:.3f}",
                     fontsize=8)
    for ax in axes.flat:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(title + " — final maps (white empty, dark red obstacle, grey unknown; "
                 "red x: occupied cell decided empty)", fontsize=9)
    return fig


def _decide(masses: np.ndarray) -> np.ndarray:
    from robosim.evidence.base import decide

    return decide(masses)


def plot_paths(labels: Sequence[str], folder: Path) -> dict[str, dict[str, Path]]:
    """The figures' paths in ``folder`` by world label (each label once, in first-seen order)
    and kind (``"metrics"``, ``"maps"``): what :func:`write_plots` writes, known before the
    runs so that every target can be checked first."""
    out: dict[str, dict[str, Path]] = {}
    used: set[str] = set()
    for label in labels:
        if label in out:
            continue
        slug = base = _slug(label)
        k = 2
        while slug in used:
            slug = f"{base}_{k}"
            k += 1
        used.add(slug)
        out[label] = {kind: folder / f"{slug}_{kind}.png" for kind in ("metrics", "maps")}
    return out


def write_plots(runs: list[dict[str, Any]], folder: Path) -> list[Path]:
    """Both figures for every world of ``runs`` (in their order) into ``folder``; the paths."""
    by_world: dict[str, list[dict[str, Any]]] = {}
    for r in runs:
        by_world.setdefault(r["label"], []).append(r)
    written: list[Path] = []
    paths = plot_paths(list(by_world), folder)
    for label, rs in by_world.items():
        title = f"{rs[0]['summary']['world']}"
        for kind, make in (("metrics", metrics_figure), ("maps", maps_figure)):
            path = paths[label][kind]
            save_png(make(rs, title), path)
            written.append(path)
    return written
