"""A batch's results as a columnar store: DIR/results/part-NNNNNN.parquet, a row per run, written
as the runs finish (the rows of the last second, at most FLUSH_ROWS, in one part; a part is written
to a temporary name and renamed, so a part is whole or absent). Columns:

    id, base, status, passed, reason, wall_s, log_kept  the run (whether its log was kept)
    swept.<key>                                         each swept value (a number, a string, a bool;
                                                        JSON text, field metadata json=1, for a list)
    check.<check>, margin.<check>, why.<check>,         its verdict (pass / fail / skip), margin,
    first.<check>                                       why it failed, first violation [s]
    metric.<metric>                                     each metric

Any Parquet reader takes it (pyarrow, pandas, DuckDB, polars: `SELECT * FROM 'DIR/results/*.parquet'`).
A run is in the store once: the batch adds a run when it finishes; a resumed batch first adds the
finished runs whose summaries (DIR/<id>.json, written before) a crash kept out of it, and skips the
runs the store has; a run that ran again (--force) is read from its latest part.
"""
from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

from ..errors import UserError

FLUSH_S = 1.0        # [s] at most this long between a run's end and its row on disk
FLUSH_ROWS = 1000    # rows in one part at most
FOLDER = "results"


def _scalar(v) -> bool:
    return v is None or isinstance(v, (bool, int, float, str))


def _float(v):
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


def flatten(summary: dict) -> dict:
    """A run's summary (batch.summarize) as one flat row of the store's columns."""
    row = {"id": summary["id"], "base": summary.get("base"), "status": summary.get("status"),
           "passed": bool(summary.get("passed")), "reason": summary.get("reason"), "wall_s": _float(summary.get("wall_s")),
           "log_kept": summary.get("log_kept")}
    for k, v in summary.get("swept", {}).items():
        row[f"swept.{k}"] = v
    for c, verdict in summary.get("checks", {}).items():
        row[f"check.{c}"] = verdict
        row[f"margin.{c}"] = _float(summary.get("margins", {}).get(c))
    for c, why in summary.get("why", {}).items():
        row[f"why.{c}"] = why
    for c, t in summary.get("first", {}).items():
        row[f"first.{c}"] = _float(t)
    for m, v in summary.get("metrics", {}).items():
        row[f"metric.{m}"] = _float(v)
    return row


def unflatten(row: dict) -> dict:
    """The summary a row was made of (flatten's inverse; an int among floats of one swept key reads
    back as a float)."""
    s: dict = {"id": row["id"], "base": row.get("base"), "status": row.get("status"), "passed": bool(row.get("passed")),
               "swept": {}, "checks": {}, "margins": {}, "why": {}, "first": {}, "metrics": {}}
    for key in ("reason", "wall_s", "log_kept"):
        if row.get(key) is not None:
            s[key] = row[key]
    for col, v in row.items():
        group, _, name = col.partition(".")
        if not name:
            continue
        if group == "swept":
            s["swept"][name] = v
        elif group == "check" and v is not None:
            s["checks"][name] = v
            s["margins"][name] = row.get(f"margin.{name}")
        elif group in ("why", "first", "metric") and v is not None:
            s["metrics" if group == "metric" else group][name] = v
    return s


def _json_text(values: list) -> tuple[list, dict]:
    return [None if v is None else json.dumps(v) for v in values], {"json": "1"}


def _column(name: str, values: list):
    """(a pyarrow array of one column's values, its field metadata): a swept key whose values are not
    all scalars, or are scalars of mixed types, as JSON text (metadata json=1); ints among floats as
    floats."""
    import pyarrow as pa

    meta = None
    if name.startswith("swept.") and not all(_scalar(v) for v in values):
        values, meta = _json_text(values)
    elif {type(v) for v in values if v is not None} == {int, float}:
        values = [None if v is None else float(v) for v in values]
    try:
        return pa.array(values), meta
    except (pa.ArrowInvalid, pa.ArrowTypeError):  # e.g. a number and a string under one key
        values, meta = _json_text(values)
        return pa.array(values), meta


