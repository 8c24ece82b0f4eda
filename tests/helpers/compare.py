"""Field-by-field comparison of an rclpy message with a message decoded by another library."""
import array

import numpy as np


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
