"""``robosim report results.db``: tables and plots from a results store, running nothing.

Rows with status ``ok`` are grouped (default: by rule, controller, world and every swept ``set``
parameter that takes more than one value) and each measure is summarised by its mean and a 95%
confidence interval over the group's rows (its seeds): ``mean ± t(0.975, n-1) s / sqrt(n)``,
Student's t (:func:`robosim.experiments.stats.mean_ci`), ``s`` the sample standard deviation.
The interval assumes values near enough to normal; for a 0/1 outcome (``success``) it is a
rough one, printed the same way so that every column reads alike. A group of one row has no
interval. The failed jobs are listed after the table (``--json``: under ``failed``).

``--where`` filters rows with a small grammar, never SQL: ``NAME OP VALUE`` with ``OP`` one of
``= == != < <= > >=``; ``NAME`` a column of the store, a parameter (``sonar.dropout``, the column
``p_sonar_dropout``) or a result key; ``VALUE`` a number, ``true``/``false``, ``null`` (with
``=``/``!=`` only) or text (quotes optional). The name is checked against the store's columns and
the value is passed to SQLite as a parameter, so no text of the user's becomes SQL.
"""

from __future__ import annotations

import csv
import difflib
import io
import json
import math
import re
import sqlite3
import sys
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from robosim.errors import StoreError, UsageError
from robosim.experiments.base import FAILED, OK, param_column
from robosim.experiments.stats import mean_ci
from robosim.experiments.store import Store, quote, result_column
from robosim.limits import parse_int

#: The measures summarised, in the order printed, where the store has them: navigation, BARN's
#: score, then the map metrics (``robosim.evidence.metrics``, where robosim provides them).
MEASURES = ("success", "collisions", "path_length_m", "sim_time_s", "min_clearance_m", "score",
            "coverage", "accuracy", "false_free_rate", "unobservable_decided_empty",
            "false_obstacle_rate", "brier", "log_loss", "mean_conflict", "mean_unknown")
#: A changing world's measures (docs/dynamic.md), after those, where a run met a mover or
#: scored a map among movers: the collisions by kind, the ghost and the moving metrics.
DYNAMIC_MEASURES = ("wall_collisions", "mover_collisions", "ghost_rate", "mover_recall",
                    "moving_precision", "moving_recall")
DEFAULT_GROUP = ("rule", "controller", "world")
#: What ``report`` prints: a text table, CSV or JSON.
OUTPUTS = ("text", "csv", "json")

# --- names and --where ------------------------------------------------------------------------


def resolve(name: str, columns: Sequence[str], *, option: str,
            params_first: bool = False) -> str:
    """The store column that ``name`` means: the column itself, a result key's, or a
    parameter's (``sonar.dropout`` is ``p_sonar_dropout``); with ``params_first``, a
    parameter's before a result key's (``seed`` is then ``p_seed``: a failed job has no
    result). ``UsageError`` with a did-you-mean otherwise."""
    order = ((param_column(name), name, result_column(name)) if params_first
             else (name, result_column(name), param_column(name)))
    for cand in order:
        if cand in columns:
            return cand
    near = difflib.get_close_matches(name, list(columns), n=1)
    hint = f"did you mean {near[0]!r}?" if near else "`sqlite3 DB '.schema runs'` lists them"
    raise UsageError(f"{option} {name!r}: no such column in the store; {hint}")


_COND = re.compile(r"^\s*([A-Za-z_][A-Za-z0-9_.\[\]]*)\s*(==|!=|<=|>=|=|<|>)\s*(.*?)\s*$")
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


