"""Seeded, fully populated instances of every hipcal_msgs type (every field non-default)."""
import pathlib

import numpy as np

from hipcal_ros.convert import NOT_PER_SAMPLE, NUMERIC, WIDTHS, message_class

REPO = pathlib.Path(__file__).resolve().parents[2]
MSG_TYPES = sorted(f"hipcal_msgs/msg/{p.stem}" for p in (REPO / "msg_defs" / "msg").glob("*.msg"))
SRV_TYPES = sorted(f"hipcal_msgs/srv/{p.stem}" for p in (REPO / "msg_defs" / "srv").glob("*.srv"))
STATIONS = ["ODW", "PER", "KRU", "GDS"]


def _value(rng, idl_type: str, n: int):
    if idl_type.startswith("sequence<"):
        element = idl_type[len("sequence<"):-1]
        if element == "string":
            return [STATIONS[i % 4] for i in range(n)]
        dtype = np.dtype(NUMERIC[element][0])
        if dtype.kind == "f":
            return rng.normal(size=n).astype(dtype)
        hi = min(np.iinfo(dtype).max, 2**40)
        lo = max(np.iinfo(dtype).min, -(2**40))
        return rng.integers(lo, hi, size=n, endpoint=True).astype(dtype)
    if "[" in idl_type:
        base, size = idl_type[:-1].split("[")
        return np.asarray([_value(rng, base, 1) for _ in range(int(size))],
                          dtype=np.dtype(NUMERIC[base][0]))
    if idl_type == "string":
        return "detail-" + str(int(rng.integers(0, 1000)))
    if idl_type == "boolean":
        return True
    dtype = np.dtype(NUMERIC[idl_type][0])
    if dtype.kind == "f":
        return float(rng.normal())
    return int(rng.integers(1, min(np.iinfo(dtype).max, 2**31)))


def sample(type_name: str, seed: int = 0, n: int = 7):
    """An instance of ``type_name`` with every field set from a seeded generator."""
    rng = np.random.default_rng(seed)
    cls = message_class(type_name)
    msg = cls()
    for name, idl_type in cls.get_fields_and_field_types().items():
        if idl_type == "std_msgs/Header":
            msg.header.stamp.sec = 631_152_000 + seed
            msg.header.stamp.nanosec = 123_456_789
            msg.header.frame_id = "sat"
            continue
        short = type_name.rsplit("/", 1)[-1]
        # several values per sample, or an array that is not per sample (RateBlock.gyro_ids)
        size = 2 if name in NOT_PER_SAMPLE.get(short, ()) else n * WIDTHS.get(short, {}).get(name, 1)
        value = _value(rng, idl_type, size)
        if isinstance(value, np.ndarray) and idl_type.startswith("sequence<"):
            value = value.tolist()
        setattr(msg, name, value)
    return msg
