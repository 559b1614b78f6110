"""The study of docs/real.md: the four fusion rules on real robots' logs, scored against each log's
yardstick, and the eight-sonar log's map by rule, in one command.

    python -m perf.real_study [--datasets DIR] [--cells 0.1 0.05] [--pictures DIR] [--json PATH]

For each laser log (the Intel Research Lab, Freiburg building 079) and each cell size, every rule
maps the log (``robosim.logs.mapping.map_log``, timed: reading and checking the log, then fusing
it), the yardstick is built once (``robosim.logs.yardstick``) and each map is scored by the map
metrics (``robosim.evidence.metrics``). The eight-sonar log has no laser, so no yardstick: its maps
by rule are drawn side by side (``--pictures``) with their counts of decided cells. Prints
Markdown tables, the commit and the load average; ``--json`` writes every figure.

    python -m perf.real_study --drift [--drift-logs LOG ...] [--drift-cell 0.1] [--seeds 0 1 2 3 4]

runs the drift study instead (docs/real.md, "Drift"; ``robosim.logs.drift``): each rule's map of
the log's corrected poses, of the poses with Stage's odometry drift (a draw per seed), and of the
poses the sonar correction makes of the drifted odometry, on the clean map's cells and scored
against its yardstick, with the trajectories' errors; means and 95% intervals over the seeds.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np

from robosim.argtypes import int_at_least, positive_float
from robosim.evidence.metrics import grid_metrics
from robosim.logs.base import read_log
from robosim.logs.mapping import log_path, map_log, map_picture, write_png
from robosim.logs.yardstick import build_yardstick

HERE = Path(__file__).resolve().parent
DEFAULT_DATASETS = HERE.parent.parent / "shared" / "datasets"
RULES = ("dsmh", "dempster", "pcr5", "logodds")
LASER_LOGS = {"Intel": "real/carmen/intel-corrected.log.gz",
              "Freiburg 079": "real/carmen/freiburg-079-corrected.log.gz"}
SONAR_LOG = "real/udacity_8sonar"
COLUMNS = ("coverage", "accuracy", "false_free_rate", "false_obstacle_rate", "brier", "log_loss",
           "mean_conflict", "unobservable_decided_empty")


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, check=True,
                              capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def laser_study(datasets: Path, cells: list[float]) -> list[dict]:
    """One row per (log, cell size, rule): the map's times and its scores."""
    rows = []
    for name, rel in LASER_LOGS.items():
        path = datasets / rel
        for cs in cells:
            truth = None
            for rule in RULES:
                t = time.perf_counter()
                lm = map_log(path, rule=rule, cell_size_m=cs, track_conflict=True)
                wall = time.perf_counter() - t
                g = lm.grid
                if truth is None:
                    t = time.perf_counter()
                    ys = build_yardstick(read_log(path), x_min_m=g.x_min_m, y_min_m=g.y_min_m,
                                         cell_size_m=cs, shape=g.shape)
                    truth = ys.truth(g.shape)
                    ys_s = time.perf_counter() - t
                m = grid_metrics(g, truth)
                rows.append({"log": name, "cell_m": cs, "rule": rule, "map_s": round(wall, 2),
                             "check_s": round(lm.seconds["check"], 2),
                             "fuse_s": round(lm.seconds["fuse"], 2),
                             "yardstick_s": round(ys_s, 2), "cells": g.shape[0] * g.shape[1],
                             "scans": lm.survey.scans["laser"], **m})
                print(f"  {name} {cs} m {rule}: {wall:.1f} s", flush=True)
    return rows


def sonar_study(datasets: Path, cell_m: float, pictures: Path | None) -> list[dict]:
    """The eight-sonar log by rule: decided cells, and the maps side by side."""
    path = datasets / SONAR_LOG
    rows, images = [], []
    xy = log_path(path)
    for rule in RULES:
        lm = map_log(path, rule=rule, cell_size_m=cell_m, track_conflict=True)
        st = lm.stats()
        rows.append({"rule": rule, "cell_m": cell_m, **st["cells"],
                     "mean_conflict": lm.grid.conflict_sum / max(1, lm.grid.updates)})
        images.append(map_picture(lm.grid, path_xy=xy, max_px=400))
    if pictures is not None:
        pictures.mkdir(parents=True, exist_ok=True)
        gap = np.full((images[0].shape[0], 8, 3), 255, dtype=np.uint8)
        strip = np.concatenate([x for im in images for x in (im, gap)][:-1], axis=1)
        write_png(pictures / "udacity8_by_rule.png", strip)
    return rows


