"""``robosim rank``: the suites' sweeps, the ranking table with its intervals, a resumed rank
running nothing again, and bad arguments refused in one line."""

from __future__ import annotations

import json
import math

import pytest

from robosim.control.base import default_cell_size_m
from robosim.experiments import rank
from robosim.world.bundled import bundled_worlds
from tests._cli import robosim


def test_the_bundled_suites_give_each_controller_its_own_cell() -> None:
    sweeps = rank.rank_sweeps(rank.RankOptions(suites=("paper", "examples"),
                                               controllers=("reactive", "vfh"), seeds=(0, 1)))
    assert [s for s, _ in sweeps] == ["paper", "paper", "examples", "examples"]
    paper_reactive, paper_vfh = sweeps[0][1], sweeps[1][1]
    assert len(paper_reactive.jobs) == 11 * 2
    assert {j.params["grid.cell_size"] for j in paper_vfh.jobs} == {default_cell_size_m("vfh")}
    assert {j.params["controller"] for j in paper_vfh.jobs} == {"vfh"}


def test_a_set_reaches_every_job_and_a_given_cell_replaces_the_controllers_own() -> None:
    opts = rank.RankOptions(suites=("paper",), controllers=("reactive", "vfh"), seeds=(0,),
                            sets=(("sonar.dropout", 0.05), ("grid.cell_size", 0.2)))
    jobs = [j for _, sw in rank.rank_sweeps(opts) for j in sw.jobs]
    assert len(jobs) == 2 * 11
    assert {j.params["sonar.dropout"] for j in jobs} == {0.05}
    assert {j.params["grid.cell_size"] for j in jobs} == {0.2}
    assert {j.world_dict()["sonar"]["dropout"] for j in jobs} == {0.05}


def test_a_bad_set_of_rank_is_one_line_before_anything_runs(tmp_path) -> None:
    p = robosim("rank", "--suites", "paper", "--controllers", "reactive", "--seeds", "0",
                "--set", "sonar.dropuot=0.05", "--store", str(tmp_path / "r.db"))
    assert p.returncode == 2 and "sonar.dropuot" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "r.db").exists()


def test_the_table_ranks_by_success_within_each_suite_with_intervals() -> None:
    rows = []
    for ctrl, wins in (("a", [1, 1, 0, 1]), ("b", [1, 1, 1, 1])):
        for k, w in enumerate(wins):
            rows.append({"suite": "paper", "controller": ctrl, "world": f"w{k}", "seed": 0,
                         "success": float(w), "collision": 0.0, "time_s": 10.0 + k if w else None,
                         "path_ratio": 1.2 if w else None, "score": None})
    rows.append({"suite": "barn", "controller": "a", "world": "x", "seed": 0, "success": 1.0,
                 "collision": 0.0, "time_s": 5.0, "path_ratio": 1.1, "score": 0.4})
    table = rank.rank_table(rows)
    assert [(g["suite"], g["rank"], g["controller"]) for g in table] == [
        ("paper", 1, "b"), ("paper", 2, "a"), ("barn", 1, "a")]
    a = table[1]
    assert a["success"]["mean"] == pytest.approx(0.75)
    assert a["success"]["lo"] < 0.75 < a["success"]["hi"]
    assert a["time_s"]["mean"] == pytest.approx((10 + 11 + 13) / 3)  # the successful runs
    assert math.isnan(table[2]["success"]["lo"])  # one run: no interval
    text = rank.format_rank(table)
    assert "| paper | 1 | b | 4 | 1.00 [1.00, 1.00] |" in text
    assert "| barn | 1 | a | 1 | 1.00 |" in text and "0.400" in text
    tied = rank.rank_table([{**r, "controller": "c"} for r in rows if r["controller"] == "b"]
                           + rows)
    assert sorted((g["rank"], g["controller"]) for g in tied if g["suite"] == "paper") == [
        (1, "b"), (1, "c"), (3, "a")]


@pytest.mark.slow
def test_rank_runs_into_a_store_and_resumes_with_nothing_to_do(tmp_path) -> None:
    args = ("rank", "--suites", "examples", "--controllers", "bug2", "--seeds", "0",
            "--store", str(tmp_path / "r.db"), "--json")
    p = robosim(*args)
    assert p.returncode == 0, p.stderr
    (g,) = json.loads(p.stdout)
    examples = [w for w in bundled_worlds() if not w.startswith("paper/")]  # one run each
    assert (g["suite"], g["controller"], g["n"]) == ("examples", "bug2", len(examples))
    assert g["success"]["mean"] == 1.0
    again = robosim(*args)
    assert again.returncode == 0 and json.loads(again.stdout) == [g]


