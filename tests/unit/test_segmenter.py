"""The orbit segmenter: orbits close by watermark on data time, never by arrival order."""
import dataclasses
from typing import ClassVar

import numpy as np
import pytest

from hipcal_ros.blocks import Block
from hipcal_ros.estimators.base import OrbitSegmenter

P = 38_340.0  # orbital period, s


@dataclasses.dataclass(frozen=True)
class Samples(Block):
    ARRAYS: ClassVar[tuple[str, ...]] = ("t",)
    t: np.ndarray


def block(t0, t1, step=100.0):
    t = np.arange(t0, t1, step)
    return t, Samples(stamp_utc_ns=int(t0 * 1e9), t=t)


def feed(seg, name, t0, t1, step=100.0):
    t, b = block(t0, t1, step)
    return seg.add(name, t, b)


def times(data, name):
    return np.concatenate([p.t for p in data.pieces.get(name, [])]) if data.pieces.get(name) else np.empty(0)


def test_orbits_close_once_every_input_passed_the_end_plus_margin():
    seg = OrbitSegmenter(["a", "b"], margin_s=600.0)
    seg.add_boundary(10, 0.0)
    seg.add_boundary(11, P)
    feed(seg, "a", 0.0, P + 700.0)
    assert seg.ready() == []                 # b has delivered nothing yet
    feed(seg, "b", 0.0, P + 500.0)
    assert seg.ready() == []                 # b not yet past the end + margin
    feed(seg, "b", P + 500.0, P + 700.0)
    [data] = seg.ready()
    assert data.window.orbit == 10 and data.window.start_utc_s == 0.0 and data.window.end_utc_s == P
    assert times(data, "a").max() < P and times(data, "a").size == int(P // 100) + 1
    assert times(data, "b").size == times(data, "a").size
    assert seg.ready() == []                 # returned once


def test_out_of_order_within_the_margin_is_taken_in_its_orbit():
    seg = OrbitSegmenter(["a"], margin_s=600.0)
    seg.add_boundary(1, 0.0)
    seg.add_boundary(2, P)
    feed(seg, "a", P, P + 300.0)            # the next orbit first
    feed(seg, "a", P - 1000.0, P)            # then late but within the margin
    assert seg.late["a"] == 0
    feed(seg, "a", P + 300.0, P + 700.0)
    [data] = seg.ready()
    assert times(data, "a").min() == P - 1000.0
    assert (times(data, "a") < P).all()


def test_a_gap_across_an_orbit_boundary_holds_the_orbit_until_data_resume():
    seg = OrbitSegmenter(["a", "b"], margin_s=600.0)
    for n in range(3):
        seg.add_boundary(n, n * P)
    feed(seg, "a", 0.0, 2 * P + 700)
    feed(seg, "b", 0.0, P - 5000)           # b is silent from before the end of orbit 0...
    assert seg.ready() == []
    feed(seg, "b", P + 20_000, 2 * P + 700)  # ...to well into orbit 1
    closed = seg.ready()
    assert [d.window.orbit for d in closed] == [0, 1]
    assert times(closed[0], "b").max() < P - 5000
    assert times(closed[1], "b").min() >= P + 20_000


def test_end_of_stream_mid_orbit_flushes_the_open_orbit():
    seg = OrbitSegmenter(["a"], margin_s=600.0)
    seg.add_boundary(5, 0.0)
    seg.add_boundary(6, P)
    feed(seg, "a", 0.0, P + 10_000)
    assert [d.window.orbit for d in seg.ready()] == [5]
    flushed = seg.flush()
    assert [d.window.orbit for d in flushed] == [6]
    assert flushed[0].window.start_utc_s == P and flushed[0].window.end_utc_s is None
    assert not flushed[0].window.complete
    assert times(flushed[0], "a").max() == np.arange(0.0, P + 10_000, 100.0).max()


def test_late_data_is_counted_and_returned_not_taken():
    seg = OrbitSegmenter(["a"], margin_s=600.0)
    seg.add_boundary(1, 0.0)
    seg.add_boundary(2, P)
    feed(seg, "a", 0.0, P + 1000)
    [data] = seg.ready()
    n_before = times(data, "a").size
    t, b = block(P - 500.0, P + 500.0)
    late = seg.add("a", t, b)
    assert seg.late["a"] == 5 and late is not None and len(late) == 5
    assert (late.t < P).all()
    [flushed] = seg.flush()
    assert flushed.window.orbit == 2 and (times(flushed, "a") >= P).all()
    assert times(data, "a").size == n_before


def test_data_before_the_first_boundary_and_boundaries_that_arrive_after_the_data():
    seg = OrbitSegmenter(["a"], margin_s=600.0)
    feed(seg, "a", -5000.0, P + 1000)        # data first, boundaries later (orbit node lags)
    assert seg.ready() == []
    seg.add_boundary(7, 0.0)
    seg.add_boundary(8, P)
    closed = seg.ready()
    assert [d.window.orbit for d in closed] == [6, 7]
    assert closed[0].window.start_utc_s is None and times(closed[0], "a").max() < 0
    assert seg.held() == 1                   # the part after orbit 8's start waits


def test_an_ended_input_does_not_hold_orbits_and_memory_stays_bounded():
    seg = OrbitSegmenter(["a", "events"], margin_s=600.0)
    seg.end_input("events")                  # a sparse input that has ended
    for n in range(50):
        seg.add_boundary(n, n * P)
        feed(seg, "a", n * P, (n + 1) * P, step=1000.0)
        seg.ready()
        assert seg.held() <= 3               # one orbit open, at most
    assert seg.late["a"] == 0


def test_boundaries_must_increase():
    seg = OrbitSegmenter(["a"], margin_s=1.0)
    seg.add_boundary(3, 10.0)
    seg.add_boundary(3, 10.0)                # a repeat is ignored
    with pytest.raises(ValueError):
        seg.add_boundary(2, 5.0)
