"""A self-contained HTML replay of a run: one file, script and data inline, no network, no server.

:func:`replay_payload` replays a :class:`~robosim.sim.trace.Trace` reading by reading into a fresh
grid per rule (the same compiled update as the run, one sonar reading at a time, so the masses are
the run's bit for bit) and records, compactly:

- for every *frame* (a kept reading; all of them unless the file would exceed its budget), the
  cells that changed since the previous frame, with m_E, m_O, m_U and the conflict of the cell's
  last fusion quantised to 1e-4 (uint16) and the decision (uint8): the page rebuilds any frame by
  applying the changes from the start;
- every reading exactly (sonar poses and ranges, float64) and, per reading, the cells it changed
  (what the compiled scan visits, the vacuous ones left out): the page's cell panel recomputes the
  clicked cell's fusions from them with the same formulas as :mod:`robosim.evidence.grid` and
  :mod:`robosim.evidence.kernels` (ported to JavaScript in ``replay.js``; a browser test checks
  they agree with Python's to 1e-9), so its numbers are the simulation's own, not the quantised
  ones.

Binary arrays are deflated (zlib) and base64-encoded; the page inflates them with the browser's
``DecompressionStream`` (every current browser has it). :func:`write_html` checks the size
against a budget (:data:`DEFAULT_BUDGET_BYTES`, 3 MB) and, when over, first keeps every k-th frame
(the exact cell panel still sees every reading), then drops the exact panel's data (the panel then
shows the quantised masses only, and says so); each step is announced as a warning.
"""

from __future__ import annotations

import base64
import json
import math
import re
import warnings
import zlib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from robosim.sim.trace import Trace

#: The default size budget of a replay file, bytes (3 MB: every paper scene's full-length run fits).
DEFAULT_BUDGET_BYTES = 3_000_000
#: Masses are quantised to multiples of 1/QUANT for the layers and the history plot.
QUANT = 10_000


class ReplayTooLarge(ValueError):
    """The replay cannot be made to fit the budget even with its exact data dropped."""


@dataclass
class _RuleStream:
    """Per-reading change records of one rule, chronological: reading index, cell index,
    quantised (m_E, m_O, m_U, conflict) and the decision."""

    reading: np.ndarray
    cell: np.ndarray
    q: np.ndarray  # (n, 4) uint16
    dec: np.ndarray  # (n,) uint8
    final: np.ndarray  # (ny, nx, 3) float64, the last masses (for checks)


@dataclass
class ReplayData:
    """Everything the page needs, before encoding (see the module's docstring)."""

    meta: dict[str, Any]
    readings_cells: np.ndarray  # flattened cell indices changed, per (reading, sonar)
    readings_off: np.ndarray  # offsets into readings_cells, n * s + 1
    streams: dict[str, _RuleStream] = field(default_factory=dict)


def _b64(arr: np.ndarray) -> str:
    """Little-endian bytes of ``arr``, deflated, base64 (what ``replay.js`` decodes)."""
    raw = np.ascontiguousarray(arr).astype(arr.dtype.newbyteorder("<"), copy=False).tobytes()
    return base64.b64encode(zlib.compress(raw, 9)).decode("ascii")


def _q(v: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(np.asarray(v) * QUANT), 0, QUANT).astype(np.uint16)


#: The planner's cost-to-go is stored as round(cost * COST_SCALE) in uint16 (cells of empty
#: travel, to 0.1); COST_INF marks unreachable cells and costs beyond the range.
COST_SCALE, COST_INF = 10.0, 65535


