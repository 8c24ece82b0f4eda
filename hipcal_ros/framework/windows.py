"""Windows of data time for every per-orbit stage (numpy only, no ROS): what the streaming rules
of DESIGN.md ask of a calibration that solves per orbit, per run of orbits, or over a join of
several inputs, written once.

The pieces, each usable alone:

* :class:`Watermarks` — per input, the latest data time it has delivered and whether it ended.
* :class:`HoldQueue` — blocks of one input held in arrival order until another input's
  watermark has passed each one's data time (so that what a stage does with a block never
  depends on how two topics interleave).
* :class:`Samples` — the rows a stage keeps (columns sorted by an integer key, one row per key,
  the latest revision of a row replacing the one held), trimmed by data time.
* :class:`OrbitWindows` — orbit N runs from its boundary (an apogee's ``OrbitEvent.utc_s`` for
  ephemeris-like inputs, its ``obt_ticks`` for telemetry: the component only sees numbers on
  one axis) to the next; its window reaches an overlap beyond each edge, which a ``widen`` rule
  of the stage may stretch (up to ``max_overlap``); the window closes once the data watermark
  has passed the reach's end plus ``margin`` (all of it at the end of the stream). Solutions
  are recorded per window; data that fall in a closed window are counted late, and a revised
  input of a closed window returns it for a re-solve, published as revision + 1 only when the
  solution changed. ``keep_from`` says what no open or revisable window needs (bounded
  memory).
* :class:`RollingWindows` — windows of ``n_orbits`` orbits, one ending at each orbit, never
  spanning a cut point (a gas-tank change, a de-storage): a cut inside an orbit ends a window
  there and starts the next one.
* :class:`Join` — the items of several inputs (raw blocks, other nodes' solutions), each with
  its span on the axis and a revision; a revised item returns its span, whose overlapping
  solved windows the stage re-solves.

How a per-orbit stage uses them (``estimators/clock.py`` does exactly this)::

    windows = OrbitWindows(overlap, margin, horizon, max_overlap, widen=rule_or_None)
    rows = Samples({...columns...}, key="format_counter", time="utc_s")
    held = HoldQueue()                      # blocks wait for the orbit events' watermark
    # orbit event:  windows.add_boundary(event.orbit, event.utc_s (or .obt_ticks), payload)
    # data block:   held.hold(block, until=its latest data time); for each block released:
    dirty = windows.affected(t, revised=block.revision > 0)    # counts late data
    keep_from = windows.keep_from()
    rows.merge({...}, block.revision); windows.advance(t.max())
    for w in dirty:    # re-solve; record() gives revision + 1, or None when unchanged
        if windows.revisable(w, keep_from): publish(windows.record(w.orbit, w, solve(w), same))
    for w in windows.closing(final=False, has_data=...): publish(windows.record(...))
    windows.trim(); rows.trim_before(windows.keep_from())

A rolling-window stage does the same with :class:`RollingWindows` (cut points from their own
input, whose watermark is one of ``watermarks``), and a stage joining other nodes' solutions
keeps them in a :class:`Join`, re-solving ``affected(*span)`` for each revised item.

Determinism: windows close by data time only; rows are kept sorted by key and a revision
replaces a row by rule (higher revision, then later arrival of the same revision), so data
arriving out of order within the margin give the same windows, rows and solutions.
"""
from __future__ import annotations

import dataclasses
from collections import deque
from typing import Any, Callable, Generic, Iterable, Iterator, Sequence, TypeVar

import numpy as np

T = TypeVar("T")
S = TypeVar("S")

#: how far a window reaches beyond its orbit's edges: ``data`` as the held rows make it (the
#: stage's widening rule), ``widest`` the most it can (max_overlap), ``standard`` the overlap
REACHES = ("data", "widest", "standard")


