"""Diff smoothing approaches within an archive, or two archives run on the same environments."""

from __future__ import annotations

import math
import os
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

import numpy as np

from uavlog.stats import rate

from .charts import save_figure, success_figure
from .rows import VERDICT_COLUMNS
from .summaries import facts_of

__all__ = ["ApproachStats", "approach_table", "diff_archives", "ArchiveDiff", "METRICS", "success_chart", "success_chart_figure", "ab_table"]

#: The continuous metrics summarised per approach.
METRICS = ("length", "max_curvature", "heading_change", "max_deviation", "clearance_safety", "clearance", "iterations")


@dataclass
class ApproachStats:
    """Streaming aggregate of one approach (optionally within one group)."""

    approach: str
    n: int = 0
    passes: dict[str, int] = field(default_factory=lambda: {c: 0 for c, _ in VERDICT_COLUMNS})
    sums: dict[str, float] = field(default_factory=lambda: {m: 0.0 for m in METRICS})
    counts: dict[str, int] = field(default_factory=lambda: {m: 0 for m in METRICS})
    minimum: dict[str, float] = field(default_factory=lambda: {m: math.inf for m in METRICS})
    maximum: dict[str, float] = field(default_factory=lambda: {m: -math.inf for m in METRICS})
    converged: int = 0
    adaptive: bool = False

    def add(self, row: dict[str, Any]) -> None:
        self.n += 1
        for c, _ in VERDICT_COLUMNS:
            self.passes[c] += bool(row[c])
        for m in METRICS:
            v = float(row[m])
            if math.isfinite(v):
                self.sums[m] += v
                self.counts[m] += 1
                self.minimum[m] = min(self.minimum[m], v)
                self.maximum[m] = max(self.maximum[m], v)
        if row["converged"] is not None:
            self.adaptive = True
            self.converged += bool(row["converged"])

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"approach": self.approach, "n": self.n}
        out["success"] = {c: rate(self.passes[c], self.n) for c, _ in VERDICT_COLUMNS}
        out["mean"] = {m: (self.sums[m] / self.counts[m] if self.counts[m] else None) for m in METRICS}
        out["min"] = {m: (self.minimum[m] if self.counts[m] else None) for m in METRICS}
        out["max"] = {m: (self.maximum[m] if self.counts[m] else None) for m in METRICS}
        if self.adaptive:
            out["converged"] = rate(self.converged, self.n)
        return out


