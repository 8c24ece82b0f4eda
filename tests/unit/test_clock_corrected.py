"""Issue 23 item 1: the clock stage re-publishes the tagged stream on /hipcal/time/corrected
with its bridged station delays applied (flag bit 3), on synthetic corrected blocks: a
stale-delay stretch between reference passes is bridged in the corrected stream, a revised
bridge gives the block's next revision, and nothing that does not change is published again."""
import numpy as np
import pytest

from hipcal_ros.blocks import (
    FLAG_DELAY_BRIDGED,
    FLAG_DELAY_UNCALIBRATED,
    TimeCorrectionBlock,
)
from hipcal_ros.corrected_times import (
    apply_bridges,
    delay_sources,
    latest_bridges,
    latest_formats,
)
from hipcal_ros.estimators.base import config_from
from hipcal_ros.estimators.clock import (
    BRIDGES_TOPIC,
    CORRECTED_TOPIC,
    SOLUTION_TOPIC,
    TAGGED_TOPIC,
    ClockConfig,
    ClockStage,
)
from tests.unit.test_clock_bridges import (
    DELAY_S,
    T0,
    corrected_blocks,
    orbit_events,
    passes_to_orbit_end,
)

APPLIED_S = 0.004     # the stale correction the time tagging applied to the Goldstone pass


@pytest.fixture
def run():
    """Orbit 1 (to T0 + 20 000 s): reference, stale-delay Goldstone, reference passes; then
    reference formats on to 40 000 s so that orbit 1 closes before the end."""
    # the stale correction: the data carry the true delay minus the one applied
    x, station, unc, y = passes_to_orbit_end(np.random.default_rng(23))
    tagged = corrected_blocks(x, station, unc, y, APPLIED_S)
    stage = ClockStage(config_from(ClockConfig, {}))
    out = []
    for e in orbit_events():
        out += stage.on_block("/hipcal/orbit/events", e)
    for b in tagged:
        out += stage.on_block(TAGGED_TOPIC, b)
    return {"stage": stage, "out": out, "tagged": tagged, "x": x, "y": y, "unc": unc,
            "station": station}


def test_a_stale_delay_stretch_is_bridged_in_the_corrected_stream(run):
    out, tagged = run["out"], run["tagged"]
    (bridge,) = [b for t, b in out if t == BRIDGES_TOPIC]
    corrected = [b for t, b in out if t == CORRECTED_TOPIC]
    # each block of orbit 1 once, after its orbit's solution and bridge
    first_solution = next(i for i, (t, _) in enumerate(out) if t == SOLUTION_TOPIC)
    first_corrected = next(i for i, (t, _) in enumerate(out) if t == CORRECTED_TOPIC)
    assert first_corrected > first_solution
    in_orbit_1 = [b for b in tagged if b.utc_emit_s.max() < T0 + 20000.0]
    assert [c.format_counter.tolist() for c in corrected] == \
        [b.format_counter.tolist() for b in in_orbit_1]
    assert all(c.revision == 0 for c in corrected)
    # the stamp is data time: the clock's watermark when orbit 1 closed
    assert all(c.stamp_utc_ns == out[first_solution][1].stamp_utc_ns for c in corrected)
    got = latest_formats(corrected)
    was = latest_formats(in_orbit_1)
    unc = (was["flags"] & FLAG_DELAY_UNCALIBRATED) != 0
    assert unc.sum() == bridge.n_samples > 0
    bridged = (got["flags"] & FLAG_DELAY_BRIDGED) != 0
    # every stale format bridged: bit 2 gone, bit 3 set, the bridge's delay and error
    assert bridged.tolist() == unc.tolist()
    assert not (got["flags"] & FLAG_DELAY_UNCALIBRATED).any()
    assert (got["delay_correction_s"][bridged] == bridge.relative_delay_s).all()
    assert (got["delay_sigma_s"][bridged] == bridge.sigma_s).all()
    shift = bridge.relative_delay_s - APPLIED_S
    assert got["utc_emit_s"][bridged] == pytest.approx(was["utc_emit_s"][unc] - shift,
                                                       abs=1e-9)
    # which puts the stretch's emission UTC at the truth's within 3 sigma (the true delay is
    # APPLIED_S + DELAY_S)
    assert abs(bridge.relative_delay_s - (APPLIED_S + DELAY_S)) <= 3 * bridge.sigma_s
    tt = np.concatenate([c.tt_s for c in corrected])
    tt_was = np.concatenate([b.tt_s for b in in_orbit_1])
    assert tt[bridged] == pytest.approx(tt_was[unc] - shift, abs=1e-9)
    # the others untouched, bit for bit
    for name in ("utc_emit_s", "delay_correction_s", "delay_sigma_s", "flags"):
        assert np.array_equal(got[name][~bridged], was[name][~unc])
    # the one rule: export-times' delay sources of the corrected stream alone are those of
    # the tagged stream with the bridges applied
    new = delay_sources(got, [])
    old = delay_sources(was, latest_bridges([bridge]))
    for name in ("delay_source", "delay_correction_s", "delay_sigma_s", "utc_emit_s"):
        assert np.array_equal(new[name], old[name], equal_nan=name != "delay_source"), name
    assert (new["delay_source"][bridged] == "clock_bridge").all()


