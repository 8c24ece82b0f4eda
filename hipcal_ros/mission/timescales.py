"""UTC (POSIX seconds, leap seconds not counted) to TT and Julian dates, with pyerfa.

ERFA represents UTC as a "quasi Julian date" whose days may hold 86 401 s; a POSIX day always
holds 86 400 s, so POSIX / 86400 + 2440587.5 is that quasi-JD except inside a leap second.
"""
from __future__ import annotations

import erfa
import numpy as np

from .constants import DAY_S, J2000_JD, MISSION_DAY0_UTC_S

POSIX_EPOCH_JD = 2440587.5


def utc_jd(utc_s):
    """UTC POSIX s -> (jd1, jd2) quasi-JD split for full precision."""
    utc_s = np.asarray(utc_s, dtype=float)
    days = np.floor(utc_s / DAY_S)
    return POSIX_EPOCH_JD + days, (utc_s - days * DAY_S) / DAY_S


def tt_jd(utc_s):
    """UTC POSIX s -> TT as (jd1, jd2), leap seconds from ERFA's table."""
    tai1, tai2 = erfa.utctai(*utc_jd(utc_s))
    return erfa.taitt(tai1, tai2)


def tt_s_from_utc_s(utc_s):
    """TT seconds since J2000.0 (2000-01-01T12:00:00 TT) of a UTC POSIX instant
    (CONTRACT.md: TT = TAI + 32.184 s)."""
    tt1, tt2 = tt_jd(utc_s)
    return ((tt1 - J2000_JD) + tt2) * DAY_S


def utc_s_from_iso(text: str) -> float:
    """'YYYY-MM-DD[THH:MM:SS]' (UTC) -> POSIX s."""
    import datetime as dt
    value = dt.datetime.fromisoformat(text)
    if value.tzinfo is None:
        value = value.replace(tzinfo=dt.timezone.utc)
    return value.timestamp()


def mission_day(utc_s):
    """Mission day number (days since 1989-01-01 UTC, fractional)."""
    return (np.asarray(utc_s, dtype=float) - MISSION_DAY0_UTC_S) / DAY_S
