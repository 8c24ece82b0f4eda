"""Flow control on every edge (no ROS here): the producer's side (credits per consumer, the gate
that holds a producer until its expected consumers are there) and the consumer's side (what
may be acknowledged, and when each input stream has ended).

The protocol (DESIGN.md, streaming rules): a consumer announces itself and credits what it has
processed per topic (FlowAck); a producer keeps at most ``window`` messages outstanding for
its slowest consumer; a consumer credits an input message only once every output derived from
it has been published, so backpressure travels upstream through a chain; every producer ends
each stream with the number of messages it published (FlowEnd), and a consumer's input has
ended once it has received that many.
"""
from __future__ import annotations

import collections
from typing import Callable, Iterable, Sequence


class Credits:
    """Producer side, per topic: messages published and what each flow-controlled consumer
    has processed."""

    def __init__(self, window: int):
        self.window = window
        #: topic -> the most outstanding its publisher's history can hold (see limit)
        self.limits: dict[str, int] = {}
        self.published: dict[str, int] = {}
        self.processed: dict[str, dict[str, int]] = {}
        self.final: set[tuple[str, str]] = set()
        #: (consumer, topic) -> publishers its subscription has matched, as it last said
        self.reader_matched: dict[tuple[str, str], int] = {}
        #: consumer -> flow-controlled input topics it says it has (0 or absent: not said)
        self.inputs: dict[str, int] = {}
        #: consumer -> topics (ours or not) it has acked
        self.heard: dict[str, set[str]] = {}

    def ack(self, node: str, topic: str, processed: int, final: bool = False,
            matched_publishers: int | None = None, inputs: int | None = None) -> None:
        consumers = self.processed.setdefault(topic, {})
        consumers[node] = max(consumers.get(node, 0), int(processed))
        if matched_publishers is not None:
            self.reader_matched[(node, topic)] = int(matched_publishers)
        if final:
            self.final.add((node, topic))
        self.hear(node, topic, inputs)

    def hear(self, node: str, topic: str, inputs: int | None) -> None:
        """An ack of ``node`` for ``topic``, which need not be ours: a consumer's inputs may come
        from several producers, and each producer counts them all (see partly_announced)."""
        self.heard.setdefault(node, set()).add(topic)
        if inputs:
            self.inputs[node] = int(inputs)

    def reader_unmatched(self, topic: str) -> list[str]:
        """Consumers of ``topic`` whose own subscription has not matched a publisher yet (the
        reader side of the DDS match can lag the writer side: a message sent then is lost)."""
        return [n for n in self.processed.get(topic, {})
                if self.reader_matched.get((n, topic), 1) < 1 and (n, topic) not in self.final]

    def partly_announced(self) -> list[str]:
        """Consumers from which acks of fewer topics have arrived than they say they have (a
        consumer sends one ack per topic: until the last has arrived, a topic whose ack is on
        its way looks like one the consumer does not take, and what goes out there is lost)."""
        return sorted(n for n, k in self.inputs.items()
                      if n in self.consumers() and len(self.heard.get(n, ())) < k)

    def consumers(self) -> set[str]:
        """Every consumer that has announced itself on any topic."""
        return {node for c in self.processed.values() for node in c}

    def outstanding(self, topic: str) -> int:
        """Messages of ``topic`` published but not yet processed by the slowest consumer
        (consumers that said they stop do not hold the stream back)."""
        consumers = [p for n, p in self.processed.get(topic, {}).items()
                     if (n, topic) not in self.final]
        if not consumers:
            return 0
        return self.published.get(topic, 0) - min(consumers)

    def holding(self) -> str:
        """Who holds what back, for a log line: 'topic: consumer (n outstanding), ...'."""
        parts = []
        for topic in sorted(self.published):
            for node, done in sorted(self.processed.get(topic, {}).items()):
                left = self.published[topic] - done
                if left > 0 and (node, topic) not in self.final:
                    parts.append(f"{topic}: {node} ({left} outstanding)")
        return ", ".join(parts)

    def limit(self, topic: str, depth: int) -> None:
        """``topic`` is published keep_last ``depth``: never more outstanding than that. A
        reliable keep_last writer (and a reader of the contract's equal depth) drops its oldest
        sample once ``depth`` are unacknowledged (or untaken), so a larger window loses
        messages to a consumer slow to take them (seen: a solutions bag replayed afap with the
        window of 512 to a clock node whose corrected-times reader holds 100)."""
        self.limits[topic] = max(1, int(depth))

    def window_of(self, topic: str) -> int:
        return min(self.window, self.limits.get(topic, self.window))

    def may_publish(self, topic: str) -> bool:
        return self.outstanding(topic) < self.window_of(topic)

    def sent(self, topic: str, count: int = 1) -> None:
        self.published[topic] = self.published.get(topic, 0) + count

    def drained(self, topics: Iterable[str] | None = None) -> bool:
        """Every consumer has processed everything published (on ``topics``, default all)."""
        return all(self.outstanding(t) <= 0 for t in (self.published if topics is None
                                                       else topics))

    def drop(self, node: str) -> list[str]:
        """Stop waiting for ``node`` (it left without its last credit); returns the topics
        it was holding back (those published on)."""
        dropped = [t for t, c in self.processed.items()
                   if node in c and (node, t) not in self.final]
        for topic in dropped:
            self.final.add((node, topic))
        return [t for t in dropped if t in self.published]


