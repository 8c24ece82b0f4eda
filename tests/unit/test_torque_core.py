"""Torque calibration core (seed 8.5-8.6) on synthetic orbits: rates integrated from known
torques with the mission's forward models, then the torques and the tensor recovered."""
import numpy as np
import pytest

from hipcal_ros.calibrations.torque.accelerations import (
    accelerations,
    local_derivative,
    stretch_labels,
)
from hipcal_ros.calibrations.torque.effects import (
    fit_trends,
    gyro_induced_torque_unm,
    rotor_momentum_from_offsets,
)
from hipcal_ros.calibrations.torque.fit import (
    Q_ECLIPSE_MOMENT_FIXED,
    Q_SUN_POINTING,
    Q_TOO_LITTLE_DATA,
    TERMS,
    TorqueConfig,
    calibrate_orbit,
    gyroscopic_columns,
    spin_phase,
)
from hipcal_ros.mission.constants import ARCSEC_RAD, MAS_RAD
from hipcal_ros.mission.geometry import quat_from_rotvec, quat_mul, sun_geocentric_m
from hipcal_ros.mission.torques import (
    gyroscopic_term_nm,
    inertia_from_ratios,
    inertia_ratios,
)
from tests.helpers.torque_synth import FRAME_S, TENSOR, synth_orbit


@pytest.fixture(scope="module")
def orbit():
    return synth_orbit(seed=1)


@pytest.fixture(scope="module")
def solution(orbit):
    s = orbit
    return calibrate_orbit(7, s.utc_s, s.w, s.q, s.pos_m, s.sunlit, frame_s=FRAME_S,
                           firing_utc_s=s.firing_utc_s)


def test_gyroscopic_columns_follow_eq_8_3_not_the_printed_8_7():
    """The ratio columns and the remainder rebuild (w x I w)_a / I_aa of eq. 8.3 for a tensor
    with known off-diagonal elements; eq. 8.7's printed signs (+ wy wz (Izz-Iyy)/Ixx in
    dw_x/dt) would be the opposite of dw/dt = I^-1 (N - w x I w)."""
    rng = np.random.default_rng(0)
    w = rng.normal(0, 1e-3, (50, 3))
    cols, rem = gyroscopic_columns(w, TENSOR)
    r = inertia_ratios(TENSOR)
    full = gyroscopic_term_nm(w, TENSOR) / np.diag(TENSOR)
    for a in range(3):
        rebuilt = sum(r[k] * c for k, c in cols[a].items()) + rem[:, a]
        assert np.abs(rebuilt - full[:, a]).max() < 1e-12 * np.abs(full[:, a]).max()
    # the x row's leading terms, with eq. 8.3's sign: dw_x/dt = -(Izz-Iyy)/Ixx wy wz + ...
    w1 = np.array([[0.0, 1e-5, 8e-4]])
    from hipcal_ros.mission.torques import euler_accelerations_rad_s2
    diag_only = np.diag(np.diag(TENSOR))
    acc = euler_accelerations_rad_s2(w1, np.zeros((1, 3)), diag_only)
    assert acc[0, 0] == pytest.approx(-(TENSOR[2, 2] - TENSOR[1, 1]) / TENSOR[0, 0] * 1e-5 * 8e-4)


def test_inertia_from_ratios_inverts_the_ratios():
    r = inertia_ratios(TENSOR)
    assert np.allclose(inertia_from_ratios(r, TENSOR[0, 0]), TENSOR, rtol=0, atol=1e-10)
    assert np.allclose(inertia_from_ratios(r, TENSOR[0, 0], ixy_from="yy"), TENSOR, atol=1e-10)


