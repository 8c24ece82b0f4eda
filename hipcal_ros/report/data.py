"""Reading a report's input: the solution topics of a solutions bag (and, optionally, the
ephemeris of the raw bag it came from), decoded into typed blocks with one validation
(:func:`hipcal_ros.convert.to_block`). A message that is not a valid block is counted with
the reason, not dropped silently; a path that is not a bag, or a bag without any solution
topic, is a :class:`ReportInputError` (one line for the command)."""
from __future__ import annotations

import collections
import dataclasses
import pathlib
from typing import Any, Iterable

from ..blocks import BY_TYPE
from ..topics import EPHEMERIS

EPHEMERIS_TOPIC = EPHEMERIS


class ReportInputError(ValueError):
    """The input cannot make a report (not a bag, no solution topic, ...)."""


@dataclasses.dataclass
class ReportInput:
    """Decoded blocks by topic, in bag order; ``messages`` the ROS messages of the /hipcal/
    topics (for the accuracy checks, kept only when asked); ``rejected`` (topic, reason) ->
    count of messages that were not valid blocks; ``warnings`` notes about damaged input."""
    blocks: dict[str, list[Any]]
    messages: dict[str, list[Any]]
    rejected: collections.Counter
    warnings: list[str]
    sources: list[pathlib.Path]

    def missing(self, topics: Iterable[str]) -> list[str]:
        """Which of ``topics`` hold no message."""
        return [t for t in topics if not self.blocks.get(t)]


def _open(path, warnings: list[str]):
    from ..bag import BagReader, BagReadError
    path = pathlib.Path(path)
    if not path.exists():
        raise ReportInputError(f"no such bag: {path}")
    try:
        return BagReader(path, on_warning=warnings.append)
    except BagReadError as exc:
        raise ReportInputError(str(exc)) from None


def read_input(solutions_bag, raw_bag=None, keep_messages: bool = False,
               progress: bool = False, wanted: Iterable[str] | None = None) -> ReportInput:
    """Decode the solution topics (types of :data:`hipcal_ros.blocks.BY_TYPE`) of
    ``solutions_bag`` and, from ``raw_bag`` when given, the ephemeris. ``wanted``: the
    topics to decode besides every /hipcal/ one (default: every typed topic), so that raw
    topics recorded alongside (``--record-raw``) are not decoded for nothing."""
    from ..convert import BlockError, to_block
    warnings: list[str] = []
    plan = []
    solutions = _open(solutions_bag, warnings)
    keep = None if wanted is None else set(wanted)
    topics = sorted(t for t, info in solutions.topics.items()
                    if info.type in BY_TYPE and info.message_count > 0
                    and (keep is None or t in keep or t.startswith("/hipcal/")))
    if not any(t.startswith("/hipcal/") for t in topics):
        raise ReportInputError(f"{solutions.path}: no solution topic (/hipcal/...) with "
                               "messages in this bag; is it a solutions bag of hipcal "
                               "solve/reprocess?")
    plan.append((solutions, topics))
    if raw_bag is not None:
        raw = _open(raw_bag, warnings)
        if EPHEMERIS_TOPIC in topics:
            warnings.append(f"{EPHEMERIS_TOPIC} read from {solutions.path}, not {raw.path}")
        elif EPHEMERIS_TOPIC in raw.topics:
            plan.append((raw, [EPHEMERIS_TOPIC]))
        else:
            warnings.append(f"{raw.path}: no {EPHEMERIS_TOPIC} in it")
    total = sum(reader.topics[t].message_count for reader, names in plan for t in names)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=total, desc="report: reading", unit="msg", leave=False)
    blocks: dict[str, list[Any]] = {}
    messages: dict[str, list[Any]] = {}
    rejected: collections.Counter = collections.Counter()
    try:
        for reader, names in plan:
            for raw, msg in reader.decoded(names):
                if bar is not None:
                    bar.update()
                try:
                    block = to_block(msg)
                except BlockError as exc:
                    rejected[(raw.topic, str(exc))] += 1
                    continue
                blocks.setdefault(raw.topic, []).append(block)
                if keep_messages and raw.topic.startswith("/hipcal/"):
                    messages.setdefault(raw.topic, []).append(msg)
            warnings += [w for w in reader.warnings if w not in warnings]
    finally:
        if bar is not None:
            bar.close()
    if not any(t.startswith("/hipcal/") for t in blocks) and not any(
            t.startswith("/hipcal/") for t, _ in rejected):
        # every solution message was in damaged chunks: nothing to report, as for a bag
        # without solutions (a report of empty figures would look like a result)
        raise ReportInputError(f"{solutions.path}: no solution message could be read "
                               f"({solutions.damage_summary() or 'none found'})")
    return ReportInput(blocks, messages, rejected, warnings, [r.path for r, _ in plan])
