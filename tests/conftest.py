"""Shared test helpers: paths to the bundled worlds and the shared datasets."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
WORLDS = REPO / "robosim" / "data" / "worlds"
PAPER = WORLDS / "paper"
SHARED = REPO.parent / "shared" / "datasets"


@pytest.fixture
def shared_datasets() -> Path:
    """``../shared/datasets``, or a skip saying why (absent in a user's fresh clone)."""
    if not SHARED.is_dir():
        pytest.skip("needs ../shared/datasets (absent in a fresh clone)")
    return SHARED
