"""The OBT of orbit events (OrbitEvent.obt_ticks) on synthetic corrected times: the local
line, the offset inside the tags, across a gap, beyond them and across a counter reset, with
errors honest over a few hundred draws; and the timer's independence of how the corrected
stream and the events interleave (no DDS, no simulator)."""
import dataclasses

import numpy as np
import pytest

from hipcal_ros.blocks import OrbitEvent, TimeCorrectionBlock, stamp_ns
from hipcal_ros.estimators.orbit_events import (
    OBT_EXTRAPOLATED,
    OBT_IN_GAP,
    OBT_NO_TIME,
    OBT_UNCALIBRATED,
    EventTimer,
    local_line,
    offset_at,
)
from hipcal_ros.estimators.time_tagging import FLAG_DELAY_UNCALIBRATED, FLAG_REJECTED_OUTLIER
from hipcal_ros.mission.constants import FORMAT_TICKS, OBT_TICK_HZ
from hipcal_ros.mission.timescales import tt_s_from_utc_s

FORMAT_S = FORMAT_TICKS / OBT_TICK_HZ   # 10.67 s
NOISE_S = 2e-4                           # the tags' noise (scenario default)
WINDOW_S, MAX_GAP_S, CURVATURE = 300.0, 60.0, 3e-10
T0_UTC = 631_152_000.0 + 86400.0 * 40    # 1990-02-10


def offset_true(t, rate=1.0e-6, bend=1.5e-10):
    """OBT - TT of a clock with a drift and a bend (half the stated curvature), less its
    value at t = 0."""
    return rate * t + 0.5 * bend * t**2


def formats(t_lo, t_hi, rng, bend=1.5e-10):
    tt = np.arange(t_lo, t_hi, FORMAT_S) + rng.uniform(0, FORMAT_S)
    return tt, offset_true(tt, bend=bend) + rng.normal(0, NOISE_S, tt.size)


def test_local_line_recovers_a_line_and_leaves_out_a_whole_second():
    t = np.arange(0.0, 300.0, FORMAT_S)
    y = 0.25 + 2e-6 * (t - 100.0)
    y[7] += 1.0                                         # a lock-in the time tagging missed
    line = local_line(t, y, 100.0)
    assert line.n == t.size - 1
    assert line.value_s == pytest.approx(0.25, abs=1e-12)
    assert line.slope == pytest.approx(2e-6, abs=1e-12)
    assert line.at(250.0)[0] == pytest.approx(0.25 + 2e-6 * 150.0, abs=1e-12)
    assert local_line(t[:3], y[:3], 0.0) is None        # too few for a line and its scatter


def test_inside_the_tags_the_offset_is_good_to_the_noise_over_the_formats_and_honest():
    rng = np.random.default_rng(1)
    z, err = [], []
    for _ in range(300):
        tt, y = formats(-2000.0, 2000.0, rng)
        t = rng.uniform(-500.0, 500.0)
        value, sigma, bits, used = offset_at(t, tt, y, np.zeros(tt.size, int),
                                             np.zeros(tt.size), WINDOW_S, MAX_GAP_S, CURVATURE)
        assert bits == 0 and used.sum() >= 50
        err.append(value - offset_true(t))
        z.append(err[-1] / sigma)
    err, z = np.array(err), np.array(z)
    # ~56 formats in the window: 0.2 ms / sqrt(56) = 27 us (one format alone: 200 us)
    assert np.sqrt(np.mean(err**2)) < 40e-6
    assert np.mean(np.abs(z) <= 3) >= 0.98
    assert 0.8 < np.sqrt(np.mean(z**2)) < 1.25


