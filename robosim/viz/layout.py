"""The layout of a frame: the plot area, axes ticks, legend rows and caption, in pixels."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np


def tick_step(span_m: float, max_ticks: int) -> float:
    """The smallest step of 1, 2 or 5 times a power of ten giving at most ``max_ticks`` steps."""
    max_ticks = max(1, max_ticks)
    raw = span_m / max_ticks
    p = 10.0 ** math.floor(math.log10(raw)) if raw > 0 else 1.0
    for k in (1.0, 2.0, 5.0, 10.0):
        if k * p >= raw - 1e-12:
            return k * p
    return 10.0 * p  # pragma: no cover


def format_tick(v: float, step: float) -> str:
    decimals = max(0, -math.floor(math.log10(step) + 1e-9))
    return f"{v:.{decimals}f}"


def flow_row(widths: Sequence[int], x0: int, x1: int, gap: int) -> list[tuple[int, int]]:
    """(x, row) of items of ``widths`` laid out left to right from ``x0``, wrapping at ``x1``."""
    out = []
    x, row = x0, 0
    for w in widths:
        if x > x0 and x + w > x1:
            x, row = x0, row + 1
        out.append((x, row))
        x += w + gap
    return out


class Layout:
    """Where things go on the canvas for one arena: pixel sizes and the world-to-pixel map."""

    def __init__(self, width_px: int, height_px: int | None, margin_px: int,
                 arena_m: tuple[float, float], cap_font: Any, small: Any,
                 legend_widths: Sequence[int], *,
                 origin_m: tuple[float, float] = (0.0, 0.0)) -> None:
        w_m, h_m = (float(v) for v in arena_m)
        if not (w_m > 0 and h_m > 0 and math.isfinite(w_m) and math.isfinite(h_m)):
            raise ValueError(f"arena_size_m must be finite and > 0, got {arena_m}")
        self.arena_m = (w_m, h_m)
        #: The arena's lower-left corner (metres): it spans [x0, x0 + w] x [y0, y0 + h].
        self.origin_m = (float(origin_m[0]), float(origin_m[1]))
        x0, y0 = self.origin_m
        # The view shows the arena with a small margin so walls on its border stay visible.
        pad_m = 0.02 * max(w_m, h_m)
        self.view_m = (x0 - pad_m, y0 - pad_m, x0 + w_m + pad_m, y0 + h_m + pad_m)  # x0 y0 x1 y1
        vw, vh = w_m + 2 * pad_m, h_m + 2 * pad_m
        lh = small.get_linesize()
        self.line_h = lh
        self.margin_px = margin_px
        self.caption_h = cap_font.get_linesize() + 6
        self.tick_len = 4
        label_w = max(small.size(f"{v:.0f}")[0]
                      for v in (x0 + w_m, y0 + h_m, x0, y0, 0.0)) + 2
        self.legend_gap = max(6, lh // 2)
        self.legend_x = (margin_px + lh + 4, width_px - margin_px)
        self.legend = flow_row(legend_widths, *self.legend_x, self.legend_gap)
        legend_rows = 1 + max((r for _, r in self.legend), default=0)
        left = margin_px + lh + 4 + label_w + self.tick_len + 3
        right = margin_px + label_w // 2 + 4
        top = margin_px + self.caption_h + lh // 2
        bottom = (self.tick_len + 3 + lh + 2 + lh + 6 + legend_rows * (lh + 4) + margin_px)
        box_w = max(20, width_px - left - right)
        if height_px is None:
            height_px = int(math.ceil(top + vh * box_w / vw + bottom))
        box_h = max(20, height_px - top - bottom)
        self.scale = min(box_w / vw, box_h / vh)  # px per metre
        pw, ph = int(round(vw * self.scale)), int(round(vh * self.scale))
        self.size = (int(width_px), int(height_px))
        self.plot = (left + (box_w - pw) // 2, top + (box_h - ph) // 2, pw, ph)  # x, y, w, h
        # The caption sits just above the plot (above the half tick label sticking out).
        self.caption_y = max(margin_px, self.plot[1] - lh // 2 - self.caption_h)

    def to_px(self, x: np.ndarray | float, y: np.ndarray | float
              ) -> tuple[np.ndarray, np.ndarray]:
        """Continuous pixel coordinates (column, row) of world points, metres."""
        px, py, _, ph = self.plot
        s = self.scale
        return (px + (np.asarray(x, float) - self.view_m[0]) * s,
                py + ph - (np.asarray(y, float) - self.view_m[1]) * s)
