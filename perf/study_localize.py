"""The sonar pose correction studied along long paths: pose error against distance travelled,
dead reckoning and the correction, per scene and odometry draw, and where the correction goes
wrong.

Usage: ``python -m perf.study_localize [--worlds paper/07,...] [--seeds 5] [--min-path 100]``.

A path of at least ``--min-path`` metres is driven with the true pose by the planner, as a
patrol: leg after leg between the world's start and its goal, each leg starting where the last
ended (its own seed, so its sonar noise is its own). Its readings are then replayed offline
(open loop, as :mod:`perf.bench_localize` does) under Stage's odometry model with the scale
errors a run of seed ``s`` draws (:class:`robosim.sensing.odometry.DeadReckoning`), for
``s`` in ``0..seeds-1``, three ways:

- ``odometry``: dead reckoning;
- ``sonar``: the correction against its own map (``localization: sonar``);
- ``oracle``: the correction against the map fused from every reading at the true pose, not
  updated (an upper bound on what matching these echoes can give: the map has no drift).

Printed per world and mode: the position error (m) at each ``--every`` metres of travel and at
the end (mean and range over the draws), the final heading error (deg), the map's accuracy
against the truth, and, for the corrections, what the matches did: the share of matches that
moved the pose, the share of those that moved it nearer the truth, and the echoes per match.
``--json FILE`` writes every figure.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

from robosim.argtypes import positive_float, positive_int
from robosim.evidence.metrics import grid_metrics
from robosim.geometry import poses_to_world
from robosim.sensing.localize import (
    MatchParams,
    SonarCorrector,
    compose,
    corrector_map,
    relative,
)
from robosim.sensing.odometry import STAGE_ODOM_ERROR, DeadReckoning, OdometryParams
from robosim.sim.simulation import Simulation, make_grid
from robosim.world.overrides import load_world_with_sets
from robosim.world.truth import world_truth

MODES = ("odometry", "sonar", "oracle")


def load(world: str):
    """The world named ``world`` with the planner: a world file or bundled world, or
    ``stage:CASE`` for a case of :data:`perf.bench_buildings.CASES` (Stage's floor plans)."""
    if world.startswith("stage:"):
        from perf.bench_buildings import CASES, DEFAULT_STAGE
        from robosim.world.loading import load_stage_world

        case = world[len("stage:"):]
        if case not in CASES:
            raise ValueError(f"{world}: no such case of perf.bench_buildings "
                             f"(its cases: {', '.join(CASES)})")
        file, start, goal = CASES[case]
        return load_stage_world(DEFAULT_STAGE / file, start=start,
                                goal=goal).with_overrides(controller="planner")
    return load_world_with_sets(world, [("controller.type", "planner")])


def patrol(world: str, *, min_path_m: float, max_legs: int = 12):
    """The planner driven with the true pose between the world's start and goal until the path
    is ``min_path_m`` long: the first leg's world, a simulation (for the ring), the true pose
    at each reading, the readings' ranges, and the mean step's wall time (s)."""
    w0 = load(world)
    ends = [w0.goal_xy, w0.start_pose[:2]]
    poses, ranges, path, t, sim0 = [], [], 0.0, 0.0, None
    start = w0.start_pose
    for leg in range(max_legs):
        w = w0 if leg == 0 else w0.with_overrides(
            seed=w0.seed + leg, start=(start[0], start[1], math.degrees(start[2])),
            goal=ends[leg % 2])
        sim = Simulation(w)
        sim0 = sim0 or sim
        while sim.outcome is None:
            t0 = time.perf_counter()
            obs = sim.observe()
            if obs is None:
                break
            if poses:
                inc = relative(poses[-1], sim.sensed_pose)
                path += math.hypot(inc[0], inc[1])
            poses.append(sim.sensed_pose)
            ranges.append(sim.ranges_m.copy())
            sim.step_with(sim.controller(obs))
            t += time.perf_counter() - t0
        start = sim.pose
        if path >= min_path_m:
            break
    return w0, sim0, poses, ranges, t / max(1, len(poses))


def oracle_grid(w, sim, poses, ranges, params: MatchParams | None = None):
    """The corrector's map (``params``' cell) fused from every reading at its true pose."""
    g = corrector_map(make_grid(w), params or MatchParams())
    for p, r in zip(poses, ranges, strict=True):
        g.update(sim.ring.world_poses(*p), r)
    return g


def replay(w, sim, poses, ranges, err, *, mode: str, params: MatchParams | None = None,
           oracle=None, every_m: float = 10.0) -> dict:
    """The readings replayed under odometry with scale errors ``err`` (x, y, heading), the
    grid fed at the estimate, corrected as ``mode`` says: the position error (m) at each
    ``every_m`` metres of travel and at the end, the final heading error (deg), the map's
    accuracy, and the matches' counts."""
    grid = make_grid(w)
    div = sim.ring.params.divergence_rad
    cor = None
    params = params or MatchParams()
    if mode == "sonar":
        cor = SonarCorrector(corrector_map(grid, params), params, divergence_rad=div)
    elif mode == "oracle":
        cor = SonarCorrector(oracle, params, divergence_rad=div, learn=False)
    local_xy, local_h = sim.ring._xy, sim.ring._heading
    est = poses[0]
    dist, marks, t_cor = 0.0, [], 0.0
    moved = nearer = echoes = 0
    for k, true in enumerate(poses):
        if k > 0:
            inc = relative(poses[k - 1], true)
            dist += math.hypot(inc[0], inc[1])
            est = compose(est, (inc[0] * (1 + err[0]), inc[1] * (1 + err[1]),
                                inc[2] * (1 + err[2])))
        sp = poses_to_world(est[0], est[1], est[2], local_xy, local_h,
                            np.empty((len(local_h), 3)))
        grid.update(sp, ranges[k])
        if cor is not None:
            t0 = time.perf_counter()
            cor.push(sp, ranges[k])
            if cor.due():
                echoes += sum(int(np.isfinite(r).sum()) for _, r in cor._queue)
                new = cor.correct(est)
                if new != est:
                    moved += 1
                    e0 = math.hypot(est[0] - true[0], est[1] - true[1])
                    e1 = math.hypot(new[0] - true[0], new[1] - true[1])
                    nearer += e1 < e0
                est = new
            t_cor += time.perf_counter() - t0
        if dist >= every_m * (len(marks) + 1):
            marks.append(math.hypot(est[0] - true[0], est[1] - true[1]))
    th = math.degrees(math.remainder(est[2] - poses[-1][2], 2 * math.pi))
    tries = cor.tries if cor is not None else 0
    return {"marks_m": marks, "final_m": math.hypot(est[0] - poses[-1][0],
                                                    est[1] - poses[-1][1]),
            "heading_deg": abs(th), "accuracy": grid_metrics(grid, world_truth(w))["accuracy"],
            "path_m": dist, "tries": tries, "moved": moved, "nearer": nearer,
            "echoes_per_match": echoes / tries if tries else 0.0,
            "us_per_step": t_cor / len(poses) * 1e6}


def draws(seeds: int) -> list[tuple[float, float, float]]:
    """The scale errors a run of seed 0..seeds-1 draws with Stage's odom_error."""
    return [DeadReckoning(start=(0.0, 0.0, 0.0), params=OdometryParams(error=STAGE_ODOM_ERROR),
                          seed=s).scale_error for s in range(seeds)]


def cached_patrol(world: str, *, min_path_m: float, cache: Path | None):
    """:func:`patrol`, its poses and ranges kept in ``cache`` (a folder) when given: the same
    world and length give the same patrol (a run is deterministic), so a study of several
    settings drives it once."""
    if cache is None:
        return patrol(world, min_path_m=min_path_m)
    f = Path(cache) / f"{world.replace('/', '_').replace(':', '_')}-{min_path_m:g}.npz"
    if f.is_file():
        z = np.load(f)
        w = load(world)
        return (w, Simulation(w), [tuple(p) for p in z["poses"].tolist()],
                list(z["ranges"]), float(z["step_s"]))
    w, sim, poses, ranges, step_s = patrol(world, min_path_m=min_path_m)
    Path(cache).mkdir(parents=True, exist_ok=True)
    np.savez(f, poses=np.asarray(poses), ranges=np.asarray(ranges), step_s=step_s)
    return w, sim, poses, ranges, step_s


def measure(*, worlds: str = "paper/05,paper/07,paper/10,paper/11", seeds: int = 5,
            min_path_m: float = 100.0, every_m: float = 10.0,
            params: MatchParams | None = None, modes: tuple[str, ...] = MODES,
            cache: Path | None = None) -> dict:
    """Every world's patrol replayed per draw and mode (see the module's docstring)."""
    out: dict = {"odom_error": STAGE_ODOM_ERROR, "seeds": seeds, "worlds": {}}
    for name in worlds.split(","):
        w, sim, poses, ranges, step_s = cached_patrol(name, min_path_m=min_path_m, cache=cache)
        orc = oracle_grid(w, sim, poses, ranges, params) if "oracle" in modes else None
        base = make_grid(w)
        for p, r in zip(poses, ranges, strict=True):
            base.update(sim.ring.world_poses(*p), r)
        row: dict = {"steps": len(poses), "run_step_us": step_s * 1e6,
                     "truth_accuracy": grid_metrics(base, world_truth(w))["accuracy"]}
        for mode in modes:
            row[mode] = [replay(w, sim, poses, ranges, e, mode=mode, params=params,
                                oracle=orc, every_m=every_m) for e in draws(seeds)]
        out["worlds"][name] = row
    return out


def _spread(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{v.mean():.3f} [{v.min():.3f}, {v.max():.3f}]"


def report(res: dict, *, every_m: float) -> None:
    """Print :func:`measure`'s result as tables."""
    for name, row in res["worlds"].items():
        first = next(v for k, v in row.items() if k in MODES)
        print(f"\n{name}: path {first[0]['path_m']:.1f} m, {row['steps']} readings, "
              f"true-pose map accuracy {row['truth_accuracy']:.3f}, run step "
              f"{row['run_step_us']:.0f} us")
        for mode in MODES:
            if mode not in row:
                continue
            rs = row[mode]
            n = min(len(r["marks_m"]) for r in rs)
            marks = "  ".join(f"{(i + 1) * every_m:.0f}m "
                              f"{np.mean([r['marks_m'][i] for r in rs]):.3f}" for i in range(n))
            print(f"  {mode:<9} final {_spread([r['final_m'] for r in rs])} m  heading "
                  f"{_spread([r['heading_deg'] for r in rs])} deg  accuracy "
                  f"{_spread([r['accuracy'] for r in rs])}")
            print(f"            error by distance: {marks}")
            if mode != "odometry":
                tries = sum(r["tries"] for r in rs)
                moved = sum(r["moved"] for r in rs)
                nearer = sum(r["nearer"] for r in rs)
                print(f"            matches {tries}, moved {moved / max(1, tries):.2f}, nearer "
                      f"{nearer / max(1, moved):.2f}, echoes/match "
                      f"{np.mean([r['echoes_per_match'] for r in rs]):.1f}, "
                      f"{np.mean([r['us_per_step'] for r in rs]):.0f} us/step")


def match_params(items: list[str]) -> MatchParams:
    """``MatchParams`` with ``KEY=VALUE`` fields replaced (``*_rad`` in degrees, ``none``)."""
    fields = MatchParams.__dataclass_fields__
    kw: dict = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or key not in fields:
            raise ValueError(f"{item!r}: expected KEY=VALUE with KEY one of {', '.join(fields)}")
        if text.lower() == "none":
            kw[key] = None
            continue
        try:
            v = float(text)
        except ValueError:
            raise ValueError(f"{item!r}: {text!r} is not a number") from None
        kw[key] = (math.radians(v) if key.endswith("_rad")
                   else int(v) if key in ("min_points", "every_steps") else v)
    return MatchParams(**kw)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default="paper/05,paper/07,paper/10,paper/11",
                    help="worlds, comma-separated (stage:CASE for a case of "
                         "perf.bench_buildings, e.g. stage:cave)")
    ap.add_argument("--seeds", type=positive_int, default=5, help="odometry draws (seeds 0..N-1)")
    ap.add_argument("--min-path", type=positive_float, default=100.0, help="patrol length, m")
    ap.add_argument("--every", type=positive_float, default=10.0, help="error marks, m")
    ap.add_argument("--modes", default=",".join(MODES), help="of " + ", ".join(MODES))
    ap.add_argument("--match", action="append", default=[], metavar="KEY=VALUE",
                    help="a MatchParams field (repeatable; degrees for the *_rad ones, none)")
    ap.add_argument("--json", type=Path, help="write every figure here")
    ap.add_argument("--cache", type=Path, help="keep the patrols' readings in this folder")
    a = ap.parse_args(argv)
    modes = tuple(a.modes.split(","))
    bad = [m for m in modes if m not in MODES]
    if bad:
        ap.error(f"argument --modes: {bad[0]!r} is not one of {', '.join(MODES)}")
    try:
        params = match_params(a.match)
    except ValueError as exc:
        ap.error(f"argument --match: {exc}")
    for name in a.worlds.split(","):  # each loaded before anything runs: a bad name is refused
        try:
            load(name)
        except ValueError as exc:  # robosim's WorldError is one
            ap.error(f"argument --worlds: {exc}")
    res = measure(worlds=a.worlds, seeds=a.seeds, min_path_m=a.min_path, every_m=a.every,
                  modes=modes, params=params, cache=a.cache)
    report(res, every_m=a.every)
    if a.json:
        a.json.write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
