"""Thruster calibration core (seed 8.4, issue 21) on synthetic rates and firings whose changes
follow the seed's model with known parameters (tests/unit/thruster_synthetic.py)."""
import numpy as np
import pytest

from helpers.thruster_synthetic import GAIN, MINUS_Z, PLUS_Z, ZERO_POINT, scenario, true_change
from hipcal_ros.calibrations.thruster.geometry import (
    mass_centre_offset_from_coupling,
    net_force_for_coupling,
    predicted_cross_coupling,
    thruster_torques_nm,
)
from hipcal_ros.calibrations.thruster.inputs import (
    FLAG_ARTIFICIAL,
    FLAG_AXIS_TWICE,
    FLAG_IN_DESTORAGE,
    FLAG_NO_ATTITUDE,
    FLAG_NOT_FRAME_START,
    FLAG_ON_TIME_RANGE,
    FLAG_UNKNOWN_THRUSTER,
    FLAG_UNUSABLE,
    destorage_spins,
    group_events,
)
from hipcal_ros.calibrations.thruster.measure import measure_velocity_changes
from hipcal_ros.calibrations.thruster.model import (
    QUALITY_COUPLING_UNDETERMINED,
    QUALITY_UNDETERMINED,
    QUALITY_UNUSABLE_EXCLUDED,
    predict_changes,
    prediction_residuals,
)
from hipcal_ros.calibrations.thruster.recovery import out_of_margin_stretches
from hipcal_ros.calibrations.thruster.window import (
    DEFAULT_INERTIA_KG_M2,
    firing_table,
    solve_window,
)
from hipcal_ros.mission.constants import FRAME_TICKS, THRUSTER_UNIT_S

NOISE = 4.85e-8   # seed: 0.01"/s, first tank


def solve(s, **kw):
    return solve_window(s["ticks"], s["rates"], s["firing_ticks"], s["thruster"], s["units"], **kw)


@pytest.fixture(scope="module")
def two_days():
    s = scenario(days=2.0, seed=3)
    return s, solve(s)


def test_velocity_changes_measured_with_honest_errors(two_days):
    s, res = two_days
    k = res.events.firing_event
    err = res.changes.dw_rad_s[k] - s["dw"]
    z = err / res.changes.sigma_rad_s[k]
    assert np.all(res.changes.measured)
    assert np.all(np.abs(err) < 2e-8)                      # << the 4.85e-8 firing noise
    assert 0.8 < np.sqrt(np.mean(z**2)) < 1.25             # white rate noise: residuals honest
    assert np.all(res.changes.n_before >= 8) and np.all(res.changes.n_after >= 8)


def test_own_noise_is_the_residual_less_the_measurement_errors():
    # rates noisy enough that the measured changes' errors (~NOISE) add to the firing noise:
    # the residual holds both (the seed's figure), the own noise the firings' alone
    s = scenario(days=2.0, seed=5, rate_noise=1e-7)
    f = solve(s).fit
    assert np.all(f.residual_rad_s > 1.3 * NOISE)
    assert 0.85 < np.sqrt(np.mean(f.own_noise_rad_s**2)) / NOISE < 1.15
    assert np.all(f.own_noise_rad_s < f.residual_rad_s)


def test_window_solution_within_the_issue_targets(two_days):
    _, res = two_days
    f = res.fit
    assert f.quality == 0 and np.all(f.determined)
    dzp = f.zero_point_units - ZERO_POINT
    assert np.all(np.abs(dzp) < 3 * f.sigma_zero_point_units)
    assert np.all(np.abs(dzp) < 0.05)
    assert np.all(np.abs(f.gain_rad_s_per_unit / GAIN - 1) < 0.005)
    assert np.all(np.abs(f.cross_coupling_plus_z - PLUS_Z) < 0.003)
    assert np.all(np.abs(f.cross_coupling_minus_z - MINUS_Z) < 0.003)
    # residual noise: the firing noise and the (small) measurement error in quadrature
    assert np.all(np.abs(f.residual_rad_s / NOISE - 1) < 0.15)
    assert np.all(np.abs(f.noise_rad_s / NOISE - 1) < 0.1)
    assert np.all(f.n_firings > 50)
    # torques from the gains and the inertia: the synthetic truth's 28/30/24 mN m
    assert np.allclose(f.torque_nm, [0.028, 0.028, 0.030, 0.030, 0.024, 0.024], rtol=0.006)


