"""replay: raw telemetry from a bag (or the simulator on the fly) onto topics, as fast as
the flow-controlled consumers take it without losing a message, or at a real-time factor.

Parameters follow ``ros2 bag play``; services under ~/ like rosbag2's player. The player
state machine is ROS-free (``hipcal_ros.playback.player``); this node declares parameters,
publishes, answers services and ends every stream it plays with a FlowEnd.
"""
from __future__ import annotations

import datetime as dt
import time

from hipcal_msgs.msg import FlowAck, FlowEnd, ReplayStatus
from hipcal_msgs.srv import GetRate, IsPaused, PlayNext, Seek, SetRate
from rcl_interfaces.msg import ParameterDescriptor
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import Trigger

from ..bag import BagReadError
from ..convert import message_class, utc_s_to_stamp
from ..playback import (
    FINISHED,
    PLAYING,
    BagSource,
    Player,
    PlayOptions,
    Selection,
    SimSource,
    parse_rate,
    qos_for,
)
from ..playback.player import DAMAGED_INPUT_EXIT
from ..topics import FLOW_END_TOPIC, FLOW_TOPIC, RAW_TOPICS, QosSpec
from . import qos
from .base import HipcalNode, StartupError
from .flow import only_credited_subscribers

PUMP_PERIOD_S = 0.001
STATUS_PERIOD_S = 0.5
PROGRESS_LOG_S = 10.0
#: After ~/stop, replay stays this long so that the service's answer reaches the caller, s.
STOP_ANSWER_S = 0.5
#: Not replayed unless asked for: another run's diagnostics, flow control, replay status.
DEFAULT_EXCLUDE = r"^/diagnostics$|^/rosout$|^/parameter_events$|^/hipcal/flow/|^/replay/"


def _iso(utc_s: float) -> str:
    return dt.datetime.fromtimestamp(utc_s, dt.timezone.utc).strftime("%Y-%m-%d %H:%M:%S")


