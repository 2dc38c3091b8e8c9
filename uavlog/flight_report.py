"""The campaign report's flight part: flight time per approach, and whether the shortest curve is the fastest.

Runs archived with ``config["flight"]`` (``uavplan campaign --flight``) are
time-parametrised again from their trajectories (:func:`planners.flight.run_flights`:
the profile is a function of the curve and the limits alone, so the archive stores only
the limits); older archives have none and the report has no flight part.

"Is the shortest curve also the fastest to fly?": per run, among all approaches, the
approaches of least length (ties within 1e-9 relative, e.g. adaptive = bezier4) are the
shortest; the run says yes when one of them has the least flight time (same tolerance).
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from uavlog.stats import rate

__all__ = ["FlightTally", "flight_markdown", "flight_chart"]

_TIE = 1e-9


class FlightTally:
    """Accumulates the flights of a stream of runs per report group."""

    def __init__(self) -> None:
        self.times: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
        self.peaks: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
        self.energy: dict[str, dict[str, list[float]]] = defaultdict(lambda: defaultdict(list))
        self.shortest_fastest: dict[str, list[bool]] = defaultdict(list)
        self.penalty: dict[str, list[float]] = defaultdict(list)
        self.limits: dict[str, float] | None = None

    def add(self, group: str, run: Any) -> None:
        from planners.flight import run_flights  # here: a report from the runs' summaries never imports planners

        flights = run_flights(run)
        if not flights:
            return
        self.limits = dict(run.config["flight"])
        for name, tt in flights.items():
            self.times[group][name].append(tt.duration)
            self.peaks[group][name].append(tt.peak_speed)
            self.energy[group][name].append(tt.energy)
        lengths = {rec.trajectory.label: rec.trajectory.length for rec in run.approaches}
        lmin = min(lengths.values())
        tmin = min(tt.duration for tt in flights.values())
        t_short = min(flights[a].duration for a, L in lengths.items() if L <= lmin * (1 + _TIE))
        self.shortest_fastest[group].append(t_short <= tmin * (1 + _TIE))
        self.penalty[group].append(t_short - tmin)

    def to_dict(self) -> dict[str, Any] | None:
        if self.limits is None:
            return None
        groups = {}
        for g, per in self.times.items():
            approaches = {}
            for a, ts in per.items():
                t = np.asarray(ts)
                half = 1.96 * t.std(ddof=1) / np.sqrt(len(t)) if len(t) > 1 else 0.0
                approaches[a] = {"n": len(t), "mean_time_s": float(t.mean()), "ci95_time_s": [float(t.mean() - half),
                                                                                            float(t.mean() + half)],
                                 "mean_peak_speed": float(np.mean(self.peaks[g][a])),
                                 "mean_energy": float(np.mean(self.energy[g][a]))}
            yes = self.shortest_fastest[g]
            pen = np.asarray(self.penalty[g])
            groups[g] = {"approaches": approaches, "shortest_is_fastest": rate(int(sum(yes)), len(yes)),
                         "mean_extra_time_of_shortest_s": float(pen.mean()),
                         "max_extra_time_of_shortest_s": float(pen.max())}
        return {"limits": self.limits, "groups": groups}


def flight_markdown(report: dict[str, Any], pct: Any) -> list[str]:
    """The report's flight section (empty without flights); ``pct`` formats a rate dict."""
    fl = report.get("flight")
    if not fl:
        return []
    lim = fl["limits"]
    lines = [f"## Flight: v_max {lim['v_max']:g} m/s, a_max {lim['a_max']:g} m/s², {lim['cell_size']:g} m cells", "",
             "Time-optimal rest-to-rest flight along each curve (docs/flight.md). *Shortest = fastest*: the share of "
             "runs whose shortest curve is also the fastest to fly under the same limits (95 % Wilson interval).", "",
             "| group | shortest = fastest | mean extra time of the shortest | worst |", "| --- | --- | --- | --- |"]
    for g, gd in fl["groups"].items():
        lines.append(f"| {g} | {pct(gd['shortest_is_fastest'])} | {gd['mean_extra_time_of_shortest_s']:.3f} s | "
                     f"{gd['max_extra_time_of_shortest_s']:.3f} s |")
    lines.append("")
    for g, gd in fl["groups"].items():
        lines += [f"### {g}", "", "| approach | mean flight time [s] | 95 % CI | mean peak speed [m/s] | mean energy proxy [m²/s³] |",
                  "| --- | --- | --- | --- | --- |"]
        for a, d in gd["approaches"].items():
            lo, hi = d["ci95_time_s"]
            lines.append(f"| {a} | {d['mean_time_s']:.2f} | [{lo:.2f}, {hi:.2f}] | {d['mean_peak_speed']:.3f} | "
                         f"{d['mean_energy']:.1f} |")
        lines.append("")
    return lines


def flight_chart(report: dict[str, Any], path: Path) -> bool:
    """Mean flight time per approach (its colour) and group (hatching), with 95 % intervals; ``False``
    (nothing written) without flights."""
    fl = report.get("flight")
    if not fl:
        return False
    from .charts import save_figure, value_figure

    groups = fl["groups"]
    names = list(dict.fromkeys(a for gd in groups.values() for a in gd["approaches"]))
    series = {f"{g} (shortest = fastest in {100 * gd['shortest_is_fastest']['rate']:.0f} %)":
              {a: {"mean": d["mean_time_s"], "ci95": d["ci95_time_s"]} for a, d in gd["approaches"].items()}
              for g, gd in groups.items()}
    lim = fl["limits"]
    save_figure(value_figure(names, [("", "mean flight time [s]", series)],
                             title=f"Flight time per approach (v_max {lim['v_max']:g} m/s, a_max {lim['a_max']:g} m/s², "
                                   f"{lim['cell_size']:g} m cells)"), path)
    return True
