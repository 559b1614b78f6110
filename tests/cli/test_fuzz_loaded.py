"""Fuzzing what robosim loads: property-based tests (hypothesis) over files made from valid
ones and damaged. Each example ends in a result or one line and exit 2 (or, for the loaders
called directly, one :class:`~robosim.errors.RobosimError` line), with no traceback, no file
left behind and no input changed.

- trace arrays: a key of a valid trace recast, reshaped, cut or removed, then ``replay``;
- store rows: a value of a row of a valid store replaced by one of any type, or a column
  dropped, then ``report``;
- spec products: worlds x controllers x rules x set values x seeds against
  ``ROBOSIM_MAX_JOBS``: exactly the product of jobs, or the count refused in one line;
- Stage include and define graphs: random bounded graphs of files and defines, loaded or
  refused by their counts.

Every property is derandomized (the same examples on every run) with a few examples each,
so that the file runs in seconds; the parser-level properties of the same inputs are in
tests/cli/test_trace_schema.py, tests/experiments/test_store_bounds.py and
tests/world/test_bounds.py.
"""

from __future__ import annotations

import json
import math
import sqlite3
from pathlib import Path

import numpy as np
import pytest

from tests._cli import robosim

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

SMALL = "name: s\narena: {width: 4, height: 4}\nstart: {x: 1, y: 1}\nlimits: {max_time: 1}\n"
LOADED = settings(max_examples=12, deadline=None, derandomize=True, database=None,
                  suppress_health_check=[HealthCheck.function_scoped_fixture,
                                         HealthCheck.too_slow])


def ended_well(p, *, ok: tuple[int, ...] = (0,)) -> None:
    """A result (a status of ``ok``) or one line and status 2; never a traceback."""
    assert "Traceback" not in p.stderr and "internal error" not in p.stderr, p.stderr
    assert p.returncode in (*ok, 2), (p.returncode, p.stderr)
    if p.returncode == 2:
        lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1, p.stderr


def no_temporaries(folder: Path) -> None:
    assert not [q for q in folder.rglob("*") if ".tmp-" in q.name
                or q.name.endswith(("-journal", "-wal", "-shm"))]


