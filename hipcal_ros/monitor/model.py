"""What the monitor knows, free of ROS: the latest solution per topic with its rows and
series, raw topic counts and rates, the latest diagnostics status per node, the replay's
status and the ends of streams. The rclpy shell (``node.py``) feeds it; ``view.py`` draws it.
Times: ``wall_s`` is the monitor's monotonic clock, data times are UTC POSIX s."""
from __future__ import annotations

import collections
import dataclasses
from typing import Any

from .registry import Panel, Row, stamp_utc_s

#: values kept per series for the sparkline
SERIES_LENGTH = 60
#: a node whose last /diagnostics is older than this (wall s) is STALE
STALE_AFTER_S = 5.0
#: window of the raw message rate, wall s
RATE_WINDOW_S = 5.0

LEVELS = {0: "OK", 1: "WARN", 2: "ERROR", 3: "STALE"}


@dataclasses.dataclass
class TopicState:
    """One solution topic: its latest message as rows, the series of each numeric row."""

    panel: Panel
    received: int = 0
    rows: list[Row] = dataclasses.field(default_factory=list)
    orbit: int | None = None
    data_utc_s: float | None = None
    wall_s: float | None = None
    error: str = ""
    series: dict[str, collections.deque] = dataclasses.field(default_factory=dict)
    publishers: list[str] = dataclasses.field(default_factory=list)

    def add(self, msg: Any, wall_s: float) -> None:
        self.received += 1
        self.wall_s = wall_s
        stamp = stamp_utc_s(msg)
        if stamp is not None:
            self.data_utc_s = stamp if self.data_utc_s is None else max(self.data_utc_s, stamp)
        try:
            self.rows = self.panel.rows(msg)
            self.orbit = self.panel.orbit(msg)
            self.error = ""
        except Exception as exc:  # a panel that cannot read a message must not end the view
            self.error = f"{type(exc).__name__}: {exc}"
            return
        for row in self.rows:
            value = row.numeric
            if row.series and value is not None:
                self.series.setdefault(row.key, collections.deque(maxlen=SERIES_LENGTH)
                                       ).append(value)


@dataclasses.dataclass
class RawState:
    received: int = 0
    bytes: int = 0
    data_utc_s: float | None = None
    arrivals: collections.deque = dataclasses.field(
        default_factory=lambda: collections.deque(maxlen=4096))

    def add(self, nbytes: int, stamp_utc_s: float | None, wall_s: float) -> None:
        self.received += 1
        self.bytes += nbytes
        if stamp_utc_s is not None:
            self.data_utc_s = (stamp_utc_s if self.data_utc_s is None
                               else max(self.data_utc_s, stamp_utc_s))
        self.arrivals.append(wall_s)

    def rate_hz(self, now_s: float) -> float:
        recent = [t for t in self.arrivals if t >= now_s - RATE_WINDOW_S]
        return len(recent) / RATE_WINDOW_S


@dataclasses.dataclass
class NodeDiagnostics:
    level: int
    message: str
    values: dict[str, str]
    wall_s: float


@dataclasses.dataclass
class ReplayState:
    node: str
    state: str
    data_utc_s: float
    fraction_done: float
    achieved_rate: float
    published: int
    total: int
    wall_s: float


class MonitorState:
    """See the module docstring."""

    def __init__(self, panels: dict[str, Panel], raw_topics: list[str]):
        self.topics = {t: TopicState(p) for t, p in panels.items()}
        self.raw = {t: RawState() for t in raw_topics}
        self.diagnostics: dict[str, NodeDiagnostics] = {}
        self.replays: dict[str, ReplayState] = {}
        #: (topic, producer) -> messages the producer published on it in all (FlowEnd)
        self.ends: dict[tuple[str, str], int] = {}

    # -- input --------------------------------------------------------------------------
    def on_solution(self, topic: str, msg: Any, wall_s: float) -> None:
        self.topics[topic].add(msg, wall_s)

    def on_raw(self, topic: str, nbytes: int, stamp_utc_s: float | None, wall_s: float) -> None:
        self.raw.setdefault(topic, RawState()).add(nbytes, stamp_utc_s, wall_s)

    def on_diagnostics(self, name: str, level: int, message: str, values: dict[str, str],
                       wall_s: float) -> None:
        self.diagnostics[name] = NodeDiagnostics(int(level), message, dict(values), wall_s)

    def on_replay_status(self, node: str, msg: Any, wall_s: float) -> None:
        self.replays[node] = ReplayState(node, msg.state, msg.data_utc_s, msg.fraction_done,
                                         msg.achieved_rate, int(msg.messages_published),
                                         int(msg.messages_total), wall_s)

    def on_flow_end(self, topic: str, producer: str, published: int) -> None:
        self.ends[(topic, producer)] = int(published)

    # -- derived ------------------------------------------------------------------------
    def replay_data_utc_s(self) -> float | None:
        """Data time of the replay (the furthest of several), else of the raw input seen."""
        times = [r.data_utc_s for r in self.replays.values() if r.data_utc_s > 0]
        if not times:
            times = [r.data_utc_s for r in self.raw.values() if r.data_utc_s is not None]
        return max(times) if times else None

    def lag_s(self, topic: str) -> float | None:
        """How far the topic's latest solution is behind the replay's data time, s."""
        data = self.topics[topic].data_utc_s
        now = self.replay_data_utc_s()
        if data is None or now is None:
            return None
        return max(0.0, now - data)

    def published(self, topic: str) -> int | None:
        """Messages published on ``topic`` in all, once every known producer ended it."""
        counts = [n for (t, _), n in self.ends.items() if t == topic]
        return sum(counts) if counts else None

    def node_level(self, name: str, now_s: float) -> tuple[str, str]:
        """(OK|WARN|ERROR|STALE, reason) of a node's diagnostics; STALE when it has said
        nothing for STALE_AFTER_S, or when it was never heard from."""
        diag = self.diagnostics.get(name)
        if diag is None:
            return "STALE", "no /diagnostics received"
        if now_s - diag.wall_s > STALE_AFTER_S:
            return "STALE", (f"last /diagnostics {now_s - diag.wall_s:.0f} s ago: "
                             f"{LEVELS.get(diag.level, '?')} {diag.message}")
        return LEVELS.get(diag.level, str(diag.level)), diag.message
