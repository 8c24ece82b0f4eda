"""Orbit quantities shared by the simulator and the orbit node."""
from __future__ import annotations

import numpy as np


def exposure_factor(period_s, eclipse_s, sun_distance_au):
    """Exposure factor E_x = (1/d^2) (T_orb - T_ecl) / T_orb (seed eq. 8.1).

    ``period_s``: orbital period T_orb; ``eclipse_s``: time in the Earth's shadow during that
    orbit T_ecl; ``sun_distance_au``: Earth-Sun distance d in AU.
    """
    period_s = np.asarray(period_s, dtype=float)
    return (period_s - np.asarray(eclipse_s, dtype=float)) / period_s / np.asarray(
        sun_distance_au, dtype=float) ** 2
