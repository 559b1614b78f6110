"""What movers cost in a control step, part by part, on DynaBARN world 0 of seed 0 (6 movers).

CPU microseconds per control step (``time.process_time``: a shared machine's waits are not
counted) of runs of ``--time`` simulated seconds, each the median of ``--repeats``, the runs
alternating in order:

- ``none``: the world without its movers;
- ``far``: the movers moved 1 km away (their waypoints, speeds and phases kept): the robot
  drives the path of ``none`` while every mover is computed, driven and cast, so ``far - none``
  is what carrying the movers costs, whatever they do to the run;
- ``far`` less one part (the part replaced by what it costs without movers): ``drive`` (the
  bodies' velocities and positions each sub-step, with the states at the physics' times),
  ``outline`` (the outlines for the sensors and their cast among the rays), ``substeps``
  (the sub-step count near movers);
- ``movers``: the world as it is: ``movers - far`` is what the movers change in the run (more
  sub-steps near one, the echoes the controller reacts to, a different path).

The ratio ``none / movers`` is the step rate's, movers over none (the same as
docs/dynamic.md's, up to the clock).

    python -m perf.mover_cost [--controller reactive] [--tier same] [--repeats 7] [--time 30]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from typing import Any

import robosim
from robosim.argtypes import positive_float, positive_int
from robosim.benchmarks.dynabarn import dynabarn_world_dict, parse_tiers
from robosim.errors import UsageError
from robosim.geometry import Capsules
from robosim.sim.movers import Movers
from robosim.world.loading import world_from_dict
from robosim.world.movers import waypoints

#: How far the ``far`` movers are moved along x and y (metres): beyond every sensor's range.
FAR_M = 1000.0


def far_movers(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` with every mover moved :data:`FAR_M` along x and y (as a path of the same
    waypoints, speeds, mode and phase; DynaBARN's movers are discs on polynomials)."""
    out = []
    for m in world_from_dict(data).movers:
        out.append({"radius": m.radius, "path": (waypoints(m) + FAR_M).tolist(),
                    "speed": m.speed, "mode": m.mode,
                    **({"phase": m.phase} if m.phase is not None else {})})
    return {**data, "movers": out}


def _without(part: str) -> dict[str, Any]:
    """The methods of :class:`Movers` to replace for ``part`` (what each costs without)."""
    empty = Capsules.empty()
    return {"drive": {"drive": lambda self, t_s, h_s, *, place=True: None},
            "outline": {"capsules_of": lambda self, states: empty},
            "substeps": {"substeps": lambda self, **kw: 1}}.get(part, {})


def step_us(data: dict[str, Any], *, part: str = "") -> float:
    """CPU microseconds per control step of one run of ``data``, ``part`` left out."""
    saved = {k: getattr(Movers, k) for k in _without(part)}
    try:
        for k, f in _without(part).items():
            setattr(Movers, k, f)
        sim = robosim.Simulation(world_from_dict(data))
        t0 = time.process_time()
        while sim.outcome is None:
            sim.advance()
        return 1e6 * (time.process_time() - t0) / max(sim.step, 1)
    finally:
        for k, f in saved.items():
            setattr(Movers, k, f)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--controller", default="reactive")
    parser.add_argument("--tier", default="same")
    parser.add_argument("--repeats", type=positive_int, default=7)
    parser.add_argument("--time", type=positive_float, default=30.0, metavar="S")
    args = parser.parse_args(argv)
    try:
        tiers = parse_tiers(args.tier)
        if len(tiers) != 1:
            raise UsageError(f"--tier: one tier, not {args.tier!r}")
        (tier,) = tiers
        data = dynabarn_world_dict(0, 0, tier, controller=args.controller)
        world_from_dict(data)
    except (UsageError, robosim.errors.WorldError, ValueError) as e:
        print(f"mover_cost: {e}", file=sys.stderr)
        return 2
    data["limits"]["max_time"] = args.time
    none = {k: v for k, v in data.items() if k != "movers"}
    far = far_movers(data)
    cases = {"none": (none, ""), "far": (far, ""), "far less drive": (far, "drive"),
             "far less outline": (far, "outline"), "far less substeps": (far, "substeps"),
             "movers": (data, "")}
    for d, part in cases.values():  # compiled and warm
        step_us(d, part=part)
    got: dict[str, list[float]] = {k: [] for k in cases}
    for r in range(args.repeats):
        order = list(cases.items()) if r % 2 == 0 else list(reversed(cases.items()))
        for name, (d, part) in order:
            got[name].append(step_us(d, part=part))
    med = {k: statistics.median(v) for k, v in got.items()}
    print(f"{args.controller}, DynaBARN 0:0 {tier}, {args.time:g} s, median of {args.repeats} "
          f"(CPU us per control step)")
    for k, v in med.items():
        print(f"  {k:18s} {v:7.1f}")
    print(f"  carrying the movers (far - none)     {med['far'] - med['none']:6.1f}")
    for part in ("drive", "outline", "substeps"):
        less = med["far"] - med[f"far less {part}"]
        print(f"    of which {part:9s} (far - far less) {less:6.1f}")
    print(f"  what they change in the run (movers - far) {med['movers'] - med['far']:6.1f}")
    print(f"  ratio none / movers {med['none'] / med['movers']:.2f}, none / far "
          f"{med['none'] / med['far']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
