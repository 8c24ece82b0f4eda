"""Monitor panel of the orbit events (distances in km, times in h and min)."""
from __future__ import annotations

from ...monitor.registry import Row, panel
from ...topics import ORBIT_EVENTS


@panel(ORBIT_EVENTS, title="orbit events", node="orbit")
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
