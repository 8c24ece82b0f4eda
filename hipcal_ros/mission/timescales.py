"""UTC (POSIX seconds, leap seconds not counted) to TT and Julian dates, with pyerfa.

ERFA represents UTC as a "quasi Julian date" whose days may hold 86 401 s; a POSIX day always
holds 86 400 s, so POSIX / 86400 + 2440587.5 is that quasi-JD except inside a leap second.
"""
from __future__ import annotations

import erfa
import numpy as np

from .constants import DAY_S, J2000_JD, MISSION_DAY0_UTC_S, TT_MINUS_TAI_S

POSIX_EPOCH_JD = 2440587.5


def utc_jd(utc_s):
    """UTC POSIX s -> (jd1, jd2) quasi-JD split for full precision."""
    utc_s = np.asarray(utc_s, dtype=float)
    days = np.floor(utc_s / DAY_S)
    return POSIX_EPOCH_JD + days, (utc_s - days * DAY_S) / DAY_S


def tt_jd(utc_s):
    """UTC POSIX s -> TT as (jd1, jd2) = (J2000, days since J2000), see :func:`tt_s_from_utc_s`."""
    tt_s = tt_s_from_utc_s(utc_s)
    return np.full(np.shape(tt_s), J2000_JD), tt_s / DAY_S


#: POSIX value of utc + (TAI - UTC) + 32.184 s at J2000.0 (2000-01-01T12:00:00 TT).
_J2000_TT_POSIX_LIKE = 946_728_000.0
_TAI_MINUS_UTC_1972_S = 10.0


def tai_minus_utc_s(utc_s):
    """TAI - UTC at UTC POSIX instants (integer seconds from 1972 on; the leap-second table
    comes from ERFA). Not ERFA's quasi-JD route: ERFA stretches a day holding a leap second to
    86 401 s, while a POSIX day always holds 86 400, which put TT off by up to 1 s all that
    day."""
    return _TAI_MINUS_UTC_1972_S + np.searchsorted(LEAP_SECOND_UTC_S, np.asarray(utc_s, float),
                                                   side="right")


def tt_s_from_utc_s(utc_s):
    """TT seconds since J2000.0 (2000-01-01T12:00:00 TT) of a UTC POSIX instant
    (CONTRACT.md: TT = TAI + 32.184 s). Valid from 1972 on."""
    utc_s = np.asarray(utc_s, dtype=float)
    return (utc_s - _J2000_TT_POSIX_LIKE) + tai_minus_utc_s(utc_s) + TT_MINUS_TAI_S


#: where an instant inside a leap second is held: 1 us before the midnight that ends it, the
#: last instant POSIX (and Python's datetime, to the microsecond) names on that day
LEAP_HOLD_S = 1e-6


def utc_from_tt_s(tt_s) -> tuple[np.ndarray, np.ndarray]:
    """(UTC POSIX s, inside a leap second) of TT instants (TT s since J2000.0); valid from 1972.

    Convention at a leap second: POSIX cannot name 23:59:60, so an instant inside it is held
    at 23:59:59.999999 (``LEAP_HOLD_S`` before the midnight that ends it) with the flag True;
    UTC so never runs backwards (it stands still for that second, then goes on at 00:00:00),
    and the TT of the instant stays exact (``tt_s`` is unaffected). An instant in the 1 us
    before a leap second is held there too. The flag is True exactly where ERFA's
    ``d2dtf('UTC', ...)`` gives second 60 (tests/unit/test_timescales_leap.py); the leap
    seconds are ERFA's (``erfa.dat``, :data:`LEAP_SECOND_UTC_S`).

    Parameters
    ----------
    tt_s : array_like
        TT seconds since 2000-01-01T12:00:00 TT.

    Returns
    -------
    utc_s : ndarray of float
        UTC POSIX seconds (leap seconds not counted), non-decreasing in ``tt_s``.
    in_leap_second : ndarray of bool
        True where the instant is 23:59:60.x of a leap second.
    """
    # TAI expressed as POSIX-like s (POSIX + TAI - UTC): one number decides both the value and
    # the flag, so that the two agree to the last bit at the leap second's ends
    tai_like = np.asarray(tt_s, dtype=float) + _J2000_TT_POSIX_LIKE - TT_MINUS_TAI_S
    guess = tai_like - tai_minus_utc_s(tai_like)
    utc = tai_like - tai_minus_utc_s(guess)   # TAI - UTC steps by 1 s: one pass settles it
    # leap second k: TAI-like [L_k + d_k, L_k + d_k + 1), d_k = TAI - UTC before it
    k = np.searchsorted(LEAP_SECOND_UTC_S, utc, side="right") - 1   # the leap at/before utc
    k_next = k + 1
    utc = np.array(utc, dtype=float, copy=True)
    inside = np.zeros(utc.shape, dtype=bool)
    if LEAP_SECOND_UTC_S.size:
        kk = np.clip(k, 0, LEAP_SECOND_UTC_S.size - 1)
        start = LEAP_SECOND_UTC_S[kk] + (_TAI_MINUS_UTC_1972_S + kk)   # TAI-like at 23:59:60
        inside = (k >= 0) & (tai_like >= start) & (tai_like < start + 1.0)
        # the last microsecond before a leap second holds at the same place (monotonic)
        kn = np.clip(k_next, 0, LEAP_SECOND_UTC_S.size - 1)
        hold_next = LEAP_SECOND_UTC_S[kn] - LEAP_HOLD_S
        before = (k_next < LEAP_SECOND_UTC_S.size) & (utc > hold_next)
        utc = np.where(before, hold_next, utc)
        utc = np.where(inside, LEAP_SECOND_UTC_S[kk] - LEAP_HOLD_S, utc)
    return utc[()], inside[()]


