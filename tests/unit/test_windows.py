"""The windows component (hipcal_ros.framework.windows) on synthetic arrays: orbit windows close by
watermark on either time axis (UTC s or OBT ticks), with an overlap and a widening rule; late
data counted; out-of-order arrival within the margin gives the same solutions; a revised input
re-solves its window (revision + 1 only when the solution changed); memory stays bounded;
rolling windows never span a cut point; a joined input's revision re-solves the windows that
used it. Each test drives the component as a stage does (a toy per-window solution: the sum of
the values in the window's reach), so the pattern is what is tested."""
import dataclasses

import numpy as np
import pytest

from hipcal_ros.blocks import OrbitEvent
from hipcal_ros.framework.windows import (
    HoldQueue,
    Join,
    OrbitWindows,
    RollingWindows,
    Samples,
    Watermarks,
    Window,
)

P = 38_340.0                  # orbital period, s
TICKS = 1_200_000.0           # OBT ticks per s, for the OBT-axis case
COLUMNS = {"key": np.int64, "t": np.float64, "value": np.float64}


@dataclasses.dataclass(frozen=True)
class Sum:
    orbit: int
    lo: float
    hi: float
    n: int
    total: float
    revision: int = 0


def same(a, b):
    return (a.n, a.total, a.lo, a.hi) == (b.n, b.total, b.lo, b.hi)


class ToyStage:
    """A per-orbit stage on the component: rows keyed, windows on the rows' axis."""

    def __init__(self, overlap, margin, horizon, scale=1.0, max_overlap=None, widen=None):
        self.windows = OrbitWindows(overlap * scale, margin * scale, horizon * scale,
                                    max_overlap=None if max_overlap is None else
                                    max_overlap * scale, widen=widen)
        self.rows = Samples(COLUMNS, key="key", time="t")
        self.published: list[Sum] = []

    def boundary(self, orbit, at):
        assert self.windows.add_boundary(orbit, at)

    def block(self, key, t, value, revision=0):
        t = np.asarray(t, float)
        dirty = self.windows.affected(t, revised=revision > 0)
        keep_from = self.windows.keep_from()
        self.rows.merge({"key": key, "t": t, "value": value}, revision)
        self.windows.advance(t.max())
        for w in dirty:
            if self.windows.revisable(w, keep_from):
                self.publish(w)
        for w in self.windows.closing(False, self.has_data):
            self.publish(w)
        if self.windows.closed_through is not None:
            self.windows.trim()
            self.rows.trim_before(self.windows.keep_from())

    def end(self):
        for w in self.windows.closing(True, self.has_data):
            self.publish(w)

    def has_data(self, w):
        return bool(w.own(self.rows["t"]).any())

    def publish(self, w):
        inside = self.windows.in_reach(w, self.rows["t"])
        lo, hi = self.windows.reach(w)
        s = self.windows.record(w.orbit, w, Sum(w.orbit, lo, hi, int(inside.sum()),
                                                float(self.rows["value"][inside].sum())), same)
        if s is not None:
            self.published.append(s)


def samples(t0, t1, step=100.0, scale=1.0):
    """Keys, times (on the axis: s x ``scale``) and values (the key) of a regular series."""
    t = np.arange(t0, t1, step)
    key = np.round(t / step).astype(np.int64)
    return key, t * scale, key.astype(float)


def feed(stage, t0, t1, step=100.0, scale=1.0, chunk=20, order=None, revision=0):
    key, t, v = samples(t0, t1, step, scale)
    parts = [slice(i, i + chunk) for i in range(0, key.size, chunk)]
    for k in (order if order is not None else range(len(parts))):
        stage.block(key[parts[k]], t[parts[k]], v[parts[k]], revision)
    return key, t, v


@pytest.mark.parametrize("scale", [1.0, TICKS], ids=["utc_s", "obt_ticks"])
def test_an_orbit_closes_once_the_data_passed_its_reach_plus_the_margin(scale):
    stage = ToyStage(overlap=1000.0, margin=600.0, horizon=86400.0, scale=scale)
    stage.boundary(10, 0.0)
    stage.boundary(11, P * scale)
    stage.boundary(12, 2 * P * scale)
    feed(stage, 0.0, P + 1000.0 + 500.0, scale=scale)
    assert stage.published == []             # the reach ends 1000 past, the margin 600 more
    feed(stage, P + 1500.0, P + 1700.0, scale=scale)
    [s] = stage.published
    assert s.orbit == 10 and s.lo == pytest.approx(-1000.0 * scale)
    assert s.hi == pytest.approx((P + 1000.0) * scale)
    key, _, v = samples(0.0, P + 1000.0)     # the overlap after; none before the data
    assert s.n == key.size and s.total == v.sum()
    feed(stage, P + 1700.0, 2 * P, scale=scale)
    stage.end()
    assert [x.orbit for x in stage.published] == [10, 11, 12][:len(stage.published)]
    assert [x.revision for x in stage.published] == [0] * len(stage.published)


