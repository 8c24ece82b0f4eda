"""Monitor panels of the clock node: its solution (rates in µs/s, times in µs and h) and the
station delays it bridged (ms, µs, h)."""
from __future__ import annotations

import numpy as np

from ...blocks import ClockSolution
from ...mission.constants import OBT_TICK_HZ
from ...monitor.registry import Row, panel
from ...topics import CLOCK_SOLUTION, CLOCK_STATION_DELAYS

OBT_TICK_S = 1.0 / OBT_TICK_HZ


QUALITY_BITS = {ClockSolution.QUALITY_FEW_TAGS: "few tags",
                ClockSolution.QUALITY_SINGLE_STATION: "single station",
                ClockSolution.QUALITY_COUNTER_RESET: "counter reset",
                ClockSolution.QUALITY_OUTLIERS: "outliers", ClockSolution.QUALITY_NO_DATA: "no data"}


def quality_text(bits: int) -> str:
    names = [name for bit, name in QUALITY_BITS.items() if bits & bit]
    return ", ".join(names) if names else "nominal"


@panel(CLOCK_SOLUTION, title="clock solution", node="clock")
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
            from ...clock_model import offset_s
            from ...convert import to_block
            mid = 0.5 * (msg.obt_start_ticks + msg.obt_end_ticks) * OBT_TICK_S
            value, err = offset_s(to_block(msg), np.array([mid]))
            rows.insert(1, Row("TT − OBT at mid-orbit", float(value[0]), "s",
                               sigma=float(err[0]), fmt=".6f"))
        except (ValueError, TypeError):
            pass   # a model the evaluator refuses: the other rows still show
    return rows


@panel(CLOCK_STATION_DELAYS, title="bridged station delays", node="clock")
def bridged_delay_rows(msg) -> list[Row]:
    """A stretch the clock fitted with a free zero point: the station's delay correction
    relative to the references the fit is tied to, over the stretch it holds for."""
    return [Row("station", f"{msg.station} vs {msg.reference_station}", series=False),
            Row("relative delay", msg.relative_delay_s * 1e3, "ms", sigma=msg.sigma_s * 1e3,
                fmt=".4f"),
            Row("formal error", msg.sigma_s * 1e6, "µs", fmt=".1f"),
            Row("stretch", (msg.valid_to_utc_s - msg.valid_from_utc_s) / 3600.0, "h", fmt=".2f",
                series=False),
            Row("time tags", int(msg.n_samples), series=False),
            Row("method", msg.method or "?", series=False),
            Row("revision", int(msg.revision), series=False)]
