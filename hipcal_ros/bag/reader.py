"""Reader of rosbag2 MCAP bags: our bag directories, bags of other rosbag2 writers (rosbags
names its file ``<dir>.mcap`` and leaves the QoS empty), and bare ``.mcap`` files.

A file without a summary (a writer that was killed) is read by scanning: every complete
chunk is returned, the torn end is reported in :attr:`BagReader.warnings`.
"""
from __future__ import annotations

import logging
import pathlib
from dataclasses import dataclass, field
from typing import Iterable, Iterator

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader

log = logging.getLogger(__name__)


class BagReadError(RuntimeError):
    """The path is not a readable bag."""


@dataclass
class TopicInfo:
    name: str
    type: str
    qos: list[dict] = field(default_factory=list)
    type_hash: str = ""
    message_count: int = 0
    msgdef: str = ""
    schema_encoding: str = ""


@dataclass(frozen=True)
class RawMessage:
    topic: str
    type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int
    sequence: int = 0


def _parse_qos(value) -> list[dict]:
    if not value:
        return []
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise BagReadError(f"offered_qos_profiles is not YAML: {exc}") from None
    return list(value or [])


def _stream_records(path: pathlib.Path, warnings: list[str]) -> Iterator[object]:
    """Every record of the complete chunks of a possibly truncated file, in file order."""
    with open(path, "rb") as stream:
        try:
            for record in StreamReader(stream, skip_magic=False, emit_chunks=False,
                                       validate_crcs=True).records:
                yield record
        except (McapError, EOFError, ValueError, OSError) as exc:
            warnings.append(f"{path.name}: truncated or damaged after the last complete "
                            f"chunk ({type(exc).__name__}: {exc}); run 'hipcal bag recover'")


