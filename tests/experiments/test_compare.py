"""Saving what a run knows, replaying it, ``robosim compare`` and ``--set``: a replayed trace
reproduces the run's masses bit for bit; compare is deterministic under seeds and the same with 1
and 2 workers; bad ``--set`` keys and values exit 2 with one message."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from robosim.experiments.spec import parse_seeds
from robosim.experiments.stats import mean_ci, t_quantile
from robosim.sim.simulation import run
from robosim.sim.trace import Trace, TraceRecorder, replay_grid, resense
from robosim.world import world_from_dict
from robosim.world.overrides import load_world_with_sets, parse_set
from tests._cli import robosim

# A 6 x 5 m room with a wall and a closed 1.6 m box: small, so that a run takes well under a
# second; the box holds 4 cells (0.4 m) no sensor can reach.
SMALL = """\
name: "small room with a wall and a closed box"
arena: {width: 6.0, height: 5.0}
start: {x: 1.0, y: 1.0, heading: 0}
walls:
  - points: [[2.2, 1.8], [2.2, 5.0]]
  - points: [[3.2, 0.8], [4.8, 0.8], [4.8, 2.4], [3.2, 2.4]]
    closed: true
grid: {cell_size: 0.4}
limits: {max_time: 40}
"""


@pytest.fixture
def small(tmp_path):
    p = tmp_path / "small.yaml"
    p.write_text(SMALL)
    return p


def main(*args: str, capsys) -> tuple[int, str, str]:
    """``robosim ARGS`` in this process (tests._cli.robosim): status, stdout, stderr."""
    p = robosim(*[str(a) for a in args])
    return p.returncode, p.stdout, p.stderr


def _recorded(world):
    rec = TraceRecorder()
    result = run(world, on_step=rec)
    return result, rec


@pytest.mark.parametrize("rule", ["dsmh", "dempster", "pcr5", "logodds"])
def test_a_replayed_trace_reproduces_the_masses_bit_for_bit(small, tmp_path, rule):
    world = load_world_with_sets(small, [("grid.rule", rule), ("sonar.dropout", 0.05)])
    result, rec = _recorded(world)
    final = rec.sim.grid.copy_masses()
    trace = rec.trace()
    assert len(trace) == result.steps + (result.outcome in ("stuck",))  # one reading a step
    assert np.isinf(trace.ranges_m).any()  # some readings with no echo are in it
    path = tmp_path / "t.npz"
    trace.save(path)
    loaded = Trace.load(path)
    assert loaded.outcome == result.outcome and loaded.steps == result.steps
    replayed = replay_grid(loaded)
    assert replayed.copy_masses().tobytes() == final.tobytes()
    assert np.array_equal(replayed.decisions(), rec.sim.grid.decisions())
    # Read again along the recorded poses with the run's own seed: the recorded readings.
    poses, ranges = resense(loaded, loaded.to_world())
    assert poses.tobytes() == trace.sonar_poses.tobytes()
    assert ranges.tobytes() == trace.ranges_m.tobytes()
    # The commands are the controller's, one per reading that was followed by a step.
    assert np.all(np.isfinite(trace.commands[: result.steps]))


def test_run_saves_grid_trace_and_metrics(small, tmp_path, capsys):
    g, t = tmp_path / "grid.npz", tmp_path / "trace.npz"
    code, out, err = main("run", small, "--json", "--metrics", "--save-grid", g,
                          "--save-trace", t, capsys=capsys)
    assert code == 0, err
    # Each file written named on stderr once, after it is complete (stdout stays JSON).
    assert [ln for ln in err.splitlines() if ln.startswith("wrote ")] == [f"wrote {g}",
                                                                          f"wrote {t}"]
    summary = json.loads(out)
    for key in ("coverage", "accuracy", "false_free_rate", "unobservable_decided_empty",
                "false_obstacle_rate", "brier", "log_loss", "mean_conflict", "mean_unknown"):
        assert key in summary, key
    assert summary["n_unobservable"] == 4
    assert 0.0 <= summary["false_free_rate"] <= 1.0 and summary["mean_conflict"] > 0
    with np.load(g) as z:
        masses, dec, truth = z["masses"], z["decisions"], z["truth"]
        assert masses.shape == (13, 15, 3) and dec.shape == truth.shape == (13, 15)
        assert float(z["x_min_m"]) == 0.0 and float(z["y_min_m"]) == 0.0
        assert float(z["cell_size_m"]) == 0.4
    from robosim.evidence.base import decide
    from robosim.evidence.metrics import map_metrics
    from robosim.world.truth import world_truth

    assert np.array_equal(dec, decide(masses))
    assert np.array_equal(truth, world_truth(load_world_with_sets(small)))
    assert map_metrics(masses, truth)["false_free_rate"] == pytest.approx(
        summary["false_free_rate"])
    assert replay_grid(Trace.load(t)).copy_masses().tobytes() == masses.tobytes()
    # The text summary carries the same block.
    code, out, _ = main("run", small, "--metrics", capsys=capsys)
    assert code == 0 and "false_free_rate" in out and "map            against" in out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["grid.npz", "small.yaml",
                                                          "trace.npz"]  # no temporary files


def test_a_run_not_asking_for_maps_is_the_plain_run(small, capsys):
    plain = run(load_world_with_sets(small))
    code, out, _ = main("run", small, "--json", "--metrics", capsys=capsys)
    s = json.loads(out)
    assert (s["steps"], s["path_length_m"], s["outcome"]) == (
        plain.steps, round(plain.path_length_m, 3), plain.outcome)


@pytest.mark.parametrize("option", ["--save-grid", "--save-trace"])
def test_output_paths_are_checked_before_the_run(small, tmp_path, capsys, option):
    cases = [(tmp_path / "nowhere" / "x.npz", "does not exist"),
             (tmp_path, "is a folder"), ("/dev/null", "not a regular file")]
    for path, message in cases:
        code, out, err = main("run", small, option, path, capsys=capsys)
        assert code == 2 and message in err and out == "", (path, err)
        assert "wrote" not in err  # nothing written, nothing said
        assert err.count("\n") == 1


@pytest.mark.parametrize("setting, message", [
    ("sonar.dropoutx=0.05",
     "--set sonar.dropoutx=0.05: sonar.dropoutx: unknown key; did you mean 'dropout'?"),
    ("grid.cell_size=-1", "--set grid.cell_size=-1: grid.cell_size: should be greater than 0"),
    ("grid.rule=bayes", "--set grid.rule=bayes: grid.rule: unknown fusion rule 'bayes'"),
    ("sonar.dropout=lots", "sonar.dropout: should be a valid number, got 'lots' (str)"),
    ("grid.no_echo=maybe", "grid.no_echo: should be 'paper', 'discount' or 'ignore'"),
    ("arena.width.x=1", "--set arena.width.x=1: arena.width: not a mapping"),
    ("seed.x=1", "--set seed.x=1: seed: should be a valid integer"),
    ("walls[7].thickness=1", "walls[7]: no such item: the list has 2"),
    ("sonar.dropout", "expected KEY=VALUE"),
    ("sonar..dropout=1", "malformed key"),
    ("=1", "--set: empty key: expected names joined by dots"),
    ("arena.width=[1", "is not valid YAML"),
])
def test_bad_set_exits_2_with_one_message(small, capsys, setting, message):
    for command in (["run", small], ["compare", small, "--seeds", "0"]):
        code, out, err = main(*command, "--set", setting, capsys=capsys)
        assert code == 2, err
        assert message in err and out == ""
        assert "Traceback" not in err


def test_bad_set_as_a_user_sees_it(small):
    p = robosim("run", str(small), "--set", "sonar.dropoutx=0.05")
    assert p.returncode == 2 and p.stdout == ""
    assert p.stderr.strip().splitlines() == [
        "robosim: error: --set sonar.dropoutx=0.05: sonar.dropoutx: unknown key; did you mean "
        "'dropout'?"]


def test_set_overrides_any_key_and_creates_missing_sections(small, capsys):
    w = load_world_with_sets(small, [parse_set("sonar.dropout=0.05"),
                                     parse_set("walls[0].thickness=0.2"),
                                     parse_set("grid.no_echo=discount"),
                                     parse_set("grid.no_echo_discount=0.25")])
    assert w.sonar.dropout == 0.05 and w.walls[0].thickness == 0.2
    assert w.grid.no_echo == "discount" and w.grid.no_echo_discount == 0.25
    code, out, err = main("run", small, "--json", "--set", "grid.cell_size=0.2", capsys=capsys)
    assert code == 0, err and json.loads(out)["cell_size_m"] == 0.2
    # The named options win over --set.
    code, out, _ = main("run", small, "--json", "--set", "seed=3", "--seed", "5", capsys=capsys)
    assert json.loads(out)["seed"] == 5


def _strip_timing(report: dict) -> dict:
    for r in report["runs"]:
        r["summary"].pop("runtime_ms")
    return report


def test_compare_is_deterministic_and_the_same_with_1_and_2_workers(small, capsys):
    args = ["compare", small, "--rules", "dsmh,dempster", "--seeds", "0-1", "--json",
            "--every", "20"]
    reports = []
    for workers in ("1", "1", "2"):
        code, out, err = main(*args, "--workers", workers, capsys=capsys)
        assert code == 0, err
        reports.append(_strip_timing(json.loads(out)))
    assert reports[0] == reports[1] == reports[2]
    rep = reports[0]
    assert [(r["rule"], r["seed"]) for r in rep["runs"]] == [
        ("dsmh", 0), ("dsmh", 1), ("dempster", 0), ("dempster", 1)]
    g = rep["groups"][0]
    assert g["rule"] == "dsmh" and g["n_runs"] == 2
    assert set(g["false_free_rate"]) == {"mean", "ci95_lo", "ci95_hi", "n"}
    # The seeds give different runs (else the intervals would say nothing).
    assert rep["runs"][0]["final"] != rep["runs"][1]["final"]
    s = rep["runs"][0]["series"]
    assert s["step"][:3] == [0, 20, 40] and len(s["coverage"]) == len(s["step"])


def test_compare_replay_drives_every_rule_along_the_same_route(small, tmp_path, capsys):
    t, g = tmp_path / "t.npz", tmp_path / "g.npz"
    code, _, err = main("run", small, "--save-trace", t, "--save-grid", g, "--seed", "4",
                        capsys=capsys)
    assert code == 0, err
    code, out, err = main("compare", small, "--replay", t, "--rules", "dsmh,pcr5,logodds",
                          "--seeds", "4,5", "--json", capsys=capsys)
    assert code == 0, err
    rep = json.loads(out)
    trace = Trace.load(t)
    for r in rep["runs"]:
        assert r["summary"]["replayed"] and r["summary"]["steps"] == trace.steps
        assert r["summary"]["path_length_m"] == round(trace.path_length_m, 3)
    finals = {(r["rule"], r["seed"]): r["final"] for r in rep["runs"]}
    assert finals[("dsmh", 4)] != finals[("pcr5", 4)]  # same readings, other fusion
    # The recorded seed and rule: the recorded map.
    from robosim.evidence.metrics import map_metrics

    with np.load(g) as z:
        want = map_metrics(z["masses"], z["truth"])
    got = finals[("dsmh", 4)]
    for k in ("coverage", "false_free_rate", "brier", "log_loss", "mean_unknown"):
        assert got[k] == pytest.approx(want[k], abs=1e-15), k
    # A trace is one world's: another world is refused.
    other = tmp_path / "other.yaml"
    other.write_text(SMALL.replace("[2.2, 1.8]", "[2.2, 2.0]"))
    code, _, err = main("compare", other, "--replay", t, "--seeds", "0", capsys=capsys)
    assert code == 2 and "other walls" in err


def test_compare_tables_csv_and_plots(small, tmp_path, capsys):
    code, out, err = main("compare", small, "--rules", "dsmh,pcr5", "--seeds", "0-2",
                          "--every", "50", capsys=capsys)
    assert code == 0, err
    assert "false free" in out and "95% confidence interval" in out and "Student's t" in out
    # The navigation table and the map's (in blocks of columns): each rule on every one.
    assert out.count("dsmh ") == out.count("pcr5 ") == out.count("  rule ") >= 2
    assert max(len(line) for line in out.splitlines()) <= 100  # the world's long tmp path too
    code, out, _ = main("compare", small, "--rules", "dsmh", "--seeds", "0", "--csv",
                        "--plot", tmp_path / "figs", capsys=capsys)
    lines = out.splitlines()
    assert lines[0].startswith("world,world_name,rule,n_runs,success_mean,success_ci95_lo")
    assert "false_free_rate_mean" in lines[0] and len(lines) == 2
    assert sorted(p.name for p in (tmp_path / "figs").iterdir()) == [
        "small_maps.png", "small_metrics.png"]


def test_seeds_and_intervals(small, capsys):
    # --seeds reads seed ranges as a sweep spec does, each seed once.
    assert parse_seeds("0-3", unique=True) == [0, 1, 2, 3]
    assert parse_seeds("5,1-2,5", unique=True) == [5, 1, 2]
    for bad in ("", "a", "3-1", "-1"):
        with pytest.raises(ValueError):
            parse_seeds(bad, unique=True)
    code, out, err = main("compare", small, "--seeds", "3-1", capsys=capsys)
    assert code == 2 and out == ""
    assert "argument --seeds: '3-1': expected seeds >= 0 and a range running upward" in err
    # Student's t quantiles (tables): df 1, 4, 9, 29.
    for df, q in ((1, 12.7062), (4, 2.7764), (9, 2.2622), (29, 2.0452)):
        assert t_quantile(0.975, df) == pytest.approx(q, abs=1e-4)
    # 1, 2, 3, 4: mean 2.5, s = sqrt(5/3), half-width t(0.975, 3) s / sqrt(4) = 3.18245 s / 2.
    s = mean_ci([1.0, 2.0, 3.0, 4.0])
    assert s["mean"] == 2.5 and s["n"] == 4
    assert s["hi"] - s["mean"] == pytest.approx(3.18245 * math.sqrt(5.0 / 3.0) / 2.0, abs=1e-4)
    assert s["mean"] - s["lo"] == pytest.approx(s["hi"] - s["mean"])
    one = mean_ci([0.3, float("nan")])
    assert one["mean"] == 0.3 and math.isnan(one["lo"]) and one["n"] == 1


def test_runaway_seed_ranges_are_refused_at_once(small, capsys, monkeypatch):
    # Counted from the range's ends before it is expanded: 10**8 seeds, never built.
    code, out, err = main("compare", small, "--seeds", "0-99999999", capsys=capsys)
    assert code == 2 and out == ""
    assert ("argument --seeds: '0-99999999': a range of 1e+08 seeds; the limit is 1,000,000, "
            "raise it with ROBOSIM_MAX_JOBS=N") in err
    # A million seeds pass the range's bound; with four rules they are four million jobs.
    code, out, err = main("compare", small, "--seeds", "0-999999", capsys=capsys)
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert "1 world(s) x 4 rule(s) x 1000000 seed(s): 4e+06 jobs; the limit is 1,000,000" in err
    monkeypatch.setenv("ROBOSIM_MAX_JOBS", "3")
    with pytest.raises(ValueError, match="'0,1-3': 4 seeds; the limit is 3"):
        parse_seeds("0,1-3", unique=True)
    assert parse_seeds("0-2", unique=True) == [0, 1, 2]


def test_world_dict_round_trip_keeps_the_run(small):
    # A compare job carries its world as a dict: the run it gives is the file's.
    w = load_world_with_sets(small)
    again = world_from_dict(w.model_dump(mode="json", exclude_none=True))
    a, b = run(w), run(again)
    assert (a.steps, a.path_length_m, a.outcome) == (b.steps, b.path_length_m, b.outcome)