def test_formal_errors_honest_over_seeds():
    z = []
    for seed in range(12):
        f = solve(scenario(days=1.0, seed=100 + seed)).fit
        z.append(np.concatenate([
            (f.zero_point_units - ZERO_POINT) / f.sigma_zero_point_units,
            (f.gain_rad_s_per_unit - GAIN) / f.sigma_gain_rad_s_per_unit,
            (f.cross_coupling_plus_z - PLUS_Z) / f.sigma_cross_coupling_plus_z,
            (f.cross_coupling_minus_z - MINUS_Z) / f.sigma_cross_coupling_minus_z]))
    z = np.array(z)
    assert 0.75 < np.sqrt(np.mean(z**2)) < 1.25
    assert np.mean(np.abs(z) < 1) > 0.58                   # 1 sigma coverage ~68 %


def test_too_few_firings_published_as_undetermined():
    s = scenario(days=1.0, seed=5)
    keep = (s["thruster"] != 3) | (np.arange(len(s["thruster"])) % 40 == 0)   # a handful of -y
    s = {**s, "firing_ticks": s["firing_ticks"][keep], "thruster": s["thruster"][keep],
         "units": s["units"][keep]}
    # the dropped -y firings still act on the rates: fits stop at the kept firings only, so
    # rebuild the rates from the kept ones
    s2 = scenario(days=1.0, seed=5)
    assert len(s2["units"]) > len(s["units"])
    f = solve_window(s2["ticks"], s2["rates"], s2["firing_ticks"][keep], s2["thruster"][keep],
                     s2["units"][keep]).fit
    assert not f.determined[3] and f.n_firings[3] < 6
    assert np.isnan(f.gain_rad_s_per_unit[3]) and np.isnan(f.zero_point_units[3])
    assert np.isnan(f.sigma_zero_point_units[3]) and np.isnan(f.torque_nm[3])
    assert f.quality & QUALITY_UNDETERMINED
    assert np.all(f.determined[[0, 1, 2, 4, 5]])
    assert np.all(np.isfinite(f.zero_point_units[[0, 1, 2, 4, 5]]))
    # no z thruster: no coupling, flagged
    keep_z = s2["thruster"] < 4
    f = solve_window(s2["ticks"], s2["rates"], s2["firing_ticks"][keep_z],
                     s2["thruster"][keep_z], s2["units"][keep_z]).fit
    assert np.all(np.isnan(f.cross_coupling_plus_z)) and f.quality & QUALITY_COUPLING_UNDETERMINED


def test_zero_length_z_firings_add_nothing_and_bias_nothing():
    s = scenario(days=2.0, seed=8, z_zero_fraction=0.5)
    res = solve(s)
    f = res.fit
    zero = s["units"] == 0
    assert zero.sum() > 50
    assert np.all(f.n_zero_length[4:] > 20) and np.all(f.n_zero_length[:4] == 0)
    assert np.all(np.abs(f.zero_point_units - ZERO_POINT) < 3 * f.sigma_zero_point_units)
    assert np.all(np.abs(f.gain_rad_s_per_unit / GAIN - 1) < 0.005)
    pred, sigma = predict_changes(f, res.events)
    ev = res.events.firing_event[zero]
    assert np.all(pred[ev] == 0.0)                          # no valve opened: no change
    assert np.all(np.abs(res.changes.dw_rad_s[ev]) < 5 * res.changes.sigma_rad_s[ev])


