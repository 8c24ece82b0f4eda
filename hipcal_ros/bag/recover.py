"""``hipcal bag recover``: rebuild a finished bag from a file whose writer was killed."""
from __future__ import annotations

import pathlib

from .reader import BagReader
from .writer import BagWriter


def recover(source, out=None, on_warning=None, with_reader: bool = False):
    """Copy every message of the complete, undamaged chunks of ``source`` (a torn .mcap, or a
    bag directory holding one) into a finished bag directory ``out`` (default
    ``<source>-recovered``); damaged chunks are skipped and noted. Returns (out path,
    messages recovered, warnings), and the BagReader as a fourth item with ``with_reader``
    (its ``skipped_chunks`` and ``damage_summary()`` say what was lost)."""
    source = pathlib.Path(source)
    reader = BagReader(source, on_warning=on_warning)
    if out is None:
        stem = source.stem if source.suffix == ".mcap" else source.name
        out = source.parent / f"{stem}-recovered"
    out = pathlib.Path(out)
    from ..checks import check_out
    problem = check_out(out)
    if problem is not None:   # before writing anything: a file, a full disk, read-only
        raise FileExistsError(problem)
    count = 0
    with BagWriter(out) as writer:
        for info in reader.topics.values():
            writer.add_topic(info.name, info.type, info.qos, info.type_hash)
        for raw in reader.messages():
            writer.write(raw.topic, raw.data, raw.log_time_ns, raw.publish_time_ns, raw.sequence)
            count += 1
    if with_reader:
        return out, count, list(reader.warnings), reader
    return out, count, list(reader.warnings)
