"""Canonical CDR of what DDS delivers (the recorder): the same values give the same bytes,
whatever the alignment padding held, and they are the bytes `hipcal solve` writes."""
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message

from helpers.samples import MSG_TYPES, sample
from hipcal_ros.bag import cdr
from hipcal_ros.convert import message_class


def padding_offsets(type_name, data):
    """Offsets of the bytes that carry no value: changing one leaves the message decoded
    by rclpy (Fast CDR) as it was."""
    cls = message_class(type_name)
    reference = repr(deserialize_message(data, cls))
    found = []
    for k in range(4, len(data)):
        probe = bytearray(data)
        probe[k] ^= 0xA5
        try:
            same = repr(deserialize_message(bytes(probe), cls)) == reference
        except Exception:   # noqa: BLE001 - a byte that breaks decoding carries structure
            same = False
        if same:
            found.append(k)
    return found


@pytest.mark.parametrize("type_name", MSG_TYPES)
def test_dds_bytes_become_the_bytes_of_the_canonical_writer(type_name):
    msg = sample(type_name, seed=3)
    dds = serialize_message(msg)
    got = cdr.canonical(type_name, dds)
    assert deserialize_message(got, message_class(type_name)) == msg
    fields = {name: getattr(msg, name) for name in msg.get_fields_and_field_types()
              if name != "header"}
    if "header" in msg.get_fields_and_field_types():
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        expected = cdr.encode(type_name, stamp_ns=stamp, frame_id=msg.header.frame_id, **{
            k: (np.asarray(v) if not isinstance(v, (str, int, float, bool)) else v)
            for k, v in fields.items()})
        assert got == expected


@pytest.mark.parametrize("type_name", ["hipcal_msgs/msg/OrbitEvent",
                                       "hipcal_msgs/msg/ClockSolution",
                                       "hipcal_msgs/msg/TimeTagBlock"])
def test_garbage_in_the_padding_gives_the_same_bytes(type_name):
    clean = cdr.canonical(type_name, serialize_message(sample(type_name, seed=5)))
    pads = padding_offsets(type_name, clean)
    assert pads, "a type with no padding proves nothing here"
    assert not any(clean[k] for k in pads)          # canonical: padding is zero
    dirty = bytearray(clean)
    for k in pads:
        dirty[k] = 0xEE                              # what uninitialised memory may hold
    dirty += b"\xee" * 4                             # and Fast CDR's bytes past the end
    assert cdr.canonical(type_name, bytes(dirty)) == clean


def test_what_does_not_parse_is_kept_as_it_is():
    junk = b"\x00\x01\x00\x00" + b"\x07" * 3
    assert cdr.canonical("hipcal_msgs/msg/OrbitEvent", junk) == junk
    assert cdr.canonical("no_pkg/msg/Nothing", b"\x00\x01\x00\x00abcdefgh") == \
        b"\x00\x01\x00\x00abcdefgh"
