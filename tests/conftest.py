"""Shared test helpers: paths to the bundled worlds and the shared datasets."""

from __future__ import annotations

import signal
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


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The tests marked ``slow`` first, each group in its own order: under pytest-xdist the
    workers start on the long tests together and finish on short ones (pyproject.toml's
    ``--dist loadgroup`` hands out one test, or one xdist_group, at a time)."""
    items[:] = sorted(items, key=lambda item: item.get_closest_marker("slow") is None)


def pytest_configure(config: pytest.Config) -> None:
    """Children started by the signal tests must get Ctrl-C as from a terminal. A shell without
    job control starts a background command (``pytest ... &``) with SIGINT ignored, every
    process it starts inherits that, and an ignored SIGINT stays ignored (Python, robosim and
    Unix alike): the tests' SIGINT would reach nobody. Python resets its own handler to the
    default in a child, so one handler here is enough."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
