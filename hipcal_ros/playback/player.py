"""The player state machine of replay (no ROS here): waiting for consumers, playing, paused,
finished; seek, a new rate, play-next; credits from flow-controlled consumers.

Pacing: in ``afap`` mode a message goes out only when every flow-controlled consumer of its
topic has fewer than ``window`` messages outstanding (credits), never on a sleep; at a
real-time factor a message goes out when the pacing clock reaches its data time. The clock's
``now()`` is injected, so every transition is testable without DDS or sleeping.
"""
from __future__ import annotations

import dataclasses
import time
from typing import Callable, Iterator, Protocol, Sequence

from .clock import PacingClock
from .credits import Credits, Gate
from .sources import Item

WAITING = "waiting"
PLAYING = "playing"
PAUSED = "paused"
FINISHED = "finished"

#: Exit status of a replay that played everything it could read of a damaged bag.
DAMAGED_INPUT_EXIT = 3
#: Messages per pump at most, so that service calls and credits stay responsive.
BATCH = 256


class Source(Protocol):
    topics: dict[str, str]
    total: int

    def bounds(self) -> tuple[int, int]: ...

    def items(self, start_ns: int | None = None,
              end_ns: int | None = None) -> Iterator[Item]: ...


@dataclasses.dataclass(frozen=True)
class PlayOptions:
    rate: float = 0.0                 # factor of real time; 0 = as fast as possible
    window: int = 512                 # messages a consumer may have outstanding per topic
    start_offset_s: float = 0.0
    duration_s: float = 0.0           # 0: all
    until_utc_s: float = 0.0          # 0: no limit
    loop: bool = False
    start_paused: bool = False
    delay_s: float = 0.0
    expect: Sequence[str] = ()        # consumers to wait for before playing
    consumer_timeout_s: float = 60.0