def laser_pictures(datasets: Path, pictures: Path, cell_m: float) -> None:
    """The Intel log's map by DSmH and its yardstick, side by side."""
    from robosim.evidence.base import plane_masses
    from robosim.evidence.grid import EvidenceGrid
    from robosim.evidence.metrics import FREE, OCCUPIED

    path = datasets / LASER_LOGS["Intel"]
    lm = map_log(path, rule="dsmh", cell_size_m=cell_m)
    g = lm.grid
    ys = build_yardstick(read_log(path), x_min_m=g.x_min_m, y_min_m=g.y_min_m,
                         cell_size_m=cell_m, shape=g.shape)
    t = ys.truth(g.shape)
    m = plane_masses(g.shape)
    m[..., 2] = 1.0
    for code, k in ((FREE, 0), (OCCUPIED, 1)):
        m[t == code] = 0.0
        m[t == code, k] = 1.0
    ref = EvidenceGrid.from_masses(m, x_min_m=g.x_min_m, y_min_m=g.y_min_m, cell_size_m=cell_m)
    a, b = map_picture(g, max_px=700), map_picture(ref, max_px=700)
    gap = np.full((a.shape[0], 8, 3), 255, dtype=np.uint8)
    write_png(pictures / "intel_dsmh_and_yardstick.png", np.concatenate([a, gap, b], axis=1))


DRIFT_COLUMNS = ("coverage", "accuracy", "false_free_rate", "false_obstacle_rate", "brier")
TRAJ_COLUMNS = ("pos_mean_m", "pos_p95_m", "pos_final_m", "heading_mean_deg",
                "heading_final_deg")


def drift_study(datasets: Path, logs: list[str], cell_m: float, seeds: list[int]
                ) -> dict[str, list[dict]]:
    """The drift study of docs/real.md: for each log, every rule's map of the corrected poses
    (clean), of the poses with Stage's odometry drift added (one draw per seed), and of the
    poses the sonar correction gives from the drifted odometry, all on the clean map's grid
    and scored against its yardstick; and the two trajectories' errors against the log's."""
    from robosim.logs.drift import corrected, drifted, trajectory_error, with_poses
    from robosim.logs.mapping import MapSettings, grid_geometry, laser_model, survey
    from robosim.sensing.odometry import STAGE_ODOM_ERROR

    err = STAGE_ODOM_ERROR
    eps = laser_model(MapSettings()).eps_m  # the laser model's range error, its default
    maps, trajs = [], []
    for name in logs:
        path = datasets / LASER_LOGS[name]
        records = list(read_log(path))
        truth, geo = None, None
        for rule in RULES:
            lm = map_log(path, rule=rule, cell_size_m=cell_m, track_conflict=True)
            g = lm.grid
            if truth is None:
                ny, nx = g.shape
                geo = (g.x_min_m, g.y_min_m, nx * cell_m, ny * cell_m)
                ys = build_yardstick(read_log(path), x_min_m=g.x_min_m, y_min_m=g.y_min_m,
                                     cell_size_m=cell_m, shape=g.shape)
                truth = ys.truth(g.shape)
            maps.append({"log": name, "cell_m": cell_m, "poses": "clean", "rule": rule,
                         "seed": None, **grid_metrics(g, truth)})
        for seed in seeds:
            drift = [r.pose for r in drifted(records, error=err, seed=seed)]
            sv = survey(drifted(records, error=err, seed=seed), MapSettings())
            t = time.perf_counter()
            corr = corrected(records, error=err, seed=seed, cell_size_m=cell_m, eps_m=eps,
                             geometry=grid_geometry(sv, cell_m))
            corr_s = time.perf_counter() - t
            for poses, kind in ((drift, "drifted"), (corr.poses, "corrected")):
                trajs.append({"log": name, "cell_m": cell_m, "poses": kind, "seed": seed,
                              **trajectory_error(records, poses),
                              **({"tries": corr.tries, "applied": corr.applied,
                                  "correct_s": round(corr_s, 2)} if kind == "corrected"
                                 else {})})
                for rule in RULES:
                    lm = map_log(path, rule=rule, cell_size_m=cell_m, track_conflict=True,
                                 geometry=geo,
                                 transform=lambda it, p=poses: with_poses(it, p))
                    maps.append({"log": name, "cell_m": cell_m, "poses": kind, "rule": rule,
                                 "seed": seed, **grid_metrics(lm.grid, truth)})
            print(f"  drift {name} seed {seed}: corrected in {corr_s:.1f} s "
                  f"({corr.applied} of {corr.tries} corrections moved the pose)", flush=True)
    return {"maps": maps, "trajectories": trajs}


def _ci(rows: list[dict], key: str) -> str:
    from robosim.experiments.stats import mean_ci

    ci = mean_ci([r[key] for r in rows])
    digits = 2 if key.endswith(("_m", "_deg")) else 4
    if ci["n"] < 2:
        return f"{ci['mean']:.{digits}f}"
    return f"{ci['mean']:.{digits}f} ± {(ci['hi'] - ci['lo']) / 2:.{digits}f}"


