"""Where jobs run, checked before anything starts: a scheduler address that cannot be a
scheduler is refused without making a Dask client (whose finaliser would print a traceback
later), an empty one refused, and local workers capped at the usable cores."""

from __future__ import annotations

import pytest

from robosim.errors import UsageError
from robosim.experiments import runner

distributed = pytest.importorskip("distributed")


@pytest.fixture
def no_client(monkeypatch):
    """distributed.Client replaced by one that records that it was made."""
    made = []
    monkeypatch.setattr(distributed, "Client", lambda *a, **k: made.append(a))
    return made


@pytest.mark.parametrize("address, needle", [
    ("not an address", "not a scheduler address"),
    ("inproc://x", "an inproc:// address names a scheduler inside this process"),
    ("tcp://127.0.0.1:9", "cannot reach the Dask scheduler"),
    ("tcp://127.0.0.1", "not a scheduler address"),
])
def test_bad_scheduler_refused_before_a_client_is_made(no_client, address, needle):
    with pytest.raises(UsageError, match=needle):
        runner.connect_dask(address, timeout_s=1)
    assert no_client == []


def test_long_address_cut():
    with pytest.raises(UsageError) as exc:
        runner.connect_dask("x" * 10_000, timeout_s=1)
    assert len(str(exc.value)) < 300


def test_empty_scheduler_refused():
    with pytest.raises(UsageError, match="--scheduler: an empty address"):
        runner.EngineOptions(scheduler="")
    with pytest.raises(UsageError, match="--scheduler: an empty address"):
        runner.EngineOptions(scheduler="  ")


def test_workers_capped_at_the_cores(monkeypatch, capsys):
    monkeypatch.setattr(runner, "usable_cores", lambda: 2)
    assert runner.capped_workers(2) == 2
    assert capsys.readouterr().err == ""
    assert runner.capped_workers(12) == 2
    assert "--workers 12 capped at 2, the cores" in capsys.readouterr().err