class Watermarks:
    """The latest data time each named input has delivered, and which inputs have ended."""

    def __init__(self, inputs: Iterable[str]):
        self.at: dict[str, float] = {n: -np.inf for n in inputs}
        self.ended: set[str] = set()

    def advance(self, name: str, t: float) -> None:
        self.at[name] = max(self.at[name], float(t))

    def end(self, name: str | None = None) -> None:
        """Input ``name`` (None: every input) will deliver nothing more."""
        self.ended.update(self.at if name is None else [name])

    def passed(self, t: float) -> bool:
        """Has every input delivered data at or after ``t`` (or ended)?"""
        return all(n in self.ended or w >= t for n, w in self.at.items())

    def __getitem__(self, name: str) -> float:
        return self.at[name]


class HoldQueue(Generic[T]):
    """Blocks held in arrival order until a watermark passes each one's ``until`` (data time);
    the head holds the rest back, so blocks are released in the order they came."""

    def __init__(self) -> None:
        self._held: deque[tuple[float, T]] = deque()

    def hold(self, block: T, until: float) -> None:
        self._held.append((float(until), block))

    def release(self, watermark: float, ended: bool = False) -> Iterator[T]:
        """The blocks at the head whose ``until`` the ``watermark`` has reached (every block
        once the other input ``ended``), one at a time: a block leaves the queue only when the
        next is asked for, so what the caller does with it sees the rest still held."""
        while self._held and (ended or watermark >= self._held[0][0]):
            yield self._held.popleft()[1]

    def first(self) -> T | None:
        return self._held[0][1] if self._held else None

    def __len__(self) -> int:
        return len(self._held)


class Samples:
    """Rows kept by a stage: named columns sorted by the integer column ``key``, one row per
    key; a row merged again replaces the one held when its revision is higher or equal (equal:
    the later arrival, which carries the same revision's values).

    Parameters
    ----------
    columns : dict of str to dtype
        The columns (``key`` and ``time`` among them).
    key : str
        The column identifying a row (e.g. ``format_counter``).
    time : str
        The column of data time the rows are trimmed by (sorted with the key).
    """

    def __init__(self, columns: dict[str, Any], key: str, time: str):
        self.key, self.time = key, time
        self.columns: dict[str, np.ndarray] = {n: np.empty(0, dt) for n, dt in columns.items()}
        self.columns["revision"] = np.empty(0, np.int64)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def size(self) -> int:
        return int(self.columns[self.key].size)

    def merge(self, values: dict[str, np.ndarray], revision: int) -> None:
        """Add rows (one array per column); a key already held keeps the latest revision."""
        n_new = np.asarray(values[self.key]).size
        cat = {name: np.concatenate([old, np.asarray(values[name]).astype(old.dtype, copy=False)
                                     if name != "revision" else np.full(n_new, revision,
                                                                        np.int64)])
               for name, old in self.columns.items()}
        new_keys = cat[self.key][cat[self.key].size - n_new:]
        held = self.columns[self.key]
        if n_new and (held.size == 0 or new_keys[0] > held[-1]) and (
                n_new == 1 or bool(np.all(new_keys[1:] > new_keys[:-1]))):
            # the usual block: new keys after every key held, in order, each once; the sort
            # below would keep every row in place (the rows held are sorted, one per key)
            self.columns = cat
            return
        arrival = np.arange(cat[self.key].size)
        order = np.lexsort((arrival, cat["revision"], cat[self.key]))
        keys = cat[self.key][order]
        last = np.r_[keys[1:] != keys[:-1], True]
        pick = order[last]
        self.columns = {name: v[pick] for name, v in cat.items()}

    def trim_before(self, t: float) -> None:
        """Drop the rows of data time before ``t``."""
        keep = self.columns[self.time] >= t
        if not keep.all():
            self.columns = {name: v[keep] for name, v in self.columns.items()}


