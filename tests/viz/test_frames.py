"""Recording frames: the grid layers (--layer), the legend, no-echo readings not drawn as rays,
and the GIF size warning."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from robosim import cli
from robosim.viz import colours


def test_layer_codes_stay_in_the_mass_palette():
    m = np.array([[0.7, 0.1, 0.2], [0.0, 0.6, 0.4], [0.1, 0.1, 0.8]])
    lut = colours.mass_lut()
    assert np.array_equal(colours.layer_codes(m, "masses"), colours.mass_codes(m))
    bet = colours.layer_codes(m, "betp")  # p = 0.2, 0.8, 0.5 -> (1 - p, p, 0)
    assert np.array_equal(lut[bet], colours.mass_colors(np.array(
        [[0.8, 0.2, 0.0], [0.2, 0.8, 0.0], [0.5, 0.5, 0.0]])))
    dec = colours.layer_codes(m, "decisions")
    assert [tuple(c) for c in lut[dec]] == [colours.EMPTY_RGB, colours.OBSTACLE_RGB,
                                            colours.UNKNOWN_RGB]
    with pytest.raises(ValueError, match="layer"):
        colours.layer_codes(m, "nope")


class _View:
    """The smallest FrameView: one sonar without echo, one with."""

    def __init__(self, ranges):
        from robosim.evidence.grid import EvidenceGrid
        from robosim.geometry import Capsules

        self.name, self.arena_size_m = "t", (10.0, 10.0)
        self.caps = Capsules(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))
        self.grid = EvidenceGrid(width_m=10.0, height_m=10.0)
        self.pose = (2.0, 5.0, 0.0)
        self.sonar_poses = np.array([[2.0, 5.0, 0.0]])
        self.ranges_m = np.array(ranges)
        self.divergence_rad, self.max_range_m = math.radians(15.0), 5.0
        self.trace = np.array([[2.0, 5.0]])
        self.start_xy, self.goal_xy = (2.0, 5.0), (9.0, 9.0)
        self.time_s, self.step, self.rule = 0.0, 0, "dsmh"
        self.controller_name, self.outcome = "reactive", None


@pytest.mark.parametrize("layer", colours.LAYERS)
def test_no_echo_is_a_dotted_arc_not_a_ray(layer):
    from robosim.viz.renderer import Renderer

    r = Renderer(width_px=400, layer=layer)
    f = r.draw(_View([math.inf]))
    # Along the beam's axis, between the robot and the maximum range, no no-echo colour.
    cols, rows = r.world_to_px(np.linspace(2.6, 6.6, 40), np.full(40, 5.0))
    axis = f[np.floor(rows).astype(int), np.floor(cols).astype(int)]
    assert not np.any(np.all(axis == colours.NO_ECHO_RGB, axis=-1))
    # At the maximum range, the arc is there.
    assert np.any(np.all(f == colours.NO_ECHO_RGB, axis=-1))


def test_renderer_rejects_an_unknown_layer():
    from robosim.viz.renderer import Renderer

    with pytest.raises(ValueError, match="layer"):
        Renderer(layer="conflict")


def test_big_gif_gets_a_warning_naming_the_every_that_fits(tmp_path, capsys):
    gif = tmp_path / "big.gif"
    gif.write_bytes(b"\0" * (cli.GIF_BYTES_BUDGET * 2 + 10))
    cli._check_gif_size(gif, 2)
    err = capsys.readouterr().err
    assert "over the 3 MB budget" in err and "--every 5" in err
    small = tmp_path / "small.gif"
    small.write_bytes(b"\0" * 100)
    cli._check_gif_size(small, 2)
    assert capsys.readouterr().err == ""


def test_run_layer_option(tmp_path: Path):
    png = tmp_path / "f.png"
    assert cli.main(["run", "paper/03", "--set", "limits.max_time=1", "--png", str(png),
                     "--layer", "decisions", "--json"]) == 0
    assert png.stat().st_size > 1000
