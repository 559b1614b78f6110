"""Shared test helpers: paths to the bundled worlds and the shared datasets."""

from __future__ import annotations

import os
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


def _hypothesis_profiles() -> None:
    """Hypothesis's profiles, loaded before any test module is imported, so that every property
    test runs under the same one: ``ci`` (the default) draws the same examples on every run, so
    a run of the suite is deterministic; ``long`` (``HYPOTHESIS_PROFILE=long``, hours) draws new
    ones each time and many more."""
    try:
        from hypothesis import HealthCheck, settings
    except ImportError:  # the property tests skip themselves
        return
    quiet = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
    settings.register_profile("ci", max_examples=50, deadline=None, derandomize=True,
                              suppress_health_check=quiet)
    settings.register_profile("long", max_examples=2000, deadline=None,
                              suppress_health_check=quiet)
    settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def pytest_configure(config: pytest.Config) -> None:
    """Children started by the signal tests must get Ctrl-C as from a terminal. A shell without
    job control starts a background command (``pytest ... &``) with SIGINT ignored, every
    process it starts inherits that, and an ignored SIGINT stays ignored (Python, robosim and
    Unix alike): the tests' SIGINT would reach nobody. Python resets its own handler to the
    default in a child, so one handler here is enough."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    _hypothesis_profiles()


def _xdist_controller(config: pytest.Config) -> bool:
    """Whether this process is pytest-xdist's controller of two or more workers."""
    return (not hasattr(config, "workerinput") and not config.option.collectonly
            and (getattr(config.option, "numprocesses", None) or 0) >= 2)


def pytest_sessionstart(session: pytest.Session) -> None:
    """Under pytest-xdist, compile the kernels once before the workers' first tests
    (tests/_warm.py says why): started here, while the workers start and collect."""
    if _xdist_controller(session.config):
        from tests import _warm

        session.config._robosim_warm = _warm.start()  # type: ignore[attr-defined]


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node) -> None:  # noqa: ANN001 - xdist's WorkerController
    """xdist's controller, for each worker: where the warm-up's lock is."""
    warm = getattr(node.config, "_robosim_warm", None)
    if warm is not None:
        node.workerinput["robosim_warm_lock"] = warm[0]


@pytest.hookimpl(tryfirst=True)
def pytest_collection_finish(session: pytest.Session) -> None:
    """A worker: wait for the warm-up before running a test."""
    lock = getattr(session.config, "workerinput", {}).get("robosim_warm_lock")
    if lock is not None:
        from tests import _warm

        _warm.wait(lock)


def pytest_terminal_summary(terminalreporter, config: pytest.Config) -> None:  # noqa: ANN001
    """A warm-up command that failed, named (its own tests say more)."""
    warm = getattr(config, "_robosim_warm", None)
    if warm is not None:
        from tests import _warm

        for line in _warm.finish(*warm):
            terminalreporter.write_line(line)
