"""The one registration point of the report (``hipcal report``): each calibration registers
its figures with :func:`figure` and its tables with :func:`table` in a module of its own
(``calibrations/<name>/report.py``, listed as ``report`` in its plugin.py), never by editing
the framework.

A figure function takes ``(fig, data, truth)``: a ``matplotlib.figure.Figure`` to draw on,
the decoded blocks of its topics (topic -> list of blocks, in bag order) and the simulator's
truth (``sim.truth_reader.Truth``) or None; it returns what it plotted, series name ->
number of points, so that tests can check it against the bag. A figure may raise
:class:`Skip` when its topics hold nothing it can draw (e.g. no apogee with a period yet).

A table function takes ``(data, truth)`` and returns a :class:`Table`.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable

FigureFunction = Callable[[Any, dict[str, list[Any]], Any], dict[str, int]]


class Skip(Exception):
    """A figure or table with nothing to show; the message says why (listed as skipped)."""


@dataclasses.dataclass(frozen=True)
class FigureSpec:
    name: str                       # file name stem, unique
    topics: tuple[str, ...]         # every one must be present in the input
    title: str
    function: FigureFunction
    size_in: tuple[float, float]    # width, height, inches (at the report's dpi)
    caption: str
    optional: tuple[str, ...] = ()  # passed when present (e.g. eclipses to shade)


@dataclasses.dataclass(frozen=True)
class Table:
    """Rows of formatted cells; ``values`` keeps the numbers behind them (for tests)."""
    columns: tuple[str, ...]
    rows: list[tuple[str, ...]]
    values: list[tuple[Any, ...]] = dataclasses.field(default_factory=list)
    note: str = ""


@dataclasses.dataclass(frozen=True)
class TableSpec:
    name: str
    topics: tuple[str, ...]
    title: str
    function: Callable[[dict[str, list[Any]], Any], Table]
    optional: tuple[str, ...] = ()


FIGURES: list[FigureSpec] = []
TABLES: list[TableSpec] = []


def _unique(name: str, specs) -> None:
    if any(s.name == name for s in specs):
        raise ValueError(f"report item {name!r} registered twice")


def figure(name: str, topics, title: str, size_in=(10.0, 6.5), caption: str = "",
           optional=()) -> Callable[[FigureFunction], FigureFunction]:
    """Register a figure drawn from ``topics`` (skipped when one of them is absent) and
    ``optional`` topics (in ``data`` only when the input has them)."""
    def register(function: FigureFunction) -> FigureFunction:
        _unique(name, FIGURES)
        FIGURES.append(FigureSpec(name, tuple(topics), title, function, tuple(size_in),
                                  " ".join((caption or (function.__doc__ or "")).split()),
                                  tuple(optional)))
        return function
    return register


def table(name: str, topics, title: str, optional=()):
    """Register a table computed from ``topics`` (skipped when one of them is absent) and
    ``optional`` topics (in ``data`` only when the input has them)."""
    def register(function):
        _unique(name, TABLES)
        TABLES.append(TableSpec(name, tuple(topics), title, function, tuple(optional)))
        return function
    return register
