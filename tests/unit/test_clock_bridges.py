"""Issue 26: the clock fit's free zero points as bridged station delays, on synthetic arrays
with known answers (the functions), and through the clock stage on corrected blocks made
here (what it publishes on /hipcal/clock/station_delays, and its revisions)."""
import numpy as np
import pytest

from hipcal_ros.blocks import (
    FLAG_DELAY_UNCALIBRATED,
    OrbitEvent,
    StationDelayCalibration,
    TimeCorrectionBlock,
    stamp_ns,
)
from hipcal_ros.estimators.base import config_from
from hipcal_ros.estimators.clock import BRIDGES_TOPIC, SOLUTION_TOPIC, ClockConfig, ClockStage
from hipcal_ros.estimators.clock_bridges import (
    bridge_zero_points,
    delay_zero_points,
    zero_point_values,
)
from hipcal_ros.estimators.clock_spline import fit_spline, knot_vector
from hipcal_ros.mission.constants import FORMAT_TICKS, OBT_TICK_HZ

NOISE_S = 2e-4
CURVATURE = 3e-10
DELAY_S = 0.030        # the uncalibrated stretch's delay error (a Goldstone jump's size)
FORMAT_S = FORMAT_TICKS / OBT_TICK_HZ


def smooth(x):
    return 0.01 + 1e-6 * x + 1e-3 * np.sin(2 * np.pi * x / 40000.0)


def passes(gap_s=0.0):
    """Formats of a reference pass, an uncalibrated pass ``gap_s`` after it and a reference
    pass after that: (obt_s, station, uncalibrated)."""
    x = np.arange(0.0, 24000.0, FORMAT_S)
    mid = (x >= 8000.0) & (x < 16000.0)
    keep = ~(((x >= 8000.0 - gap_s) & (x < 8000.0)) | ((x >= 16000.0) & (x < 16000.0 + gap_s)))
    x, mid = x[keep], mid[keep]
    return x, np.where(mid, "GDS", "ODW"), mid


def passes_to_orbit_end(rng, gap_s=600.0):
    """:func:`passes` and a reference pass on to 40 000 s, so that orbit 1 of
    :func:`orbit_events` (to 20 000 s) closes before the end, with the offsets the
    uncalibrated pass' delay error and the tag noise give: (obt_s, station, uncalibrated, y)."""
    x, station, unc = passes(gap_s)
    tail = np.arange(x[-1] + FORMAT_S, 40000.0, FORMAT_S)
    x = np.r_[x, tail]
    station = np.r_[station, np.full(tail.size, "ODW")]
    unc = np.r_[unc, np.zeros(tail.size, bool)]
    y = smooth(x) + np.where(unc, DELAY_S, 0.0) + rng.normal(0, NOISE_S, x.size)
    return x, station, unc, y


def orbit_events():
    """Apogees ending orbit 1 at 20 000 s and orbit 2 at 60 000 s."""
    return [OrbitEvent(stamp_utc_ns=stamp_ns(t), orbit=orbit, kind="apogee", utc_s=t,
                       obt_ticks=0, altitude_m=0.0)
            for orbit, t in ((1, T0 - 100.0), (2, T0 + 20000.0), (3, T0 + 60000.0))]


def fit_with_zero_points(x, y, uncalibrated, station):
    fc = np.round(x / FORMAT_S).astype(np.int64)
    zid, zsig = delay_zero_points(fc, station, uncalibrated, np.zeros(x.size), 0.1)
    knots = knot_vector(x[0], x[-1], np.zeros(0), 3600.0)
    used = np.ones(x.size, bool)
    return fit_spline(x, y, used, knots, CURVATURE, 3600.0, zid, zsig), zid, used


def test_the_zero_point_of_an_uncalibrated_stretch_is_its_delay_error_exactly_without_noise():
    x, station, unc = passes()
    y = smooth(x) + np.where(unc, DELAY_S, 0.0)
    fit, zid, used = fit_with_zero_points(x, y, unc, station)
    ids, value = zero_point_values(fit, x, y, zid)
    assert ids.tolist() == [0]
    # a cubic spline with 1 h knots follows this curve to ~1e-7 s: the level is the delay's
    assert value[0] == pytest.approx(DELAY_S, abs=2e-6)


