"""Gyro readings as the core needs them: sorted, unique, finite, not saturated; what was left
out counted by reason, so that the stage can ``reject(reason, detail, count)`` and go on."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: counts this close to the int32 limits are a saturated readout
SATURATION_COUNTS = 2**31 - 2


@dataclass(frozen=True)
class CleanReadings:
    """``obt_ticks`` (sorted, unique) and ``rate_rad_s`` of one gyro; ``rejected``: reason ->
    number of readings left out."""
    obt_ticks: np.ndarray
    rate_rad_s: np.ndarray
    rejected: dict = field(default_factory=dict)


def clean_readings(obt_ticks, counts, quantum_rad: float, integration_s: float) -> CleanReadings:
    """One gyro's readings (``GyroBlock`` fields, possibly several blocks concatenated) put in
    OBT order: a reading whose OBT repeats an earlier one is left out ("obt_repeated", the
    first kept), readings out of order are sorted ("obt_backwards" counts them), saturated
    counts ("counts_saturated") left out. A quantum or integration time that is not positive
    and finite leaves nothing ("quantum_invalid")."""
    ticks = np.asarray(obt_ticks, np.int64)
    c = np.asarray(counts, np.int64)
    rejected: dict[str, int] = {}
    if not (np.isfinite(quantum_rad) and quantum_rad > 0 and np.isfinite(integration_s)
            and integration_s > 0):
        if len(ticks):
            rejected["quantum_invalid"] = int(len(ticks))
        return CleanReadings(np.zeros(0, np.int64), np.zeros(0), rejected)
    step = np.diff(ticks)
    if not step.size or step.min() > 0:
        # in order and unique, as telemetry mostly is: no sort (the same rows; a day's
        # blocks took 0.2 s through the general path)
        sat = np.abs(c) >= SATURATION_COUNTS
        if not sat.any():
            return CleanReadings(ticks.copy(), c * (quantum_rad / integration_s), rejected)
    backwards = int(np.sum(step < 0))
    if backwards:
        rejected["obt_backwards"] = backwards
    order = np.argsort(ticks, kind="stable")
    ticks, c = ticks[order], c[order]
    first = np.r_[True, np.diff(ticks) != 0]
    if (~first).any():
        rejected["obt_repeated"] = int((~first).sum())
    sat = np.abs(c) >= SATURATION_COUNTS
    if sat.any():
        rejected["counts_saturated"] = int((sat & first).sum())
    keep = first & ~sat
    return CleanReadings(ticks[keep], c[keep] * (quantum_rad / integration_s), rejected)
