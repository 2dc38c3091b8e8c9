"""Campaigns in unknown terrain (``uavplan campaign --unknown``): archived flights and their report.

A campaign archive of flights is an ordinary archive (:class:`uavlog.archive.ArchiveWriter`,
format 2: data CRCs, sealed metadata): each flight is one *run* whose messages are the
flight's (:mod:`uavlog.flights`: ``/flight/config``, one ``/flight/replan`` per search,
``/flight/end``) followed by the run end marker ``/run/end`` with the message counts, then
its sealed ``run`` record (message count and CRC). So ``uavplan check`` verifies it, a
killed campaign keeps its whole flights, and resume copies them byte for byte.

The report compares the algorithms per group (grid size or map): success (the goal
reached, 95 % Wilson interval), total planning time per flight (all searches, the first
plan included), flown length (over the flights that reached the goal) and replans.
"""

from __future__ import annotations

import json
import math
import os
from collections import defaultdict
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable

import numpy as np

from .charts import save_figure, success_figure, value_figure
from .stats import rate

if TYPE_CHECKING:
    from planners.unknown_campaign import FlightRun

__all__ = ["encode_flight", "read_flight_runs", "flight_campaign_report", "flight_campaign_markdown",
           "write_flight_campaign_report", "is_flight_campaign"]


