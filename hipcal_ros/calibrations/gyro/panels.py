"""Monitor panels of the gyro node: the latest calibration of each gyro (rates in mas/s and
″/s), the de-storages found and the calibrated rates."""
from __future__ import annotations

import numpy as np

from ...blocks import GyroCalibration
from ...mission.constants import ARCSEC_RAD, MAS_RAD, OBT_TICK_HZ
from ...monitor.registry import Row, panel
from ...topics import GYRO_CALIBRATION, GYRO_DESTORAGE, GYRO_RATES

QUALITY_BITS = {GyroCalibration.QUALITY_CUT_SHORT: "cut short",
                GyroCalibration.QUALITY_FEW_READINGS: "few readings",
                GyroCalibration.QUALITY_EXCLUDED: "much excluded",
                GyroCalibration.QUALITY_NO_DATA: "no data",
                GyroCalibration.QUALITY_FAILING: "failing"}


def quality_text(bits: int) -> str:
    names = [name for bit, name in QUALITY_BITS.items() if bits & bit]
    return ", ".join(names) if names else "nominal"


@panel(GYRO_CALIBRATION, title="gyro calibration", node="gyro")
def gyro_rows(msg) -> list[Row]:
    g = int(msg.gyro_id)
    err = np.sqrt(np.maximum(np.diag(np.asarray(msg.covariance, float).reshape(4, 4)), 0.0))
    rows = [Row(f"gyro {g} orbit", int(msg.orbit), series=False)]
    for k, axis in enumerate("xyz"):
        rows.append(Row(f"gyro {g} response {axis}", float(msg.response[k]), sigma=float(err[k]),
                        fmt=".6f"))
    rows += [Row(f"gyro {g} drift", msg.drift_rad_s / MAS_RAD, "mas/s", sigma=err[3] / MAS_RAD,
                 fmt=".3f"),
             Row(f"gyro {g} noise", msg.noise_rad_s / ARCSEC_RAD, "″/s", fmt=".4f"),
             Row(f"gyro {g} lag-1", float(msg.lag1_correlation), fmt=".3f"),
             Row(f"gyro {g} used / rejected", f"{msg.n_used} / {msg.n_rejected}", series=False),
             Row(f"gyro {g} excluded stretches", len(msg.excluded_start_obt_s), series=False),
             Row(f"gyro {g} quality", quality_text(int(msg.quality)), series=False),
             Row(f"gyro {g} revision", int(msg.revision), series=False)]
    return rows


@panel(GYRO_DESTORAGE, title="gyro de-storages", node="gyro")
def destorage_rows(msg) -> list[Row]:
    spin_up = (msg.spin_up_end_obt_ticks - msg.spin_up_start_obt_ticks) / OBT_TICK_HZ
    running = (msg.spin_down_start_obt_ticks - msg.spin_up_end_obt_ticks) / OBT_TICK_HZ
    spin_down = (msg.spin_down_end_obt_ticks - msg.spin_down_start_obt_ticks) / OBT_TICK_HZ
    return [Row("gyro tested", int(msg.gyro_id), series=False),
            Row("spin-up start", msg.spin_up_start_obt_ticks / OBT_TICK_HZ, "OBT s", fmt=".2f",
                series=False),
            Row("spin-up", spin_up, "s", sigma=msg.sigma_s, fmt=".2f"),
            Row("running", running / 60, "min", fmt=".2f"),
            Row("spin-down", spin_down, "s", sigma=msg.sigma_s, fmt=".2f"),
            Row("revision", int(msg.revision), series=False)]


@panel(GYRO_RATES, title="calibrated rates", node="gyro")
def rate_rows(msg) -> list[Row]:
    cov = np.asarray(msg.covariance, float).reshape(-1, 6)
    rows = [Row("frames", len(msg.obt_ticks), series=False),
            Row("calibration orbit", int(msg.calibration_orbit), series=False),
            Row("gyros", ", ".join(str(int(g)) for g in msg.gyro_ids), series=False)]
    if len(msg.obt_ticks):
        for axis, w, c in (("x", msg.wx_rad_s, 0), ("y", msg.wy_rad_s, 3), ("z", msg.wz_rad_s, 5)):
            rows.append(Row(f"ω{axis} (last frame)", float(w[-1]) / ARCSEC_RAD, "″/s",
                            sigma=float(np.sqrt(cov[-1, c])) / ARCSEC_RAD, fmt=".4f"))
    return rows
