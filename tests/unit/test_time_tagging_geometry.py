"""Light time and station geometry of the time tagging (seed 8.2 steps 1-7) against an
independent computation: astropy's ITRS -> GCRS for the antenna and the exact Keplerian
satellite for the ephemeris, over a whole orbit, perigee included (no DDS)."""
import numpy as np
import pytest

from hipcal_ros.estimators.time_tagging import emission_utc_s, light_time_s, station_equatorial_m
from hipcal_ros.mission.constants import C_LIGHT_M_S, MU_EARTH_M3_S2
from hipcal_ros.mission.stations import STATIONS
from hipcal_ros.mission.timescales import utc_s_from_iso

astropy = pytest.importorskip("astropy")
from astropy import units as u  # noqa: E402
from astropy.coordinates import EarthLocation  # noqa: E402
from astropy.time import Time  # noqa: E402
from astropy.utils import iers  # noqa: E402

A_M = (6_378_137.0 * 2 + 526e3 + 35_900e3) / 2
ECC = 0.72
INC = np.radians(6.8)


def kepler_j2000(t_s, t_perigee_s):
    """Exact Keplerian GTO positions (J2000 axes), m: the reference for the ephemeris."""
    n = np.sqrt(MU_EARTH_M3_S2 / A_M**3)
    m = n * (t_s - t_perigee_s)
    ecc_anom = m.copy()
    for _ in range(40):
        ecc_anom -= (ecc_anom - ECC * np.sin(ecc_anom) - m) / (1 - ECC * np.cos(ecc_anom))
    b = A_M * np.sqrt(1 - ECC**2)
    x, y = A_M * (np.cos(ecc_anom) - ECC), b * np.sin(ecc_anom)
    edot = n / (1 - ECC * np.cos(ecc_anom))
    vx, vy = -A_M * np.sin(ecc_anom) * edot, b * np.cos(ecc_anom) * edot
    rot = np.array([[1, 0, 0], [0, np.cos(INC), -np.sin(INC)], [0, np.sin(INC), np.cos(INC)]])
    return (np.column_stack([x, y, np.zeros_like(x)]) @ rot.T,
            np.column_stack([vx, vy, np.zeros_like(x)]) @ rot.T, 2 * np.pi / n)


@pytest.fixture(scope="module")
def astropy_no_eop():
    """astropy with UT1 = UTC and no polar motion: the model the estimator states (UT1 taken
    as UTC, polar motion neglected), so that what is compared is the geometry itself."""
    iers.conf.auto_download = False
    table = iers.IERS_B.open()
    for col in ("UT1_UTC", "PM_x", "PM_y", "dX_2000A", "dY_2000A"):
        table[col][:] = 0 * table[col].unit
    with iers.earth_orientation_table.set(table):
        yield


def astropy_station_gcrs(code, utc_s):
    s = STATIONS[code]
    loc = EarthLocation.from_geodetic(s.lon_deg * u.deg, s.lat_deg * u.deg, s.height_m * u.m)
    t = Time(utc_s, format="unix", scale="utc")
    pos, _ = loc.get_gcrs_posvel(t)
    return pos.xyz.to_value(u.m).T


@pytest.mark.parametrize("code", ["ODW", "GDS"])
def test_light_time_and_antenna_agree_with_astropy_over_an_orbit(code, astropy_no_eop):
    t0 = utc_s_from_iso("1990-06-01T00:00:00")
    _, _, period = kepler_j2000(np.zeros(1), 0.0)
    eph_t = np.arange(t0 - 600.0, t0 + period + 600.0, 60.0)
    t_perigee = t0 + 0.3 * period + 17.0            # perigee between two samples
    eph_r, eph_v, _ = kepler_j2000(eph_t, t_perigee)
    # reception instants every 23 s over a whole orbit, densest near perigee
    recv = np.sort(np.concatenate([np.arange(t0, t0 + period, 23.0),
                                   t_perigee + np.arange(-900.0, 900.0, 1.7)]))
    antenna_ref = astropy_station_gcrs(code, recv)
    itrs = np.repeat(STATIONS[code].itrs_m[None], recv.size, 0)
    antenna = station_equatorial_m(itrs, recv)
    assert np.abs(np.linalg.norm(antenna - antenna_ref, axis=1)).max() <= 1.0
    # light time: astropy antenna at reception, exact Kepler satellite at emission, iterated
    lt_ref = np.zeros(recv.size)
    for _ in range(6):
        sat, _, _ = kepler_j2000(recv - lt_ref, t_perigee)
        lt_ref = np.linalg.norm(sat - antenna_ref, axis=1) / C_LIGHT_M_S
    lt, sat_emit, antenna_recv = light_time_s(recv, itrs, eph_t, eph_r, eph_v)
    assert 0.001 < lt.min() and lt.max() < 0.2
    assert np.abs(lt - lt_ref).max() <= 0.1e-6, np.abs(lt - lt_ref).max()
    print(f"{code}: antenna {np.linalg.norm(antenna - antenna_ref, axis=1).max():.3f} m, "
          f"light time {np.abs(lt - lt_ref).max() * 1e9:.2f} ns (max over the orbit)")
    # step 7: the emission instant is what is left after every term
    utc = emission_utc_s(recv + 0.0132 + 0.021 + 1, 0.0132, 0.021, 1, lt)
    np.testing.assert_allclose(utc, recv - lt, rtol=0, atol=1e-6)
