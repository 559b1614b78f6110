"""DynaBARN's worlds, generated from a seed; BARN's with movers."""

from __future__ import annotations

import numpy as np
import pytest

from robosim.benchmarks import dynabarn as db
from robosim.errors import UsageError
from robosim.world.loading import world_from_dict
from robosim.world.movers import world_motions


@pytest.mark.parametrize("index", range(6))
def test_worlds_are_as_the_generator_makes_them(index):
    d = db.dynabarn_world_dict(3, index, "same")
    w = world_from_dict(d)
    assert db.MIN_MOVERS <= len(w.movers) <= db.MAX_MOVERS
    lo, hi = db.SHIFT_M - db.HALF_M, db.SHIFT_M + db.HALF_M
    for m, mo in zip(w.movers, world_motions(w), strict=True):
        assert m.radius == db.RADIUS_M and m.polynomial is not None
        assert (mo.points >= lo - 1e-6).all() and (mo.points <= hi + 1e-6).all()
        # From the square's edge to its edge.
        for p in (mo.points[0], mo.points[db.WAYPOINTS - 1]):
            assert min(abs(p - lo).min(), abs(p - hi).min()) < 1e-6
        assert all(0.8 * db.TOP_SPEED_MPS - 1e-9 <= v <= 1.2 * db.TOP_SPEED_MPS + 1e-9
                   for v in m.speed)
    (sx, sy), (gx, gy) = w.start_pose[:2], w.goal_xy
    assert np.hypot(gx - sx, gy - sy) == pytest.approx(20.0)


def test_same_seed_same_worlds_tiers_share_curves_and_differ_in_speed():
    a = db.dynabarn_world_dict(0, 4, "slower")
    assert a == db.dynabarn_world_dict(0, 4, "slower")
    b = db.dynabarn_world_dict(0, 4, "faster")
    assert [m["polynomial"] for m in a["movers"]] == [m["polynomial"] for m in b["movers"]]
    assert max(max(m["speed"]) for m in a["movers"]) < min(min(m["speed"]) for m in b["movers"])
    assert a != db.dynabarn_world_dict(1, 4, "slower")


def test_score_is_barn_with_t_opt_20_m_at_top_speed():
    row = {"success": True, "sim_time_s": 100.0}
    db.score_row(row)
    assert row["score"] == pytest.approx(40.0 / 100.0)
    row = {"success": True, "sim_time_s": 50.0}
    db.score_row(row)
    assert row["score"] == pytest.approx(0.5)  # clipped at 2 t_opt


def test_tiers_are_checked():
    assert db.parse_tiers("all") == ["slower", "same", "faster"]
    with pytest.raises(UsageError, match="not a tier"):
        db.parse_tiers("fast")


def test_barn_movers_cross_the_field_clear_of_start_and_goal():
    ms = db.barn_movers(7, 3)
    assert len(ms) == 3 and ms == db.barn_movers(7, 3)
    for m in ms:
        ys = [p[1] for p in m["path"]]
        assert all(db.BARN_MOVER_Y_M[0] <= y <= db.BARN_MOVER_Y_M[1] for y in ys)


def test_bench_dynabarn_runs_on_the_sweep_engine_and_resumes_from_its_store(tmp_path):
    import json

    from tests._cli import robosim

    db = str(tmp_path / "d.sqlite")
    args = ("bench", "dynabarn", "--worlds", "1", "--tier", "faster", "--controller",
            "reactive", "--store", db, "--json")
    p = robosim(*args)
    assert p.returncode == 0, p.stderr
    rows = json.loads(p.stdout)
    run, total = rows[0], rows[-1]
    assert (run["tier"], run["world_index"], run["seed"]) == ("faster", 0, 0)
    assert {"wall_collisions", "mover_collisions", "score", "mean_speed_mps"} <= set(run)
    assert run["movers"] == len(db_world_movers())
    assert total["summary"] and total["runs"] == 1 and total["t_opt_s"] == 40.0
    again = robosim(*args)
    assert again.returncode == 0 and "were in" in again.stderr
    assert json.loads(again.stdout)[0]["outcome"] == run["outcome"]


def db_world_movers():
    return db.dynabarn_world_dict(0, 0, "faster")["movers"]


def test_bench_dynabarn_bad_tier_and_barn_movers_count():
    from tests._cli import robosim

    p = robosim("bench", "dynabarn", "--tier", "fast")
    assert p.returncode == 2 and "invalid choice: 'fast'" in p.stderr
    p = robosim("bench", "barn", "x.npz", "--movers", "-1")
    assert p.returncode == 2 and "a number of movers >= 0" in p.stderr


def test_bench_barn_with_movers_puts_them_in_every_world(shared_datasets):
    import json
    from pathlib import Path

    from robosim.experiments.sources import barn_worlds

    npz = str(shared_datasets / "barn" / "barn_dev_250.npz")
    plain = barn_worlds(npz, "1,3", base=Path("."))
    moved = barn_worlds(npz, "1,3", base=Path("."), movers=3)
    assert [len(b.world["movers"]) for b in plain] == [0, 0]
    assert [len(b.world["movers"]) for b in moved] == [3, 3]
    assert json.loads(json.dumps(moved[0].world["movers"])) == db.barn_movers(1, 3)
    assert dict(moved[0].params)["barn.movers"] == 3 and "barn.movers" not in dict(plain[0].params)


def test_bench_rule_is_swept_as_the_rule_and_grouped_by_report(tmp_path):
    import json

    from tests._cli import robosim

    db = str(tmp_path / "r.sqlite")
    base = ("bench", "dynabarn", "--worlds", "1", "--tier", "faster", "--controller",
            "reactive", "--set", "limits.max_time=2", "--store", db, "--json")
    p = robosim(*base, "--rule", "pcr5")
    assert p.returncode == 0, p.stderr
    rows = json.loads(p.stdout)
    assert rows[0]["rule"] == "pcr5" and rows[-1]["rule"] == "pcr5"
    p = robosim(*base, "--set", "grid.rule=yager")  # an alias, named by its canonical name
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)[0]["rule"] == "dsmh"
    p = robosim("report", db, "--group-by", "rule", "--json")
    assert p.returncode == 0, p.stderr
    assert sorted(g["rule"] for g in json.loads(p.stdout)["groups"]) == ["dsmh", "pcr5"]


def test_bench_rule_refused_when_unknown_or_given_twice():
    from tests._cli import robosim

    p = robosim("bench", "dynabarn", "--rule", "pcr6")
    assert p.returncode == 2 and "--rule" in p.stderr and "Traceback" not in p.stderr
    p = robosim("bench", "dynabarn", "--set", "grid.rule=pcr6")
    assert p.returncode == 2 and "grid.rule=pcr6" in p.stderr and "Traceback" not in p.stderr
    p = robosim("bench", "dynabarn", "--rule", "pcr5", "--set", "grid.rule=dempster")
    assert p.returncode == 2 and "two rules" in p.stderr
