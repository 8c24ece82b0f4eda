"""replay: raw telemetry from a bag (or the simulator on the fly) onto topics, as fast as
the flow-controlled consumers take it without losing a message, or at a real-time factor.

Parameters follow ``ros2 bag play``; services under ~/ like rosbag2's player.
"""
from __future__ import annotations

import time

from hipcal_msgs.msg import FlowAck, ReplayStatus
from hipcal_msgs.srv import GetRate, IsPaused, PlayNext, Seek, SetRate
from rcl_interfaces.msg import ParameterDescriptor
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import Trigger

from ..convert import message_class, utc_s_to_stamp
from ..playback import BagSource, Clock, Credits, Selection, SimSource, parse_rate, qos_for
from ..topics import FLOW_TOPIC, QosSpec
from . import qos
from .base import HipcalNode

PUMP_PERIOD_S = 0.001
BATCH = 256          # messages per pump at most, so that service calls stay responsive
STATUS_PERIOD_S = 0.5
PROGRESS_LOG_S = 10.0


def _iso(utc_s: float) -> str:
    import datetime as dt
    return dt.datetime.fromtimestamp(utc_s, dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S")


class ReplayNode(HipcalNode):
    ends_run = True

    def __init__(self, **kwargs):
        super().__init__("replay", **kwargs)
        bag = self.param("bag", "", "Bag directory or .mcap file to play; empty: the simulator")
        self.declare_parameter("rate", "afap", ParameterDescriptor(
            description="Playback rate: a factor of real time (e.g. 100), or 'afap' for as fast "
            "as the flow-controlled consumers take it", dynamic_typing=True))
        self.rate = parse_rate(self.get_parameter("rate").value)
        self.start_offset_s = self.param("start_offset", 0.0, "Start this far into the bag, s",
                                         min_value=0.0)
        self.duration_s = self.param("playback_duration", 0.0,
                                     "Play this much data time, s (0: all)", min_value=0.0)
        self.until_utc_s = self.param("playback_until", 0.0,
                                      "Stop at this data time, UTC POSIX s (0: no limit)")
        self.loop = self.param("loop", False, "Start again at the end")
        selection = Selection(
            self.param("topics", [""], "Topics to play (empty: all)", element_type=str),
            self.param("regex", "", "Play topics matching this regular expression"),
            self.param("exclude_regex", "", "Do not play topics matching this regular expression"))
        selection.topics = [t for t in selection.topics if t]
        self.clock_hz = self.param("clock", 0.0, "Publish /clock at this wall rate, Hz (0: no)",
                                   min_value=0.0)
        self.paused = self.param("start_paused", False, "Start paused")
        self.delay_s = self.param("delay", 0.0, "Wait this long before playing, s", min_value=0.0)
        self.window = self.param("window", 512, "Messages a flow-controlled consumer may have "
                                 "outstanding per topic", min_value=1, max_value=100000)
        self.expect = [n for n in self.param(
            "expect_consumers", [""], "Fully qualified names of flow-controlled consumers to "
            "wait for before playing", element_type=str) if n]
        self.consumer_timeout_s = self.param("consumer_timeout", 60.0,
                                             "Give up waiting for expect_consumers after, s")
        sim_days = self.param("sim_days", 1.0, "Simulator source: days to simulate", min_value=0.0)
        sim_seed = self.param("sim_seed", 1, "Simulator source: seed")
        sim_start = self.param("sim_start", "", "Simulator source: start date (empty: scenario's)")
        sim_scenario = self.param("sim_scenario", "", "Simulator source: scenario file")
        sim_truth = self.param("sim_truth_dir", "", "Simulator source: where to write the truth")
        self.exit_when_done = self.param("exit_when_done", True, "Exit when playback ends")

        self.source = (BagSource(bag, selection) if bag else
                       SimSource(sim_days, sim_seed, sim_start, sim_scenario, sim_truth, selection))
        for note in self.source.notes:
            self.get_logger().info(note)
        self.publishers_by_topic = {}
        for topic, type_name in self.source.topics.items():
            self.publishers_by_topic[topic] = self.create_publisher(
                message_class(type_name), topic,
                qos.profile(qos_for(topic, self.source.qos.get(topic, []))))
        # credits name topics as the consumers see them: resolved (remapped) names
        self._bag_topic = {pub.topic_name: topic for topic, pub in self.publishers_by_topic.items()}
        self.credits = Credits(self.window)
        self.clock = Clock(self.rate)
        self.first_ns, self.last_ns = self.source.bounds()
        self._restart(self.first_ns + int(self.start_offset_s * 1e9))
        self.published = 0
        self._last_data_ns: int | None = None  # data time of the last block published
        self._t_first = None
        self._start_paused = self.paused
        self.state = ReplayStatus.STATE_WAITING
        self._wall_start = time.monotonic() + self.delay_s
        self._rate_mark = (time.monotonic(), None)
        self._last_progress_log = time.monotonic()
        self._seen_consumers: dict[str, int] = {}  # consumer -> checks missing from the graph
        self.achieved_rate = 0.0

        self.create_subscription(FlowAck, FLOW_TOPIC.name, self._on_ack, qos.FLOW)
        self.status_pub = self.create_publisher(ReplayStatus, "~/status", qos.REPLAY_STATUS)
        self.clock_pub = (self.create_publisher(ClockMsg, "/clock", qos.profile(QosSpec(depth=10)))
                          if self.clock_hz > 0 else None)
        if self.clock_pub is not None:
            self.create_timer(1.0 / self.clock_hz, self._publish_clock)
        self.create_timer(PUMP_PERIOD_S, self.pump)
        self.create_timer(STATUS_PERIOD_S, self._status)
        for name, srv, handler in (
                ("pause", Trigger, self._srv_pause), ("resume", Trigger, self._srv_resume),
                ("toggle_paused", Trigger, self._srv_toggle), ("is_paused", IsPaused, self._srv_is_paused),
                ("get_rate", GetRate, self._srv_get_rate), ("set_rate", SetRate, self._srv_set_rate),
                ("seek", Seek, self._srv_seek), ("play_next", PlayNext, self._srv_play_next),
                ("stop", Trigger, self._srv_stop)):
            self.create_service(srv, f"~/{name}", handler)
        self.get_logger().info(
            f"replay: {len(self.source.topics)} topic(s), {self.source.total or 'unknown'} "
            f"message(s), rate {'afap' if self.rate <= 0 else self.rate}")

    # -- source iteration ---------------------------------------------------------------
    def _end_ns(self) -> int | None:
        ends = []
        if self.duration_s > 0:
            ends.append(self.first_ns + int((self.start_offset_s + self.duration_s) * 1e9))
        if self.until_utc_s > 0:
            ends.append(int(self.until_utc_s * 1e9))
        return min(ends) if ends else None

    def _restart(self, from_ns: int) -> None:
        end = self._end_ns()
        self._items = self.source.items(start_ns=from_ns, end_ns=None if end is None else end + 1)
        self._next = None
        self._exhausted = False
        self.clock.anchor_wall = None

    def _peek(self):
        if self._next is None and not self._exhausted:
            self._next = next(self._items, None)
            self._exhausted = self._next is None
        return self._next

    def _publish(self, item) -> None:
        if self._t_first is None:
            self._t_first = time.monotonic()
        self.publishers_by_topic[item.topic].publish(item.data)
        self.credits.sent(item.topic)
        self.published += 1
        self.counters[f"published{item.topic}"] += 1
        self._last_data_ns = item.stamp_ns
        self._next = None

    # -- pacing -------------------------------------------------------------------------
    def pump(self) -> None:
        """Publish what is due and allowed; called by the timer and by every credit."""
        if self.state == ReplayStatus.STATE_WAITING:
            self._check_ready()
        if self.done or self.state != ReplayStatus.STATE_PLAYING:
            return
        if self.state == ReplayStatus.STATE_WAITING:
            return
        for _ in range(BATCH):
            item = self._peek()
            if item is None:
                self._at_end()
                return
            if self.clock.anchor_wall is None:
                self.clock.anchor(item.stamp_ns)
            if self.clock.due(item.stamp_ns) > 0 or not self.credits.may_publish(item.topic):
                return
            self._publish(item)

    def _check_ready(self) -> None:
        """Leave the waiting state once the delay is over and every expected consumer has
        announced itself and is matched by the publishers of the topics it consumes (so that
        no message goes out before it can arrive)."""
        now = time.monotonic()
        if now < self._wall_start:
            return
        missing = set(self.expect) - self.credits.consumers()
        unmatched = [t for t, consumers in self.credits.processed.items()
                     if t in self.publishers_by_topic
                     and self.publishers_by_topic[t].get_subscription_count() < len(consumers)]
        if (missing or unmatched) and now - self._wall_start < self.consumer_timeout_s:
            return
        if missing or unmatched:
            self.get_logger().warning(
                f"after {self.consumer_timeout_s:.0f} s: consumers not announced {sorted(missing)}, "
                f"topics not matched {sorted(unmatched)}; playing anyway")
        self.state = ReplayStatus.STATE_PAUSED if self._start_paused else ReplayStatus.STATE_PLAYING
        self._status()

    def _at_end(self) -> None:
        if self.loop and self.published:
            self._restart(self.first_ns + int(self.start_offset_s * 1e9))
            return
        if not self.credits.drained():
            return  # wait until every flow-controlled consumer has processed everything
        self.state = ReplayStatus.STATE_FINISHED
        self._status()
        played_s = time.monotonic() - (self._t_first or time.monotonic())
        self.get_logger().info(f"replay finished: {self.published} message(s) in {played_s:.2f} s "
                               f"({self.published / max(played_s, 1e-9):.0f} msg/s)")
        if self.exit_when_done:
            self.done = True

    def _on_ack(self, msg: FlowAck) -> None:
        topic = self._bag_topic.get(msg.topic)
        if topic is not None:
            self.credits.ack(msg.node, topic, msg.processed, msg.final)
            self.pump()

    # -- status -------------------------------------------------------------------------
    def _data_utc_s(self) -> float:
        last = self._last_data_ns
        return (last if last is not None else self.first_ns) * 1e-9

    def _drop_vanished_consumers(self) -> None:
        """A consumer that left the graph without its final credit (it crashed) must not
        hold playback forever. The graph learns of nodes later than their first credit
        arrives, so only a consumer once seen in the graph and then missing from it at two
        checks in a row counts as gone."""
        present = {(ns.rstrip("/") + "/" + name) for name, ns in
                   self.get_node_names_and_namespaces()}
        for topic, consumers in self.credits.processed.items():
            for node in consumers:
                if node in present:
                    self._seen_consumers[node] = 0
                    continue
                if node not in self._seen_consumers or (node, topic) in self.credits.final:
                    continue
                self._seen_consumers[node] += 1
                if self._seen_consumers[node] >= 2:
                    self.credits.final.add((node, topic))
                    self.reject("consumer_vanished", f"consumer {node} of {topic} left without "
                                "its last credit; no longer waiting for it")

    def _status(self) -> None:
        now = time.monotonic()
        if self.state != ReplayStatus.STATE_WAITING:
            self._drop_vanished_consumers()
        mark_wall, mark_data = self._rate_mark
        data = self._data_utc_s()
        if self.state == ReplayStatus.STATE_FINISHED and self._t_first is not None:
            # the rate over the whole playback, not over the last (idle) interval
            self.achieved_rate = (data - self.first_ns * 1e-9) / max(now - self._t_first, 1e-9)
        elif mark_data is not None and now > mark_wall:
            self.achieved_rate = (data - mark_data) / (now - mark_wall)
        self._rate_mark = (now, data)
        span = max(self.last_ns - self.first_ns, 1)
        fraction = (self.published / self.source.total if self.source.total
                    else (data * 1e9 - self.first_ns) / span)
        if self.state == ReplayStatus.STATE_FINISHED:
            fraction = 1.0
        msg = ReplayStatus(state=self.state, data_utc_s=data, fraction_done=float(min(max(fraction, 0.0), 1.0)),
                           achieved_rate=float(self.achieved_rate), messages_published=self.published,
                           messages_total=self.source.total)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.status_pub.publish(msg)
        if self.state == ReplayStatus.STATE_PLAYING and now - self._last_progress_log >= PROGRESS_LOG_S:
            self._last_progress_log = now
            self.get_logger().info(
                f"{100 * msg.fraction_done:5.1f} % | data {_iso(data)} UTC | "
                f"{self.achieved_rate:,.0f}x real time | {self.published} message(s)")

    def diagnostic_values(self):
        return {"state": self.state, "published": self.published,
                "consumers": len(self.credits.consumers()),
                "achieved_rate": f"{self.achieved_rate:.1f}"}

    def _publish_clock(self) -> None:
        """/clock = data time: the wall-clock mapping at a rate, the last block in afap."""
        data_ns = self.clock.now_data_ns() if self.clock.rate > 0 else self._last_data_ns
        if data_ns is None:
            return  # nothing played yet
        msg = ClockMsg()
        utc_s_to_stamp(data_ns * 1e-9, msg.clock)
        self.clock_pub.publish(msg)

    # -- services -----------------------------------------------------------------------
    def _set_paused(self, paused: bool) -> None:
        if self.state == ReplayStatus.STATE_WAITING:
            self._start_paused = paused  # takes effect when the consumers are there
            return
        if self.state == ReplayStatus.STATE_FINISHED:
            return
        self.state = ReplayStatus.STATE_PAUSED if paused else ReplayStatus.STATE_PLAYING
        self.clock.anchor_wall = None  # re-anchor on the next message
        self._status()

    def _srv_pause(self, _req, res):
        self._set_paused(True)
        res.success, res.message = True, "paused"
        return res

    def _srv_resume(self, _req, res):
        self._set_paused(False)
        res.success, res.message = True, "playing"
        return res

    def _is_paused(self) -> bool:
        return (self.state == ReplayStatus.STATE_PAUSED
                or (self.state == ReplayStatus.STATE_WAITING and self._start_paused))

    def _srv_toggle(self, _req, res):
        self._set_paused(not self._is_paused())
        res.success, res.message = True, self.state
        return res

    def _srv_is_paused(self, _req, res):
        res.paused = self._is_paused()
        return res

    def _srv_get_rate(self, _req, res):
        res.rate = self.clock.rate
        return res

    def _srv_set_rate(self, req, res):
        if req.rate < 0:
            res.success = False
            return res
        self.clock.rate = req.rate
        self.clock.anchor_wall = None
        res.success = True
        return res

    def _srv_seek(self, req, res):
        target = int(req.utc_s * 1e9)
        if not (self.first_ns <= target <= self.last_ns) or isinstance(self.source, SimSource):
            res.success = False
            return res
        self._restart(target)
        self._last_data_ns = target
        res.success = True
        return res

    def _srv_play_next(self, _req, res):
        item = self._peek() if self.state == ReplayStatus.STATE_PAUSED else None
        if item is None:
            res.success = False
            return res
        self._publish(item)
        res.success = True
        return res

    def _srv_stop(self, _req, res):
        self.state = ReplayStatus.STATE_FINISHED
        self._status()
        self.done = True
        res.success, res.message = True, "stopped"
        return res