class Player:
    """See the module docstring. ``pump(publish, matched)`` publishes what is due and
    allowed; ``matched(topic)`` is the number of subscriptions the publisher of ``topic``
    has matched (the gate waits for the announced consumers to be matched)."""

    def __init__(self, source: Source, options: PlayOptions,
                 now: Callable[[], float] = time.monotonic):
        self.source = source
        self.options = options
        self.now = now
        self.credits = Credits(options.window)
        self.gate = Gate(options.expect, options.consumer_timeout_s, now)
        self.clock = PacingClock(options.rate, now)
        self.first_ns, self.last_ns = source.bounds()
        self.state = WAITING
        self.published = 0
        self.last_data_ns: int | None = None
        self.first_publish_wall: float | None = None
        self.ended = False          # nothing more will be published
        self.end_reason = ""        # "complete" | "stopped"
        self._start_at = now() + options.delay_s
        self._paused_when_ready = options.start_paused
        self._rate_mark: tuple[float, float | None] = (now(), None)
        self.achieved_rate = 0.0
        self.restart(self.first_ns + int(options.start_offset_s * 1e9))

    # -- iteration ----------------------------------------------------------------------
    def _end_ns(self) -> int | None:
        ends = []
        o = self.options
        if o.duration_s > 0:
            ends.append(self.first_ns + int((o.start_offset_s + o.duration_s) * 1e9))
        if o.until_utc_s > 0:
            ends.append(int(o.until_utc_s * 1e9))
        return min(ends) if ends else None

    def restart(self, from_ns: int) -> None:
        end = self._end_ns()
        self._items = self.source.items(start_ns=from_ns, end_ns=None if end is None else end + 1)
        self._next: Item | None = None
        self._exhausted = False
        self.clock.unanchor()

    def peek(self) -> Item | None:
        if self._next is None and not self._exhausted:
            self._next = next(self._items, None)
            self._exhausted = self._next is None
        return self._next

    def _emit(self, item: Item, publish: Callable[[Item], None]) -> None:
        if self.first_publish_wall is None:
            self.first_publish_wall = self.now()
        publish(item)
        self.credits.sent(item.topic)
        self.published += 1
        self.last_data_ns = item.stamp_ns
        self._next = None

    # -- the machine --------------------------------------------------------------------
    def pump(self, publish: Callable[[Item], None],
             matched: Callable[[str], int | None] = lambda _t: None, batch: int = BATCH) -> int:
        """Publish what is due and allowed; returns how many were published."""
        if self.state == WAITING:
            if self.now() < self._start_at or not self.gate.check(
                    self.credits, matched, self.source.topics):
                return 0
            self.state = PAUSED if self._paused_when_ready else PLAYING
        if self.ended:
            self.refresh()
            return 0
        if self.state != PLAYING:
            return 0
        count = 0
        while count < batch:
            item = self.peek()
            if item is None:
                if self.options.loop and self.published:
                    self.restart(self.first_ns + int(self.options.start_offset_s * 1e9))
                    continue
                self._end("complete")
                return count
            if not self.clock.anchored:
                self.clock.anchor(item.stamp_ns)
            if self.clock.due_in(item.stamp_ns) > 0 or not self.credits.may_publish(item.topic):
                return count
            self._emit(item, publish)
            count += 1
        return count

    def _end(self, reason: str) -> None:
        self.ended = True
        self.end_reason = reason
        self.refresh()

    def refresh(self) -> None:
        """Finished once ended and every flow-controlled consumer has processed everything
        (call after credits changed, e.g. a consumer was dropped)."""
        if self.ended and self.state != FINISHED and self.credits.drained():
            self.state = FINISHED

    def ack(self, node: str, topic: str, processed: int, final: bool = False,
            matched_publishers: int | None = None, inputs: int | None = None) -> None:
        self.credits.ack(node, topic, processed, final, matched_publishers, inputs)
        self.refresh()

    def stop(self) -> None:
        """Publish nothing more (a stop request or a signal); finished once drained."""
        if not self.ended:
            self._end("stopped")

    def set_paused(self, paused: bool) -> None:
        if self.state == WAITING:
            self._paused_when_ready = paused  # takes effect when the consumers are there
            return
        if self.state == FINISHED or self.ended:
            return
        self.state = PAUSED if paused else PLAYING
        self.clock.unanchor()

    def is_paused(self) -> bool:
        return self.state == PAUSED or (self.state == WAITING and self._paused_when_ready)

    def set_rate(self, rate: float) -> bool:
        if not rate >= 0:
            return False
        self.clock.set_rate(rate)
        return True

    def seek(self, utc_s: float) -> bool:
        # a float of UTC seconds holds ~0.1 µs at today's epoch: round to the microsecond so
        # that seeking to a message's own time lands on it, not just after it
        target = int(round(utc_s * 1e6)) * 1000
        if not (self.first_ns <= target <= self.last_ns) or self.ended:
            return False
        self.restart(target)
        self.last_data_ns = target
        return True

    def play_next(self, publish: Callable[[Item], None]) -> bool:
        """While paused: publish the next message now."""
        item = self.peek() if self.state == PAUSED else None
        if item is None:
            return False
        self._emit(item, publish)
        return True

    # -- status -------------------------------------------------------------------------
    def data_utc_s(self) -> float:
        last = self.last_data_ns
        return (last if last is not None else self.first_ns) * 1e-9

    def fraction_done(self) -> float:
        if self.state == FINISHED and self.end_reason == "complete":
            return 1.0
        total = self.source.total
        span = max(self.last_ns - self.first_ns, 1)
        fraction = (self.published / total if total
                    else (self.data_utc_s() * 1e9 - self.first_ns) / span)
        return float(min(max(fraction, 0.0), 1.0))

    def update_rate(self) -> float:
        """Achieved data seconds per wall second: over the whole playback once finished,
        else since the previous call."""
        now = self.now()
        mark_wall, mark_data = self._rate_mark
        data = self.data_utc_s()
        if self.state == FINISHED and self.first_publish_wall is not None:
            self.achieved_rate = ((data - self.first_ns * 1e-9)
                                  / max(now - self.first_publish_wall, 1e-9))
        elif mark_data is not None and now > mark_wall:
            self.achieved_rate = (data - mark_data) / (now - mark_wall)
        self._rate_mark = (now, data)
        return self.achieved_rate

    def played_s(self) -> float:
        return self.now() - (self.first_publish_wall or self.now())
