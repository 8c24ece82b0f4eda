"""The replay parameters of a ``hipcal reprocess`` run (no rclpy here).

A params file's replay section is honoured where it does not contradict what reprocess must
set; ``--rate`` / ``--clock`` on the command line win over it. Every value reprocess sets
over the params file's comes with one line saying which value was used and why, so that
nothing in a params file is silently overridden.
"""
from __future__ import annotations

import dataclasses
import pathlib
import re
from typing import Any, Iterable

import yaml

from .playback.clock import parse_rate
from .playback.sources import Selection

#: The node name reprocess gives replay (its section in a params file).
REPLAY_NAME = "replay"


class ParamsFileError(ValueError):
    """A params file that cannot be read, or whose replay section cannot be used."""


def file_section(params_file, name: str = REPLAY_NAME) -> dict[str, Any]:
    """The parameters a ROS params file gives node ``name``: ``/**`` first, then its own
    section (``name`` or ``/name``), the later winning. Raises :class:`ParamsFileError`."""
    if not params_file:
        return {}
    try:
        doc = yaml.safe_load(pathlib.Path(params_file).read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ParamsFileError(f"params file {params_file}: {exc}") from None
    if doc is None:
        return {}
    if not isinstance(doc, dict):
        raise ParamsFileError(f"params file {params_file}: not a mapping of node names")
    values: dict[str, Any] = {}
    for key in ("/**", name, f"/{name}"):
        section = doc.get(key) or {}
        params = section.get("ros__parameters") if isinstance(section, dict) else None
        if isinstance(params, dict):
            values.update(params)
    return values


def format_rate(rate: float) -> str:
    """A rate as replay's ``rate`` parameter takes it: ``afap`` or the factor."""
    return "afap" if rate <= 0 else f"{rate:g}"


def format_factor(factor: float) -> str:
    """A real-time factor for people: 12,345x, 98.7x, 0.25x."""
    if factor >= 100:
        return f"{factor:,.0f}x"
    if factor >= 1:
        return f"{factor:.1f}x"
    return f"{factor:.2g}x"


def _names(value) -> list[str]:
    """A string-array parameter as names (``[""]`` is ROS's way of saying none)."""
    if isinstance(value, str):
        value = [value]
    return [str(v) for v in (value or []) if v]


@dataclasses.dataclass
class ReplayParams:
    """What reprocess gives replay after the params file (``overrides``), the rate that
    results (0: afap), and one line per value chosen over the params file's (``notes``)."""

    overrides: dict[str, Any]
    rate: float
    notes: list[str]


def replay_params(bag, expect_consumers: list[str], params_file=None,
                  rate: str | float | None = None, clock_hz: float | None = None,
                  needed_topics: Iterable[str] = ()) -> ReplayParams:
    """Merge the params file's replay section, the command line and what reprocess must set.

    ``rate`` / ``clock_hz``: the command line's ``--rate`` / ``--clock`` (None: not given).
    ``needed_topics``: the raw topics some node of the run consumes (or the recorder
    records); a topic selection of the params file that leaves one out is not honoured,
    since its consumers would wait for an end that never comes. Raises
    :class:`ParamsFileError` (or ValueError for a bad ``rate``) before anything starts.
    """
    section = file_section(params_file)
    source = f"the params file's ({params_file})"
    notes: list[str] = []
    overrides: dict[str, Any] = {}

    def force(key: str, value, why: str, same=lambda a, b: a == b) -> None:
        overrides[key] = value
        if key in section and not same(section[key], value):
            notes.append(f"replay {key}: {value!r} instead of {source} {section[key]!r}: {why}")

    force("bag", str(bag), "reprocess plays the bag given on its command line")
    force("expect_consumers", list(expect_consumers) or [""],
          "replay waits for exactly the nodes this run starts",
          same=lambda a, b: _names(a) == _names(b))
    force("exit_when_done", True, "the run ends when replay has played everything")
    force("loop", False, "a looping replay never ends and feeds the calibrations the same "
          "data twice")

    file_rate = None
    if "rate" in section:
        try:
            file_rate = parse_rate(section["rate"])
        except ValueError as exc:
            raise ParamsFileError(f"params file {params_file}: replay rate: {exc}") from None
    if rate is not None:
        try:
            asked = parse_rate(rate)
        except ValueError as exc:
            raise ValueError(f"--rate: {exc}") from None
        if file_rate is not None and file_rate != asked:
            notes.append(f"replay rate: {format_rate(asked)} (--rate) instead of {source} "
                         f"{format_rate(file_rate)}")
    else:
        asked = file_rate if file_rate is not None else 0.0
    overrides["rate"] = format_rate(asked)

    if clock_hz is not None:
        if not clock_hz >= 0:
            raise ValueError(f"--clock must be >= 0 Hz, not {clock_hz}")
        overrides["clock"] = float(clock_hz)
        if "clock" in section and float(section["clock"]) != float(clock_hz):
            notes.append(f"replay clock: {float(clock_hz):g} Hz (--clock) instead of {source} "
                         f"{section['clock']!r} Hz")

    if any(k in section for k in ("topics", "regex", "exclude_regex")):
        topics = _names(section.get("topics"))
        regex, exclude = str(section.get("regex") or ""), str(section.get("exclude_regex") or "")
        try:
            selection = Selection(topics, regex, exclude)
        except re.error as exc:
            raise ParamsFileError(f"params file {params_file}: replay "
                                  f"regex/exclude_regex: {exc}") from None
        left_out = sorted(t for t in set(needed_topics) if not selection(t))
        if left_out:
            # the file's selection plus what this run's nodes consume: without it they
            # would wait for an end that never comes
            included = Selection(topics, regex, "")
            if any(not included(t) for t in left_out):
                overrides["topics"] = topics + [t for t in left_out if not included(t)]
            if exclude and any(re.search(exclude, t) for t in left_out):
                keep = "|".join(re.escape(t) for t in left_out)
                overrides["exclude_regex"] = f"^(?!(?:{keep})$).*?(?:{exclude})"
            notes.append(f"replay topics/regex/exclude_regex: {source} selection plus "
                         f"{', '.join(left_out)}, which this run's nodes consume")
    return ReplayParams(overrides, asked, notes)
