"""The built-in monitor panels: orbit events, corrected time, station delays, clock
solution. Values in mission units: ms, µs, km, min, h; rates in µs/s."""
from __future__ import annotations

import numpy as np

from .registry import Row, panel

OBT_TICK_S = 1.0 / 230400.0


@panel("/hipcal/orbit/events", title="orbit events", node="orbit")
def orbit_event_rows(msg) -> list[Row]:
    rows = [Row("event", msg.kind, series=False),
            Row("altitude", msg.altitude_m / 1e3, "km", fmt=".1f")]
    if msg.kind == "apogee" and msg.period_s > 0:
        rows += [Row("period", msg.period_s / 3600.0, "h", fmt=".5f"),
                 Row("eclipse in orbit", msg.eclipse_s / 60.0, "min", fmt=".2f"),
                 Row("exposure factor E_x", msg.exposure_factor, fmt=".5f")]
    if msg.kind == "eclipse_exit":
        rows.append(Row("eclipse length", msg.eclipse_duration_s / 60.0, "min", fmt=".2f"))
    return rows


@panel("/hipcal/time/corrected", title="corrected time", node="timetag", orbit=lambda m: None)
def corrected_time_rows(msg) -> list[Row]:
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
            Row("uncalibrated formats", int(np.count_nonzero(flags & 4))),
            Row("revision", int(msg.revision), series=False)]


@panel("/hipcal/time/station_delays", title="station delays", node="timetag",
       orbit=lambda m: None)
def station_delay_rows(msg) -> list[Row]:
    return [Row("station", f"{msg.station} vs {msg.reference_station}", series=False),
            Row("relative delay", msg.relative_delay_s * 1e3, "ms", sigma=msg.sigma_s * 1e3,
                fmt=".4f"),
            Row("formal error", msg.sigma_s * 1e6, "µs", fmt=".1f"),
            Row("time tags", int(msg.n_samples), series=False)]


QUALITY_BITS = {1: "few tags", 2: "single station", 4: "counter reset", 8: "outliers",
                16: "no data"}


def quality_text(bits: int) -> str:
    names = [name for bit, name in QUALITY_BITS.items() if bits & bit]
    return ", ".join(names) if names else "nominal"


@panel("/hipcal/clock/solution", title="clock solution", node="clock")
def clock_rows(msg) -> list[Row]:
    rows = [Row("OBT span", (msg.obt_end_ticks - msg.obt_start_ticks) * OBT_TICK_S / 3600.0,
                "h", fmt=".3f", series=False),
            Row("mean rate", msg.mean_rate * 1e6, "µs/s", fmt=".4f"),
            Row("rate range", (msg.max_rate - msg.min_rate) * 1e6, "µs/s", fmt=".4f"),
            Row("rms residual", msg.rms_residual_s * 1e6, "µs", fmt=".1f"),
            Row("tags used / rejected", f"{msg.n_used} / {msg.n_rejected}", series=False),
            Row("breaks", len(msg.break_obt_s), series=False),
            Row("quality", quality_text(int(msg.quality)), series=False),
            Row("revision", int(msg.revision), series=False)]
    sigma = np.asarray(msg.coefficient_sigma_s, dtype=float)
    if sigma.size:
        rows.insert(4, Row("coefficient σ (median)", float(np.median(sigma)) * 1e6, "µs",
                           fmt=".2f"))
    if len(msg.break_size_s):
        rows.append(Row("last break", float(msg.break_size_s[-1]) * 1e3, "ms", fmt=".3f"))
    if msg.coefficients and msg.knots_obt_s:
        try:
            from ..clock_model import offset_s
            from ..convert import to_block
            mid = 0.5 * (msg.obt_start_ticks + msg.obt_end_ticks) * OBT_TICK_S
            value, err = offset_s(to_block(msg), np.array([mid]))
            rows.insert(1, Row("TT − OBT at mid-orbit", float(value[0]), "s",
                               sigma=float(err[0]), fmt=".6f"))
        except (ValueError, TypeError):
            pass   # a model the evaluator refuses: the other rows still show
    return rows
