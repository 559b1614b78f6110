"""The sonar pose correction (``robosim.sensing.localize``) on drifting odometry, offline: a run
with the true pose is recorded, its sonar readings replayed under Stage's odometry model (a scale
error per axis, drawn once per run uniformly within +-E/2, here E = [0.03, 0.03, 0.05]: Stage's
``odom_error``), mapped from the estimate, with and without the correction; the pose error, the
map's accuracy against the truth, and the correction's cost per step beside the run's step.

Usage: ``python -m perf.bench_localize [--worlds paper/07,paper/10] [--draws N]``.

Offline (open loop): the path is the true run's, so the controller never acts on the estimate;
what it measures is how far the estimate drifts along a given path, and how much of that the
matching removes.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from robosim.argtypes import positive_int
from robosim.evidence.metrics import grid_metrics
from robosim.geometry import poses_to_world
from robosim.sensing.localize import (
    MatchParams,
    SonarCorrector,
    compose,
    corrector_map,
    relative,
)
from robosim.sim.simulation import Simulation, make_grid
from robosim.world.overrides import load_world_with_sets
from robosim.world.truth import world_truth

#: Stage's odom_error of a Pioneer (pioneer.inc): x, y, heading, fractions.
STAGE_ODOM_ERROR = (0.03, 0.03, 0.05)
SMOKE = {"worlds": "paper/03", "draws": 1, "max_steps": 30}


def truth_run(world: str, *, max_steps: int | None = None):
    """The world run with the planner and the true pose: the world, the simulation, the poses
    at each reading and the readings' ranges, and the mean step's wall time (s)."""
    w = load_world_with_sets(world, [("controller.type", "planner")])
    sim = Simulation(w)
    poses, ranges = [], []
    t = 0.0
    while sim.outcome is None and (max_steps is None or len(poses) < max_steps):
        t0 = time.perf_counter()
        obs = sim.observe()
        if obs is None:
            break
        poses.append(sim.sensed_pose)
        ranges.append(sim.ranges_m.copy())
        sim.step_with(sim.controller(obs))
        t += time.perf_counter() - t0
    return w, sim, poses, ranges, t / max(1, len(poses))


def replay(w, sim, poses, ranges, err, *, correct: bool, params: MatchParams | None = None):
    """The readings replayed under odometry with scale errors ``err`` (x, y, heading), the
    grid fed at the estimate: the final and mean position error (m), the final heading error
    (deg), the map's accuracy, the path (m) and the correction's time per step (us)."""
    grid = make_grid(w)
    params = params or MatchParams()
    cor = SonarCorrector(corrector_map(grid, params), params,
                         divergence_rad=sim.ring.params.divergence_rad) if correct else None
    local_xy, local_h = sim.ring._xy, sim.ring._heading
    est = poses[0]
    errs, t_cor, dist = [], 0.0, 0.0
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
                est = cor.correct(est)
            t_cor += time.perf_counter() - t0
        errs.append(math.hypot(est[0] - true[0], est[1] - true[1]))
    th = math.degrees((est[2] - poses[-1][2] + math.pi) % (2 * math.pi) - math.pi)
    return {"final_m": errs[-1], "mean_m": float(np.mean(errs)), "heading_deg": abs(th),
            "accuracy": grid_metrics(grid, world_truth(w))["accuracy"], "path_m": dist,
            "us_per_step": t_cor / len(poses) * 1e6}


def measure(*, worlds: str = "paper/07,paper/10,paper/11", draws: int = 3,
            max_steps: int | None = None) -> dict:
    """Per world: the mean over ``draws`` odometry errors (Stage's, seeded 0..) of the pose
    error and map accuracy, dead reckoning and corrected; the correction's time per step over
    the run's mean step."""
    figures: dict[str, float] = {}
    ratios: dict[str, float] = {}
    info: dict = {"odom_error": STAGE_ODOM_ERROR, "draws": draws, "clock": "wall"}
    for name in worlds.split(","):
        truth_run(name, max_steps=2)  # compiles (or loads) every kernel before the clock
        w, sim, poses, ranges, step_s = truth_run(name, max_steps=max_steps)
        rng = np.random.default_rng(0)
        errs = [tuple(rng.uniform(-0.5, 0.5, 3) * STAGE_ODOM_ERROR) for _ in range(draws)]
        rows = {c: [replay(w, sim, poses, ranges, e, correct=c) for e in errs]
                for c in (False, True)}
        for c, label in ((False, "odometry"), (True, "sonar")):
            for key in ("final_m", "mean_m", "heading_deg", "accuracy"):
                figures[f"{name} {label}: {key}"] = float(np.mean([r[key] for r in rows[c]]))
        base = make_grid(w)
        for k, p in enumerate(poses):
            base.update(sim.ring.world_poses(*p), ranges[k])
        figures[f"{name} truth: accuracy"] = grid_metrics(base, world_truth(w))["accuracy"]
        us = float(np.mean([r["us_per_step"] for r in rows[True][1:] or rows[True]]))
        figures[f"{name} correction: us/step"] = us
        figures[f"{name} run step: us/step"] = step_s * 1e6
        ratios[f"{name} correction / run step"] = us / (step_s * 1e6)
        info[f"{name} path_m"] = round(rows[True][0]["path_m"], 2)
    return {"figures": figures, "ratios": ratios, "info": info}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default="paper/07,paper/10,paper/11",
                    help="worlds, comma-separated")
    ap.add_argument("--draws", type=positive_int, default=3, help="odometry errors per world")
    args = ap.parse_args(argv)
    res = measure(worlds=args.worlds, draws=args.draws)
    for k, v in res["info"].items():
        print(f"{k}: {v}")
    for k, v in {**res["figures"], **res["ratios"]}.items():
        print(f"{k:<48}{v:>12.3f}")


if __name__ == "__main__":
    main()
