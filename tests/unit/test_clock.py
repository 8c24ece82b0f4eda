"""The clock stage (no DDS) on simulated bags run through the orbit and time tagging stages:
accuracy against the truth, the heater break of the stress scenario, spline vs cubic on long
eclipses, continuity at orbit boundaries, revisions, order independence; then each kind of
bad input, flagged and counted, never a crash."""
import dataclasses
import pathlib

import numpy as np
import pytest

from helpers.clock_data import latest, run_clock, upstream
from hipcal_ros.blocks import ClockSolution
from hipcal_ros.calibrations.clock.accuracy import clock_accuracy
from hipcal_ros.clock_model import ClockModel, offset_s, rate, rate_sigma
from hipcal_ros.estimators.clock import ORBIT_EVENTS_TOPIC, TAGGED_TOPIC
from hipcal_ros.estimators.clock_spline import knot_vector
from hipcal_ros.mission.constants import OBT_TICK_HZ
from hipcal_ros.sim.run import simulate
from hipcal_ros.sim.truth_reader import load_truth

REPO = pathlib.Path(__file__).resolve().parents[2]
FORMAT_S = 2_457_600 / OBT_TICK_HZ


@pytest.fixture(scope="module")
def stress(stress_run):
    run = stress_run       # the stress scenario, 3 days, seed 1 (tests/conftest.py)
    blocks = upstream(run, goldstone_from_launch=True)
    stage, out, rejected = run_clock(blocks)
    return {"truth": load_truth(run), "blocks": blocks, "stage": stage, "out": out,
            "rejected": rejected}


@pytest.fixture(scope="module")
def default(tmp_path_factory):
    run = tmp_path_factory.mktemp("clock") / "default"
    simulate(run, 2.5, 3, progress=False)
    blocks = upstream(run, goldstone_from_launch=False)
    stage, out, rejected = run_clock(blocks)
    return {"truth": load_truth(run), "blocks": blocks, "stage": stage, "out": out,
            "rejected": rejected}


def corrected(blocks):
    return [b for t, b in blocks if t == TAGGED_TOPIC]


def run_orbit(case, k: int) -> int:
    """The mission's number of the run's k-th orbit (0: the one in progress at the start,
    k: the one that the k-th apogee of the run opens): the orbit stage numbers orbits as
    the mission does (apogees since launch), so a run's orbits start where its date is."""
    first = min(b.orbit for t, b in case["blocks"] if t == ORBIT_EVENTS_TOPIC
                and b.kind == "apogee")
    return first - 1 + k


def figures(case):
    return clock_accuracy(case["out"], corrected(case["blocks"]), case["truth"])


@pytest.mark.parametrize("case", ["default", "stress"])
def test_offset_and_rate_against_the_truth_with_honest_errors(case, request):
    data = request.getfixturevalue(case)
    fig = figures(data)
    # the fit against what the corrected times can tell (truth + the delay error the timetag
    # calibration leaves, which no clock fit can see): within 3 sigma, at the level of the
    # tag noise averaged down (0.2 ms per format, ~3000 formats and ~30 parameters per orbit:
    # ~20 us), and each orbit's mean rate within the station delay errors' reach
    assert fig["fit_within_3_sigma"] >= 0.97, fig
    # every format counts, those inside the stress case's 8 ms heater shift too (its minute
    # of transition, a step in the model: the 7 formats there are up to 3 ms off, with an
    # error that covers it, |z| < 5 where a check that left out +-120 s had seen none)
    transition = 60e-6 if case == "stress" else 0.0
    assert fig["fit_rms_s"] <= 2.0 * fig["sigma_median_s"] + transition, fig
    assert fig["fit_rms_s"] < 30e-6 + transition, fig
    assert fig["offset_max_abs_z"] < 5.0, fig
    # against the bare truth, formats of stations not yet tied to a reference carry their
    # whole delay error: there the level comes from the spline's continuity across the gaps
    # to calibrated passes (free zero points), with errors to match from the full covariance
    # (the stress run's Goldstone chains leave the most of it: 89 %, the default run 98 %)
    assert fig["offset_within_3_sigma"] >= 0.85, fig
    assert fig["mean_rate_error_rms"] < 1.5e-8, fig
    levels = pass_noise_levels(data["truth"])
    for s in latest(data["out"]).values():
        assert s.quality & ClockSolution.QUALITY_NO_DATA == 0
        # the tag noise: each pass has its own level now (issue 23.4), the orbit's residuals
        # the rms of its formats' levels
        obt = levels["obt_s"]
        mine = (obt >= s.obt_start_ticks / OBT_TICK_HZ) & (obt < s.obt_end_ticks / OBT_TICK_HZ)
        expected = np.sqrt(np.mean(levels["level_s"][mine] ** 2))
        assert s.rms_residual_s == pytest.approx(expected, rel=0.1), (s.orbit, expected)