class Gate:
    """Holds a producer until every expected consumer has announced itself, the producer's
    publishers match every consumer announced on their topics and each such consumer says its
    subscription has matched a publisher, so that no message goes out before it can arrive. Opens anyway after ``timeout_s`` (``warning`` says what was missing).
    """

    def __init__(self, expect: Iterable[str], timeout_s: float, now: Callable[[], float]):
        self.expect = {e for e in expect if e}
        self.timeout_s = timeout_s
        self.now = now
        self.since: float | None = None
        self.open = False
        self.warning = ""
        #: expected consumers still not announced when the gate opened on its timeout
        self.missing_expected: list[str] = []

    def check(self, credits: Credits, matched: Callable[[str], int | None],
              topics: Iterable[str]) -> bool:
        """``matched(topic)``: subscriptions matched by this producer's publisher of ``topic``
        (None: the producer has no publisher of it)."""
        if self.open:
            return True
        t = self.now()
        if self.since is None:
            self.since = t
        missing = (self.expect - credits.consumers()) | set(credits.partly_announced())
        unmatched = []
        for topic in topics:
            # a consumer that has said its last (final) has left: no match to wait for
            announced = sum(1 for n in credits.processed.get(topic, {})
                            if (n, topic) not in credits.final)
            count = matched(topic)
            # both sides of each match: our writer sees the readers, each reader our writer
            if count is not None and (count < announced or credits.reader_unmatched(topic)):
                unmatched.append(topic)
        if not missing and not unmatched:
            self.open = True
        elif t - self.since >= self.timeout_s:
            self.open = True
            self.missing_expected = sorted(self.expect - credits.consumers())
            self.warning = (f"after {self.timeout_s:.0f} s: consumers not announced (on "
                            f"every input) {sorted(missing)}, topics not matched {sorted(unmatched)}; "
                            "publishing anyway")
        return self.open


class InputLedger:
    """Consumer side. Each received message gets a ticket holding, per output, how many
    messages that output had been given when the input was processed; the input counts as
    processed (and is credited upstream) once every output has published that many. Ends of
    stream are kept per topic and producer."""

    def __init__(self) -> None:
        self.received: dict[str, int] = collections.defaultdict(int)
        self.processed: dict[str, int] = collections.defaultdict(int)
        self._tickets: collections.deque[tuple[str, tuple[int, ...]]] = collections.deque()
        self.ends: dict[str, dict[str, int]] = collections.defaultdict(dict)
        self.producers_seen: dict[str, int] = collections.defaultdict(int)
        self.producers_ended: set[str] = set()   # sent a FlowEnd on any topic

    def add_topic(self, topic: str) -> None:
        self.received[topic] += 0
        self.processed[topic] += 0

    def receive(self, topic: str, output_marks: Sequence[int]) -> None:
        self.received[topic] += 1
        self._tickets.append((topic, tuple(output_marks)))

    def settle(self, published: Sequence[int]) -> int:
        """Mark as processed every input whose outputs are all published; returns how many."""
        settled = 0
        while self._tickets:
            topic, marks = self._tickets[0]
            if any(m > (published[k] if k < len(published) else 0) for k, m in enumerate(marks)):
                break
            self._tickets.popleft()
            self.processed[topic] += 1
            settled += 1
        return settled

    def end(self, topic: str, producer: str, published: int) -> None:
        self.ends[topic][producer] = int(published)

    def producer_ended(self, producer: str) -> None:
        self.producers_ended.add(producer)

    def saw_producers(self, topic: str, count: int) -> None:
        self.producers_seen[topic] = max(self.producers_seen[topic], int(count))

    def expected(self, topic: str) -> int | None:
        """Messages the ended producers of ``topic`` published, None until all have ended."""
        ends = self.ends.get(topic, {})
        if not ends or len(ends) < self.producers_seen.get(topic, 0):
            return None
        return sum(ends.values())

    def ended(self, topic: str) -> bool:
        expected = self.expected(topic)
        return expected is not None and self.received.get(topic, 0) >= expected

    def all_ended(self, topics: Iterable[str] | None = None,
                  expect_producers: Iterable[str] = ()) -> bool:
        """Every input (of ``topics``) has ended, and each of ``expect_producers`` has ended
        some stream: a producer the graph has not shown yet counts as none, and the others'
        ends alone would end a topic it publishes on too."""
        names = list(self.received if topics is None else topics)
        return (bool(names) and set(expect_producers) <= self.producers_ended
                and all(self.ended(t) for t in names))