class BufferedSamples(Samples):
    """:class:`Samples` that hold the same rows, for what telemetry mostly is without
    copying what is held: rows whose keys all follow the last one held, in order, are
    appended, other merges go through :meth:`Samples.merge`'s sort.

    The rows live in buffers with room to grow (half again what they hold, when full) and
    the columns are views of their rows ``[lo, hi)``: an append writes past ``hi`` and a trim
    of a leading run moves
    ``lo``, so that neither copies what is held (the clock stage's merge concatenated every
    column held at each block: a tenth of the stage at one day, more as rows pile up). A
    view handed out earlier never changes: appends write beyond it, a trim only moves ``lo``,
    and a buffer compacted or replaced is a new array."""

    def __init__(self, columns: dict[str, Any], key: str, time: str):
        self.key, self.time = key, time
        self._buf = {n: np.empty(0, dt) for n, dt in columns.items()}
        self._buf["revision"] = np.empty(0, np.int64)
        self._lo = self._hi = 0

    @property
    def columns(self) -> dict[str, np.ndarray]:
        return {n: b[self._lo:self._hi] for n, b in self._buf.items()}

    @columns.setter
    def columns(self, value: dict[str, np.ndarray]) -> None:
        self._buf = dict(value)
        self._lo, self._hi = 0, int(value[self.key].size)

    def __getitem__(self, name: str) -> np.ndarray:
        return self._buf[name][self._lo:self._hi]

    @property
    def size(self) -> int:
        return self._hi - self._lo

    def merge(self, values: dict[str, np.ndarray], revision: int) -> None:
        keys = np.asarray(values[self.key])
        n = keys.size
        if n and bool((keys[1:] > keys[:-1]).all()) and (
                self._hi == self._lo or keys[0] > self._buf[self.key][self._hi - 1]):
            held = self._hi - self._lo
            if self._hi + n > self._buf[self.key].size:
                # compact into new buffers with room for half again what is held: twice
                # (as before) left a stage that holds days of rows while an input stalls
                # (the torque stage's attitude during a thruster window's wait for a
                # de-storage, 3 days, 190 000 rows) with buffers of 2x what it holds, and
                # 3x while the old ones are copied; 1.5x copies each row twice as often
                # (a copy of 10 MB every 12 h of data there), the same rows
                room = (3 * (held + n)) // 2 + 1
                fresh = {}
                for name, old in self._buf.items():
                    b = np.empty(room, old.dtype)
                    b[:held] = old[self._lo:self._hi]
                    fresh[name] = b
                self._buf, self._lo, self._hi = fresh, 0, held
            hi = self._hi + n
            for name, b in self._buf.items():
                b[self._hi:hi] = revision if name == "revision" else np.asarray(values[name])
            self._hi = hi
            return
        super().merge(values, revision)

    def trim_before(self, t: float) -> None:
        """Drop the rows of data time before ``t``, whatever their order: when they are a
        leading run (times in the key's order) ``lo`` moves, otherwise the rows kept are
        copied as :meth:`Samples.trim_before` does."""
        keep = self[self.time] >= t
        if keep.all():
            return
        first = int(np.argmax(keep)) if keep.any() else keep.size
        if keep[first:].all():
            self._lo += first
        else:
            super().trim_before(t)


#: Default bound on the data one orbit window may own, s (an orbit is 38 300 s): a window
#: longer than this has lost its apogees (orbit events without OBT while the time tags
#: stalled) and is published empty, its data counted as rejected (orbit_too_long), instead of
#: a dense fit whose memory grows with it (the 1 230-day solve's 667 GiB, issue 24).
MAX_ORBIT_S = 120_000.0


@dataclasses.dataclass(frozen=True)
class Window:
    """One orbit of the axis, boundary to boundary (None: not known, i.e. before the first
    boundary seen or after the last). ``payload``: what the boundary that ends it carried
    (e.g. the apogee event; None for the window before the first boundary)."""

    orbit: int
    start: float | None
    end: float | None
    payload: Any = None

    def own(self, t: np.ndarray) -> np.ndarray:
        """Which of the times ``t`` belong to this orbit itself ([start, end))."""
        lo = -np.inf if self.start is None else self.start
        hi = np.inf if self.end is None else self.end
        return (t >= lo) & (t < hi)

    def own_span(self, t: np.ndarray) -> float:
        """Last minus first of the sorted times ``t`` this orbit owns (0 with fewer than
        two): what :data:`MAX_ORBIT_S` bounds."""
        lo = -np.inf if self.start is None else self.start
        hi = np.inf if self.end is None else self.end
        i, j = np.searchsorted(t, [lo, hi])
        return float(t[j - 1] - t[i]) if j - i >= 2 else 0.0