@pytest.mark.parametrize("gap_s", [0.0, 1800.0])
def test_bridged_zero_points_are_within_their_formal_errors_over_draws(gap_s):
    """Over 150 noise draws the bridged delay's error over its formal error is Gaussian-like
    (68/95/99.7 % within 1/2/3 sigma), without and with an half-hour gap on each side."""
    rng = np.random.default_rng(26)
    x, station, unc = passes(gap_s)
    z = []
    sigmas = []
    for _ in range(150):
        y = smooth(x) + np.where(unc, DELAY_S, 0.0) + rng.normal(0, NOISE_S, x.size)
        fit, zid, used = fit_with_zero_points(x, y, unc, station)
        ids, value, cov = bridge_zero_points(fit, x, y, used, zid, [], 120.0)
        sigma = np.sqrt(cov[0, 0])
        z.append((value[0] - DELAY_S) / sigma)
        sigmas.append(sigma)
    z = np.abs(np.array(z))
    assert np.mean(z <= 1) > 0.58 and np.mean(z <= 2) > 0.9 and np.mean(z <= 3) > 0.98
    assert 0.8 < np.sqrt(np.mean(z ** 2)) < 1.25
    assert np.median(sigmas) < 1e-3          # a useful correction: well below the 21-52 ms jumps


def test_a_gap_widens_the_bridge_error():
    rng = np.random.default_rng(3)
    out = []
    for gap_s in (0.0, 3600.0):
        x, station, unc = passes(gap_s)
        y = smooth(x) + np.where(unc, DELAY_S, 0.0) + rng.normal(0, NOISE_S, x.size)
        fit, zid, used = fit_with_zero_points(x, y, unc, station)
        out.append(np.sqrt(bridge_zero_points(fit, x, y, used, zid, [], 120.0)[2][0, 0]))
    assert out[1] > 1.5 * out[0]


# -- through the stage ----------------------------------------------------------------------

T0 = 650_000_000.0      # UTC s (1990-08)
TT_MINUS_UTC = 57.184


def corrected_blocks(x, station, unc, y, correction, revision=0, per_block=64):
    """TimeCorrectionBlocks of the formats (offset y = TT_emit - OBT), as the timetag node
    publishes them: uncalibrated formats flagged, their applied correction ``correction``."""
    fc = np.round(x / FORMAT_S).astype(np.uint64) + 1000
    obt = np.round(x * OBT_TICK_HZ).astype(np.uint64)
    tt = x + y + T0 - 946_728_000.0 + TT_MINUS_UTC     # TT s since J2000, any consistent origin
    utc = T0 + x + y
    out = []
    for a in range(0, x.size, per_block):
        s = slice(a, a + per_block)
        out.append(TimeCorrectionBlock(
            stamp_utc_ns=stamp_ns(float(utc[s][-1])), format_counter=fc[s], obt_ticks=obt[s],
            utc_emit_s=utc[s], tt_s=tt[s], light_time_s=np.full(fc[s].size, 0.12),
            delay_correction_s=np.where(unc[s], correction, 0.0),
            lockin_seconds=np.zeros(fc[s].size, np.int8), station=station[s].astype(object),
            flags=np.where(unc[s], FLAG_DELAY_UNCALIBRATED, 0).astype(np.uint8),
            delay_sigma_s=np.zeros(fc[s].size), revision=revision))
    return out


def run_stage(blocks, extra=()):
    stage = ClockStage(config_from(ClockConfig, {}))
    out = []
    for b in blocks:
        out += stage.on_block("/hipcal/time/tagged", b)
    for b in extra:
        out += stage.on_block("/hipcal/time/tagged", b)
    out += stage.on_end()
    return out


def test_the_clock_stage_publishes_each_stretch_fitted_with_a_free_zero_point_as_a_bridge():
    """An uncalibrated Goldstone pass between reference passes, its stale applied correction
    0.004 s and the true one 0.004 + 0.030 s: one clock_bridge for the pass' formats, with
    the total correction (applied + zero point) within 3 sigma of the truth."""
    rng = np.random.default_rng(5)
    x, station, unc = passes(600.0)
    applied = 0.004
    y = smooth(x) + np.where(unc, DELAY_S, 0.0) + rng.normal(0, NOISE_S, x.size)
    out = run_stage(corrected_blocks(x, station, unc, y, applied))
    bridges = [b for t, b in out if t == BRIDGES_TOPIC]
    assert len([b for t, b in out if t == SOLUTION_TOPIC]) == 1
    assert len(bridges) == 1
    b = bridges[0]
    assert isinstance(b, StationDelayCalibration)
    assert (b.method, b.station, b.reference_station) == ("clock_bridge", "GDS", "ODW")
    utc_unc = (T0 + x + y)[unc]
    assert (b.valid_from_utc_s, b.valid_to_utc_s) == (utc_unc[0], utc_unc[-1])
    assert abs(b.relative_delay_s - (applied + DELAY_S)) <= 3 * b.sigma_s
    assert 0 < b.sigma_s < 1e-3
    assert b.n_samples == int(unc.sum()) and (b.orbit, b.revision) == (0, 0)