def replay_payload(trace: Trace, rules: list[str] | None = None, *,
                   cost_fields: dict[int, np.ndarray] | None = None,
                   truth: np.ndarray | None = None) -> ReplayData:
    """Replay ``trace`` under each of ``rules`` (canonical names; default: the run's) and collect
    the page's data.
    ``cost_fields``: the planner's cost-to-go ``(ny, nx)`` (cells) after reading k, for the
    readings where it was recorded (``robosim run --html`` with the planner). ``truth``: the
    cells' truth codes ``(ny, nx)`` when not the world's walls' (a recorded log's reference).
    Lengths in metres, angles in radians."""
    from robosim.evidence.grid import beam_masses
    from robosim.sim.simulation import make_grid
    from robosim.viz import html_adapt
    from robosim.world.truth import grid_truth

    world = trace.to_world()
    rules = list(rules or [world.grid.rule])  # canonical names (the world's: by its schema)
    if len(set(rules)) != len(rules):
        raise ValueError(f"rules: each rule once, got {rules}")
    n, s = trace.ranges_m.shape
    poses = np.ascontiguousarray(trace.sonar_poses, dtype=np.float64)
    ranges = np.ascontiguousarray(trace.ranges_m, dtype=np.float64)
    cells_lists: list[np.ndarray] | None = None
    scans = None
    if trace.laser_ranges_m is not None:
        from robosim.sim.trace import ScanFuser

        scans = ScanFuser(world)
    streams: dict[str, _RuleStream] = {}
    kappas: dict[str, list[float]] = {}
    grid = None
    extra: dict[str, _RuleStream] = {}  # a changing world's layers (robosim.viz.html_adapt)
    for rule in rules:
        grid = make_grid(world, rule=rule)
        layers = html_adapt.LayerRecorder(grid) if grid.adaptive.conflict_kinds else None
        diff = (html_adapt.MassDiff(grid.shape, quantise=_q, one=QUANT)
                if grid.adaptive.forgets else None)
        mdl = grid.model
        ny, nx = grid.shape
        literal = mdl.variant == "literal"
        kappas[rule] = [grid.kappa, grid.kappa_no_echo]
        conflict = np.zeros((ny, nx))
        rec_reading: list[np.ndarray] = []
        rec_cell: list[np.ndarray] = []
        rec_q: list[np.ndarray] = []
        rec_dec: list[np.ndarray] = []
        first = cells_lists is None
        lists: list[np.ndarray] = []
        planes = grid._m  # (3, ny, nx): read only here; the update writes it
        for k in range(n):
            if grid.adaptive.on:  # as the run: a control step passes before each reading
                grid.age(world.limits.dt)
            changed: list[np.ndarray] = []
            for j in range(s):
                if trace.fired is not None and not trace.fired[k, j]:
                    if first:  # fired in sequence: this sonar held its last reading
                        lists.append(np.zeros(0, dtype=np.int64))
                    continue
                p = poses[k, j]
                rows, cols, me, mo = beam_masses(
                    grid.x_min_m, grid.y_min_m, grid.cell_size_m, ny, nx, p[0], p[1], p[2],
                    ranges[k, j], mdl.eps_m, 0.5 * mdl.divergence_rad, mdl.max_range_m,
                    grid.kappa, literal, mdl.angular_weighting, grid.kappa_no_echo)
                idx = rows * nx + cols
                if first:
                    lists.append(idx.astype(np.int64))
                if len(idx):
                    # The conflict aE.bO + aO.bE of this fusion, from the masses before it.
                    conflict[rows, cols] = planes[0, rows, cols] * mo + planes[1, rows, cols] * me
                    grid.update_unchecked(poses[k, j:j + 1], ranges[k, j:j + 1])
                    changed.append(idx)
            if scans is not None:  # the laser's scan after the ring, as the run fuses it
                _fuse_scan(grid, scans, trace.laser_poses[k], trace.laser_ranges_m[k], conflict,
                           changed)
            if diff is not None:  # forgetting changes cells no reading reached
                idx, q, d = diff.changed(planes, conflict, grid.decisions())
                if len(idx):
                    rec_reading.append(np.full(len(idx), k, dtype=np.int32))
                    rec_cell.append(idx)
                    rec_q.append(q)
                    rec_dec.append(d)
            elif changed:
                idx = np.unique(np.concatenate(changed))
                r, c = np.divmod(idx, nx)
                rec_reading.append(np.full(len(idx), k, dtype=np.int32))
                rec_cell.append(idx.astype(np.int64))
                rec_q.append(np.stack([_q(planes[0, r, c]), _q(planes[1, r, c]),
                                       _q(planes[2, r, c]), _q(conflict[r, c])], axis=1))
                rec_dec.append(np.asarray(grid.decisions())[r, c].astype(np.uint8))
            if layers is not None:
                layers.record(k, grid)
        if layers is not None:
            extra["__adapt__" + rule] = _stream_of(*layers.records())
        if first:
            cells_lists = lists
        streams[rule] = _RuleStream(
            reading=_cat(rec_reading, np.int32), cell=_cat(rec_cell, np.int64),
            q=_cat(rec_q, np.uint16, (0, 4)), dec=_cat(rec_dec, np.uint8),
            final=grid.copy_masses())
    assert grid is not None and cells_lists is not None
    mdl = grid.model
    ny, nx = grid.shape
    off = np.zeros(n * s + 1, dtype=np.int64)
    off[1:] = np.cumsum([len(x) for x in cells_lists])
    flat = np.concatenate(cells_lists) if cells_lists else np.zeros(0, np.int64)
    caps = world.capsules()
    truth = grid_truth(world, grid) if truth is None else np.asarray(truth)
    cost = None
    if cost_fields:
        cost = _cost_stream(cost_fields, (ny, nx))
    meta = {
        "format": 1,
        "run_rule": world.grid.rule,
        "world": world.name, "rules": rules, "outcome": trace.outcome,
        "success": bool(trace.success), "sim_time_s": trace.sim_time_s,
        "path_length_m": trace.path_length_m, "dt_s": world.limits.dt,
        "controller": world.controller.type, "seed": world.seed,
        "arena_m": [world.arena.width, world.arena.height],
        "arena_origin_m": [float(v) for v in world.arena.origin],  # a log's grid: negative
        "grid": {"nx": nx, "ny": ny, "cs": grid.cell_size_m, "x_min": grid.x_min_m,
                 "y_min": grid.y_min_m},
        "model": {"eps": mdl.eps_m, "half": 0.5 * mdl.divergence_rad,
                  "max_range": mdl.max_range_m, "literal": mdl.variant == "literal",
                  "angw": bool(mdl.angular_weighting), "no_echo": mdl.no_echo,
                  "kappa": {r: kappas[r][0] for r in rules},
                  "kappa_ne": {r: kappas[r][1] for r in rules}},
        "walls": [[float(v) for v in (*a, *b, rad)]
                  for a, b, rad in zip(caps.a, caps.b, caps.radius, strict=True)],
        "start": list(world.start_pose), "goal": list(world.goal_xy),
        "n_readings": n, "n_sonars": s, "quant": QUANT,
        "truth": truth.astype(int).ravel().tolist(),
        "planner_cost": ("recorded" if cost is not None else
                         "not recorded (only robosim run --html with the planner records it: a "
                         "trace holds readings and commands, not the planner's state)"),
    }
    if scans is not None:  # the laser's beams (rad from its heading) and range (m)
        meta["laser"] = {"angles": [float(a) for a in scans.angles_rad],
                         "range_max": scans.range_max_m}
    if world.movers:  # each mover's [radius, box length, box width], m (0 where not its shape)
        meta["movers"] = [[m.radius or 0.0, *(m.box or (0.0, 0.0))] for m in world.movers]
        if len(trace.mover_states):  # the cells they hold, reading by reading
            extra["__movers__"] = _stream_of(*html_adapt.mover_truth(world, trace, grid))
    if grid.adaptive.conflict_kinds:
        meta["adaptive"] = html_adapt.layer_meta(grid)
    meta["forgets"] = grid.adaptive.forgets  # the exact cell panel does not forget
    if world.robots and trace.robot_states.shape[1] == len(world.robots):
        # the further robots' goals (m); their poses are a blob
        meta["robots"] = [list(r.goal) for r in world.robots]
    data = ReplayData(meta=meta, readings_cells=flat, readings_off=off, streams=streams)
    data.streams.update(extra)
    if cost is not None:
        data.streams["__cost__"] = cost
    return data


