"""``--set KEY=VALUE`` on the benchmarks and the sweep: one value on every world, validated
before anything runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from robosim.errors import SpecError
from robosim.experiments.bench import _sweep_of
from robosim.experiments.sources import movingai_worlds
from robosim.experiments.spec import load_sweep, with_fixed_sets
from tests._cli import robosim


def maze(shared_datasets: Path):
    root = shared_datasets / "movingai"
    return movingai_worlds(str(root / "maps" / "maze-32-32-4.map"),
                           str(root / "scen" / "maze-32-32-4-deep.scen"), 3, base=Path("."))


def test_a_set_reaches_every_world_of_a_benchmark(shared_datasets):
    worlds = maze(shared_datasets)
    sets = [("sonar.dropout", 0.05), ("localization", "odometry"),
            ("odometry.error", [0.03, 0.03, 0.05])]
    sweep = _sweep_of(worlds, controller="planner", seeds=[0], what="bench", sets=sets)
    plain = _sweep_of(worlds, controller="planner", seeds=[0], what="bench")
    assert len(sweep.jobs) == len(plain.jobs) == 3
    for job, base in zip(sweep.jobs, plain.jobs, strict=True):
        w = job.world_dict()
        assert w["sonar"]["dropout"] == 0.05
        assert w["localization"] == "odometry"
        assert list(w["odometry"]["error"]) == [0.03, 0.03, 0.05]
        assert job.params["sonar.dropout"] == 0.05  # a column of the store, like a swept key
        assert job.key != base.key  # a store keeps the two runs apart
        assert "sonar" not in base.world_dict() or base.world_dict()["sonar"].get(
            "dropout", 0.0) == 0.0


def test_a_bad_set_is_refused_naming_the_key_and_the_world(shared_datasets):
    worlds = maze(shared_datasets)
    with pytest.raises(SpecError, match=r"set\.sonar\.dropout.*1\.5"):
        _sweep_of(worlds, controller="planner", seeds=[0], what="bench",
                  sets=[("sonar.dropout", 1.5)])


def test_the_sweep_takes_set_and_refuses_a_key_it_sweeps(tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("worlds: [paper/01]\nseeds: [0, 1]\nset: {sonar.dropout: [0.0, 0.1]}\n")
    sw = load_sweep(spec, sets=[("sonar.noise_std", 0.05)])
    assert len(sw.jobs) == 4
    assert all(j.world_dict()["sonar"]["noise_std"] == 0.05 for j in sw.jobs)
    with pytest.raises(SpecError, match="sweeps it"):
        load_sweep(spec, sets=[("sonar.dropout", 0.2)])
    assert with_fixed_sets({"seeds": [0]}, [("a.b", 1), ("a.b", 2)], source="x") == {
        "seeds": [0], "set": {"a.b": [2]}}


def test_bench_movingai_set_on_the_command_line(shared_datasets, tmp_path):
    root = shared_datasets / "movingai"
    args = ("bench", "movingai", str(root / "maps" / "maze-32-32-4.map"),
            str(root / "scen" / "maze-32-32-4-deep.scen"), "--limit", "1")
    p = robosim(*args, "--set", "sonar.dropout=2")
    assert p.returncode == 2 and "sonar.dropout" in p.stderr and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
    p = robosim(*args, "--set", "localization=gps")
    assert p.returncode == 2 and "localization" in p.stderr and "Traceback" not in p.stderr
    spec = tmp_path / "s.yaml"
    spec.write_text("worlds: [paper/01]\nseeds: [0]\n")
    p = robosim("sweep", str(spec), "--store", str(tmp_path / "db.sqlite"), "--set",
                "sonar.rays=0")
    assert p.returncode == 2 and "sonar.rays" in p.stderr and "Traceback" not in p.stderr