@dataclasses.dataclass
class Solved(Generic[S]):
    """A closed window and the solution last published for it."""

    window: Any
    solution: S


class _Revisable(Generic[S]):
    """Solutions of closed windows kept for revision: re-published only when changed."""

    def __init__(self) -> None:
        self.solved: dict[Any, Solved[S]] = {}
        self.revisions = 0

    def record(self, key: Any, window: Any, solution: S,
               same: Callable[[S, S], bool]) -> S | None:
        """The solution to publish for window ``key``: the first one as it is, a later one
        with ``revision`` one more than the last published if ``same`` says it changed, else
        None (nothing to publish)."""
        old = self.solved.get(key)
        if old is not None:
            if same(old.solution, solution):
                return None
            solution = dataclasses.replace(  # type: ignore[type-var]
                solution, revision=old.solution.revision + 1)  # type: ignore[attr-defined]
            self.revisions += 1
            old.solution = solution
            return solution
        self.solved[key] = Solved(window, solution)
        return solution

    def forget_ended_before(self, t: float) -> None:
        """Solved windows that ended before ``t`` can no longer be revised."""
        for k in [k for k, s in self.solved.items()
                  if s.window.end is not None and s.window.end < t]:
            del self.solved[k]


class OrbitWindows(_Revisable[S]):
    """Orbit windows by watermark on one time axis (see the module docstring).

    Parameters
    ----------
    overlap : float
        How far a window reaches beyond each edge of its orbit (axis units).
    margin : float
        How far past the reach's end the data watermark must be before a window closes.
    horizon : float
        How long (behind the watermark) a closed window stays open to revision.
    max_overlap : float, optional
        The widest reach ``widen`` may give (default ``overlap``); a rule must stay within
        it (:meth:`affected` passes over windows whose widest reach the data miss).
    widen : callable (edge, direction) -> float, optional
        The stage's rule for the reach beyond an edge (``direction`` +1 after the end, -1
        before the start) from the rows it holds; default: ``overlap``.
    watermarks : Watermarks, optional
        Inputs joined into the windows: a window closes only once every one of them has
        passed its reach's end plus the margin (default: the data watermark of
        :meth:`advance` alone).
    """

    def __init__(self, overlap: float, margin: float, horizon: float,
                 max_overlap: float | None = None,
                 widen: Callable[[float, int], float] | None = None,
                 watermarks: Watermarks | None = None):
        super().__init__()
        self.watermarks = watermarks
        self.overlap = float(overlap)
        self.max_overlap = max(self.overlap, float(max_overlap if max_overlap is not None
                                                   else overlap))
        self.margin = float(margin)
        self.horizon = float(horizon)
        self.widen = widen
        self.boundaries: list[tuple[int, float, Any]] = []   # (orbit, start, payload)
        self.watermark = -np.inf
        self.closed_through: int | None = None
        self.late = 0

    # -- input --------------------------------------------------------------------------
    def add_boundary(self, orbit: int, at: float, payload: Any = None) -> bool:
        """Orbit ``orbit`` begins at ``at``. False (not taken) when it does not increase
        the orbit number: the caller rejects it."""
        if self.boundaries and orbit <= self.boundaries[-1][0]:
            return False
        self.boundaries.append((int(orbit), float(at), payload))
        return True

    def advance(self, t: float) -> None:
        """The data watermark: the latest data time of the rows the windows are cut from."""
        self.watermark = max(self.watermark, float(t))

    # -- windows ------------------------------------------------------------------------
    def windows(self) -> list[Window]:
        """Every window the boundaries define, the one before the first included, in order
        (orbit numbers may skip where no boundary was seen)."""
        b = self.boundaries
        if not b:
            return []
        out = [Window(b[0][0] - 1, None, b[0][1])]
        for k, (orbit, start, _) in enumerate(b):
            nxt = b[k + 1] if k + 1 < len(b) else None
            out.append(Window(orbit, start, nxt[1] if nxt else None,
                              nxt[2] if nxt else None))
        return out

    def reach(self, w: Window, how: str = "data") -> tuple[float, float]:
        """The range of the axis window ``w`` takes data from ([lo, hi)): ``how`` one of
        :data:`REACHES` (``data`` is the stage's ``widen`` rule, if any)."""
        if how == "standard" or self.widen is None:   # no rule: nothing can widen it
            before = after = self.overlap
        elif how == "widest":
            before = after = self.max_overlap
        else:
            assert self.widen is not None
            before = 0.0 if w.start is None else self.widen(w.start, -1)
            after = 0.0 if w.end is None else self.widen(w.end, +1)
        lo = -np.inf if w.start is None else w.start - before
        hi = np.inf if w.end is None else w.end + after
        return lo, hi

    def reach_end(self, w: Window) -> float:
        """``reach(w)[1]`` without the reach before the window's start (the stage's widen
        rule asked for the one side a closing test needs)."""
        if w.end is None:
            return np.inf
        if self.widen is None:
            return w.end + self.overlap
        return w.end + self.widen(w.end, +1)

    def in_reach(self, w: Window, t: np.ndarray, how: str = "data") -> np.ndarray:
        lo, hi = self.reach(w, how)
        return (t >= lo) & (t < hi)

    def closing(self, final: bool = False,
                has_data: Callable[[Window], bool] = lambda w: True) -> list[Window]:
        """The windows that close now, in order, each once: those whose reach's end plus the
        margin the watermark has passed (every one still open when ``final``). A window that
        ``has_data`` finds empty (before the first boundary, or after the last at the end) is
        closed without being returned."""
        out: list[Window] = []
        for w in self.windows():
            if self.closed_through is not None and w.orbit <= self.closed_through:
                continue
            if not final and (w.end is None or not self._passed(self.reach_end(w) + self.margin)):
                break
            self.closed_through = w.orbit
            if has_data(w):
                out.append(w)
        return out

    def due(self) -> bool:
        """Would :meth:`closing` (not final) close a window now? (It changes nothing.)"""
        for w in self.windows():
            if self.closed_through is not None and w.orbit <= self.closed_through:
                continue
            return w.end is not None and self._passed(self.reach_end(w) + self.margin)
        return False

    def _passed(self, t: float) -> bool:
        if self.watermarks is not None:
            return self.watermarks.passed(t)
        return self.watermark >= t

    # -- revisions ----------------------------------------------------------------------
    def affected(self, t: np.ndarray, revised: bool) -> list[Window]:
        """The closed windows that data at times ``t`` fall in, in orbit order: a block
        first published (``revised`` False) there is late (counted in ``late``); a revised
        one may move a window's widened reach, so its widest reach counts."""
        hit: list[tuple[int, Window, int]] = []
        t = np.asarray(t)
        if t.size == 0:
            return []
        # a window whose widest reach the data miss altogether is passed over without its
        # reach (the stage's widen rule, within max_overlap, searched the rows held twice
        # per solved window and block: a tenth of the clock's time)
        t_lo, t_hi = float(t.min()), float(t.max())
        for s in self.solved.values():
            w = s.window
            if ((w.end is not None and t_lo >= w.end + self.max_overlap)
                    or (w.start is not None and t_hi < w.start - self.max_overlap)):
                continue
            inside = self.in_reach(s.window, t)
            if inside.any() or (revised and self.in_reach(s.window, t, "widest").any()):
                hit.append((s.window.orbit, s.window, int(inside.sum())))
        if not revised:
            self.late += sum(n for _, _, n in hit)
        return [w for _, w, _ in sorted(hit, key=lambda h: h[0])]

    def overlapping(self, lo: float, hi: float) -> list[Window]:
        """The closed windows whose reach overlaps [lo, hi) (e.g. the span of a revised
        joined item, :meth:`Join.add`), in orbit order."""
        hit = []
        for s in self.solved.values():
            a, b = self.reach(s.window)
            if a < hi and lo < b:
                hit.append(s.window)
        return sorted(hit, key=lambda w: w.orbit)

    def keep_from(self) -> float:
        """Data before this are needed by no open window nor one still open to revision."""
        first_open = next((start for orbit, start, _ in self.boundaries
                           if self.closed_through is None or orbit > self.closed_through), None)
        lo = min([self.watermark - self.horizon] + ([first_open] if first_open is not None
                                                    else []))
        return lo - self.max_overlap - self.margin

    def revisable(self, w: Window, keep_from: float) -> bool:
        """Are the data of ``w`` still held (its start not behind ``keep_from``)?"""
        return w.start is None or w.start >= keep_from

    def trim(self) -> None:
        """Forget boundaries of closed windows (the last closed one starts the next window)
        and solutions past the revision horizon."""
        if self.closed_through is None:
            return
        self.boundaries = [b for b in self.boundaries if b[0] >= self.closed_through]
        self.forget_ended_before(self.watermark - self.horizon)