def test_telemetry_on_obt_ticks_is_cut_by_the_apogees_obt_as_ephemeris_by_their_utc():
    # synthetic apogee events (OBT = an offset + 1200 ticks per s of UTC): a stage cuts
    # OBT-tagged rows at event.obt_ticks, UTC-tagged ones at event.utc_s, with the same result
    utc0, obt0, hz = 6.3e8, 5_000_000_000, 1200.0
    events = [OrbitEvent(stamp_utc_ns=0, orbit=n, kind="apogee", utc_s=utc0 + n * P,
                         obt_ticks=int(obt0 + n * P * hz), altitude_m=3.6e7) for n in range(4)]
    by_utc = ToyStage(overlap=1000.0, margin=600.0, horizon=86400.0)
    by_obt = ToyStage(overlap=1000.0, margin=600.0, horizon=86400.0, scale=hz)
    for e in events:
        by_utc.boundary(e.orbit, e.utc_s)
        by_obt.boundary(e.orbit, float(e.obt_ticks))
    key, t, v = samples(0.0, 3 * P + 2000.0)
    for k in range(0, key.size, 50):
        part = slice(k, k + 50)
        by_utc.block(key[part], utc0 + t[part], v[part])
        by_obt.block(key[part], obt0 + t[part] * hz, v[part])
    by_utc.end()
    by_obt.end()
    assert [s.orbit for s in by_obt.published] == [0, 1, 2, 3]
    assert [(s.orbit, s.n, s.total) for s in by_obt.published] == \
        [(s.orbit, s.n, s.total) for s in by_utc.published]


def test_the_widening_rule_stretches_the_reach_and_holds_the_window_longer():
    # the clock's rule: an edge inside a stretch of (here) odd keys reaches past it
    def widen(edge, direction):
        return 5000.0 if direction > 0 and edge == P else 1000.0
    stage = ToyStage(overlap=1000.0, margin=600.0, horizon=86400.0, max_overlap=8000.0,
                     widen=widen)
    stage.boundary(1, 0.0)
    stage.boundary(2, P)
    feed(stage, 0.0, P + 2000.0)
    assert stage.published == []             # with overlap 1000 it would have closed
    feed(stage, P + 2000.0, P + 5700.0)
    [s] = stage.published
    assert s.hi == P + 5000.0
    assert stage.windows.reach(Window(1, 0.0, P), "widest")[1] == P + 8000.0
    assert stage.windows.reach(Window(1, 0.0, P), "standard")[1] == P + 1000.0


def test_out_of_order_arrival_within_the_margin_gives_the_same_solutions():
    def run(order):
        stage = ToyStage(overlap=1000.0, margin=3000.0, horizon=86400.0)
        for n in range(4):
            stage.boundary(n, n * P)
        feed(stage, 0.0, 4 * P, chunk=10, order=order)
        stage.end()
        return stage.published, stage.rows
    n_parts = int(np.ceil(4 * P / 100.0 / 10))
    ordered, rows = run(None)
    # swap neighbouring blocks (1000 s each, within the 3000 s margin)
    order = np.arange(n_parts)
    order[:-1:2], order[1::2] = order[1::2].copy(), order[:-1:2].copy()
    swapped, rows2 = run(order)
    assert len(ordered) == 4 and swapped == ordered
    for name in ("key", "t", "value", "revision"):
        assert np.array_equal(rows[name], rows2[name])


def test_data_for_a_closed_window_are_counted_late_and_re_solve_it():
    stage = ToyStage(overlap=0.0, margin=600.0, horizon=86400.0)
    stage.boundary(1, 0.0)
    stage.boundary(2, P)
    key, t, v = samples(0.0, P + 1000.0, step=100.0)
    keep = (t < P - 2000.0) | (t >= P - 1000.0)      # a hole before the end of orbit 1
    stage.block(key[keep], t[keep], v[keep])
    [first] = stage.published
    stage.block(key[~keep], t[~keep], v[~keep])      # past the margin: late
    assert stage.windows.late == int((~keep).sum())
    assert [s.revision for s in stage.published] == [0, 1]
    assert stage.published[1].n == first.n + int((~keep).sum())