@pytest.mark.parametrize(("argv", "what"), [
    (["--suites", "paper,mars"], "--suites"),
    (["--controllers", "nobody"], "--controllers"),
    (["--seeds", "x"], "--seeds"),
    (["--stage-cases", "cave,mars"], "--stage-cases"),
    (["--dynabarn-worlds", "0"], "--dynabarn-worlds"),
])
def test_bad_rank_arguments_are_one_line_and_exit_2(tmp_path, argv, what) -> None:
    p = robosim("rank", *argv, "--store", str(tmp_path / "r.db"))
    assert p.returncode == 2 and what in p.stderr and "Traceback" not in p.stderr


def test_a_missing_data_set_is_named_before_anything_runs(tmp_path) -> None:
    p = robosim("rank", "--suites", "barn", "--datasets", str(tmp_path), "--store",
                str(tmp_path / "r.db"))
    assert p.returncode == 2 and "BARN" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "r.db").exists()


def test_the_benchmark_suites_are_built_from_the_data_sets(shared_datasets) -> None:
    sweeps = rank.rank_sweeps(rank.RankOptions(
        suites=("barn", "movingai"), controllers=("dwa",), seeds=(0,), barn_worlds="0-24",
        movingai_limit=3, datasets=shared_datasets))
    (barn_suite, barn), (maze_suite, maze) = sweeps
    assert (barn_suite, maze_suite) == ("barn", "movingai")
    assert len(barn.jobs) == 20 and all(j.params["world"].startswith("barn:") for j in barn.jobs)
    assert len(maze.jobs) == 3
    assert all("maze-32-32-4-deep.scen" in j.params["world"] for j in maze.jobs)
    assert {j.params["controller"] for j in barn.jobs + maze.jobs} == {"dwa"}


def test_stage_and_dynabarn_are_suites_with_their_shortest_paths(shared_datasets) -> None:
    """Stage's six runs, each controller on its own cell, with the raster's shortest path as
    the yardstick; DynaBARN's worlds of every tier on the benchmark's cell."""
    sweeps = rank.rank_sweeps(rank.RankOptions(
        suites=("stage", "dynabarn"), controllers=("vfh",), seeds=(0,), dynabarn_worlds=2,
        datasets=shared_datasets))
    (stage_suite, stage), (dyn_suite, dyn) = sweeps
    assert (stage_suite, dyn_suite) == ("stage", "dynabarn")
    assert sorted(j.params["world"] for j in stage.jobs) == sorted(
        f"stage:{n}" for n in rank.STAGE_CASES)
    assert {j.params["grid.cell_size"] for j in stage.jobs} == {default_cell_size_m("vfh")}
    for j in stage.jobs:
        extra = dict(j.extra)
        (sx, sy), (gx, gy) = (j.world["start"]["x"], j.world["start"]["y"]), \
            (j.world["goal"]["x"], j.world["goal"]["y"])
        assert extra["shortest_m"] >= math.hypot(gx - sx, gy - sy) - 1e-6
    assert len(dyn.jobs) == 2 * 3 and all(j.params["world"].startswith("dynabarn:")
                                          for j in dyn.jobs)
    assert [rank._suite_of(j.params["world"]) for j in (stage.jobs[0], dyn.jobs[0])] == \
        ["stage", "dynabarn"]


def test_a_stage_run_is_ranked_against_its_shortest_path() -> None:
    import sqlite3

    from robosim.experiments.store import result_column

    row = {"job_key": "k", "p_world": "stage:cave", "p_controller": "vfh", "p_seed": 0,
           "status": "ok", result_column("success"): 1, "path_length_m": 33.0,
           "shortest_m": 22.0, "collisions": 0, "sim_time_s": 50.0, "score": None}
    conn = sqlite3.connect(":memory:")
    cols = list(row)
    conn.execute(f"CREATE TABLE runs ({', '.join(cols)})")
    conn.execute(f"INSERT INTO runs VALUES ({', '.join('?' for _ in cols)})", list(row.values()))
    (out,) = rank.rank_rows(conn, ["k"])
    assert out["suite"] == "stage" and out["path_ratio"] == pytest.approx(1.5)