def pass_noise_levels(truth):
    """OBT s and the true white-noise level of its pass (passes.csv tag_noise_s) of each
    tagged format."""
    tt = truth.time_tagging
    utc = tt.utc_emit_s[tt.tagged]
    level = np.full(utc.size, np.nan)
    for p in tt.passes:
        end = float(p["end_utc_s"]) if p["end_utc_s"] != "nan" else np.inf
        level[(utc >= float(p["start_utc_s"])) & (utc <= end)] = float(p["tag_noise_s"])
    obt = np.interp(utc, truth.clock.utc_s, truth.clock.obt_s)
    ok = np.isfinite(level)
    return {"obt_s": obt[ok], "level_s": level[ok]}


def test_uncalibrated_stretches_are_tied_from_both_sides_with_honest_errors(default):
    # a stretch of a station not yet tied to a reference gets its level from the calibrated
    # passes on either side; a window ending inside it (each orbit's fit tying it from its own
    # side only) gave 121 us rms with errors a quarter too small (chi2 per format 1.7)
    fig = figures(default)
    # on the richer world (issue 23.4: the references' per-pass delay errors, per-pass noise
    # levels) this run's one uncalibrated Goldstone pass is bridged 102-138 us off in its two
    # orbits, within 1 sigma of its formal errors (82-170 us): one draw, not the old 0.1 ms
    assert fig["offset_uncalibrated_rms_s"] < 130e-6, fig
    assert fig["offset_uncalibrated_chi2"] < 1.4, fig


def test_formats_calibrated_at_a_hand_over_carry_its_error(stress):
    # a stretch whose delay a hand-over calibrated gets a zero point with that calibration's
    # error as its prior (TimeCorrectionBlock.delay_sigma_s): its level error is then in the
    # formal error; taken as exact, the stress run's calibrated formats had chi2 4.6 per
    # format and 90 % within 3 sigma against the truth
    fig = figures(stress)
    assert fig["offset_calibrated_chi2"] < 2.5, fig
    assert fig["offset_calibrated_within_3_sigma"] >= 0.94, fig
    # every format counts: 39 us rms over the 10 221 calibrated formats more than 120 s from
    # the heater shift, 1.1 ms over the 23 nearer it (the step model in the shift's minute,
    # their |z| <= 3.1 with the transition's cover), 66 us over all
    assert fig["offset_calibrated_rms_s"] < 70e-6, fig


def test_the_smoothing_bias_is_in_the_formal_errors(stress):
    # the knot spacing cross-validation picks leaves a bias the noise does not hold: the
    # spline one factor sqrt(2) finer, less the published one, enters the covariance as one
    # systematic term (over 20 seeds of 2 days the errors were 1.4-1.8x too small without
    # it); on the stress run 98.0 % of all formats were within 3 sigma of the truth without
    fig = figures(stress)
    assert fig["offset_within_3_sigma"] >= 0.99, fig
    # grown by the bias, not blown up: the typical error stays at the size of the real ones
    assert fig["sigma_median_s"] < 1.5 * fig["offset_rms_s"], fig