def _table(rows: list[dict]):
    """The rows as one pyarrow table: a column per key met in any row (null where a row lacks it)."""
    import pyarrow as pa

    names = list(dict.fromkeys(k for r in rows for k in r))
    arrays, fields = [], []
    for name in names:
        arr, meta = _column(name, [r.get(name) for r in rows])
        arrays.append(arr)
        fields.append(pa.field(name, arr.type, metadata=meta))
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields))


def _decoded(table) -> list[dict]:
    """The table's rows as dicts, its JSON columns decoded and its absent values left out."""
    rows = table.to_pylist()
    json_cols = [f.name for f in table.schema if f.metadata and f.metadata.get(b"json") == b"1"]
    for r in rows:
        for c in json_cols:
            if r.get(c) is not None:
                r[c] = json.loads(r[c])
        for c in [c for c, v in r.items() if v is None and c.startswith("swept.")]:
            del r[c]
    return rows


class ResultStore:
    """The store of one batch folder: add runs as they finish, read every run's latest summary."""

    def __init__(self, out_dir: Path):
        self.dir = Path(out_dir) / FOLDER
        if self.dir.is_symlink() or (self.dir.exists() and not self.dir.is_dir()):
            raise UserError("the batch's results folder is a symlink or not a folder: refused (it would write "
                            "elsewhere)", file=str(self.dir))
        self.pending: list[dict] = []
        self.last_flush = time.monotonic()

    def parts(self) -> list[Path]:
        """The store's parts, oldest first (a part left half written by a crash has a .tmp name: not one)."""
        return sorted(p for p in self.dir.glob("part-*.parquet") if not p.is_symlink() and p.is_file())

    def add(self, summary: dict) -> None:
        """A finished run's summary: on disk within FLUSH_S (or FLUSH_ROWS rows)."""
        self.pending.append(flatten(summary))
        if len(self.pending) >= FLUSH_ROWS or time.monotonic() - self.last_flush >= FLUSH_S:
            self.flush()

    def flush(self) -> None:
        """Write the pending rows as a new part (atomically: a temporary name, then renamed)."""
        import pyarrow.parquet as pq

        self.last_flush = time.monotonic()
        if not self.pending:
            return
        self.dir.mkdir(parents=True, exist_ok=True)
        parts = self.parts()
        number = int(parts[-1].stem.split("-")[1]) + 1 if parts else 0
        path = self.dir / f"part-{number:06d}.parquet"
        tmp = path.with_suffix(".parquet.tmp")
        pq.write_table(_table(self.pending), tmp)
        os.replace(tmp, path)
        self.pending = []

    def rows(self) -> list[dict]:
        """Every row of every part, oldest first (a run that ran again appears again)."""
        import pyarrow.parquet as pq

        out = []
        for p in self.parts():
            try:
                rows = _decoded(pq.read_table(p))
            except (OSError, ValueError) as exc:  # a part that is not Parquet (edited, or not ours)
                raise UserError(f"not a part of a batch's results ({type(exc).__name__}: {str(exc)[:120]})",
                                file=str(p)) from None
            if any(not isinstance(r.get("id"), str) or not isinstance(r.get("status"), str) for r in rows):
                raise UserError("not a part of a batch's results: a row without a run id or status", file=str(p))
            out += rows
        return out

    def summaries(self) -> dict[str, dict]:
        """Each run's latest summary by id."""
        return {r["id"]: unflatten(r) for r in self.rows()}

    def clear(self) -> None:
        """Remove every part (a batch run again from scratch, --force)."""
        for p in self.parts() + sorted(self.dir.glob("part-*.parquet.tmp")):
            p.unlink()

    def compact(self) -> None:
        """Every run's latest row in one part (written before the old parts are removed: a crash in
        between leaves the same rows twice, read once)."""
        parts = self.parts()
        if len(parts) <= 1:
            return
        self.pending = [flatten(s) for s in self.summaries().values()]
        self.flush()
        for p in parts:
            p.unlink()