class ReplayNode(HipcalNode):
    """Plays a bag or the simulator onto the raw topics (see the module docstring)."""

    default_name = "replay"

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.declare_params()
        p = self.p
        try:
            self.source = (BagSource(p["bag"], p["selection"], self._input_warning) if p["bag"] else
                           SimSource(p["sim_days"], p["sim_seed"], p["sim_start"],
                                     p["sim_scenario"], p["sim_truth_dir"], p["selection"]))
        except (BagReadError, OSError) as exc:
            raise StartupError(f"bag {p['bag']!r}: {exc}") from None
        for note in self.source.notes:
            self.get_logger().warning(note)
        self.publishers_by_topic = {}
        for topic, type_name in self.source.topics.items():
            self.publishers_by_topic[topic] = self.create_publisher(
                message_class(type_name), topic,
                qos.profile(qos_for(topic, self.source.qos.get(topic, []))))
        # credits name topics as the consumers see them: resolved (remapped) names
        self._bag_topic = {pub.topic_name: topic for topic, pub in self.publishers_by_topic.items()}
        self._resolved = {topic: pub.topic_name for topic, pub in self.publishers_by_topic.items()}
        # every contract raw topic selected gets an end, even one the bag lacks, so that its
        # consumers know it is over
        self._ended_topics = sorted(set(self._resolved.values()) | {
            self.resolve_topic_name(t.name) for t in RAW_TOPICS if p["selection"](t.name)})
        self.player = Player(self.source, PlayOptions(
            rate=p["rate"], window=p["window"], start_offset_s=p["start_offset"],
            duration_s=p["playback_duration"], until_utc_s=p["playback_until"],
            loop=p["loop"], start_paused=p["start_paused"], delay_s=p["delay"],
            expect=p["expect_consumers"], consumer_timeout_s=p["consumer_timeout"]))
        for pub in self.publishers_by_topic.values():
            depth = qos.keep_last_depth(pub.qos_profile)
            if depth is not None:
                self.player.credits.limit(pub.topic_name, depth)
        self._ends_sent = False
        self._finish_logged = False
        self._answer_until = 0.0   # a stop request's answer must leave before we do
        self._last_progress_log = time.monotonic()

        self.create_subscription(FlowAck, FLOW_TOPIC.name, self._on_ack, qos.FLOW)
        self._end_pub = self.create_publisher(FlowEnd, FLOW_END_TOPIC.name, qos.FLOW_END)
        self.status_pub = self.create_publisher(ReplayStatus, "~/status", qos.REPLAY_STATUS)
        self.clock_pub = (self.create_publisher(ClockMsg, "/clock", qos.profile(QosSpec(depth=10)))
                          if p["clock"] > 0 else None)
        if self.clock_pub is not None:
            self.create_timer(1.0 / p["clock"], self._publish_clock)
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
            f"message(s), rate {'afap' if p['rate'] <= 0 else p['rate']}")

    def _input_warning(self, text: str) -> None:
        self.get_logger().warning(f"damaged input: {text}")

    def declare_params(self) -> None:
        p: dict = {}
        p["bag"] = self.param("bag", "", "Bag directory or .mcap file to play; empty: the "
                              "simulator")
        self.declare_parameter("rate", "afap", ParameterDescriptor(
            description="Playback rate: a factor of real time (e.g. 100), or 'afap' for as fast "
            "as the flow-controlled consumers take it", dynamic_typing=True))
        try:
            p["rate"] = parse_rate(self.get_parameter("rate").value)
        except ValueError as exc:
            raise StartupError(f"parameter rate: {exc}") from None
        p["start_offset"] = self.param("start_offset", 0.0, "Start this far into the bag, s",
                                       min_value=0.0)
        p["playback_duration"] = self.param("playback_duration", 0.0,
                                            "Play this much data time, s (0: all)", min_value=0.0)
        p["playback_until"] = self.param("playback_until", 0.0,
                                         "Stop at this data time, UTC POSIX s (0: no limit)")
        p["loop"] = self.param("loop", False, "Start again at the end")
        topics = [t for t in self.param("topics", [""], "Topics to play (empty: all)",
                                        element_type=str) if t]
        regex = self.param("regex", "", "Play topics matching this regular expression")
        exclude = self.param("exclude_regex", DEFAULT_EXCLUDE,
                             "Do not play topics matching this regular expression (default: "
                             "diagnostics, flow control and replay status of the recorded run)")
        try:
            p["selection"] = Selection(topics, regex, exclude)
        except Exception as exc:  # re.error
            raise StartupError(f"parameter regex/exclude_regex: {exc}") from None
        p["clock"] = self.param("clock", 0.0, "Publish /clock at this wall rate, Hz (0: no)",
                                min_value=0.0)
        p["start_paused"] = self.param("start_paused", False, "Start paused")
        p["delay"] = self.param("delay", 0.0, "Wait this long before playing, s", min_value=0.0)
        p["window"] = self.param("window", 512, "Messages a flow-controlled consumer may have "
                                 "outstanding per topic", min_value=1, max_value=100000)
        p["expect_consumers"] = [n for n in self.param(
            "expect_consumers", [""], "Fully qualified names of flow-controlled consumers to "
            "wait for before playing", element_type=str) if n]
        p["consumer_timeout"] = self.param("consumer_timeout", 60.0,
                                           "Stop (exit 1) if an expect_consumers node has not "
                                           "announced itself after, s", min_value=0.0)
        p["sim_days"] = self.param("sim_days", 1.0, "Simulator source: days to simulate",
                                   min_value=0.0)
        p["sim_seed"] = self.param("sim_seed", 1, "Simulator source: seed")
        p["sim_start"] = self.param("sim_start", "", "Simulator source: start date (empty: "
                                    "scenario's)")
        p["sim_scenario"] = self.param("sim_scenario", "", "Simulator source: scenario file")
        p["sim_truth_dir"] = self.param("sim_truth_dir", "", "Simulator source: where to write "
                                        "the truth")
        p["exit_when_done"] = self.param("exit_when_done", True, "Exit when playback ends")
        self.p = p

    # -- playing ------------------------------------------------------------------------
    def _publish(self, item) -> None:
        self.publishers_by_topic[item.topic].publish(item.data)
        self.counters[f"published{item.topic}"] += 1

    def _matched(self, topic: str) -> int | None:
        pub = self.publishers_by_topic.get(self._bag_topic.get(topic, topic))
        return None if pub is None else pub.get_subscription_count()

    def pump(self) -> None:
        """Publish what is due and allowed; called by the timer and by every credit."""
        was_waiting = self.player.state not in (PLAYING, FINISHED) and not self.player.ended
        self.player.pump(self._publish, self._matched)
        if self.player.gate.warning:
            self.get_logger().warning(self.player.gate.warning)
            self.player.gate.warning = ""
            if self.player.gate.missing_expected:
                # playing to nobody would make a run that cannot be complete (a recorder that
                # exited at start-up, say): stop, fail
                self._expected_gone(self.player.gate.missing_expected,
                                    f"never announced in {self.p['consumer_timeout']:g} s "
                                    "(consumer_timeout)")
        if was_waiting and self.player.state == PLAYING:
            consumers = sorted(self.player.credits.consumers())
            self.get_logger().info(f"playing: {len(consumers)} flow-controlled consumer(s) "
                                   f"ready{': ' + ', '.join(consumers) if consumers else ''}")
            self._status()
        if self.player.ended and not self._ends_sent:
            self._send_ends()
        if self.player.state == FINISHED and not self._finish_logged:
            self._finish_logged = True
            self._status()
            played = self.player.played_s()
            self.get_logger().info(
                f"replay {'finished' if self.player.end_reason == 'complete' else 'stopped'}: "
                f"{self.player.published} message(s) in {played:.2f} s "
                f"({self.player.published / max(played, 1e-9):.0f} msg/s)")
            summary = getattr(getattr(self.source, "reader", None), "damage_summary", None)
            damage = summary() if summary else None
            if damage:
                self.get_logger().error(f"DAMAGED INPUT: {damage}")
                self.exit_code = DAMAGED_INPUT_EXIT
        if (self.player.state == FINISHED and not self.done
                and (self.p["exit_when_done"] or self.player.end_reason != "complete")
                and time.monotonic() >= self._answer_until):
            self.done = True

    def _send_ends(self) -> None:
        me = self.get_fully_qualified_name()
        for topic in self._ended_topics:
            published = self.player.credits.published.get(self._bag_topic.get(topic, topic), 0)
            self._end_pub.publish(FlowEnd(node=me, topic=topic, published=published,
                                          reason=self.player.end_reason))
        self._ends_sent = True

    def _expected_gone(self, nodes, why: str) -> None:
        """An expected consumer (the run's recorder, say) is gone: what replay would still
        play could never all reach it, so stop, with a line saying so, and exit 1."""
        if self.player.ended and self.player.end_reason == "consumer_gone":
            return
        self.get_logger().error(f"expected consumer(s) {', '.join(sorted(nodes))} {why}; "
                                "stopping replay (the run is incomplete)")
        self.exit_code = max(self.exit_code, 1)
        if not self.player.ended:
            self.player._end("consumer_gone")

    def consumer_lost(self, node: str, outstanding: dict[str, int]) -> None:
        super().consumer_lost(node, outstanding)
        if node in self.player.gate.expect:
            self._expected_gone([node], "left the DDS graph before its last credit")

    def _on_ack(self, msg: FlowAck) -> None:
        if (msg.final and msg.node in self.player.gate.expect and not self.player.ended
                and (self.player.peek() is not None
                     or msg.processed < self.player.credits.published.get(
                         self._bag_topic.get(msg.topic, msg.topic), 0))):
            self._expected_gone([msg.node], "left (final credit) before the end of playback")
        # a consumer of a topic this bag lacks still announces itself (expect_consumers);
        # nothing is published there, so it holds nothing back
        self.player.ack(msg.node, self._bag_topic.get(msg.topic, msg.topic), msg.processed,
                        msg.final, msg.matched_publishers, msg.inputs)
        self.pump()

    def quiet_publishers(self) -> list:
        quiet = [self.status_pub] + ([self.clock_pub] if self.clock_pub else [])
        if self.player.state == FINISHED:   # every flow consumer credited every message
            quiet += [pub for topic, pub in self.publishers_by_topic.items()
                      if only_credited_subscribers(pub, self.player.credits, topic)]
        return quiet + super().quiet_publishers()

    def request_stop(self) -> None:
        self.log_held_outputs(self.player.credits)
        self.player.stop()
        self.pump()

    # -- status -------------------------------------------------------------------------
    def _status(self) -> None:
        now = time.monotonic()
        if self.player.state != "waiting":
            present = {(ns.rstrip("/") + "/" + name) for name, ns in
                       self.get_node_names_and_namespaces()}
            self.drop_vanished(self.player.credits, present)
            self.player.refresh()
        rate = self.player.update_rate()
        data = self.player.data_utc_s()
        msg = ReplayStatus(state=self.player.state, data_utc_s=data,
                           fraction_done=self.player.fraction_done(), achieved_rate=float(rate),
                           messages_published=self.player.published,
                           messages_total=self.source.total)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.status_pub.publish(msg)
        if self.player.state == PLAYING and now - self._last_progress_log >= PROGRESS_LOG_S:
            self._last_progress_log = now
            self.get_logger().info(
                f"{100 * msg.fraction_done:5.1f} % | data {_iso(data)} UTC | "
                f"{rate:,.0f}x real time | {self.player.published} message(s)")

    def diagnostic_values(self):
        return {"state": self.player.state, "published": self.player.published,
                "consumers": len(self.player.credits.consumers()),
                "achieved_rate": f"{self.player.achieved_rate:.1f}"}

    def _publish_clock(self) -> None:
        """/clock = data time: the wall-clock mapping at a rate, the last block in afap."""
        clock = self.player.clock
        data_ns = clock.data_now_ns() if clock.rate > 0 else self.player.last_data_ns
        if data_ns is None:
            return  # nothing played yet
        msg = ClockMsg()
        utc_s_to_stamp(data_ns * 1e-9, msg.clock)
        self.clock_pub.publish(msg)

    # -- services -----------------------------------------------------------------------
    def _srv_pause(self, _req, res):
        self.player.set_paused(True)
        self._status()
        res.success, res.message = True, "paused"
        return res

    def _srv_resume(self, _req, res):
        self.player.set_paused(False)
        self._status()
        res.success, res.message = True, "playing"
        return res

    def _srv_toggle(self, _req, res):
        self.player.set_paused(not self.player.is_paused())
        self._status()
        res.success, res.message = True, self.player.state
        return res

    def _srv_is_paused(self, _req, res):
        res.paused = self.player.is_paused()
        return res

    def _srv_get_rate(self, _req, res):
        res.rate = self.player.clock.rate
        return res

    def _srv_set_rate(self, req, res):
        res.success = self.player.set_rate(req.rate)
        return res

    def _srv_seek(self, req, res):
        res.success = (not isinstance(self.source, SimSource)) and self.player.seek(req.utc_s)
        return res

    def _srv_play_next(self, _req, res):
        res.success = self.player.play_next(self._publish)
        return res

    def _srv_stop(self, _req, res):
        self.player.stop()
        self._answer_until = time.monotonic() + STOP_ANSWER_S
        self.pump()
        res.success, res.message = True, "stopped"
        return res
