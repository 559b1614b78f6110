"""robosim sweep and robosim report: the spec, the store, resuming, failures, the report.

Most tests run the sweep in this process (one worker) on tiny worlds that end in well under a
second; the command's own tests run it in this process too. The signals are in
test_sweep_signals.py, Dask in test_sweep_dask.py.
"""

from __future__ import annotations

import json
import os
import sqlite3
import sys
from pathlib import Path

import pytest

from robosim.errors import SpecError, StoreError, UsageError
from robosim.experiments import report, runner
from robosim.experiments.base import WALL_CLOCK_COLUMNS, job_key, param_column
from robosim.experiments.spec import load_sweep, parse_seeds, sweep_from_dict
from robosim.experiments.store import Store
from tests import _cli

PLUGINS = Path(__file__).resolve().parents[1] / "sweep_plugins"

TINY = """\
name: tiny room {n}
arena: {{width: 3.0, height: 3.0}}
start: {{x: 0.6, y: 0.6, heading: 45}}
goal: {{x: 2.4, y: 2.4}}
grid: {{cell_size: 0.2}}
limits: {{max_time: {max_time}}}
"""


def tiny_worlds(folder: Path, n: int = 2, *, max_time: float = 3.0) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for k in range(n):
        p = folder / f"tiny{k}.yaml"
        p.write_text(TINY.format(n=k, max_time=max_time))
        paths.append(p)
    return paths


