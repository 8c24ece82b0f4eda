"""Writer of rosbag2 bag directories and bare .mcap files.

Kill-safety: the file is opened unbuffered, so every finished chunk is in the operating
system the moment the mcap library writes it; a SIGKILL loses only the chunk being built
(``max_chunk_age_s`` bounds its age), and ``hipcal bag recover`` gets the rest back. SIGINT and
SIGTERM finalise the file when :func:`install_signal_finalizer` (CLI) or the node runner owns
the signals.
"""
from __future__ import annotations

import atexit
import os
import pathlib
import signal
import time
import weakref
from dataclasses import dataclass, field
from typing import Iterable

from mcap.data_stream import RecordBuilder
from mcap.records import ChunkIndex
from mcap.writer import CompressionType, Writer

from .. import __version__
from ..topics import QosSpec
from . import cdr, schema, yaml_text

_OPEN_WRITERS: "weakref.WeakSet[BagWriter]" = weakref.WeakSet()
# A signal that arrives while a writer is inside write()/close() waits until that call is done,
# so that the file is never finalised from a half-updated writer.
_SIGNAL_STATE = {"busy": 0, "pending": None}


class _Busy:
    def __enter__(self):
        _SIGNAL_STATE["busy"] += 1

    def __exit__(self, *exc):
        _SIGNAL_STATE["busy"] -= 1
        pending = _SIGNAL_STATE["pending"]
        if pending is not None and _SIGNAL_STATE["busy"] == 0:
            _SIGNAL_STATE["pending"] = None
            raise SystemExit(128 + pending)


_BUSY = _Busy()
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"


def qos_dicts(profiles: Iterable[QosSpec | dict]) -> list[dict]:
    """QoS profiles as the dicts of rosbag2's v9 metadata."""
    return [p.as_dict() if isinstance(p, QosSpec) else dict(p) for p in profiles]


def qos_text(profiles: Iterable[QosSpec | dict]) -> str:
    """QoS profiles as the YAML text of a channel's ``offered_qos_profiles``."""
    dicts = qos_dicts(profiles)
    return yaml_text.dump(dicts, sort_keys=False, default_flow_style=False) if dicts else ""


class _PackedChunkIndexes:
    """The chunk indexes an MCAP writer keeps for its summary, held as the bytes of their
    records instead of one :class:`~mcap.records.ChunkIndex` object each.

    The mcap library appends a ChunkIndex per chunk to a list and, at ``finish``, writes each
    into the summary. A ChunkIndex with its offsets dict is ~0.9 kB of Python objects, its
    record ~80 bytes; ``hipcal solve`` writes 64 kB chunks, ~50 a day of data, so the list
    grew ~45 kB a day of data: ~5 MB of a 120-day solve, ~55 MB over the mission (1 230
    days), for as long as the file is open. Here each is serialized as it comes (the record
    ``ChunkIndex.write`` makes) and the summary gets the same bytes, in the same order."""

    def __init__(self) -> None:
        self._data = bytearray()
        self._count = 0

    def append(self, index: ChunkIndex) -> None:
        builder = RecordBuilder()
        index.write(builder)
        self._data += builder.end()
        self._count += 1

    def __len__(self) -> int:
        return self._count

    @property
    def nbytes(self) -> int:
        return len(self._data)

    def __iter__(self):
        # what finish() does with each: ``index.write(summary_builder)``
        yield _RawRecords(bytes(self._data))


class _RawRecords:
    """Records already serialized, written as they are (see :class:`_PackedChunkIndexes`)."""

    def __init__(self, data: bytes):
        self.data = data

    def write(self, stream: RecordBuilder) -> None:
        stream.write(self.data)


def _pack_chunk_indexes(writer: Writer) -> _PackedChunkIndexes:
    """Make ``writer`` keep its chunk indexes packed (:class:`_PackedChunkIndexes`). The
    list is the library's private attribute: if a release renames it, this says so."""
    name = "_Writer__chunk_indices"
    held = getattr(writer, name, None)
    if not isinstance(held, list) or held:
        raise RuntimeError("mcap.writer.Writer keeps its chunk indexes otherwise than "
                           "mcap 1.x did: hipcal_ros.bag.writer._pack_chunk_indexes needs "
                           "updating")
    packed = _PackedChunkIndexes()
    setattr(writer, name, packed)
    return packed


