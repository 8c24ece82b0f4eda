"""The simulator does not leak its truth into the raw telemetry (issue 9, "Leaks to close"):
raw stamps are ground receipt times to the millisecond, operations reports say only what the
ground knew, and nothing in a raw field or stamp pins UTC - OBT better than the ground could."""
import glob

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from hipcal_ros.mission.constants import FORMAT_TICKS, FRAME_TICKS, OBT_TICK_HZ
from hipcal_ros.sim.run import MissionStream, simulate

DAYS = 1.0
SEED = 21
OVERRIDES = {"ground": {"lockin_events": [{"station": "KRU", "pass": 0, "seconds": -1}]},
             "clock": {"heater_anomalies": [{"day_offset": 0.4037, "size_s": 0.0061}]}}
RAW = ["/hipparcos/att/reconstructed", "/hipparcos/tm/gyro", "/hipparcos/tm/thrusters",
       "/hipparcos/tm/time_tags"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("leaks") / "run"
    simulate(out, DAYS, SEED, overrides=OVERRIDES, progress=False)
    with AnyReader([out / "raw"]) as reader:
        msgs = {}
        for conn, log_time, raw in reader.messages():
            msgs.setdefault(conn.topic, []).append((log_time, reader.deserialize(raw, conn.msgtype)))
    files = sorted(glob.glob(str(out / "truth" / "series" / "*.npz")))
    data = [np.load(f) for f in files]
    truth = {n: np.concatenate([d[n] for d in data]) for n in data[0].files}
    return out, msgs, truth


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def first_ticks(topic, msg):
    return int(msg.obt_ticks[0])


def format_start_ticks(msg):
    """OBT at the start of the format holding the block's first sample: what its stamp tags."""
    return int(msg.obt_ticks[0]) // FORMAT_TICKS * FORMAT_TICKS


def test_stamps_are_whole_milliseconds_and_equal_the_log_time(run):
    _, msgs, _ = run
    for topic, items in msgs.items():
        for log_time, m in items:
            assert stamp_ns(m) == log_time, topic
            assert log_time % 1_000_000 == 0, topic


def test_telemetry_stamp_is_the_ground_tag_of_the_format_holding_the_first_sample(run):
    _, msgs, _ = run
    tag = {}
    for _, m in msgs["/hipparcos/tm/time_tags"]:
        tag.update(zip(m.format_counter.tolist(), m.gst_utc_s.tolist()))
    n = 0
    for topic in RAW:
        for log_time, m in msgs[topic]:
            fmt = first_ticks(topic, m) // FORMAT_TICKS
            assert log_time == round(tag[fmt] * 1000) * 1_000_000, topic
            n += 1
    assert n > 500


def test_stamps_do_not_give_utc_minus_obt_better_than_a_millisecond(run):
    """Per orbit, the best smooth fit of (stamp - OBT) against OBT misses the true UTC - OBT by
    the light time and delays (tens of ms, varying over the orbit) — the ground's problem."""
    _, msgs, truth = run
    obt_s, stamp_s = [], []
    for topic in RAW:
        for log_time, m in msgs[topic]:
            obt_s.append(format_start_ticks(m) / OBT_TICK_HZ)
            stamp_s.append(log_time * 1e-9)
    obt_s, stamp_s = np.array(obt_s), np.array(stamp_s)
    order = np.argsort(obt_s)
    obt_s, stamp_s = obt_s[order], stamp_s[order]
    # truth UTC - OBT at those OBTs, from the 10 s truth grid
    grid_obt = truth["clock_utc_s"] - truth["clock_utc_minus_obt_s"]
    true_offset = np.interp(obt_s, grid_obt, truth["clock_utc_minus_obt_s"])
    err = stamp_s - obt_s - true_offset
    lockin = np.abs(err) > 0.5                        # formats tagged with a lock-in error
    assert np.median(err[~lockin]) > 0.01             # stamps are late by light time + delay
    # the truth's first sample times: stamps are not them
    mid_ticks = truth["frame_obt_ticks"] + FRAME_TICKS // 2
    att = msgs["/hipparcos/att/reconstructed"]
    true_first = np.interp([int(m.obt_ticks[0]) for _, m in att], mid_ticks, truth["mid_utc_s"])
    # (the first sample is mid-frame, 1.07 s after the format start the stamp tags)
    late = np.array([lt * 1e-9 for lt, _ in att]) - true_first
    assert np.abs(late + 16 / 15).min() > 0.005 and np.std(late) > 1e-3
    # best case for a leak: a cubic in OBT fitted over half a day to stamp - OBT - truth.
    # Used as if they were UTC, the stamps are off by ~0.1 s (light time, delays); even the
    # smooth part of that removed, what is left is no finer than the millisecond rounding
    # (1/sqrt(12) ms) plus the tag noise: the stamps hold no more than the ground's tags.
    span = obt_s - obt_s[0]
    for lo in (0.0, 0.5 * DAYS * 86400):
        sel = (span >= lo) & (span < lo + 0.5 * DAYS * 86400) & ~lockin
        x = (span[sel] - span[sel].mean()) / 1e4
        fit = np.polyval(np.polyfit(x, err[sel], 3), x)
        print(f"stamp - OBT - truth: mean {np.mean(err[sel]) * 1e3:.1f} ms, "
              f"rms about a cubic {np.std(err[sel] - fit) * 1e3:.2f} ms")
        assert abs(np.mean(err[sel])) > 1e-2 and np.std(err[sel] - fit) > 0.3e-3


def test_operations_reports_say_kind_and_minute_only(run):
    out, msgs, _ = run
    events = [m for _, m in msgs["/hipparcos/ops/events"]]
    heater = [e for e in events if e.kind == "heater_anomaly"]
    assert len(heater) == 1
    e = heater[0]
    assert e.utc_s % 60 == 0 and not any(ch.isdigit() for ch in e.detail)
    true = [r for r in (out / "truth" / "events.csv").read_text().splitlines()
            if r.startswith("heater_anomaly")]
    t_true = float(true[0].split(",")[1])
    assert 0 < abs(t_true - e.utc_s) <= 30.0          # reported to the minute, not the instant
    for e in events:
        if e.kind == "gyro_destorage":
            assert e.utc_s % 86400 == 0


def test_stream_is_in_stamp_order_for_replay(tmp_path):
    """Replay (playback.SimSource) takes the stream's order and stops at the first stamp past
    its end: the stamps must not go back, even across chunks and lock-in errors."""
    stream = MissionStream(tmp_path / "truth", 0.6, 4, overrides={
        "ground": {"lockin_events": [{"station": s, "pass": 0, "seconds": 2}
                                     for s in ("ODW", "PER", "KRU", "GDS")]},
        "chunk_s": 3600.0, "truth_series": False})
    stamps = [s for _, s, _ in stream]
    assert len(stamps) > 100 and all(b >= a for a, b in zip(stamps, stamps[1:]))


def test_reported_delays_and_other_reports_hold_no_truth(run):
    """The reported receiver delay is the station's constant claim, not the true correction;
    every operations report is at a whole minute (a de-storage at its day)."""
    out, msgs, _ = run
    per_station = {}
    for _, m in msgs["/hipparcos/tm/time_tags"]:
        for code, delay in zip(m.station, m.reported_delay_s):
            per_station.setdefault(code, set()).add(float(delay))
    assert per_station and all(len(v) == 1 for v in per_station.values())
    for _, e in msgs["/hipparcos/ops/events"]:
        assert e.utc_s % 60 == 0, e.kind
