"""The player state machine and flow bookkeeping without DDS or sleeping (injected now())."""
import pytest

from hipcal_ros.playback import (
    FINISHED,
    PAUSED,
    PLAYING,
    WAITING,
    Credits,
    Gate,
    InputLedger,
    Item,
    PacingClock,
    Player,
    PlayOptions,
    parse_rate,
)

T0 = 1_000_000_000_000_000_000  # data time of the first message, ns


class FakeClock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class ListSource:
    def __init__(self, n, spacing_s=1.0, topic="/a"):
        self.topics = {topic: "pkg/msg/T"}
        self.total = n
        self._items = [Item(topic, "pkg/msg/T", T0 + int(k * spacing_s * 1e9), b"%d" % k)
                       for k in range(n)]

    def bounds(self):
        return self._items[0].stamp_ns, self._items[-1].stamp_ns

    def items(self, start_ns=None, end_ns=None):
        for item in self._items:
            if start_ns is not None and item.stamp_ns < start_ns:
                continue
            if end_ns is not None and item.stamp_ns >= end_ns:
                return
            yield item


def test_afap_is_held_by_credits_and_finishes_only_when_drained():
    now = FakeClock()
    player = Player(ListSource(10), PlayOptions(window=3, expect=["/c"]), now)
    sent = []
    assert player.pump(sent.append, lambda t: 1) == 0 and player.state == WAITING
    player.ack("/c", "/a", 0)                     # the consumer announces itself
    assert player.pump(sent.append, lambda t: 1) == 3 and player.state == PLAYING
    assert player.pump(sent.append, lambda t: 1) == 0   # window full
    player.ack("/c", "/a", 2)
    assert player.pump(sent.append, lambda t: 1) == 2
    player.ack("/c", "/a", 5)
    player.pump(sent.append)
    player.ack("/c", "/a", 8)
    player.pump(sent.append)
    assert len(sent) == 10 and player.ended and player.state != FINISHED
    player.ack("/c", "/a", 10)
    assert player.state == FINISHED and player.end_reason == "complete"
    assert [i.data for i in sent] == [b"%d" % k for k in range(10)]


def test_gate_waits_for_the_match_then_opens_and_times_out_with_a_warning():
    now = FakeClock()
    credits = Credits(5)
    gate = Gate(["/x"], timeout_s=10.0, now=now)
    credits.ack("/x", "/a", 0)
    assert not gate.check(credits, lambda t: 0, ["/a"])   # announced, not matched
    assert gate.check(credits, lambda t: 1, ["/a"])
    # the reader side: a consumer whose own subscription has not matched us yet holds the gate
    one_sided = Gate(["/y"], timeout_s=10.0, now=now)
    credits.ack("/y", "/a", 0, matched_publishers=0)
    assert not one_sided.check(credits, lambda t: 2, ["/a"])
    credits.ack("/y", "/a", 0, matched_publishers=1)
    assert one_sided.check(credits, lambda t: 2, ["/a"])
    late = Gate(["/never"], timeout_s=10.0, now=now)
    assert not late.check(credits, lambda t: 1, ["/a"])
    now.t += 11.0
    assert late.check(credits, lambda t: 1, ["/a"]) and "/never" in late.warning


def test_gate_waits_for_an_ack_on_every_input_a_consumer_says_it_has():
    # a consumer acks topic by topic: with the ack of /a in and that of /b on its way, /b
    # looked like a topic the consumer does not take, the gate opened, and what went out on
    # /b before the consumer's reader matched was lost (replay then waited at 100 % forever)
    now = FakeClock()
    credits = Credits(5)
    gate = Gate(["/rec"], timeout_s=10.0, now=now)
    credits.ack("/rec", "/a", 0, matched_publishers=1, inputs=3)
    assert not gate.check(credits, lambda t: 1 if t == "/a" else 0, ["/a", "/b"])
    credits.ack("/rec", "/b", 0, matched_publishers=1, inputs=3)
    assert not gate.check(credits, lambda t: 1, ["/a", "/b"])
    credits.hear("/rec", "/elsewhere", inputs=3)      # an input from another producer
    assert gate.check(credits, lambda t: 1, ["/a", "/b"])
    # a consumer that has left (its final ack) is no match to wait for: a node whose only
    # consumer, the recorder, had finished before its gate opened waited 60 s for it
    gone = Gate(["/rec"], timeout_s=10.0, now=now)
    credits.ack("/rec", "/c", 5, final=True, matched_publishers=1, inputs=3)
    assert gone.check(credits, lambda t: 0, ["/c"])
    # a consumer that does not say how many inputs it has is taken at its word, as before
    quiet = Gate(["/old"], timeout_s=10.0, now=now)
    credits.ack("/old", "/a", 0)
    assert quiet.check(credits, lambda t: 2, ["/a"])


