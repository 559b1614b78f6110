"""Where a sweep's worlds come from: world files, globs and bundled worlds by name, a BARN set,
a Moving AI map with its scenario file. Each source gives :class:`BaseWorld` values, validated,
before anything runs; a sweep then crosses them with its controllers, rules, ``set`` values and
seeds (:mod:`.spec`).

Errors are the usual kinds (:class:`~robosim.errors.WorldError`, ``BarnError``, ``MapError``,
``UsageError``), with the messages the benchmark commands print; :mod:`.spec` prefixes them with
the spec file and key.
"""

from __future__ import annotations

import glob
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robosim.errors import UsageError

#: The BARN benchmark's grid cell (m) and Moving AI's map cell (m) when nothing else is asked:
#: the defaults of ``robosim bench barn`` and ``robosim bench movingai``.
BARN_CELL_M, MOVINGAI_MAP_CELL_M = 0.15, 1.0
_GLOB_CHARS = set("*?[")


@dataclass(frozen=True)
class BaseWorld:
    """One world of a source, validated. ``ref``: the job parameter ``world`` (how the spec
    names it: a path as written, a bundled name, ``barn:FILE:ID``, ``movingai:SCEN:K``);
    ``world``: the validated world as a dict (every default filled in); ``base_dir``: where its
    relative paths resolve; ``extra``: result keys the source adds; ``world_file``: the result
    key ``world_file``; ``params``: parameters the source adds to each job's; ``where``: the
    spec key it came from (for messages); ``finish``: what the source adds to each run's
    result row (:attr:`robosim.experiments.base.SweepJob.finish`)."""

    ref: str
    world: dict[str, Any] = field(repr=False)
    base_dir: str | None
    extra: tuple[tuple[str, Any], ...] = ()
    world_file: str | None = None
    params: tuple[tuple[str, Any], ...] = ()
    where: str = "worlds"
    finish: Callable[[dict[str, Any]], None] | None = field(default=None, repr=False)


def _validated_dict(world) -> dict[str, Any]:
    return world.model_dump(exclude_none=True)


def _is_glob(text: str) -> bool:
    return bool(_GLOB_CHARS & set(text))


def _shown(path: Path, base: Path) -> str:
    """``path`` relative to ``base`` when it lies below it (POSIX form), else absolute: the
    world's name in the job's parameters, the same from any working directory."""
    try:
        return path.resolve().relative_to(base.resolve()).as_posix()
    except ValueError:
        return path.resolve().as_posix()


def file_worlds(entries: list[str], *, base: Path) -> list[BaseWorld]:
    """The worlds that ``entries`` name: files (relative to ``base``, the spec's folder), globs
    (``my_worlds/*.yaml``, sorted; one that matches nothing is an error) or bundled worlds by
    name (``paper/07``). Each is loaded and validated; a world named twice is kept once.
    Raises ``UsageError`` (``worlds[i]: ...``) or the world's ``WorldError``."""
    from robosim.world.bundled import bundled_root, find_bundled
    from robosim.world.loading import load_world

    out: dict[str, BaseWorld] = {}
    for i, entry in enumerate(entries):
        where = f"worlds[{i}]"
        if _is_glob(entry):
            pattern = entry if Path(entry).is_absolute() else str(base / entry)
            paths = [Path(p) for p in sorted(glob.glob(pattern, recursive=True))
                     if Path(p).is_file()]
            if not paths:
                raise UsageError(f"{where}: {entry!r} matches no file")
            found = [(p, _shown(p, base)) for p in paths]
        else:
            p = Path(entry) if Path(entry).is_absolute() else base / entry
            if p.is_file():
                found = [(p, _shown(p, base))]
            else:
                hit = find_bundled(entry)
                if hit is None:
                    raise UsageError(f"{where}: {entry!r}: no such file, nor a bundled world "
                                     "(`robosim worlds` lists them)")
                found = [(hit, hit.relative_to(bundled_root()).with_suffix("").as_posix())]
        for path, ref in found:
            if ref in out:
                continue
            world = load_world(path)
            out[ref] = BaseWorld(ref=ref, world=_validated_dict(world),
                                 base_dir=str(path.resolve().parent), world_file=ref,
                                 where=where)
    return list(out.values())


