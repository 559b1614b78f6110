"""``robosim bench barn NPZ``: the BARN benchmark worlds, sensed with the 16 sonars.

Each world keeps BARN's geometry, start, goal, 100 s limit and success rule (within 1 m of the
goal, no collision). The sensing and grid settings below are the same for every world (they are
the benchmark's configuration, not tuned per world). The score follows BARN:
``success * t_opt / clip(t, 2 t_opt, 8 t_opt)`` with ``t_opt`` the reference path's length over
the robot's top speed (0.5 m/s for the Pioneer 2 DX, not BARN's 2 m/s Jackal), so the best score
is 0.5 as in BARN.

The command runs as a sweep (:mod:`robosim.experiments.bench`): this module says which worlds
and how they are scored and printed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from robosim.benchmarks.barn import BarnSet, barn_score, barn_world_dict
from robosim.errors import BarnError, UsageError
from robosim.limits import check_count, parse_int
from robosim.sim.base import COLLISION, STUCK, TIMEOUT

#: Settings for every BARN world: sonars with narrower beams (8°: a beam is 0.42 m wide at
#: 3 m, so it fits the gaps between posts), 5 rays each; the grid's cell size is --cell-size
#: and the inverse model's range error one cell (the model scales with the cell).
BARN_SETTINGS: dict[str, dict[str, Any]] = {
    "sonar": {"divergence": 8.0, "rays": 5},
}
TOP_SPEED_MPS = 0.5


def parse_worlds(spec: str | None, barn: BarnSet, *, option: str = "--worlds") -> list[int]:
    """Indices into the file for a spec of BARN world numbers (not indices into the file):
    ``"0-49,120"`` takes the numbers of each range that the file holds (``None``: all).
    ``option`` names the spec in messages (``--worlds`` on the command line)."""
    if spec is None:
        return list(range(len(barn)))
    out: list[int] = []
    for part in spec.split(","):
        part = part.strip()
        try:
            # The one parser of whole numbers: no 0_8, no digits of other scripts, 64 bits.
            if "-" in part:
                lo, hi = (parse_int(v) for v in part.split("-", 1))
            else:
                lo = hi = parse_int(part)
        except ValueError:
            raise UsageError(f"{option}: {part!r} is not a world number or a range like 0-49") \
                from None
        # Bounded from its ends: a typo's 0-99999999999 is refused, not taken as "all".
        check_count(hi - lo + 1, what=f"{option}: {part!r}: a range of", unit="world numbers")
        # The file's numbers in the range, not the range's numbers in the file.
        found = [barn.index_of(int(n)) for n in sorted(int(v) for v in barn.world_ids)
                 if lo <= n <= hi]
        if not found:
            what = f"BARN world {part}" if lo == hi else f"no BARN world of {part}"
            raise UsageError(f"{option}: {what} is not in the file")
        out.extend(found)
    return list(dict.fromkeys(out))


def bench_world_dict(barn: BarnSet, i: int, *, seed: int = 0, controller: str = "planner",
                     cell_size_m: float = 0.15) -> dict[str, Any]:
    """The i-th world of ``barn`` as this benchmark runs it: BARN's geometry, start, goal and
    limits (``barn_world_dict``) with :data:`BARN_SETTINGS`, a grid of ``cell_size_m`` metres
    and an inverse model whose range error is one cell."""
    world = barn_world_dict(barn, i)
    world["seed"] = seed
    world["controller"] = {"type": controller}
    world["sonar"] = dict(BARN_SETTINGS["sonar"])
    world["grid"] = {"cell_size": cell_size_m, "eps": cell_size_m}
    return world


def density(barn: BarnSet, i: int) -> float:
    """Fraction of the field's interior cells (side walls excluded) that hold a post."""
    return float(barn.grid(i)[1:-1].mean())


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    n = len(rows)

    def rate(key: str, value: Any) -> float:
        return round(sum(r[key] == value for r in rows) / n, 4) if n else 0.0

    return {
        "summary": True,
        "runs": n,
        "success_rate": rate("success", True),
        "collision_rate": rate("outcome", COLLISION),
        # Runs with a contact of each kind (a row from before the kinds counts as walls).
        "wall_collision_rate": round(sum(r.get("wall_collisions", r["collisions"]) > 0
                                         for r in rows) / n, 4) if n else 0.0,
        "mover_collision_rate": round(sum(r.get("mover_collisions", 0) > 0 for r in rows) / n,
                                      4) if n else 0.0,
        "timeout_rate": rate("outcome", TIMEOUT),
        "stuck_rate": rate("outcome", STUCK),
        "mean_score": round(sum(r["score"] for r in rows) / n, 4) if n else 0.0,
        "top_speed_mps": TOP_SPEED_MPS,
    }