def utc_s_from_tt_s(tt_s):
    """UTC POSIX s of a TT instant (inverse of :func:`tt_s_from_utc_s`); an instant inside a
    leap second is held at 23:59:59.999999 (see :func:`utc_from_tt_s`, which also flags it)."""
    return utc_from_tt_s(tt_s)[0]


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


def _leap_second_instants():
    """POSIX instants (UTC midnights) just after each leap second from 1972 on, from ERFA's
    table (Jan 1 and Jul 1 are the only dates used so far)."""
    import datetime as dt
    out = []
    previous = None
    for year in range(1972, 2031):
        for month in (1, 7):
            day = dt.datetime(year, month, 1, tzinfo=dt.timezone.utc)
            try:
                value = erfa.dat(year, month, 1, 0.0)
            except erfa.ErfaWarning:  # pragma: no cover - beyond the table
                continue
            if previous is not None and value > previous:
                out.append(day.timestamp())
            previous = value
    return np.array(out)


import warnings as _warnings

with _warnings.catch_warnings():
    _warnings.simplefilter("ignore")   # ERFA warns about dates past its table's end
    #: POSIX s of the UTC midnights that follow a leap second (1990-01-01, 1991-01-01,
    #: 1992-07-01 and 1993-07-01 fall in the mission).
    LEAP_SECOND_UTC_S = _leap_second_instants()


def leap_seconds_between(utc0_s, utc_s):
    """Leap seconds inserted after ``utc0_s`` and up to ``utc_s`` (UTC POSIX s; negative if
    ``utc_s`` < ``utc0_s``)."""
    n = np.searchsorted(LEAP_SECOND_UTC_S, np.asarray(utc_s, float), side="right")
    n0 = np.searchsorted(LEAP_SECOND_UTC_S, float(utc0_s), side="right")
    return n - n0


def elapsed_s(utc0_s, utc_s):
    """Physical (SI) seconds from UTC ``utc0_s`` to ``utc_s``: POSIX seconds do not count the
    leap seconds, a counter like OBT does (CONTRACT.md)."""
    return np.asarray(utc_s, float) - utc0_s + leap_seconds_between(utc0_s, utc_s)


def utc_from_elapsed(utc0_s, elapsed):
    """Inverse of :func:`elapsed_s`: UTC POSIX s at ``elapsed`` physical seconds after
    ``utc0_s``. An instant inside a leap second (23:59:60, which POSIX cannot name) maps to
    the midnight that ends it."""
    elapsed = np.atleast_1d(np.asarray(elapsed, float))
    naive = utc0_s + elapsed
    n0 = np.searchsorted(LEAP_SECOND_UTC_S, float(utc0_s), side="right")
    # leap instants as elapsed seconds: leap k (index >= n0) ends at L_k - utc0 + (k - n0 + 1)
    k = np.arange(len(LEAP_SECOND_UTC_S))
    ends = LEAP_SECOND_UTC_S - utc0_s + (k - n0 + 1)
    count = np.searchsorted(ends[n0:], elapsed, side="right")   # leap seconds fully elapsed
    following = n0 + count                                       # the next leap second
    inside = following < len(ends)
    inside[inside] = elapsed[inside] >= ends[following[inside]] - 1.0
    midnight = LEAP_SECOND_UTC_S[np.minimum(following, len(ends) - 1)]
    return np.where(inside, midnight, naive - count)
