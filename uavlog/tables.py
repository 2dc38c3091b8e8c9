"""Archives as Arrow tables: one row per run, per run × approach, per recheck disagreement.

What pandas, polars and DuckDB read (``docs/tables.md``). A campaign archive gives
``runs`` and ``approaches``; a recheck result archive (``X.recheck.mcap``) gives
``disagreements``. Runs are streamed (one in memory at a time, see
:func:`uavlog.archive.read_runs`) into record batches of :data:`BATCH_RUNS` runs, so
:func:`write_tables` keeps memory flat however long the campaign; :func:`tables`
collects the same batches into in-memory tables.

The approach columns are the rows :func:`uavlog.rows.approach_rows` makes for ``diff`` and
``report``, so a success rate computed from the tables is the report's by construction
of the same numbers, not of a second reading of the archive.

Examples
--------
>>> t = tables("campaign.mcap")                                       # doctest: +SKIP
>>> t["approaches"].group_by(["group", "approach"]).aggregate([("rounding_safety", "mean")])  # doctest: +SKIP
"""

from __future__ import annotations

import functools
import json
import os
import struct
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .errors import ArchiveError
from .rows import VERDICT_COLUMNS, approach_rows

if TYPE_CHECKING:
    import pyarrow as pa

__all__ = ["RUNS_SCHEMA", "APPROACHES_SCHEMA", "DISAGREEMENTS_SCHEMA", "SCHEMAS", "FORMATS", "BATCH_RUNS",
           "tables", "run_batches", "disagreement_batches", "archive_batches", "write_tables", "is_recheck_archive",
           "approach_driver"]

#: Runs per record batch (and per Parquet row group of ``runs``).
BATCH_RUNS = 500
#: What :func:`write_tables` writes.
FORMATS = ("parquet", "csv")


@functools.cache
def _schemas() -> dict[str, "pa.Schema"]:
    """``RUNS_SCHEMA``, ``APPROACHES_SCHEMA``, ``DISAGREEMENTS_SCHEMA`` by table name, built on first use.

    pyarrow is imported here, not with the module: ``import uavlog`` (every command) does not
    pay for it, only work that makes tables.
    """
    import pyarrow as pa

    _F64, _I64, _STR, _BOOL = pa.float64(), pa.int64(), pa.string(), pa.bool_()

    #: One row per run. ``size`` is the side of a random grid (``None`` for a map), ``map``
    #: the map's name (``None`` for a random grid); ``width``/``height`` are always set.
    #: ``group`` is the report's group (``30x30``, or the campaign's map group).
    RUNS_SCHEMA = pa.schema([
        ("run_index", _I64), ("run_id", _STR), ("group", _STR),
        ("env_kind", _STR), ("size", _I64), ("map", _STR), ("width", _I64), ("height", _I64),
        ("env_seed", _I64), ("density", _F64), ("altitude", _I64), ("buffer", _I64),
        ("algorithm", _STR), ("kg", _F64), ("kh", _F64), ("ke", _F64), ("risk", _STR),
        ("start_x", _I64), ("start_y", _I64), ("goal_x", _I64), ("goal_y", _I64),
        ("found", _BOOL), ("length", _F64), ("cost", _F64), ("expanded", _I64), ("los_checks", _I64),
        ("runtime_s", _F64),
    ])

    #: One row per run × approach (no rows for a run without a path). The four verdicts
    #: (:data:`uavlog.rows.VERDICT_COLUMNS`) are booleans; ``driver`` is the validator that
    #: drove an adaptive approach (``None`` for the fixed ones).
    APPROACHES_SCHEMA = pa.schema([
        ("run_index", _I64), ("run_id", _STR), ("group", _STR), ("algorithm", _STR), ("risk", _STR),
        ("approach", _STR), ("driver", _STR),
        *((name, _BOOL) for name, _ in VERDICT_COLUMNS),
        ("length", _F64), ("max_curvature", _F64), ("heading_change", _F64), ("max_deviation", _F64),
        ("clearance_safety", _F64), ("clearance", _F64), ("iterations", _I64), ("converged", _BOOL),
    ])

    #: One row per contact interval of a recheck disagreement (``disagreement`` numbers the
    #: disagreement in its archive; one without a contact interval, a false positive, has one
    #: row with null contact columns). ``cell_x``/``cell_y`` is the first forbidden cell whose
    #: closed square holds the contact point, ``cells`` every such cell as ``x,y`` pairs.
    DISAGREEMENTS_SCHEMA = pa.schema([
        ("disagreement", _I64), ("run_index", _I64), ("run_id", _STR), ("approach", _STR), ("safety", _BOOL),
        ("outcome", _STR), ("clearance", _F64), ("archived_exact_ok", _BOOL),
        ("piece", _I64), ("t_start", _F64), ("t_end", _F64), ("sample_before", _I64), ("sample_after", _I64),
        ("contact_x", _F64), ("contact_y", _F64), ("cell_x", _I64), ("cell_y", _I64), ("cells", _STR),
    ])

    return {"runs": RUNS_SCHEMA, "approaches": APPROACHES_SCHEMA, "disagreements": DISAGREEMENTS_SCHEMA}


