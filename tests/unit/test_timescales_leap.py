"""UTC of TT instants at a leap second (issue 23 item 5): UTC never runs backwards; an instant
inside 23:59:60 is held at 23:59:59.999999 and flagged, exactly where ERFA names second 60."""
import datetime as dt

import erfa
import numpy as np
import pytest

from hipcal_ros.mission.constants import J2000_JD
from hipcal_ros.mission.timescales import (
    LEAP_HOLD_S,
    LEAP_SECOND_UTC_S,
    tt_s_from_utc_s,
    utc_from_tt_s,
    utc_s_from_iso,
    utc_s_from_tt_s,
)

MISSION_LEAPS = [utc_s_from_iso(d) for d in ("1990-01-01", "1991-01-01", "1992-07-01",
                                             "1993-07-01")]


def erfa_second_field(tt_s: np.ndarray) -> np.ndarray:
    """The seconds field of the UTC date ERFA makes of each TT instant (60 in a leap second)."""
    days = np.floor(tt_s / 86400.0)
    tai1, tai2 = erfa.tttai(J2000_JD + days, (tt_s - days * 86400.0) / 86400.0)
    u1, u2 = erfa.taiutc(tai1, tai2)
    return erfa.d2dtf("UTC", 6, u1, u2)[3]["s"]


@pytest.mark.parametrize("leap", MISSION_LEAPS)
def test_utc_holds_inside_a_leap_second_with_a_flag_and_never_runs_backwards(leap):
    assert leap in LEAP_SECOND_UTC_S
    # TT over 23:59:58 .. 00:00:02 in 1 ms steps (the leap second is the 3rd of these 4 s)
    tt0 = float(tt_s_from_utc_s(leap - 2.0))
    tt = tt0 + np.arange(0, 5000) * 1e-3
    utc, leap_flag = utc_from_tt_s(tt)
    assert np.all(np.diff(utc) >= 0.0), "UTC(TT) ran backwards"
    # the flag is ERFA's second 60, away from the last microsecond either side of its ends
    field = erfa_second_field(tt)
    edge = np.minimum(np.abs(tt - (tt0 + 2.0)), np.abs(tt - (tt0 + 3.0))) < 1e-5
    assert np.array_equal(leap_flag[~edge], field[~edge] == 60)
    assert leap_flag.sum() == pytest.approx(1000, abs=1)
    # held at 23:59:59.999999 of the day that has the leap second
    assert np.all(utc[leap_flag] == leap - LEAP_HOLD_S)
    held = dt.datetime.fromtimestamp(float(utc[leap_flag][0]), dt.timezone.utc)
    assert (held.hour, held.minute, held.second, held.microsecond) == (23, 59, 59, 999_999)
    # outside it UTC is the exact inverse of tt_s_from_utc_s (to float rounding)
    out = ~leap_flag & (utc < leap - 2e-6) | (utc >= leap)
    assert np.abs(tt_s_from_utc_s(utc[out]) - tt[out]).max() < 1e-6
    # 00:00:00 comes one second after 23:59:60 began, not at it
    first_after = np.flatnonzero(utc >= leap)[0]
    assert tt[first_after] == pytest.approx(tt0 + 3.0, abs=1.5e-3)


def test_no_flag_and_the_plain_inverse_where_no_leap_second_is():
    control = utc_s_from_iso("1992-01-01")   # a year end without a leap second
    utc = control + np.arange(-3.0, 3.0, 0.01)
    back, flag = utc_from_tt_s(tt_s_from_utc_s(utc))
    assert not flag.any()
    assert np.abs(back - utc).max() < 1e-6
    assert float(utc_s_from_tt_s(float(tt_s_from_utc_s(control)))) == pytest.approx(control,
                                                                                    abs=1e-6)