def by_density(rows: list[dict[str, Any]], bins: int = 5) -> list[dict[str, Any]]:
    """Success per obstacle-density quintile (BARN orders nothing by difficulty)."""
    order = sorted(rows, key=lambda r: r["density"])
    out = []
    for k in range(bins):
        part = order[k * len(order) // bins:(k + 1) * len(order) // bins]
        if part:
            out.append({"density_from": part[0]["density"], "density_to": part[-1]["density"],
                        **{key: v for key, v in summarise(part).items() if key != "summary"}})
    return out


def bench_worlds(barn: BarnSet, indices: list[int], *, controller: str = "planner",
                 cell_size_m: float = 0.15) -> list[tuple[int, dict[str, Any], tuple]]:
    """The benchmark's worlds for the indices ``indices`` of ``barn``: ``(index, world dict
    (seed 0), extra result keys)`` each, the extra keys being ``world_id``, ``index``,
    ``t_opt_s`` and ``density``. A run's seed is set by the sweep that runs it."""
    out = []
    for i in indices:
        t_opt = barn.optimal_time_s(i, TOP_SPEED_MPS)
        if not t_opt > 0:  # the score divides by it
            raise BarnError(f"BARN world {int(barn.world_ids[i])} has no reference path "
                            "(path_files/path_N.npy or the npz's paths are empty)")
        world = bench_world_dict(barn, i, seed=0, controller=controller, cell_size_m=cell_size_m)
        out.append((i, world, (("world_id", int(barn.world_ids[i])), ("index", i),
                               ("t_opt_s", round(t_opt, 3)),
                               ("density", round(density(barn, i), 4)))))
    return out


def score_row(row: dict[str, Any]) -> None:
    """Add BARN's ``time_s`` and ``score`` to a run's result ``row`` (which has ``t_opt_s``)."""
    row["time_s"] = row["sim_time_s"]
    row["score"] = round(barn_score(row["success"], row["time_s"], row["t_opt_s"]), 4)


def print_results(rows: list[dict[str, Any]], *, source: Path, controller: str,
                  cell_size_m: float, runs: int, n_worlds: int, as_json: bool = False) -> None:
    """Print the runs ``rows`` (scored by :func:`score_row`, in the order of the worlds then
    the seeds) and their totals as ``robosim bench barn`` does: a table, or JSON
    (``as_json``). ``source``, ``controller``, ``cell_size_m`` (m) and ``runs`` (per world):
    the command's settings, printed with the totals."""
    total = summarise(rows)
    rule = ",".join(dict.fromkeys(str(r["rule"]) for r in rows))  # one: the command's --rule
    total.update(npz=str(source), controller=controller, rule=rule, cell_size_m=cell_size_m,
                 worlds=n_worlds, runs_per_world=runs, settings=BARN_SETTINGS,
                 by_density=by_density(rows))
    if as_json:
        print(json.dumps([*rows, total]))
        return
    print(f"{'world':>5} {'seed':>4} {'density':>7} {'outcome':<9} {'time s':>7} {'score':>6}")
    for r in rows:
        print(f"{r['world_id']:>5} {r['seed']:>4} {r['density']:>7.3f} {r['outcome']:<9} "
              f"{r['time_s']:>7.1f} {r['score']:>6.3f}")
    print(f"BARN, {n_worlds} worlds x {runs} run(s), controller {controller}, rule {rule}, "
          f"cells {cell_size_m:g} m: success {total['success_rate']:.3f}, collision "
          f"{total['collision_rate']:.3f}, timeout {total['timeout_rate']:.3f}, stuck "
          f"{total['stuck_rate']:.3f}, mean score {total['mean_score']:.3f} "
          f"(t_opt at the robot's top speed, {TOP_SPEED_MPS} m/s)")
    for b in total["by_density"]:
        print(f"  density {b['density_from']:.3f}-{b['density_to']:.3f}: success "
              f"{b['success_rate']:.3f} over {b['runs']} runs, mean score {b['mean_score']:.3f}")