_SCHEMA_NAMES = {"RUNS_SCHEMA": "runs", "APPROACHES_SCHEMA": "approaches", "DISAGREEMENTS_SCHEMA": "disagreements"}


def __getattr__(name: str) -> Any:  # the schemas and SCHEMAS, as module attributes (PEP 562)
    if name == "SCHEMAS":
        return _schemas()
    if name in _SCHEMA_NAMES:
        return _schemas()[_SCHEMA_NAMES[name]]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def approach_driver(trajectory: Any) -> str | None:
    """The validator that drove an adaptive approach's tightening, ``None`` for a fixed approach.

    Every trajectory carries its driver (archives of formats 1 and 2, which named it only in the
    approach label ``adaptive_corner_exact``, are read as their ``(approach, driver)`` pairs).
    """
    return trajectory.driver


def _run_row(run: Any, index: int) -> dict[str, Any]:
    src = run.env.source or {}
    h, w = run.env.shape
    res = run.search
    random = src.get("kind") == "random"
    seed = src.get("seed")
    return {
        "run_index": index, "run_id": run.run_id,
        "group": run.config.get("group") or f"{w}x{h}",
        "env_kind": src.get("kind"), "size": int(w) if random and w == h else None,
        "map": src.get("map"), "width": int(w), "height": int(h),
        "env_seed": int(seed) if isinstance(seed, int) else None,
        "density": float(src["density"]) if isinstance(src.get("density"), (int, float)) else None,
        "altitude": int(run.env.altitude), "buffer": int(run.env.buffer),
        "algorithm": run.algorithm, "kg": float(run.weights[0]), "kh": float(run.weights[1]),
        "ke": float(run.weights[2]), "risk": run.risk,
        "start_x": int(run.start[0]), "start_y": int(run.start[1]),
        "goal_x": int(run.goal[0]), "goal_y": int(run.goal[1]),
        "found": bool(res.found), "length": float(res.length), "cost": float(res.cost),
        "expanded": int(res.expanded), "los_checks": int(res.los_checks), "runtime_s": float(res.runtime_s),
    }


def _approach_rows(run: Any, index: int) -> Iterator[dict[str, Any]]:
    for rec, row in zip(run.approaches, approach_rows(run)):
        yield {**row, "run_index": index, "driver": approach_driver(rec.trajectory)}


def _batch(name: str, rows: list[dict[str, Any]]) -> pa.RecordBatch:
    import pyarrow as pa

    return pa.RecordBatch.from_pylist(rows, schema=_schemas()[name])


def run_batches(runs: Iterable[Any], *, batch_runs: int = BATCH_RUNS) -> Iterator[tuple[str, pa.RecordBatch]]:
    """``("runs" | "approaches", batch)`` pairs for a stream of runs, :data:`BATCH_RUNS` runs a batch.

    Each table's first batch comes out even when empty, so a reader always learns both schemas.
    """
    if batch_runs < 1:
        raise ValueError(f"batch_runs: expected a positive int, got {batch_runs!r}")
    rows: dict[str, list[dict[str, Any]]] = {"runs": [], "approaches": []}
    sent = False
    for index, run in enumerate(runs):
        rows["runs"].append(_run_row(run, index))
        rows["approaches"].extend(_approach_rows(run, index))
        if len(rows["runs"]) >= batch_runs:
            for name in rows:
                yield name, _batch(name, rows[name])
                rows[name] = []
            sent = True
    if rows["runs"] or not sent:
        for name in rows:
            yield name, _batch(name, rows[name])


def _disagreement_rows(k: int, d: dict[str, Any]) -> Iterator[dict[str, Any]]:
    head = {"disagreement": k, "run_index": d.get("run_index"), "run_id": d["run_id"], "approach": d["approach"],
            "safety": d["safety"], "outcome": d["outcome"], "clearance": d.get("clearance"),
            "archived_exact_ok": d.get("archived_exact_ok")}
    intervals = d.get("intervals") or []
    if not intervals:
        yield head
        return
    around = d.get("interval_samples") or [[None, None]] * len(intervals)
    contacts = d.get("contacts") or [[None, None]] * len(intervals)
    cells = d.get("contact_cells") or [[] for _ in intervals]
    for (piece, t0, t1), (i, j), (x, y), on in zip(intervals, around, contacts, cells):
        first = on[0] if on else (None, None)
        yield {**head, "piece": int(piece), "t_start": t0, "t_end": t1,
               "sample_before": None if i is None or i < 0 else i, "sample_after": None if j is None or j < 0 else j,
               "contact_x": x, "contact_y": y, "cell_x": first[0], "cell_y": first[1],
               "cells": " ".join(f"{cx},{cy}" for cx, cy in on)}


