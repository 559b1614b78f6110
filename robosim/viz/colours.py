"""The colours of every drawing, and the colour map of the masses (belief as intensity)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from robosim.sim.base import COLLISION, GOAL, STUCK, TIMEOUT

RGB = tuple[int, int, int]

# --- colours ------------------------------------------------------------------------------------

#: Colours of the three pure states of a cell: m_E = 1, m_O = 1, m_U = 1.
EMPTY_RGB: RGB = (255, 255, 255)
OBSTACLE_RGB: RGB = (112, 16, 20)
UNKNOWN_RGB: RGB = (172, 172, 172)
#: Masses are rounded to multiples of ``1 / MASS_LEVELS`` before colouring: 66 flat colours.
MASS_LEVELS: int = 10

BACKGROUND_RGB: RGB = (255, 255, 255)  # page and the plot area outside the grid
TEXT_RGB: RGB = (24, 24, 24)
FRAME_RGB: RGB = (60, 60, 60)  # axes box and ticks
GRIDLINE_RGB: RGB = (136, 136, 136)
WALL_RGB: RGB = (24, 64, 208)
PATH_RGB: RGB = (0, 150, 64)
ROBOT_RGB: RGB = (255, 160, 0)
ROBOT_EDGE_RGB: RGB = (0, 0, 0)
MOVER_RGB: RGB = (140, 40, 160)  # a moving obstacle (its outline at the last reading)
OTHER_ROBOT_RGB: RGB = (0, 168, 168)  # a further robot of the run (robots:), its goal
OTHER_PATH_RGB: RGB = (120, 200, 190)  # a further robot's path
#: Echo wedges filter what lies under them: each channel is multiplied by BEAM_TINT / 256
#: (light cyan over white, darker cyan over grey, darker red over obstacles).
BEAM_TINT: RGB = (150, 222, 255)
ECHO_RGB: RGB = (0, 104, 136)  # the arc at the measured range
NO_ECHO_RGB: RGB = (150, 212, 226)  # the faint line of a beam without echo
START_RGB: RGB = (0, 120, 0)
GOAL_RGB: RGB = (208, 0, 176)
OUTCOME_RGB: dict[str, RGB] = {
    GOAL: (0, 130, 40),
    COLLISION: (200, 0, 0),
    TIMEOUT: (200, 110, 0),
    STUCK: (200, 110, 0),
}
# --- the colour map -----------------------------------------------------------------------------


@lru_cache(maxsize=1)
def mass_lut() -> np.ndarray:
    """((L+1)**2, 3) uint8: colour of the code ``qe * (L+1) + qo`` (masses in steps of 1/L)."""
    n = MASS_LEVELS + 1
    qe, qo = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    qo = np.minimum(qo, MASS_LEVELS - qe)  # codes with qe + qo > L are never produced
    me, mo = qe / MASS_LEVELS, qo / MASS_LEVELS
    mu = 1.0 - me - mo
    cols = (me[..., None] * np.array(EMPTY_RGB) + mo[..., None] * np.array(OBSTACLE_RGB)
            + mu[..., None] * np.array(UNKNOWN_RGB))
    lut = np.rint(cols).astype(np.uint8).reshape(-1, 3)
    lut.setflags(write=False)
    return lut


def mass_codes(masses: np.ndarray) -> np.ndarray:
    """Index into :func:`mass_lut` of each cell: m_E and m_O rounded to steps of 1/L."""
    m = np.asarray(masses, dtype=np.float64)
    if m.shape[-1:] != (3,):
        raise ValueError(f"masses: last axis must hold (m_E, m_O, m_U), got shape {m.shape}")
    lvl = MASS_LEVELS
    qe = np.clip(np.rint(m[..., 0] * lvl), 0, lvl).astype(np.intp)
    qo = np.clip(np.rint(m[..., 1] * lvl), 0, lvl).astype(np.intp)
    qo = np.minimum(qo, lvl - qe)
    return qe * (lvl + 1) + qo


#: What a recording's grid shows (``robosim run --layer``): ``masses`` the blend of the three
#: masses (shade = strength of belief), ``betp`` BetP(O) = m_O + m_U / 2 from white (0) to dark
#: red (1), ``decisions`` the three decided states in their pure colours.
LAYERS = ("masses", "betp", "decisions")


def layer_codes(masses: np.ndarray, layer: str = "masses") -> np.ndarray:
    """Index into :func:`mass_lut` of each cell for ``layer`` (:data:`LAYERS`). Every layer uses
    the same 66 colours, so recordings keep their fixed GIF palette: BetP(O) = p is drawn as the
    masses (1 - p, p, 0), a decision as its pure state."""
    if layer == "masses":
        return mass_codes(masses)
    m = np.asarray(masses, dtype=np.float64)
    lvl = MASS_LEVELS
    if layer == "betp":
        qo = np.clip(np.rint((m[..., 1] + 0.5 * m[..., 2]) * lvl), 0, lvl).astype(np.intp)
        return (lvl - qo) * (lvl + 1) + qo
    if layer == "decisions":
        from robosim.evidence.base import decide

        d = decide(m)
        return np.where(d == 0, lvl * (lvl + 1), np.where(d == 1, lvl, 0)).astype(np.intp)
    raise ValueError(f"layer: expected one of {LAYERS}, got {layer!r}")


def mass_colors(masses: np.ndarray) -> np.ndarray:
    """RGB colours ``(..., 3)`` uint8 of cells with masses ``(..., 3)`` = (m_E, m_O, m_U).

    The colour is the blend ``m_E * EMPTY_RGB + m_O * OBSTACLE_RGB + m_U * UNKNOWN_RGB`` (white,
    dark red, grey) with m_E and m_O first rounded to multiples of ``1 / MASS_LEVELS``: belief
    shows as intensity, and the map uses at most 66 flat colours (they compress well in a GIF).
    """
    return mass_lut()[mass_codes(masses)]


def tint_colors(dst: np.ndarray, tint: RGB = BEAM_TINT) -> np.ndarray:
    """``dst`` ``(..., 3)`` filtered by ``tint``, exactly as pygame's ``BLEND_RGB_MULT`` does."""
    d = np.asarray(dst, dtype=np.int64)
    t = np.asarray(tint, dtype=np.int64)
    return np.where((d > 0) & (t > 0), (d * t + 255) >> 8, 0).astype(np.uint8)