def barn_worlds(file: str, worlds: str | None, *, base: Path, option: str = "barn.worlds",
                controller: str = "planner", cell_size_m: float = BARN_CELL_M,
                barn=None, movers: int = 0) -> list[BaseWorld]:
    """The BARN worlds numbered ``worlds`` (``"1-50,120"``; ``None``: all) of the set
    ``file`` (an npz or BARN's own folder, relative to ``base``), as ``robosim bench barn``
    runs them (:func:`robosim.benchmarks.barn_bench.bench_worlds`). ``barn``: the set, if read
    already. ``option`` names ``worlds`` in messages. ``movers``: that many movers added to
    each world (:func:`robosim.benchmarks.dynabarn.barn_movers`)."""
    from robosim.benchmarks.barn_bench import bench_worlds, parse_worlds, score_row
    from robosim.benchmarks.barn_original import read_barn
    from robosim.benchmarks.dynabarn import barn_movers
    from robosim.world.loading import world_from_dict

    path = Path(file) if Path(file).is_absolute() else base / file
    if barn is None:
        barn = read_barn(path)  # BarnError names the file
    indices = parse_worlds(worlds, barn, option=option)
    out = []
    params: tuple[tuple[str, Any], ...] = (("barn.cell_size_m", cell_size_m),)
    if movers:
        params += (("barn.movers", movers),)
    for _, world, extra in bench_worlds(barn, indices, controller=controller,
                                        cell_size_m=cell_size_m):
        wid = dict(extra)["world_id"]
        if movers:
            world["movers"] = barn_movers(wid, movers)
        valid = world_from_dict(world, source=f"{file}: BARN world {wid}")
        out.append(BaseWorld(ref=f"barn:{file}:{wid}", world=_validated_dict(valid),
                             base_dir=None, extra=extra, world_file=str(file), params=params,
                             where="barn", finish=score_row))
    return out


def movingai_worlds(map_file: str, scen: str, limit: int | None, *, base: Path,
                    cell_size_m: float = MOVINGAI_MAP_CELL_M,
                    min_backtrack: float | None = None,
                    controller: str = "planner") -> list[BaseWorld]:
    """The problems of the Moving AI scenario ``scen`` on the map ``map_file`` (both relative
    to ``base``), the first ``limit``, as ``robosim bench movingai`` runs them
    (:func:`robosim.benchmarks.movingai.bench_problems`); ``cell_size_m``: metres per map cell;
    ``min_backtrack``: only the problems backing away from the goal by that many cells."""
    from robosim.benchmarks.movingai import bench_problems
    from robosim.world.loading import world_from_dict

    map_path = Path(map_file) if Path(map_file).is_absolute() else base / map_file
    scen_path = Path(scen) if Path(scen).is_absolute() else base / scen
    out = []
    params: tuple[tuple[str, Any], ...] = (("movingai.map", str(map_file)),
                                           ("movingai.cell_size_m", cell_size_m),
                                           ("movingai.min_backtrack", min_backtrack))
    for k, world, extra in bench_problems(map_path, scen_path, cell_size_m=cell_size_m,
                                          limit=limit, min_backtrack=min_backtrack,
                                          controller=controller):
        valid = world_from_dict(world, source=f"{scen}: problem {k}")
        out.append(BaseWorld(ref=f"movingai:{scen}:{k}", world=_validated_dict(valid),
                             base_dir=None, extra=extra, world_file=str(map_file),
                             params=params, where="movingai"))
    return out


def dynabarn_worlds(seed: int, n_worlds: int, tiers: list[str], *, controller: str = "planner",
                    cell_size_m: float | None = None) -> list[BaseWorld]:
    """DynaBARN's worlds ``0 .. n_worlds - 1`` of generator seed ``seed`` in each of ``tiers``
    (:mod:`robosim.benchmarks.dynabarn`), tier by tier, as ``robosim bench dynabarn`` runs
    them; each run's result gets BARN's score."""
    from robosim.benchmarks.dynabarn import dynabarn_movers, dynabarn_world_dict, score_row
    from robosim.world.loading import world_from_dict

    out = []
    params: tuple[tuple[str, Any], ...] = (("dynabarn.cell_size_m", cell_size_m),)
    for tier in tiers:
        for i in range(n_worlds):
            world = dynabarn_world_dict(seed, i, tier, controller=controller,
                                        cell_size_m=cell_size_m)
            _, mean = dynabarn_movers(seed, i, tier)
            ref = f"dynabarn:{seed}:{tier}:{i}"
            valid = world_from_dict(world, source=ref)
            extra = (("tier", tier), ("generator_seed", seed), ("world_index", i),
                     ("movers", len(world["movers"])), ("mean_speed_mps", mean))
            out.append(BaseWorld(ref=ref, world=_validated_dict(valid), base_dir=None,
                                 extra=extra, world_file=None, params=params,
                                 where="dynabarn", finish=score_row))
    return out