def __getattr__(name: str) -> Any:
    # uavlog.flights imports planners (and numba): only for a campaign in unknown terrain, so that
    # `report` of a plan campaign, which asks is_flight_campaign first, does not import it
    if name in ("encode_flight", "read_flight_runs"):
        from . import flights

        return getattr(flights, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def is_flight_campaign(config: dict | None) -> bool:
    """Whether an archived campaign config is of a campaign in unknown terrain."""
    return bool((config or {}).get("unknown"))


def _mean_ci(values: list[float]) -> dict[str, Any]:
    """Mean with a normal-approximation 95 % interval (as the flight-time chart's)."""
    v = np.asarray(values, dtype=np.float64)
    if len(v) == 0:
        return {"n": 0, "mean": None, "ci95": None}
    half = 1.96 * v.std(ddof=1) / math.sqrt(len(v)) if len(v) > 1 else 0.0
    m = float(v.mean())
    return {"n": int(len(v)), "mean": m, "ci95": [m - half, m + half]}


def flight_campaign_report(flights: Iterable[FlightRun], *, config: dict | None = None) -> dict[str, Any]:
    """Aggregate a stream of flights per group and algorithm (JSON-ready).

    Per group and algorithm: ``flights``, ``success`` (reached, Wilson interval),
    ``planning_s_total`` (the sum over its flights), ``planning_ms`` (per flight),
    ``flown_length`` (over reached flights), ``replans`` (per flight), ``stops``.
    """
    per: dict[str, dict[str, list[FlightRun]]] = defaultdict(lambda: defaultdict(list))
    n = 0
    for fr in flights:
        n += 1
        group = fr.config.get("group") or f"{fr.env.width}x{fr.env.height}"
        per[group][fr.flight.algorithm].append(fr)
    groups: dict[str, Any] = {}
    for g in sorted(per, key=_group_key):
        algs = {}
        for a, frs in per[g].items():
            fl = [fr.flight for fr in frs]
            stops: dict[str, int] = defaultdict(int)
            for f in fl:
                stops[f.stop] += 1
            algs[a] = {
                "flights": len(fl),
                "success": {"reached": rate(sum(f.reached for f in fl), len(fl))},
                "planning_s_total": float(sum(f.planning_s for f in fl)),
                "planning_ms": _mean_ci([1e3 * f.planning_s for f in fl]),
                "flown_length": _mean_ci([f.flown_length for f in fl if f.reached]),
                "replans": _mean_ci([f.replans for f in fl]),
                "stops": dict(sorted(stops.items())),
            }
        groups[g] = {"algorithms": algs}
    cfg = config or {}
    return {"kind": "unknown", "flights": n, "config": config, "sensor_radius": cfg.get("sensor_radius"),
            "truncated": None, "groups": groups}


def _group_key(g: str) -> tuple:
    try:
        return (0, int(g.split("x")[0]), g)
    except ValueError:
        return (1, 0, g)


def _algorithms(report: dict[str, Any]) -> list[str]:
    cfg = report.get("config") or {}
    seen = list(dict.fromkeys(a for gd in report["groups"].values() for a in gd["algorithms"]))
    return [a for a in cfg.get("algorithms", []) if a in seen] + [a for a in seen if a not in cfg.get("algorithms", [])]


def _ci(d: dict[str, Any], digits: int) -> str:
    if d["mean"] is None:
        return "–"
    lo, hi = d["ci95"]
    return f"{d['mean']:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def flight_campaign_markdown(report: dict[str, Any], pct: Any) -> str:
    """The Markdown report; ``pct`` formats a rate dict (as the plan report does)."""
    cfg = report.get("config") or {}
    where = f"maps {cfg.get('maps')}" if cfg.get("maps") else f"sizes {cfg.get('sizes')}"
    lines = ["# Campaign report: flights into unknown terrain", "",
             f"Config: seed {cfg.get('seed')}, {where}, {cfg.get('envs')} environments each, algorithms "
             f"{cfg.get('algorithms')}, sensor radius {cfg.get('sensor_radius')} cells, weights {cfg.get('weights')}, "
             f"risk {cfg.get('risk')}, density {cfg.get('density')}, buffer {cfg.get('buffer')}.",
             f"Flights: {report['flights']}."]
    if report.get("truncated"):
        lines.append(f"**Truncated archive**: {report['truncated']}")
    lines += ["", "Freespace assumption, replanning when sensing makes a known-passable cell impassable "
              "(docs/unknown.md). *Success*: the goal reached (95 % Wilson interval). *Planning time*: the "
              "search time of a flight, every search included (wall clock: varies between machines and runs). "
              "*Flown length*: over the flights that reached the goal. Means with 95 % confidence intervals.", ""]
    names = _algorithms(report)
    for g, gd in report["groups"].items():
        lines += [f"## {g}", "", "| algorithm | flights | success | planning time, total [ms] | planning time per "
                  "flight [ms] | flown length [cells] | replans | stops |", "| --- " * 8 + "|"]
        for a in names:
            d = gd["algorithms"].get(a)
            if d is None:
                continue
            stops = ", ".join(f"{k} {v}" for k, v in d["stops"].items())
            lines.append(f"| {a} | {d['flights']} | {pct(d['success']['reached'])} | {1e3 * d['planning_s_total']:.2f} | "
                         f"{_ci(d['planning_ms'], 2)} | {_ci(d['flown_length'], 2)} | {_ci(d['replans'], 1)} | "
                         f"{stops} |")
        lines.append("")
    return "\n".join(lines) + "\n"


def _series(report: dict[str, Any], key: str) -> dict[str, dict[str, Any]]:
    return {g: {a: d[key] for a, d in gd["algorithms"].items()} for g, gd in report["groups"].items()}


def write_flight_campaign_report(report: dict[str, Any], out_dir: str | os.PathLike, pct: Any) -> dict[str, str]:
    """Write ``report.json``, ``report.md``, ``unknown_success.png`` and ``unknown_flights.png``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"json": out / "report.json", "markdown": out / "report.md", "success": out / "unknown_success.png",
             "flights": out / "unknown_flights.png"}
    paths["json"].write_text(json.dumps(report, indent=1, allow_nan=True))
    paths["markdown"].write_text(flight_campaign_markdown(report, pct))
    names = _algorithms(report)
    r = report.get("sensor_radius")
    radius = "" if r is None else f", sensor radius {r:g}"
    save_figure(success_figure(names, {g: {a: {"success": d["success"]} for a, d in gd["algorithms"].items()}
                                       for g, gd in report["groups"].items()}, ["reached"],
                               title=f"Flights into unknown terrain — goal reached{radius}",
                               no_data="no data: no flight in the archive"), paths["success"])
    save_figure(value_figure(names, [("planning time per flight", "mean planning time [ms]",
                                      _series(report, "planning_ms")),
                                     ("flown length (flights that reached the goal)", "mean flown length [cells]",
                                      _series(report, "flown_length")),
                                     ("replans per flight", "mean replans", _series(report, "replans"))],
                             title=f"Flights into unknown terrain — planning time, flown length, replans{radius}",
                             no_data="no data: no flight in the archive"), paths["flights"])
    return {k: str(v) for k, v in paths.items()}
