"""A mission archive: many bags read as one stream, in log-time order (no ROS here).

``hipcal solve ARCHIVE`` takes a bag, a list of bags, or a directory of bags (a mission is
many files: one per day or per chunk); the sharded run reads only the part of it a shard
needs (:class:`ArchiveSource` with a log-time range).
"""
from __future__ import annotations

import heapq
import pathlib
from typing import Iterable, Iterator

from .bag import BagReader
from .playback.sources import BagSource, Item, Selection


def is_bag(path: pathlib.Path) -> bool:
    """A bag directory (rosbag2 metadata or .mcap files directly in it) or a bare .mcap."""
    if path.is_file():
        return path.suffix == ".mcap"
    return path.is_dir() and ((path / "metadata.yaml").exists()
                              or any(p.suffix == ".mcap" for p in path.iterdir()))


def archive_bags(paths: Iterable[str | pathlib.Path]) -> list[pathlib.Path]:
    """The bags of an archive given as bags and/or directories of bags (each directory that
    is not itself a bag contributes the bags directly inside it, by name)."""
    out: list[pathlib.Path] = []
    for p in map(pathlib.Path, paths):
        if not p.exists():
            raise FileNotFoundError(f"{p}: no such bag, archive directory or .mcap file")
        if is_bag(p):
            out.append(p)
            continue
        found = sorted(q for q in p.iterdir() if is_bag(q))
        if not found:
            raise FileNotFoundError(f"{p}: neither a bag nor a directory of bags")
        out.extend(found)
    return out


class ArchiveSource:
    """The selected topics of several bags as one stream in log-time order, optionally only
    over [start_ns, end_ns), except the topics ``from_start``, read from the archive's start
    (sparse reports of a state, e.g. the operations reports: a gyro switched off months ago
    is still off). Messages of equal log time keep their bag's order, bags in the order given
    (a bag split by time gives the same stream as the bag itself)."""

    def __init__(self, paths: Iterable[str | pathlib.Path], selection: Selection,
                 on_warning=None, start_ns: int | None = None, end_ns: int | None = None,
                 from_start: Iterable[str] = ()):
        self.sources = [BagSource(p, selection, on_warning=on_warning) for p in paths]
        self.start_ns, self.end_ns = start_ns, end_ns
        self.from_start = sorted(from_start) if start_ns is not None else []
        self.notes = [n for s in self.sources for n in s.notes]
        self.topics = {t: ty for s in self.sources for t, ty in s.topics.items()}
        # a bag that ends before the range or starts after it is not read at all
        self._used = [s for s in self.sources if self._overlaps(s)]
        self.total = sum(s.total for s in self._used)   # progress only (whole bags)

    def _overlaps(self, source: BagSource) -> bool:
        first, last = source.bounds()
        return ((self.end_ns is None or first < self.end_ns)
                and (self.start_ns is None or last >= self.start_ns
                     or any(t in source.topics for t in self.from_start)))

    def bounds(self) -> tuple[int, int]:
        """(first, last) log time over every bag, ns."""
        b = [s.bounds() for s in self.sources]
        return min(x[0] for x in b), max(x[1] for x in b)

    def items(self) -> Iterator[Item]:
        streams: list[tuple[int, Iterator[Item]]] = []
        for s in self._used:
            first = s.bounds()[0]
            if self.from_start:
                # the state reports before the range, then the range's messages
                streams.append((first, s.items(end_ns=self.start_ns, topics=self.from_start)))
            streams.append((max(first, self.start_ns or first),
                            s.items(start_ns=self.start_ns, end_ns=self.end_ns)))
        return merge_by_stamp(streams)

    def damage_summary(self) -> str | None:
        found = [f"{s.reader.path}: {d}" for s in self._used
                 if (d := s.reader.damage_summary())]
        return "; ".join(found) or None


def merge_by_stamp(streams: list[tuple[int, Iterator[Item]]]) -> Iterator[Item]:
    """The items of ``streams`` ((lower bound of its stamps, items in stamp order)) in stamp
    order, stable (on equal stamps the earlier stream's item first): the order of
    ``heapq.merge`` over them, but a stream is started only once the merge reaches its lower
    bound. ``heapq.merge`` starts every stream at once, and a bag's stream holds its first
    chunk's messages from then on (~1.1 MB a 10-day raw bag: 114 MB for the 90 bags of 900
    days, held from the first message of the solve to each bag's own start)."""
    waiting = sorted(range(len(streams)), key=lambda i: (streams[i][0], i))
    heap: list[tuple[int, int, Item]] = []
    w = 0
    while True:
        # every stream whose items may come at or before the least one held is started;
        # those left start later than it, so nothing of theirs can come before it
        while w < len(waiting) and (not heap or streams[waiting[w]][0] <= heap[0][0]):
            i = waiting[w]
            w += 1
            item = next(streams[i][1], None)
            if item is not None:
                heapq.heappush(heap, (item.stamp_ns, i, item))
        if not heap:
            return
        _, i, item = heap[0]
        yield item
        after = next(streams[i][1], None)
        if after is None:
            heapq.heappop(heap)
        else:
            heapq.heapreplace(heap, (after.stamp_ns, i, after))


def split_bag(bag, out_dir, days: float) -> list[pathlib.Path]:
    """Cut ``bag`` by log time into bags of ``days`` each (``out_dir``/part_000, ...): a
    mission archive of many files. Every message goes to the part its log time falls in, in
    the bag's order, so the parts read as one (:class:`ArchiveSource`) give the bag's stream."""
    from .bag import BagWriter
    reader = BagReader(bag)
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    step_ns = int(days * 86_400e9)
    first: int | None = None
    writers: dict[int, BagWriter] = {}
    try:
        for m in reader.messages():
            first = m.log_time_ns if first is None else first
            k = (m.log_time_ns - first) // step_ns
            w = writers.get(k)
            if w is None:
                w = writers[k] = BagWriter(out_dir / f"part_{k:03d}")
                for info in reader.topics.values():
                    w.add_topic(info.name, info.type, info.qos, info.type_hash or None)
            w.write(m.topic, m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
    finally:
        for w in writers.values():
            w.close()
    return [out_dir / f"part_{k:03d}" for k in sorted(writers)]