# --- trace arrays -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def trace_members(tmp_path_factory) -> dict[str, np.ndarray]:
    folder = tmp_path_factory.mktemp("trace")
    (folder / "w.yaml").write_text(SMALL)
    assert robosim("run", "w.yaml", "--save-trace", "t.npz", cwd=folder).returncode == 0
    with np.load(folder / "t.npz", allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def _mutate(a: np.ndarray, how: str) -> np.ndarray | None:
    """``a`` damaged as ``how`` says; ``None``: the key removed."""
    if how == "remove":
        return None
    if how in ("float32", "int64", "bool", "complex128"):
        return a.astype(how) if a.dtype.kind in "fiub" else np.zeros(3, how)
    if how == "text":
        return np.array(["x"] * max(1, a.size)).reshape(a.shape) if a.ndim else np.array("x")
    if how == "cut":  # one reading fewer (or an empty array)
        return a[:-1] if a.ndim else a.reshape(1)[:0]
    if how == "extra axis":
        return a[..., None]
    if how == "one axis fewer":
        return a[0] if a.ndim and len(a) else np.zeros(())
    if how == "scalar":
        return np.array(a.flat[0] if a.size else 0)
    if how == "NaN":
        return np.full(a.shape, np.nan) if a.dtype.kind in "fiub" else np.array(np.nan)
    if how == "negative":
        return -np.abs(a.astype(float)) - 1 if a.dtype.kind in "fiub" else np.array(-1.0)
    raise AssertionError(how)


MUTATIONS = ["remove", "float32", "int64", "bool", "complex128", "text", "cut", "extra axis",
             "one axis fewer", "scalar", "NaN", "negative"]


@given(data=st.data())
@LOADED
def test_replay_of_a_trace_with_any_key_damaged(trace_members, tmp_path_factory, data):
    keys = sorted(trace_members)
    damage = data.draw(st.lists(st.tuples(st.sampled_from(keys), st.sampled_from(MUTATIONS)),
                                min_size=1, max_size=2))
    members = dict(trace_members)
    for key, how in damage:
        if key in members:
            new = _mutate(members[key], how)
            if new is None:
                del members[key]
            else:
                members[key] = new
    folder = tmp_path_factory.mktemp("r")
    np.savez_compressed(folder / "t.npz", **members)
    before = (folder / "t.npz").read_bytes()
    p = robosim("replay", "t.npz", "--html", "r.html", cwd=folder)
    ended_well(p)
    assert (folder / "r.html").exists() == (p.returncode == 0)
    if p.returncode == 2:
        assert p.stderr.startswith("robosim: error: t.npz")
    assert (folder / "t.npz").read_bytes() == before
    no_temporaries(folder)


# --- store rows -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def store_bytes(tmp_path_factory) -> bytes:
    folder = tmp_path_factory.mktemp("store")
    (folder / "w.yaml").write_text(SMALL)
    (folder / "spec.yaml").write_text("worlds: [w.yaml]\nseeds: '0-1'\n")
    assert robosim("sweep", "spec.yaml", "--store", "s.db", cwd=folder).returncode == 0
    return (folder / "s.db").read_bytes()


ANY_VALUE = st.one_of(
    st.none(), st.integers(-2**63, 2**63 - 1), st.floats(allow_nan=False),
    st.text(max_size=12), st.binary(max_size=8),
    st.sampled_from(["{", "[1, 2]", '{"seed": "x"}', "null", '"text"', "{}", "ok", "failed",
                     '{"a": 1e999}']),
)


@given(data=st.data())
@LOADED
def test_report_of_a_store_with_any_row_damaged(store_bytes, tmp_path_factory, data):
    folder = tmp_path_factory.mktemp("s")
    db = folder / "s.db"
    db.write_bytes(store_bytes)
    conn = sqlite3.connect(db)
    columns = [r[1] for r in conn.execute("PRAGMA table_info(runs)")]
    column = data.draw(st.sampled_from(columns))
    if data.draw(st.booleans()):
        try:
            conn.execute(f'ALTER TABLE runs DROP COLUMN "{column}"')
        except sqlite3.OperationalError:  # a key or an indexed column: SQLite keeps it
            pass
    else:
        value = data.draw(ANY_VALUE)
        if data.draw(st.booleans()) and isinstance(value, str):
            value = value.encode("utf-8") + b"\xff"  # text that is not UTF-8
            conn.execute(f'UPDATE runs SET "{column}" = CAST(? AS TEXT) WHERE rowid = 1',
                         (value,))
        else:
            try:
                conn.execute(f'UPDATE runs SET "{column}" = ? WHERE rowid = 1', (value,))
            except sqlite3.IntegrityError:  # a NOT NULL or UNIQUE column
                pass
    conn.commit()
    conn.close()
    before = db.read_bytes()
    args = data.draw(st.sampled_from([[], ["--json"], ["--group-by", "seed"], ["--csv"],
                                      ["--where", "seed=0"]]))
    ended_well(robosim("report", "s.db", *args, cwd=folder))
    assert db.read_bytes() == before
    no_temporaries(folder)


# --- spec products against ROBOSIM_MAX_JOBS ---------------------------------------------------


@given(worlds=st.integers(1, 2), controllers=st.integers(0, 3), rules=st.integers(0, 4),
       values=st.lists(st.integers(1, 3), max_size=2), seeds=st.integers(0, 12),
       cap=st.integers(1, 40))
@LOADED
def test_spec_products_against_the_job_limit(tmp_path_factory, monkeypatch, worlds,
                                             controllers, rules, values, seeds, cap):
    """The jobs are exactly the product of the axes, or the count is refused in one line
    naming it, before any job is made."""
    from robosim.errors import SpecError
    from robosim.experiments.spec import load_sweep

    folder = tmp_path_factory.mktemp("p")
    names = []
    for i in range(worlds):
        (folder / f"w{i}.yaml").write_text(SMALL.replace("name: s", f"name: s{i}"))
        names.append(f"w{i}.yaml")
    keys = ["sonar.dropout", "sonar.noise_std"]
    spec = {"worlds": names}
    if controllers:
        spec["controllers"] = ["reactive", "planner", "vfh"][:controllers]
    if rules:
        spec["rules"] = ["dsmh", "dempster", "pcr5", "logodds"][:rules]
    if values:
        spec["set"] = {k: [0.01 * j for j in range(n)] for k, n in zip(keys, values, strict=False)}
    if seeds:
        spec["seeds"] = f"0-{seeds - 1}"
    path = folder / "spec.yaml"
    path.write_text(json.dumps(spec))
    monkeypatch.setenv("ROBOSIM_MAX_JOBS", str(cap))
    n = worlds * max(1, controllers) * max(1, rules) * math.prod(values) * max(1, seeds)
    try:
        sweep = load_sweep(path)
    except SpecError as exc:
        msg = str(exc)
        assert "\n" not in msg and msg.startswith(str(path)) and "ROBOSIM_MAX_JOBS" in msg
        assert n > cap or seeds > cap, (n, cap, msg)
        if seeds <= cap:
            assert f": {n} jobs; the limit is {cap}" in msg, msg
        return
    assert n <= cap and len(sweep.jobs) == n


# --- Stage include and define graphs ----------------------------------------------------------


@pytest.fixture(scope="module")
def bitmap(tmp_path_factory) -> bytes:
    import imageio.v3 as iio

    img = np.full((20, 20), 255, np.uint8)
    img[0, :] = img[-1, :] = img[:, 0] = img[:, -1] = 0
    path = tmp_path_factory.mktemp("b") / "b.png"
    iio.imwrite(path, img)
    return path.read_bytes()


@st.composite
def stage_graphs(draw):
    """Files f0..fn-1 (f0 the world): each defines a model from an earlier define, uses some,
    and includes later files some number of times (a DAG; up to 10**4 expansions)."""
    n = draw(st.integers(1, 5))
    files = []
    for i in range(n):
        lines = []
        if draw(st.booleans()):
            kids = draw(st.lists(st.sampled_from(["model"] + [f"d{j}" for j in range(i)]),
                                 max_size=3))
            lines.append(f"define d{i} model ( size [0.1 0.1 0.1] "
                         + " ".join(f"{k} ( )" for k in kids) + " )")
        for j in range(i + 1, n):
            lines += [f'include "f{j}.inc"'] * draw(st.integers(0, 10))
        files.append(lines)
    files[0] += ['floorplan ( bitmap "b.png" size [4 4 1] pose [2 2 0 0] )',
                 'position ( name "r" pose [1 1 0 0] )']
    defined = [i for i, lines in enumerate(files) if lines and lines[0].startswith("define")]
    uses = draw(st.lists(st.sampled_from(defined), max_size=2)) if defined else []
    files[0] += [f"d{u} ( pose [3 3 0 0] )" for u in uses]
    return files


@given(files=stage_graphs(), tokens=st.sampled_from([None, "2000"]),
       models=st.sampled_from([None, "50"]))
@LOADED
def test_stage_graphs_load_or_are_refused_by_their_counts(tmp_path_factory, monkeypatch,
                                                          bitmap, files, tokens, models):
    from robosim.errors import RobosimError
    from robosim.world.loading import load_world

    folder = tmp_path_factory.mktemp("st")
    (folder / "b.png").write_bytes(bitmap)
    for i, lines in enumerate(files):
        (folder / ("w.world" if i == 0 else f"f{i}.inc")).write_text("\n".join(lines) + "\n")
    for var, value in (("ROBOSIM_MAX_STAGE_TOKENS", tokens), ("ROBOSIM_MAX_STAGE_MODELS",
                                                              models)):
        if value is None:
            monkeypatch.delenv(var, raising=False)
        else:
            monkeypatch.setenv(var, value)
    try:
        world = load_world(folder / "w.world")
    except RobosimError as exc:
        msg = str(exc)
        assert "\n" not in msg and msg.startswith(str(folder)), msg
        return
    assert world.name