def write_spec(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def robosim(*args: str, env: dict | None = None) -> _cli.InProcess:
    """The command in this process, the sweep tests' controllers (sweep_plugins) on the
    PYTHONPATH of the worker processes it starts."""
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(PLUGINS), e.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    e.update(env or {})
    return _cli.robosim(*args, env=e)


def rows_of(db: Path) -> list[dict]:
    con = sqlite3.connect(db)
    con.row_factory = sqlite3.Row
    try:
        return [dict(r) for r in con.execute("SELECT * FROM runs ORDER BY job_index")]
    finally:
        con.close()


def comparable(rows: list[dict]) -> list[dict]:
    """The rows without what depends on the wall clock (result JSON without runtime_ms too)."""
    out = []
    for r in rows:
        r = {k: v for k, v in r.items() if k not in WALL_CLOCK_COLUMNS}
        if r.get("result"):
            res = json.loads(r["result"])
            res.pop("runtime_ms", None)
            r["result"] = res
        out.append(r)
    return sorted(out, key=lambda r: r["job_key"])


@pytest.fixture
def plugins():
    sys.path.insert(0, str(PLUGINS))
    import sweep_plugin

    sweep_plugin.register()
    yield sweep_plugin
    sys.path.remove(str(PLUGINS))


# --- the spec ---------------------------------------------------------------------------------


def test_jobs_are_the_cartesian_product_in_order(tmp_path):
    tiny_worlds(tmp_path / "w")
    spec = write_spec(tmp_path / "s.yaml", "worlds: ['w/*.yaml', paper/03]\n"
                      "controllers: [reactive, planner]\nrules: [dsmh, yager, pcr5]\n"
                      "seeds: '0-1'\nset: {sonar.dropout: [0, 0.05]}\n")
    with pytest.raises(SpecError, match=r"rules: 'dsmh' is listed twice"):
        load_sweep(spec)  # yager is dsmh
    spec.write_text(spec.read_text().replace("yager", "dempster"))
    sweep = load_sweep(spec)
    assert len(sweep.jobs) == 3 * 2 * 3 * 2 * 2
    first = [j.params for j in sweep.jobs[:5]]
    assert first[0] == {"world": "w/tiny0.yaml", "controller": "reactive", "rule": "dsmh",
                        "seed": 0, "sonar.dropout": 0.0}  # 0 as the schema reads it: 0.0
    assert [p["seed"] for p in first[:4]] == [0, 1, 0, 1]  # seeds vary fastest, then set
    assert [p["sonar.dropout"] for p in first[:4]] == [0.0, 0.0, 0.05, 0.05]
    assert sweep.jobs[-1].params["world"] == "paper/03_straight_wall"
    assert len({j.key for j in sweep.jobs}) == len(sweep.jobs)
    assert [j.index for j in sweep.jobs] == list(range(len(sweep.jobs)))
    # A job's world is its base world with its overrides; the base is shared, never copied.
    j = sweep.jobs[3]
    assert j.world_dict()["sonar"]["dropout"] == 0.05 and j.world_dict()["seed"] == 1
    assert j.world is sweep.jobs[0].world and j.world["sonar"]["dropout"] == 0.0


def test_a_sweep_too_large_is_refused_before_its_jobs_are_made(tmp_path, monkeypatch):
    tiny_worlds(tmp_path)
    spec = write_spec(tmp_path / "s.yaml", "worlds: ['tiny*.yaml']\nseeds: '0-99999999'\n")
    with pytest.raises(SpecError, match=r"seeds: '0-99999999': a range of 1e\+08 seeds; the "
                                        r"limit is 1,000,000, raise it with ROBOSIM_MAX_JOBS"):
        load_sweep(spec)
    # The product, from the counts alone: 2 worlds x 2 rules x 2 values x 3 seeds = 24.
    spec.write_text("worlds: ['tiny*.yaml']\nrules: [dsmh, pcr5]\nseeds: '0-2'\n"
                    "set: {sonar.dropout: [0.0, 0.1]}\n")
    monkeypatch.setenv("ROBOSIM_MAX_JOBS", "23")
    with pytest.raises(SpecError, match=r"set values x seeds: 24 jobs; the limit is 23"):
        load_sweep(spec)
    monkeypatch.setenv("ROBOSIM_MAX_JOBS", "24")
    assert len(load_sweep(spec).jobs) == 24


def test_a_job_key_is_what_runs_not_how_it_was_asked(tmp_path):
    tiny_worlds(tmp_path)
    a = sweep_from_dict({"worlds": ["tiny0.yaml"]}, base_dir=tmp_path)
    b = sweep_from_dict({"worlds": ["tiny0.yaml"], "rules": ["yager"], "seeds": [0],
                         "controllers": ["reactive"]}, base_dir=tmp_path)
    assert [j.key for j in a.jobs] == [j.key for j in b.jobs]
    assert a.jobs[0].params == {"world": "tiny0.yaml", "controller": "reactive", "rule": "dsmh",
                                "seed": 0}
    assert a.jobs[0].key == job_key(a.jobs[0].params) and a.spec_hash != b.spec_hash
    assert parse_seeds("0-2,5", unique=False) == [0, 1, 2, 5]
    assert parse_seeds("0-2,1", unique=False) == [0, 1, 2, 1]  # left for the spec to refuse


@pytest.mark.parametrize("text, message", [
    ("worlds: [paper/03]\ncontolers: [planner]\n",
     "contolers: unknown key; did you mean 'controllers'?"),
    ("worlds: [paper/03]\nbarn: {file: x.npz, world: '1-3'}\n",
     "barn.world: unknown key; did you mean 'worlds'?"),
    ("worlds: [paper/03]\nrules: [bayes]\n", "unknown fusion rule 'bayes'"),
    ("worlds: [paper/03]\ncontrollers: [magic]\n", "unknown controller 'magic'"),
    ("worlds: [paper/03]\nseeds: '3-1'\n", "seeds: '3-1': expected seeds >= 0"),
    ("worlds: [paper/03]\nseeds: [-1]\n", "seeds"),
    ("worlds: [paper/03]\nseeds: '0-2,1'\n", "seeds: 1 is listed twice: each seed once"),
    ("worlds: [paper/03]\nset: {sonar.dropuot: [0.1]}\n",
     "set.sonar.dropuot: 0.1: sonar.dropuot: unknown key; did you mean 'dropout'?"),
    ("worlds: [paper/03]\nset: {sonar.dropout: [0.0, 2.0]}\n",
     "set.sonar.dropout: 2.0: sonar.dropout: should be less than 1"),
    ("worlds: [paper/03]\nset: {seed: [1]}\n", "sweep it with the spec's 'seeds' key"),
    ("worlds: [paper/03]\nset: {'': [0.1]}\n",
     "set: empty key: expected names joined by dots, list items as [index]"),
    ("worlds: [paper/03]\nset: {'sonar..dropout': [0.1]}\n",
     "set: malformed key 'sonar..dropout': expected names joined by dots"),
    ("worlds: [paper/03]\nset: {sonar.dropout: []}\n", "expected a list of at least one"),
    ("worlds: ['nowhere/*.yaml']\n", "worlds[0]: 'nowhere/*.yaml' matches no file"),
    ("worlds: [paper/99]\n", "worlds[0]: 'paper/99': no such file, nor a bundled world"),
    ("controllers: [planner]\n", "no worlds: expected 'worlds', 'barn' or 'movingai'"),
    ("worlds: [paper/03]\nworlds: [paper/04]\n", "duplicate key 'worlds'"),
    ("- paper/03\n", "expected a mapping of spec keys"),
])
def test_a_bad_spec_is_one_message_naming_the_file_and_key(tmp_path, text, message):
    spec = write_spec(tmp_path / "bad.yaml", text)
    with pytest.raises(SpecError) as err:
        load_sweep(spec)
    assert message in str(err.value) and str(err.value).startswith(str(spec))


def test_a_bad_world_in_a_spec_names_the_world_file_and_its_key(tmp_path):
    (tmp_path / "w.yaml").write_text("name: x\narena: {width: 4, height: 4}\n"
                                     "start: {x: 1, y: 1}\nsonar: {divergense: 10}\n")
    spec = write_spec(tmp_path / "s.yaml", "worlds: [w.yaml]\n")
    with pytest.raises(SpecError, match=r"s.yaml: worlds: .*w.yaml: sonar.divergense: unknown "
                                        r"key; did you mean 'divergence'\?"):
        load_sweep(spec)


def test_bad_input_exits_2_before_anything_runs(tmp_path):
    tiny_worlds(tmp_path)
    good = write_spec(tmp_path / "good.yaml", "worlds: [tiny0.yaml]\n")
    bad = write_spec(tmp_path / "bad.yaml", "worlds: [tiny0.yaml]\nseeds: x\n")
    (tmp_path / "notdb.db").write_text("hello, not a database\n")
    other = tmp_path / "other.db"
    con = sqlite3.connect(other)
    con.execute("CREATE TABLE t (x)")
    con.close()
    cases = [
        ((str(bad), "--store", str(tmp_path / "r.db")),
         "bad.yaml: seeds: expected seeds like '0-9'"),
        ((str(tmp_path / "none.yaml"), "--store", str(tmp_path / "r.db")),
         "none.yaml: spec file not found"),
        ((str(good), "--store", str(tmp_path)), "is a folder, expected a file"),
        ((str(good), "--store", str(tmp_path / "notdb.db")), "not an SQLite file"),
        ((str(good), "--store", str(other)), "not a results store"),
        ((str(good), "--store", str(tmp_path / "no" / "r.db")), "does not exist"),
        ((str(good), "--store", "/proc/robosim-test.db"), "cannot use it as a results store"),
    ]
    for args, message in cases:
        p = robosim("sweep", *args)
        assert p.returncode == 2, (args, p.stderr)
        assert message in p.stderr and "Traceback" not in p.stderr and p.stdout == "", p.stderr
    assert not (tmp_path / "r.db").exists()  # the spec is checked before the store is made
    assert (tmp_path / "notdb.db").read_text() == "hello, not a database\n"


# --- running, resuming, failures --------------------------------------------------------------


def run(spec: Path, db: Path, **kw):
    sweep = load_sweep(spec)
    with Store(db) as store:
        return runner.run_sweep(sweep.jobs, store, spec_hash=sweep.spec_hash, progress=False,
                                **kw)


def test_a_sweep_writes_a_row_per_job_and_resumes(tmp_path):
    tiny_worlds(tmp_path)
    spec = write_spec(tmp_path / "s.yaml", "worlds: ['tiny*.yaml']\nrules: [dsmh, pcr5]\n"
                      "seeds: [0, 1]\n")
    db = tmp_path / "r.db"
    counts = run(spec, db)
    assert (counts.ran, counts.skipped, counts.failed) == (8, 0, 0)
    rows = rows_of(db)
    assert len(rows) == 8 and {r["status"] for r in rows} == {"ok"}
    r = rows[0]
    # Every key of `robosim run --json`, as a column and in the result JSON, the parameters
    # as columns, provenance.
    for key in ("world", "outcome", "success", "sim_time_s", "steps", "path_length_m",
                "collisions", "min_clearance_m", "runtime_ms", "seed", "rule", "controller",
                "cell_size_m", "kappa", "reason", "collision_events", "world_file"):
        assert key in r and key in json.loads(r["result"])
    assert (r["p_world"], r["p_rule"], r["p_seed"]) == ("tiny0.yaml", "dsmh", 0)
    assert r["world_file"] == "tiny0.yaml" and r["collision_events"] == "[]"
    assert r["robosim_version"] and len(r["spec_hash"]) == 64 and ":" in r["worker"]
    assert r["source_commit"] is None or len(r["source_commit"].split("-")[0]) == 40
    assert json.loads(r["result"])["success"] is (r["success"] == 1)
    # Again: nothing to run. One more seed: only its jobs.
    assert run(spec, db).ran == 0
    spec.write_text(spec.read_text().replace("[0, 1]", "[0, 1, 2]"))
    counts = run(spec, db)
    assert (counts.ran, counts.skipped) == (4, 8)
    assert len(rows_of(db)) == 12
    with Store(db) as store:
        assert store.conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_a_failing_job_is_recorded_and_retried(tmp_path, plugins, monkeypatch):
    tiny_worlds(tmp_path, 1)
    spec = write_spec(tmp_path / "s.yaml", "worlds: [tiny0.yaml]\n"
                      "controllers: [reactive, explode]\nseeds: [0, 1]\n")
    db = tmp_path / "r.db"
    counts = run(spec, db)
    assert (counts.ran, counts.failed) == (4, 2)  # the sweep went on past the failures
    failed = [r for r in rows_of(db) if r["status"] == "failed"]
    assert len(failed) == 2 and {r["p_controller"] for r in failed} == {"explode"}
    assert failed[0]["error"] == "RuntimeError: the explode controller exploded, as asked"
    assert "Traceback" in failed[0]["traceback"] and failed[0]["result"] is None
    # Kept, not run again, unless asked.
    counts = run(spec, db)
    assert (counts.ran, counts.failed_kept) == (0, 2)
    monkeypatch.setenv("ROBOSIM_TEST_DEFUSE", str(tmp_path / "defused"))
    (tmp_path / "defused").write_text("")
    counts = run(spec, db, retry_failed=True)
    assert (counts.ran, counts.failed) == (2, 0)
    assert {r["status"] for r in rows_of(db)} == {"ok"} and len(rows_of(db)) == 4


def test_a_new_result_key_gets_its_column_and_old_rows_read_null(tmp_path, monkeypatch):
    tiny_worlds(tmp_path, 1)
    spec = write_spec(tmp_path / "s.yaml", "worlds: [tiny0.yaml]\nseeds: [0]\n")
    db = tmp_path / "r.db"
    monkeypatch.setattr(runner, "_map_metrics", lambda world, sim: {})  # rows without them
    run(spec, db)
    plain = runner.run_result

    def with_metrics(job):  # what a robosim with (other) map metrics adds
        return {**plain(job), "coverage": 0.5, "mean_conflict": None}

    monkeypatch.setattr(runner, "run_result", with_metrics)
    spec.write_text("worlds: [tiny0.yaml]\nseeds: [0, 1]\n")
    run(spec, db)
    rows = rows_of(db)
    assert [r["coverage"] for r in rows] == [None, 0.5]
    assert [r["mean_conflict"] for r in rows] == [None, None]


def test_the_map_metrics_join_the_result(tmp_path, monkeypatch):
    import types

    tiny_worlds(tmp_path, 1)
    metrics = types.ModuleType("robosim.evidence.metrics")
    truth = types.ModuleType("robosim.world.truth")
    metrics.grid_metrics = lambda grid, t: {"coverage": float(t), "brier": float("nan")}
    truth.grid_truth = lambda world, grid: grid.masses.shape[0]
    monkeypatch.setitem(sys.modules, "robosim.evidence.metrics", metrics)
    monkeypatch.setitem(sys.modules, "robosim.world.truth", truth)
    job = load_sweep(write_spec(tmp_path / "s.yaml", "worlds: [tiny0.yaml]\n")).jobs[0]
    res = runner.run_result(job)
    assert res["coverage"] == 15.0 and res["brier"] is None  # 3 m / 0.2 m rows; NaN -> null


# --- the command, one worker against two ------------------------------------------------------


def test_the_command_gives_the_same_rows_with_one_or_two_workers(tmp_path):
    tiny_worlds(tmp_path, 3)
    spec = write_spec(tmp_path / "s.yaml", "worlds: ['tiny*.yaml']\nrules: [dsmh, logodds]\n"
                      "seeds: '0-1'\nset: {sonar.noise_std: [0.01, 0.03]}\n")
    one = robosim("sweep", str(spec), "--store", str(tmp_path / "one.db"), "--json")
    two = robosim("sweep", str(spec), "--store", str(tmp_path / "two.db"), "--workers", "2")
    assert one.returncode == 0, one.stderr
    assert two.returncode == 0, two.stderr
    lines = [json.loads(line) for line in one.stdout.splitlines()]
    assert len(lines) == 24 and {ln["status"] for ln in lines} == {"ok"}
    assert {"outcome", "job_key", "params"} <= set(lines[0])
    assert "24 jobs, 0 done already" in two.stderr
    a, b = rows_of(tmp_path / "one.db"), rows_of(tmp_path / "two.db")
    assert len(a) == 24 and comparable(a) == comparable(b)
    again = robosim("sweep", str(spec), "--store", str(tmp_path / "two.db"), "--json")
    assert again.returncode == 0 and again.stdout == "" and "ran 0" in again.stderr


# --- the report -------------------------------------------------------------------------------


def report_args(db: Path, *, json: bool = False, csv: bool = False, plot: Path | None = None,
                **kw) -> dict:
    """``robosim report``'s keyword arguments, named as the command line names them."""
    return {"store": db, "output": "json" if json else "csv" if csv else "text",
            "plot_dir": plot, **kw}


def report_run(args: dict) -> int:
    return report.report_command(**args)


@pytest.fixture(scope="module")
def store_db(tmp_path_factory) -> Path:
    """A store of 2 worlds x 2 rules x 3 seeds, and 3 failed jobs."""
    sys.path.insert(0, str(PLUGINS))
    import sweep_plugin

    sweep_plugin.register()
    tmp = tmp_path_factory.mktemp("report")
    tiny_worlds(tmp)
    spec = write_spec(tmp / "s.yaml", "worlds: ['tiny*.yaml']\nrules: [dsmh, pcr5]\n"
                      "seeds: '0-2'\nset: {sonar.noise_std: [0.01, 0.05]}\n")
    db = tmp / "r.db"
    run(spec, db)
    spec2 = write_spec(tmp / "s2.yaml", "worlds: [tiny0.yaml]\ncontrollers: [explode]\n"
                       "seeds: '0-2'\n")
    run(spec2, db)
    sys.path.remove(str(PLUGINS))
    return db


def test_report_groups_with_95_percent_t_intervals(store_db, capsys):
    assert report_run(report_args(store_db, json=True)) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["group_by"] == ["rule", "controller", "world", "p_sonar_noise_std"]
    assert len(out["groups"]) == 2 * 2 * 2 and len(out["failed"]) == 3
    g = out["groups"][0]
    assert g["n"] == 3 and {"success_mean", "path_length_m_ci_lo", "sim_time_s_ci_hi"} <= set(g)
    # The interval by hand: mean +- t(0.975, 2) s / sqrt(3).
    con = sqlite3.connect(store_db)
    xs = [v for (v,) in con.execute(
        "SELECT path_length_m FROM runs WHERE status='ok' AND rule='dsmh' AND controller="
        "'reactive' AND world='tiny room 0' AND p_sonar_noise_std=0.01")]
    con.close()
    m = sum(xs) / 3
    s = (sum((x - m) ** 2 for x in xs) / 2) ** 0.5
    assert g["path_length_m_mean"] == pytest.approx(m)
    # t(0.975, 2) = 4.302652729911275 (the exact quantile, not a 4-digit table's 4.3027)
    assert g["path_length_m_ci_hi"] == pytest.approx(m + 4.302652729911275 * s / 3 ** 0.5,
                                                     rel=1e-12)


def test_report_text_csv_where_and_group_by(store_db, capsys):
    assert report_run(report_args(store_db, group_by="rule", where=["seed<2"])) == 0
    text = capsys.readouterr().out
    assert "failed jobs (2;" in text and "RuntimeError: the explode controller" in text
    assert text.splitlines()[1].split()[:3] == ["rule", "n", "success"]
    assert max(len(line) for line in text.splitlines()) <= 100  # measures in blocks of columns
    assert report_run(report_args(store_db)) == 0  # every default key: world names, noise
    text = capsys.readouterr().out
    assert "p_sonar_noise_std" in text and max(len(ln) for ln in text.splitlines()) <= 100
    assert report_run(report_args(store_db, group_by="rule,sonar.noise_std", csv=True,
                                          where=["success=false", "rule!=pcr5"])) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("rule,p_sonar_noise_std,n,success_mean,success_ci_lo")
    assert len(lines) == 1 + 2 and all(ln.startswith("dsmh,") for ln in lines[1:])


@pytest.mark.parametrize("where, message", [
    ("rule='x' OR 1=1", None),  # a value, not SQL: matches nothing
    ("1=1 OR rule", "expected NAME=VALUE"),
    ("rule; DROP TABLE runs", "expected NAME=VALUE"),
    ("\"rule\"=dsmh", "expected NAME=VALUE"),
    ("rulez=dsmh", "no such column in the store; did you mean 'rule'?"),
    ("seed>null", "null compares with = or != only"),
])
def test_where_cannot_inject_sql(store_db, capsys, where, message):
    if message is None:
        assert report_run(report_args(store_db, where=[where], json=True)) == 0
        assert json.loads(capsys.readouterr().out)["groups"] == []
    else:
        with pytest.raises(UsageError, match=message):
            report_run(report_args(store_db, where=[where]))
    assert len(rows_of(store_db)) == 27  # still all there


def test_report_plots(store_db, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    assert report_run(report_args(store_db, group_by="rule", plot=tmp_path / "p")) == 0
    assert (tmp_path / "p" / "success.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "p" / "path_length_m.png").is_file()


def test_report_without_matplotlib_says_which_extra(store_db, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    with pytest.raises(UsageError, match=r"--plot needs matplotlib: pip install "
                                         r"'robosim-dsmt\[plot\]'"):
        report_run(report_args(store_db, plot=tmp_path / "p"))
    assert not (tmp_path / "p").exists()


def test_report_command_on_bad_stores(tmp_path):
    (tmp_path / "x.db").write_text("not sqlite")
    for path, message in ((tmp_path / "none.db", "no such results store"),
                          (tmp_path / "x.db", "not an SQLite file"), (tmp_path, "is a folder")):
        p = robosim("report", str(path))
        assert p.returncode == 2 and message in p.stderr and "Traceback" not in p.stderr


def test_store_refuses_what_is_not_a_store(tmp_path):
    with pytest.raises(StoreError, match="is a folder"):
        Store(tmp_path)
    assert param_column("walls[0].thickness") == "p_walls_0_thickness"


# --- the benchmarks on the engine -------------------------------------------------------------


def test_bench_barn_keeps_its_output_and_gains_a_store(shared_datasets, tmp_path):
    npz = str(shared_datasets / "barn" / "barn_dev_250.npz")
    args = ("bench", "barn", npz, "--worlds", "1", "--runs", "2", "--json")
    plain = robosim(*args)
    first = robosim(*args, "--store", str(tmp_path / "b.db"))
    again = robosim(*args, "--store", str(tmp_path / "b.db"))
    for p in (plain, first, again):
        assert p.returncode == 0, p.stderr
    strip = lambda out: [{k: v for k, v in r.items() if k not in ("runtime_ms",)}  # noqa: E731
                         for r in json.loads(out)]
    assert strip(plain.stdout) == strip(first.stdout) == strip(again.stdout)
    assert "2 of 2 runs were in" in again.stderr
    rows = rows_of(tmp_path / "b.db")
    assert [r["p_world"] for r in rows] == [f"barn:{npz}:1"] * 2
    assert [r["score"] for r in rows] == [r["score"] for r in json.loads(plain.stdout)[:2]]
