"""The shared physics in hipcal_ros.mission (no DDS, no simulator run)."""
import numpy as np
import pytest

from hipcal_ros.mission.constants import AU_M, C_LIGHT_M_S, MU_EARTH_M3_S2, R_EARTH_EQ_M
from hipcal_ros.mission.eclipse import eclipse_intervals, in_eclipse, in_umbra, sunlit_fraction
from hipcal_ros.mission.light_time import (
    hermite_state,
    light_time_from_emission,
    light_time_from_reception,
    station_gcrs_at,
)
from hipcal_ros.mission.stations import STATIONS, station, stations_valid_at
from hipcal_ros.mission.timescales import utc_s_from_iso
from hipcal_ros.mission.torques import (
    TABLE_8_4,
    dipole_field_t,
    euler_accelerations_rad_s2,
    gravity_gradient_torque_nm,
    harmonic_basis,
    harmonic_design,
    inertia_ratios,
    parse_term,
    solar_coefficients_mas_s2,
)

T0 = utc_s_from_iso("1991-03-05")


def kepler_state(t, a=24_400e3, e=0.72, t_perigee=T0):
    """Planar two-body orbit (exact), for checking interpolation near perigee."""
    n = np.sqrt(MU_EARTH_M3_S2 / a**3)
    m = n * (np.asarray(t) - t_perigee)
    big_e = m.copy()
    for _ in range(50):
        big_e = big_e - (big_e - e * np.sin(big_e) - m) / (1 - e * np.cos(big_e))
    cos_e, sin_e = np.cos(big_e), np.sin(big_e)
    r = a * (1 - e * cos_e)
    pos = np.stack([a * (cos_e - e), a * np.sqrt(1 - e**2) * sin_e, np.zeros_like(m)], -1)
    de = n / (1 - e * cos_e)
    vel = np.stack([-a * sin_e * de, a * np.sqrt(1 - e**2) * cos_e * de, np.zeros_like(m)], -1)
    return pos, vel, r


def test_station_table_has_the_four_stations_and_goldstone_from_mid_march_1990():
    assert set(STATIONS) == {"ODW", "PER", "KRU", "GDS"}
    for s in STATIONS.values():
        assert abs(np.linalg.norm(s.itrs_m) - R_EARTH_EQ_M) < 25e3
    assert "GDS" not in stations_valid_at(utc_s_from_iso("1990-03-01"))
    assert stations_valid_at(utc_s_from_iso("1990-04-01")) == ["GDS", "KRU", "ODW", "PER"]
    with pytest.raises(KeyError, match="known"):
        station("XXX")


def test_hermite_interpolation_of_a_60s_ephemeris_at_perigee():
    eph_t = T0 + np.arange(-1800, 1801, 60.0)
    pos, vel, _ = kepler_state(eph_t)
    t = T0 + np.linspace(-1700, 1700, 997)
    want_p, want_v, _ = kepler_state(t)
    got_p, got_v = hermite_state(t, eph_t, pos, vel)
    assert np.abs(got_p - want_p).max() < 3.0          # m: 10 ns of light time (DESIGN: ~0.1 us)
    assert np.abs(got_v - want_v).max() < 0.5           # m/s
    lin = np.stack([np.interp(t, eph_t, pos[:, k]) for k in range(3)], 1)
    assert np.abs(lin - want_p).max() > 1e3             # linear would be km off at perigee


def test_light_time_from_emission_and_from_reception_agree():
    eph_t = T0 + np.arange(-3600, 3601, 60.0)
    rng = np.random.default_rng(1)
    # the same orbit, rotated to pass over Odenwald's longitude band
    pos, vel, _ = kepler_state(eph_t, a=24_400e3, e=0.72, t_perigee=T0 - 3 * 3600)
    t_emit = T0 + rng.uniform(-3000, 3000, 200)
    sat, _ = hermite_state(t_emit, eph_t, pos, vel)
    itrs = STATIONS["ODW"].itrs_m
    lt = light_time_from_emission(t_emit, sat, itrs)
    # definition: the signal reaches the antenna where the antenna is at reception
    assert np.allclose(np.linalg.norm(sat - station_gcrs_at(itrs, t_emit + lt), axis=1)
                       / C_LIGHT_M_S, lt, rtol=0, atol=1e-12)
    back = light_time_from_reception(t_emit + lt, itrs, eph_t, pos, vel)
    assert np.abs(back - lt).max() < 1e-10
    naive = np.linalg.norm(sat - station_gcrs_at(itrs, t_emit), axis=1) / C_LIGHT_M_S
    assert np.abs(naive - lt).max() > 1e-8               # the antenna's motion matters