def test_a_revised_input_re_solves_its_window_and_publishes_only_a_change():
    stage = ToyStage(overlap=1000.0, margin=600.0, horizon=86400.0)
    for n in range(3):
        stage.boundary(n, n * P)
    feed(stage, 0.0, 2 * P + 2000.0)
    assert [s.orbit for s in stage.published] == [0, 1]
    key, t, v = samples(P - 3000.0, P - 2000.0)
    stage.block(key, t, v, revision=1)               # the same values again: no new solution
    assert [s.orbit for s in stage.published] == [0, 1]
    stage.block(key, t, v + 1.0, revision=1)         # a real change, counted once per row
    # orbit 0 owns it; orbit 1's reach (1000 s before its start) does not take it
    assert [(s.orbit, s.revision) for s in stage.published] == [(0, 0), (1, 0), (0, 1)]
    assert stage.published[-1].total == stage.published[0].total + key.size
    stage.block(key, t, v + 5.0, revision=0)         # an older revision: late, not taken
    assert stage.published[-1].revision == 1
    assert stage.windows.revisions == 1 and stage.windows.late == key.size


def test_memory_is_bounded_by_the_open_window_and_the_revision_horizon():
    stage = ToyStage(overlap=1000.0, margin=600.0, horizon=P)
    most = 0
    for n in range(30):
        stage.boundary(n, n * P)
        feed(stage, n * P, (n + 1) * P, step=500.0, chunk=1000)
        most = max(most, stage.rows.size)
        assert len(stage.windows.boundaries) <= 2
        assert len(stage.windows.solved) <= 3
    # one orbit open, one in the horizon, the overlaps and margin: never the 30 orbits
    assert most <= (3 * P + 2 * 1600.0) / 500.0 + 2
    assert stage.rows["t"].min() >= 27 * P - 1600.0 - 1


def test_boundaries_must_increase():
    windows = OrbitWindows(0.0, 1.0, 1.0)
    assert windows.add_boundary(3, 10.0)
    assert not windows.add_boundary(3, 10.0)
    assert not windows.add_boundary(2, 5.0)
    assert [b[0] for b in windows.boundaries] == [3]


def test_the_hold_queue_releases_in_arrival_order_once_the_watermark_passes():
    q: HoldQueue[str] = HoldQueue()
    q.hold("a", 10.0)
    q.hold("b", 5.0)       # ready sooner, but behind a: the order stays the arrival order
    assert list(q.release(7.0)) == [] and len(q) == 2
    seen = []
    for block in q.release(10.0):             # one at a time: the rest is still held
        seen.append((block, len(q)))
    assert seen == [("a", 1), ("b", 0)]
    q.hold("c", 100.0)
    assert list(q.release(0.0, ended=True)) == ["c"] and q.first() is None


def test_samples_keep_the_latest_revision_of_each_key_sorted():
    rows = Samples(COLUMNS, key="key", time="t")
    rows.merge({"key": [3, 1, 2], "t": [3.0, 1.0, 2.0], "value": [30.0, 10.0, 20.0]}, 0)
    rows.merge({"key": [2], "t": [2.0], "value": [21.0]}, 1)
    rows.merge({"key": [2], "t": [2.0], "value": [99.0]}, 0)      # older: ignored
    rows.merge({"key": [1], "t": [1.0], "value": [11.0]}, 0)      # same revision, later: taken
    assert rows["key"].tolist() == [1, 2, 3]
    assert rows["value"].tolist() == [11.0, 21.0, 30.0]
    assert rows["revision"].tolist() == [0, 1, 0]
    rows.trim_before(2.0)
    assert rows["key"].tolist() == [2, 3]


# -- rolling windows ------------------------------------------------------------------------

def rolling(n_orbits, n_boundaries, cuts=()):
    marks = Watermarks(["data", "cuts"])
    r: RollingWindows = RollingWindows(n_orbits, margin=600.0, horizon=10 * P, watermarks=marks)
    for n in range(n_boundaries):
        assert r.add_boundary(n, n * P)
    for c in cuts:
        r.add_cut(c)
    return r, marks


def test_rolling_windows_of_n_orbits_are_stepped_per_orbit():
    r, marks = rolling(3, 7)
    marks.end("cuts")
    marks.advance("data", 6 * P + 600.0)
    spans = [(w.first_orbit, w.last_orbit, w.start, w.end) for w in r.closing()]
    assert spans == [(0, 0, 0.0, P), (0, 1, 0.0, 2 * P)] + [
        (k - 2, k, (k - 2) * P, (k + 1) * P) for k in range(2, 6)]
    assert r.closing() == []                  # each once