def disagreement_batches(path: str | os.PathLike, *, batch_rows: int = 4096) -> Iterator[tuple[str, pa.RecordBatch]]:
    """``("disagreements", batch)`` pairs of a recheck result archive, streamed message by message."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    from .recheck import RECHECK_TOPICS

    topic = next(t for t in RECHECK_TOPICS if t.endswith("/disagreement"))
    rows: list[dict[str, Any]] = []
    sent = False
    with open(path, "rb") as f:
        messages = make_reader(f).iter_messages(topics=[topic], log_time_order=True)
        k = 0
        while True:
            try:
                item = next(messages, None)
                if item is None:
                    break
                rows.extend(_disagreement_rows(k, json.loads(item[2].data)))
            except (McapError, ValueError, KeyError, TypeError, struct.error) as exc:
                raise ArchiveError(f"{path}: unreadable recheck archive (disagreement {k}): {exc}") from None
            k += 1
            if len(rows) >= batch_rows:
                yield "disagreements", _batch("disagreements", rows)
                rows, sent = [], True
    if rows or not sent:
        yield "disagreements", _batch("disagreements", rows)


def is_recheck_archive(path: str | os.PathLike) -> bool:
    """Whether ``path`` is a recheck result archive (its MCAP header names ``uavlog/recheck-N``)."""
    from mcap.records import Header
    from mcap.stream_reader import StreamReader

    with open(path, "rb") as f:
        for rec in StreamReader(f, skip_magic=False).records:
            return isinstance(rec, Header) and rec.library.startswith("uavlog/recheck-")
    return False


def archive_batches(path: str | os.PathLike, *, runs: Iterable[Any] | None = None) -> Iterator[tuple[str, pa.RecordBatch]]:
    """The batches of an archive: disagreements of a recheck archive, else runs and approaches.

    ``runs``: the archive's runs when the caller streams them itself (the CLI does, for its
    progress line and truncation handling); default :func:`uavlog.archive.read_runs`.
    """
    if is_recheck_archive(path):
        return disagreement_batches(path)
    if runs is None:
        from .archive import read_runs

        runs = read_runs(path)
    return run_batches(runs)


def tables(path: str | os.PathLike) -> dict[str, pa.Table]:
    """The archive's tables as Arrow: ``{"runs", "approaches"}``, or ``{"disagreements"}`` of a recheck archive.

    Raises what :func:`uavlog.archive.read_runs` raises (a damaged or truncated archive).
    """
    parts: dict[str, list[pa.RecordBatch]] = {}
    for name, batch in archive_batches(path):
        parts.setdefault(name, []).append(batch)
    import pyarrow as pa

    return {name: pa.Table.from_batches(b, schema=_schemas()[name]) for name, b in parts.items()}


class _Sink:
    """One table's file, written batch by batch to ``NAME.EXT.partial`` and renamed when closed whole."""

    def __init__(self, out: Path, name: str, fmt: str) -> None:
        self.path = out / f"{name}.{fmt}"
        self.tmp = out / f"{name}.{fmt}.partial"
        schema = _schemas()[name]
        if fmt == "parquet":
            import pyarrow.parquet as pq

            self.writer = pq.ParquetWriter(self.tmp, schema, compression="zstd")
        else:
            import pyarrow.csv as pcsv

            self.writer = pcsv.CSVWriter(self.tmp, schema)
        self.rows = 0

    def write(self, batch: pa.RecordBatch) -> None:
        self.writer.write_batch(batch)
        self.rows += batch.num_rows

    def close(self, keep: bool) -> None:
        self.writer.close()
        if keep:
            os.replace(self.tmp, self.path)
        else:
            self.tmp.unlink(missing_ok=True)


def write_tables(path: str | os.PathLike, out_dir: str | os.PathLike, *, format: str = "parquet",
                 runs: Iterable[Any] | None = None) -> dict[str, tuple[Path, int]]:
    """Stream an archive's tables to ``out_dir/<table>.<format>``; returns ``{table: (path, rows)}``.

    Each file is written to ``<table>.<format>.partial`` and renamed once whole, so a
    failure leaves the files that were there before untouched and no partial file behind.
    ``runs`` as in :func:`archive_batches`. A truncated archive (``runs`` that stop
    early without raising) gives the tables of the runs read.
    """
    if format not in FORMATS:
        raise ValueError(f"format: expected one of {FORMATS}, got {format!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sinks: dict[str, _Sink] = {}
    ok = False
    try:
        for name, batch in archive_batches(path, runs=runs):
            sink = sinks.get(name)
            if sink is None:
                sink = sinks[name] = _Sink(out, name, format)
            sink.write(batch)
        ok = True
    finally:
        for sink in sinks.values():
            sink.close(ok)
    return {name: (s.path, s.rows) for name, s in sinks.items()}
