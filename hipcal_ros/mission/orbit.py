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


# -- the mission's orbit numbers ---------------------------------------------------------
#: Launch, 1989-08-08T00:00 UTC (POSIX s): orbit numbers count the apogees since then
#: ("the successive apogee passages received a monotonically increasing 'orbit number'",
#: seed 8.1); the first apogee after launch opens orbit 1.
LAUNCH_UTC_S = 618_537_600.0
#: UTC of orbit 1's apogee (POSIX s), 7.5 h after launch: the mission's orbit as the
#: simulator flies it (``config/scenario_default.yaml``: mean anomaly 120 deg at the elements
#: epoch 1989-01-01; tests/unit/test_orbit_numbering.py checks the two agree).
FIRST_APOGEE_UTC_S = 618_564_704.1
#: The period at two mission days (day, s), linear in between and beyond: 38343 s at the
#: start of the observations (day 300; scenario_default, from seed Table 8.1's 10.650 h) and
#: 38327 s near day 1030 (seed 8.1). Counting with it misses the true apogees by at most
#: 0.03 orbit over the mission (drag makes the decay uneven), far inside the half orbit a
#: number may be off before it rounds to the wrong one.
PERIOD_AT_DAYS_S = ((300.0, 38_343.0), (1030.0, 38_327.0))
_MISSION_DAY0_UTC_S = 599_616_000.0   # mission day 0 = 1989-01-01 (mission.constants)


def orbits_since_first_apogee(utc_s):
    """Orbits elapsed from orbit 1's apogee to ``utc_s`` (UTC POSIX s; fractional): the
    integral of dt / T(t) with the mission's period T linear in time (:data:`PERIOD_AT_DAYS_S`)."""
    (d0, p0), (d1, p1) = PERIOD_AT_DAYS_S
    rate = (p1 - p0) / ((d1 - d0) * 86_400.0)              # dT/dt, s/s

    def period(t):
        return p0 + rate * (t - (_MISSION_DAY0_UTC_S + d0 * 86_400.0))
    utc_s = np.asarray(utc_s, dtype=float)
    return np.log(period(utc_s) / period(FIRST_APOGEE_UTC_S)) / rate


def mission_orbit_number(apogee_utc_s):
    """The mission's number of the orbit an apogee opens (apogees since launch, the first
    being orbit 1; seed 8.1), from the apogee's UTC (POSIX s) alone: the nearest whole count of
    :func:`orbits_since_first_apogee`, plus one. Valid for apogee instants (a time between
    apogees rounds to the nearer one) from launch to the mission's end and some years beyond."""
    return (1 + np.rint(orbits_since_first_apogee(apogee_utc_s))).astype(np.int64)