def drift_tables(study: dict[str, list[dict]]) -> str:
    """The drift study as Markdown: the maps' scores by log, rule and poses (mean ± the half
    width of the 95% interval over the seeds), and the trajectories' errors."""
    maps, trajs = study["maps"], study["trajectories"]
    out = ["| log | cell (m) | rule | poses | seeds | " + " | ".join(DRIFT_COLUMNS) + " |",
           "|---" * (5 + len(DRIFT_COLUMNS)) + "|"]
    keys = sorted({(r["log"], r["cell_m"], r["rule"]) for r in maps},
                  key=lambda k: (k[0], -k[1], RULES.index(k[2])))
    for log, cs, rule in keys:
        for kind in ("clean", "drifted", "corrected"):
            rows = [r for r in maps if (r["log"], r["cell_m"], r["rule"], r["poses"])
                    == (log, cs, rule, kind)]
            if rows:
                out.append(f"| {log} | {cs} | {rule} | {kind} | {len(rows)} | "
                           + " | ".join(_ci(rows, c) for c in DRIFT_COLUMNS) + " |")
    out += ["", "| log | cell (m) | poses | seeds | " + " | ".join(TRAJ_COLUMNS) + " |",
            "|---" * (4 + len(TRAJ_COLUMNS)) + "|"]
    for log, cs in sorted({(r["log"], r["cell_m"]) for r in trajs}):
        for kind in ("drifted", "corrected"):
            rows = [r for r in trajs if (r["log"], r["cell_m"], r["poses"]) == (log, cs, kind)]
            out.append(f"| {log} | {cs} | {kind} | {len(rows)} | "
                       + " | ".join(_ci(rows, c) for c in TRAJ_COLUMNS) + " |")
    return "\n".join(out)


def _fmt(v) -> str:
    if isinstance(v, float):
        return "-" if v != v else f"{v:.4f}"
    return str(v)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--datasets", type=Path, default=DEFAULT_DATASETS)
    p.add_argument("--cells", type=positive_float, nargs="+", default=[0.1, 0.05], metavar="M")
    p.add_argument("--sonar-cell", type=positive_float, default=0.1, metavar="M")
    p.add_argument("--pictures", type=Path, metavar="DIR")
    p.add_argument("--json", type=Path, metavar="PATH")
    p.add_argument("--drift", action="store_true",
                   help="run the drift study instead: drifted and corrected poses, by seed")
    p.add_argument("--drift-logs", nargs="+", choices=sorted(LASER_LOGS), default=["Intel"],
                   metavar="LOG")
    p.add_argument("--drift-cell", type=positive_float, default=0.1, metavar="M")
    p.add_argument("--seeds", type=int_at_least(0, "a seed"), nargs="+", default=[0, 1, 2, 3, 4],
                   metavar="N")
    args = p.parse_args(argv)
    if not (args.datasets / "real").is_dir():
        p.error(f"--datasets {args.datasets}: no real/ folder in it")
    load0 = os.getloadavg()
    if args.drift:
        study = drift_study(args.datasets, args.drift_logs, args.drift_cell, args.seeds)
        load1 = os.getloadavg()
        print(f"\ncommit {_commit()}, load average {load0[0]:.1f} at the start, "
              f"{load1[0]:.1f} at the end (1 min)\n")
        if args.json is not None:
            args.json.write_text(json.dumps({"commit": _commit(), "load": [load0, load1],
                                             **study}, indent=1, default=float))
        print(drift_tables(study))
        return 0
    laser = laser_study(args.datasets, args.cells)
    sonar = sonar_study(args.datasets, args.sonar_cell, args.pictures)
    if args.pictures is not None:
        laser_pictures(args.datasets, args.pictures, min(args.cells))
    load1 = os.getloadavg()
    print(f"\ncommit {_commit()}, load average {load0[0]:.1f} at the start, {load1[0]:.1f} at "
          "the end (1 min)\n")
    print("| log | cell (m) | rule | map (s) | " + " | ".join(COLUMNS) + " |")
    print("|---" * (4 + len(COLUMNS)) + "|")
    for r in laser:
        print(f"| {r['log']} | {r['cell_m']} | {r['rule']} | {r['map_s']:.1f} | "
              + " | ".join(_fmt(r[c]) for c in COLUMNS) + " |")
    print("\n| eight-sonar log, rule | cell (m) | empty | obstacle | unknown | mean conflict |")
    print("|---|---|---|---|---|---|")
    for r in sonar:
        print(f"| {r['rule']} | {r['cell_m']} | {r['empty']} | {r['obstacle']} | "
              f"{r['unknown']} | {r['mean_conflict']:.4f} |")
    if args.json is not None:
        args.json.write_text(json.dumps({"commit": _commit(), "load": [load0, load1],
                                         "laser": laser, "sonar": sonar}, indent=1,
                                        default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
