"""Success-rate bar charts (the report's Fig. 15/16/19, ``diff --png``): approaches in their palette colours.

Every chart has the approaches on the x axis, each bar in its approach's colour
(:mod:`uavlog.palette`, the same as the curves in the viewer), with its 95 % Wilson
interval. Several *series* (grid sizes, verdicts, archive A and B) sit side by side per
approach and differ by fill and hatching, which the legend names; the legend sits below
the axes, never over a bar. Value labels stand above the interval's cap. The exact
validator's rate, when drawn, is a white diamond (in the legend too). A bar without
data says "no data"; a chart without any says so across the axes.

:func:`value_figure` draws means (flight time, planning time, flown length, replans) the
same way, with 95 % confidence intervals; the x axis may name planners instead of
approaches (their colours: :data:`uavlog.palette.ALGORITHM_COLORS`).
"""

from __future__ import annotations

import os
from typing import Any, Callable, Iterator

import numpy as np

from .palette import hex_color, unit_color

__all__ = ["VERDICT_LABELS", "SERIES_STYLES", "bar_panel", "success_figure", "value_panel", "value_figure",
           "save_figure"]

#: How charts name the four verdict columns (``uavlog.rows.VERDICT_COLUMNS``).
VERDICT_LABELS = {"rounding_safety": "rounding + buffer", "rounding": "rounding", "exact_safety": "exact + buffer",
                  "exact": "exact"}
#: Fill opacity and hatch of the 1st, 2nd, ... series of a chart.
SERIES_STYLES = ({"alpha": 1.0, "hatch": None}, {"alpha": 0.35, "hatch": "////"}, {"alpha": 0.15, "hatch": "...."},
                 {"alpha": 0.15, "hatch": "xxxx"})
_EXACT_MARKER = {"marker": "D", "s": 22, "facecolor": "white", "edgecolor": "black", "linewidth": 1.0, "zorder": 4}


def _rate(table: dict[str, Any], approach: str, column: str) -> dict | None:
    st = table.get(approach)
    r = None if st is None else st["success"].get(column)
    return r if r and r["n"] and r["rate"] is not None and np.isfinite(r["rate"]) else None


def _bar(ax: Any, pos: float, width: float, name: str, style: dict, v: float, lo: float, hi: float, label: str,
         pad: float, narrow: bool) -> None:
    """One bar in ``name``'s colour and the series' fill, its interval, and its value label ``pad`` above the cap."""
    rgb = unit_color(name)
    ax.bar(pos, v, width * 0.88, color=(*rgb, style["alpha"]), edgecolor=rgb, hatch=style["hatch"], linewidth=1.0)
    ax.errorbar(pos, v, yerr=[[v - lo], [hi - v]], fmt="none", ecolor="black", elinewidth=0.9, capsize=2.5)
    ax.text(pos, hi + pad, label, ha="center", va="bottom", fontsize=6.5 if narrow else 7, rotation=90 if narrow else 0)


def _no_data(ax: Any, pos: float, y: float) -> None:
    ax.text(pos, y, "no data", rotation=90, ha="center", va="bottom", fontsize=6.5, color="0.35")


def _slots(names: list[str], series: dict[str, Any]) -> Iterator[tuple[int, dict, float, float, Any, str, bool]]:
    """``(series index, style, position, width, table, name, narrow)`` of every bar slot of a panel."""
    k = max(len(series), 1)
    width = 0.8 / k
    narrow = k * len(names) > 10  # value labels stand upright on narrow bars
    for j, table in enumerate(series.values()):
        style = SERIES_STYLES[j % len(SERIES_STYLES)]
        for i, a in enumerate(names):
            yield j, style, i + (j - (k - 1) / 2) * width, width, table, a, narrow


def _x_axis(ax: Any, names: list[str]) -> None:
    slanted = len(names) > 4
    ax.set_xticks(np.arange(len(names)), names, rotation=20 if slanted else 0,
                  ha="right" if slanted else "center", rotation_mode="anchor")
    for tick, a in zip(ax.get_xticklabels(), names):
        tick.set_color(hex_color(a))
    ax.set_xlim(-0.6, len(names) - 0.4)
    ax.grid(axis="y", alpha=0.3)