def test_no_bridge_for_calibrated_stretches_or_a_fit_that_nothing_calibrated_ties():
    rng = np.random.default_rng(6)
    x, station, unc = passes(600.0)
    y = smooth(x) + rng.normal(0, NOISE_S, x.size)
    calibrated = run_stage(corrected_blocks(x, station, np.zeros(x.size, bool), y, 0.0))
    assert not [b for t, b in calibrated if t == BRIDGES_TOPIC]
    only_goldstone = np.ones(x.size, bool)
    untied = run_stage(corrected_blocks(x, np.full(x.size, "GDS"), only_goldstone, y, 0.0))
    assert [t for t, _ in untied].count(SOLUTION_TOPIC) == 1
    assert not [b for t, b in untied if t == BRIDGES_TOPIC]


def test_a_revision_of_the_orbit_republishes_its_bridges_with_the_solutions_revision():
    """Orbits from apogee events; a revised block (the timetag's revision 1) changing the
    uncalibrated pass' data re-solves the orbit: its bridge goes out again with the
    ClockSolution's orbit and revision, the later one superseding the first."""
    x, station, unc, y = passes_to_orbit_end(np.random.default_rng(7))
    blocks = corrected_blocks(x, station, unc, y, 0.0)
    stage = ClockStage(config_from(ClockConfig, {}))
    out = []
    for e in orbit_events():
        out += stage.on_block("/hipcal/orbit/events", e)
    for b in blocks:
        out += stage.on_block("/hipcal/time/tagged", b)
    first = [b for t, b in out if t == BRIDGES_TOPIC]
    assert len(first) == 1 and first[0].orbit == 1 and first[0].revision == 0
    # the uncalibrated pass' applied correction revised by 1 ms (its data move by 1 ms)
    y2 = y - np.where(unc, 0.001, 0.0)
    revised = [b for b in corrected_blocks(x, station, unc, y2, 0.001, revision=1)
               if (b.flags & FLAG_DELAY_UNCALIBRATED).any()]
    later = []
    for b in revised:
        later += stage.on_block("/hipcal/time/tagged", b)
    later += stage.on_end()
    sols = [b for t, b in out + later if t == SOLUTION_TOPIC and b.orbit == 1]
    bridges = [b for t, b in later if t == BRIDGES_TOPIC]
    assert bridges and bridges[-1].revision == sols[-1].revision >= 1
    assert bridges[-1].orbit == 1
    # the same delay: applied 1 ms more, zero point 1 ms less
    assert bridges[-1].relative_delay_s == pytest.approx(first[0].relative_delay_s, abs=1e-7)


@pytest.mark.parametrize("gap_s, wander_per_s", [(1800.0, 1e-17), (3600.0, 1e-17)])
def test_bridged_errors_hold_the_clocks_wander_across_the_gaps(gap_s, wander_per_s):
    """The true clock wanders (an integrated random walk of its rate, issue 23 item 2's
    model) across the gaps between the reference passes and the bridged one: with the wander
    term the bridged delay's errors are honest; without it they were optimistic (seen on a
    10-day run: 53/73/93 % within 1/2/3 sigma)."""
    rng = np.random.default_rng(7)
    x, station, unc = passes(gap_s)
    full = np.arange(0.0, 24000.0, FORMAT_S)
    z = {True: [], False: []}
    for _ in range(60):
        rate = np.cumsum(rng.normal(0, np.sqrt(wander_per_s * FORMAT_S), full.size))
        wander = np.interp(x, full, np.cumsum(rate) * FORMAT_S)
        y = smooth(x) + wander + np.where(unc, DELAY_S, 0.0) + rng.normal(0, NOISE_S, x.size)
        fit, zid, used = fit_with_zero_points(x, y, unc, station)
        for with_term in (True, False):
            _, value, cov = bridge_zero_points(fit, x, y, used, zid, [], 120.0, tied=~unc,
                                               wander_per_s=wander_per_s if with_term else 0.0)
            z[with_term].append((value[0] - DELAY_S) / np.sqrt(cov[0, 0]))
    honest, bare = np.abs(z[True]), np.abs(z[False])
    assert np.mean(honest <= 1) > 0.55 and np.mean(honest <= 3) > 0.97
    assert 0.7 < np.sqrt(np.mean(honest ** 2)) < 1.3
    assert np.sqrt(np.mean(bare ** 2)) > 1.3 * np.sqrt(np.mean(honest ** 2))