def test_no_rolling_window_spans_a_cut_point():
    cut_inside, cut_at_boundary = 3.4 * P, 5 * P
    r, marks = rolling(3, 9, cuts=[cut_inside, cut_at_boundary])
    marks.end("cuts")
    marks.advance("data", 9 * P)
    closed = r.closing()
    for w in closed:
        for c in (cut_inside, cut_at_boundary):
            assert not (w.start < c < w.end), (w, c)
    ends = [w.end for w in closed]
    assert cut_inside in ends                 # the cut ends a window where it falls
    after = [w for w in closed if w.start == cut_inside]
    assert [w.end for w in after] == [4 * P, 5 * P]   # and starts the next ones
    assert [w.n_orbits for w in closed if w.start == cut_at_boundary] == [1, 2, 3]
    # every instant of the data lies in some window
    t = np.arange(0.0, 8 * P, 500.0)
    assert np.all(np.any([w.own(t) for w in closed], axis=0))


def test_a_rolling_window_waits_for_the_cut_points_input():
    r, marks = rolling(2, 4)
    marks.advance("data", 4 * P)
    assert r.closing() == []                  # a cut could still come for these spans
    marks.advance("cuts", 1.5 * P)
    assert [w.end for w in r.closing()] == [P]
    r.add_cut(1.8 * P)                        # known before the window ending at 2 P closes
    marks.advance("cuts", 4 * P)
    assert [(w.start, w.end) for w in r.closing()] == [(0.0, 1.8 * P), (1.8 * P, 2 * P),
                                                       (1.8 * P, 3 * P)]


def test_a_cut_that_comes_after_its_windows_closed_is_counted_late():
    r, marks = rolling(2, 4)
    marks.end()
    marks.advance("data", 4 * P)
    for w in r.closing():
        r.record(w.key, w, Sum(w.last_orbit, w.start, w.end, 0, 0.0), same)
    spanned = r.add_cut(1.5 * P)
    assert [(w.start, w.end) for w in spanned] == [(0.0, 2 * P), (P, 3 * P)]
    assert r.late_cuts == 2


def test_rolling_windows_stay_bounded():
    marks = Watermarks(["data"])
    r: RollingWindows = RollingWindows(4, margin=600.0, horizon=2 * P, watermarks=marks)
    for n in range(60):
        r.add_boundary(n, n * P)
        if n % 10 == 5:
            r.add_cut(n * P + 0.5 * P)
        marks.advance("data", n * P)
        for w in r.closing():
            r.record(w.key, w, Sum(w.last_orbit, w.start, w.end, 0, 0.0), same)
        r.trim()
        assert len(r.boundaries) <= 4 + 4 and len(r.solved) <= 8 and len(r.closed) <= 8


# -- a join of several inputs ------------------------------------------------------------------

def test_a_revised_joined_solution_re_solves_the_windows_that_used_it():
    # a torque-like stage joins two other nodes' per-orbit solutions into rolling windows
    marks = Watermarks(["gyro", "thruster"])
    r: RollingWindows = RollingWindows(2, margin=0.0, horizon=20 * P, watermarks=marks)
    join: Join = Join(["gyro", "thruster"])
    for n in range(6):
        r.add_boundary(n, n * P)

    def solve(w):
        used = join.within("gyro", w.start, w.end) + join.within("thruster", w.start, w.end)
        return Sum(w.last_orbit, w.start, w.end, len(used), float(sum(used)))
    for n in range(5):
        for name in ("gyro", "thruster"):
            assert join.add(name, n, n * P, (n + 1) * P, float(n)) is None
            marks.advance(name, (n + 1) * P)
    published = [r.record(w.key, w, solve(w), same) for w in r.closing()]
    assert [s.n for s in published] == [2, 4, 4, 4, 4]
    span = join.add("thruster", 2, 2 * P, 3 * P, 7.0, revision=1)
    assert span == (2 * P, 3 * P)
    redo = r.affected(*span)
    assert [w.last_orbit for w in redo] == [2, 3]     # the two windows holding orbit 2
    again = [r.record(w.key, w, solve(w), same) for w in redo]
    assert [(s.orbit, s.revision, s.total) for s in again] == [(2, 1, 1 + 2 + 1 + 7.0),
                                                               (3, 1, 2 + 3 + 7 + 3.0)]
    assert join.add("thruster", 2, 2 * P, 3 * P, 9.0, revision=1) is None   # not newer
    assert join.stale == 1


def test_orbit_windows_close_only_when_every_joined_input_passed():
    marks = Watermarks(["blocks", "solutions"])
    windows: OrbitWindows = OrbitWindows(0.0, 100.0, P, watermarks=marks)
    windows.add_boundary(0, 0.0)
    windows.add_boundary(1, P)
    marks.advance("blocks", 2 * P)
    assert windows.closing() == []
    marks.end("solutions")
    assert [w.orbit for w in windows.closing()] == [-1, 0]
    windows.record(0, Window(0, 0.0, P), Sum(0, 0.0, P, 1, 1.0), same)
    assert [w.orbit for w in windows.overlapping(P - 1.0, P + 1.0)] == [0]
