"""A results store is checked when opened: a damaged file or a foreign ``runs`` table named as
such, and integers beyond SQLite's 64 bits refused before they reach it."""

from __future__ import annotations

import sqlite3

import pytest

from robosim.errors import StoreError
from robosim.experiments.store import Store, sql_value

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, example, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


def _store(path) -> None:
    """A store of 2,000 rows: several pages of table and index."""
    with Store(path):
        pass
    conn = sqlite3.connect(path)
    conn.executemany("INSERT INTO runs (job_key, status, params, job_index) VALUES (?, ?, ?, ?)",
                     [(f"k{i:06d}" * 4, "ok", "{}", i) for i in range(2000)])
    conn.commit()
    conn.execute("PRAGMA journal_mode = DELETE")
    conn.close()


def test_damaged_store_named(tmp_path):
    db = tmp_path / "s.db"
    _store(db)
    data = bytearray(db.read_bytes())
    page = 4096
    data[3 * page:3 * page + 64] = b"\xff" * 64  # a page's header
    db.write_bytes(bytes(data))
    with pytest.raises(StoreError, match="a damaged SQLite file|cannot use it as a results"):
        Store(db, readonly=True)


@given(where=st.integers(100, 200_000), value=st.binary(min_size=1, max_size=32))
@example(where=4035, value=b"\x80\x00")  # a table's name in sqlite_master made not UTF-8
@settings(max_examples=30, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_any_damage_is_a_store_error_or_a_store(tmp_path_factory, where, value):
    """Bytes overwritten anywhere: the store opens and reads, or one StoreError; never an
    sqlite3 error escaping."""
    db = tmp_path_factory.mktemp("s") / "s.db"
    _store(db)
    data = bytearray(db.read_bytes())
    where %= len(data)
    data[where:where + len(value)] = value
    db.write_bytes(bytes(data[:len(db.read_bytes())]))
    try:
        with Store(db, readonly=True) as s:
            s.statuses()
    except StoreError:
        pass


def test_runs_table_without_job_index(tmp_path):
    db = tmp_path / "s.db"
    conn = sqlite3.connect(db)
    conn.execute("CREATE TABLE runs (job_key TEXT PRIMARY KEY, status TEXT, error TEXT, "
                 "params TEXT, result TEXT)")
    conn.commit()
    conn.close()
    with pytest.raises(StoreError, match=r"lacks the column\(s\) job_index: not a robosim"):
        Store(db, readonly=True)


@pytest.mark.parametrize("v", [2**63, -(2**63) - 1, 10**22])
def test_integers_beyond_64_bits_refused(v):
    with pytest.raises(StoreError, match="beyond the 64 bits SQLite holds"):
        sql_value(v)
    assert sql_value(2**63 - 1) == 2**63 - 1


@pytest.mark.parametrize("seeds", [[2**63], "9223372036854775808", "0-99999999999999999999999"])
def test_spec_seeds_within_64_bits(seeds):
    from robosim.errors import SpecError
    from robosim.experiments.spec import sweep_from_dict

    with pytest.raises(SpecError, match="seeds"):
        sweep_from_dict({"worlds": ["paper/07"], "seeds": seeds})


@given(a=st.integers(0, 2**70), n=st.integers(0, 3))
@settings(max_examples=50, deadline=None)
def test_seed_ranges_parsed_within_64_bits(a, n):
    """A range's ends are whole numbers within 64 bits, or the range is refused."""
    from robosim.experiments.spec import parse_seeds

    try:
        got = parse_seeds(f"{a}-{a + n}", unique=True)
    except ValueError:
        assert a + n > 2**63 - 1
    else:
        assert got == list(range(a, a + n + 1)) and a + n <= 2**63 - 1


@pytest.mark.parametrize("params", ["{not json", "[1, 2]", "7"])
def test_params_not_a_json_object_named(tmp_path, params):
    db = tmp_path / "s.db"
    _store(db)
    conn = sqlite3.connect(db)
    conn.execute("UPDATE runs SET params = ? WHERE job_index = 5", (params,))
    conn.commit()
    conn.close()
    with Store(db, readonly=True) as s, pytest.raises(
            StoreError, match=r"runs.params of row 'k000005.*' is not a JSON object"):
        s.results([f"k{5:06d}" * 4])