def test_the_heater_break_is_found_located_and_sized_and_no_other(stress):
    fig = figures(stress)
    assert fig["breaks_true"] == 1
    assert fig["breaks_found"] == fig["breaks_located"] == fig["breaks_sized"] == 1, fig
    assert fig["break_location_error_max_s"] <= FORMAT_S
    assert fig["breaks_false"] == 0
    [with_break] = [s for s in latest(stress["out"]).values() if s.break_obt_s.size]
    b = float(with_break.break_obt_s[0])
    assert np.sum(with_break.knots_obt_s == b) == with_break.degree + 1   # full multiplicity
    # no solution fitted across it: the value jumps by the size there
    before, _ = offset_s(with_break, [b - 1e-3])
    after, _ = offset_s(with_break, [b])
    # (to the float64 resolution of the offset TT - OBT, ~3e8 s: 6e-8 s)
    assert after[0] - before[0] == pytest.approx(with_break.break_size_s[0], abs=1.2e-7)
    true_size = stress["truth"].clock.break_size_s[0]
    assert with_break.break_size_s[0] == pytest.approx(true_size, rel=0.1)
    # its formal error covers the truth and is what ~12 formats of 0.2 ms noise a side give
    [sigma] = with_break.break_size_sigma_s
    assert abs(with_break.break_size_s[0] - true_size) <= 3 * sigma
    assert 5e-6 < sigma < 0.2e-3


@pytest.fixture(scope="module")
def gap_break(tmp_path_factory):
    """A heater anomaly in the perigee gap between a Perth pass and a Kourou pass that no
    hand-over calibrates (1990-03-10: the gap from 20.6 h to 21.1 h after the start)."""
    run = tmp_path_factory.mktemp("clock") / "gap_break"
    simulate(run, 1.5, 1, start="1990-03-10", progress=False, overrides={"clock": {
        "heater_anomalies": [{"day_offset": 0.87, "size_s": -0.002}],
        "heater_anomaly_rate_per_year": 0.0}})
    return {"truth": load_truth(run), "blocks": upstream(run, goldstone_from_launch=False)}


def test_a_reported_heater_anomaly_in_a_gap_of_the_data_splits_the_fit_there(gap_break):
    truth, blocks = gap_break["truth"], gap_break["blocks"]
    [b_true] = truth.clock.break_obt_s
    formats = corrected(blocks)
    obt = np.sort(np.concatenate([b.obt_ticks for b in formats]) / OBT_TICK_HZ)
    k = int(np.searchsorted(obt, b_true))
    assert obt[k] - obt[k - 1] > 1200.0                  # the case: it fell in a gap
    after = np.concatenate([b.flags[(b.obt_ticks / OBT_TICK_HZ >= obt[k])
                                    & (b.obt_ticks / OBT_TICK_HZ < obt[k] + 3600)]
                            for b in formats if b.revision == 0])
    assert np.all(after & 4)                           # ... before a pass not calibrated
    # the pass's free zero point takes the shift up: no step for the data to show, and a
    # fit bridged across the gap puts the level there 2 ms wrong in the truth's eyes
    _, out_blind, _ = run_clock(blocks, heater_report_s=1e9)
    assert clock_accuracy(out_blind, formats, truth)["breaks_found"] == 0
    # the operations report (to the minute) puts a break in the gap: found, between the same
    # two formats as the truth, with a size the data there can hardly tell and an error to say so
    _, out, _ = run_clock(blocks)
    fig = clock_accuracy(out, formats, truth)
    assert fig["breaks_found"] == fig["breaks_located"] == fig["breaks_located_in_gap"] == 1, fig
    assert fig["breaks_size_within_3_sigma"] == 1 and fig["breaks_false"] == 0, fig
    [with_break] = [s for s in latest(out).values() if s.break_obt_s.size]
    assert obt[k - 1] < with_break.break_obt_s[0] < obt[k]
    assert np.sum(with_break.knots_obt_s == with_break.break_obt_s[0]) == with_break.degree + 1
    blind = clock_accuracy(out_blind, formats, truth)
    assert fig["offset_uncalibrated_chi2"] < blind["offset_uncalibrated_chi2"], (fig, blind)


