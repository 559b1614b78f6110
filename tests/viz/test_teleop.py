"""``robosim view WORLD --controller teleop``: posted key events drive the robot under SDL's
dummy driver, within the drive's accelerations, stopping when no key is held; the layer keys
1/2/3 switch while driving."""

from __future__ import annotations

import math

import pytest

from tests.conftest import PAPER


def _key(pg, kind, key, uni=""):
    pg.event.post(pg.event.Event(kind, key=key, mod=0, unicode=uni, scancode=0))


@pytest.fixture
def viewer(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    from robosim.sim.simulation import Simulation
    from robosim.viz.live import Viewer
    from robosim.world.overrides import load_world_with_sets

    world = load_world_with_sets(PAPER / "03_straight_wall.yaml",
                                 [("limits.max_time", 60.0)]).with_overrides(controller="teleop")
    return Viewer(Simulation(world), width_px=500)


def test_held_keys_drive_within_the_accelerations_and_release_stops(viewer):
    pg = viewer.pg
    seen: dict = {}

    def script(v, i):
        ctl = v.sim.controller
        if i == 1:
            seen["start"] = v.sim.pose
            _key(pg, pg.KEYDOWN, pg.K_UP)
            _key(pg, pg.KEYDOWN, pg.K_a, "a")
        elif i == 2:
            seen["first_v"] = ctl.v_mps  # one control step of acceleration at most
        elif i == 12:
            seen["moving"] = (ctl.v_mps, ctl.omega_radps, v.sim.pose)
            _key(pg, pg.KEYDOWN, pg.K_3, "3")  # the decisions layer, while driving
            _key(pg, pg.KEYUP, pg.K_UP)
            _key(pg, pg.KEYUP, pg.K_a, "a")
        elif i == 40:
            seen["stopped"] = (ctl.v_mps, ctl.omega_radps, v.layer)
            _key(pg, pg.KEYDOWN, pg.K_q, "q")

    viewer.loop(max_frames=80, on_frame=script)
    lim = viewer.sim.limits
    assert seen["first_v"] == pytest.approx(lim.max_accel_mps2 * viewer.sim.dt_s)
    v, w, pose = seen["moving"]
    assert v == pytest.approx(lim.max_speed_mps) and w > 0.0
    x0, y0, th0 = seen["start"]
    assert math.hypot(pose[0] - x0, pose[1] - y0) > 0.3 and pose[2] > th0  # forward, left
    assert seen["stopped"] == (0.0, 0.0, "decisions")  # dead-man stop; d's layer on 3
    assert viewer.sim.outcome is None or viewer.sim.outcome != "collision"


def test_back_is_slower_and_teleop_params_are_checked():
    import numpy as np

    from robosim import control
    from robosim.control.base import Observation
    from robosim.evidence.grid import EvidenceGrid

    t = control.make("teleop")
    obs = Observation(x_m=1.0, y_m=1.0, heading_rad=0.0, goal_xy=(3.0, 3.0),
                      goal_tolerance_m=0.4, grid=EvidenceGrid(width_m=4, height_m=4),
                      ranges_m=np.full(16, np.inf), sonar_poses=np.zeros((16, 3)),
                      time_s=0.0, dt_s=0.1, max_speed_mps=0.5, max_turn_rate_radps=1.5)
    t.press("back")
    assert t.target(obs) == (-0.25, 0.0)
    assert t(obs).v_mps == pytest.approx(-0.1)
    with pytest.raises(ValueError, match="reverse_fraction"):
        control.make("teleop", {"reverse_fraction": 0.0})