class BagWriteError(OSError):
    """A write to the bag failed (a full disk, a file-size limit, a read-only file system).
    The writer is closed: its file keeps every chunk completed before, readable as a torn
    file (``hipcal bag recover``); nothing more is written to it."""

    def __init__(self, path: pathlib.Path, cause: OSError):
        super().__init__(cause.errno, cause.strerror or str(cause), str(path))
        self.path = path

    def __str__(self) -> str:
        return f"cannot write {self.path}: {self.strerror}"


class _DirectFile:
    """A write-through file: every write goes to the OS at once (the mcap library would wrap a
    raw file in a BufferedWriter, whose buffer a SIGKILL loses)."""

    def __init__(self, path: pathlib.Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
            self._pos += written
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


@dataclass
class _TopicState:
    type: str
    qos: list[dict]
    type_hash: str
    count: int = 0


@dataclass
class _FileState:
    path: pathlib.Path
    start_ns: int | None = None
    end_ns: int | None = None
    count: int = 0
    channels: dict[str, int] = field(default_factory=dict)
    schemas: dict[str, int] = field(default_factory=dict)


class BagWriter:
    """Write serialized (CDR) messages to a rosbag2 bag directory or a bare ``.mcap`` file.

    ``path`` ending in ``.mcap`` writes one bare file (no metadata.yaml, no splitting);
    otherwise a bag directory ``path/`` with ``<name>_<i>.mcap`` files and metadata.yaml.
    """

    def __init__(self, path, *, compression: str = "zstd", chunk_size: int = 1 << 20,
                 split_size_bytes: int = 0, split_duration_s: float = 0.0,
                 max_chunk_age_s: float | None = None):
        self.path = pathlib.Path(path)
        self.bare = self.path.suffix == ".mcap"
        if compression not in ("zstd", "lz4", "none", ""):
            raise ValueError(f"compression must be zstd, lz4 or none, not {compression!r}")
        self._compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4}.get(
            compression, CompressionType.NONE)
        self._chunk_size = int(chunk_size)
        self._split_size = 0 if self.bare else int(split_size_bytes)
        self._split_ns = 0 if self.bare else int(split_duration_s * 1e9)
        self._max_chunk_age = max_chunk_age_s
        if self.bare:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        else:
            if self.path.exists() and any(self.path.iterdir()):
                raise FileExistsError(f"bag directory {self.path} exists and is not empty")
            self.path.mkdir(parents=True, exist_ok=True)
        self._topics: dict[str, _TopicState] = {}
        self._files: list[_FileState] = []
        self._stream: _DirectFile | None = None
        self._mcap: Writer | None = None
        self._chunk_since: float | None = None   # when the open chunk got its first message
        self.closed = False
        self.error: BagWriteError | None = None
        #: extra rosbag2 custom_data (string to string) written into metadata.yaml
        self.custom_data: dict[str, str] = {}
        self._open_file()
        _OPEN_WRITERS.add(self)

    # -- topics ------------------------------------------------------------------------
    def add_topic(self, topic: str, type_name: str, qos: Iterable[QosSpec | dict] = (),
                  type_hash: str | None = None) -> None:
        """Declare a topic before writing to it (its type, offered QoS and RIHS01 hash)."""
        pkg, kind, name = schema.normalize_type(type_name)
        type_name = f"{pkg}/{kind}/{name}"
        known = self._topics.get(topic)
        if known is not None:
            if known.type != type_name:
                raise ValueError(f"topic {topic} already has type {known.type}, not {type_name}")
            return
        digest = schema.type_hash(type_name) if type_hash is None else type_hash
        self._topics[topic] = _TopicState(type_name, qos_dicts(qos), digest)

    @property
    def topics(self) -> dict[str, str]:
        return {name: state.type for name, state in self._topics.items()}

    @property
    def counts(self) -> dict[str, int]:
        return {name: state.count for name, state in self._topics.items()}

    # -- files -------------------------------------------------------------------------
    def _file_path(self, index: int) -> pathlib.Path:
        return self.path if self.bare else self.path / f"{self.path.name}_{index}.mcap"

    def _open_file(self) -> None:
        state = _FileState(self._file_path(len(self._files)))
        # Unbuffered: each chunk reaches the OS when written (survives SIGKILL).
        self._stream = _DirectFile(state.path)
        self._mcap = Writer(self._stream, chunk_size=self._chunk_size,  # type: ignore[arg-type]
                            compression=self._compression)
        self._chunk_indexes = _pack_chunk_indexes(self._mcap)
        self._mcap.start(profile="ros2", library=f"hipcal_ros {__version__} (mcap python)")
        self._files.append(state)
        self._write_rosbag2_record()

    def _open(self) -> tuple[Writer, _DirectFile]:
        """The current file's MCAP writer and stream (a file is open between add_topic and
        close)."""
        if self._mcap is None or self._stream is None:
            raise ValueError(f"bag {self.path}: no file is open")
        return self._mcap, self._stream

    def _write_rosbag2_record(self) -> None:
        """The bag's metadata so far as the ``rosbag2`` metadata record of the current file,
        as rosbag2's MCAP storage plugin writes it (``MCAPStorage::update_metadata``: key
        ``serialized_metadata``, the YAML of rosbag2_bagfile_information, ``ros_distro``
        inside). rosbag2 writes one when a file opens and one before it closes; readers take
        the last, so a file whose writer was killed still names its bag and distro."""
        text = yaml_text.dump(self._bag_info(), sort_keys=False)
        self._open()[0].add_metadata("rosbag2", {"serialized_metadata": text})

    def _finish_file(self) -> None:
        self._write_rosbag2_record()
        mcap, stream = self._open()
        mcap.finish()
        stream.close()
        self._mcap = None
        self._stream = None

    def _channel(self, topic: str) -> int:
        current = self._files[-1]
        channel_id = current.channels.get(topic)
        if channel_id is not None:
            return channel_id
        state = self._topics[topic]
        schema_id = current.schemas.get(state.type)
        if schema_id is None:
            schema_id = self._open()[0].register_schema(
                name=state.type, encoding="ros2msg", data=schema.msgdef(state.type).encode())
            current.schemas[state.type] = schema_id
        channel_id = self._open()[0].register_channel(
            topic=topic, message_encoding="cdr", schema_id=schema_id,
            metadata={"offered_qos_profiles": qos_text(state.qos),
                      "topic_type_hash": state.type_hash})
        current.channels[topic] = channel_id
        return channel_id

    def _maybe_split(self, log_time_ns: int) -> None:
        current = self._files[-1]
        if current.count == 0:
            return
        too_big = self._split_size and self._open()[1].tell() >= self._split_size
        too_long = (self._split_ns and current.start_ns is not None
                    and log_time_ns - current.start_ns >= self._split_ns)
        if too_big or too_long:
            self._finish_file()
            self._open_file()

    # -- writing -----------------------------------------------------------------------
    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int = 0) -> None:
        """Append one serialized message; ``log_time`` = receive time, ``publish_time`` =
        source time (defaults to the log time)."""
        with _BUSY:
            try:
                self._write(topic, data, log_time_ns, publish_time_ns, sequence)
            except BagWriteError:
                raise
            except OSError as exc:
                raise self._failed(exc) from exc

    def _write(self, topic, data, log_time_ns, publish_time_ns, sequence) -> None:
        if self.closed:
            raise ValueError(f"bag {self.path} is closed")
        if topic not in self._topics:
            raise KeyError(f"topic {topic} was not added to bag {self.path} (add_topic first)")
        log_time_ns = int(log_time_ns)
        self._maybe_split(log_time_ns)
        channel_id = self._channel(topic)
        self._open()[0].add_message(channel_id=channel_id, log_time=log_time_ns, data=bytes(data),
                               publish_time=int(log_time_ns if publish_time_ns is None
                                                else publish_time_ns),
                               sequence=int(sequence))
        current = self._files[-1]
        current.count += 1
        current.start_ns = log_time_ns if current.start_ns is None else min(current.start_ns,
                                                                             log_time_ns)
        current.end_ns = log_time_ns if current.end_ns is None else max(current.end_ns,
                                                                         log_time_ns)
        self._topics[topic].count += 1
        if self._chunk_since is None:
            self._chunk_since = time.monotonic()
        self._flush_if_due()

    def _flush_if_due(self) -> None:
        if (self._max_chunk_age is not None and self._chunk_since is not None
                and time.monotonic() - self._chunk_since >= self._max_chunk_age):
            self._open()[0].flush()
            self._chunk_since = None

    def flush_if_due(self) -> None:
        """Close the chunk being built if its first message is ``max_chunk_age_s`` old; a
        recorder calls it on a timer, so that a SIGKILL loses at most that much wall time
        of messages even when none follows to trigger the check in :meth:`write`."""
        with _BUSY:
            if self.closed:
                return
            try:
                self._flush_if_due()
            except OSError as exc:
                raise self._failed(exc) from exc

    def write_message(self, topic: str, msg, log_time_ns: int,
                      publish_time_ns: int | None = None) -> None:
        """Serialize a ROS message with rclpy and append it (cut to the message's end, see
        :func:`hipcal_ros.bag.cdr.strict_payload`, so that strict readers read it)."""
        from rclpy.serialization import serialize_message

        from ..convert import type_name_of
        data, _cut = cdr.strict_payload(type_name_of(msg), serialize_message(msg))
        self.write(topic, data, log_time_ns, publish_time_ns)

    def flush(self) -> None:
        """Close the chunk being built and hand it to the OS (a SIGKILL keeps it)."""
        with _BUSY:
            if self._mcap is not None:
                try:
                    self._mcap.flush()
                except OSError as exc:
                    raise self._failed(exc) from exc
                self._chunk_since = None

    # -- closing -----------------------------------------------------------------------
    def close(self) -> None:
        """Finish the MCAP file (summary, footer) and write metadata.yaml. Idempotent."""
        with _BUSY:
            if self.closed:
                return
            self.closed = True
            _OPEN_WRITERS.discard(self)
            try:
                self._finish_file()
                if not self.bare:
                    self._write_metadata()
            except OSError as exc:
                raise self._failed(exc) from exc

    def _failed(self, exc: OSError) -> BagWriteError:
        """Stop writing after a failed write: the file ends at the last complete chunk (then
        a torn record), readable as a killed writer's file; no metadata.yaml that would
        count messages the file lacks."""
        path = self._files[-1].path if self._files else self.path
        self.closed = True
        self.error = BagWriteError(path, exc)
        _OPEN_WRITERS.discard(self)
        if self._stream is not None:
            self._stream.close()
        self._mcap = None
        self._stream = None
        return self.error

    def _write_metadata(self) -> None:
        text = yaml_text.dump({"rosbag2_bagfile_information": self._bag_info()}, sort_keys=False)
        tmp = self.path / "metadata.yaml.tmp"
        try:
            tmp.write_text(text)
            os.replace(tmp, self.path / "metadata.yaml")
        except OSError:
            tmp.unlink(missing_ok=True)   # no half metadata beside a whole file
            raise

    def _bag_info(self) -> dict:
        """rosbag2_bagfile_information (version 9) of what has been written so far."""
        starts = [f.start_ns for f in self._files if f.start_ns is not None]
        ends = [f.end_ns for f in self._files if f.end_ns is not None]
        start = min(starts) if starts else 0
        duration = (max(ends) - start) if ends else 0
        info = {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": sum(f.count for f in self._files),
            "topics_with_message_count": [
                {"topic_metadata": {"name": name, "type": state.type,
                                    "serialization_format": "cdr",
                                    "offered_qos_profiles": state.qos,
                                    "type_description_hash": state.type_hash},
                 "message_count": state.count}
                for name, state in self._topics.items()],
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [f.path.name for f in self._files],
            "files": [{"path": f.path.name,
                       "starting_time": {"nanoseconds_since_epoch": f.start_ns or 0},
                       "duration": {"nanoseconds": (f.end_ns or 0) - (f.start_ns or 0)},
                       "message_count": f.count} for f in self._files],
            "custom_data": {"writer": f"hipcal_ros {__version__}", **self.custom_data},
            "ros_distro": ROS_DISTRO,
        }
        return info

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def close_open_writers() -> None:
    """Finalise every writer still open in this process (signal handlers, atexit)."""
    for writer in list(_OPEN_WRITERS):
        try:
            writer.close()
        except Exception:  # noqa: BLE001 — finalising the others matters more
            pass


def install_signal_finalizer(signums=(signal.SIGINT, signal.SIGTERM)) -> None:
    """Make SIGINT/SIGTERM exit with status 128 + signal once no writer is mid-call; open bags
    are finalised on the way out (context managers, then atexit)."""

    def handler(signum, _frame):
        if _SIGNAL_STATE["busy"]:
            _SIGNAL_STATE["pending"] = signum
            return
        raise SystemExit(128 + signum)

    for signum in signums:
        signal.signal(signum, handler)


atexit.register(close_open_writers)