def test_predicted_changes_honest_on_the_next_window():
    s1, s2 = scenario(days=2.0, seed=11), scenario(days=2.0, seed=12)
    f = solve(s1).fit
    res2 = solve(s2)
    pred, sigma = predict_changes(f, res2.events)
    rms, z, n = prediction_residuals(res2.changes.dw_rad_s, res2.changes.sigma_rad_s, pred, sigma)
    assert np.all(n > 400)
    assert np.all(z < 1.2) and np.all(z > 0.8)
    assert np.all(rms < 1.2 * NOISE)
    table = firing_table(s2["firing_ticks"], s2["thruster"], s2["units"], res2.firing_flags,
                         res2.events, res2.changes, f)
    assert len(table.obt_ticks) == len(s2["units"]) and np.all(table.flags == 0)
    assert np.allclose(table.dw_rad_s, res2.changes.dw_rad_s[res2.events.firing_event])


def destorage_case(with_spins: bool):
    """A de-storage whose spin-up and spin-down move the rates by the rotor's reaction (over
    a minute each), with firings 12 frames before and after each spin."""
    s = scenario(days=0.5, seed=21, mean_gap_frames=400)
    ticks, rates = s["ticks"], s["rates"].copy()
    up0 = ticks[4000] - FRAME_TICKS // 2 + 7
    spin = int(60.0 * 230400)
    down0 = up0 + spin + 1700 * FRAME_TICKS
    step = np.array([3e-6, -2e-6, 1e-7])                     # -I^-1 h of a rotor
    for start, sign in ((up0, 1.0), (down0, -1.0)):
        frac = np.clip((ticks - start) / spin, 0.0, 1.0)
        rates += sign * frac[:, None] * step
    spins = destorage_spins([up0], [up0 + spin], [down0], [down0 + spin])
    # firings well clear of other firings: 8 frames outside each spin
    f_ticks = list(s["firing_ticks"])
    thr, units = list(s["thruster"]), list(s["units"])
    extra = []
    for edge, side in ((up0, -1), (up0 + spin, 1), (down0, -1), (down0 + spin, 1)):
        frame = (edge - ticks[0] + FRAME_TICKS // 2) // FRAME_TICKS + (12 if side > 0 else -12)
        extra.append(ticks[0] - FRAME_TICKS // 2 + frame * FRAME_TICKS)
    far = np.array([np.min(np.abs(np.array(extra) - t)) > 40 * FRAME_TICKS for t in f_ticks])
    f_ticks = list(np.array(f_ticks)[far]) + extra
    thr = list(np.array(thr)[far]) + [0, 0, 0, 0]
    units = list(np.array(units)[far]) + [20, 20, 20, 20]
    order = np.argsort(f_ticks)
    f_ticks, thr, units = (np.array(x)[order] for x in (f_ticks, thr, units))
    # the synthetic rates hold the steps of the original firings: rebuild without them
    rng = np.random.default_rng(5)
    dw = true_change(thr, units, NOISE, rng)
    base = rates - (np.cumsum(_steps(s), axis=0))
    frames = (f_ticks - (ticks[0] - FRAME_TICKS // 2)) // FRAME_TICKS
    steps = np.zeros_like(rates)
    np.add.at(steps, frames, dw)
    rates = base + np.cumsum(steps, axis=0)
    res = solve_window(ticks, rates, f_ticks, thr, units,
                       destorage_spins=spins if with_spins else np.zeros((0, 2)))
    near = np.isin(f_ticks, extra)
    return res, dw, near, step, spins, (f_ticks, thr, units)


def _steps(s):
    steps = np.zeros_like(s["rates"])
    np.add.at(steps, s["frames"], s["dw"])
    return steps


def test_destorage_steps_are_artificial_firings_and_bias_no_thruster():
    res, dw, near, step, spins, _ = destorage_case(with_spins=True)
    ev = res.events.firing_event[near]
    err = res.changes.dw_rad_s[ev] - dw[near]
    assert np.all(res.changes.measured[ev])
    # the 640 s harmonic's curvature over unequal short stretches: a few 1e-9, << the noise
    assert np.all(np.abs(err) < 1e-8)
    art = res.events.artificial
    assert art.sum() == 2                                 # spin-up and spin-down, each a free change
    assert np.allclose(res.changes.dw_rad_s[art], [step, -step], atol=2e-8)
    # without the de-storage intervals the firings next to the spins are biased by the ramps
    bad, dw_b, near_b, *_ = destorage_case(with_spins=False)
    err_b = bad.changes.dw_rad_s[bad.events.firing_event[near_b]] - dw_b[near_b]
    assert np.max(np.abs(err_b)) > 1e-7


def test_destorage_records_in_the_firing_table():
    res, dw, near, step, spins, (f_ticks, thr, units) = destorage_case(with_spins=True)
    table = firing_table(f_ticks, thr, units, res.firing_flags, res.events, res.changes, res.fit)
    art = table.thruster == 255
    assert art.sum() == 2 and np.all(table.flags[art] == 1)
    assert np.all(np.isin(table.obt_ticks[art], spins[:, 0]))
    assert np.all(np.isnan(table.predicted_dw_rad_s[art]))
    assert np.all(table.detail_flags[art] & FLAG_ARTIFICIAL)
    assert np.all(np.diff(table.obt_ticks) >= 0)


def recovery_case():
    """Out of margin (seed 8.4): minimum-length x firings in every frame, alternating, for
    200 frames (7 minutes); the rates swing by each firing."""
    s = scenario(days=1.0, seed=31)
    frame0 = s["ticks"][0] - FRAME_TICKS // 2
    lo, hi = 20000, 20200
    clear = (s["frames"] < lo - 60) | (s["frames"] > hi + 60)
    frames = np.concatenate([s["frames"][clear], np.arange(lo, hi)])
    thr = np.concatenate([s["thruster"][clear], np.where(np.arange(hi - lo) % 2, 1, 0)])
    units = np.concatenate([s["units"][clear], np.where(np.arange(hi - lo) % 3 == 0, 8, 4)])
    order = np.argsort(frames)
    frames, thr, units = frames[order], thr[order], units[order]
    dw = true_change(thr, units, NOISE, np.random.default_rng(2))
    base = s["rates"] - np.cumsum(_steps(s), axis=0)
    steps = np.zeros_like(base)
    np.add.at(steps, frames, dw)
    rates = base + np.cumsum(steps, axis=0)
    return s["ticks"], rates, frame0 + frames * FRAME_TICKS, thr, units, (frame0 + lo * FRAME_TICKS,
                                                                         frame0 + hi * FRAME_TICKS)


def test_out_of_margin_stretch_found_excluded_and_reported():
    ticks, rates, f_ticks, thr, units, (lo, hi) = recovery_case()
    res = solve_window(ticks, rates, f_ticks, thr, units)
    assert len(res.unusable) == 1
    assert res.unusable[0, 0] == lo and hi <= res.unusable[0, 1] <= hi + 2 * FRAME_TICKS
    inside = (f_ticks >= lo) & (f_ticks < hi)
    assert np.all(res.firing_flags[inside] & FLAG_UNUSABLE)
    assert not np.any(res.firing_flags[~inside] & FLAG_UNUSABLE)
    assert res.rejections["in_unusable_stretch"] == inside.sum()
    f = res.fit
    assert f.quality & QUALITY_UNUSABLE_EXCLUDED
    assert np.all(np.abs(f.zero_point_units - ZERO_POINT) < 3 * f.sigma_zero_point_units)
    table = firing_table(f_ticks, thr, units, res.firing_flags, res.events, res.changes, f)
    assert np.all(table.flags[inside] == 2) and np.all(table.flags[~inside] == 0)


def test_no_stretch_found_in_normal_control():
    s = scenario(days=2.0, seed=3)
    assert len(out_of_margin_stretches(s["firing_ticks"], s["thruster"], s["units"])) == 0
    # one axis firing in consecutive frames the same way is no recovery
    t = np.arange(30) * FRAME_TICKS
    assert len(out_of_margin_stretches(t, np.zeros(30, int), np.full(30, 4))) == 0
    assert len(out_of_margin_stretches(t, np.arange(30) % 2, np.full(30, 4))) == 1


def test_bad_firing_records_flagged_counted_never_fitted():
    s = scenario(days=1.0, seed=41)
    frame0 = s["ticks"][0] - FRAME_TICKS // 2
    f_ticks, thr, units = (s["firing_ticks"].copy(), s["thruster"].copy(), s["units"].copy())
    n = len(units)
    thr[5] = 7                                           # unknown thruster
    units[9] = 500                                       # on-time out of range
    f_ticks[13] += 100                                   # not at a frame start
    # two firings on one axis in one frame
    f_ticks = np.append(f_ticks, f_ticks[17])
    thr = np.append(thr, 2 * (thr[17] // 2) + (1 - thr[17] % 2))
    units = np.append(units, 6)
    # a firing inside a de-storage spin, and one inside an attitude gap
    spin = np.array([[f_ticks[21] - 10 * FRAME_TICKS, f_ticks[21] + 10 * FRAME_TICKS]])
    gap = (s["ticks"] > f_ticks[25] - 5 * FRAME_TICKS) & (s["ticks"] < f_ticks[25] + 5 * FRAME_TICKS)
    ticks, rates = s["ticks"][~gap], s["rates"][~gap]
    order = np.argsort(f_ticks, kind="stable")
    res = solve_window(ticks, rates, f_ticks[order], thr[order], units[order], destorage_spins=spin)
    flags = np.empty_like(res.firing_flags)
    flags[order] = res.firing_flags
    assert flags[5] & FLAG_UNKNOWN_THRUSTER
    assert flags[9] & FLAG_ON_TIME_RANGE
    assert flags[13] & FLAG_NOT_FRAME_START
    assert flags[17] & FLAG_AXIS_TWICE and flags[n] & FLAG_AXIS_TWICE
    assert flags[21] & FLAG_IN_DESTORAGE
    assert flags[25] & FLAG_NO_ATTITUDE
    for reason in ("unknown_thruster", "on_time_out_of_range", "not_at_frame_start",
                   "two_firings_one_axis_one_frame", "firing_in_destorage_spin",
                   "no_rates_around_firing"):
        assert res.rejections[reason] >= 1
    f = res.fit
    assert np.all(f.determined)
    assert np.all(np.abs(f.zero_point_units - ZERO_POINT) < 3 * f.sigma_zero_point_units)
    pred, _ = predict_changes(f, res.events)
    for i in (5, 9, 17):
        assert np.all(np.isnan(pred[res.events.firing_event[order.argsort()[i]]]))
    # an empty window: all undetermined, no crash
    empty = solve_window(ticks, rates, np.zeros(0, np.int64), np.zeros(0, int), np.zeros(0, int))
    assert not empty.fit.determined.any() and np.all(np.isnan(empty.fit.gain_rad_s_per_unit))
    assert frame0 % FRAME_TICKS == 0


def test_torques_and_the_predicted_cross_coupling():
    torque, vec, sigma = thruster_torques_nm(GAIN, PLUS_Z, MINUS_Z, np.diag([534.0, 590.0, 495.0]),
                                             GAIN * 0.01)
    assert np.allclose(torque, [0.028, 0.028, 0.030, 0.030, 0.024, 0.024])
    assert np.allclose(sigma, torque * 0.01)
    assert np.allclose(vec[4], np.array([PLUS_Z[0] * 534, PLUS_Z[1] * 590, 495]) * GAIN[4] / THRUSTER_UNIT_S)
    # geometry: forces that give Fig. 8.10's couplings at 72 cm, and back
    inertia = np.asarray(DEFAULT_INERTIA_KG_M2)
    nominal = np.array([PLUS_Z, MINUS_Z])
    force = net_force_for_coupling(nominal, [0.024, -0.024], 0.72, inertia)
    assert np.allclose(predicted_cross_coupling(force, [0.024, -0.024], 0.72, inertia), nominal)
    assert np.all(np.abs(force) < 0.02)                    # below the 20 mN thrust
    # at no offset the x/y torques vanish (only the off-diagonal inertia couples)
    assert np.all(np.abs(predicted_cross_coupling(force, [0.024, -0.024], 0.0, inertia)) < 0.02)
    # the mass centre from calibrated couplings: 5 mm off, recovered within its error
    c5 = predicted_cross_coupling(force, [0.024, -0.024], 0.725, inertia)
    d, sd = mass_centre_offset_from_coupling(c5, np.full((2, 2), 6e-4), force, [0.024, -0.024], inertia)
    assert abs(d - 0.725) < 1e-9 and 0 < sd < 0.01


def test_measurement_stops_at_gaps_and_other_firings():
    s = scenario(days=0.3, seed=51)
    ev = group_events(s["firing_ticks"], s["thruster"], s["units"], np.zeros(len(s["units"]), np.uint16))
    # a gap 4 frames after a firing's frame: the after-side stops at the gap and is short
    i = 10
    f = s["firing_ticks"][i]
    cut = (s["ticks"] > f + 4 * FRAME_TICKS) & (s["ticks"] < f + 40 * FRAME_TICKS)
    ch = measure_velocity_changes(s["ticks"][~cut], s["rates"][~cut], ev)
    assert ch.flags[ev.firing_event[i]] & FLAG_NO_ATTITUDE     # 3 samples < min_samples
    # a gap 12 frames after: measured from the 11 samples before the gap
    cut = (s["ticks"] > f + 12 * FRAME_TICKS) & (s["ticks"] < f + 40 * FRAME_TICKS)
    ch = measure_velocity_changes(s["ticks"][~cut], s["rates"][~cut], ev)
    e = ev.firing_event[i]
    assert ch.measured[e] and ch.n_after[e] == 11
    assert np.all(np.abs(ch.dw_rad_s[e] - s["dw"][i]) < 5 * ch.sigma_rad_s[e])
    # each side stops at the neighbouring firings' frames
    ch = measure_velocity_changes(s["ticks"], s["rates"], ev)
    room_after = (ev.start_ticks[1:] - ev.end_ticks[:-1]) // FRAME_TICKS
    room_before = (ev.start_ticks[1:] - ev.end_ticks[:-1]) // FRAME_TICKS
    assert np.all(ch.n_after[:-1] <= room_after) and np.all(ch.n_before[1:] <= room_before)
    assert np.any(ch.n_after[:-1] < 30)                       # some stretches were cut short


def test_outlier_event_dropped_not_fitted():
    s = scenario(days=2.0, seed=61)
    rates = s["rates"].copy()
    i = int(np.flatnonzero(s["thruster"] == 0)[3])           # a +x firing
    frame = s["frames"][i]
    rates[frame + 1:frame + 12, 0] += 1.5e-6                 # rates gone wrong after it
    res = solve_window(s["ticks"], rates, s["firing_ticks"], s["thruster"], s["units"])
    f = res.fit
    assert res.events.firing_event[i] in f.outliers and len(f.outliers) == 1
    assert np.all(np.abs(f.zero_point_units - ZERO_POINT) < 3 * f.sigma_zero_point_units)
    assert abs(f.noise_rad_s[0] / NOISE - 1) < 0.1


def test_rolling_windows_from_events_measured_once():
    from hipcal_ros.calibrations.thruster.window import fit_window, prepare_events
    ticks, rates, f_ticks, thr, units, (lo, hi) = recovery_case()
    events, changes, flags, unusable, _ = prepare_events(ticks, rates, f_ticks, thr, units)
    half = ticks[0] + (ticks[-1] - ticks[0]) // 2
    first = fit_window(events, changes, unusable, ticks[0], half)
    second = fit_window(events, changes, unusable, half, ticks[-1] + 1)
    whole = fit_window(events, changes, unusable, ticks[0], ticks[-1] + 1)
    inside = (lo >= ticks[0]) & (lo < half)
    assert bool(first.quality & QUALITY_UNUSABLE_EXCLUDED) == inside
    assert bool(second.quality & QUALITY_UNUSABLE_EXCLUDED) != inside
    assert np.all(first.n_firings + second.n_firings == whole.n_firings)
    assert np.all(whole.sigma_zero_point_units < first.sigma_zero_point_units)
    for f in (first, second):
        assert np.all(np.abs(f.zero_point_units - ZERO_POINT) < 3.5 * f.sigma_zero_point_units)


def _message(fit):
    """The ThrusterCalibration the stage publishes for a fit (the fields a consumer predicts
    from)."""
    from hipcal_ros.blocks import ThrusterCalibration
    from hipcal_ros.calibrations.thruster.stage import gain_zero_point_covariance
    return ThrusterCalibration(
        stamp_utc_ns=0, first_orbit=1, last_orbit=1, n_firings=fit.n_firings,
        gain_rad_s_per_unit=fit.gain_rad_s_per_unit,
        sigma_gain_rad_s_per_unit=fit.sigma_gain_rad_s_per_unit,
        zero_point_units=fit.zero_point_units, sigma_zero_point_units=fit.sigma_zero_point_units,
        residual_rad_s=fit.residual_rad_s, torque_nm=fit.torque_nm,
        cross_coupling_plus_z=fit.cross_coupling_plus_z,
        cross_coupling_minus_z=fit.cross_coupling_minus_z,
        cov_gain_zero_point=gain_zero_point_covariance(fit),
        sigma_cross_coupling_plus_z=fit.sigma_cross_coupling_plus_z,
        sigma_cross_coupling_minus_z=fit.sigma_cross_coupling_minus_z)


def test_the_published_calibration_predicts_as_the_fit_does(two_days):
    """ThrusterCalibration carries what a consumer (the torque node) needs to predict a
    firing's change and its error from a window's calibration: from the message alone, the
    changes equal the core's, and the errors of the calibration's part agree within 5 %
    (without cov(gain, zero point) they are ~1.8x too large: the zero point lies ~16 units
    beyond the on-times); the scatter added, honest against the next window's firings."""
    import dataclasses

    from hipcal_ros.calibrations.torque.stage import predict_frame_changes
    s, res = two_days
    msg = _message(res.fit)
    nxt = solve(scenario(days=2.0, seed=12))
    pred, sigma = predict_changes(res.fit, nxt.events)
    ok = np.all(np.isfinite(pred), axis=1) & np.any(nxt.events.units > 0, axis=1)
    mine, my_sigma = predict_frame_changes(msg, nxt.events.units)
    assert np.allclose(mine[ok], pred[ok], rtol=1e-9, atol=1e-15)
    quiet = dataclasses.replace(msg, residual_rad_s=np.zeros(6))
    _, cal_only = predict_frame_changes(quiet, nxt.events.units)
    core_cal = np.sqrt(np.maximum(sigma**2 - res.fit.noise_rad_s**2, 0))
    units = nxt.events.units
    own = np.stack([(units[:, 2 * a:2 * a + 2] > 0).any(axis=1) for a in range(3)], 1) \
        & ok[:, None]
    ratio = cal_only[own] / core_cal[own]
    assert np.all(np.abs(ratio - 1) < 0.05), (ratio.min(), ratio.max())
    no_cov = dataclasses.replace(quiet, cov_gain_zero_point=np.zeros(6))
    _, wrong = predict_frame_changes(no_cov, units)
    assert np.median(wrong[own] / core_cal[own]) > 1.5
    good = ok & (nxt.changes.sigma_rad_s[:, 0] > 0)
    _, z, n = prediction_residuals(nxt.changes.dw_rad_s[good], nxt.changes.sigma_rad_s[good],
                                   mine[good], my_sigma[good])
    assert np.all(n > 400) and np.all((z > 0.8) & (z < 1.2)), z
