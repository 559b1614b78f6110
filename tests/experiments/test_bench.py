"""The benchmark commands on the shared datasets (skipped where ../shared is absent)."""

from __future__ import annotations

import json
import math

import pytest

from tests._cli import robosim


def strip_times(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in ("runtime_ms", "mean_runtime_ms")}
            for r in rows]


@pytest.mark.slow
def test_barn_workers_give_the_same_results_as_one(shared_datasets):
    npz = str(shared_datasets / "barn" / "barn_dev_250.npz")
    one = robosim("bench", "barn", npz, "--worlds", "1,3", "--runs", "2", "--json")
    two = robosim("bench", "barn", npz, "--worlds", "1,3", "--runs", "2", "--json",
                  "--workers", "2")
    assert one.returncode == 0, one.stderr
    assert two.returncode == 0, two.stderr
    a, b = json.loads(one.stdout), json.loads(two.stdout)
    assert strip_times(a) == strip_times(b)
    runs, summary = a[:-1], a[-1]
    assert [(r["world_id"], r["seed"]) for r in runs] == [(1, 0), (1, 1), (3, 0), (3, 1)]
    for r in runs:
        assert {"world_id", "seed", "success", "outcome", "time_s", "score"} <= set(r)
        assert 0.0 <= r["score"] <= 0.5
    assert summary["summary"] and summary["runs"] == 4 and summary["top_speed_mps"] == 0.5


def test_barn_short_run_is_deterministic_under_a_seed(shared_datasets):
    from robosim import sim
    from robosim.benchmarks.barn import barn_world_dict, load_barn
    from robosim.world import world_from_dict

    barn = load_barn(shared_datasets / "barn" / "barn_dev_250.npz")
    wd = barn_world_dict(barn, 5)
    wd["seed"] = 4
    wd["sonar"] = {"noise_std": 0.03}
    wd["limits"]["max_time"] = 8.0
    a, b = sim.run(world_from_dict(wd)), sim.run(world_from_dict(wd))
    assert a.steps == 80
    assert a.trace.tobytes() == b.trace.tobytes()
    wd["seed"] = 5
    c = sim.run(world_from_dict(wd))
    assert c.trace.tobytes() != a.trace.tobytes()  # the noise differs


def test_barn_bad_arguments(shared_datasets, tmp_path):
    npz = str(shared_datasets / "barn" / "barn_dev_250.npz")
    p = robosim("bench", "barn", npz, "--worlds", "6")
    assert p.returncode == 2 and "BARN world 6 is not in the file" in p.stderr
    p = robosim("bench", "barn", str(tmp_path / "none.npz"))
    assert p.returncode == 2 and "Traceback" not in p.stderr


@pytest.mark.slow
def test_movingai_command(shared_datasets):
    root = shared_datasets / "movingai"
    p = robosim("bench", "movingai", str(root / "maps" / "empty-32-32.map"),
                str(root / "scen" / "empty-32-32-random-1.scen"), "--limit", "2", "--json")
    assert p.returncode == 0, p.stderr
    rows = json.loads(p.stdout)
    assert len(rows) == 3 and rows[-1]["summary"] and rows[-1]["problems"] == 2
    for r in rows[:2]:
        assert {"success", "outcome", "path_length_m", "optimal_m"} <= set(r)
        assert r["success"], r  # an empty map: the goal in plain sight
        assert r["path_length_m"] < 1.5 * r["optimal_m"] + 1.0
        # Nothing to explore: the idealised explorer drives the optimum.
        assert r["explorer_m"] == pytest.approx(r["optimal_m"], abs=1e-3)
    assert rows[-1]["mean_explorer_ratio"] == pytest.approx(1.0, abs=1e-3)


def test_movingai_bad_files(shared_datasets, tmp_path):
    root = shared_datasets / "movingai"
    bad = tmp_path / "bad.map"
    bad.write_text("type octile\nheight 2\nwidth 3\nmap\n...\n..\n")
    p = robosim("bench", "movingai", str(bad), str(root / "scen" / "empty-32-32-random-1.scen"))
    assert p.returncode == 2 and "bad.map" in p.stderr and "Traceback" not in p.stderr


@pytest.mark.parametrize("controller, expected", [("reactive", False), ("planner", True)])
def test_deep_trap_solved_by_planner_not_reactive(controller, expected):
    from robosim import sim
    from robosim.world import load_world
    from tests.conftest import PAPER

    world = load_world(PAPER / "10_deep_u_trap.yaml").with_overrides(controller=controller)
    r = sim.run(world)
    assert r.success == expected and not r.collisions


#: Two rooms side by side, joined only by a 1 m corridor along the map's bottom border, entered
#: and left through 1 m gaps: the passages of the deep mazes' borders, small.
BORDER_PASSAGE = ["############",
                  "#....##....#",
                  "#....##....#",
                  "#....##....#",
                  "#....##....#",
                  "#....##....#",
                  "#.########.#",
                  "#..........#",
                  "############"]


@pytest.mark.parametrize("controller, expected", [("reactive", False), ("planner", True)])
def test_a_one_metre_border_passage_is_found_and_driven(tmp_path, controller, expected):
    from robosim import sim
    from robosim.benchmarks.movingai import problem_world
    from robosim.world import world_from_dict
    from robosim.world.maps import MovingAIProblem

    path = tmp_path / "rooms.map"
    rows = "\n".join(BORDER_PASSAGE).replace("#", "@")
    path.write_text(f"type octile\nheight 9\nwidth 12\nmap\n{rows}\n")
    # Row 3, col 2 to row 3, col 9: a diagonal step, down, along, up, a diagonal, one step.
    prob = MovingAIProblem(0, "rooms.map", 12, 9, 2, 3, 9, 3, 15.0 + 2.0 * math.sqrt(2.0))
    world = world_from_dict(problem_world(path, prob, 0, height=9, width=12, cell_size_m=1.0,
                                          controller=controller, seed=0), source="rooms")
    r = sim.run(world)
    assert r.success == expected and not r.collisions, r.reason