@pytest.mark.parametrize("gap_s", [600.0, 7200.0])
def test_in_a_gap_the_two_sides_are_joined_and_the_bend_is_in_the_error(gap_s):
    rng = np.random.default_rng(2)
    z, joined = [], []
    for _ in range(200):
        tt, y = formats(-gap_s / 2 - 3000.0, gap_s / 2 + 3000.0, rng)
        keep = np.abs(tt) > gap_s / 2
        tt, y = tt[keep], y[keep]
        t = rng.uniform(-gap_s / 2, gap_s / 2)
        value, sigma, bits, used = offset_at(t, tt, y, np.zeros(tt.size, int),
                                             np.zeros(tt.size), WINDOW_S, MAX_GAP_S, CURVATURE)
        # near one side, that side alone extended may have the smaller error
        assert bits in (OBT_IN_GAP, OBT_EXTRAPOLATED)
        joined.append(bits == OBT_IN_GAP)
        assert used.sum() >= 20 and np.all(np.abs(tt[used]) < gap_s / 2 + WINDOW_S + FORMAT_S)
        z.append((value - offset_true(t)) / sigma)
    z = np.abs(np.array(z))
    assert np.mean(z <= 3) >= 0.98 and any(joined)
    if gap_s > 3600:   # the bend dominates: a straight line between the sides is off by it
        tt, y = formats(-gap_s / 2 - 3000.0, gap_s / 2 + 3000.0, rng)
        keep = np.abs(tt) > gap_s / 2
        value, sigma, bits, _ = offset_at(0.0, tt[keep], y[keep], np.zeros(keep.sum(), int),
                                       np.zeros(keep.sum()), WINDOW_S, MAX_GAP_S, CURVATURE)
        assert bits == OBT_IN_GAP      # in the middle, joining beats either side alone
        bend_error = 0.5 * 1.5e-10 * (gap_s / 2) ** 2   # the chord above a convex curve
        assert value - offset_true(0.0) == pytest.approx(bend_error, abs=1e-4)
        assert sigma == pytest.approx(0.5 * CURVATURE * (gap_s / 2) ** 2, rel=0.05)


def test_beyond_the_tags_the_nearer_side_is_extended_with_a_growing_error():
    rng = np.random.default_rng(3)
    sigmas = []
    for d in (0.0, 600.0, 3600.0):
        tt, y = formats(-3000.0, 0.0, rng)
        value, sigma, bits, _ = offset_at(tt[-1] + d, tt, y, np.zeros(tt.size, int),
                                          np.zeros(tt.size), WINDOW_S, MAX_GAP_S, CURVATURE)
        assert bits == OBT_EXTRAPOLATED
        assert abs(value - offset_true(tt[-1] + d)) < 3 * sigma
        sigmas.append(sigma)
    assert sigmas[0] < sigmas[1] < sigmas[2]


def test_across_a_counter_reset_only_the_nearer_side_counts():
    rng = np.random.default_rng(4)
    tt, y = formats(-3000.0, 3000.0, rng)
    keep = np.abs(tt) > 100.0
    tt, y = tt[keep], y[keep]
    segment = (tt > 0).astype(int)
    y = np.where(segment == 1, y - 4000.0, y)       # the counter restarted in the gap
    value, sigma, bits, used = offset_at(60.0, tt, y, segment, np.zeros(tt.size), WINDOW_S,
                                         MAX_GAP_S, CURVATURE)
    assert bits == OBT_EXTRAPOLATED and np.all(segment[used] == 1)
    assert abs(value - (offset_true(60.0) - 4000.0)) < 3 * sigma < 1e-3


def test_a_side_of_uncertain_delay_is_left_out_where_the_other_is_calibrated():
    rng = np.random.default_rng(7)
    tt, y = formats(-3000.0, 3000.0, rng)
    keep = np.abs(tt) > 900.0                        # a 30-min gap between two passes
    tt, y = tt[keep], y[keep]
    after = tt > 0
    y = np.where(after, y - 0.027, y)                # a delay 27 ms wrong, not calibrated yet
    delay_sigma = np.where(after, 0.03, 2e-5)
    value, sigma, bits, used = offset_at(0.0, tt, y, np.zeros(tt.size, int), delay_sigma,
                                         WINDOW_S, MAX_GAP_S, CURVATURE)
    assert bits == OBT_EXTRAPOLATED and not used[after].any()
    assert abs(value - offset_true(0.0)) < 3 * sigma < 1.5e-3
    # both sides calibrated: joined across the gap, better than either side alone
    value2, sigma2, bits2, used2 = offset_at(0.0, tt, np.where(after, y + 0.027, y),
                                             np.zeros(tt.size, int), np.full(tt.size, 2e-5),
                                             WINDOW_S, MAX_GAP_S, CURVATURE)
    assert bits2 == OBT_IN_GAP and used2[after].any() and sigma2 < sigma
    assert abs(value2 - offset_true(0.0)) < 3 * sigma2


