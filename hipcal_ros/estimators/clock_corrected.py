"""The corrected stream the clock stage re-publishes (``/hipcal/time/corrected``), numpy only.

It is the tagged one (``/hipcal/time/tagged``) with the clock's bridged delays in force
applied (:func:`hipcal_ros.corrected_times.apply_bridges`: flag bit 2 gives way to bit 3,
``FLAG_DELAY_BRIDGED``), published by the clock since the clock consumes the tagged stream
(a stage graph without cycles, a DDS run that does not depend on the order of arrival): each
tagged block (its latest revision) goes out once the clock has published the solutions, and
so the bridges, of every orbit its formats fall in (at the end of the data, or a stop, as it
stands), and again with ``revision`` + 1 (the clock's own count per block) each time what it
publishes changes: a later revision of the tagged block or a revised set of bridges. Its
header stamp is the clock's data watermark then, as the solutions'. A block is dropped once
it is behind the rows the clock keeps (``keep_from``).

:class:`CorrectedStream` holds the blocks and the bridges in force per orbit; the clock
stage (:class:`hipcal_ros.estimators.clock.ClockStage`) tells it of each tagged block it
took, each orbit's bridges it published, and when its orbits close, a batch of revisions
ends or its rows are trimmed, and sends what it returns.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Callable

import numpy as np

from ..blocks import StationDelayCalibration, TimeCorrectionBlock, stamp_ns
from ..corrected_times import VALIDITY_SLACK_S, apply_bridges, latest_bridges
from ..framework.windows import OrbitWindows
from .base import Emitted


@dataclasses.dataclass
class _CorrectedBlock:
    """One tagged block as the clock re-publishes it on the corrected stream."""

    tagged: TimeCorrectionBlock                   # its latest revision
    lo: float                                     # its emission UTC span, s
    hi: float
    published: TimeCorrectionBlock | None = None  # the corrected block last published


def _block_key(block: TimeCorrectionBlock) -> tuple[int, int, int]:
    """What names a tagged block across its revisions (the same formats)."""
    fc = block.format_counter
    return (int(fc[0]), int(fc[-1]), int(fc.size))


def _same_block(a: TimeCorrectionBlock, b: TimeCorrectionBlock) -> bool:
    """Same corrected content (revision and stamp aside), float64 bit for bit."""
    if a.quality != b.quality:
        return False
    for name in a.ARRAYS:
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        if x.shape != y.shape:
            return False
        if x.dtype.kind == "f" and y.dtype.kind == "f":
            if not np.array_equal(x, y, equal_nan=True):
                return False
        elif not np.array_equal(x, y):
            return False
    return True


class CorrectedStream:
    """The tagged blocks by key, in the order they came, and the bridges in force per orbit
    (those of its solution's latest revision published), over the clock's orbit windows
    (``windows``: which orbits are closed, the watermark, ``keep_from``). ``reject`` counts a
    block refused (the stage's :meth:`~hipcal_ros.estimators.base.Stage.reject`); what goes
    out is published on ``topic``."""

    def __init__(self, windows: OrbitWindows[Any], reject: Callable[[str, str], None],
                 topic: str):
        self.windows = windows
        self.reject = reject
        self.topic = topic
        self.blocks: dict[tuple[int, int, int], _CorrectedBlock] = {}
        self.waiting: dict[tuple[int, int, int], _CorrectedBlock] = {}   # not published yet
        # published blocks a batch of revisions changed, re-published when its re-solves are
        # done (:meth:`flush`), with the bridges they give
        self.dirty: dict[tuple[int, int, int], _CorrectedBlock] = {}
        self.bridges_in_force: dict[int, list[StationDelayCalibration]] = {}
        self._in_force: list[StationDelayCalibration] | None = []    # latest_bridges of them
        self.published = 0
        self.revisions = 0

    def take(self, tagged: TimeCorrectionBlock, fitted: TimeCorrectionBlock,
             in_batch: bool) -> list[Emitted]:
        """Take a tagged block (after the clock took its formats, ``fitted``: so that the
        bridges its re-solves publish are in force) into the corrected stream: a revision of
        a block already published goes out again if what it gives changed (``in_batch``: a
        batch of revisions is open, once it ends, :meth:`flush`); a new one waits for its
        orbits (:meth:`release`)."""
        key = _block_key(tagged)
        lo, hi = float(fitted.utc_emit_s.min()), float(fitted.utc_emit_s.max())
        entry = self.blocks.get(key)
        if entry is None:
            if tagged.revision > 0 and hi < self.windows.keep_from():
                # its corrected block was dropped (behind every row the clock keeps): the
                # clock counted its formats revision_too_late
                self.reject("corrected_revision_too_late", f"tagged block of formats {key[0]}-"
                            f"{key[1]} revised after it left the clock's revision horizon")
                return []
            self.blocks[key] = self.waiting[key] = _CorrectedBlock(tagged, lo, hi)
            return self.release(final=False)
        if tagged.revision < entry.tagged.revision:
            return []     # an older revision than the one held (Samples' rule)
        entry.tagged, entry.lo, entry.hi = tagged, lo, hi
        out: list[Emitted] = []
        if entry.published is not None:
            if in_batch:     # a batch of revisions: once, after its re-solves
                self.dirty[key] = entry
            else:
                out += self._republish(entry)
        return out + self.release(final=False)

    def _closed_until(self) -> float:
        """Every format before this emission UTC falls in an orbit the clock has closed
        (its solution and bridges published)."""
        w = self.windows
        if w.closed_through is None:
            return -np.inf
        return next((start for orbit, start, _ in w.boundaries if orbit > w.closed_through),
                    np.inf)

    def release(self, final: bool) -> list[Emitted]:
        """The tagged blocks not yet published whose orbits are all closed (every one at the
        end), in the order they came."""
        until = np.inf if final else self._closed_until()
        out: list[Emitted] = []
        for key in [k for k, e in self.waiting.items() if e.hi < until]:
            out += self._republish(self.waiting.pop(key))
        return out

    def flush(self) -> list[Emitted]:
        """A batch of revisions ended (its re-solves published): the blocks it changed that
        the new bridges did not re-publish."""
        out: list[Emitted] = []
        for entry in self.dirty.values():
            out += self._republish(entry)
        self.dirty.clear()
        return out

    def bridges_changed(self, orbit: int, bridges: list[StationDelayCalibration]
                        ) -> list[Emitted]:
        """Orbit ``orbit``'s bridges in force are now ``bridges``: the corrected blocks
        published that its old or new ones reach go out again where they change."""
        old = self.bridges_in_force.get(orbit, [])
        self.bridges_in_force[orbit] = bridges
        self._in_force = None
        both = old + bridges
        if not both:
            return []
        lo = min(b.valid_from_utc_s for b in both) - VALIDITY_SLACK_S
        hi = max(b.valid_to_utc_s for b in both) + VALIDITY_SLACK_S
        out: list[Emitted] = []
        for entry in self.blocks.values():
            if entry.published is not None and entry.hi >= lo and entry.lo <= hi:
                out += self._republish(entry)
        return out

    def _republish(self, entry: _CorrectedBlock) -> list[Emitted]:
        """``entry``'s corrected block with the bridges in force: its first publication
        (revision 0), or the next revision if it changed, else nothing."""
        if self._in_force is None:
            self._in_force = latest_bridges(
                [b for orbit in sorted(self.bridges_in_force)
                 for b in self.bridges_in_force[orbit]])
        block = apply_bridges(entry.tagged, self._in_force)
        last = entry.published
        if last is not None and _same_block(block, last):
            return []
        watermark = self.windows.watermark
        block = dataclasses.replace(
            block, revision=0 if last is None else last.revision + 1,
            stamp_utc_ns=stamp_ns(watermark if np.isfinite(watermark) else entry.hi))
        entry.published = block
        self.published += 1
        self.revisions += last is not None
        return [(self.topic, block)]

    def trim(self) -> None:
        """Bounded memory: the corrected blocks published behind every row the clock keeps,
        and the bridges in force of orbits no longer revisable that no block held reaches."""
        keep_from = self.windows.keep_from()
        # in the order they came, which is that of data time but for late blocks: a late one
        # goes when those before it have
        dropped = 0
        while self.blocks:
            key, entry = next(iter(self.blocks.items()))
            if entry.published is None or entry.hi >= keep_from:
                break
            del self.blocks[key]
            dropped += 1
        if not dropped:
            return
        first = min((e.lo for e in self.blocks.values()), default=np.inf)
        for orbit in [o for o, bs in self.bridges_in_force.items()
                      if o not in self.windows.solved
                      and all(b.valid_to_utc_s + VALIDITY_SLACK_S < first for b in bs)]:
            del self.bridges_in_force[orbit]
            self._in_force = None