def _fuse_scan(grid: Any, scans: Any, pose: np.ndarray, ranges_m: np.ndarray,
               conflict: np.ndarray, changed: list[np.ndarray]) -> None:
    """Fuse one recorded laser scan into ``grid`` beam by beam, as the run's whole-scan update
    does (the beams in order, each cell of a beam once), writing into ``conflict (ny, nx)`` the
    conflict of each cell's fusion from the masses before it, and appending each beam's cells
    (flat indices) to ``changed``. The cells and masses are the numpy reference's
    (:func:`robosim.evidence.laser_model.ray_cells`, ``laser_masses``), the fusion the
    compiled update of one beam, which equals the scan's bit for bit."""
    from robosim.evidence.laser_model import LaserModel, laser_masses, ray_cells

    free, occ, free_ne = grid._scan_masses(scans.model)  # the grid's caps (Dempster's)
    model = scans.model
    capped = LaserModel(eps_m=model.eps_m, free_mass=free, occupied_mass=occ,
                        no_echo="empty" if free_ne > 0.0 else "ignore")
    capped_ne = LaserModel(eps_m=model.eps_m, free_mass=free_ne, occupied_mass=occ,
                           no_echo="empty")
    planes = grid._m
    nx = grid.shape[1]
    x, y, th = (float(v) for v in pose)
    max_r = scans.range_max_m
    for b, angle in enumerate(scans.angles_rad):
        r = float(ranges_m[b])
        no_echo = not (r < max_r)
        if no_echo and free_ne == 0.0:
            continue
        reach = max_r if no_echo else min(r + model.eps_m, max_r)
        rows, cols, t0, t1 = ray_cells(x, y, th + float(angle), reach_m=reach,
                                       x_min_m=grid.x_min_m, y_min_m=grid.y_min_m,
                                       cell_size_m=grid.cell_size_m, shape=grid.shape)
        m = laser_masses(t0, t1, r, model=capped_ne if no_echo else capped, max_range_m=max_r)
        keep = (m[:, 0] != 0.0) | (m[:, 1] != 0.0)
        rows, cols, m = rows[keep], cols[keep], m[keep]
        if len(rows):
            conflict[rows, cols] = (planes[0, rows, cols] * m[:, 1]
                                    + planes[1, rows, cols] * m[:, 0])
            changed.append(rows * nx + cols)
        scans.fuse(grid, pose, ranges_m[b:b + 1], beams=slice(b, b + 1))