def test_gravity_gradient_torque_of_a_tilted_body():
    inertia = np.diag([534.0, 590.0, 495.0])
    r = 7000e3
    angle = np.radians(30.0)
    # satellite z rotated by 30 deg about x: the geocentric direction (on J2000 z) is
    # n = (0, sin, cos) in satellite axes; N = 3 mu/r^3 n x I n
    q = np.array([[np.sin(angle / 2), 0, 0, np.cos(angle / 2)]])
    torque = gravity_gradient_torque_nm(q, np.array([[0, 0, r]]), inertia)
    n = np.array([0, np.sin(angle), np.cos(angle)])
    expect = 3 * MU_EARTH_M3_S2 / r**3 * np.cross(n, inertia @ n)
    assert np.allclose(torque[0], expect, rtol=1e-12, atol=1e-20) or np.allclose(
        torque[0], -expect, rtol=1e-12)
    assert abs(torque[0, 0]) == pytest.approx(3 * MU_EARTH_M3_S2 / r**3 * (590 - 495)
                                              * np.sin(angle) * np.cos(angle), rel=1e-12)
    aligned = gravity_gradient_torque_nm(np.array([[0, 0, 0, 1.0]]), np.array([[0, 0, r]]), inertia)
    assert np.allclose(aligned, 0, atol=1e-18)


def test_dipole_field_magnitudes_and_tilt():
    r = R_EARTH_EQ_M
    equator = dipole_field_t(np.array([[r, 0, 0]]))
    pole = dipole_field_t(np.array([[0, 0, r]]))
    assert np.linalg.norm(equator) == pytest.approx(30.2e-6, rel=0.02)   # ~30 uT at the equator
    assert np.linalg.norm(pole) == pytest.approx(2 * np.linalg.norm(equator), rel=1e-12)
    assert pole[0, 2] < 0 and equator[0, 2] > 0       # field points down in the north, north at the equator
    tilted = dipole_field_t(np.array([[0, 0, r]]), pole_lat_deg=78.9, pole_lon_deg=-71.1,
                            utc_s=np.array([T0]))
    assert np.linalg.norm(tilted) < np.linalg.norm(pole)
    with pytest.raises(ValueError):
        dipole_field_t(np.array([[0, 0, r]]), pole_lat_deg=78.9)


def test_table_8_4_basis_and_coefficients():
    assert parse_term("y:cos10") == (1, "cos", 10)
    axis, v = harmonic_basis("z:sin3", np.array([np.pi / 6]))
    assert axis == 2 and v[0] == pytest.approx(1.0)
    coeffs = solar_coefficients_mas_s2(800.0)
    assert coeffs["x:sin1"] == -2.28005 and len(coeffs) == 20
    later = solar_coefficients_mas_s2(800.0 + 365.25)
    assert later["y:cos1"] == pytest.approx(-2.16908 + 0.01662)
    axes, design = harmonic_design(["x:sin1", "y:cos2"], np.array([0.3, 0.4]), scale=2.0)
    assert list(axes) == [0, 1] and design[1, 1] == pytest.approx(2 * np.cos(0.8))
    assert sum(1 for t in TABLE_8_4 if t.startswith("z")) == 4


def test_inertia_ratios_and_euler_equation():
    inertia = np.array([[534.0, -5.3, 4.6], [-5.3, 590.0, 5.9], [4.6, 5.9, 495.0]])
    ratios = inertia_ratios(inertia)
    assert ratios[0] == pytest.approx((495 - 590) / 534) and ratios[4] == pytest.approx(5.9 / 495)
    w = np.array([[1e-5, -2e-5, 8.18e-4]])
    torque = np.array([[1e-6, -2e-6, 3e-7]])
    h = np.array([[0.0, 0.01, 0.0]])
    accel = euler_accelerations_rad_s2(w, torque, inertia, h)
    assert np.allclose(accel @ inertia.T + np.cross(w, w @ inertia.T + h), torque, atol=1e-18)
    # eq. 8.7's x row: the dominant gyroscopic term w_y w_z (Izz - Iyy)/Ixx, sign of eq. 8.3's -w x Iw
    free = euler_accelerations_rad_s2(w, np.zeros((1, 3)), np.diag(np.diag(inertia)))
    wx, wy, wz = w[0]
    assert free[0, 0] == pytest.approx(-wy * wz * (495.0 - 590.0) / 534.0, rel=1e-12)