@pytest.fixture(scope="module")
def low_noise(tmp_path_factory):
    """2 days from 1990-03-10 (long eclipses, perigee heating in the gaps) with a tag noise
    of 20 us: the bridges across gaps, not the noise, set the uncalibrated passes' level."""
    run = tmp_path_factory.mktemp("clock") / "low_noise"
    simulate(run, 2.0, 1, start="1990-03-10", progress=False, overrides={
        "clock": {"heater_anomaly_rate_per_year": 0.0}, "ground": {"tag_noise_s": 20e-6}})
    # each Kourou pass a delay epoch of its own, as Goldstone's: the passes no hand-over of
    # their own ties stay uncalibrated (the hand-over network would tie them through
    # Kourou's other passes), so that the bridges across the gaps set their level
    return {"truth": load_truth(run), "blocks": upstream(
        run, goldstone_from_launch=False,
        timetag_params={"reconfigured_stations": ["GDS", "KRU"]})}


def test_the_unknown_timing_of_a_rate_change_in_a_gap_is_in_the_errors(low_noise):
    # a pass whose delay no hand-over calibrated takes its level from the bridges across the
    # gaps to calibrated passes; the clock's rate changes in those gaps (perigee heating), and
    # when is unknown: each gap's step of sigma |d rate| T / sqrt(12), propagated through the
    # fit, enters the covariance (the estimates are the same)
    truth, blocks = low_noise["truth"], low_noise["blocks"]
    formats = corrected(blocks)
    # (without any gap term: the perigee steps' cover, issue 23.2, covers much of it too)
    _, out_without, _ = run_clock(blocks, gap_min_s=1e9, perigee_kinks=False)
    _, out, _ = run_clock(blocks)
    without = clock_accuracy(out_without, formats, truth)
    fig = clock_accuracy(out, formats, truth)
    # the same curve: the wander's knots re-express it, to the float64 resolution of an
    # offset TT - OBT of ~3e8 s (6e-8 s)
    assert fig["offset_uncalibrated_rms_s"] == pytest.approx(
        without["offset_uncalibrated_rms_s"], abs=5e-9)
    assert without["offset_uncalibrated_chi2"] > 2.0, without          # the case
    assert fig["offset_uncalibrated_chi2"] < 1.5, fig
    assert fig["offset_within_3_sigma"] >= 0.99, fig
    # grown where the bridges are, not everywhere: the calibrated formats keep their errors
    assert fig["offset_calibrated_chi2"] == pytest.approx(without["offset_calibrated_chi2"],
                                                          rel=0.2)


def test_no_false_break_on_the_default_mission(default):
    assert figures(default)["breaks_false"] == 0
    assert default["truth"].clock.break_obt_s.size == 0


def test_spline_beats_the_cubic_on_long_eclipse_orbits(stress):
    long = {o: v for o, v in stress["stage"].rms_by_orbit.items() if v[2] > 5400.0}
    assert len(long) >= 4
    for orbit, (spline, cubic, _ecl) in long.items():
        assert spline < 0.8 * cubic, (orbit, spline, cubic)


def test_the_cubic_model_is_a_spline_without_interior_knots(stress):
    _stage, out, _ = run_clock(stress["blocks"], model="cubic")
    for s in latest(out).values():
        assert s.model == "cubic"
        interior = np.unique(s.knots_obt_s[4:-4])
        # within the span only breaks (the fit's overlap with a neighbour may hold its break)
        inside = interior[(interior > s.obt_start_ticks / OBT_TICK_HZ)
                          & (interior < s.obt_end_ticks / OBT_TICK_HZ)]
        assert set(inside.tolist()) <= set(s.break_obt_s.tolist())


