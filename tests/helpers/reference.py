"""Solutions recorded by ``hipcal solve`` before a refactoring (tests/data/reference_*.npz), and
their comparison with what the stages publish now, message for message and field for field.

A recording holds, per solution topic and field, one array over the topic's messages in
publication order (array fields concatenated, with ``<topic>|<field>|length`` giving each
message's length; strings as unicode), so that the comparison is exact (float64 bit for bit)
and a difference names the message and field.
"""
from __future__ import annotations

import dataclasses
import pathlib

import numpy as np

DATA = pathlib.Path(__file__).resolve().parents[1] / "data"


def _value(v) -> np.ndarray:
    a = np.asarray(v)
    if a.dtype == object:
        a = a.astype(str)
    return a


def flatten(emitted, topics) -> dict[str, np.ndarray]:
    """{key: array} of the (topic, block) pairs of ``topics`` (see the module docstring)."""
    fields: dict[tuple[str, str], list[np.ndarray]] = {}
    for topic, block in emitted:
        if topic not in topics:
            continue
        for f in dataclasses.fields(block):
            fields.setdefault((topic, f.name), []).append(_value(getattr(block, f.name)))
    out: dict[str, np.ndarray] = {}
    for (topic, name), values in fields.items():
        if values[0].ndim == 0:
            out[f"{topic}|{name}"] = np.array(values)
        else:
            out[f"{topic}|{name}"] = np.concatenate(values)
            out[f"{topic}|{name}|length"] = np.array([v.size for v in values])
    return out


def _where(want: dict, key: str, a: np.ndarray, b: np.ndarray) -> str:
    """Where a difference of ``key`` is: the message (index in the topic's order), the
    element and both values."""
    if a.shape != b.shape:
        return f"shape {a.shape} recorded, {b.shape} now"
    diff = np.flatnonzero(a.ravel() != b.ravel())
    at = int(diff[0]) if diff.size else 0
    lengths = want.get(f"{key}|length")
    if lengths is None:
        where = f"message {at}"
    else:
        m = int(np.searchsorted(np.cumsum(lengths), at, side="right"))
        where = f"message {m}, element {at - int(np.sum(lengths[:m]))}"
    return f"{where}: recorded {a.ravel()[at]!r}, now {b.ravel()[at]!r}"


def save(path, emitted, topics) -> None:
    np.savez_compressed(path, **flatten(emitted, topics))


#: fields added to a recorded topic since the recordings were made (issue 26: the hand-over's
#: method and validity span; the values of the fields recorded are still compared bit for bit)
ADDED_SINCE = frozenset({
    "/hipcal/time/station_delays|method", "/hipcal/time/station_delays|valid_from_utc_s",
    "/hipcal/time/station_delays|valid_to_utc_s"})


def differences(path, emitted, topics, limit: int = 10) -> list[str]:
    """What differs between the recording at ``path`` and ``emitted`` (empty: the same
    messages, field for field, bit for bit; an integer field added since the recording
    counts as unchanged where it is 0 in every message, as a new flag is on nominal data)."""
    want = dict(np.load(path))
    got = flatten(emitted, topics)
    found: list[str] = []
    for key in sorted(set(want) | set(got)):
        if key in got and key not in want and got[key].dtype.kind in "iub" and \
                not got[key].any():
            continue   # a flag field added since the recording, at its default 0 everywhere
        if key in got and key not in want and key in ADDED_SINCE:
            continue   # a field added since the recording that its messages did not have
        if key not in got or key not in want:
            found.append(f"{key}: {'missing now' if key not in got else 'new'}")
            continue
        a, b = want[key], got[key]
        if a.shape == b.shape and a.dtype.kind in "USb" and np.array_equal(a, b):
            continue
        if a.shape == b.shape and a.dtype.kind not in "USb" and \
                np.array_equal(a, b, equal_nan=True):
            continue
        found.append(f"{key}, {_where(want, key, a, b)}")
        if len(found) >= limit:
            break
    return found


# -- the cases: inputs as `hipcal solve` reads them, and the outputs compared ---------------

CLOCK_TOPIC = "/hipcal/clock/solution"
TAGGED_TOPIC = "/hipcal/time/tagged"
CORRECTED_TOPIC = "/hipcal/time/corrected"
DELAYS_TOPIC = "/hipcal/time/station_delays"
TOPICS = (CLOCK_TOPIC, TAGGED_TOPIC, CORRECTED_TOPIC, DELAYS_TOPIC)
REPO = pathlib.Path(__file__).resolve().parents[2]
SAMPLE_RAW = REPO / "bags" / "sample" / "raw"
STRESS_SCENARIO = REPO / "hipcal_ros" / "config" / "scenario_stress.yaml"
STRESS_PARAMS = REPO / "hipcal_ros" / "config" / "timetag_stress.yaml"
#: the stress case: seed 1, 1.5 days (the time tagging tests' run: every time-tagging case and
#: the heater break, 1.3 days in)
STRESS_DAYS, STRESS_SEED = 1.5, 1


def solve_chain(raw_dir, goldstone_from_launch: bool):
    """[(topic, block)] the orbit, time tagging and clock stages publish on the bag
    ``raw_dir``, chained in one process as `hipcal solve` chains them (bag order, each stage's
    output at once to the stages downstream, then each stage's end, upstream first)."""
    from helpers.clock_data import RAW, station_table
    from hipcal_ros.bag import BagReader
    from hipcal_ros.convert import to_block
    from hipcal_ros.estimators.base import config_from
    from hipcal_ros.estimators.clock import ClockConfig, ClockStage
    from hipcal_ros.estimators.orbit_events import OrbitStage
    from hipcal_ros.estimators.time_tagging import TimeTagConfig, TimeTagStage
    stages = [OrbitStage(config_from(OrbitStage.Config, {})),
              TimeTagStage(config_from(TimeTagConfig,
                                       {"stations": station_table(goldstone_from_launch)})),
              ClockStage(config_from(ClockConfig, {}))]
    out = []

    def route(topic, block):
        for stage in stages:
            if topic in stage.inputs:
                for t, b in stage.on_block(topic, block):
                    out.append((t, b))
                    route(t, b)
    for raw, msg in BagReader(pathlib.Path(raw_dir)).decoded(list(RAW)):
        route(raw.topic, to_block(msg))
    for stage in stages:
        for t, b in stage.on_end():
            out.append((t, b))
            route(t, b)
    return out