def test_without_formats_there_is_no_time():
    value, sigma, bits, used = offset_at(0.0, np.zeros(0), np.zeros(0), np.zeros(0, int),
                                         np.zeros(0), WINDOW_S, MAX_GAP_S, CURVATURE)
    assert bits == OBT_NO_TIME and not used.size


# -- the timer: corrected blocks as the time tagging publishes them ------------------------

TT0 = float(tt_s_from_utc_s(T0_UTC))
OBT0_S = 4.34e6      # OBT at T0_UTC, s


def true_ticks(utc_s):
    """The true OBT at UTC instants, ticks (float)."""
    d = np.asarray(tt_s_from_utc_s(utc_s)) - TT0
    return (OBT0_S + d + offset_true(d)) * OBT_TICK_HZ


def corrected_blocks(rng, n_blocks=40, per_block=30, gap_after=None, uncalibrated=()):
    """Blocks of consecutive formats from T0_UTC on (tags every FORMAT_S), the true OBT of
    true_ticks and emission times off by the tags' noise; ``gap_after``: (block index,
    seconds) of a gap; block indices listed in ``uncalibrated`` carry flag bit 2 and a
    station delay 5 ms wrong."""
    blocks, fc0, t = [], 1000, T0_UTC
    for k in range(n_blocks):
        utc_true = t + FORMAT_S * np.arange(per_block)
        obt = np.round(true_ticks(utc_true)).astype(np.uint64)
        error = rng.normal(0, NOISE_S, per_block) + (5e-3 if k in uncalibrated else 0.0)
        utc = utc_true + error
        tt = tt_s_from_utc_s(utc)
        flags = np.full(per_block, FLAG_DELAY_UNCALIBRATED if k in uncalibrated else 0,
                        np.uint8)
        flags[3] |= FLAG_REJECTED_OUTLIER          # one outlier a block, left out
        tt[3] += 0.5
        blocks.append(block(fc0 + np.arange(per_block), obt, utc, tt, flags))
        fc0 += per_block
        t = utc_true[-1] + FORMAT_S
        if gap_after is not None and k == gap_after[0]:
            t += gap_after[1]
    return blocks


def block(fc, obt, utc, tt, flags, revision=0):
    n = fc.size
    return TimeCorrectionBlock(stamp_utc_ns=stamp_ns(float(utc[-1])), format_counter=fc,
                               obt_ticks=obt, utc_emit_s=utc, tt_s=tt,
                               light_time_s=np.full(n, 0.05), delay_correction_s=np.zeros(n),
                               lockin_seconds=np.zeros(n, np.int8),
                               station=np.array(["KRU"] * n), flags=flags,
                               delay_sigma_s=np.full(n, 2e-5), revision=revision)


def event(utc_s, kind="perigee"):
    return OrbitEvent(stamp_utc_ns=stamp_ns(utc_s), orbit=7, kind=kind, utc_s=utc_s,
                      obt_ticks=0, altitude_m=5e5)


def timer(reach_s=43200.0):
    return EventTimer(WINDOW_S, reach_s, MAX_GAP_S, CURVATURE, 0.03)


def run(order, blocks, events, earliest):
    """Feed ``order`` ('b' block, 'e' event) to a timer; every event timed, in order."""
    t = timer()
    out, bi, ei = [], iter(blocks), iter(events)
    for what in order:
        if what == "b":
            t.add(next(bi))
        else:
            t.pending.append(next(ei))
        out += t.ready(earliest)
    t.ended = True
    return out + t.ready(np.inf)