def test_neighbouring_orbits_agree_in_value_and_rate_at_the_boundary(default):
    sols = [s for _, s in sorted(latest(default["out"]).items()) if len(s.coefficients)]
    assert len(sols) >= 5
    formats = np.concatenate([b.obt_ticks for b in corrected(default["blocks"])])
    flags = np.concatenate([b.flags for b in corrected(default["blocks"])])
    untied = 0
    for a, b in zip(sols[:-1], sols[1:]):
        x = np.array([b.obt_start_ticks / OBT_TICK_HZ])
        va, sa = offset_s(a, np.minimum(x, a.obt_end_ticks / OBT_TICK_HZ))
        vb, sb = offset_s(b, x)
        nearest = int(np.argmin(np.abs(formats.astype(float) - b.obt_start_ticks)))
        # inside a stretch whose delay is not calibrated too: both windows reach the
        # calibrated passes on either side of it (max_overlap_s), so both tie its level the
        # same way; with one side each, they disagreed by up to 0.3 ms, beyond their errors
        untied += bool(flags[nearest] & 4)
        assert abs(va[0] - vb[0]) <= 3 * np.hypot(sa[0], sb[0]), (a.orbit, va - vb, sa, sb)
        ra, rb = rate(a, x)[0], rate(b, x)[0]
        assert abs(ra - rb) <= 3 * np.hypot(rate_sigma(a, x)[0], rate_sigma(b, x)[0]), (ra, rb)
        assert abs(ra - rb) < 2e-8
    assert untied >= 1   # the case the widened windows are for is in the run


@pytest.mark.parametrize("case", ["default", "stress"])
def test_each_orbits_mean_rate_has_an_honest_formal_error(case, request):
    fig = figures(request.getfixturevalue(case))
    # a formal error from the covariance of the offset's change over the span; what stays
    # outside 3 sigma is the timetag's own delay error (up to 0.15 ms between stations,
    # 4e-9 over an orbit), which no clock fit can see; the perigee steps the smooth curve
    # spreads (issue 23.2) add their share (stress: 1.006e-8 with them)
    assert 0 < fig["mean_rate_sigma_median"] < 1.1e-8, fig
    assert fig["mean_rate_within_3_sigma"] >= 0.8, fig


def test_rates_and_figures_of_each_solution(default):
    truth = default["truth"].clock
    by_orbit = latest(default["out"])
    for s in by_orbit.values():
        assert s.min_rate <= s.mean_rate <= s.max_rate
        lo, hi = s.obt_start_ticks / OBT_TICK_HZ, s.obt_end_ticks / OBT_TICK_HZ
        m = (truth.obt_s >= lo) & (truth.obt_s <= hi)
        assert abs(s.mean_rate - truth.rate[m].mean()) < 2e-8
        complete = min(by_orbit) < s.orbit < max(by_orbit)   # not the run's partial ends
        assert s.n_used > (1000 if complete else 100)
        n = s.coefficients.size
        assert s.covariance_s2.size == n * (n + 1) // 2 and s.information_band.size == 0
        assert np.all(s.coefficient_sigma_s > 0)
    status = default["stage"].status()
    assert status["last_rms_spline_s"] > 0 and status["last_rms_cubic_s"] > 0


def test_order_of_the_inputs_does_not_change_a_solution(default):
    blocks = default["blocks"]
    events = [tb for tb in blocks if tb[0] != TAGGED_TOPIC]
    tags = [tb for tb in blocks if tb[0] == TAGGED_TOPIC]
    for order in (events + tags, tags + events):
        _stage, out, _ = run_clock(order)
        assert len(out) == len(default["out"])
        for a, b in zip(out, default["out"]):
            assert a.orbit == b.orbit and a.revision == b.revision
            np.testing.assert_array_equal(a.coefficients, b.coefficients)
            np.testing.assert_array_equal(a.knots_obt_s, b.knots_obt_s)


