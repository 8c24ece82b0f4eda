"""Shared look of the report's figures: mission units on axes, one colour per station,
the time axis in mission days. Figures are drawn on ``matplotlib.figure.Figure`` with the
Agg canvas (headless; no pyplot state)."""
from __future__ import annotations

import numpy as np

from ..mission.timescales import mission_day

DPI = 110
#: one colour per station code, stable across figures
STATION_COLOURS = {"ODW": "tab:blue", "GDS": "tab:red", "PER": "tab:green",
                   "KRU": "tab:purple"}
TRUTH = dict(color="0.25", lw=1.0, ls="--", label="truth")


def station_colour(code: str) -> str:
    palette = ["tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]
    return STATION_COLOURS.get(code, palette[sum(map(ord, code)) % len(palette)])


def day(utc_s) -> np.ndarray:
    """UTC POSIX s -> mission day (days since 1989-01-01), the seed's time axis."""
    return mission_day(utc_s)


def day_axis(ax) -> None:
    """Label a mission-day time axis; plain tick numbers (no offset text to collide)."""
    ax.set_xlabel("mission day (days since 1989-01-01 UTC)")
    ax.ticklabel_format(axis="x", useOffset=False, style="plain")


def min_span(ax, x, days: float = 1.0) -> None:
    """At least ``days`` of time axis around the points (one point alone would get an
    automatic window of weeks)."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size and x.max() - x.min() < days:
        mid = (x.max() + x.min()) / 2
        ax.set_xlim(mid - days / 2, mid + days / 2)


def residual_axis(ax) -> None:
    """A residual panel: the zero line, and room so that points do not sit on the frame."""
    ax.axhline(0, color="0.4", lw=0.8)
    ax.margins(y=0.25)


def plain_y(ax) -> None:
    ax.ticklabel_format(axis="y", useOffset=False, style="plain")


def legend(ax) -> None:
    """A legend right of the axes (never over the data), when there is anything to label."""
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0),
                  borderaxespad=0.0, framealpha=0.85)


def with_gaps(x: np.ndarray, *ys: np.ndarray, max_step: float):
    """x and ys with NaN inserted where x jumps by more than ``max_step`` (a line or a band
    never bridges a gap in the data)."""
    cut = np.flatnonzero(np.diff(x) > max_step) + 1
    return (np.insert(np.asarray(x, float), cut, np.nan),
            *(np.insert(np.asarray(y, float), cut, np.nan) for y in ys))


def new_axes(fig, rows: int, sharex: bool = True, height_ratios=None):
    """``rows`` stacked axes with a shared time axis (labels on the bottom one only)."""
    axes = fig.subplots(rows, 1, sharex=sharex, squeeze=False,
                        gridspec_kw={"height_ratios": height_ratios} if height_ratios else None)
    axes = list(axes[:, 0])
    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.5)
    return axes