def bar_panel(ax: Any, approaches: list[str], series: dict[str, dict[str, Any]], column: str, *,
              exact_column: str | None = None) -> bool:
    """Draw one panel: per approach, one bar per series for the verdict ``column``.

    Parameters
    ----------
    ax : a matplotlib Axes.
    approaches : the x axis, in order.
    series : label -> {approach: {"success": {column: rate dict (n, rate, ci95)}}}.
    column : the verdict drawn as bars.
    exact_column : also mark this verdict's rate with a diamond on each bar.

    Returns
    -------
    bool : whether any bar had data.
    """
    drawn = False
    for _j, style, pos, width, table, a, narrow in _slots(approaches, series):
        r = _rate(table, a, column)
        if r is None:
            _no_data(ax, pos, 2)
            continue
        drawn = True
        v, lo, hi = 100 * r["rate"], 100 * r["ci95"][0], 100 * r["ci95"][1]
        _bar(ax, pos, width, a, style, v, lo, hi, f"{v:.1f}", 1.5, narrow)
        x = _rate(table, a, exact_column) if exact_column else None
        if x is not None:
            ax.scatter([pos], [100 * x["rate"]], **_EXACT_MARKER)
    _x_axis(ax, approaches)
    ax.set_ylim(0, 119)  # room above 100 % for the labels over the caps
    ax.set_yticks(np.arange(0, 101, 20))
    return drawn


def _mean(table: dict[str, Any], name: str) -> dict | None:
    m = table.get(name)
    return m if m and m.get("mean") is not None and np.isfinite(m["mean"]) else None


def _label(v: float, digits: int | None) -> str:
    """A bar's value: ``digits`` decimals, or (``None``) one at 1 and above, 3 significant digits below."""
    if digits is None:
        return f"{v:.1f}" if abs(v) >= 1 else f"{v:.3g}"
    return f"{v:.{digits}f}"


def value_panel(ax: Any, names: list[str], series: dict[str, dict[str, Any]], *, digits: int | None = None) -> bool:
    """Draw one panel of means: per name (approach or algorithm), one bar per series, with its interval.

    ``series``: label -> {name: {"mean": value, "ci95": [lo, hi]}} (a missing name or a
    ``None`` mean is "no data"). Labels stand above the caps, as on :func:`bar_panel`.
    Returns whether any bar had data.
    """
    tops = [_mean(t, a)["ci95"][1] for t in series.values() for a in names if _mean(t, a)]
    top = max([v for v in tops if np.isfinite(v)] + [0.0]) or 1.0
    drawn = False
    for _j, style, pos, width, table, a, narrow in _slots(names, series):
        m = _mean(table, a)
        if m is None:
            _no_data(ax, pos, 0.02 * top)
            continue
        drawn = True
        lo, hi = (float(v) for v in m["ci95"])
        _bar(ax, pos, width, a, style, float(m["mean"]), lo, hi, _label(float(m["mean"]), digits), 0.015 * top, narrow)
    _x_axis(ax, names)
    ax.set_ylim(0, top * (1.3 if len(series) * len(names) > 10 else 1.19))  # room above the caps for the labels
    return drawn


