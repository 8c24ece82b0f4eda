"""Field-by-field comparison of an rclpy message with a message decoded by another library,
and the solution messages of a bag as plain values (what the determinism and fault tests
compare against `hipcal solve`)."""
import array
import pathlib

import numpy as np
from rosbags.highlevel import AnyReader


def plain(value):
    """Python lists/scalars from arrays and numpy values."""
    if isinstance(value, (bytes, bytearray)):  # uint8[] as some decoders give it
        return list(value)
    if isinstance(value, (array.array, np.ndarray, list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def assert_same(ours, theirs, path="msg"):
    """Every field of ``ours`` (rclpy) equals the same-named attribute of ``theirs``."""
    for name, idl_type in ours.get_fields_and_field_types().items():
        mine = getattr(ours, name)
        other = getattr(theirs, name)
        if hasattr(mine, "get_fields_and_field_types"):
            assert_same(mine, other, f"{path}.{name}")
            continue
        a, b = plain(mine), plain(other)
        assert a == b, f"{path}.{name} ({idl_type}): {a!r} != {b!r}"


def decoded(value):
    """A message decoded by rosbags as plain nested values (dicts, lists, scalars)."""
    if hasattr(value, "__dataclass_fields__"):
        return {k: decoded(getattr(value, k)) for k in value.__dataclass_fields__
                if k != "__msgtype__"}
    if isinstance(value, np.ndarray):
        return [decoded(v) for v in value.tolist()] if value.dtype.kind == "f" else value.tolist()
    if isinstance(value, list):
        return [decoded(v) for v in value]
    if isinstance(value, float) and value != value:
        return "NaN"   # undetermined (e.g. a TorqueCalibration term): equal to itself here
    return value


def solutions(out):
    """topic -> the messages of every /hipcal/ topic of the bag ``out`` as plain nested
    values, in log order per topic."""
    by_topic = {}
    with AnyReader([pathlib.Path(out)]) as reader:
        wanted = [c for c in reader.connections if c.topic.startswith("/hipcal/")]
        for conn, _, raw in reader.messages(connections=wanted):
            by_topic.setdefault(conn.topic, []).append(
                decoded(reader.deserialize(raw, conn.msgtype)))
    return by_topic


def fields_of(out, topics):
    """topic -> the messages of ``topics`` in the bag ``out`` as decoded by rosbags, in log
    order: each a dict of its top-level fields (arrays as lists, no header), /diagnostics
    as the decoded messages themselves."""
    def top_level(m):
        return {k: (v.tolist() if isinstance(v, np.ndarray) else v)
                for k, v in ((k, getattr(m, k)) for k in m.__dataclass_fields__)
                if k != "__msgtype__" and not hasattr(v, "__dataclass_fields__")}
    by_topic: dict = {}
    with AnyReader([pathlib.Path(out)]) as reader:
        wanted = [c for c in reader.connections if c.topic in topics]
        for c, _, raw in reader.messages(wanted):
            m = reader.deserialize(raw, c.msgtype)
            by_topic.setdefault(c.topic, []).append(m if c.topic == "/diagnostics" else
                                                    top_level(m))
    return by_topic