def test_a_revised_corrected_block_revises_the_orbit_it_falls_in(default):
    blocks = list(default["blocks"])
    first = latest(default["out"])
    # a later revision of a block of the run's orbit 2 (a station delay re-calibrated by
    # 3 ms) arriving after that orbit closed
    orbit = run_orbit(default, 2)
    target = next(s for s in first.values() if s.orbit == orbit)
    # (a block of the reference stations only: the hand-over network re-publishes others of
    # this orbit later itself, which would overtake the injected revision)
    k, block = next((i, b) for i, (t, b) in enumerate(blocks) if t == TAGGED_TOPIC
                    and b.obt_ticks[0] > target.obt_start_ticks + 230400 * 7200
                    and np.isin(b.station, ["ODW", "PER"]).all())
    revised = dataclasses.replace(block, tt_s=block.tt_s + 0.003, revision=block.revision + 3)
    closes_at = next(i for i, (t, b) in enumerate(blocks) if t == TAGGED_TOPIC
                     and b.obt_ticks[0] > target.obt_end_ticks + 230400 * 9000)
    blocks.insert(closes_at + 1, (TAGGED_TOPIC, revised))
    stage, out, _ = run_clock(blocks)
    # the revisions of orbit 2 without it (the time tagging's own, e.g. a pass tied later
    # through the hand-over network), and one more for it, on top of the last of those
    before = [s for s in default["out"] if s.orbit == orbit]
    revs = [s for s in out if s.orbit == orbit]
    assert [s.revision for s in revs] == list(range(len(before) + 1))
    assert stage.status()["revisions"] >= 1
    x = block.obt_ticks / OBT_TICK_HZ
    shift = offset_s(revs[-1], x)[0] - offset_s(before[-1], x)[0]
    assert 0.0005 < np.median(shift) < 0.0035       # the level follows the revised tags
    # the latest revision is what ClockModel uses
    assert ClockModel(out).solutions[[s.orbit for s in ClockModel(out).solutions].index(
        orbit)].revision == len(before)


def test_a_batch_of_revised_blocks_re_solves_each_orbit_once(default):
    # the hand-over network re-publishes a re-tied pass block by block; re-solved per block,
    # orbit 2 was published 116 times (orbit 1 71), as each block moved the fit a little
    assert sum(1 for b in corrected(default["blocks"]) if b.revision > 0) > 100
    per_orbit = [sum(1 for s in default["out"] if s.orbit == o)
                 for o in latest(default["out"])]
    assert max(per_orbit) <= 3


def test_memory_is_bounded(default):
    stage = default["stage"]
    per_orbit = 38_400 / FORMAT_S
    assert stage.rows.size < 2 * per_orbit + (stage.config.revision_horizon_s
                                              + 2 * stage.config.overlap_s) / FORMAT_S
    assert not len(stage.held)
    assert len(stage.windows.boundaries) <= 2     # each carries its orbit's eclipse
    assert len(stage.windows.solved) <= 2 + stage.config.revision_horizon_s / 38_000


def test_knot_vector_splits_at_breaks_with_full_multiplicity():
    knots = knot_vector(0.0, 10_000.0, np.array([4000.0]), 1000.0)
    values, counts = np.unique(knots, return_counts=True)
    assert dict(zip(values.tolist(), counts.tolist()))[4000.0] == 4
    assert counts[0] == counts[-1] == 4
    assert np.all(np.diff(values) <= 1000.0 + 1e-9)


# -- bad input -------------------------------------------------------------------------------

def _orbit_span_utc(blocks, orbit):
    apogees = {b.orbit: b.utc_s for t, b in blocks if t == ORBIT_EVENTS_TOPIC
               and b.kind == "apogee"}
    return apogees[orbit], apogees[orbit + 1]


