"""Sources of playback (no ROS here): a bag, or the simulator on the fly; topic selection;
the QoS a replayed topic is offered with."""
from __future__ import annotations

import dataclasses
import pathlib
import re
import tempfile
from typing import Iterable, Iterator

from ..bag import BagReader
from ..bag.compat import Translator, same_layout
from ..convert import message_class
from ..topics import BY_NAME, RAW_QOS, QosSpec


@dataclasses.dataclass
class Item:
    topic: str
    type: str
    stamp_ns: int
    data: bytes


@dataclasses.dataclass
class Selection:
    topics: list[str] = dataclasses.field(default_factory=list)
    regex: str = ""
    exclude_regex: str = ""

    def __post_init__(self):
        self._regex = re.compile(self.regex) if self.regex else None
        self._exclude = re.compile(self.exclude_regex) if self.exclude_regex else None

    def __call__(self, topic: str) -> bool:
        if self.topics and topic not in self.topics and not (self._regex and self._regex.search(topic)):
            return False
        if not self.topics and self._regex and not self._regex.search(topic):
            return False
        return not (self._exclude and self._exclude.search(topic))


class BagSource:
    """Messages of a bag in log-time order, translated where the bag's schema is not the
    installed one (``notes`` says which topics and how, once)."""

    def __init__(self, path, selection: Selection, on_warning=None):
        # notes about damaged input go to on_warning as the reader finds them (some only
        # while playing); without it, the reader's notes so far start ``notes``
        self.reader = BagReader(path, on_warning=on_warning)
        self.notes: list[str] = [] if on_warning else list(self.reader.warnings)
        self.topics: dict[str, str] = {}
        self.qos: dict[str, list] = {}
        self.translators: dict[str, Translator] = {}
        for info in self.reader.topics.values():
            if not selection(info.name):
                continue
            if not info.type:
                self.notes.append(f"topic {info.name}: no schema in the bag; skipped")
                continue
            try:
                message_class(info.type)
            except (ImportError, AttributeError, ValueError):
                self.notes.append(f"topic {info.name}: type {info.type} is not installed; skipped")
                continue
            self.topics[info.name] = info.type
            self.qos[info.name] = info.qos
            if not same_layout(info.msgdef, info.type):
                translator = Translator(info.type, info.msgdef)
                self.translators[info.name] = translator
                self.notes.append(f"topic {info.name}: bag schema of {info.type} differs from "
                                  f"the installed one; {translator.describe()}")
        counts = [self.reader.topics[t].message_count for t in self.topics]
        self.total = sum(counts)
        self._bounds: tuple[int, int] | None = None

    def bounds(self) -> tuple[int, int]:
        """(first, last) log time of the selected topics, ns."""
        if self._bounds is None:
            meta = self.reader.metadata
            if meta and meta.get("message_count"):
                start = int(meta["starting_time"]["nanoseconds_since_epoch"])
                self._bounds = (start, start + int(meta["duration"]["nanoseconds"]))
            else:
                stamps = [m.log_time_ns for m in self.reader.messages(self.topics)]
                self._bounds = (min(stamps), max(stamps)) if stamps else (0, 0)
        return self._bounds

    def items(self, start_ns: int | None = None, end_ns: int | None = None,
              topics: Iterable[str] | None = None) -> Iterator[Item]:
        """The messages of the selected topics (or of those of ``topics`` that are selected)
        over [start_ns, end_ns) of log time."""
        wanted = self.topics if topics is None else [t for t in topics if t in self.topics]
        for raw in self.reader.messages(wanted, start_ns=start_ns, end_ns=end_ns):
            data = raw.data
            translate = self.translators.get(raw.topic)
            if translate is not None:
                data = translate(data)
            yield Item(raw.topic, raw.type, raw.log_time_ns, data)


class SimSource:
    """The simulator generating on the fly (its truth goes to ``truth_dir``)."""

    def __init__(self, days: float, seed: int, start: str | None, scenario: str | None,
                 truth_dir: str | None, selection: Selection):
        from ..mission.timescales import utc_s_from_iso
        from ..sim.scenario import load
        from ..topics import RAW_TOPICS
        self._tmp = None
        if not truth_dir:
            self._tmp = tempfile.TemporaryDirectory(prefix="hipcal-replay-truth-")
            truth_dir = self._tmp.name
        self.args = (pathlib.Path(truth_dir), days, seed, start or None, scenario or None)
        self.topics = {t.name: t.type for t in RAW_TOPICS if selection(t.name)}
        self.qos = {t.name: [t.qos.as_dict()] for t in RAW_TOPICS}
        self.notes = [f"simulating {days:g} days (seed {seed}); truth in {truth_dir}"]
        self.total = 0
        start_utc = utc_s_from_iso(start or str(load(scenario or None)["start"]))
        self._bounds = (int(start_utc * 1e9), int((start_utc + days * 86400) * 1e9))

    def bounds(self):
        return self._bounds

    def items(self, start_ns=None, end_ns=None):
        from ..sim.run import MissionStream
        for topic, stamp_ns, data in MissionStream(*self.args):
            if topic not in self.topics or (start_ns is not None and stamp_ns < start_ns):
                continue
            if end_ns is not None and stamp_ns >= end_ns:
                return
            yield Item(topic, self.topics[topic], stamp_ns, data)


def qos_for(topic: str, bag_qos: list) -> QosSpec:
    """Offered QoS to replay a topic with: the contract's, else the bag's, else raw QoS."""
    if topic in BY_NAME:
        return BY_NAME[topic].qos
    if bag_qos:
        offered = bag_qos[0]
        return QosSpec(reliability=offered.get("reliability", "reliable"),
                       durability=offered.get("durability", "volatile"),
                       history=offered.get("history", "keep_last"),
                       depth=int(offered.get("depth", RAW_QOS.depth)))
    return RAW_QOS