class BagReader:
    """Open a bag directory or a bare ``.mcap`` file.

    ``topics`` maps topic names to :class:`TopicInfo`; ``messages()`` yields
    :class:`RawMessage` in log-time order within each file, files in their order.
    """

    def __init__(self, path):
        self.path = pathlib.Path(path)
        self.metadata: dict | None = None
        self.warnings: list[str] = []
        self.files: list[pathlib.Path] = self._find_files()
        self._complete: dict[pathlib.Path, bool] = {}
        self.topics: dict[str, TopicInfo] = {}
        self._scan_topics()

    # -- discovery ---------------------------------------------------------------------
    def _find_files(self) -> list[pathlib.Path]:
        if self.path.is_file():
            if self.path.suffix != ".mcap":
                raise BagReadError(f"{self.path}: not an .mcap file")
            return [self.path]
        if not self.path.is_dir():
            raise BagReadError(f"{self.path}: no such bag directory or .mcap file")
        meta_path = self.path / "metadata.yaml"
        if meta_path.is_file():
            try:
                doc = yaml.safe_load(meta_path.read_text())
                self.metadata = doc["rosbag2_bagfile_information"]
            except (yaml.YAMLError, KeyError, TypeError) as exc:
                raise BagReadError(f"{meta_path}: not rosbag2 metadata ({exc})") from None
            storage = self.metadata.get("storage_identifier", "mcap")
            if storage != "mcap":
                raise BagReadError(f"{self.path}: storage {storage!r} is not supported (mcap only)")
            if self.metadata.get("compression_mode"):
                raise BagReadError(f"{self.path}: file-level compression "
                                   f"{self.metadata.get('compression_format')!r} is not supported")
            names = self.metadata.get("relative_file_paths") or [
                f["path"] for f in self.metadata.get("files", [])]
            files = [self.path / name for name in names]
            missing = [str(f) for f in files if not f.is_file()]
            if missing:
                raise BagReadError(f"{self.path}: files named in metadata.yaml are missing: "
                                   f"{missing}")
            return files
        files = sorted(self.path.glob("*.mcap"))
        if not files:
            raise BagReadError(f"{self.path}: no metadata.yaml and no .mcap file")
        self.warnings.append(f"{self.path}: no metadata.yaml; reading {len(files)} .mcap file(s)")
        return files

    def _file_summary(self, path: pathlib.Path):
        with open(path, "rb") as stream:
            try:
                return make_reader(stream).get_summary()
            except (McapError, EOFError, ValueError, OSError):
                return None

    def _scan_topics(self) -> None:
        for path in self.files:
            summary = self._file_summary(path)
            self._complete[path] = summary is not None
            if summary is not None:
                counts = summary.statistics.channel_message_counts if summary.statistics else {}
                for channel in summary.channels.values():
                    self._add_channel(channel, summary.schemas.get(channel.schema_id),
                                      counts.get(channel.id, 0))
            else:
                schemas: dict[int, Schema] = {}
                channels: dict[int, Channel] = {}
                counts: dict[int, int] = {}
                for record in _stream_records(path, self.warnings):
                    if isinstance(record, Schema):
                        schemas[record.id] = record
                    elif isinstance(record, Channel):
                        channels[record.id] = record
                    elif isinstance(record, Message):
                        counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
                for channel in channels.values():
                    self._add_channel(channel, schemas.get(channel.schema_id),
                                      counts.get(channel.id, 0))
        if self.metadata:
            for entry in self.metadata.get("topics_with_message_count", []):
                meta = entry["topic_metadata"]
                info = self.topics.setdefault(meta["name"], TopicInfo(meta["name"], meta["type"]))
                info.qos = info.qos or _parse_qos(meta.get("offered_qos_profiles"))
                info.type_hash = info.type_hash or meta.get("type_description_hash", "")

    def _add_channel(self, channel: Channel, schema: Schema | None, count: int) -> None:
        if channel.message_encoding != "cdr":
            self.warnings.append(f"topic {channel.topic}: encoding {channel.message_encoding!r} "
                                 "is not cdr; skipped")
            return
        type_name = schema.name if schema is not None else ""
        info = self.topics.get(channel.topic)
        if info is None:
            info = TopicInfo(channel.topic, type_name)
            self.topics[channel.topic] = info
        elif type_name and info.type and info.type != type_name:
            raise BagReadError(f"topic {channel.topic} has two types: {info.type}, {type_name}")
        info.type = info.type or type_name
        info.message_count += count
        info.qos = info.qos or _parse_qos(channel.metadata.get("offered_qos_profiles"))
        info.type_hash = info.type_hash or channel.metadata.get("topic_type_hash", "")
        if schema is not None and not info.msgdef:
            info.msgdef = schema.data.decode()
            info.schema_encoding = schema.encoding

    # -- reading -----------------------------------------------------------------------
    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics.values())

    @property
    def complete(self) -> bool:
        """False when a file has no summary (writer killed); its complete chunks still read."""
        return all(self._complete.values())

    def messages(self, topics: Iterable[str] | None = None, start_ns: int | None = None,
                 end_ns: int | None = None) -> Iterator[RawMessage]:
        wanted = set(topics) if topics is not None else None
        for path in self.files:
            if self._complete[path]:
                yield from self._messages_indexed(path, wanted, start_ns, end_ns)
            else:
                yield from self._messages_scanned(path, wanted, start_ns, end_ns)

    def _keep(self, topic, log_time, wanted, start_ns, end_ns) -> bool:
        return ((wanted is None or topic in wanted) and topic in self.topics
                and (start_ns is None or log_time >= start_ns)
                and (end_ns is None or log_time < end_ns))

    def _messages_indexed(self, path, wanted, start_ns, end_ns):
        with open(path, "rb") as stream:
            reader = make_reader(stream)
            for _schema, channel, message in reader.iter_messages(
                    topics=list(wanted) if wanted is not None else None,
                    start_time=start_ns, end_time=end_ns, log_time_order=True):
                if not self._keep(channel.topic, message.log_time, wanted, start_ns, end_ns):
                    continue
                yield RawMessage(channel.topic, self.topics[channel.topic].type, message.data,
                                 message.log_time, message.publish_time, message.sequence)

    def _messages_scanned(self, path, wanted, start_ns, end_ns):
        channels: dict[int, Channel] = {}
        for record in _stream_records(path, []):
            if isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels.get(record.channel_id)
                if channel is None or not self._keep(channel.topic, record.log_time, wanted,
                                                     start_ns, end_ns):
                    continue
                yield RawMessage(channel.topic, self.topics[channel.topic].type, record.data,
                                 record.log_time, record.publish_time, record.sequence)

    def decoded(self, topics: Iterable[str] | None = None, **kwargs):
        """Yield (RawMessage, ROS message) pairs, deserialized with the installed types."""
        from rclpy.serialization import deserialize_message

        from ..convert import message_class
        classes: dict[str, type] = {}
        for raw in self.messages(topics, **kwargs):
            cls = classes.get(raw.type)
            if cls is None:
                cls = classes[raw.type] = message_class(raw.type)
            yield raw, deserialize_message(raw.data, cls)

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, *exc) -> None:
        pass
