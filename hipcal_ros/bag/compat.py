"""Bags whose schemas differ from the installed hipcal_msgs (other writers, older versions):
decode by the bag's own schema, map fields by name onto the current type, fill added fields
with defaults."""
from __future__ import annotations

import dataclasses
import functools
from typing import Any

from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ..convert import message_class
from . import cdr, schema


def _fields_of(msgdef_text: str, type_name: str) -> dict:
    types = get_types_from_msg(msgdef_text, type_name)
    return {name: repr(fields) for name, fields in types.items()}


@functools.cache
def _installed_fields(type_name: str) -> dict:
    return _fields_of(schema.msgdef(type_name), type_name)


def same_layout(bag_msgdef: str, type_name: str) -> bool:
    """True when the bag's schema describes exactly the installed type (comments aside)."""
    if not bag_msgdef:
        return True  # nothing to compare with: trust the type name
    try:
        return _fields_of(bag_msgdef, type_name) == _installed_fields(type_name)
    except Exception:  # noqa: BLE001 — an unparsable schema is not the installed one
        return False


class Translator:
    """Re-encode messages of one bag topic from the bag's schema into the installed type."""

    def __init__(self, type_name: str, bag_msgdef: str):
        self.type_name = type_name
        self.store = get_typestore(Stores.ROS2_JAZZY)
        self.store.register(get_types_from_msg(bag_msgdef, type_name))
        current = set(message_class(type_name).get_fields_and_field_types())
        bag_cls: Any = self.store.types[type_name]   # a dataclass made by rosbags
        bag_fields = {f.name for f in dataclasses.fields(bag_cls)} - {"__msgtype__"}
        self.dropped = sorted(bag_fields - current)
        self.added = sorted(current - bag_fields)

    def describe(self) -> str:
        parts = []
        if self.added:
            parts.append(f"fields filled with defaults: {', '.join(self.added)}")
        if self.dropped:
            parts.append(f"fields not in the installed type, dropped: {', '.join(self.dropped)}")
        return "; ".join(parts) or "field types differ; values converted by name"

    def __call__(self, data: bytes) -> bytes:
        msg = self.store.deserialize_cdr(data, self.type_name)
        fields = {}
        stamp_utc_s = None
        frame_id = ""
        bag_cls: Any = self.store.types[self.type_name]
        for name in (f.name for f in dataclasses.fields(bag_cls)):
            if name == "__msgtype__" or name in self.dropped:
                continue
            value = getattr(msg, name)
            if name == "header":
                stamp_utc_s = value.stamp.sec + value.stamp.nanosec * 1e-9
                frame_id = value.frame_id
                continue
            fields[name] = value
        return cdr.encode(self.type_name, stamp_utc_s=stamp_utc_s, frame_id=frame_id, **fields)
