"""Monitor panels of the time tagging: tagged time and station delays (ms, µs); and the
corrected time the clock node re-publishes from it with its bridged delays."""
from __future__ import annotations

import numpy as np

from ...blocks import FLAG_DELAY_BRIDGED, FLAG_DELAY_UNCALIBRATED
from ...monitor.registry import Row, panel
from ...topics import CORRECTED_TIME, STATION_DELAYS, TAGGED_TIME


@panel(TAGGED_TIME, title="tagged time", node="timetag", orbit=lambda m: None)
def tagged_time_rows(msg) -> list[Row]:
    return _time_rows(msg)


@panel(CORRECTED_TIME, title="corrected time", node="clock", orbit=lambda m: None)
def corrected_time_rows(msg) -> list[Row]:
    rows = _time_rows(msg)
    if len(msg.format_counter):
        flags = np.asarray(msg.flags, dtype=np.uint8)
        rows.insert(-1, Row("bridged formats", int(np.count_nonzero(flags & FLAG_DELAY_BRIDGED))))
    return rows


def _time_rows(msg) -> list[Row]:
    n = len(msg.format_counter)
    if n == 0:
        return [Row("formats", 0)]
    flags = np.asarray(msg.flags, dtype=np.uint8)
    lockin = np.asarray(msg.lockin_seconds, dtype=np.int8)
    delay = np.asarray(msg.delay_correction_s, dtype=float)
    return [Row("formats", n, series=False),
            Row("last format", int(msg.format_counter[-1]), series=False),
            Row("station", msg.station[-1], series=False),
            Row("light time", float(msg.light_time_s[-1]) * 1e3, "ms", fmt=".3f"),
            Row("delay correction", float(delay[-1]) * 1e3, "ms", fmt=".3f"),
            Row("lock-in formats", int(np.count_nonzero(lockin))),
            Row("uncalibrated formats", int(np.count_nonzero(flags & FLAG_DELAY_UNCALIBRATED))),
            Row("revision", int(msg.revision), series=False)]


@panel(STATION_DELAYS, title="station delays", node="timetag",
       orbit=lambda m: None)
def station_delay_rows(msg) -> list[Row]:
    return [Row("station", f"{msg.station} vs {msg.reference_station}", series=False),
            Row("relative delay", msg.relative_delay_s * 1e3, "ms", sigma=msg.sigma_s * 1e3,
                fmt=".4f"),
            Row("formal error", msg.sigma_s * 1e6, "µs", fmt=".1f"),
            Row("time tags", int(msg.n_samples), series=False)]