def approach_table(runs: Iterable[Any], *, by_group: bool = False, progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Aggregate approaches over ``runs`` (streamed): success rates with Wilson 95 % CIs and metrics.

    Returns ``{"runs", "no_path", "groups": {group: {approach: stats}}}``; the group is
    ``"all"`` unless ``by_group`` (then the campaign group, e.g. ``"50x50"``).
    """
    groups: dict[str, dict[str, ApproachStats]] = defaultdict(dict)
    n_runs = no_path = 0
    for run in runs:
        n_runs += 1
        f = facts_of(run)
        if not f.found:
            no_path += 1
        for row in f.rows:
            g = row["group"] if by_group else "all"
            st = groups[g].get(row["approach"])
            if st is None:
                st = groups[g][row["approach"]] = ApproachStats(row["approach"])
            st.add(row)
        if progress is not None:
            progress(n_runs)
    return {
        "runs": n_runs,
        "no_path": no_path,
        "groups": {g: {a: s.to_dict() for a, s in d.items()} for g, d in groups.items()},
    }


@dataclass
class ArchiveDiff:
    """Two archives matched per (environment, approach)."""

    matched: int = 0
    only_a: int = 0
    only_b: int = 0
    per_approach: dict[str, dict[str, Any]] = field(default_factory=dict)
    flips: list[dict[str, Any]] = field(default_factory=list)
    search: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"matched_runs": self.matched, "only_in_a": self.only_a, "only_in_b": self.only_b,
                "search": self.search, "approaches": self.per_approach, "flips": self.flips}


_VCOLS = tuple(c for c, _ in VERDICT_COLUMNS)


def _compact(run: Any) -> dict[str, Any]:
    """What the diff needs of a run (a ``Run`` or its facts): search figures, and per approach
    (verdicts, metrics) tuples."""
    f = facts_of(run)
    return {
        "run_id": f.run_id,
        "algorithm": f.algorithm,
        "risk": f.risk,
        "found": f.found,
        "length": f.length,
        "expanded": f.expanded,
        "env_key": f.env_key,
        "approaches": {r["approach"]: (tuple(bool(r[c]) for c in _VCOLS), tuple(float(r[m]) for m in METRICS))
                       for r in f.rows},
    }


def _take(bucket: list[dict[str, Any]], algorithm: str, risk: str) -> dict[str, Any]:
    # Several pending runs on one environment (a campaign of several algorithms): take the
    # first with the same algorithm and risk model, else the same algorithm, else the first.
    pick = next((i for i, c in enumerate(bucket) if (c["algorithm"], c["risk"]) == (algorithm, risk)),
                next((i for i, c in enumerate(bucket) if c["algorithm"] == algorithm), 0))
    return bucket.pop(pick)


def diff_archives(runs_a: Iterable[Any], runs_b: Iterable[Any], *, progress: Callable[[int], None] | None = None) -> ArchiveDiff:
    """Match runs of A and B on the same environment (raster, altitude, buffer, start, goal) and compare.

    Both are streamed in step; a run waits (as a compact record of a few hundred bytes)
    only until its partner arrives, so two archives written in the same order (two
    campaigns of one seed) are diffed in flat memory, and any order still works. When
    several runs wait on one environment (campaigns of several algorithms), a run is
    matched with the first of the same algorithm and risk model, else of the same
    algorithm, else the first.

    Reported per approach: matched count, success rates in A and B for each verdict (with
    Wilson 95 % intervals) and their change ``rate_delta`` (B − A), how many runs flipped
    pass→fail and fail→pass, and mean differences (B − A) of the metrics over the runs
    where both are finite. ``flips`` lists every flip (approach ``"search"``, verdict
    ``"found"`` for a path found in one and not the other).
    """
    from itertools import zip_longest

    pending: tuple[dict[str, list], dict[str, list]] = (defaultdict(list), defaultdict(list))
    out = ArchiveDiff()
    acc: dict[str, dict[str, Any]] = {}
    sd = {"found_a": 0, "found_b": 0, "length_delta_sum": 0.0, "length_n": 0, "expanded_delta_sum": 0}

    def match(a: dict[str, Any], b: dict[str, Any]) -> None:
        out.matched += 1
        sd["found_a"] += a["found"]
        sd["found_b"] += b["found"]
        sd["expanded_delta_sum"] += b["expanded"] - a["expanded"]
        if a["found"] != b["found"]:
            out.flips.append({"run_a": a["run_id"], "run_b": b["run_id"], "approach": "search", "verdict": "found",
                              "from": "pass" if a["found"] else "fail", "to": "pass" if b["found"] else "fail"})
        if a["found"] and b["found"]:
            sd["length_delta_sum"] += b["length"] - a["length"]
            sd["length_n"] += 1
        for name in list(a["approaches"]) + [n for n in b["approaches"] if n not in a["approaches"]]:
            ra, rb = a["approaches"].get(name), b["approaches"].get(name)
            st = acc.setdefault(name, {"matched": 0, "pass_a": defaultdict(int), "pass_b": defaultdict(int),
                                       "to_fail": defaultdict(int), "to_pass": defaultdict(int),
                                       "delta_sum": defaultdict(float), "delta_n": defaultdict(int)})
            if ra is None or rb is None:
                continue
            st["matched"] += 1
            for c, va, vb in zip(_VCOLS, ra[0], rb[0]):
                st["pass_a"][c] += va
                st["pass_b"][c] += vb
                if va != vb:
                    st["to_fail" if va else "to_pass"][c] += 1
                    out.flips.append({"run_a": a["run_id"], "run_b": b["run_id"], "approach": name, "verdict": c,
                                      "from": "pass" if va else "fail", "to": "pass" if vb else "fail"})
            for m, va, vb in zip(METRICS, ra[1], rb[1]):
                if math.isfinite(va) and math.isfinite(vb):
                    st["delta_sum"][m] += vb - va
                    st["delta_n"][m] += 1

    n = 0
    for ra, rb in zip_longest(runs_a, runs_b):
        for side, run in ((0, ra), (1, rb)):
            if run is None:
                continue
            c = _compact(run)
            key = c["env_key"]
            other = pending[1 - side].get(key)
            if other:
                partner = _take(other, c["algorithm"], c["risk"])
                if not other:
                    del pending[1 - side][key]
                if side == 0:
                    match(c, partner)
                else:
                    match(partner, c)
            else:
                pending[side][key].append(c)
        n += 1
        if progress is not None:
            progress(n)
    out.only_a = sum(len(v) for v in pending[0].values())
    out.only_b = sum(len(v) for v in pending[1].values())
    for name, st in acc.items():
        m = st["matched"]
        out.per_approach[name] = {
            "matched": m,
            "success_a": {c: rate(st["pass_a"][c], m) for c in _VCOLS},
            "success_b": {c: rate(st["pass_b"][c], m) for c in _VCOLS},
            "rate_delta": {c: ((st["pass_b"][c] - st["pass_a"][c]) / m if m else math.nan) for c in _VCOLS},
            "pass_to_fail": {c: st["to_fail"][c] for c in _VCOLS},
            "fail_to_pass": {c: st["to_pass"][c] for c in _VCOLS},
            "mean_delta": {k: (st["delta_sum"][k] / st["delta_n"][k] if st["delta_n"][k] else None) for k in METRICS},
        }
    out.search = {
        "found_a": sd["found_a"], "found_b": sd["found_b"],
        "mean_length_delta": (sd["length_delta_sum"] / sd["length_n"]) if sd["length_n"] else None,
        "mean_expanded_delta": (sd["expanded_delta_sum"] / out.matched) if out.matched else None,
    }
    return out


def ab_table(d: ArchiveDiff, label_a: str = "A", label_b: str = "B") -> dict[str, Any]:
    """A two-group table (``{"groups": {label_a: …, label_b: …}}``) of the matched success
    rates, in the shape :func:`success_chart` draws."""
    return {"groups": {
        label_a: {a: {"success": st["success_a"]} for a, st in d.per_approach.items()},
        label_b: {a: {"success": st["success_b"]} for a, st in d.per_approach.items()},
    }}


def success_chart_figure(table: dict[str, Any], *, title: str = "Success rate by approach") -> Any:
    """Success rates with 95 % CI error bars (matplotlib Figure): one panel per verdict, approaches in
    their palette colours, one bar per group of ``table`` (a single archive's groups, or A and B
    of :func:`ab_table`, side by side per approach)."""
    groups = table["groups"]
    names = list(dict.fromkeys(a for g in groups.values() for a in g))
    series = {("all runs" if g == "all" else g): approaches for g, approaches in groups.items()}
    return success_figure(names, series, [c for c, _ in VERDICT_COLUMNS], title=title,
                          no_data="no trajectories in the archive")


def success_chart(table: dict[str, Any], path: str | os.PathLike, *, title: str = "Success rate by approach") -> None:
    """:func:`success_chart_figure` as a PNG."""
    save_figure(success_chart_figure(table, title=title), path, dpi=100)