def _cost_stream(fields: dict[int, np.ndarray], shape: tuple[int, int]) -> _RuleStream:
    """The cost-to-go fields as change records (like a rule's masses; the value in ``q[:, 0]``)."""
    prev = np.full(shape[0] * shape[1], -1, dtype=np.int64)
    rr, cc, qq = [], [], []
    for k in sorted(fields):
        f = np.asarray(fields[k], dtype=np.float64).reshape(-1)
        if f.size != prev.size:
            raise ValueError(f"cost field of reading {k}: {f.size} cells, grid has {prev.size}")
        q = np.where(np.isfinite(f), np.clip(np.rint(f * COST_SCALE), 0, COST_INF - 1),
                     COST_INF).astype(np.int64)
        idx = np.nonzero(q != prev)[0]
        prev = q
        if len(idx):
            rr.append(np.full(len(idx), k, dtype=np.int32))
            cc.append(idx.astype(np.int64))
            qq.append(np.stack([q[idx], np.zeros_like(idx), np.zeros_like(idx),
                                np.zeros_like(idx)], axis=1).astype(np.uint16))
    return _RuleStream(reading=_cat(rr, np.int32), cell=_cat(cc, np.int64),
                       q=_cat(qq, np.uint16, (0, 4)), dec=np.zeros(sum(map(len, cc)), np.uint8),
                       final=np.zeros((0, 3)))


def _stream_of(reading: np.ndarray, cell: np.ndarray, q: np.ndarray) -> _RuleStream:
    """Change records of a layer that has no masses (robosim.viz.html_adapt's) as a stream."""
    return _RuleStream(reading=reading, cell=cell, q=q, dec=np.zeros(len(cell), np.uint8),
                       final=np.zeros((0, 3)))


def _cat(xs: list[np.ndarray], dtype: Any, shape: tuple[int, ...] = (0,)) -> np.ndarray:
    return np.concatenate(xs) if xs else np.zeros(shape, dtype=dtype)


def _frames(n: int, every: int) -> np.ndarray:
    """The kept readings: every ``every``-th one, and always the last."""
    f = np.arange(0, n, every, dtype=np.int64)
    if n and f[-1] != n - 1:
        f = np.append(f, n - 1)
    return f


def _bucket(stream: _RuleStream, frames: np.ndarray, ncells: int) -> dict[str, np.ndarray]:
    """The change records of one rule grouped by frame: for each frame, the cells changed since
    the previous kept reading, with their values at the frame (the last record of each)."""
    fid = np.searchsorted(frames, stream.reading, side="left")  # reading <= frames[fid]
    key = fid.astype(np.int64) * ncells + stream.cell
    # The last record of each (frame, cell): unique on the reversed array keeps first = last.
    _, first_rev = np.unique(key[::-1], return_index=True)
    last = len(key) - 1 - first_rev  # sorted by key, i.e. by frame then cell
    counts = np.bincount(fid[last], minlength=len(frames))
    off = np.zeros(len(frames) + 1, dtype=np.uint32)
    off[1:] = np.cumsum(counts)
    cell_t = np.uint16 if ncells <= 65536 else np.uint32
    return {"off": off, "cell": stream.cell[last].astype(cell_t), "q": stream.q[last],
            "dec": stream.dec[last]}