def test_events_are_timed_alike_however_the_two_streams_interleave_and_revisions_come():
    rng = np.random.default_rng(5)
    blocks = corrected_blocks(rng, gap_after=(20, 5000.0), uncalibrated={29, 30, 31})
    # a revision of the block around the first event, arriving late: it must not move it
    early = blocks[10]
    revised = block(early.format_counter, early.obt_ticks + np.uint64(2304), early.utc_emit_s,
                    early.tt_s, early.flags, revision=1)
    stream = blocks[:25] + [revised] + blocks[25:]
    times = [float(blocks[10].utc_emit_s[12]), float(blocks[20].utc_emit_s[-1]) + 2000.0,
             float(blocks[30].utc_emit_s[15])]
    events = [event(t) for t in times]
    nb = len(stream)
    orders = ["e" * 3 + "b" * nb, "b" * nb + "e" * 3,
              "b" * 5 + "e" + "b" * 20 + "e" + "b" * 10 + "e" + "b" * (nb - 35)]
    results = [run(o, stream, events, earliest=-np.inf) for o in orders]
    assert results[0] == results[1] == results[2]
    inside, in_gap, uncal = results[0]
    assert inside.obt_quality == 0
    assert abs(inside.obt_ticks - true_ticks(inside.utc_s)) / OBT_TICK_HZ < 3 * inside.obt_sigma_s
    assert inside.obt_sigma_s < 1e-4
    assert in_gap.obt_quality == OBT_IN_GAP
    assert abs(in_gap.obt_ticks - true_ticks(in_gap.utc_s)) / OBT_TICK_HZ < 3 * in_gap.obt_sigma_s
    assert uncal.obt_quality == OBT_UNCALIBRATED
    assert uncal.obt_sigma_s > 0.02       # the uncalibrated delay's assumed error
    # the same revision before the event was timed is used
    first = run("b" * 12 + "e" + "b" * 14, [*blocks[:11], revised, *blocks[11:25]],
                events[:1], -np.inf)[0]
    assert first.obt_quality == 0
    # (10 ms on the formats of that block, about half of those in the window)
    assert 500 < first.obt_ticks - inside.obt_ticks < 2304


def test_an_event_waits_for_the_formats_after_it_and_old_blocks_are_dropped():
    rng = np.random.default_rng(6)
    blocks = corrected_blocks(rng)
    t = timer(reach_s=1200.0)
    when = float(blocks[10].utc_emit_s[-1])
    t.pending.append(event(when))
    k, got = -1, []
    while not got:
        k += 1
        t.add(blocks[k])
        got = t.ready(when)
    # timed once the stream is a window past the first format after it: ~300 s, one block
    assert float(blocks[k].utc_emit_s.max()) >= when + WINDOW_S
    assert float(blocks[k - 1].utc_emit_s.max()) < when + WINDOW_S
    assert got[0].obt_quality == 0
    for b in blocks[k + 1:]:
        t.add(b)
    t.ready(float(blocks[-1].utc_emit_s[-1]))   # nothing to come before the last format
    # only what an event after the last format could reach: 1200 + 300 s, 5 or 6 blocks
    assert 5 <= len(t.blocks) <= 6
    kept_from = min(b.first_utc_s for b in t.blocks)
    assert kept_from >= float(blocks[-1].utc_emit_s[-1]) - 1200.0 - WINDOW_S - 30 * FORMAT_S


def test_an_event_with_no_corrected_time_is_published_at_the_end_with_none():
    t = timer()
    t.pending.append(event(T0_UTC))
    assert t.ready(np.inf) == []
    t.ended = True
    (e,) = t.ready(np.inf)
    assert e.obt_ticks == 0 and e.obt_quality == OBT_NO_TIME
    assert dataclasses.replace(e, obt_quality=0) == event(T0_UTC)
