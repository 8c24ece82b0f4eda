"""Apsides from the ephemeris against the simulator's Keplerian orbit (no DDS)."""
import numpy as np
import pytest

from hipcal_ros.blocks import EphemerisBlock
from hipcal_ros.estimators.orbit_events import (APOGEE, EARTH_EQUATORIAL_RADIUS_M, PERIGEE,
                                                ApsisAccumulator, apsis_passages)

MU = 3.986004418e14
A = (6_378_137.0 * 2 + 526e3 + 35_900e3) / 2
E = 0.72


def kepler_states(t):
    """A planar Keplerian orbit with perigee at t = 0 (positions, velocities)."""
    n = np.sqrt(MU / A**3)
    m = n * t
    ecc_anom = m.copy()
    for _ in range(30):
        ecc_anom = ecc_anom - (ecc_anom - E * np.sin(ecc_anom) - m) / (1 - E * np.cos(ecc_anom))
    cos_e, sin_e = np.cos(ecc_anom), np.sin(ecc_anom)
    b = A * np.sqrt(1 - E**2)
    r = np.column_stack([A * (cos_e - E), b * sin_e, np.zeros_like(t)])
    edot = n / (1 - E * cos_e)
    v = np.column_stack([-A * sin_e * edot, b * cos_e * edot, np.zeros_like(t)])
    return r, v, 2 * np.pi / n


def block(t, r, v):
    return EphemerisBlock(stamp_utc_ns=int(t[0] * 1e9), utc_s=t, x_m=r[:, 0], y_m=r[:, 1],
                          z_m=r[:, 2], vx_m_s=v[:, 0], vy_m_s=v[:, 1], vz_m_s=v[:, 2])


def test_apsides_are_interpolated_between_60_s_samples():
    _, _, period = kepler_states(np.zeros(1))
    t = np.arange(-1000.0, 2.2 * period, 60.0) + 17.0  # samples never on an apsis
    r, v, _ = kepler_states(t)
    events = apsis_passages(t, r, v)
    kinds = [k for k, _, _ in events]
    assert kinds == [PERIGEE, APOGEE, PERIGEE, APOGEE, PERIGEE]
    expected = [0.0, period / 2, period, 1.5 * period, 2 * period]
    np.testing.assert_allclose([te for _, te, _ in events], expected, atol=0.05)
    # the cubic Hermite interpolant of 60 s samples is good to ~1 m at perigee (10 km/s)
    np.testing.assert_allclose([rr for _, _, rr in events][:2], [A * (1 - E), A * (1 + E)],
                               atol=2.0)


def test_accumulator_numbers_orbits_at_apogee_across_blocks_and_refuses_old_samples():
    _, _, period = kepler_states(np.zeros(1))
    t = np.arange(0.0, 3.1 * period, 60.0) + 5.0
    r, v, _ = kepler_states(t)
    acc = ApsisAccumulator(first_orbit=100)
    events, refused = [], 0
    for chunk in np.array_split(np.arange(t.size), 37):   # blocks cut anywhere
        got, bad = acc.add(block(t[chunk], r[chunk], v[chunk]))
        events += got
        refused += bad
    # a repeated block is refused whole, finds nothing
    got, bad = acc.add(block(t[:10], r[:10], v[:10]))
    assert got == [] and bad == 10 and refused == 0
    whole = apsis_passages(t, r, v)
    assert [(e.kind, e.utc_s) for e in events] == [(k, te) for k, te, _ in whole]
    apogees = [e for e in events if e.kind == APOGEE]
    assert [e.orbit for e in apogees] == [100, 101, 102]
    perigees = [e for e in events if e.kind == PERIGEE]
    assert [e.orbit for e in perigees] == [100, 101, 102]  # the first at t≈0 is cut (t0 = 5 s)
    assert apogees[0].altitude_m == pytest.approx(A * (1 + E) - EARTH_EQUATORIAL_RADIUS_M,
                                                  abs=2.0)
