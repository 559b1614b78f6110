"""``robosim view``: the live window, driven through SDL's dummy video driver with posted events."""

from __future__ import annotations

import os

import pytest

from tests._cli import robosim
from tests.conftest import PAPER


@pytest.fixture
def viewer(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    from robosim.sim.simulation import Simulation
    from robosim.viz.live import Viewer
    from robosim.world.overrides import load_world_with_sets

    world = load_world_with_sets(PAPER / "07_right_angle_and_z_wall.yaml",
                                 [("limits.max_time", 20.0)])
    return Viewer(Simulation(world), width_px=500)


def _key(pg, key, uni=""):
    pg.event.post(pg.event.Event(pg.KEYDOWN, key=key, mod=0, unicode=uni, scancode=0))


def test_keys_pause_step_speed_layer_and_click(viewer):
    pg = viewer.pg
    seen = {}

    def script(v, i):
        if i == 3:
            _key(pg, pg.K_SPACE, " ")  # pause
        elif i == 4:
            seen["paused_at"] = v.sim.step
            _key(pg, pg.K_RIGHT)  # one step
        elif i == 5:
            seen["after_step"] = v.sim.step
            _key(pg, pg.K_PLUS, "+")
            _key(pg, pg.K_b, "b")
        elif i == 6:
            seen["speed"], seen["layer"] = v.speed, v.layer
            g = v.sim.grid
            x, y = g.cell_center(2, 3)
            cx, cy = v.renderer.world_to_px(float(x), float(y))
            pg.event.post(pg.event.Event(pg.MOUSEBUTTONDOWN, pos=(int(cx), int(cy)), button=1))
        elif i == 8:
            seen["status"] = v.status
            _key(pg, pg.K_q, "q")

    viewer.loop(max_frames=50, on_frame=script)
    assert seen["after_step"] == seen["paused_at"] + 1
    assert seen["speed"] == 2 and seen["layer"] == "betp"
    assert viewer.selected == (2, 3)
    me, mo, mu = viewer.sim.grid.masses[2, 3]
    assert f"m_E {me:.4f}  m_O {mo:.4f}  m_U {mu:.4f}" in seen["status"]
    assert not viewer.running


def test_without_a_display_one_line_and_status_2():
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER")}
    r = robosim("view", "paper/07", env=env)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and "no display" in r.stderr


@pytest.mark.parametrize("width", ["5", "119", "4097"])
def test_a_width_out_of_range_is_one_line_and_status_2(monkeypatch, capsys, width):
    """As for `run`: the window's width within the renderer's range, said before anything runs
    (was an internal error, status 70; found by tests/cli/test_fuzz.py)."""
    from robosim import cli

    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    status = cli.main(["view", str(PAPER / "07_right_angle_and_z_wall.yaml"), "--width", width])
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and f"--width: expected 120..4096 pixels, got {width}" in err