def parse_where(text: str, columns: Sequence[str], *,
                params_first: bool = False) -> tuple[str, list[Any]]:
    """One ``--where`` condition as SQL with ``?`` parameters (see the module's docstring);
    ``params_first``: as :func:`resolve`."""
    m = _COND.match(text)
    if m is None:
        raise UsageError(f"--where {text!r}: expected NAME=VALUE, NAME!=VALUE, NAME<VALUE, "
                         "NAME<=VALUE, NAME>VALUE or NAME>=VALUE")
    name, op, raw = m.groups()
    col = quote(resolve(name, columns, option="--where", params_first=params_first))
    op = "=" if op == "==" else op
    if raw.lower() == "null":
        if op not in ("=", "!="):
            raise UsageError(f"--where {text!r}: null compares with = or != only")
        return f"{col} IS {'NOT ' if op == '!=' else ''}NULL", []
    value: Any
    if len(raw) >= 2 and raw[0] == raw[-1] and raw[0] in "'\"":
        value = raw[1:-1]
    elif raw.lower() in ("true", "false"):
        value = int(raw.lower() == "true")
    elif _NUMBER.match(raw):
        try:  # a whole number by the one parser: within the 64 bits SQLite compares
            value = float(raw) if any(c in raw for c in ".eE") else parse_int(raw)
        except ValueError:
            raise UsageError(f"--where {text!r}: {raw[:30]}: expected a whole number within "
                             "the 64 bits SQLite holds") from None
    else:
        value = raw
    return f"{col} {op} ?", [value]


# --- reading and grouping ---------------------------------------------------------------------


def _select(store: Store, status: str, where: Sequence[str]) -> list[dict[str, Any]]:
    clauses, values = ["status = ?"], [status]
    for w in where:
        # A failed job has no result: its conditions read its parameters where they can.
        sql, vals = parse_where(w, store.columns, params_first=status == FAILED)
        clauses.append(sql)
        values += vals
    store.conn.row_factory = sqlite3.Row
    try:
        cur = store.conn.execute(f"SELECT * FROM runs WHERE {' AND '.join(clauses)} "
                                 "ORDER BY job_index, job_key", values)
        return [dict(r) for r in cur]
    finally:
        store.conn.row_factory = None


def _check_numbers(rows: list[dict[str, Any]], measures: Sequence[str], store: Path) -> None:
    """Every value of a measure a number or NULL: SQLite keeps text in a REAL column as
    text, which a damaged store or another program's may hold. :class:`StoreError` naming
    the store, the job and the column."""
    for r in rows:
        for m in measures:
            v = r.get(m)
            if v is not None and (isinstance(v, (str, bytes)) or not isinstance(v, (int, float))):
                raise StoreError(f"{store}: not a robosim store: job {r.get('job_index')}: {m}: "
                                 f"{str(v)[:30]!r} is not a number (a damaged store, or one "
                                 "another program wrote)")


def default_group(store: Store, rows: list[dict[str, Any]]) -> list[str]:
    """Rule, controller, world, and each ``set`` parameter taking more than one value."""
    keys = [k for k in DEFAULT_GROUP if k in store.columns]
    fixed = {param_column(k) for k in ("world", "controller", "rule", "seed")}
    for col in store.columns:
        # A BARN or Moving AI source's own parameters go with its worlds: not a setting swept.
        if col.startswith("p_") and col not in fixed \
                and not col.startswith(("p_barn_", "p_movingai_")):
            if len({r.get(col) for r in rows}) > 1:
                keys.append(col)
    return keys


def summarise(rows: list[dict[str, Any]], keys: Sequence[str],
              measures: Sequence[str]) -> list[dict[str, Any]]:
    """One dict per group of ``rows`` (by the values of ``keys``, in the order groups first
    appear): the keys' values, ``n`` and, per measure, ``<m>_mean``, ``<m>_ci_lo``,
    ``<m>_ci_hi`` (NaN where undefined)."""
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(k) for k in keys), []).append(r)
    out = []
    for values, members in groups.items():
        g: dict[str, Any] = dict(zip(keys, values, strict=True))
        g["n"] = len(members)
        for m in measures:
            ci = mean_ci(r.get(m) for r in members)
            g[f"{m}_mean"], g[f"{m}_ci_lo"], g[f"{m}_ci_hi"] = ci["mean"], ci["lo"], ci["hi"]
        out.append(g)
    return out


def _fmt(v: float) -> str:
    if not math.isfinite(v):
        return "-"
    return f"{v:.3f}" if abs(v) < 1000 else f"{v:.0f}"


#: The widest line of a text table, characters: the tables of ``report`` and ``compare`` split
#: their measures into blocks of columns that fit, the group's keys repeated on each block.
TABLE_WIDTH = 100
_GAP = "  "


def _shorten(text: str, width: int) -> str:
    # From the left: a world's path or name differs at its end.
    return text if len(text) <= width else "…" + text[len(text) - width + 1:]