def test_local_derivative_passes_the_12th_harmonic_and_respects_stretches():
    t = np.arange(3000) * FRAME_S
    f = 12 * 2 * np.pi / 7680.0
    w = np.stack([np.sin(f * t), np.cos(f * t), t * 0.0], axis=1) * 1e-6
    labels = stretch_labels(t, FRAME_S, cut_before=[1000])
    acc, valid, _ = local_derivative(w, labels, FRAME_S, 15, 3)
    expect = np.stack([np.cos(f * t), -np.sin(f * t)], axis=1) * 1e-6 * f
    assert np.abs(acc[valid, :2] - expect[valid]).max() < 1e-3 * 1e-6 * f
    # no window straddles the cut, nor reaches past the ends
    assert not valid[985:1015].any() and valid[1015] and valid[984]
    assert not valid[:15].any() and not valid[-15:].any()


def test_stretches_cut_at_gaps_firings_and_exclusions():
    t = np.concatenate([np.arange(100), np.arange(103, 200)]) * FRAME_S
    excluded = np.zeros(t.size, bool)
    excluded[150:155] = True
    labels = stretch_labels(t, FRAME_S, cut_before=[50], excluded=excluded)
    assert labels[49] != labels[50] and labels[99] != labels[100]
    assert np.all(labels[150:155] == -1) and labels[149] != labels[155]
    assert np.all(np.diff(labels[labels >= 0]) >= 0)


def test_impulsive_hits_found_firings_and_kinks_not():
    """Seed 8.6: a 2"/s hit and a smaller one are found as events and cut from the fit; the
    eclipse's switching of the solar torque (a kink of the rates) is no hit."""
    s = synth_orbit(seed=3, hours=4.0, hit_at_h=2.0, hit_rad_s=[2 * ARCSEC_RAD, -1 * ARCSEC_RAD, 0.0])
    acc = accelerations(s.utc_s, s.w, FRAME_S, firing_utc_s=s.firing_utc_s)
    assert len(acc.hits) == 1
    hit = acc.hits[0]
    assert abs(hit.utc_s - (s.utc_s[0] + 2 * 3600)) < 2 * FRAME_S
    assert np.allclose(hit.jump_rad_s[:2], [2 * ARCSEC_RAD, -ARCSEC_RAD], atol=1e-3 * ARCSEC_RAD)
    assert not acc.valid[hit.frame - 16:hit.frame + 16].any()
    assert np.all(np.abs(hit.jump_rad_s - [2 * ARCSEC_RAD, -ARCSEC_RAD, 0.0]) < 3 * hit.sigma_rad_s)
    small = synth_orbit(seed=4, hours=3.0, hit_at_h=1.0, hit_rad_s=[0.0, 0.0, 0.15 * ARCSEC_RAD])
    found = accelerations(small.utc_s, small.w, FRAME_S, firing_utc_s=small.firing_utc_s).hits
    assert len(found) == 1 and found[0].jump_rad_s[2] == pytest.approx(0.15 * ARCSEC_RAD, rel=0.05)
    # below the detector's floor (0.1"/s: the reconstruction's own error steps) no hit is said
    tiny = synth_orbit(seed=4, hours=3.0, hit_at_h=1.0, hit_rad_s=[0.0, 0.0, 0.05 * ARCSEC_RAD])
    assert accelerations(tiny.utc_s, tiny.w, FRAME_S, firing_utc_s=tiny.firing_utc_s).hits == []


def test_spin_phase_is_the_suns_azimuth_in_satellite_axes(orbit):
    """CONTRACT.md: Omega from +x towards +y; a turn of the satellite by +d about z moves the
    Sun's azimuth by -d."""
    omega, d_au, _ = spin_phase(orbit.utc_s[:10], orbit.q[:10])
    turned = quat_mul(orbit.q[:10], quat_from_rotvec(np.array([0.0, 0.0, 0.1]) * np.ones((10, 1))))
    omega2, _, _ = spin_phase(orbit.utc_s[:10], turned)
    assert np.allclose(np.angle(np.exp(1j * (omega2 - omega))), -0.1, atol=1e-9)
    assert np.all((d_au > 0.98) & (d_au < 1.02))


