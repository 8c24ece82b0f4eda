"""Reader of rosbag2 MCAP bags: our bag directories, bags of other rosbag2 writers (rosbags
names its file ``<dir>.mcap`` and leaves the QoS empty), and bare ``.mcap`` files.

Damaged input is read as far as it can be, and said so:

- a file that does not start with the MCAP magic is refused: :class:`NotMcapError`
  ("not an MCAP file: PATH"), whatever its name or length;
- a file without a summary (a writer that was killed) is read by scanning: every complete
  chunk is returned, the torn end is a note in :attr:`BagReader.warnings`;
- a chunk whose CRC does not match, or that does not decompress, is skipped: it becomes a
  :class:`SkippedChunk` in :attr:`BagReader.skipped_chunks` (file, offset, topics, log-time
  range) and a note in :attr:`BagReader.warnings`; reading goes on with the next chunk.

Every note is passed, as it is found, to the ``on_warning`` callback (e.g. a node's
``get_logger().warning``), or else logged at WARNING (logger ``hipcal_ros.bag.reader``). Chunk damage is found when a chunk is read, so
``warnings`` grows while :meth:`BagReader.messages` runs; :meth:`BagReader.verify` reads every
chunk once without yielding (``hipcal bag info``), and :attr:`BagReader.damaged` /
:meth:`BagReader.damage_summary` say at the end whether anything was lost.
"""
from __future__ import annotations

import datetime
import heapq
import io
import logging
import pathlib
from dataclasses import dataclass, field
from typing import Callable, Iterable, Iterator

import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, ChunkIndex, Footer, Message, MessageIndex, Schema
from mcap.stream_reader import breakup_chunk
from mcap.summary import Summary

from . import yaml_text

log = logging.getLogger(__name__)

#: The 8 bytes every MCAP file starts (and a finished one ends) with.
MCAP_MAGIC = b"\x89MCAP0\r\n"


class BagReadError(RuntimeError):
    """The path is not a readable bag."""


class NotMcapError(BagReadError):
    """A file given as (or listed in) a bag is not an MCAP file."""

    def __init__(self, path):
        self.path = pathlib.Path(path)
        super().__init__(f"not an MCAP file: {self.path}")


def check_mcap_file(path) -> None:
    """Raise :class:`NotMcapError` unless ``path`` starts with the MCAP magic."""
    try:
        with open(path, "rb") as stream:
            magic = stream.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise BagReadError(f"{path}: cannot read ({exc.strerror})") from None
    if magic != MCAP_MAGIC:
        raise NotMcapError(path)


def _utc(ns: int) -> str:
    return datetime.datetime.fromtimestamp(ns / 1e9, datetime.timezone.utc).strftime(
        "%Y-%m-%dT%H:%M:%S.%f")[:-3] + "Z"


@dataclass(frozen=True)
class SkippedChunk:
    """A chunk that was not read because it is damaged (its messages are lost)."""

    file: pathlib.Path
    offset: int                 # byte offset of the chunk record in the file
    topics: tuple[str, ...]     # topics with messages in it ('?' entries: unknown channel)
    start_ns: int               # log-time range of its messages (from the chunk header/index)
    end_ns: int
    reason: str                 # e.g. "CRC mismatch", "zstd: ..."
    message_count: int | None = None   # from the message index, when the file has one

    def describe(self) -> str:
        topics = ", ".join(self.topics) if self.topics else "unknown topics"
        count = "" if self.message_count is None else f"{self.message_count} message(s), "
        return (f"{self.file.name}: damaged chunk at byte {self.offset} skipped ({count}"
                f"{topics}; log time {_utc(self.start_ns)} .. {_utc(self.end_ns)}): "
                f"{self.reason}")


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
            value = yaml_text.load(value)
        except yaml.YAMLError as exc:
            raise BagReadError(f"offered_qos_profiles is not YAML: {exc}") from None
    return list(value or [])