def pack_pixels(rgb: np.ndarray) -> np.ndarray:
    """RGB ``(..., 3)`` to the canvas's 32-bit pixels ``0x00RRGGBB``."""
    c = np.asarray(rgb, dtype=np.uint32)
    return (c[..., 0] << 16) | (c[..., 1] << 8) | c[..., 2]


@lru_cache(maxsize=1)
def gif_palette() -> np.ndarray:
    """``(n, 3)`` uint8, n <= 255: every colour the renderer draws flat (the 66 map colours, the
    same under a sonar wedge, the line and marker colours), a grey ramp for anti-aliased text,
    and a coarse colour cube for anything else. Index 255 is left free (GIF transparency).
    """
    flat = [BACKGROUND_RGB, TEXT_RGB, FRAME_RGB, GRIDLINE_RGB, WALL_RGB, PATH_RGB, ROBOT_RGB,
            ROBOT_EDGE_RGB, MOVER_RGB, BEAM_TINT, ECHO_RGB, NO_ECHO_RGB, START_RGB, GOAL_RGB,
            *OUTCOME_RGB.values()]
    under = np.concatenate([np.unique(mass_lut(), axis=0),
                            np.array([BACKGROUND_RGB, GRIDLINE_RGB], dtype=np.uint8)])
    parts = [np.array(flat, dtype=np.uint8), under, tint_colors(under)]
    ramp = np.linspace(0, 255, 32).round().astype(np.uint8)  # anti-aliased text
    parts.append(np.repeat(ramp[:, None], 3, axis=1))
    cube = np.array([0, 85, 170, 255], dtype=np.uint8)
    parts.append(np.stack(np.meshgrid(cube, cube, cube, indexing="ij"), axis=-1).reshape(-1, 3))
    pal = np.concatenate(parts)
    # Keep one colour per 6-bit-per-channel bin (what the GIF writer looks colours up by), the
    # first: drawn colours come before the ramp and cube that only fill in.
    c = pal.astype(np.int64) >> 2
    _, first = np.unique((c[:, 0] << 12) | (c[:, 1] << 6) | c[:, 2], return_index=True)
    pal = pal[np.sort(first)]
    if len(pal) > 255:  # pragma: no cover - a design error caught by the tests
        raise AssertionError(f"palette has {len(pal)} colours, at most 255 fit")
    pal.setflags(write=False)
    return pal


