"""Seeing: off-screen frames of a run (:mod:`.renderer`, reading :class:`.base.FrameView`), their
colours (:mod:`.colours`) and layout (:mod:`.layout`), and the writers that record them: GIF
(:mod:`.gif`), MP4 and PNG (:mod:`.writers`), all atomic (:mod:`.atomic`). pygame loads, headless,
only when the first renderer is made."""

from __future__ import annotations

__all__: list[str] = []
