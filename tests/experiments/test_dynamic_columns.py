"""The changing world's metrics as columns of ``compare`` and of ``sweep``/``report``: present
for a world with movers (the walls' static metrics, the ghost and moving rates), absent for a
world without (whose tables stay as they are)."""

from __future__ import annotations

import json

import pytest

from robosim.evidence.metrics import DYNAMIC_METRIC_NAMES
from tests._cli import robosim as _robosim


def robosim(*args):
    """``robosim ARGS`` in this process, paths as text."""
    return _robosim(*map(str, args))

MOVERS = """\
name: movers
arena: {width: 6, height: 5}
start: {x: 1, y: 2.5}
goal: {x: 5, y: 2.5}
controller: {type: planner}
grid: {conflict_kinds: true}
limits: {max_time: 6}
movers:
  - radius: 0.3
    path: [[3.0, 0.8], [3.0, 4.2]]
    speed: 0.4
"""


@pytest.fixture
def movers(tmp_path):
    p = tmp_path / "movers.yaml"
    p.write_text(MOVERS)
    return p


@pytest.fixture
def still(tmp_path):
    p = tmp_path / "still.yaml"
    p.write_text(MOVERS.split("movers:\n")[0].replace("name: movers", "name: still"))
    return p


def test_compare_gives_the_changing_worlds_columns_among_movers_only(movers, still):
    done = robosim("compare", movers, still, "--rules", "dsmh", "--seeds", "0-1", "--json")
    assert done.returncode == 0, done.stderr
    groups = {g["world_name"]: g for g in json.loads(done.stdout)["groups"]}
    for name in DYNAMIC_METRIC_NAMES:
        assert name not in groups["still"]
    # Among movers: every rate present, each a mean over both seeds (moving_precision needs
    # a moving label and may lack one; the others have a denominator here).
    for name in ("ghost_rate", "mover_recall", "moving_recall"):
        stat = groups["movers"][name]
        assert stat["n"] == 2 and 0.0 <= stat["mean"] <= 1.0
    csv = robosim("compare", movers, "--rules", "dsmh", "--seeds", "0", "--csv")
    assert "ghost_rate_mean" in csv.stdout.splitlines()[0]
    text = robosim("compare", movers, "--rules", "dsmh", "--seeds", "0")
    assert "moving rec" in text.stdout
    assert "ghost" not in robosim("compare", still, "--rules", "dsmh", "--seeds", "0").stdout


def test_sweep_rows_and_report_give_them_too(movers, still, tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text(f"worlds: [{movers}, {still}]\nrules: [dsmh]\nseeds: [0]\n")
    db = tmp_path / "r.db"
    done = robosim("sweep", spec, "--store", db)
    assert done.returncode == 0, done.stderr
    out = json.loads(robosim("report", db, "--json").stdout)
    assert {"ghost_rate", "mover_recall", "moving_recall", "mover_collisions"} <= set(
        out["measures"])
    by_world = {g["world"]: g for g in out["groups"]}
    assert 0.0 <= by_world["movers"]["ghost_rate_mean"] <= 1.0
    assert by_world["still"]["ghost_rate_mean"] is None
    # A store of static worlds alone reports what it did without movers.
    spec.write_text(f"worlds: [{still}]\nrules: [dsmh]\nseeds: [0]\n")
    db2 = tmp_path / "s.db"
    assert robosim("sweep", spec, "--store", db2).returncode == 0
    measures = json.loads(robosim("report", db2, "--json").stdout)["measures"]
    assert not set(measures) & {"ghost_rate", "mover_collisions", "wall_collisions"}