def test_orbit_recovers_every_coefficient_within_3_sigma(orbit, solution):
    s, sol = orbit, solution
    assert sol.quality & Q_TOO_LITTLE_DATA == 0 and sol.n_used > 12000
    assert sol.term == TERMS
    z = np.array([(sol.value(t) - s.truth[t]) / sol.sigma(t) for t in TERMS])
    assert np.all(sol.determined)
    assert np.all(np.abs(z) < 3.0), dict(zip(TERMS, np.round(z, 2)))
    # errors honest, not inflated: the z scatter is of order one
    assert 0.3 < np.sqrt(np.mean(z**2)) < 2.0


def test_orbit_recovers_the_tensor_and_the_moments(orbit, solution):
    s, sol = orbit, solution
    truth = inertia_ratios(s.tensor)
    miss = np.abs(sol.inertia_ratio - truth)
    assert np.all((miss < 0.01 * np.abs(truth)) | (miss < 3 * sol.inertia_ratio_sigma))
    # the off-diagonal elements' signs (eq. 8.3, not 8.7's print)
    assert np.all(np.sign(sol.inertia_ratio[[1, 3, 4, 5]]) == np.sign(truth[[1, 3, 4, 5]]))
    assert np.abs(sol.magnetic_moment_am2[1:] - s.moment_am2[1:]).max() < 0.1
    assert np.all(np.abs(sol.magnetic_moment_am2 - s.moment_am2) < 3 * sol.magnetic_moment_sigma_am2 + 1e-9)
    assert abs(sol.eclipse_magnetic_moment_z_am2 - s.eclipse_moment_z_am2) < 0.1
    assert sol.inertia_kg_m2[0, 0] == TorqueConfig().ixx_kg_m2
    fields = sol.contract_fields()
    assert fields["term"] == TERMS and len(fields["inertia_ratio"]) == 6
    assert fields["value_rad_s2"][TERMS.index("y:cos1")] == sol.value("y:cos1")
    assert np.isfinite(sol.condition_number) and sol.rms_residual_rad_s2 > 0


def test_a_priori_tensor_a_few_per_cent_off_gives_the_same_solution(orbit, solution):
    """Eq. 8.8's two passes: the a-priori tensor only seeds the factors."""
    s = orbit
    cfg = TorqueConfig(apriori_inertia_kg_m2=[534.0, 605.0, 480.0, -4.0, 3.5, 7.0])
    other = calibrate_orbit(7, s.utc_s, s.w, s.q, s.pos_m, s.sunlit, frame_s=FRAME_S,
                            firing_utc_s=s.firing_utc_s, config=cfg)
    assert np.all(np.abs(other.value_rad_s2 - solution.value_rad_s2) < 0.3 * solution.sigma_rad_s2)


def test_the_callers_sun_gives_the_same_bits_and_a_wrong_one_a_clear_error(orbit, solution):
    """The stage passes the frames' Sun it computed for the sunlit fraction (no memo in
    sun_geocentric_m): the solution the same to the bit as the core's own."""
    s = orbit
    sun = sun_geocentric_m(s.utc_s)
    given = calibrate_orbit(7, s.utc_s, s.w, s.q, s.pos_m, s.sunlit, frame_s=FRAME_S,
                            firing_utc_s=s.firing_utc_s, sun=sun)
    for name in ("value_rad_s2", "sigma_rad_s2", "inertia_ratio", "estimate", "covariance"):
        assert np.array_equal(getattr(given, name), getattr(solution, name), equal_nan=True)
    with pytest.raises(ValueError, match="sun has shapes"):
        calibrate_orbit(7, s.utc_s, s.w, s.q, s.pos_m, s.sunlit, frame_s=FRAME_S,
                        sun=(sun[0][:-1], sun[1][:-1]))


def test_no_eclipse_data_publishes_the_eclipse_moment_as_undetermined(orbit):
    """Seed 8.5: the eclipse moment needs converged attitude through the eclipse; without
    eclipse frames (a gap there) it is fixed at its a-priori value and published as NaN."""
    s = orbit
    keep = s.sunlit > 0.99
    sol = calibrate_orbit(3, s.utc_s[keep], s.w[keep], s.q[keep], s.pos_m[keep], s.sunlit[keep],
                          frame_s=FRAME_S, firing_utc_s=s.firing_utc_s)
    assert sol.quality & Q_ECLIPSE_MOMENT_FIXED
    assert np.isnan(sol.eclipse_magnetic_moment_z_am2)
    assert abs(sol.magnetic_moment_am2[1] - s.moment_am2[1]) < 0.1


