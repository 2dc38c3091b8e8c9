"""The campaign report (paper §4.4–4.6, Fig. 15, 16, 19), made from an archive alone."""

from __future__ import annotations

import json
import math
import os
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any, Callable

import numpy as np

from uavlog.stats import rate

from .charts import save_figure, success_figure
from .diff import ApproachStats
from .flight_report import FlightTally, flight_chart, flight_markdown
from .rows import VERDICT_COLUMNS
from .summaries import RunFacts, facts_of

__all__ = ["PAPER_FIGURES", "campaign_report", "write_report", "chart_figure"]

#: What the paper states in its text (the figures' bars are not tabulated there).
PAPER_FIGURES = {
    ("bezier4", "rounding_safety"): "up to 89.9 % (Fig. 15, best approach)",
    ("bezier4", "rounding"): "100 % at every size (Fig. 16)",
    ("adaptive", "rounding_safety"): "up to 100 % (Fig. 19)",
}

_LABEL = {"rounding_safety": "rounding, buffer", "rounding": "rounding, no buffer",
          "exact_safety": "exact, buffer", "exact": "exact, no buffer"}


def _group_order(g: str) -> tuple:
    """Groups are ``"<size or map>, <algorithm>"``: grid sizes in numeric order, then maps."""
    try:
        return (0, int(g.split("x")[0]), g)
    except ValueError:
        return (1, 0, g)