@dataclasses.dataclass(frozen=True)
class RollingWindow:
    """Orbits ``first_orbit``..``last_orbit`` (as far as no cut point intervenes) over
    [start, end) of the axis. ``key``: (last orbit, end), unique per window."""

    first_orbit: int
    last_orbit: int
    start: float
    end: float

    @property
    def key(self) -> tuple[int, float]:
        return (self.last_orbit, self.end)

    @property
    def n_orbits(self) -> int:
        return self.last_orbit - self.first_orbit + 1

    def own(self, t: np.ndarray) -> np.ndarray:
        return (t >= self.start) & (t < self.end)


class RollingWindows(_Revisable[S]):
    """Windows of ``n_orbits`` orbits, one ending at each orbit's end (stepped per orbit),
    never spanning a cut point: a window starts at the latest cut after the start of its first
    orbit, and a cut strictly inside an orbit also ends a window there. A window closes once
    ``watermarks`` (the data's and the cut points' input) have passed its end plus ``margin``.
    """

    def __init__(self, n_orbits: int, margin: float, horizon: float, watermarks: Watermarks):
        super().__init__()
        if n_orbits < 1:
            raise ValueError(f"n_orbits={n_orbits}: must be at least 1")
        self.n_orbits = int(n_orbits)
        self.margin = float(margin)
        self.horizon = float(horizon)
        self.watermarks = watermarks
        self.boundaries: list[tuple[int, float]] = []
        self.cuts: list[float] = []
        self.closed: set[tuple[int, float]] = set()
        self.closed_until = -np.inf      # every window ending at or before this is closed
        self.late_cuts = 0

    def add_boundary(self, orbit: int, at: float) -> bool:
        if self.boundaries and orbit <= self.boundaries[-1][0]:
            return False
        self.boundaries.append((int(orbit), float(at)))
        return True

    def add_cut(self, at: float) -> list[RollingWindow]:
        """A cut point (in any order; a repeated one counts once). Returns the windows
        already solved that span it (the cut came after they closed: the cut input's
        watermark was not among ``watermarks``), counted in ``late_cuts``."""
        at = float(at)
        if at in self.cuts:
            return []
        self.cuts.append(at)
        self.cuts.sort()
        spanned = sorted((s.window for s in self.solved.values()
                          if s.window.start < at < s.window.end), key=lambda w: w.end)
        self.late_cuts += len(spanned)
        return spanned

    def windows(self) -> list[RollingWindow]:
        """Every window the boundaries and cuts known define, in order of their end."""
        b = self.boundaries
        cuts = np.asarray(self.cuts, float)
        out: list[RollingWindow] = []
        for k in range(len(b) - 1):
            orbit, start, end = b[k][0], b[k][1], b[k + 1][1]
            first = max(0, k - self.n_orbits + 1)
            inside = cuts[(cuts > start) & (cuts < end)]
            for hi in list(inside) + [end]:     # a cut inside the orbit ends a window there
                before = cuts[cuts < hi]
                lo = max(b[first][1], float(before[-1]) if before.size else -np.inf)
                # the first orbit is the one lo falls in
                j = max([i for i in range(first, k + 1) if b[i][1] <= lo] or [first])
                out.append(RollingWindow(b[j][0], orbit, lo, float(hi)))
        return out

    def closing(self, final: bool = False) -> list[RollingWindow]:
        """The windows that close now (each once), in order of their end."""
        out: list[RollingWindow] = []
        for w in self.windows():
            if w.key in self.closed or w.end <= self.closed_until:
                continue
            if not final and not self.watermarks.passed(w.end + self.margin):
                break
            self.closed.add(w.key)
            out.append(w)
        return out

    def affected(self, lo: float, hi: float) -> list[RollingWindow]:
        """The solved windows that data (or a joined item) over [lo, hi) fall in."""
        return sorted((s.window for s in self.solved.values()
                       if s.window.start < hi and lo < s.window.end), key=lambda w: w.end)

    def keep_from(self) -> float:
        """Data before this are needed by no open window nor one still open to revision:
        the start of the oldest window not closed, or the revision horizon."""
        wm = min(self.watermarks.at.values()) if self.watermarks.at else -np.inf
        open_starts = [w.start for w in self.windows() if w.key not in self.closed
                       and w.end > self.closed_until]
        return min([wm - self.horizon] + open_starts)

    def trim(self) -> None:
        """Forget what no window needs: boundaries and cuts before the oldest window still
        open or revisable, closed keys before that."""
        keep = self.keep_from()
        if not np.isfinite(keep):
            return
        self.forget_ended_before(keep)
        done = [k for k in self.closed if k[1] < keep]
        if done:
            self.closed_until = max(self.closed_until, max(k[1] for k in done))
            self.closed.difference_update(done)
        # keep the boundary of the orbit keep_from falls in, and those after: every window
        # still open starts there or later, so it is cut as it was
        k = max([i for i, (_, s) in enumerate(self.boundaries) if s <= keep] or [0])
        self.boundaries = self.boundaries[k:]
        earliest = self.boundaries[0][1] if self.boundaries else keep
        self.cuts = [c for c in self.cuts if c >= earliest] or self.cuts[-1:]