def test_an_eclipse_longer_than_the_fit_window_publishes_no_solar_terms():
    """Every usable frame of the window in eclipse (a long eclipse, the data stopping before
    it ends): the solar terms have no data and are published as undetermined (NaN, flagged),
    the eclipse moment is fixed (it cannot be told from m_z without sunlit frames); the
    terms the eclipse does not switch off are still within 3 sigma, m_y and m_z within
    0.1 A m^2 (with the eclipse moment fixed at the truth's -2.2 here)."""
    from hipcal_ros.calibrations.torque.fit import Q_UNDETERMINED, SOLAR_TERMS
    s = synth_orbit(seed=3, eclipse_h=(0.0, 8.0))
    keep = s.utc_s < s.utc_s[0] + 7.5 * 3600
    sol = calibrate_orbit(8, s.utc_s[keep], s.w[keep], s.q[keep], s.pos_m[keep],
                          s.sunlit[keep], frame_s=FRAME_S, firing_utc_s=s.firing_utc_s)
    assert not sol.quality & Q_TOO_LITTLE_DATA, sol.reason
    assert sol.quality & Q_UNDETERMINED and sol.quality & Q_ECLIPSE_MOMENT_FIXED
    solar = [TERMS.index(t) for t in SOLAR_TERMS]
    assert np.all(np.isnan(sol.value_rad_s2[solar]))
    assert np.isnan(sol.eclipse_magnetic_moment_z_am2)
    rest = [k for k in range(len(TERMS)) if k not in solar]
    z = (sol.value_rad_s2[rest] - np.array([s.truth[TERMS[k]] for k in rest])) \
        / sol.sigma_rad_s2[rest]
    assert np.all(np.abs(z) < 3), dict(zip([TERMS[k] for k in rest], np.round(z, 2)))
    assert np.abs(sol.magnetic_moment_am2[1:] - s.moment_am2[1:]).max() < 0.1


def test_additional_gyro_offsets_and_induced_torque():
    """Section 8.6: the x and y constants' offsets while a rotor runs, and its torque."""
    s = synth_orbit(seed=5, gyro_interval_h=(2.0, 6.0))
    sol = calibrate_orbit(4, s.utc_s, s.w, s.q, s.pos_m, s.sunlit, frame_s=FRAME_S,
                          firing_utc_s=s.firing_utc_s, gyro_intervals=s.gyro_intervals)
    off = sol.gyro_offsets[0]
    truth = s.gyro_offsets[0]
    assert np.all(np.abs(off["offset_rad_s2"] - truth) < 3 * off["sigma_rad_s2"] + 1e-3 * np.abs(truth))
    torque = gyro_induced_torque_unm(off["offset_rad_s2"], s.tensor)
    assert torque == pytest.approx(gyro_induced_torque_unm(truth, s.tensor), rel=0.01)
    h = rotor_momentum_from_offsets(off["offset_rad_s2"], s.tensor, 168.75 * ARCSEC_RAD)
    assert h == pytest.approx([-0.011540, 0.006966], rel=0.01)


def test_seed_gyro_4_offsets_give_the_seeds_torques():
    """Seed 8.6: 2.200 and 3.305 mas/s^2 -> -5.70 and -9.45 uN m with Table 7.1's tensor."""
    torque = gyro_induced_torque_unm(np.array([2.200, 3.305]) * MAS_RAD, TENSOR)
    assert torque == pytest.approx([-5.70, -9.45], abs=0.01)