def test_rate_paces_by_the_injected_clock_and_pause_reanchors():
    now = FakeClock()
    player = Player(ListSource(5, spacing_s=10.0), PlayOptions(rate=10.0), now)
    sent = []
    player.pump(sent.append)
    assert len(sent) == 1                         # the rest is 1 s of wall apart each
    now.t += 0.99
    player.pump(sent.append)
    assert len(sent) == 1
    now.t += 0.02
    player.pump(sent.append)
    assert len(sent) == 2
    player.set_paused(True)
    now.t += 100.0
    assert player.pump(sent.append) == 0 and player.state == PAUSED
    assert player.play_next(sent.append) and len(sent) == 3
    player.set_paused(False)
    player.pump(sent.append)                      # re-anchored: the next is due now
    assert len(sent) == 4
    assert player.set_rate(0.0)
    player.pump(sent.append)
    assert len(sent) == 5 and player.state == FINISHED   # no consumers: drained at once


def test_seek_stop_loop_and_limits():
    now = FakeClock()
    player = Player(ListSource(10), PlayOptions(start_offset_s=2.0, duration_s=4.0), now)
    sent = []
    player.pump(sent.append)
    assert [i.data for i in sent] == [b"2", b"3", b"4", b"5", b"6"]
    player = Player(ListSource(10), PlayOptions(start_paused=True), now)
    player.pump(sent.append)
    assert player.is_paused() and player.seek((T0 + 7e9) * 1e-9)
    sent.clear()
    player.set_paused(False)
    player.pump(sent.append)
    assert sent[0].data == b"7"
    player = Player(ListSource(10), PlayOptions(), now)
    player.stop()
    assert player.state != PLAYING and player.ended and player.end_reason == "stopped"
    looped = Player(ListSource(3), PlayOptions(loop=True), now)
    sent.clear()
    looped.pump(sent.append, batch=7)
    assert [i.data for i in sent] == [b"0", b"1", b"2", b"0", b"1", b"2", b"0"]
    assert not looped.ended


def test_input_ledger_credits_an_input_only_once_its_outputs_are_out():
    ledger = InputLedger()
    ledger.add_topic("/in")
    ledger.receive("/in", [1])        # produced one output (given=1)
    ledger.receive("/in", [1])        # produced nothing more
    ledger.receive("/in", [3])        # produced two more
    assert ledger.settle([0]) == 0 and ledger.processed["/in"] == 0
    assert ledger.settle([1]) == 2 and ledger.processed["/in"] == 2
    assert ledger.settle([2]) == 0
    assert ledger.settle([3]) == 1 and ledger.processed["/in"] == 3
    assert not ledger.ended("/in")
    ledger.saw_producers("/in", 2)
    ledger.end("/in", "/p1", 2)
    assert ledger.expected("/in") is None      # the second producer has not ended
    ledger.end("/in", "/p2", 2)
    assert ledger.expected("/in") == 4 and not ledger.ended("/in")
    ledger.receive("/in", [3])
    assert ledger.ended("/in") and ledger.all_ended()


def test_an_expected_producer_the_graph_has_not_shown_holds_the_end_of_input():
    # replaying a solutions bag: replay and a late orbit node both publish /events; the
    # recorder's graph showed replay only, took replay's FlowEnd for the topic's end and left
    # before orbit's: orbit then waited for it until its consumer timeout
    ledger = InputLedger()
    ledger.add_topic("/events")
    ledger.saw_producers("/events", 1)
    ledger.receive("/events", [])
    ledger.end("/events", "/replay", 1)
    ledger.producer_ended("/replay")
    assert ledger.all_ended() and not ledger.all_ended(expect_producers={"/replay", "/orbit"})
    ledger.producer_ended("/orbit")   # its FlowEnd, on whichever topic
    assert ledger.all_ended(expect_producers={"/replay", "/orbit"})


def test_pacing_clock_and_rate_parsing():
    now = FakeClock()
    clock = PacingClock(2.0, now)
    clock.anchor(0)
    assert clock.due_in(int(4e9)) == pytest.approx(2.0)
    now.t += 1.0
    assert clock.data_now_ns() == int(2e9)
    assert parse_rate("afap") == 0.0 and parse_rate("100") == 100.0 and parse_rate(3) == 3.0
    for bad in ("fast", -1, float("nan"), float("inf"), None):
        with pytest.raises(ValueError):
            parse_rate(bad)


def test_a_topic_never_has_more_outstanding_than_its_publishers_depth():
    credits = Credits(512)
    credits.limit("/shallow", 100)
    credits.ack("/c", "/shallow", 0)
    credits.ack("/c", "/deep", 0)
    credits.sent("/shallow", 99)
    credits.sent("/deep", 99)
    assert credits.may_publish("/shallow") and credits.may_publish("/deep")
    credits.sent("/shallow")
    credits.sent("/deep")
    assert not credits.may_publish("/shallow") and credits.may_publish("/deep")
    assert credits.window_of("/shallow") == 100 and credits.window_of("/deep") == 512
    credits.ack("/c", "/shallow", 1)
    assert credits.may_publish("/shallow")
