"""Per-run summary records (archive format 5): what ``report`` and ``diff`` need of a run, without decoding it.

Every ``run`` metadata record of a format-5 archive carries a ``summary`` field: the JSON of
:func:`run_summary` (schema :data:`SUMMARY_SCHEMA`). It is sealed with the rest of the
record (:func:`uavlog.integrity.seal`), so a damaged byte is refused like any other, and
``uavplan check`` recomputes it from the run's decoded messages and reports a summary that
disagrees with its run as corruption (:func:`summary_mismatch`).

The aggregators (:func:`uavlog.report.campaign_report`, :func:`uavlog.diff.approach_table`,
:func:`uavlog.diff.diff_archives`) work on :class:`RunFacts`; :func:`facts_of` makes them from a
decoded ``Run`` (the slow path, which every archive format takes) or from a stored summary
(the fast path: :func:`uavlog.archive.read_run_facts`), so both paths aggregate the same numbers.

What a summary does not hold: anything recomputed at read time rather than archived.
Flight times are recomputed from the curves (``run.config["flight"]``), and ``recheck``
runs today's exact validator on the archived trajectories; neither is summarised.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from .rows import ROW_FIELDS, VERDICT_COLUMNS, approach_rows, environment_key

__all__ = ["SUMMARY_VERSION", "SUMMARY_SCHEMA", "SUMMARY_FIELD", "RunFacts", "run_facts", "facts_of", "run_summary",
           "summary_text", "parse_summary", "summary_mismatch", "SummaryError"]

SUMMARY_VERSION = 1
SUMMARY_SCHEMA = f"uavplan.RunSummary.v{SUMMARY_VERSION}"
#: The ``run`` record field that holds the summary (format 5 on).
SUMMARY_FIELD = "summary"

#: Per approach, in order: the label, then these row fields (see :func:`uavlog.rows.approach_rows`).
_ROW_VALUES = ("length", "max_curvature", "heading_change", "max_deviation", "clearance_safety", "clearance",
               "iterations", "converged", *(c for c, _ in VERDICT_COLUMNS))
_FLOATS = frozenset(("length", "max_curvature", "heading_change", "max_deviation", "clearance_safety", "clearance"))
_NON_FINITE = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}


class SummaryError(ValueError):
    """A stored summary is not a :data:`SUMMARY_SCHEMA` object."""


@dataclass(frozen=True)
class RunFacts:
    """What the report and the diff aggregate of one run (the same from a ``Run`` or its summary).

    ``rows`` are the run's :func:`uavlog.rows.approach_rows` (dicts with :data:`uavlog.rows.ROW_FIELDS`);
    ``flight``: the run has flight limits (its flights are recomputed from the curves, so a
    report of such runs needs the runs themselves).
    """

    run_id: str
    group: str
    algorithm: str
    risk: str
    found: bool
    unplannable: bool
    expanded: int
    length: float
    env_key: str
    rows: tuple[dict[str, Any], ...]
    flight: bool = False


def run_facts(run: Any) -> RunFacts:
    """The :class:`RunFacts` of a decoded ``Run``."""
    return RunFacts(
        run_id=run.run_id,
        group=run.config.get("group") or f"{run.env.shape[1]}x{run.env.shape[0]}",
        algorithm=run.algorithm,
        risk=run.risk,
        found=bool(run.search.found),
        unplannable=bool(run.config.get("unplannable")),
        expanded=int(run.search.expanded),
        length=float(run.search.length),
        env_key=environment_key(run),
        rows=tuple(approach_rows(run)),
        flight=run.config.get("flight") is not None,
    )


def facts_of(item: Any) -> RunFacts:
    """``item`` if it is :class:`RunFacts`, else the facts of the ``Run`` it is."""
    return item if isinstance(item, RunFacts) else run_facts(item)


def _num(v: float) -> Any:
    return v if math.isfinite(v) else ("nan" if math.isnan(v) else "inf" if v > 0 else "-inf")


def _unnum(v: Any) -> float:
    if isinstance(v, str):
        try:
            return _NON_FINITE[v]
        except KeyError:
            raise SummaryError(f"bad number {v!r}") from None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SummaryError(f"expected a number, got {v!r}")
    return float(v)


def run_summary(run: Any) -> dict[str, Any]:
    """The JSON-ready summary of a ``Run`` (:data:`SUMMARY_SCHEMA`): its facts, compactly (rows as arrays)."""
    f = facts_of(run)
    return {
        "schema": SUMMARY_SCHEMA, "group": f.group, "algorithm": f.algorithm, "risk": f.risk, "found": f.found,
        "unplannable": f.unplannable, "expanded": f.expanded, "length": _num(f.length), "env_key": f.env_key,
        "flight": f.flight,
        "approaches": [[r["approach"], *(_num(r[k]) if k in _FLOATS else r[k] for k in _ROW_VALUES)] for r in f.rows],
    }


def summary_text(run: Any) -> str:
    """:func:`run_summary` as the ``run`` record's field: compact JSON."""
    return json.dumps(run_summary(run), separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def parse_summary(run_id: str, text: str) -> RunFacts:
    """The :class:`RunFacts` of a stored summary (:class:`SummaryError` if it is not one)."""
    try:
        d = json.loads(text)
    except ValueError as exc:
        raise SummaryError(f"not JSON: {exc}") from None
    if not isinstance(d, dict) or d.get("schema") != SUMMARY_SCHEMA:
        raise SummaryError(f"not a {SUMMARY_SCHEMA} object")
    try:
        group, algorithm, risk = str(d["group"]), str(d["algorithm"]), str(d["risk"])
        head = {"run_id": run_id, "group": group, "algorithm": algorithm, "risk": risk}
        n_values = 1 + len(_ROW_VALUES)
        rows = []
        for a in d["approaches"]:
            if len(a) != n_values:
                raise SummaryError(f"an approach entry of {len(a)} values, expected {n_values}")
            row = {**head, "approach": str(a[0])}
            for k, v in zip(_ROW_VALUES, a[1:]):
                # floats are JSON numbers (a whole one may read back as an int), non-finite ones strings
                row[k] = (v if type(v) is float else _unnum(v)) if k in _FLOATS else v
            rows.append(row)
        return RunFacts(run_id=run_id, group=group, algorithm=algorithm, risk=risk, found=d["found"] is True,
                        unplannable=d["unplannable"] is True, expanded=int(d["expanded"]),
                        length=_unnum(d["length"]), env_key=str(d["env_key"]), rows=tuple(rows),
                        flight=d["flight"] is True)
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, SummaryError):
            raise
        raise SummaryError(f"malformed: {type(exc).__name__}: {exc}") from None


def summary_mismatch(stored: str | None, run: Any) -> str | None:
    """What a ``run`` record's stored summary gets wrong about its decoded run, or ``None`` (it matches)."""
    if stored is None:
        return f"has no {SUMMARY_FIELD} field"
    want = summary_text(run)
    if stored == want:
        return None
    try:
        got = json.loads(stored)
    except ValueError:
        return f"has a {SUMMARY_FIELD} field that is not JSON"
    exp = json.loads(want)
    if not isinstance(got, dict):
        return f"has a {SUMMARY_FIELD} field that is not a {SUMMARY_SCHEMA} object"
    keys = [k for k in dict.fromkeys([*exp, *got]) if got.get(k) != exp.get(k)]
    if keys == ["approaches"] and isinstance(got["approaches"], list):
        bad = [i for i, (x, y) in enumerate(zip(got["approaches"], exp["approaches"])) if x != y]
        where = f"approach {exp['approaches'][bad[0]][0]!r}" if bad else "the number of approaches"
        return f"has a {SUMMARY_FIELD} that disagrees with its run's messages ({where})"
    return f"has a {SUMMARY_FIELD} that disagrees with its run's messages ({', '.join(keys) or 'its encoding'})"