def test_too_little_data_says_why_and_publishes_nothing(orbit):
    s = orbit
    sol = calibrate_orbit(9, s.utc_s[:1000], s.w[:1000], s.q[:1000], s.pos_m[:1000],
                          s.sunlit[:1000], frame_s=FRAME_S, firing_utc_s=s.firing_utc_s)
    assert sol.quality & Q_TOO_LITTLE_DATA and "usable frames" in sol.reason
    assert np.all(np.isnan(sol.value_rad_s2)) and np.all(np.isnan(sol.inertia_ratio))


def test_nan_rates_are_dropped_and_flagged(orbit):
    s = orbit
    w = s.w.copy()
    w[5000:5100] = np.nan
    sol = calibrate_orbit(7, s.utc_s, w, s.q, s.pos_m, s.sunlit, frame_s=FRAME_S,
                          firing_utc_s=s.firing_utc_s)
    assert sol.quality & 32 and np.all(np.isfinite(sol.value_rad_s2))


def test_sun_pointing_is_flagged_and_bad_shapes_are_a_clear_error(orbit):
    s = orbit
    sp = np.zeros(s.utc_s.size, bool)
    sp[2000:4000] = True
    sol = calibrate_orbit(7, s.utc_s, s.w, s.q, s.pos_m, s.sunlit, frame_s=FRAME_S,
                          firing_utc_s=s.firing_utc_s, sun_pointing=sp)
    assert sol.quality & Q_SUN_POINTING and np.all(np.isfinite(sol.value_rad_s2))
    with pytest.raises(ValueError, match="q has shape"):
        calibrate_orbit(7, s.utc_s, s.w, s.q[:-1], s.pos_m, s.sunlit, frame_s=FRAME_S)
    with pytest.raises(ValueError, match="increase"):
        calibrate_orbit(7, s.utc_s[::-1], s.w, s.q, s.pos_m, s.sunlit, frame_s=FRAME_S)


def test_trends_give_table_8_4_layout():
    rng = np.random.default_rng(4)
    days = np.linspace(700, 900, 60)
    truth = np.array([-2.28005, -0.00980])
    values = truth[0] + truth[1] * (days - 800) / 365.25 + rng.normal(0, 1e-3, days.size)
    values[5] = np.nan
    trend = fit_trends(days, values[:, None], np.full((days.size, 1), 1e-3), ["x:sin1"])[0]
    assert trend.n_orbits == 59
    assert abs(trend.value - truth[0]) < 3 * trend.sigma_value
    assert abs(trend.derivative_per_year - truth[1]) < 3 * trend.sigma_derivative_per_year
    assert 0.5 < trend.reduced_chi2 < 1.6


def test_perigee_windmill_is_fitted_not_left_to_the_y_ratios():
    """The y torque after a perigee (seed Fig. 8.16) decays over the orbit; a constant alone
    leaves the decay to the y row, whose ratios take it through the y rates' slow mean
    (issue 22: (Ixx-Izz)/Iyy +1.2 and Ixy/Iyy -0.8 sigma on average over 50 simulated seeds).
    Fitted (two exponentials), the ratios are honest and the y constant is the orbit's mean."""
    s = synth_orbit(seed=1, windmill_mas=(0.2, 0.6))
    truth = inertia_ratios(s.tensor)

    def solve(decay_s):
        return calibrate_orbit(7, s.utc_s, s.w, s.q, s.pos_m, s.sunlit, frame_s=FRAME_S,
                               firing_utc_s=s.firing_utc_s,
                               config=TorqueConfig(windmill_decay_s=decay_s))
    fitted, left = solve(TorqueConfig().windmill_decay_s), solve(0.0)
    z_fitted = (fitted.inertia_ratio - truth) / fitted.inertia_ratio_sigma
    z_left = (left.inertia_ratio - truth) / left.inertia_ratio_sigma
    assert np.all(np.abs(z_fitted) < 3.0), z_fitted
    assert abs(z_left[3]) > 3.0, z_left                       # Ixy/Iyy
    assert abs(fitted.value("y:const") - s.truth["y:const"]) < 3 * fitted.sigma("y:const")
    assert np.all(fitted.determined) and "y:windmill_after" in fitted.parameters