def campaign_report(runs, *, config: dict | None = None, truncated: str | None = None,
                    progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    """Aggregate a stream of runs into the report dict (JSON-ready).

    ``runs``: decoded ``Run`` records, or their :class:`uavlog.summaries.RunFacts` (from the
    archive's per-run summaries; not for runs with flight limits, whose flights are
    recomputed from their curves): the report is the same either way.
    """
    stats: dict[str, dict[str, ApproachStats]] = defaultdict(dict)
    iters: dict[tuple[str, str], Counter] = defaultdict(Counter)
    runs_per_group: Counter = Counter()
    no_path: Counter = Counter()
    unplannable: Counter = Counter()  # environments that offered no start/goal at all
    expanded: dict[str, list[int]] = defaultdict(list)
    algorithms: Counter = Counter()
    flight = FlightTally()
    n = 0
    for run in runs:
        n += 1
        f = facts_of(run)
        g = f"{f.group}, {f.algorithm}"
        runs_per_group[g] += 1
        algorithms[f.algorithm] += 1
        if not f.found:
            no_path[g] += 1
            if f.unplannable:
                unplannable[g] += 1
        else:
            expanded[g].append(f.expanded)
        for row in f.rows:
            st = stats[g].get(row["approach"])
            if st is None:
                st = stats[g][row["approach"]] = ApproachStats(row["approach"])
            st.add(row)
            if row["converged"] is not None:
                iters[(g, row["approach"])][int(row["iterations"])] += 1
        if f.flight:  # flight times are recomputed from the curves: they need the run itself
            if isinstance(run, RunFacts):
                raise ValueError(f"run {f.run_id} has flight limits: its report needs the run, not its summary")
            flight.add(g, run)
        if progress is not None:
            progress(n)
    groups = {}
    for g in sorted(stats.keys() | runs_per_group.keys(), key=_group_order):
        approaches = {}
        for a, st in stats.get(g, {}).items():
            d = st.to_dict()
            if (g, a) in iters:
                d["iterations_histogram"] = {str(k): v for k, v in sorted(iters[(g, a)].items())}
            approaches[a] = d
        groups[g] = {
            "runs": runs_per_group[g],
            "no_path": no_path[g],
            "no_start_goal": unplannable[g],
            "path_found": rate(runs_per_group[g] - no_path[g], runs_per_group[g]),
            "mean_expanded": float(np.mean(expanded[g])) if expanded[g] else None,
            "approaches": approaches,
        }
    return {"runs": n, "algorithms": dict(algorithms), "config": config, "truncated": truncated,
            "groups": groups, "flight": flight.to_dict(), "paper": {f"{a}/{c}": v for (a, c), v in PAPER_FIGURES.items()}}


def _pct(r: dict) -> str:
    if r["n"] == 0 or r["rate"] is None or (isinstance(r["rate"], float) and math.isnan(r["rate"])):
        return "–"
    return f"{100 * r['rate']:.1f} % [{100 * r['ci95'][0]:.1f}, {100 * r['ci95'][1]:.1f}]"


def markdown(report: dict[str, Any]) -> str:
    lines = ["# Campaign report", ""]
    cfg = report.get("config") or {}
    if cfg:
        where = f"maps {cfg.get('maps')}" if cfg.get("maps") else f"sizes {cfg.get('sizes')}"
        lines.append(f"Config: seed {cfg.get('seed')}, {where}, {cfg.get('envs')} environments each, "
                     f"algorithms {cfg.get('algorithms')}, weights {cfg.get('weights')}, risk {cfg.get('risk')}, "
                     f"density {cfg.get('density')}, buffer {cfg.get('buffer')}.")
    lines.append(f"Runs: {report['runs']} ({', '.join(f'{a}: {k}' for a, k in report['algorithms'].items())}).")
    if report.get("truncated"):
        lines.append(f"**Truncated archive**: {report['truncated']}")
    lines += ["", "Success rates with 95 % Wilson intervals. *Rounding* is the paper's validator (§4.4); "
              "*exact* decides the continuous curve against the closed forbidden squares.", ""]
    for g, gd in report["groups"].items():
        extra = f", {gd['no_start_goal']} of them offering no start/goal" if gd.get("no_start_goal") else ""
        lines.append(f"## {g}: {gd['runs']} runs, no path in {gd['no_path']}{extra} ({_pct(gd['path_found'])} found)")
        lines.append("")
        lines.append("| approach | " + " | ".join(_LABEL[c] for c, _ in VERDICT_COLUMNS) + " | paper | mean length | mean max κ | adaptive iterations |")
        lines.append("| --- " * (len(VERDICT_COLUMNS) + 5) + "|")
        for a, d in gd["approaches"].items():
            paper = "; ".join(v for (pa, c), v in PAPER_FIGURES.items() if pa == a) or ""
            hist = d.get("iterations_histogram")
            it = (f"mean {d['mean']['iterations']:.2f}, converged {_pct(d['converged'])}; "
                  + ", ".join(f"{k}: {v}" for k, v in hist.items())) if hist else ""
            ml = d["mean"]["length"]
            mk = d["mean"]["max_curvature"]
            lines.append(f"| {a} | " + " | ".join(_pct(d["success"][c]) for c, _ in VERDICT_COLUMNS)
                         + f" | {paper} | {'' if ml is None else f'{ml:.2f}'} | {'' if mk is None else f'{mk:.3f}'} | {it} |")
        lines.append("")
    lines += flight_markdown(report, _pct)
    return "\n".join(lines) + "\n"


def chart_figure(report: dict, column: str, approaches: list[str] | None, title: str) -> Any:
    """A Fig. 15/16/19-style chart (matplotlib Figure): the verdict ``column`` per approach, one bar per
    group (grid size, algorithm), the exact validator's rate (same buffer setting) as diamonds."""
    groups = report["groups"]
    names = approaches or sorted({a for g in groups.values() for a in g["approaches"]})
    empty = ", ".join(f"{g} ({gd['runs']} runs)" for g, gd in groups.items()) or "no runs"
    return success_figure(names, {g: gd["approaches"] for g, gd in groups.items()}, [column], title=title,
                          exact_columns={column: column.replace("rounding", "exact")},
                          no_data=f"no data: no path was found in {empty}")


def _chart(report: dict, column: str, approaches: list[str] | None, path: Path, title: str) -> None:
    save_figure(chart_figure(report, column, approaches, title), path)


def write_report(report: dict[str, Any], out_dir: str | os.PathLike) -> dict[str, str]:
    """Write ``report.json``, ``report.md`` and the three charts; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "report.json", "markdown": out / "report.md",
             "fig15": out / "fig15_success_with_buffer.png", "fig16": out / "fig16_success_without_buffer.png",
             "fig19": out / "fig19_adaptive.png"}
    paths["json"].write_text(json.dumps(report, indent=1, allow_nan=True))
    paths["markdown"].write_text(markdown(report))
    plain = ["bezier1", "bezier2", "bezier3", "bezier4"]
    _chart(report, "rounding_safety", plain, paths["fig15"], "Fig. 15 — success with the safety feature")
    _chart(report, "rounding", plain, paths["fig16"], "Fig. 16 — success without the safety feature")
    _chart(report, "rounding_safety", ["bezier4", "adaptive", "adaptive_corner", "adaptive_corner_exact"], paths["fig19"],
           "Fig. 19 — Bézier4 and the adaptive algorithms (with buffer)")
    if flight_chart(report, out / "flight_time.png"):
        paths["flight"] = out / "flight_time.png"
    return {k: str(v) for k, v in paths.items()}
