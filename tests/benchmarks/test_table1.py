"""The paper's eleven scenes (Table 1): each runs headless to the outcome the paper records."""

from __future__ import annotations

import pytest

from robosim import sim
from robosim.benchmarks.table1 import PAPER_TABLE1, scene_files
from robosim.world import load_world
from tests.conftest import PAPER

SCENES = scene_files(PAPER)


@pytest.mark.parametrize("n", sorted(SCENES))
def test_reactive_reproduces_the_paper(n):
    world = load_world(SCENES[n]).with_overrides(controller="reactive")
    r = sim.run(world)
    paper_success = PAPER_TABLE1[n][0] is not None
    assert r.success == paper_success, (n, r.outcome, r.reason)
    if r.success:
        assert not r.collisions and r.min_clearance_m > 0  # never touches a wall
    else:
        assert r.outcome in ("timeout", "stuck") and not r.collisions


def test_same_seed_same_summary():
    world = load_world(SCENES[7])
    a, b = sim.run(world).summary(), sim.run(world).summary()
    a.pop("runtime_ms"), b.pop("runtime_ms")
    assert a == b


def test_scene_files_say_what_they_depict():
    for path in SCENES.values():
        text = path.read_text()
        assert text.startswith("# Paper, Table 1, scenario"), path
        w = load_world(path)
        assert (w.arena.width, w.arena.height) == (16.0, 12.0)
        assert w.start.heading == 0 and w.goal is None  # the default goal: upper right