def encode(data: ReplayData, trace: Trace, *, every: int = 1, exact: bool = True
           ) -> dict[str, Any]:
    """The page's JSON payload: ``meta`` plus base64 blobs, frames every ``every`` readings,
    the exact readings and per-reading cells only with ``exact``."""
    n = data.meta["n_readings"]
    g = data.meta["grid"]
    ncells = g["nx"] * g["ny"]
    frames = _frames(n, every)
    meta = dict(data.meta, every=every, exact=exact, n_frames=len(frames))
    blobs: dict[str, str] = {
        "frames": _b64(frames.astype(np.uint32)),
        "robot": _b64(trace.robot_poses.astype(np.float32)),
        # The believed poses, where the run's belief was not the truth (drawn as a second path).
        **({} if trace.estimated_poses is None
           else {"estimated": _b64(trace.estimated_poses.astype(np.float32))}),
        # The beams drawn for each frame (float32 is plenty to draw them).
        "beam_poses": _b64(trace.sonar_poses[frames].astype(np.float32)),
        "beam_ranges": _b64(np.where(np.isfinite(trace.ranges_m[frames]),
                                     trace.ranges_m[frames], -1.0).astype(np.float32)),
    }
    if "laser" in data.meta:  # the laser's world pose and ranges at each frame's reading
        lr = trace.laser_ranges_m[frames]
        blobs["scan_poses"] = _b64(trace.laser_poses[frames].astype(np.float32))
        blobs["scan_ranges"] = _b64(np.where(np.isfinite(lr), lr, -1.0).astype(np.float32))
    if "robots" in data.meta:  # each further robot's (x, y, heading) at every reading
        blobs["robots"] = _b64(trace.robot_states.astype(np.float32))
    if "movers" in data.meta:  # each mover's (x, y, heading) at each frame's reading
        blobs["movers"] = _b64(trace.mover_states[frames].astype(np.float32))
    for i, rule in enumerate(data.meta["rules"]):
        b = _bucket(data.streams[rule], frames, ncells)
        for k, v in b.items():
            blobs[f"r{i}_{k}"] = _b64(v)
    for i, rule in enumerate(data.meta["rules"]):  # a changing world's layers, as a rule's
        if "__adapt__" + rule in data.streams:
            b = _bucket(data.streams["__adapt__" + rule], frames, ncells)
            blobs[f"r{i}_ad_off"], blobs[f"r{i}_ad_cell"] = _b64(b["off"]), _b64(b["cell"])
            blobs[f"r{i}_ad_q"] = _b64(np.ascontiguousarray(b["q"][:, :3]).astype(np.uint8))
    if "__movers__" in data.streams:
        b = _bucket(data.streams["__movers__"], frames, ncells)
        blobs["mv_off"], blobs["mv_cell"] = _b64(b["off"]), _b64(b["cell"])
        blobs["mv_q"] = _b64(np.ascontiguousarray(b["q"][:, 0]).astype(np.uint8))
    if "__cost__" in data.streams:
        b = _bucket(data.streams["__cost__"], frames, ncells)
        blobs["cost_off"], blobs["cost_cell"] = _b64(b["off"]), _b64(b["cell"])
        blobs["cost_q"] = _b64(np.ascontiguousarray(b["q"][:, 0]))
        meta["cost_scale"], meta["cost_inf"] = COST_SCALE, COST_INF
    if exact:
        # Exact readings: inf (no echo) stored as -1, which the page maps back to Infinity.
        rng = np.where(np.isfinite(trace.ranges_m), trace.ranges_m, -1.0)
        blobs["sonar"] = _b64(trace.sonar_poses.astype(np.float64))
        blobs["ranges"] = _b64(rng.astype(np.float64))
        cell_t = np.uint16 if ncells <= 65536 else np.uint32
        blobs["cells"] = _b64(data.readings_cells.astype(cell_t))
        blobs["cells_off"] = _b64(data.readings_off.astype(np.uint32))
    meta["cell_dtype"] = "u16" if ncells <= 65536 else "u32"
    return {"meta": meta, "blobs": blobs}


