"""Memory of a bag writer that stays open for a long run (issue 24 item 4: `hipcal solve` of
120 days within 10 % of the peak RSS of 30): what it keeps per chunk written is bounded."""
from __future__ import annotations

import tracemalloc

from hipcal_ros.bag import BagReader, BagWriter, cdr
from hipcal_ros.bag import writer as writer_module

GYRO = "hipcal_msgs/msg/GyroCalibration"
TOPICS = ("/hipcal/gyro/calibration", "/hipcal/gyro/calibration_b")
DAY_NS = 86_400 * 10**9


def write_chunks(path, n: int, on_chunk=None) -> None:
    """``n`` chunks of one or two messages (two topics: chunk indexes of one and of two
    channels), each chunk closed by ``flush`` as a full 64 kB chunk of `hipcal solve` is."""
    w = BagWriter(path, chunk_size=64 << 10)
    for topic in TOPICS:
        w.add_topic(topic, GYRO, [])
    for k in range(n):
        stamp = 10 * DAY_NS + k * 10**9
        data = cdr.encode(GYRO, stamp_ns=stamp, orbit=1300 + k // 3, gyro_id=1 + k % 5)
        w.write(TOPICS[0], data, stamp)
        if k % 2:
            w.write(TOPICS[1], data, stamp)
        w.flush()
        if on_chunk is not None:
            on_chunk(k)
    w.close()


def test_an_open_writer_keeps_under_200_bytes_per_chunk_written(tmp_path):
    """The mcap library keeps one ChunkIndex object per chunk until the file is finished
    (with its offsets dict ~0.5 kB here, ~0.9 kB for the chunks of `hipcal solve`, ~50 a day
    of data: 5 MB of a 120-day solve); the writer keeps their records' bytes instead (~80
    bytes each). Failed before: 531 bytes kept per chunk."""
    held: dict[int, int] = {}

    def note(k: int) -> None:
        if k in (199, 1199):
            held[k] = tracemalloc.get_traced_memory()[0]

    tracemalloc.start()
    try:
        write_chunks(tmp_path / "bag", 1200, note)
    finally:
        tracemalloc.stop()
    per_chunk = (held[1199] - held[199]) / 1000
    assert per_chunk < 200, f"{per_chunk:.0f} bytes kept per chunk written"


def test_the_packed_chunk_indexes_write_the_same_file(tmp_path, monkeypatch):
    """The same messages give the same file, byte for byte, with the library's own list of
    ChunkIndex objects; and the summary's chunk indexes read back, one per chunk."""
    write_chunks(tmp_path / "packed" / "bag", 40)
    monkeypatch.setattr(writer_module, "_pack_chunk_indexes", lambda w: None)
    write_chunks(tmp_path / "plain" / "bag", 40)
    packed = (tmp_path / "packed" / "bag" / "bag_0.mcap").read_bytes()
    plain = (tmp_path / "plain" / "bag" / "bag_0.mcap").read_bytes()
    assert packed == plain
    reader = BagReader(tmp_path / "packed" / "bag")
    summary = next(iter(reader._summaries.values()))
    assert len(summary.chunk_indexes) == 40
    assert len(list(reader.messages())) == 60


def test_buffered_samples_grow_by_half_what_they_hold():
    """Rows piling up (a stage waiting days for an input): the buffers are at most 1.5x the
    rows held, not 2x; the rows are those appended. Failed before (2.0x)."""
    import numpy as np

    from hipcal_ros.calibrations.gyro.stage import AppendSamples
    rows = AppendSamples({"obt": np.int64, "rate": float}, "obt", "obt")
    worst = 0.0
    for k in range(400):
        obt = np.arange(k * 512, (k + 1) * 512)
        rows.merge({"obt": obt, "rate": obt * 0.5}, 0)
        worst = max(worst, rows._buf["obt"].size / rows.size)
    assert worst <= 1.51 and rows.size == 400 * 512
    np.testing.assert_array_equal(rows["rate"], np.arange(400 * 512) * 0.5)


def write_bag(path, first_ns: int, n: int, step_ns: int, topic: str = TOPICS[0]) -> None:
    """A bag of ``n`` gyro calibrations from ``first_ns``, ``step_ns`` apart (one chunk of
    ~50 kB for n = 400)."""
    w = BagWriter(path, chunk_size=64 << 10)
    w.add_topic(topic, GYRO, [])
    for k in range(n):
        stamp = first_ns + k * step_ns
        w.write(topic, cdr.encode(GYRO, stamp_ns=stamp, orbit=1300 + k, gyro_id=1 + k % 5),
                stamp)
    w.close()


def held_at_first_item(bags) -> int:
    """Bytes an archive of ``bags`` holds once it has given its first message (beyond what
    it holds when opened)."""
    from hipcal_ros.archive import ArchiveSource
    from hipcal_ros.playback import Selection
    source = ArchiveSource(bags, Selection(list(TOPICS)))
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        items = source.items()
        next(items)
        return tracemalloc.get_traced_memory()[0] - before
    finally:
        tracemalloc.stop()


def test_an_archive_reads_a_bag_only_once_its_time_comes(tmp_path):
    """A mission archive of many bags (`hipcal solve` of 900 days: 90 bags of 10 days): its
    first message does not read every bag's first chunk. heapq.merge started every bag's
    stream at once, each holding its first chunk's messages until the solve reached it
    (~1.1 MB a raw bag, 114 MB for 90). Failed before: 24 bags held ~24x what one does."""
    bags = []
    for d in range(24):
        bags.append(tmp_path / f"day{d}")
        write_bag(bags[-1], 10 * DAY_NS + d * DAY_NS, 400, 200 * 10**9)
    one = held_at_first_item(bags[:1])
    many = held_at_first_item(bags)
    assert one > 20_000, f"one bag's first chunk held {one} bytes: nothing measured"
    assert many < 3 * one, f"24 bags held {many} bytes at the first message, one {one}"


def test_the_archive_merges_as_heapq_merge_ties_and_overlaps_included(tmp_path):
    """Bags that overlap in time, share stamps, and are given out of time order read in the
    order heapq.merge gives their streams: by stamp, on equal stamps the earlier bag first."""
    import heapq

    from hipcal_ros.archive import ArchiveSource
    from hipcal_ros.playback import Selection
    t0 = 10 * DAY_NS
    specs = [(t0 + 50 * 10**9, 60, 10 * 10**9, TOPICS[0]),   # overlaps the next two
             (t0, 40, 10 * 10**9, TOPICS[1]),                 # earliest, given second
             (t0 + 300 * 10**9, 30, 20 * 10**9, TOPICS[0]),   # stamps shared with the first
             (t0 + 2 * DAY_NS, 10, 10**9, TOPICS[1]),         # after all of them
             (t0 + 50 * 10**9, 5, 10 * 10**9, TOPICS[1])]     # the first's stamps exactly
    bags = []
    for k, (first, n, step, topic) in enumerate(specs):
        bags.append(tmp_path / f"bag{k}")
        write_bag(bags[-1], first, n, step, topic)
    source = ArchiveSource(bags, Selection(list(TOPICS)))
    got = [(i.topic, i.stamp_ns, i.data) for i in source.items()]
    want = [(i.topic, i.stamp_ns, i.data) for i in heapq.merge(
        *(s.items() for s in source.sources), key=lambda item: item.stamp_ns)]
    assert len(got) == sum(s[1] for s in specs) and got == want
    stamps = [g[1] for g in got]
    assert stamps == sorted(stamps)


def _stalled_gyro_run(cap: int, monkeypatch):
    """The gyro stage over orbits whose apogees from orbit 3 on come without OBT (the 6 days
    after the end of operations): it holds their readings to the end, then publishes their
    rates at once. Returns (rate blocks, peak traced bytes of on_end over its start)."""
    import dataclasses

    from hipcal_ros.calibrations.gyro import stage as gyro_stage
    from hipcal_ros.mission.constants import FRAME_TICKS
    from hipcal_ros.topics import GYRO_RATES, ORBIT_EVENTS
    from tests.unit.test_gyro_stage import CONFIG, ORBIT_FRAMES, _stream
    monkeypatch.setattr(gyro_stage, "MAX_RATE_GROUP_BINS", cap, raising=False)
    stream, _, _ = _stream(seed=11, n=6 * ORBIT_FRAMES)
    stream = [(t, dataclasses.replace(b, obt_ticks=0)) if t == ORBIT_EVENTS and b.orbit >= 3
              else (t, b) for t, b in stream]
    orbit_s = ORBIT_FRAMES * FRAME_TICKS / 230_400.0     # the stalled window not fitted
    stage = gyro_stage.GyroStage(dataclasses.replace(CONFIG, max_orbit_s=2.5 * orbit_s))
    out = []
    for topic, block in stream:
        out += stage.on_block(topic, block)
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        out += stage.on_end()
        peak = tracemalloc.get_traced_memory()[1] - before
    finally:
        tracemalloc.stop()
    return [b for t, b in out if t == GYRO_RATES], peak


def test_rates_held_for_days_go_out_a_bounded_group_at_a_time(monkeypatch):
    """The 900-day solve's peak (the gyro's end: 6 days of rates of one calibration in one
    call, +136 MB): the rates go out at most MAX_RATE_GROUP_BINS bins a call, the same
    rates. Failed before: the peak with 8 bins a call was that of one call (1.0x; 0.43x now)."""
    import numpy as np
    small, peak_small = _stalled_gyro_run(8, monkeypatch)
    whole, peak_whole = _stalled_gyro_run(10**6, monkeypatch)
    assert len(small) == len(whole) > 60
    for a, b in zip(small, whole):
        assert a.stamp_utc_ns == b.stamp_utc_ns and a.calibration_orbit == b.calibration_orbit
        for name in ("obt_ticks", "wx_rad_s", "wy_rad_s", "wz_rad_s", "covariance"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert peak_small < 0.6 * peak_whole, f"peak {peak_small} against {peak_whole} bytes"
