"""``hipcal bag recover``: rebuild a finished bag from a file whose writer was killed."""
from __future__ import annotations

import pathlib

from .reader import BagReader
from .writer import BagWriter


def recover(source, out=None) -> tuple[pathlib.Path, int, list[str]]:
    """Copy every message of the complete chunks of ``source`` (a torn .mcap, or a bag
    directory holding one) into a finished bag directory ``out`` (default
    ``<source>-recovered``). Returns (out path, messages recovered, warnings)."""
    source = pathlib.Path(source)
    reader = BagReader(source)
    if out is None:
        stem = source.stem if source.suffix == ".mcap" else source.name
        out = source.parent / f"{stem}-recovered"
    out = pathlib.Path(out)
    count = 0
    with BagWriter(out) as writer:
        for info in reader.topics.values():
            writer.add_topic(info.name, info.type, info.qos, info.type_hash)
        for raw in reader.messages():
            writer.write(raw.topic, raw.data, raw.log_time_ns, raw.publish_time_ns, raw.sequence)
            count += 1
    return out, count, list(reader.warnings)