def render_html(payload: dict[str, Any]) -> str:
    """The page: the template with its script and the payload inline."""
    pkg = resources.files("robosim.viz") / "templates"
    tpl = (pkg / "replay.html").read_text(encoding="utf-8")
    css = (pkg / "replay.css").read_text(encoding="utf-8")
    js = (pkg / "replay.js").read_text(encoding="utf-8")
    blob = embed_json(payload)
    title = f"robosim replay: {payload['meta']['world']}"
    return (tpl.replace("{{TITLE}}", _escape(title)).replace("{{CSS}}", css)
            .replace("{{DATA}}", blob).replace("{{JS}}", js))


#: What :func:`embed_json` writes as a JSON escape: ``<`` and ``>`` (``</script>`` would end the
#: script element, and ``<!--`` followed by ``<script`` puts the HTML parser in a state where
#: the real ``</script>`` no longer ends it), ``&``, and the line and paragraph separators
#: (which ended a JavaScript string before ES2019).
_JSON_ESCAPES = {"<": "\\u003c", ">": "\\u003e", "&": "\\u0026", "\u2028": "\\u2028",
                 "\u2029": "\\u2029"}


def embed_json(value: Any) -> str:
    """``value`` as JSON that an HTML ``<script>`` element can hold whatever its strings
    contain (a world named ``<!--<script>`` or ``</script>``): the characters of
    :data:`_JSON_ESCAPES` as ``\\uXXXX`` escapes, which ``JSON.parse`` reads back unchanged."""
    text = json.dumps(value, separators=(",", ":"), allow_nan=False)
    return re.sub("[<>&\u2028\u2029]", lambda m: _JSON_ESCAPES[m.group()], text)


def _escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def build_html(trace: Trace, rules: list[str] | None = None, *,
               budget_bytes: int = DEFAULT_BUDGET_BYTES,
               cost_fields: dict[int, np.ndarray] | None = None,
               truth: np.ndarray | None = None) -> tuple[str, dict[str, Any]]:
    """The replay page of ``trace`` under ``rules`` within ``budget_bytes``, and how it was made
    (``every``: frames kept, every k-th reading; ``exact``: the exact cell panel's data kept;
    ``bytes``). Over the budget: frames are decimated (warning), then the exact data dropped
    (warning); :class:`ReplayTooLarge` if even that does not fit."""
    data = replay_payload(trace, rules, cost_fields=cost_fields, truth=truth)
    n = max(1, data.meta["n_readings"])
    # The cell panel recomputes the sonars' fusions only: with a laser it shows the quantised
    # masses (the page says why).
    # Nor does it forget: with forgetting, likewise.
    exact_ok = "laser" not in data.meta and not data.meta.get("forgets")
    every, exact = 1, exact_ok
    while True:
        html = render_html(encode(data, trace, every=every, exact=exact))
        size = len(html.encode("utf-8"))
        if size <= budget_bytes:
            break
        if every < n:
            # Scale the frame part by the overshoot; the rest of the file stays.
            every = min(n, max(every + 1, math.ceil(every * size / budget_bytes * 1.1)))
            continue
        if exact:
            exact, every = False, 1
            continue
        raise ReplayTooLarge(f"the replay needs {size / 1e6:.1f} MB even with one frame and no "
                             f"exact data; budget {budget_bytes / 1e6:.1f} MB")
    if every > 1:
        warnings.warn(f"replay: {data.meta['n_readings']} readings exceed the "
                      f"{budget_bytes / 1e6:.1f} MB budget; keeping one reading in {every} as "
                      f"a frame ({size / 1e6:.2f} MB)", stacklevel=2)
    if not exact and exact_ok:
        warnings.warn("replay: the exact per-reading data do not fit the budget; the cell panel "
                      "shows quantised masses only", stacklevel=2)
    return html, {"every": every, "exact": exact, "bytes": size,
                  "rules": data.meta["rules"], "data": data}


def write_html(path: str | Path, trace: Trace, rules: list[str] | None = None, *,
               budget_bytes: int = DEFAULT_BUDGET_BYTES,
               cost_fields: dict[int, np.ndarray] | None = None,
               truth: np.ndarray | None = None) -> dict[str, Any]:
    """Write the replay page of ``trace`` to ``path`` atomically; returns :func:`build_html`'s
    report."""
    from robosim.atomic import write_bytes_atomic

    html, info = build_html(trace, rules, budget_bytes=budget_bytes, cost_fields=cost_fields,
                            truth=truth)
    write_bytes_atomic(path, html.encode("utf-8"))
    return info