def _chunk_records(chunk: Chunk) -> list:
    """The records of a chunk, CRC checked; ValueError (with a short reason) when damaged."""
    try:
        return breakup_chunk(chunk, validate_crc=True)
    except ValueError as exc:
        if "crc" in str(exc).lower():
            raise ValueError("CRC mismatch (chunk content altered)") from None
        raise ValueError(f"undecodable chunk ({exc})") from None
    except Exception as exc:  # noqa: BLE001 — zstd/lz4/struct errors of damaged bytes
        raise ValueError(f"undecodable chunk ({chunk.compression or 'uncompressed'}: "
                         f"{type(exc).__name__}: {exc})") from None


_RECORD_READERS = {
    Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read, Opcode.CHUNK: Chunk.read,
    Opcode.MESSAGE_INDEX: MessageIndex.read, Opcode.FOOTER: Footer.read,
}


class _Scan:
    """Top-level records of a possibly torn or damaged file, in file order: yields
    ("schema"|"channel"|"message", record) and records damaged chunks through callbacks;
    stops with a note at the first record it cannot frame (torn end, damaged length)."""

    def __init__(self, path: pathlib.Path, on_bad_chunk, on_torn):
        self.path = path
        self.on_bad_chunk = on_bad_chunk
        self.on_torn = on_torn

    def __iter__(self):
        size = self.path.stat().st_size
        with open(self.path, "rb") as stream:
            data = ReadDataStream(stream)
            try:
                if data.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                    raise NotMcapError(self.path)
                last_bad = None
                while True:
                    offset = data.count
                    opcode = data.read1()
                    length = data.read8()
                    if length > size - data.count:
                        raise McapError(f"record at byte {offset} claims {length} bytes, past "
                                        "the end of the file")
                    body = data.read(length) if length else b""
                    reader = _RECORD_READERS.get(opcode)
                    if opcode == Opcode.MESSAGE:
                        yield "message", Message.read(ReadDataStream(io.BytesIO(body)), length)
                        continue
                    if reader is None:
                        continue
                    if opcode == Opcode.CHUNK:
                        chunk = None
                        try:
                            chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
                            records = _chunk_records(chunk)
                        except (ValueError, McapError, EOFError) as exc:
                            reason = str(exc) if chunk is not None else "damaged chunk header"
                            last_bad = self.on_bad_chunk(offset, chunk, reason)
                            continue
                        last_bad = None
                        for record in records:
                            kind = type(record).__name__.lower()
                            yield kind, record
                        continue
                    record = reader(ReadDataStream(io.BytesIO(body)))
                    if isinstance(record, MessageIndex):
                        if last_bad is not None:
                            last_bad.append((record.channel_id, len(record.records)))
                        continue
                    if isinstance(record, Footer):
                        return
                    yield type(record).__name__.lower(), record
            except NotMcapError:
                raise
            except (McapError, EOFError, ValueError, OSError) as exc:
                self.on_torn(exc)


def _reading_index(summary: Summary) -> Summary:
    """What :meth:`BagReader.messages` needs of a file's summary, kept while the reader is
    open: its chunk indexes and its channels' ids and topics. The rest (schemas' text,
    channels' QoS YAML, statistics) is read into :attr:`BagReader.topics` once; kept per file
    it was ~21 kB a file, 2.6 MB of the 121 per-day files of a 120-day archive, held for the
    whole of a `hipcal solve` (a 1 230-day mission of per-day files: ~26 MB)."""
    kept = Summary()
    kept.chunk_indexes = summary.chunk_indexes
    kept.channels = {cid: Channel(id=ch.id, topic=ch.topic,
                                  message_encoding=ch.message_encoding, metadata={},
                                  schema_id=ch.schema_id)
                     for cid, ch in summary.channels.items()}
    return kept


