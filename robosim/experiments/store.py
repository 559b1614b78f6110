"""The results store: one SQLite file (the standard library's ``sqlite3``), table ``runs``, one
row per job, readable with the ``sqlite3`` shell or pandas without robosim (``docs/scale.md``).

Columns: the fixed ones of :data:`FIXED_COLUMNS` (the job key, status, error, the parameters
and the result as JSON, provenance, wall-clock times); one ``p_<name>`` column per parameter
(:func:`robosim.experiments.base.param_column`); one column per result key, named as the key
(``outcome``, ``success``, ``path_length_m``...). A result key never seen before gets its column
(``ALTER TABLE ... ADD COLUMN``) in the transaction that writes its first row, so a robosim that
reports more (the map metrics) writes into an old store, and old rows read NULL there. The JSON
columns ``params`` and ``result`` hold every value exactly as the job gave it (a bool as
``true``, a list as a list); the plain columns hold them as SQL values (a bool as 0/1, a list or
a mapping as its JSON text, NaN as NULL).

Safety: write-ahead logging (``journal_mode=WAL``) and one transaction per row: a process killed
at any point, even by SIGKILL, leaves every committed row and a readable file; the row being
written is there whole or not at all. ``synchronous=NORMAL``: a commit reaches the operating
system at once (which keeps it whatever happens to the process) and the disk at the next
checkpoint; only a crash of the machine itself (power, kernel) can roll back the last commits,
and the file stays consistent even then, so those jobs simply run again on the next run.
``FULL`` would make every commit wait for the disk: measured 4.1 ms a row against 0.24 ms
(``perf/bench_sweep.py``), the coordinator's largest cost per job. An ``ok`` row is never
replaced; a ``failed`` one is, by the job's next outcome.
"""

from __future__ import annotations

import contextlib
import functools
import json
import math
import os
import sqlite3
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from robosim.errors import StoreError
from robosim.experiments.base import FAILED, OK, JobOutcome, SweepJob, param_column
from robosim.limits import INT64_MAX, INT64_MIN

#: The store's layout version (table ``meta``, key ``schema_version``).
SCHEMA_VERSION = 1

#: The fixed columns of ``runs``, in order, with their SQL types.
FIXED_COLUMNS: tuple[tuple[str, str], ...] = (
    ("job_key", "TEXT PRIMARY KEY"),  # SHA-256 of the canonical parameters
    ("status", "TEXT NOT NULL"),  # 'ok' or 'failed'
    ("error", "TEXT"),  # 'Type: message' of a failure
    ("traceback", "TEXT"),
    ("params", "TEXT NOT NULL"),  # the parameters, canonical JSON
    ("result", "TEXT"),  # the result dict, JSON
    ("spec_hash", "TEXT"),  # SHA-256 of the spec that wrote the row (table sweeps)
    ("job_index", "INTEGER"),  # the job's place in that spec's order
    ("robosim_version", "TEXT"),  # of the code that ran the job
    ("source_commit", "TEXT"),  # git commit of that code ('-dirty': uncommitted changes)
    ("worker", "TEXT"),  # host:pid that ran it
    ("started_at", "TEXT"),  # UTC, ISO 8601
    ("finished_at", "TEXT"),
    ("wall_s", "REAL"),  # wall-clock seconds of the job where it ran
    ("cpu_s", "REAL"),  # CPU seconds of the job in its worker (a machine's load aside)
)
_FIXED = {name for name, _ in FIXED_COLUMNS}
_SQLITE_MAGIC = b"SQLite format 3\x00"


#: The columns every reader of a store uses: a ``runs`` table without one is not a store.
_READ_COLUMNS = ("job_key", "status", "error", "params", "result", "job_index")


def _check_intact(conn: sqlite3.Connection, where: str) -> None:
    """SQLite's ``quick_check`` of the file (its pages and indexes, without the slower
    cross-checks of ``integrity_check``): a damaged store is named as such when opened, not
    met as an internal error in the middle of a report. Raises :class:`StoreError`."""
    try:
        first = conn.execute("PRAGMA quick_check(1)").fetchone()
    except sqlite3.DatabaseError as exc:
        raise StoreError(f"{where}: a damaged SQLite file ({exc}); restore it from a copy, "
                         "or give another --store") from None
    if first is None or first[0] != "ok":
        detail = "" if first is None else str(first[0])[:120]
        raise StoreError(f"{where}: a damaged SQLite file (SQLite's check: {detail}); restore "
                         "it from a copy, or give another --store")