def _legend_handles(series: list[str], exact_label: str | None, interval: str = "95 % Wilson interval") -> list[Any]:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    grey = (0.45, 0.45, 0.45)
    handles: list[Any] = [Patch(facecolor=(*grey, s["alpha"]), edgecolor=grey, hatch=s["hatch"], label=label)
                          for label, s in zip(series, SERIES_STYLES * (len(series) // len(SERIES_STYLES) + 1))]
    handles.append(Line2D([], [], color="black", marker="_", markersize=8, linewidth=0.9, label=interval))
    if exact_label:
        m = _EXACT_MARKER
        handles.append(Line2D([], [], linestyle="none", marker=m["marker"], markersize=5.5,
                              markerfacecolor=m["facecolor"], markeredgecolor=m["edgecolor"], label=exact_label))
    return handles


def _panels(n: int, draw: Callable[[Any, int], bool], *, title: str, handles: Callable[[], list[Any]], no_data: str,
            sharey: bool) -> Any:
    """A figure of ``n`` panels (2 per row), ``draw(ax, i)`` filling panel ``i``, one legend below them all;
    a figure without any data says ``no_data`` instead."""
    # The object-oriented API on the Agg canvas, not pyplot: the same pixels, without importing pyplot's
    # figure manager (a report's charts are drawn in a fresh process; pyplot adds 0.15 s to its start)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows, cols = (n + 1) // 2 if n > 1 else 1, 2 if n > 1 else 1
    width = 7.5 if n == 1 else 12.0
    fig = Figure(figsize=(width, 3.2 * rows + 1.3))
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False, sharey=sharey)
    drawn = False
    for i, ax in enumerate(axes.flat[:n]):
        drawn |= draw(ax, i)
    for ax in axes.flat[n:]:
        ax.set_axis_off()
    fig.suptitle(title, fontsize=11)
    if not drawn:
        for ax in axes.flat:
            ax.clear()
            ax.set_axis_off()
        axes.flat[0].text(0.5, 0.5, no_data, ha="center", va="center", fontsize=12, transform=axes.flat[0].transAxes)
        fig.tight_layout()
        return fig
    hs = handles()
    # at most 4 entries per legend row, fewer when the longest would not fit the figure's width
    # (~0.062 in per character at 8 pt, plus the handle)
    widths = sorted((0.062 * len(h.get_label()) + 0.45 for h in hs), reverse=True)
    ncol = max([k for k in range(1, min(len(hs), 4) + 1) if sum(widths[:k]) <= width] or [1])
    fig.legend(handles=hs, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.04 + 0.04 * ((len(hs) - 1) // ncol + 1), 1, 1))
    return fig


def success_figure(approaches: list[str], series: dict[str, dict[str, Any]], columns: list[str], *, title: str,
                   exact_columns: dict[str, str] | None = None, no_data: str = "no data") -> Any:
    """A matplotlib Figure of :func:`bar_panel` panels, one per verdict in ``columns`` (2 per row),
    with one legend below them; a figure without any data says ``no data`` instead.

    ``exact_columns`` maps a bar verdict to the exact verdict marked on its bars.
    """
    n = len(columns)

    def draw(ax: Any, i: int) -> bool:
        column = columns[i]
        ok = bar_panel(ax, approaches, series, column, exact_column=(exact_columns or {}).get(column))
        if n > 1:
            ax.set_title(VERDICT_LABELS.get(column, column), fontsize=10)
        if i % 2 == 0:
            ax.set_ylabel("success rate [%]")
        return ok

    exact_label = None
    if exact_columns:
        exact_label = "exact validator, same buffer setting" if n == 1 else "exact validator"
    return _panels(n, draw, title=title, handles=lambda: _legend_handles(list(series), exact_label), no_data=no_data,
                   sharey=True)


def value_figure(names: list[str], panels: list[tuple[str, str, dict[str, dict[str, Any]]]], *, title: str,
                 interval: str = "95 % confidence interval", no_data: str = "no data", digits: int | None = None) -> Any:
    """A matplotlib Figure of :func:`value_panel` panels, one per ``(panel title, y label, series)``
    (2 per row; every panel has the same series), with one legend below them."""
    n = len(panels)

    def draw(ax: Any, i: int) -> bool:
        head, ylabel, series = panels[i]
        ok = value_panel(ax, names, series, digits=digits)
        if head:
            ax.set_title(head, fontsize=10)
        ax.set_ylabel(ylabel)
        return ok

    labels = list(panels[0][2]) if panels else []
    return _panels(n, draw, title=title, handles=lambda: _legend_handles(labels, None, interval), no_data=no_data,
                   sharey=False)


def save_figure(fig: Any, path: str | os.PathLike, *, dpi: int = 110) -> None:
    """Write a figure of :func:`success_figure` to a PNG and release it."""
    try:
        fig.savefig(path, dpi=dpi)
    finally:
        fig.clear()  # not a pyplot figure: nothing to close, its memory goes with it