@dataclasses.dataclass
class _Item(Generic[T]):
    lo: float
    hi: float
    revision: int
    item: T


class Join(Generic[T]):
    """Items of several inputs joined into windows: per input, items keyed (e.g. by orbit or
    first format) with their span [lo, hi] on the axis and a revision. A later revision of a
    key replaces it; its span (and the old one's) is what the windows that used it must be
    re-solved over."""

    def __init__(self, inputs: Sequence[str]):
        self.items: dict[str, dict[Any, _Item[T]]] = {n: {} for n in inputs}
        self.stale = 0

    def add(self, name: str, key: Any, lo: float, hi: float, item: T,
            revision: int = 0) -> tuple[float, float] | None:
        """Take an item. Returns the span it changed when it revises one held (the windows
        overlapping it must be re-solved), None when it is new or stale (a revision not newer
        than the one held: counted in ``stale``, not taken)."""
        held = self.items[name].get(key)
        if held is not None and revision <= held.revision:
            self.stale += 1
            return None
        self.items[name][key] = _Item(float(lo), float(hi), int(revision), item)
        if held is None:
            return None
        return (min(held.lo, float(lo)), max(held.hi, float(hi)))

    def within(self, name: str, lo: float, hi: float) -> list[T]:
        """The latest revision of each item of ``name`` whose span overlaps [lo, hi) (spans
        are half-open too), by span start."""
        found = [v for v in self.items[name].values() if v.lo < hi and v.hi > lo]
        return [v.item for v in sorted(found, key=lambda v: (v.lo, v.hi))]

    def trim_before(self, t: float) -> None:
        """Forget items that end before ``t``."""
        for items in self.items.values():
            for k in [k for k, v in items.items() if v.hi < t]:
                del items[k]

    def __len__(self) -> int:
        return sum(len(v) for v in self.items.values())