def fit_columns(head: Sequence[str], body: Sequence[Sequence[str]], *, keys: int,
                align: str = "<", indent: str = "", width: int = TABLE_WIDTH) -> list[str]:
    """The table ``head`` over ``body`` as lines of at most ``width`` characters: the first
    ``keys`` columns (left-aligned) begin every line; the other columns (aligned by ``align``,
    ``"<"`` or ``">"``) go in as many blocks as it takes, a blank line between blocks. Key
    cells too wide to leave room for the widest other column are shortened from the left
    (``…``)."""
    n = len(head)
    widths = [max([len(head[k]), *(len(r[k]) for r in body)]) for k in range(n)]
    room = width - len(indent) - (max(widths[keys:]) + len(_GAP) if n > keys else 0)

    def key_span() -> int:
        return sum(widths[:keys]) + len(_GAP) * max(0, keys - 1)

    while keys and key_span() > room and max(widths[:keys]) > 4:
        k = max(range(keys), key=lambda c: widths[c])
        widths[k] -= 1
    blocks: list[list[int]] = []
    used = len(indent) + key_span()
    for c in range(keys, n):
        if not blocks or used + len(_GAP) + widths[c] > width:
            blocks.append([])
            used = len(indent) + key_span()
        blocks[-1].append(c)
        used += len(_GAP) + widths[c]

    def line(cells: Sequence[str], cols: list[int]) -> str:
        parts = [_shorten(cells[k], widths[k]).ljust(widths[k]) for k in range(keys)]
        parts += [f"{cells[c]:{align}{widths[c]}}" for c in cols]
        return (indent + _GAP.join(parts)).rstrip()

    out: list[str] = []
    for b, cols in enumerate(blocks or [[]]):
        if b:
            out.append("")
        out.append(line(head, cols))
        out += [line(row, cols) for row in body]
    return out


def format_table(groups: list[dict[str, Any]], keys: Sequence[str],
                 measures: Sequence[str]) -> str:
    """A plain text table: the group keys, ``n``, and ``mean ± half-width`` per measure, in
    blocks of columns within :data:`TABLE_WIDTH` (:func:`fit_columns`)."""
    head = [*keys, "n", *measures]
    body = []
    for g in groups:
        cells = ["" if g[k] is None else str(g[k]) for k in keys] + [str(g["n"])]
        for m in measures:
            mean, lo, hi = g[f"{m}_mean"], g[f"{m}_ci_lo"], g[f"{m}_ci_hi"]
            half = "" if not math.isfinite(lo) else f" ± {_fmt((hi - lo) / 2)}"
            cells.append(_fmt(mean) + half)
        body.append(cells)
    return "\n".join(fit_columns(head, body, keys=len(keys) + 1))


def _json_ready(d: dict[str, Any]) -> dict[str, Any]:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in d.items()}


