"""Re-check archived trajectories with the exact validator, beside the archived rounding verdicts.

The audit of the paper's rounding validator (§4.4): for every run of an archive the
exact validator is run afresh on the *archived* trajectories in the *archived*
environment (never a regenerated one), and its verdict is put beside the rounding
verdict stored in the archive. A collision is the "positive" a validator detects, so:

* **false negative**: the rounding validator passed a trajectory that really meets a
  forbidden square (the dangerous case);
* **false positive**: it failed one that is really clear. Under the closed-square
  geometry these cannot happen with honest verdicts (``planners.validate``): the rounded
  cell of a sample contains the sample. They are still counted, so a tampered or
  foreign archive shows up.

Rates (per approach and safety setting): ``false_negative_rate`` = FN / (trajectories the
exact validator fails), ``false_positive_rate`` = FP / (trajectories it passes), and
``unsafe_pass_rate`` = FN / (trajectories the rounding validator passes) — the share of
approved trajectories that collide. The source archive is only read; the result is
written to its own MCAP (:func:`write_recheck_archive`), which references the source
by path, size and sha256.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from planners.compare import OUTCOMES

from .archive import McapWriter
from .codec import strict_json
from .integrity import SEAL, unseal

__all__ = [
    "Disagreement", "RecheckResult", "recheck", "recheck_run", "file_digest",
    "write_recheck_archive", "read_recheck_archive", "RECHECK_SCHEMA_VERSION", "RECHECK_TOPICS", "contact_cells",
    "validator_fingerprint", "stored_result", "StaleResult",
]

#: How far (cells) a contact point may lie outside a square and still be "on" it (the
#: exact validator inflates squares by 1e-9; this only has to be larger).
_ON_SQUARE = 1e-6


@dataclass(frozen=True, eq=False)
class Disagreement:
    """One trajectory on which the two validators disagree.

    Attributes
    ----------
    run_id, run_index : the run, and its position in the source archive (0-based).
    approach, safety : the trajectory and the safety setting both verdicts used.
    outcome : ``"false_negative"`` or ``"false_positive"``.
    sample_indices, sample_points : the samples whose rounded class and true class differ
        (empty when the collision lies entirely between samples).
    rounding_failing : the samples the archived rounding verdict fails.
    intervals : the exact contact intervals ``[piece, t_start, t_end]``.
    interval_samples : per interval, ``[i, j]``: the last sample at or before the
        interval's start and the first at or after its end (the collision lies between
        samples ``i`` and ``j``; ``-1`` when there is none on that side).
    contacts : the exact contact points (the curve at the middle of each interval).
    contact_cells : per contact, the forbidden cells ``[x, y]`` (outside ones included)
        whose closed squares hold it.
    clearance : the exact minimum clearance (0.0 in contact).
    archived_exact_ok : the exact verdict stored in the archive (``None`` if there is none).
    """

    run_id: str
    run_index: int
    approach: str
    safety: bool
    outcome: str
    sample_indices: list[int]
    sample_points: list[list[float]]
    rounding_failing: list[int]
    intervals: list[list[float]]
    interval_samples: list[list[int]]
    contacts: list[list[float]]
    contact_cells: list[list[list[int]]]
    clearance: float
    archived_exact_ok: bool | None

    def where(self) -> str:
        """A short human description of the location: pieces, parameters, samples, cells."""
        parts = []
        for (piece, t0, t1), (i, j), p, cells in zip(self.intervals, self.interval_samples, self.contacts,
                                                     self.contact_cells):
            t = f"t={t0:.4f}" if abs(t1 - t0) < 1e-6 else f"t in [{t0:.4f}, {t1:.4f}]"
            on = ", ".join(f"({x},{y})" for x, y in cells) or "?"
            if j - i > 1 or j < 0:
                k = f"at sample {i + 1}" if j == i + 2 else f"at samples {i + 1}..{(j if j >= 0 else 0) - 1}"
                if j < 0:
                    k = f"from sample {i + 1} on"
            else:
                k = f"between samples {i} and {j}"
            parts.append(f"piece {int(piece)} {t} {k}, at ({p[0]:.4f}, {p[1]:.4f}) on cell {on}")
        if not parts and self.sample_indices:
            parts.append("samples " + ", ".join(map(str, self.sample_indices[:8])))
        return "; ".join(parts) or "-"

    def to_dict(self) -> dict[str, Any]:
        return {
            "run_id": self.run_id, "run_index": self.run_index, "approach": self.approach, "safety": self.safety,
            "outcome": self.outcome, "sample_indices": self.sample_indices, "sample_points": self.sample_points,
            "rounding_failing": self.rounding_failing, "intervals": self.intervals,
            "interval_samples": self.interval_samples, "contacts": self.contacts, "contact_cells": self.contact_cells,
            "clearance": None if math.isnan(self.clearance) else self.clearance,
            "archived_exact_ok": self.archived_exact_ok,
        }


@dataclass
class RecheckResult:
    """Confusion per (approach, safety), every disagreement, and what was read."""

    source: dict[str, Any]
    confusion: dict[tuple[str, bool], Counter] = field(default_factory=dict)
    points: dict[tuple[str, bool], Counter] = field(default_factory=dict)  # point-level: missed / spurious / samples
    disagreements: list[Disagreement] = field(default_factory=list)
    runs: int = 0
    no_path: int = 0
    archived_exact_mismatches: int = 0
    mismatched: list[dict[str, Any]] = field(default_factory=list)  # (run, approach, safety) of those
    truncated: str | None = None

    def count(self, outcome: str) -> int:
        """Trajectories (over every approach and safety setting) with this outcome."""
        return sum(c[outcome] for c in self.confusion.values())

    def table(self) -> list[dict[str, Any]]:
        """One row per (approach, safety): counts, rates, sample-level counts.

        Approaches come in the order they were first met (the runs' order); with the
        safety feature first.
        """
        order = {a: i for i, a in enumerate(dict.fromkeys(a for a, _ in self.confusion))}
        rows = []
        for (approach, safety), c in sorted(self.confusion.items(), key=lambda kv: (order[kv[0][0]], not kv[0][1])):
            n = sum(c[o] for o in OUTCOMES)
            passed_r = c["agree_pass"] + c["false_negative"]
            failed_x = c["agree_fail"] + c["false_negative"]
            passed_x = c["agree_pass"] + c["false_positive"]
            p = self.points.get((approach, safety), Counter())
            rows.append({
                "approach": approach, "safety": safety, "trajectories": n,
                **{o: c[o] for o in OUTCOMES},
                "false_negative_rate": c["false_negative"] / failed_x if failed_x else math.nan,
                "false_positive_rate": c["false_positive"] / passed_x if passed_x else math.nan,
                "unsafe_pass_rate": c["false_negative"] / passed_r if passed_r else math.nan,
                "rounding_pass_rate": passed_r / n if n else math.nan,
                "exact_pass_rate": passed_x / n if n else math.nan,
                "samples": p["samples"], "missed_samples": p["missed"], "spurious_samples": p["spurious"],
            })
        return rows

    def summary(self) -> dict[str, Any]:
        """Everything but the list of disagreements (JSON-ready but for NaN rates)."""
        return {
            "source": self.source, "runs": self.runs, "no_path": self.no_path,
            "false_negatives": self.count("false_negative"), "false_positives": self.count("false_positive"),
            "archived_exact_mismatches": self.archived_exact_mismatches, "mismatched": self.mismatched,
            "truncated": self.truncated, "table": self.table(),
        }

    def to_dict(self) -> dict[str, Any]:
        return {**self.summary(), "disagreements": [d.to_dict() for d in self.disagreements]}


def file_digest(path: str | os.PathLike) -> dict[str, Any]:
    """Path, size and sha256 of a file: how a derived result references its source."""
    h = hashlib.sha256()
    p = Path(path)
    with p.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return {"path": str(p), "bytes": p.stat().st_size, "sha256": h.hexdigest()}


def contact_cells(env: Any, points: np.ndarray, safety: bool) -> list[list[list[int]]]:
    """Per point, the forbidden cells ``[x, y]`` (cells outside the map included) whose
    closed squares hold it (within 1e-6)."""
    forb = env.forbidden(safety=safety)
    h, w = forb.shape
    out = []
    for px, py in np.asarray(points, dtype=np.float64).reshape(-1, 2):
        cells = []
        for y in range(int(math.floor(py - 0.5 - _ON_SQUARE)), int(math.ceil(py + 0.5 + _ON_SQUARE)) + 1):
            for x in range(int(math.floor(px - 0.5 - _ON_SQUARE)), int(math.ceil(px + 0.5 + _ON_SQUARE)) + 1):
                if abs(px - x) > 0.5 + _ON_SQUARE or abs(py - y) > 0.5 + _ON_SQUARE:
                    continue
                if not (0 <= x < w and 0 <= y < h) or forb[y, x]:
                    cells.append([x, y])
        out.append(cells)
    return out


def _interval_samples(traj: Any, intervals: np.ndarray) -> list[list[int]]:
    piece, t = traj.sample_params()
    key = np.asarray(piece, dtype=np.float64) + np.asarray(t, dtype=np.float64)
    out = []
    for p, t0, t1 in np.asarray(intervals, dtype=np.float64).reshape(-1, 3):
        i = int(np.searchsorted(key, p + t0, side="right")) - 1
        j = int(np.searchsorted(key, p + t1, side="left"))
        out.append([i, j if j < len(key) else -1])
    return out


def recheck_run(run: Any, result: RecheckResult, *, run_index: int | None = None) -> Iterator[tuple[Disagreement, Any, Any]]:
    """Re-check one run into ``result``; yields ``(disagreement, approach record, fresh exact verdict)``.

    A generator: the run is only counted as it is consumed (iterate it to the end).
    ``run_index`` (default: the number of runs counted so far) is recorded in each
    disagreement.
    """
    from planners.compare import compare
    from planners.validate import ExactValidator

    index = result.runs if run_index is None else int(run_index)
    result.runs += 1
    if not run.search.found:
        result.no_path += 1
        return
    exact = ExactValidator(run.env)
    for rec in run.approaches:
        name = rec.trajectory.label
        for safety in (True, False):
            rounding = rec.verdicts[("rounding", safety)]
            fresh = exact.validate(rec.trajectory, safety=safety)
            archived = rec.verdicts.get(("exact", safety))
            if archived is not None and archived.ok != fresh.ok:
                result.archived_exact_mismatches += 1
                result.mismatched.append({"run_id": run.run_id, "approach": name, "safety": safety,
                                          "archived_ok": bool(archived.ok), "fresh_ok": bool(fresh.ok)})
            cmp = compare(rounding, fresh)
            result.confusion.setdefault((name, safety), Counter())[cmp.outcome] += 1
            pc = result.points.setdefault((name, safety), Counter())
            pc["samples"] += int(len(rounding.points))
            pc["missed"] += int(len(cmp.missed))
            pc["spurious"] += int(len(cmp.spurious))
            if cmp.outcome in ("false_negative", "false_positive"):
                iv = np.asarray(fresh.contact_intervals, dtype=np.float64).reshape(-1, 3)
                d = Disagreement(
                    run_id=run.run_id, run_index=index, approach=name, safety=safety, outcome=cmp.outcome,
                    sample_indices=[int(i) for i in cmp.disagreements],
                    sample_points=np.asarray(cmp.points, dtype=float).tolist(),
                    rounding_failing=[int(i) for i in rounding.failing],
                    intervals=iv.tolist(),
                    interval_samples=_interval_samples(rec.trajectory, iv),
                    contacts=np.asarray(fresh.contacts, dtype=float).tolist(),
                    contact_cells=contact_cells(run.env, fresh.contacts, safety),
                    clearance=float(fresh.clearance),
                    archived_exact_ok=None if archived is None else bool(archived.ok),
                )
                result.disagreements.append(d)
                yield d, rec, fresh


def recheck(
    path: str | os.PathLike,
    *,
    on_disagreement: Callable[[Disagreement, Any, Any, Any], None] | None = None,
    progress: Callable[[int, Any], None] | None = None,
) -> RecheckResult:
    """Re-check every run of a single-run or campaign archive, streaming one run at a time.

    ``on_disagreement(d, run, record, fresh_verdict)`` is called for each disagreement
    as it is found (the audit recording uses it). A truncated archive is processed up
    to its last whole run; ``result.truncated`` then says what was lost.

    Raises
    ------
    uavlog.ArchiveError : the file is not a readable archive.
    """
    from .archive import read_runs
    from .errors import TruncatedArchive

    result = RecheckResult(source=file_digest(path))
    try:
        for run in read_runs(path):
            for d, rec, fresh in recheck_run(run, result):
                if on_disagreement is not None:
                    on_disagreement(d, run, rec, fresh)
            if progress is not None:
                progress(result.runs, result)
    except TruncatedArchive as exc:
        result.truncated = str(exc)
    return result


# --------------------------------------------------------------------------- the result archive
RECHECK_SCHEMA_VERSION = 1
#: The recheck result file's format: 1 unsealed, written by mcap's writer directly; 2 written by
#: :class:`uavlog.archive.McapWriter` (data CRC, sealed metadata, cut back when interrupted); 3 names the
#: validator that made it (``validator``: :func:`validator_fingerprint`), so that ``recheck --summary``
#: can print a stored result of today's validator (:func:`stored_result`).
RECHECK_FORMAT_VERSION = 3
METADATA_RECHECK = "recheck"
_SOURCE = {"type": "object", "description": "The archive re-checked (never modified): path, size, sha256.",
           "properties": {"path": {"type": "string"}, "bytes": {"type": "integer"}, "sha256": {"type": "string"}},
           "required": ["path", "bytes", "sha256"]}
_NUMS = {"type": "array", "items": {"type": "number"}}
#: topic -> (schema name, JSON schema) of the recheck result archive.
RECHECK_TOPICS: dict[str, tuple[str, dict[str, Any]]] = {
    "/recheck/source": (f"uavplan.recheck.Source.v{RECHECK_SCHEMA_VERSION}", _SOURCE),
    "/recheck/disagreement": (f"uavplan.recheck.Disagreement.v{RECHECK_SCHEMA_VERSION}", {
        "type": "object", "description": "One trajectory on which the rounding and exact validators disagree "
                                         "(uavlog.recheck.Disagreement).",
        "properties": {
            "run_id": {"type": "string"}, "run_index": {"type": "integer"}, "approach": {"type": "string"},
            "safety": {"type": "boolean"}, "outcome": {"enum": ["false_negative", "false_positive"]},
            "sample_indices": {"type": "array", "items": {"type": "integer"}},
            "sample_points": {"type": "array", "items": _NUMS},
            "rounding_failing": {"type": "array", "items": {"type": "integer"}},
            "intervals": {"type": "array", "items": _NUMS, "description": "[piece, t_start, t_end]"},
            "interval_samples": {"type": "array", "items": {"type": "array", "items": {"type": "integer"}}},
            "contacts": {"type": "array", "items": _NUMS},
            "contact_cells": {"type": "array", "items": {"type": "array", "items": {"type": "array"}}},
            "clearance": {"type": ["number", "null"]}, "archived_exact_ok": {"type": ["boolean", "null"]},
        },
        "required": ["run_id", "approach", "safety", "outcome", "intervals", "contacts", "clearance"],
    }),
    "/recheck/summary": (f"uavplan.recheck.Summary.v{RECHECK_SCHEMA_VERSION}", {
        "type": "object", "description": "Written last: runs read, truncation note, and the confusion table per "
                                         "approach and safety setting (RecheckResult.summary()).",
        "properties": {"source": _SOURCE, "runs": {"type": "integer"}, "no_path": {"type": "integer"},
                       "false_negatives": {"type": "integer"}, "false_positives": {"type": "integer"},
                       "truncated": {"type": ["string", "null"]}, "table": {"type": "array"}},
        "required": ["source", "runs", "table"],
    }),
}


def write_recheck_archive(result: RecheckResult, path: str | os.PathLike) -> Path:
    """Write ``result`` as its own MCAP: JSON-schema channels, referencing the source by sha256.

    Layout: metadata ``recheck`` (source path, sha256, bytes, schema version), then one
    ``/recheck/source`` message, one ``/recheck/disagreement`` message per disagreement
    (``log_time`` = its 1-based position) and the ``/recheck/summary`` last. Written
    to a temporary file and renamed, so a failed write (or rename) leaves no file behind.
    """
    path = Path(path)
    tmp = path.with_name(path.name + ".part")
    try:
        _write_recheck_mcap(result, tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):  # never hide the error that stopped the write
            tmp.unlink()
        raise
    return path


def _write_recheck_mcap(result: RecheckResult, tmp: Path) -> None:
    """The body of :func:`write_recheck_archive`, written to ``tmp`` by :class:`uavlog.archive.McapWriter`."""
    with McapWriter(tmp, library=f"uavlog/recheck-{RECHECK_FORMAT_VERSION}") as w:
        chans = {}
        for topic, (name, schema) in RECHECK_TOPICS.items():
            body = {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": name, **schema}
            chans[topic] = w.register_channel(topic, schema_name=name, schema_encoding="jsonschema",
                                              schema=json.dumps(body).encode(), message_encoding="json",
                                              metadata={"recheck_schema_version": str(RECHECK_SCHEMA_VERSION)})
        w.add_metadata(METADATA_RECHECK, {"source_path": str(result.source["path"]),
                                          "source_sha256": str(result.source["sha256"]),
                                          "source_bytes": str(result.source["bytes"]),
                                          "schema_version": str(RECHECK_SCHEMA_VERSION),
                                          "format_version": str(RECHECK_FORMAT_VERSION),
                                          "validator": validator_fingerprint()})
        seq = {t: 0 for t in chans}

        def put(topic: str, t: int, obj: Any) -> None:
            w.add_message(chans[topic], t, json.dumps(strict_json(obj), allow_nan=False, sort_keys=True).encode(),
                          seq[topic])
            seq[topic] += 1

        put("/recheck/source", 0, result.source)
        for i, dis in enumerate(result.disagreements):
            put("/recheck/disagreement", i + 1, dis.to_dict())
        put("/recheck/summary", len(result.disagreements) + 1, result.summary())


def read_recheck_archive(path: str | os.PathLike) -> dict[str, Any]:
    """``{"metadata", "source", "disagreements", "summary"}`` of a recheck result archive."""
    from mcap.reader import make_reader

    out: dict[str, Any] = {"metadata": {}, "source": None, "disagreements": [], "summary": None}
    with open(path, "rb") as f:
        reader = make_reader(f)
        for rec in reader.iter_metadata():
            if rec.name == METADATA_RECHECK:  # sealed from recheck format 2 on; format 1 had no seal
                sealed = SEAL in rec.metadata
                out["metadata"] = unseal(os.fspath(path), 0, rec, 2 if sealed else None)
        f.seek(0)
        for _, ch, msg in make_reader(f).iter_messages(log_time_order=True):
            body = json.loads(msg.data)
            if ch.topic == "/recheck/source":
                out["source"] = body
            elif ch.topic == "/recheck/disagreement":
                out["disagreements"].append(body)
            elif ch.topic == "/recheck/summary":
                out["summary"] = body
    return out


# --------------------------------------------------------------------------- a stored result, printed fast
#: The modules whose code decides a fresh recheck: sampling and curves, the exact validator, the
#: comparison, the grid classes, and this module (how the result is tallied).
_VALIDATOR_MODULES = ("planners.bezier", "planners.validate", "planners.compare", "planners.grid", "planners.arrays",
                      "uavlog.recheck")


def validator_fingerprint() -> str:
    """sha256 (16 hex digits) of the source of :data:`_VALIDATOR_MODULES`: which code a recheck result was made by.

    A result archive (format 3) records it; :func:`stored_result` answers only for a result
    of the same code, so a stored result is never printed as today's re-check after the
    validator changed.
    """
    import importlib.util

    h = hashlib.sha256()
    for name in _VALIDATOR_MODULES:
        spec = importlib.util.find_spec(name)
        h.update(name.encode() + b"\0")
        h.update(Path(spec.origin).read_bytes() if spec and spec.origin else b"?")
    return h.hexdigest()[:16]


_MISMATCH_KEYS = ("run_id", "approach", "safety", "archived_ok", "fresh_ok")  # RecheckResult.mismatched entries


class StaleResult(ValueError):
    """A stored recheck result does not answer for this archive with today's validator (the message says why)."""


def stored_result(result_path: str | os.PathLike, source: str | os.PathLike) -> RecheckResult:
    """The :class:`RecheckResult` a recheck of ``source`` wrote to ``result_path``, read back in full.

    What ``uavplan recheck --summary`` prints instead of re-checking: answered only when the
    result file verifies (data CRC, sealed metadata), is of format 3 or later, was made by
    today's validator (:func:`validator_fingerprint`) and re-checked ``source`` as it is now
    (its sha256). Otherwise :class:`StaleResult` says why; nothing archived in ``source`` is
    ever taken for a re-checked verdict.
    """
    from .errors import ArchiveError
    from .integrity import open_archive
    from .mcapfile import read_tail, verify_data_crc

    path = os.fspath(result_path)
    f, size = open_archive(path)
    with f:
        tail = read_tail(f, size, path)
        if tail is None or not verify_data_crc(f, tail, path):
            raise StaleResult(f"{path}: not a complete recheck result (no data-section CRC)")
    back = read_recheck_archive(path)
    meta, summ = back["metadata"], back["summary"]
    fv = meta.get("format_version", "")
    if not fv.isdigit() or int(fv) < 3 or summ is None:
        raise StaleResult(f"{path}: a recheck result of format {fv or '1'}, which does not name its validator")
    if meta.get("validator") != validator_fingerprint():
        raise StaleResult(f"{path}: made by another validator ({meta.get('validator')}; today's is "
                          f"{validator_fingerprint()})")
    digest = file_digest(source)
    if (summ["source"]["sha256"], summ["source"]["bytes"]) != (digest["sha256"], digest["bytes"]):
        raise StaleResult(f"{path}: the result of another archive (sha256 {summ['source']['sha256'][:12]}, "
                          f"{source} has {digest['sha256'][:12]})")
    try:
        src = summ["source"]  # stored with sorted keys: back in the order a recheck makes them
        res = RecheckResult(source={"path": src["path"], "bytes": src["bytes"], "sha256": src["sha256"]},
                            runs=int(summ["runs"]), no_path=int(summ["no_path"]),
                            archived_exact_mismatches=int(summ["archived_exact_mismatches"]),
                            mismatched=[{k: m[k] for k in _MISMATCH_KEYS} for m in summ["mismatched"]],
                            truncated=summ["truncated"])
        for row in summ["table"]:
            key = (row["approach"], bool(row["safety"]))
            res.confusion[key] = Counter({o: int(row[o]) for o in OUTCOMES})
            res.points[key] = Counter(samples=int(row["samples"]), missed=int(row["missed_samples"]),
                                      spurious=int(row["spurious_samples"]))
        for d in back["disagreements"]:
            res.disagreements.append(Disagreement(**{**d, "clearance": math.nan if d["clearance"] is None
                                                     else float(d["clearance"])}))
    except (KeyError, TypeError, ValueError) as exc:
        raise ArchiveError(f"{path}: not a readable recheck result: {type(exc).__name__}: {exc}") from None
    return res