def _text(data: bytes, *, where: str) -> str:
    """A text value read from the store: UTF-8 (every writer's), else the store is damaged
    (``quick_check`` reads pages, not the text in them). Raises :class:`StoreError`."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise StoreError(f"{where}: a damaged SQLite file (a text value that is not "
                         "UTF-8); restore it from a copy, or give another --store") from None


def quote(name: str) -> str:
    """``name`` as an SQL identifier (double quotes, inner ones doubled)."""
    return '"' + name.replace('"', '""') + '"'


def sql_value(v: Any) -> Any:
    """A Python value as the plain column holds it: bool 0/1, a list or mapping as JSON text,
    NaN or inf as NULL."""
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, int) and not INT64_MIN <= v <= INT64_MAX:
        raise StoreError(f"{str(v)[:30]}: a whole number beyond the 64 bits SQLite holds "
                         f"({INT64_MIN} .. {INT64_MAX})")
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v, sort_keys=True)
    return v


def _sql_type(v: Any) -> str:
    if isinstance(v, (bool, int)):
        return "INTEGER"
    if isinstance(v, float):
        return "REAL"
    return "TEXT"


def result_column(key: str) -> str:
    """The column of result key ``key``: the key itself, or ``r_<key>`` where it would clash
    with a fixed column or a parameter column."""
    return f"r_{key}" if key in _FIXED or key.startswith("p_") else key


def check_store_path(path: str | os.PathLike, *, option: str = "--store") -> Path:
    """``path`` if a store can be opened there; ``StoreError`` naming ``option`` and saying
    why not (a folder, a missing folder, not a regular file, not an SQLite file)."""
    text = os.fspath(path)
    if text.strip() in ("", ":memory:") or text.startswith("file:"):
        # SQLite's own names: an in-memory database (a sweep that keeps nothing) or a URI.
        raise StoreError(f"{option} {text!r}: SQLite reads it as no file, and a results store "
                         "is one: give a file path (e.g. results.db)")
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise StoreError(f"{option} {p}: is a folder, expected a file (e.g. results.db)")
    if p.exists() and not p.is_file():
        raise StoreError(f"{option} {p}: not a regular file")
    from robosim.outputs import OutputError, check_not_inputs

    try:
        check_not_inputs([(option, p)])  # a world or spec read as a store would be written
    except OutputError as exc:
        raise StoreError(str(exc)) from None
    if not parent.is_dir():
        raise StoreError(f"{option} {p}: the folder {parent} does not exist")
    if p.exists() and p.stat().st_size > 0:
        try:
            with open(p, "rb") as f:
                head = f.read(len(_SQLITE_MAGIC))
        except OSError as exc:
            raise StoreError(f"{option} {p}: cannot read it: {exc.strerror}") from None
        if head != _SQLITE_MAGIC:
            raise StoreError(f"{option} {p}: not an SQLite file (a results store is one; "
                             "give a new path to start one)")
    return p


class Store:
    """An open results store. ``Store(path)`` opens or creates the file (``None``: in memory,
    for a sweep that keeps nothing); ``readonly=True`` opens an existing one for reading only.
    Raises :class:`StoreError` before anything runs when the path cannot hold a store."""

    def __init__(self, path: str | os.PathLike | None, *, readonly: bool = False,
                 option: str = "--store") -> None:
        self.path = None if path is None else check_store_path(path, option=option)
        self.option = option
        self.readonly = readonly
        if self.path is not None and readonly and not self.path.exists():
            raise StoreError(f"{self.path}: no such results store")
        try:
            if self.path is None:
                self.conn = sqlite3.connect(":memory:", isolation_level=None)
            elif readonly:
                uri = f"{self.path.resolve().as_uri()}?mode=ro"
                self.conn = sqlite3.connect(uri, uri=True, isolation_level=None, timeout=30)
            else:  # absolute: a file named like one of SQLite's special names stays a file
                self.conn = sqlite3.connect(os.path.abspath(self.path), isolation_level=None,
                                            timeout=30)
            self.conn.execute("PRAGMA busy_timeout = 30000")
            if self.path is not None:  # every text read, the schema's names included
                self.conn.text_factory = functools.partial(_text, where=f"{option} {self.path}")
            tables = {r[0] for r in self.conn.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")}
            if tables and "runs" not in tables:
                raise StoreError(f"{option} {self.path}: an SQLite file but not a results store "
                                 f"(it has tables {', '.join(sorted(tables))}, no 'runs')")
            if not readonly:
                self.conn.execute("PRAGMA journal_mode = WAL")
                self.conn.execute("PRAGMA synchronous = NORMAL")  # see the module's docstring
                self._create()
            elif "runs" not in tables:
                raise StoreError(f"{self.path}: an empty SQLite file, not a results store")
            if self.path is not None:
                _check_intact(self.conn, f"{option} {self.path}")
            self.columns = self._columns()
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{option} {self.path}: cannot use it as a results store: "
                             f"{exc}") from None
        except UnicodeDecodeError:  # SQLite's own message quoting a damaged schema's bytes
            raise StoreError(f"{option} {self.path}: a damaged SQLite file (its schema holds "
                             "text that is not UTF-8); restore it from a copy, or give another "
                             "--store") from None
        if self.path is not None and readonly:
            from robosim.limits import note_input

            note_input(self.path, "results store")  # what report reads: no plot over it
        if "job_key" not in self.columns or "status" not in self.columns:
            raise StoreError(f"{option} {self.path}: its 'runs' table is not a robosim store's")
        missing = [c for c in _READ_COLUMNS if c not in self.columns]
        if missing:
            raise StoreError(f"{option} {self.path}: its 'runs' table lacks the column(s) "
                             f"{', '.join(missing)}: not a robosim results store")

    def _create(self) -> None:
        cols = ", ".join(f"{quote(n)} {t}" for n, t in FIXED_COLUMNS)
        self.conn.execute("BEGIN IMMEDIATE")  # also proves the file can be written
        try:
            self.conn.execute(f"CREATE TABLE IF NOT EXISTS runs ({cols})")
            self.conn.execute("CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value)")
            self.conn.execute("CREATE TABLE IF NOT EXISTS sweeps (spec_hash TEXT PRIMARY KEY, "
                              "spec TEXT, source TEXT, first_run_at TEXT)")
            self.conn.execute("INSERT OR IGNORE INTO meta VALUES ('schema_version', ?)",
                              (SCHEMA_VERSION,))
            self.conn.execute("COMMIT")
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise

    def _columns(self) -> list[str]:
        return [r[1] for r in self.conn.execute("PRAGMA table_info(runs)")]

    def close(self) -> None:
        """Close the store. A writer that is the file's last user turns it back from WAL to a
        rollback journal first: a WAL file's reader must make ``-wal`` and ``-shm`` files
        beside it, and a read-only one (``robosim report``) cannot remove them, so every
        report left two files behind. The next writer turns WAL on again."""
        if self.path is not None and not self.readonly:
            with contextlib.suppress(sqlite3.Error):  # busy: another process has it open
                self.conn.execute("PRAGMA journal_mode = DELETE")
        self.conn.close()

    def __enter__(self) -> Store:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- writing --------------------------------------------------------------------------

    def add_sweep(self, *, spec_hash: str, spec: str, source: str, at: str) -> None:
        """Record a spec (its canonical JSON) under its hash, once."""
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            self.conn.execute("INSERT OR IGNORE INTO sweeps VALUES (?, ?, ?, ?)",
                              (spec_hash, spec, source, at))
            self.conn.execute("COMMIT")
        except BaseException:
            self.conn.execute("ROLLBACK")
            raise

    def row_of(self, job: SweepJob, outcome: JobOutcome, *,
               spec_hash: str | None) -> dict[str, Any]:
        """The row ``write`` stores for ``outcome`` of ``job``: column -> SQL value."""
        row: dict[str, Any] = {
            "job_key": outcome.key, "status": outcome.status, "error": outcome.error,
            "traceback": outcome.traceback,
            "params": json.dumps(job.params, sort_keys=True, separators=(",", ":")),
            "result": json.dumps(outcome.result) if outcome.status == OK else None,
            "spec_hash": spec_hash, "job_index": job.index,
            "robosim_version": outcome.robosim_version, "source_commit": outcome.source_commit,
            "worker": outcome.worker, "started_at": outcome.started_at,
            "finished_at": outcome.finished_at, "wall_s": outcome.wall_s,
            "cpu_s": outcome.cpu_s,
        }
        for k, v in job.params.items():
            row[param_column(k)] = sql_value(v)
        for k, v in outcome.result.items():
            row[result_column(k)] = sql_value(v)
        return row

    def write(self, job: SweepJob, outcome: JobOutcome, *, spec_hash: str | None) -> None:
        """Write one job's outcome in one transaction, adding the columns it needs first. An
        ``ok`` row already there stays (a second coordinator of the same sweep ran it too)."""
        row = self.row_of(job, outcome, spec_hash=spec_hash)
        names = list(row)
        self.conn.execute("BEGIN IMMEDIATE")
        try:
            missing = [n for n in names if n not in self.columns]
            if missing:
                self.columns = self._columns()  # another writer may have added them
                for n in missing:
                    if n not in self.columns:
                        self.conn.execute(f"ALTER TABLE runs ADD COLUMN {quote(n)} "
                                          f"{_sql_type(row[n])}")
                        self.columns.append(n)
            cols = ", ".join(map(quote, names))
            marks = ", ".join("?" * len(names))
            update = ", ".join(f"{quote(n)} = excluded.{quote(n)}" for n in names
                               if n != "job_key")
            self.conn.execute(
                f"INSERT INTO runs ({cols}) VALUES ({marks}) ON CONFLICT(job_key) DO UPDATE "
                f"SET {update} WHERE runs.status != 'ok'", [row[n] for n in names])
            self.conn.execute("COMMIT")
        except BaseException:
            if self.conn.in_transaction:
                self.conn.execute("ROLLBACK")
            raise

    # --- reading --------------------------------------------------------------------------

    def _json(self, text: Any, column: str, key: Any) -> Any:
        """A JSON column's value (``params``, ``result``: an object); :class:`StoreError`
        naming the store, the column and the row otherwise."""
        try:
            value = json.loads(text)
        except (TypeError, ValueError, RecursionError):
            value = None
        if not isinstance(value, dict):
            raise StoreError(f"{self.option} {self.path}: runs.{column} of row "
                             f"{str(key)[:70]!r} is not a JSON object: a damaged store, or "
                             "not robosim's")
        return value

    def statuses(self, keys: Iterable[str] | None = None) -> dict[str, str]:
        """``job_key -> status`` of the rows of ``keys`` (default: every row)."""
        rows = self.conn.execute("SELECT job_key, status FROM runs").fetchall()
        if keys is None:
            return dict(rows)
        want = set(keys)
        return {k: s for k, s in rows if k in want}

    def results(self, keys: Sequence[str]) -> dict[str, dict[str, Any]]:
        """``job_key -> {"status", "result", "error", "params"}`` (from the JSON columns, every
        value as the job gave it) of the rows of ``keys``."""
        want = set(keys)
        out = {}
        for key, status, result, error, params in self.conn.execute(
                "SELECT job_key, status, result, error, params FROM runs"):
            if key in want:
                out[key] = {"status": status, "error": error,
                            "params": self._json(params, "params", key),
                            "result": self._json(result, "result", key) if result else {}}
        return out

    def failed(self) -> list[dict[str, Any]]:
        """The failed rows: ``job_key``, ``params`` (a dict), ``error``, ``worker``."""
        return [{"job_key": k, "params": self._json(p, "params", k), "error": e, "worker": w}
                for k, p, e, w in self.conn.execute(
                    "SELECT job_key, params, error, worker FROM runs WHERE status = ? "
                    "ORDER BY job_index, job_key", (FAILED,))]