def to_csv(groups: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    if groups:
        w = csv.DictWriter(buf, fieldnames=list(groups[0]), lineterminator="\n")
        w.writeheader()
        for g in groups:
            w.writerow({k: "" if v is None else v for k, v in _json_ready(g).items()})
    return buf.getvalue()


def _need_matplotlib():
    """:mod:`robosim.viz.plots`, or the one-line ``UsageError`` when matplotlib is missing
    (asked of matplotlib itself: the plots module may be loaded already)."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise UsageError("--plot needs matplotlib: pip install 'robosim-dsmt[plot]'") from None
    from robosim.viz import plots

    return plots


def plot(groups: list[dict[str, Any]], keys: Sequence[str], measures: Sequence[str],
         folder: Path) -> list[Path]:
    """One bar chart per measure (the groups' means with their 95% intervals) as
    ``folder/<measure>.png``; the files written."""
    plots = _need_matplotlib()
    folder.mkdir(parents=True, exist_ok=True)
    labels = [", ".join(str(g[k]) for k in keys) or "all" for g in groups]
    written = []
    for m in measures:
        means = [g[f"{m}_mean"] for g in groups]
        err = [[0.0 if not math.isfinite(g[f"{m}_ci_lo"]) else g[f"{m}_mean"] - g[f"{m}_ci_lo"]
                for g in groups],
               [0.0 if not math.isfinite(g[f"{m}_ci_hi"]) else g[f"{m}_ci_hi"] - g[f"{m}_mean"]
                for g in groups]]
        fig = plots.Figure(figsize=(max(4.0, 0.6 * len(groups) + 2), 4.0))
        ax = fig.subplots()
        ax.bar(range(len(groups)), [0.0 if not math.isfinite(v) else v for v in means],
               yerr=err, capsize=3, color="#4c72b0")
        ax.set_xticks(range(len(groups)), labels, rotation=45, ha="right", fontsize=7)
        ax.set_ylabel(m)
        ax.set_title(f"{m}: mean and 95% CI over seeds")
        fig.tight_layout()
        path = folder / f"{m}.png"
        plots.save_png(fig, path, dpi=100)
        written.append(path)
    return written


def report_command(*, store: Path, group_by: str | None = None, where: Sequence[str] = (),
                   output: str = "text", plot_dir: Path | None = None) -> int:
    """``robosim report``: the store ``store`` grouped by ``group_by`` (comma-separated names;
    ``None``: :func:`default_group`), its rows filtered by the ``where`` conditions, printed as
    ``output`` says (``"text"``, ``"csv"`` or ``"json"``), a figure per measure written to
    ``plot_dir`` if given. See the module's docstring. Exit 2 on a bad store, name or
    condition, before printing anything."""
    if output not in OUTPUTS:
        raise ValueError(f"output: expected one of {OUTPUTS}, got {output!r}")
    if plot_dir is not None:
        _need_matplotlib()  # say so before reading anything
        if plot_dir.exists() and not plot_dir.is_dir():
            raise UsageError(f"--plot {plot_dir}: not a folder")
    with Store(store, readonly=True, option="report:") as db:
        rows = _select(db, OK, where)
        failed = _select(db, FAILED, where)
        if group_by:
            keys = [resolve(k.strip(), db.columns, option="--group-by")
                    for k in group_by.split(",") if k.strip()]
        else:
            keys = default_group(db, rows)
        names = list(MEASURES)
        if any(r.get("ghost_rate") is not None or r.get("mover_collisions") for r in rows):
            names += DYNAMIC_MEASURES
        measures = [m for m in names if m in db.columns
                    and any(r.get(m) is not None for r in rows)]
        _check_numbers(rows, measures, store)
        groups = summarise(rows, keys, measures)
        # A damaged params column is named with its row (the store's reader), not a bug.
        fails = [{"job_key": r["job_key"], "params": db._json(r["params"], "params",
                                                               r["job_key"]),
                  "error": r["error"], "worker": r["worker"]} for r in failed]
    if plot_dir is not None and groups:
        from robosim.outputs import check_target

        for m in measures:  # every figure's target, before a line is printed
            check_target(plot_dir / f"{m}.png", "--plot")
    if output == "json":
        print(json.dumps({"store": str(store), "group_by": keys, "measures": measures,
                          "groups": [_json_ready(g) for g in groups], "failed": fails}))
    elif output == "csv":
        sys.stdout.write(to_csv(groups))
        if fails:
            print(f"robosim report: {len(fails)} failed jobs (not in the CSV; the table or "
                  "--json lists them)", file=sys.stderr)
    else:
        print(f"{len(rows)} runs in {len(groups)} groups; mean ± half-width of the 95% "
              "t interval over each group's runs")
        print(format_table(groups, keys, measures) if groups else "(no runs)")
        if fails:
            print(f"\nfailed jobs ({len(fails)}; `robosim sweep SPEC --store DB "
                  "--retry-failed` runs them again):")
            for f in fails:
                p = f["params"]
                what = (f"  {f['job_key'][:12]}  {p.get('world')} controller "
                        f"{p.get('controller')} rule {p.get('rule')} seed {p.get('seed')}:")
                print(textwrap.fill(what, TABLE_WIDTH, subsequent_indent="    "))
                print(textwrap.fill(str(f["error"]), TABLE_WIDTH, initial_indent="    ",
                                    subsequent_indent="    "))
    if plot_dir is not None and groups:
        for path in plot(groups, keys, measures, plot_dir):
            print(f"wrote {path}", file=sys.stderr)
    return 0
