"""The Foxglove view (``hipcal monitor --foxglove``): the raw and solution topics served by
the ``foxglove-sdk`` WebSocket server as ``cdr`` channels with ``ros2msg`` schemas made as
our bag writer makes them (``hipcal_ros.bag.schema.msgdef``), so the layout
``config/foxglove/hipcal.json`` opens live data and recorded bags alike. Messages are
forwarded as the serialized bytes DDS delivered (no re-serialisation), logged at their data
time (header stamp); ``/clock`` (rosgraph_msgs/Clock) and the server's time follow the
replay's data time. /diagnostics and the replay status, which the monitor reads typed, are
serialized once here and logged at the current data time."""
from __future__ import annotations

import time

import foxglove
from foxglove.websocket import Capability
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from ..bag.schema import msgdef
from ..topics import DIAGNOSTICS_TOPIC, RAW_TOPICS, SOLUTION_TOPICS
from .node import cdr_stamp_utc_s

CLOCK_TOPIC = "/clock"
CLOCK_TYPE = "rosgraph_msgs/msg/Clock"
#: the replay status of a replay named "replay" (others are advertised when they appear)
REPLAY_STATUS = ("/replay/status", "hipcal_msgs/msg/ReplayStatus")
#: how often /clock is logged at most, wall s
CLOCK_PERIOD_S = 0.1


class FoxgloveBridge:
    """One WebSocket server and a channel per topic (the contract's topics from the start,
    others on their first message)."""

    def __init__(self, port: int = 8765, host: str = "127.0.0.1"):
        self.context = foxglove.Context()
        try:
            self.server = foxglove.start_server(name="hipcal", host=host, port=port,
                                                capabilities=[Capability.Time],
                                                context=self.context)
        except RuntimeError as exc:   # FoxgloveError: the port is taken, ...
            raise OSError(f"Foxglove server on {host}:{port}: {exc}") from None
        self.port = self.server.port
        self.channels: dict[str, foxglove.Channel] = {}
        self.state = None
        self.last_clock_ns = -1
        self.last_clock_wall = 0.0
        self.forwarded: dict[str, int] = {}
        # every contract topic is advertised from the start, so that a client can
        # subscribe before the first message
        for topic, type_name in ([(CLOCK_TOPIC, CLOCK_TYPE), REPLAY_STATUS,
                                  (DIAGNOSTICS_TOPIC.name, DIAGNOSTICS_TOPIC.type)]
                                 + [(t.name, t.type) for t in RAW_TOPICS + SOLUTION_TOPICS]):
            self.channel(topic, type_name)

    def attach(self, node, state) -> None:
        self.state = state
        node.on_typed_message = self.forward_msg

    def channel(self, topic: str, type_name: str) -> foxglove.Channel:
        ch = self.channels.get(topic)
        if ch is None:
            schema = foxglove.Schema(name=type_name, encoding="ros2msg",
                                     data=msgdef(type_name).encode())
            ch = foxglove.Channel(topic, schema=schema, message_encoding="cdr",
                                  context=self.context)
            self.channels[topic] = ch
        return ch

    def _data_ns(self) -> int | None:
        data = self.state.replay_data_utc_s() if self.state is not None else None
        return None if data is None else int(round(data * 1e9))

    def forward(self, topic: str, type_name: str, data: bytes) -> None:
        """A serialized message as DDS delivered it, logged at its data time."""
        stamp = cdr_stamp_utc_s(data)
        log_ns = int(round(stamp * 1e9)) if stamp else (self._data_ns() or time.time_ns())
        self.channel(topic, type_name).log(bytes(data), log_time=log_ns)
        self.forwarded[topic] = self.forwarded.get(topic, 0) + 1

    def forward_msg(self, topic: str, type_name: str, msg) -> None:
        """A message the monitor read typed (diagnostics, replay status)."""
        self.channel(topic, type_name).log(serialize_message(msg),
                                           log_time=self._data_ns() or time.time_ns())
        self.forwarded[topic] = self.forwarded.get(topic, 0) + 1

    def tick(self) -> None:
        """/clock and the server's time at the replay's data time, when it moved."""
        now = time.monotonic()
        data_ns = self._data_ns()
        if data_ns is None or data_ns == self.last_clock_ns or \
                now - self.last_clock_wall < CLOCK_PERIOD_S:
            return
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(data_ns, 1_000_000_000)
        self.channels[CLOCK_TOPIC].log(serialize_message(msg), log_time=data_ns)
        self.server.broadcast_time(data_ns)
        self.last_clock_ns, self.last_clock_wall = data_ns, now

    def close(self) -> None:
        self.server.stop()