class BagReader:
    """Open a bag directory or a bare ``.mcap`` file.

    ``topics`` maps topic names to :class:`TopicInfo`; ``messages()`` yields
    :class:`RawMessage` in log-time order within each file, files in their order.

    Notes about damaged or unusual input are strings in :attr:`warnings` (each passed to
    ``on_warning(text)`` as found, or logged at WARNING without a callback); damaged chunks are also
    :class:`SkippedChunk` entries in :attr:`skipped_chunks` (each chunk once, however often
    the bag is read). ``damaged`` is true once any data was found lost; ``damage_summary()``
    is the one-line account of it for a command's final summary.
    """

    def __init__(self, path, on_warning: Callable[[str], None] | None = None):
        self.path = pathlib.Path(path)
        self.metadata: dict | None = None
        self.warnings: list[str] = []
        self.skipped_chunks: list[SkippedChunk] = []
        self.torn_files: list[pathlib.Path] = []
        self._on_warning = on_warning
        self._skipped_at: set[tuple[pathlib.Path, int]] = set()
        self.files: list[pathlib.Path] = self._find_files()
        self._complete: dict[pathlib.Path, bool] = {}
        self._summaries: dict[pathlib.Path, Summary] = {}
        self._channels: dict[pathlib.Path, dict[int, Channel]] = {}
        self.topics: dict[str, TopicInfo] = {}
        self._scan_topics()

    # -- notes -------------------------------------------------------------------------
    def warn(self, text: str) -> None:
        """Record (and log) a note about the input."""
        if text in self.warnings:
            return
        self.warnings.append(text)
        if self._on_warning is not None:
            self._on_warning(text)
        else:
            log.warning("%s", text)

    @property
    def damaged(self) -> bool:
        """True when data of the bag was found lost: skipped chunks or a torn file."""
        return bool(self.skipped_chunks or self.torn_files)

    def damage_summary(self) -> str | None:
        """One line on what was lost (None when nothing was)."""
        parts = []
        if self.skipped_chunks:
            topics = sorted({t for c in self.skipped_chunks for t in c.topics})
            counts = [c.message_count for c in self.skipped_chunks]
            known = [n for n in counts if n is not None]
            lost = f", {sum(known)} message(s)" if len(known) == len(counts) else ""
            parts.append(f"{len(self.skipped_chunks)} damaged chunk(s) skipped{lost} on "
                         f"{', '.join(topics) or 'unknown topics'}, log time "
                         f"{_utc(min(c.start_ns for c in self.skipped_chunks))} .. "
                         f"{_utc(max(c.end_ns for c in self.skipped_chunks))}")
        if self.torn_files:
            parts.append(f"{len(self.torn_files)} file(s) end without a summary (writer "
                         f"killed?): {', '.join(f.name for f in self.torn_files)}; the "
                         "incomplete last chunk is lost")
        return "; ".join(parts) if parts else None

    def _skip_chunk(self, path: pathlib.Path, offset: int, topics, start_ns: int,
                    end_ns: int, reason: str, count: int | None) -> SkippedChunk | None:
        if (path, offset) in self._skipped_at:
            return None
        self._skipped_at.add((path, offset))
        chunk = SkippedChunk(path, offset, tuple(topics), start_ns, end_ns, reason, count)
        self.skipped_chunks.append(chunk)
        self.warn(chunk.describe())
        return chunk

    # -- discovery ---------------------------------------------------------------------
    def _find_files(self) -> list[pathlib.Path]:
        if self.path.is_file():
            if self.path.name == "metadata.yaml":
                self.path = self.path.parent
                return self._find_files()
            check_mcap_file(self.path)
            return [self.path]
        if not self.path.is_dir():
            raise BagReadError(f"{self.path}: no such bag directory or .mcap file")
        meta_path = self.path / "metadata.yaml"
        if meta_path.is_file():
            try:
                doc = yaml_text.load(meta_path.read_text())
                self.metadata = doc["rosbag2_bagfile_information"]
            except (yaml.YAMLError, KeyError, TypeError, UnicodeDecodeError) as exc:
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
            for f in files:
                check_mcap_file(f)
            return files
        files = sorted(self.path.glob("*.mcap"))
        if not files:
            raise BagReadError(f"{self.path}: no metadata.yaml and no .mcap file")
        for f in files:
            check_mcap_file(f)
        self.warn(f"{self.path}: no metadata.yaml; reading {len(files)} .mcap file(s)")
        return files

    def _file_summary(self, path: pathlib.Path):
        with open(path, "rb") as stream:
            try:
                return make_reader(stream).get_summary()
            except Exception:  # noqa: BLE001 — a damaged summary: read the file by scanning
                return None

    def _scan(self, path: pathlib.Path, channels: dict[int, Channel]):
        """Records of a file read front to back (no summary, or no chunk index)."""
        def on_bad_chunk(offset, chunk, reason):
            self._flush_pending_bad()
            # the message indexes after a chunk name its channels and counts: the chunk is
            # noted once they are read, at the next record
            indexes: list[tuple[int, int]] = []
            start = chunk.message_start_time if chunk is not None else 0
            end = chunk.message_end_time if chunk is not None else 0
            self._pending_bad = (path, offset, start, end, reason, indexes, channels)
            return indexes

        def on_torn(exc):
            self._flush_pending_bad()
            if path not in self.torn_files:
                self.torn_files.append(path)
            self.warn(f"{path.name}: truncated or damaged after the last complete chunk "
                      f"({type(exc).__name__}: {exc}); run 'hipcal bag recover'")

        self._pending_bad = None
        for kind, record in _Scan(path, on_bad_chunk, on_torn):
            self._flush_pending_bad()
            if kind == "channel":
                channels.setdefault(record.id, record)
            yield kind, record
        self._flush_pending_bad()

    def _flush_pending_bad(self) -> None:
        pending = getattr(self, "_pending_bad", None)
        if pending is None:
            return
        self._pending_bad = None
        path, offset, start, end, reason, indexes, channels = pending
        topics = sorted({channels[c].topic if c in channels else f"? (channel {c})"
                         for c, _n in indexes})
        count = sum(n for _c, n in indexes) if indexes else None
        self._skip_chunk(path, offset, topics, start, end, reason, count)

    def _scan_topics(self) -> None:
        for path in self.files:
            summary = self._file_summary(path)
            self._complete[path] = summary is not None
            if summary is not None:
                self._summaries[path] = _reading_index(summary)
                self._channels[path] = self._summaries[path].channels
                stats = summary.statistics.channel_message_counts if summary.statistics else {}
                for channel in summary.channels.values():
                    self._add_channel(channel, summary.schemas.get(channel.schema_id),
                                      stats.get(channel.id, 0))
            else:
                schemas: dict[int, Schema] = {}
                channels: dict[int, Channel] = {}
                counts: dict[int, int] = {}
                for kind, record in self._scan(path, channels):
                    if kind == "schema":
                        schemas[record.id] = record
                    elif kind == "message":
                        counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
                self._channels[path] = channels
                for channel in channels.values():
                    self._add_channel(channel, schemas.get(channel.schema_id),
                                      counts.get(channel.id, 0))
        if self.metadata:
            for entry in self.metadata.get("topics_with_message_count", []):
                meta = entry["topic_metadata"]
                info = self.topics.setdefault(meta["name"], TopicInfo(meta["name"], meta["type"]))
                info.type = info.type or meta.get("type", "")
                info.qos = info.qos or _parse_qos(meta.get("offered_qos_profiles"))
                info.type_hash = info.type_hash or meta.get("type_description_hash", "")
        for name in [n for n, info in self.topics.items() if not info.type]:
            del self.topics[name]
            self.warn(f"topic {name}: no schema and no type in metadata.yaml; its messages "
                      "are skipped")

    def _add_channel(self, channel: Channel, schema: Schema | None, count: int) -> None:
        if channel.message_encoding != "cdr":
            self.warn(f"topic {channel.topic}: encoding {channel.message_encoding!r} "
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
            info.msgdef = schema.data.decode(errors="replace")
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
        """Messages of the wanted topics in [start_ns, end_ns); damaged chunks are skipped
        (see :attr:`skipped_chunks`)."""
        wanted = set(topics) if topics is not None else None
        for path in self.files:
            summary = self._summaries.get(path)
            if summary is not None and summary.chunk_indexes:
                yield from self._messages_indexed(path, summary, wanted, start_ns, end_ns)
            else:
                yield from self._messages_scanned(path, wanted, start_ns, end_ns)

    def verify(self) -> list[SkippedChunk]:
        """Read every chunk once (CRC checked) and return the damaged ones."""
        for _ in self.messages():
            pass
        return list(self.skipped_chunks)

    def _keep(self, topic, log_time, wanted, start_ns, end_ns) -> bool:
        return ((wanted is None or topic in wanted) and topic in self.topics
                and (start_ns is None or log_time >= start_ns)
                and (end_ns is None or log_time < end_ns))

    def _messages_indexed(self, path, summary, wanted, start_ns, end_ns):
        channels = summary.channels
        wanted_ids = None if wanted is None else {
            cid for cid, ch in channels.items() if ch.topic in wanted}
        indexes: list[ChunkIndex] = []
        for index in summary.chunk_indexes:
            if start_ns is not None and index.message_end_time < start_ns:
                continue
            if end_ns is not None and index.message_start_time >= end_ns:
                continue
            if (wanted_ids is not None and index.message_index_offsets
                    and not wanted_ids & set(index.message_index_offsets)):
                continue
            indexes.append(index)
        indexes.sort(key=lambda i: (i.message_start_time, i.chunk_start_offset))
        # merge in log-time order: a message is released once no later chunk can precede it.
        # Messages of one log time come in the order they were written (chunk offset, then
        # place in the chunk), not by their chunks' rank: a solution bag's chunks do not start
        # in time order (a revision is written late with its old stamp), and ranking them by
        # start time read one stamp's messages in an order that depended on where the chunk
        # boundaries fell (the sharded solve's merged bag and the sequential one, written in
        # chunks cut elsewhere, read one stamp's gyro calibrations in other orders; a
        # revision could be read before the message it revises)
        heap: list = []
        with open(path, "rb") as stream:
            for index in indexes:
                while heap and heap[0][0] < index.message_start_time:
                    yield heapq.heappop(heap)[3]
                records = self._read_indexed_chunk(path, stream, index, channels)
                for k, record in enumerate(records):
                    if not isinstance(record, Message):
                        continue
                    channel = channels.get(record.channel_id)
                    if channel is None or not self._keep(channel.topic, record.log_time,
                                                         wanted, start_ns, end_ns):
                        continue
                    heapq.heappush(heap, (
                        record.log_time, index.chunk_start_offset, k, RawMessage(
                            channel.topic, self.topics[channel.topic].type, record.data,
                            record.log_time, record.publish_time, record.sequence)))
        while heap:
            yield heapq.heappop(heap)[3]

    def _read_indexed_chunk(self, path, stream, index: ChunkIndex, channels) -> list:
        try:
            stream.seek(index.chunk_start_offset)
            data = ReadDataStream(stream)
            if data.read1() != Opcode.CHUNK:
                raise ValueError("no chunk record at the indexed offset")
            length = data.read8()
            if length + 9 != index.chunk_length:
                raise ValueError("chunk length differs from its index")
            body = data.read(length)
            if len(body) != length:
                raise ValueError("file ends inside the chunk")
            return _chunk_records(Chunk.read(ReadDataStream(io.BytesIO(body))))
        except (ValueError, McapError, EOFError, OSError) as exc:
            topics = sorted({channels[c].topic if c in channels else f"? (channel {c})"
                             for c in index.message_index_offsets})
            self._skip_chunk(path, index.chunk_start_offset, topics, index.message_start_time,
                             index.message_end_time, str(exc),
                             self._indexed_count(stream, index))
            return []

    @staticmethod
    def _indexed_count(stream, index: ChunkIndex) -> int | None:
        """Messages in a chunk, from its message index records (None if unreadable)."""
        if not index.message_index_offsets:
            return None
        total = 0
        try:
            for offset in index.message_index_offsets.values():
                stream.seek(offset)
                data = ReadDataStream(stream)
                if data.read1() != Opcode.MESSAGE_INDEX:
                    return None
                length = data.read8()
                record = MessageIndex.read(ReadDataStream(io.BytesIO(data.read(length))))
                total += len(record.records)
        except (ValueError, McapError, EOFError, OSError):
            return None
        return total

    def _messages_scanned(self, path, wanted, start_ns, end_ns):
        channels: dict[int, Channel] = {}
        for kind, record in self._scan(path, channels):
            if kind != "message":
                continue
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
