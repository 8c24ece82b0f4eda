"""The registration point of monitor panels: one function per solution topic turning its
latest message into rows of key values in mission units.

A calibration adds its panel without touching the monitor::

    from hipcal_ros.monitor.registry import Row, panel

    @panel("/hipcal/gyro/calibration", title="gyro calibration", node="gyro")
    def gyro_rows(msg):
        return [Row("drift x", msg.drift_x_rad_s * RAD_TO_MAS, "mas/s", sigma=...)]

in a module of its own (``calibrations/<name>/panels.py``) that its plugin.py lists as
``panels``: :func:`panels` imports every such module. Each :class:`Row` with a numeric value is also a series: the monitor
draws a sparkline of its last values.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable


@dataclasses.dataclass(frozen=True)
class Row:
    """One key value of a panel: ``value`` (already in ``unit``), its formal error
    ``sigma`` (same unit; None: the message gives none) and a format spec."""

    key: str
    value: Any
    unit: str = ""
    sigma: float | None = None
    fmt: str = ".6g"
    #: kept as a series (sparkline) when numeric
    series: bool = True

    def value_text(self) -> str:
        if isinstance(self.value, float):
            text = format(self.value, self.fmt) if math.isfinite(self.value) else str(self.value)
        else:
            text = str(self.value)
        if self.sigma is not None:
            text += f" ± {format(self.sigma, '.2g')}"
        return text + (f" {self.unit}" if self.unit else "")

    @property
    def numeric(self) -> float | None:
        if isinstance(self.value, bool) or not isinstance(self.value, (int, float)):
            return None
        return float(self.value)


@dataclasses.dataclass(frozen=True)
class Panel:
    topic: str
    title: str
    node: str             # the node expected to publish it (the graph may say otherwise)
    rows: Callable[[Any], list[Row]]
    #: the message's orbit (shown in the header), or None
    orbit: Callable[[Any], int | None]


PANELS: dict[str, Panel] = {}

#: modules that register panels besides the calibrations' own (their plugins list those)
PANEL_MODULES: list[str] = []


def panel(topic: str, *, title: str, node: str,
          orbit: Callable[[Any], int | None] | None = None):
    """Register ``fn(msg) -> list[Row]`` as the panel of ``topic``."""
    def register(fn: Callable[[Any], list[Row]]):
        if topic in PANELS and PANELS[topic].rows is not fn:
            raise ValueError(f"a panel for {topic} is already registered")
        PANELS[topic] = Panel(topic, title, node, fn,
                              orbit or (lambda m: getattr(m, "orbit", None)))
        return fn
    return register


def panels() -> dict[str, Panel]:
    """Every registered panel, by topic (importing the panel modules first)."""
    import importlib

    from ..framework.registry import import_modules
    import_modules("panels")
    for name in PANEL_MODULES:
        importlib.import_module(name)
    return dict(PANELS)


def stamp_utc_s(msg: Any) -> float | None:
    """Data time of a message: its header stamp, UTC POSIX s (None without a header)."""
    header = getattr(msg, "header", None)
    if header is None:
        return None
    return header.stamp.sec + header.stamp.nanosec * 1e-9