def test_eclipse_geometry_umbra_penumbra_and_intervals():
    sun = np.array([[1.496e11, 0, 0]])
    far = 42_000e3
    behind = np.array([[-far, 0, 0]])
    assert sunlit_fraction(behind, sun)[0] == 0.0 and in_umbra(behind, sun)[0]
    assert sunlit_fraction(np.array([[far, 0, 0]]), sun)[0] == 1.0
    # walk across the shadow's edge at apogee distance: fraction rises monotonically over
    # the penumbra (a few hundred km wide), reaching 0.5 near the geometric shadow radius
    y = np.linspace(6000e3, 6800e3, 801)
    pos = np.stack([-far * np.ones_like(y), y, np.zeros_like(y)], 1)
    frac = sunlit_fraction(pos, np.repeat(sun, len(y), 0))
    assert np.all(np.diff(frac) >= -1e-12) and frac[0] == 0 and frac[-1] == 1
    half = y[np.argmin(np.abs(frac - 0.5))]
    assert abs(half - R_EARTH_EQ_M) < 30e3
    width = y[frac > 0.999][0] - y[frac > 0.001][0]
    assert 250e3 < width < 500e3
    assert np.array_equal(in_eclipse(pos, np.repeat(sun, len(y), 0)), frac < 0.5)
    t = np.arange(10.0)
    entry, exit_ = eclipse_intervals(t, np.array([1, 1, 0, 0, 1, 1, 1, 0, 0, 1], bool))
    assert np.isnan(entry[0]) and list(entry[1:]) == [4.0, 9.0]
    assert list(exit_[:2]) == [2.0, 7.0] and np.isnan(exit_[2])


def test_sun_and_earth_rotation_of_sorted_frames_are_those_of_each_instant_alone():
    """The fast paths (an orbit's frames: every grid knot of their range, one matrix product a
    run of instants in one hour) give the bits of the general ones (shuffled instants: the
    knots by np.unique, a 3x3 product per instant; one instant alone)."""
    from hipcal_ros.mission.geometry import celestial_to_terrestrial, sun_geocentric_m
    t = utc_s_from_iso("1991-03-01T00:00:00") + np.arange(0.0, 12000.0, 32.0 / 15.0)
    perm = np.random.default_rng(5).permutation(t.size)
    c2t, (sun, d_au) = celestial_to_terrestrial(t), sun_geocentric_m(t)
    c2t_p, (sun_p, d_p) = celestial_to_terrestrial(t[perm]), sun_geocentric_m(t[perm])
    assert np.array_equal(c2t[perm], c2t_p)
    assert np.array_equal(sun[perm], sun_p) and np.array_equal(d_au[perm], d_p)
    for i in (0, 1687, t.size - 1):
        assert np.array_equal(celestial_to_terrestrial(t[i:i + 1])[0], c2t[i])
        assert np.array_equal(sun_geocentric_m(t[i:i + 1])[0][0], sun[i])


def test_the_kept_sun_knots_are_the_bits_of_one_epv00_call_over_all_of_them():
    """sun_geocentric_m keeps each 600 s knot's Sun: knots computed one by one (an empty
    store, one instant at a time), or among others, are those of a single epv00 call over the
    whole grid (the values before the store)."""
    import erfa

    from hipcal_ros.mission import geometry
    from hipcal_ros.mission.timescales import tt_jd
    t = utc_s_from_iso("1992-06-01T00:00:00") + np.arange(0.0, 7200.0, 37.0)
    cell = np.floor(t / geometry.SUN_GRID_S)
    knots = np.arange(cell.min(), cell.max() + 2.0)
    pvh, _ = erfa.epv00(*tt_jd(knots * geometry.SUN_GRID_S))
    au = -np.asarray(pvh["p"])
    lo, hi = au[(cell - knots[0]).astype(int)], au[(cell - knots[0]).astype(int) + 1]
    expected = (lo + (hi - lo) * (t / geometry.SUN_GRID_S - cell)[:, None]) * AU_M
    geometry._SUN_KNOTS.clear()
    alone = np.array([geometry.sun_geocentric_m(t[i:i + 1])[0][0] for i in range(t.size)])
    geometry._SUN_KNOTS.clear()
    together = geometry.sun_geocentric_m(t)[0]
    assert np.array_equal(alone, expected) and np.array_equal(together, expected)
    assert set(knots.tolist()) <= set(geometry._SUN_KNOTS)