def test_an_orbit_without_tags_is_flagged_no_data(default):
    orbit = run_orbit(default, 3)
    lo, hi = _orbit_span_utc(default["blocks"], orbit)
    blocks = []
    for t, b in default["blocks"]:
        if t == TAGGED_TOPIC:
            b = b.select((b.utc_emit_s < lo) | (b.utc_emit_s >= hi))
        blocks.append((t, b))
    _stage, out, _ = run_clock(blocks)
    by_orbit = latest(out)
    assert by_orbit[orbit].quality & ClockSolution.QUALITY_NO_DATA
    assert by_orbit[orbit].coefficients.size == 0
    assert all(s.quality & ClockSolution.QUALITY_NO_DATA == 0 for o, s in by_orbit.items()
               if o != orbit)
    assert len(ClockModel(out)) == len(by_orbit) - 1


def test_a_single_station_for_a_day_is_flagged(default):
    orbit = run_orbit(default, 2)
    lo, hi = _orbit_span_utc(default["blocks"], orbit)
    day = [b.select((b.utc_emit_s >= lo) & (b.utc_emit_s < hi))
           for b in corrected(default["blocks"])]   # the station that has most of orbit 2
    codes, counts = np.unique(np.concatenate([b.station for b in day]).astype(str),
                              return_counts=True)
    station = codes[np.argmax(counts)]
    blocks = []
    for t, b in default["blocks"]:
        if t == TAGGED_TOPIC:
            inside = (b.utc_emit_s >= lo) & (b.utc_emit_s < lo + 86400.0)
            b = b.select(~inside | (b.station == station))
        blocks.append((t, b))
    _stage, out, _ = run_clock(blocks)
    by_orbit = latest(out)
    assert by_orbit[orbit].quality & ClockSolution.QUALITY_SINGLE_STATION
    assert by_orbit[orbit].quality & ClockSolution.QUALITY_NO_DATA == 0
    assert all(np.isfinite(s.coefficients).all() for s in by_orbit.values())


def test_outliers_are_rejected_counted_and_do_not_move_the_fit(default):
    # 3 % of the formats (picked by format counter, so every revision of a format carries
    # its error) 3-50 ms off
    def error_s(fc):
        h = (fc.astype(np.uint64) * np.uint64(2654435761)) % np.uint64(100_003)
        bad = h < np.uint64(3000)
        size = 0.003 + 0.047 * (h.astype(float) / 3000.0)
        return np.where(bad, np.where(fc % 2 == 0, size, -size), 0.0), bad
    blocks, bad_formats = [], set()
    for t, b in default["blocks"]:
        if t == TAGGED_TOPIC and len(b):
            err, bad = error_s(b.format_counter)
            bad &= (b.flags & 2) == 0        # not those the timetag node rejected already
            bad_formats |= set(b.format_counter[bad].tolist())
            b = dataclasses.replace(b, tt_s=b.tt_s + np.where(bad, err, 0.0))
        blocks.append((t, b))
    n_bad = len(bad_formats)
    stage, out, rejected = run_clock(blocks)
    assert n_bad > 300
    assert n_bad <= rejected["outlier"] <= n_bad + 0.003 * sum(len(b) for b in
                                                                corrected(default["blocks"]))
    fig = clock_accuracy(out, corrected(default["blocks"]), default["truth"])
    assert fig["fit_within_3_sigma"] >= 0.97 and fig["breaks_false"] == 0
    assert sum(s.n_rejected for s in latest(out).values()) >= n_bad


