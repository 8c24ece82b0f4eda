"""Canonical CDR: the same message always gives the same bytes.

rclpy's serializer leaves alignment padding uninitialised, so two runs of the simulator with
one seed would write different bags. Messages we write ourselves are validated by
hipcal_ros.convert and encoded with rosbags' serializer (built from the installed .msg
definitions), which zeroes the padding; any CDR reader decodes them alike.
"""
from __future__ import annotations

import array
import functools

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ..convert import split_stamp, validated_fields
from . import schema


@functools.cache
def _store():
    return get_typestore(Stores.ROS2_JAZZY)


@functools.cache
def _rosbags_class(type_name: str):
    store = _store()
    if type_name not in store.types:
        store.register(get_types_from_msg(schema.msgdef(type_name), type_name))
    return store.types[type_name]


def encode(type_name: str, stamp_utc_s: float | None = None, frame_id: str = "",
           stamp_ns: int | None = None, **fields) -> bytes:
    """Validate ``fields`` like :func:`hipcal_ros.convert.to_msg` and return canonical CDR
    (the header stamp from ``stamp_ns`` exactly when given, else from ``stamp_utc_s``)."""
    pkg, kind, name = schema.normalize_type(type_name)
    type_name = f"{pkg}/{kind}/{name}"
    cls, values = validated_fields(type_name, **fields)
    store = _store()
    target = _rosbags_class(type_name)
    defaults = _defaults(cls)  # rclpy defaults for fields not given (read, never written)
    kwargs = {}
    for field in cls.get_fields_and_field_types():
        if field == "header":
            if stamp_ns is not None:
                sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
            else:
                sec, nanosec = split_stamp(stamp_utc_s) if stamp_utc_s is not None else (0, 0)
            time_cls = store.types["builtin_interfaces/msg/Time"]
            header_cls = store.types["std_msgs/msg/Header"]
            kwargs[field] = header_cls(stamp=time_cls(sec=sec, nanosec=nanosec),
                                       frame_id=frame_id)
        elif field in values:
            kwargs[field] = values[field]
        else:
            kwargs[field] = _from_rclpy_default(getattr(defaults, field))
    return bytes(store.serialize_cdr(target(**kwargs), type_name))


@functools.cache
def _defaults(cls):
    return cls()


def strict_payload(type_name: str, data: bytes) -> tuple[bytes, int]:
    """``data`` cut to the end of the message it holds, and how many bytes were cut.

    Fast CDR (Jazzy) sizes a message as if every empty sequence of 8-byte elements were
    aligned to 8, so rclpy and DDS hand over up to 4 bytes per such sequence past the
    message's end (eProsima/Fast-CDR#299). Fast CDR reads the cut message alike; strict
    readers (rosbags) refuse the long one ("CDR message size mismatch"). A payload that does
    not parse, or a type this store cannot build, is returned whole: the recorder keeps what
    it got.
    """
    if len(data) < 8 or data[:2] not in (b"\x00\x00", b"\x00\x01"):
        return data, 0
    try:
        _rosbags_class(type_name)
        store = _store()
        msgdef = store.get_msgdef(type_name)
        parse = msgdef.deserialize_cdr_le if data[1] else msgdef.deserialize_cdr_be
        _message, pos = parse(memoryview(data)[4:], 0, msgdef.cls, store)
    except Exception:  # noqa: BLE001 - any failure: not ours to judge, keep the bytes
        return data, 0
    end = 4 + pos
    end += -end % 4          # CDR payloads end on 4 bytes; strict readers allow that
    if end >= len(data):
        return data, 0
    return bytes(data[:end]), len(data) - end


def canonical(type_name: str, data) -> bytes:
    """``data`` (a CDR message of ``type_name``, e.g. as DDS delivered it) re-serialized as
    canonical CDR: the same values always give the same bytes (alignment padding zeroed,
    nothing past the message's end: also what :func:`strict_payload` cuts), byte for byte
    what :func:`encode` writes for those values. A payload that does not parse, or a type
    this store cannot build, is returned as it is (the recorder keeps what it got)."""
    data = bytes(data)
    if len(data) < 8 or data[:2] not in (b"\x00\x00", b"\x00\x01"):
        return data
    try:
        msgdef = _msgdef(type_name)
        store = _store()
        little = bool(data[1])
        parse = msgdef.deserialize_cdr_le if little else msgdef.deserialize_cdr_be
        message, _pos = parse(memoryview(data)[4:], 0, msgdef.cls, store)
        out = bytes(store.serialize_cdr(message, msgdef.name, little_endian=little))
    except Exception:  # noqa: BLE001 - any failure: not ours to judge, keep the bytes
        return data
    return out


@functools.cache
def _msgdef(type_name: str):
    _rosbags_class(type_name)
    return _store().get_msgdef(type_name)


def _from_rclpy_default(value):
    """rosbags classes take every field: the ones not given get rclpy's defaults."""
    if isinstance(value, array.array):
        return np.frombuffer(value, dtype=np.dtype(value.typecode)).copy()
    if isinstance(value, np.ndarray):
        return value.copy()
    return value


def decode(type_name: str, data: bytes, cls=None):
    """CDR bytes -> the installed message class's instance, decoded by rosbags (no rclpy:
    ``hipcal solve`` reads bags with it) and validated as :func:`hipcal_ros.convert.to_msg`
    does (BlockError naming the field); the header stamp is kept to the nanosecond."""
    from ..convert import message_class, to_msg
    pkg, kind, name = schema.normalize_type(type_name)
    type_name = f"{pkg}/{kind}/{name}"
    cls = cls or message_class(type_name)
    _rosbags_class(type_name)    # registers the installed definition once
    decoded = _store().deserialize_cdr(data, type_name)
    fields = {f: getattr(decoded, f) for f in cls.get_fields_and_field_types() if f != "header"}
    msg = to_msg(cls, **fields)
    header = getattr(decoded, "header", None)
    if header is not None:
        msg.header.stamp.sec, msg.header.stamp.nanosec = header.stamp.sec, header.stamp.nanosec
        msg.header.frame_id = header.frame_id
    return msg



def decode_block(type_name: str, data: bytes):
    """CDR bytes -> the typed block (:mod:`hipcal_ros.blocks`), exactly what
    ``to_block(decode(type_name, data))`` gives, with the same checks and BlockErrors, but
    without building the rclpy message between (``hipcal solve`` reads every input block
    so: the message's array copies and its second validation were a fifth of the solve)."""
    from .. import blocks
    from ..convert import BlockError, block_from_values, message_class
    pkg, kind, name = schema.normalize_type(type_name)
    type_name = f"{pkg}/{kind}/{name}"
    block_cls = blocks.BY_TYPE.get(type_name)
    if block_cls is None:
        raise BlockError(type_name, "-", "no block class for this type")
    cls = message_class(type_name)
    _rosbags_class(type_name)    # registers the installed definition once
    decoded = _store().deserialize_cdr(data, type_name)
    fields = {f: getattr(decoded, f) for f in _field_names(cls)}
    _, values = validated_fields(cls, **fields)
    stamp = decoded.header.stamp
    return block_from_values(block_cls, cls, values, stamp.sec * 1_000_000_000 + stamp.nanosec)


@functools.cache
def _field_names(cls) -> tuple[str, ...]:
    return tuple(f for f in cls.get_fields_and_field_types() if f != "header")