def test_a_revised_bridge_republishes_the_blocks_it_reaches_and_nothing_else(run):
    stage, out, tagged = run["stage"], run["out"], run["tagged"]
    first = {c.format_counter[0]: c for t, c in out if t == CORRECTED_TOPIC}
    (bridge,) = [b for t, b in out if t == BRIDGES_TOPIC]
    # the same tagged blocks again: nothing changes, nothing is published
    again = []
    for b in [b for b in tagged if b.utc_emit_s.max() < T0 + 20000.0]:
        again += stage.on_block(TAGGED_TOPIC, b)
    assert not [b for t, b in again if t == CORRECTED_TOPIC]
    # the Goldstone pass' data move by 2 ms (a revision of the time tagging, still stale):
    # the re-solve bridges it anew, and each of its blocks goes out once more
    revised = [TimeCorrectionBlock(**{**b.__dict__, "utc_emit_s": b.utc_emit_s - np.where(
        (b.flags & FLAG_DELAY_UNCALIBRATED) != 0, 0.002, 0.0), "tt_s": b.tt_s - np.where(
        (b.flags & FLAG_DELAY_UNCALIBRATED) != 0, 0.002, 0.0), "revision": 1})
        for b in tagged if (b.flags & FLAG_DELAY_UNCALIBRATED).any()]
    later = []
    for b in revised:
        later += stage.on_block(TAGGED_TOPIC, b)
    later += stage.on_end()
    bridges = [b for t, b in later if t == BRIDGES_TOPIC]
    assert bridges and bridges[-1].revision >= 1 and bridges[-1].orbit == 1
    assert bridges[-1].relative_delay_s != bridge.relative_delay_s
    redone = [c for t, c in later if t == CORRECTED_TOPIC and c.format_counter[0] in first]
    touched = {int(b.format_counter[0]) for b in revised}
    assert {int(c.format_counter[0]) for c in redone} == touched
    latest = {}
    for c in redone:
        before = latest.get(c.format_counter[0], first[c.format_counter[0]])
        assert c.revision == before.revision + 1
        latest[c.format_counter[0]] = c
    # the latest carry the latest bridge
    for c in latest.values():
        k = (c.flags & FLAG_DELAY_BRIDGED) != 0
        assert k.any() and (c.delay_correction_s[k] == bridges[-1].relative_delay_s).all()
        assert (c.delay_sigma_s[k] == bridges[-1].sigma_s).all()
    # and the blocks of the rest of the data come once, at the end, as they stand
    rest = [c for t, c in later if t == CORRECTED_TOPIC and c.format_counter[0] not in first]
    assert rest and all(c.revision == 0 for c in rest)
    n_blocks = len(tagged)
    assert len({int(c.format_counter[0]) for c in rest} | set(first)) == n_blocks


def test_without_a_bridge_a_block_is_the_tagged_one_and_bit_2_stays():
    b = TimeCorrectionBlock(
        stamp_utc_ns=1, format_counter=np.arange(3, dtype=np.uint64),
        obt_ticks=np.arange(3, dtype=np.uint64), utc_emit_s=T0 + np.arange(3.0),
        tt_s=np.arange(3.0), light_time_s=np.zeros(3), delay_correction_s=np.zeros(3),
        lockin_seconds=np.zeros(3, np.int8), station=np.array(["GDS"] * 3, object),
        flags=np.full(3, FLAG_DELAY_UNCALIBRATED, np.uint8), delay_sigma_s=np.zeros(3))
    assert apply_bridges(b, []) is b