def test_an_obt_counter_reset_is_flagged_and_never_fitted_across(default):
    orbit = run_orbit(default, 3)
    lo, hi = _orbit_span_utc(default["blocks"], orbit)
    mid = 0.5 * (lo + hi)
    reset = np.uint64(2_457_600 * 300_000)
    blocks = []
    for t, b in default["blocks"]:
        if t == TAGGED_TOPIC:
            after = b.utc_emit_s >= mid
            b = dataclasses.replace(b, obt_ticks=np.where(after, b.obt_ticks - reset,
                                                          b.obt_ticks))
        blocks.append((t, b))
    stage, out, rejected = run_clock(blocks)
    by_orbit = latest(out)
    s = by_orbit[orbit]
    assert s.quality & ClockSolution.QUALITY_COUNTER_RESET
    assert rejected["counter_reset"] > 100
    # one side of the reset only: the span holds none of the other side's formats
    sides = [b.select(b.utc_emit_s < mid) for b in corrected(blocks) if len(b)]
    before = np.concatenate([b.obt_ticks for b in sides if len(b)])
    after = np.concatenate([b.select(b.utc_emit_s >= mid).obt_ticks
                            for b in corrected(blocks) if len(b)])
    inside = lambda ticks: (ticks >= s.obt_start_ticks) & (ticks <= s.obt_end_ticks)  # noqa: E731
    assert inside(before).any() != inside(after).any()
    assert np.all(np.isfinite(s.coefficients))
    # the orbits after the reset are fitted on the new counter, without a flag
    later = [o for o in by_orbit if o > orbit + 1]
    assert later and all(by_orbit[o].quality & ClockSolution.QUALITY_COUNTER_RESET == 0
                         for o in later)


def test_bad_corrected_values_are_counted_not_fatal(default):
    blocks = list(default["blocks"])
    k = next(i for i, (t, _) in enumerate(blocks) if t == TAGGED_TOPIC)
    b = blocks[k][1]
    tt = b.tt_s.copy()
    tt[:5] = np.nan
    blocks[k] = (TAGGED_TOPIC, dataclasses.replace(b, tt_s=tt))
    _stage, out, rejected = run_clock(blocks)
    assert rejected["nan_values"] == 5
    assert len(latest(out)) == len(latest(default["out"]))


def _calibrated_pass_before_another(blocks):
    """(first, last) format of a delay-calibrated pass of one station that another calibrated
    station's formats follow within two minutes (a hand-over)."""
    rows = {}
    for b in corrected(blocks):      # the latest revision of each format
        for f, s, g in zip(b.format_counter.tolist(), b.station.tolist(), b.flags.tolist()):
            if f not in rows or rows[f][2] <= b.revision:
                rows[f] = (s, g, b.revision)
    fc = np.array(sorted(rows), dtype=np.int64)
    st = np.array([rows[f][0] for f in fc])
    fl = np.array([rows[f][1] for f in fc])
    new = np.r_[True, (st[1:] != st[:-1]) | (np.diff(fc) > 12)]
    starts = np.flatnonzero(new)
    ends = np.r_[starts[1:], fc.size]
    for (a, b), (c, d) in zip(zip(starts, ends), zip(starts[1:], ends[1:])):
        if (b - a > 300 and d - c > 50 and st[a] != st[c] and not (fl[a:b] & 4).any()
                and not (fl[c:d] & 4).any() and fc[c] - fc[b - 1] < 12):
            return int(fc[a]), int(fc[b - 1])
    raise AssertionError("no hand-over between calibrated passes in the run")


@pytest.mark.parametrize("kind", ["station_delay", "clock_break"])
def test_a_step_the_next_hand_over_undoes_is_a_delay_change_not_a_break(default, kind):
    first, last = _calibrated_pass_before_another(default["blocks"])
    step_from = (first + last) // 2
    blocks = []
    for t, b in default["blocks"]:
        if t == TAGGED_TOPIC:
            fc = b.format_counter.astype(np.int64)
            hit = fc >= step_from if kind == "clock_break" else (fc >= step_from) & (fc <= last)
            b = dataclasses.replace(b, tt_s=b.tt_s + np.where(hit, 0.005, 0.0))
        blocks.append((t, b))
    stage, out, rejected = run_clock(blocks)
    breaks = [b for s in latest(out).values() for b in s.break_obt_s]
    if kind == "station_delay":
        assert breaks == [] and stage.delay_steps == 1
        assert rejected["station_delay_step"] >= 0.9 * (last - step_from)
    else:
        assert len(breaks) == 1 and stage.delay_steps == 0
        assert abs(breaks[0] - (step_from - 0.5) * FORMAT_S) <= FORMAT_S
