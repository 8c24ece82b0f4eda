"""The one conversion module between hipcal_msgs messages and typed blocks
(:mod:`hipcal_ros.blocks`) or dicts of numpy arrays.

Every node converts with these two functions, so that validation (parallel arrays of equal
length, finite values, integer fields given integers) happens in one place and bad input is
refused with an error that names the type and the field. Sequence fields are moved as whole
buffers: ``array.array(typecode, ndarray.tobytes())`` on the way out and ``np.frombuffer`` on
the way in (DESIGN.md: 1 ms instead of 70 ms for a 100 000-sample AttitudeBlock).
"""
from __future__ import annotations

import array
import dataclasses
import functools
import importlib
import math
from typing import Any, Iterable, Mapping

import numpy as np

#: ROS IDL primitive -> numpy dtype and array.array typecode.
NUMERIC = {
    "double": (np.float64, "d"),
    "float": (np.float32, "f"),
    "int8": (np.int8, "b"),
    "uint8": (np.uint8, "B"),
    "int16": (np.int16, "h"),
    "uint16": (np.uint16, "H"),
    "int32": (np.int32, "i"),
    "uint32": (np.uint32, "I"),
    "int64": (np.int64, "q"),
    "uint64": (np.uint64, "Q"),
}

#: Sequence fields of non-block messages that must have equal length (blocks: all sequences).
PARALLEL_GROUPS: dict[str, tuple[tuple[str, ...], ...]] = {
    "ClockSolution": (("break_obt_s", "break_size_s"), ("coefficients", "coefficient_sigma_s")),
    "GyroCalibration": (("excluded_start_obt_s", "excluded_end_obt_s"),),
    "TorqueCalibration": (("term", "value_rad_s2", "sigma_rad_s2"),
                          ("hit_utc_s", "hit_jump_rad_s", "sigma_hit_jump_rad_s")),
}

#: Sequence fields of blocks that may be empty (not given: the block class fills them in).
OPTIONAL_ARRAYS: dict[str, tuple[str, ...]] = {"TimeCorrectionBlock": ("delay_sigma_s",)}

#: Float fields where NaN is a published value, "not determined by the data", with a quality
#: bit saying so (ThrusterCalibration: a thruster with too few firings in the window,
#: QUALITY_FEW_FIRINGS; TorqueCalibration: coefficients the orbit cannot determine,
#: QUALITY_UNDETERMINED); inf is refused there as anywhere.
NAN_ALLOWED: dict[str, tuple[str, ...]] = {
    "ThrusterCalibration": ("gain_rad_s_per_unit", "sigma_gain_rad_s_per_unit",
                            "zero_point_units", "sigma_zero_point_units", "residual_rad_s",
                            "torque_nm", "cross_coupling_plus_z", "cross_coupling_minus_z",
                            "cov_gain_zero_point", "sigma_cross_coupling_plus_z",
                            "sigma_cross_coupling_minus_z"),
    "TorqueCalibration": ("value_rad_s2", "sigma_rad_s2", "inertia_ratio",
                          "sigma_inertia_ratio", "magnetic_moment_am2",
                          "eclipse_magnetic_moment_z_am2", "rms_residual_rad_s2",
                          "sigma_magnetic_moment_am2", "sigma_eclipse_magnetic_moment_z_am2"),
}

#: Sequence fields of blocks that are not per sample (left out of the equal-length check).
NOT_PER_SAMPLE: dict[str, tuple[str, ...]] = {"RateBlock": ("gyro_ids",)}

#: Sequence fields of blocks holding several values per sample: length = width x samples.
WIDTHS: dict[str, dict[str, int]] = {"RateBlock": {"covariance": 6},
                                     "FiringBlock": {"sigma_dw_rad_s": 3,
                                                     "sigma_predicted_dw_rad_s": 3},
                                     "TorqueCalibration": {"hit_jump_rad_s": 3,
                                                           "sigma_hit_jump_rad_s": 3}}


class BlockError(ValueError):
    """A message or a set of arrays that is not a valid instance of its type."""

    def __init__(self, type_name: str, field: str, reason: str):
        self.type_name = type_name
        self.field = field
        self.reason = reason
        super().__init__(f"{type_name}.{field}: {reason}")


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type`` (also ``pkg/Type``, ``pkg/srv/Type``)."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3:
        raise ValueError(f"not a ROS type name: {type_name!r}")
    module = importlib.import_module(f"{parts[0]}.{parts[1]}")
    return getattr(module, parts[2])


def type_name_of(msg_or_cls) -> str:
    """``pkg/msg/Type`` of a message instance or class."""
    cls = msg_or_cls if isinstance(msg_or_cls, type) else type(msg_or_cls)
    pkg, kind = cls.__module__.split(".")[:2]
    return f"{pkg}/{kind}/{cls.__name__}"


@functools.cache
def _layout(cls) -> tuple[dict[str, str | None], dict[str, str], tuple[tuple[str, ...], ...]]:
    """(sequence fields -> element primitive or None for strings, other fields -> type, groups)."""
    sequences: dict[str, str | None] = {}
    others: dict[str, str] = {}
    for name, idl_type in cls.get_fields_and_field_types().items():
        if idl_type.startswith("sequence<") and "/" not in idl_type:
            element = idl_type[len("sequence<"):-1].split(",")[0]
            if element in NUMERIC:
                sequences[name] = element
            elif element == "string" or element.startswith("string<"):
                sequences[name] = None
            else:
                others[name] = idl_type
        else:
            others[name] = idl_type
    groups: tuple[tuple[str, ...], ...]
    if cls.__name__.endswith("Block"):
        apart = NOT_PER_SAMPLE.get(cls.__name__, ())
        groups = (tuple(s for s in sequences if s not in apart),)
    else:
        groups = PARALLEL_GROUPS.get(cls.__name__, ())
    return sequences, others, groups


def _check_lengths(type_name: str, lengths: Mapping[str, int], groups) -> None:
    short = type_name.rsplit("/", 1)[-1]
    optional = OPTIONAL_ARRAYS.get(short, ())
    widths = WIDTHS.get(short, {})
    samples = dict(lengths)
    for name, width in widths.items():
        if name in lengths:
            if lengths[name] % width:
                raise BlockError(type_name, name, f"length {lengths[name]} is not a multiple "
                                 f"of its {width} values per sample")
            samples[name] = lengths[name] // width
    for group in groups:
        present = [f for f in group if f in samples
                   and not (f in optional and samples[f] == 0)]
        if len({samples[f] for f in present}) > 1:
            detail = ", ".join(f"{f}={samples[f]}" for f in present)
            first = next(f for f in present if samples[f] != samples[present[0]])
            per = f"; samples, with per sample {widths}" if widths else ""
            raise BlockError(type_name, first,
                             f"parallel arrays differ in length ({detail}{per})")


def _check_finite(type_name: str, field: str, values: np.ndarray) -> None:
    if values.dtype.kind != "f":     # only floats hold NaN/inf
        return
    if field in NAN_ALLOWED.get(type_name.rsplit("/", 1)[-1], ()):
        if np.isinf(values).any():
            raise BlockError(type_name, field, "infinite value(s)")
        return
    if not np.isfinite(values).all():
        bad = np.flatnonzero(~np.isfinite(values))
        raise BlockError(type_name, field,
                         f"{bad.size} NaN/inf value(s), first at index {int(bad[0])}")


def _as_numeric(type_name: str, field: str, values: Any, element: str) -> np.ndarray:
    dtype, _ = NUMERIC[element]
    arr = np.asarray(values)
    if arr.size == 0:
        return np.empty(0, dtype)
    if arr.ndim != 1:
        raise BlockError(type_name, field, f"expected a 1-d array, got shape {arr.shape}")
    kind = arr.dtype.kind
    target = np.dtype(dtype)
    if arr.dtype == target:
        pass    # values of the field's own dtype are within its range
    elif target.kind in "iu":
        if kind not in "iub":
            raise BlockError(type_name, field,
                             f"expected integers ({element}), got {arr.dtype} values")
        info = np.iinfo(target.type)  # kind "iu": an integer type
        lo, hi = arr.min(), arr.max()
        if (kind == "i" and lo < 0 and target.kind == "u") or lo < info.min or hi > info.max:
            raise BlockError(type_name, field,
                             f"values {lo}..{hi} outside the range of {element}")
    elif kind not in "fiub":
        raise BlockError(type_name, field, f"expected numbers ({element}), got {arr.dtype} values")
    out = np.ascontiguousarray(arr.astype(target, copy=False))
    _check_finite(type_name, field, out)
    return out


def _check_integer(type_name: str, field: str, value: Any, idl_type: str) -> None:
    """An integer scalar field: an integer within its type's range (the generated setters
    check nothing unless ROS_PYTHON_CHECK_FIELDS is set)."""
    if idl_type not in NUMERIC or np.dtype(NUMERIC[idl_type][0]).kind not in "iu":
        return
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise BlockError(type_name, field, f"expected an integer ({idl_type}), got {value!r}")
    dtype: Any = NUMERIC[idl_type][0]
    info = np.iinfo(dtype)
    if not info.min <= int(value) <= info.max:
        raise BlockError(type_name, field, f"value {value} outside the range of {idl_type}")


def stamp_to_utc_s(stamp) -> float:
    """builtin_interfaces/Time -> UTC POSIX s."""
    return stamp.sec + stamp.nanosec * 1e-9


def split_stamp(utc_s: float) -> tuple[int, int]:
    """UTC POSIX s -> (sec, nanosec) of a builtin_interfaces/Time."""
    if not math.isfinite(utc_s):
        raise BlockError("builtin_interfaces/msg/Time", "sec", f"non-finite time {utc_s}")
    sec = math.floor(utc_s)
    nanosec = int(round((utc_s - sec) * 1e9))
    if nanosec >= 1_000_000_000:
        sec, nanosec = sec + 1, nanosec - 1_000_000_000
    return int(sec), nanosec


def utc_s_to_stamp(utc_s: float, stamp=None):
    """UTC POSIX s -> builtin_interfaces/Time (fills ``stamp`` when given)."""
    if stamp is None:
        from builtin_interfaces.msg import Time
        stamp = Time()
    stamp.sec, stamp.nanosec = split_stamp(utc_s)
    return stamp


@functools.cache
def _scratch(cls):
    """One instance per message class whose generated setters check the scalars (what it
    holds is never read): building one per message was a tenth of the checks' time."""
    return cls()


def validated_fields(cls_or_type, **fields: Any) -> tuple[Any, dict[str, Any]]:
    """Check every field against the message type; return (class, values) with numeric
    sequences as numpy arrays of the field's dtype and string sequences as lists of str.

    Raises :class:`BlockError` naming the field on unequal lengths, NaN/inf, integers out of
    range or non-integers in an integer field, invalid scalars, and unknown fields; a block
    must be given every array.
    """
    cls = message_class(cls_or_type) if isinstance(cls_or_type, str) else cls_or_type
    type_name = type_name_of(cls)
    sequences, others, groups = _layout(cls)
    scratch = None
    values: dict[str, Any] = {}
    lengths: dict[str, int] = {}
    for name, value in fields.items():
        if name in sequences:
            element = sequences[name]
            if element is None:
                items = value.tolist() if isinstance(value, np.ndarray) else list(value)
                if not all(isinstance(s, str) for s in items):
                    raise BlockError(type_name, name, "expected a sequence of str")
                values[name] = items
                lengths[name] = len(items)
            else:
                if name in WIDTHS.get(cls.__name__, {}) and np.ndim(value) == 2:
                    value = np.asarray(value).reshape(-1)   # (n, width) as the block holds it
                values[name] = _as_numeric(type_name, name, value, element)
                lengths[name] = values[name].size
        elif name in others:
            if isinstance(value, float) and not math.isfinite(value) and not (
                    math.isnan(value)
                    and name in NAN_ALLOWED.get(type_name.rsplit("/", 1)[-1], ())):
                raise BlockError(type_name, name, f"non-finite value {value}")
            _check_integer(type_name, name, value, others[name])
            if isinstance(value, np.ndarray):
                _check_finite(type_name, name, value)
            scratch = _scratch(cls) if scratch is None else scratch
            try:  # the generated setter knows each scalar's type and range
                setattr(scratch, name, value)
            except (AssertionError, TypeError, ValueError) as exc:
                raise BlockError(type_name, name, f"invalid value {value!r}: {exc}") from None
            values[name] = value
        else:
            raise BlockError(type_name, name, "no such field")
    if cls.__name__.endswith("Block"):
        optional = OPTIONAL_ARRAYS.get(cls.__name__, ())
        missing = [f for f in sequences if f not in lengths and f not in optional]
        if missing:
            raise BlockError(type_name, missing[0], "array not given")
    _check_lengths(type_name, lengths, groups)
    return cls, values


def to_msg(cls_or_type, stamp_utc_s: float | None = None, frame_id: str = "",
           **fields: Any):
    """Build a message from arrays and scalars, validated by :func:`validated_fields`.

    ``cls_or_type`` is a message class or ``pkg/msg/Type``. Sequence fields take any array-like
    (numpy arrays are moved as one buffer).
    """
    cls, values = validated_fields(cls_or_type, **fields)
    sequences, others, _ = _layout(cls)
    msg = cls()
    for name, value in values.items():
        element = sequences.get(name)
        if element is not None:
            value = array.array(NUMERIC[element][1], value.tobytes())
        setattr(msg, name, value)
    if "header" in others:
        if stamp_utc_s is not None:
            utc_s_to_stamp(stamp_utc_s, msg.header.stamp)
        msg.header.frame_id = frame_id
    return msg


def from_msg(msg, fields: Iterable[str] | None = None) -> dict[str, Any]:
    """Read a message into a dict: sequences as numpy arrays (zero-copy views), strings as
    numpy str arrays, scalars as Python values, the header as ``stamp_utc_s`` and ``frame_id``.

    Raises :class:`BlockError` naming the field when parallel arrays differ in length or a
    float array holds NaN/inf.
    """
    cls: Any = type(msg)
    type_name = type_name_of(cls)
    sequences, others, groups = _layout(cls)
    wanted = set(fields) if fields is not None else None
    out: dict[str, Any] = {}
    lengths: dict[str, int] = {}
    for name, element in sequences.items():
        value = getattr(msg, name)
        lengths[name] = len(value)
        if wanted is not None and name not in wanted:
            continue
        if element is None:
            out[name] = np.asarray(value, dtype=str) if value else np.empty(0, dtype="<U1")
        else:
            dtype = NUMERIC[element][0]
            arr = (np.frombuffer(value, dtype=dtype) if isinstance(value, array.array)
                   else np.asarray(value, dtype=dtype))
            _check_finite(type_name, name, arr)
            out[name] = arr
    _check_lengths(type_name, lengths, groups)
    for name in others:
        if wanted is not None and name not in wanted and name != "header":
            continue
        value = getattr(msg, name)
        if name == "header":
            out["stamp_utc_s"] = stamp_to_utc_s(value.stamp)
            out["frame_id"] = value.frame_id
        else:
            # scalars and fixed-size arrays are checked as on the way out (to_msg): a received
            # message is bad input when it holds what no node may publish
            if isinstance(value, float) and not math.isfinite(value) and not (
                    math.isnan(value)
                    and name in NAN_ALLOWED.get(type_name.rsplit("/", 1)[-1], ())):
                raise BlockError(type_name, name, f"non-finite value {value}")
            if isinstance(value, np.ndarray):
                _check_finite(type_name, name, value)
            out[name] = value
    return out


def block_length(arrays: Mapping[str, Any]) -> int:
    """Number of samples in a converted block (0 when it holds no arrays)."""
    for value in arrays.values():
        if isinstance(value, np.ndarray) and value.ndim == 1:
            return int(value.size)
    return 0


def to_block(msg) -> Any:
    """A message as its typed block (:mod:`hipcal_ros.blocks`), validated as
    :func:`from_msg` does; raises :class:`BlockError` naming the field, or for a type
    without a block class."""
    from . import blocks
    type_name = type_name_of(msg)
    cls = blocks.BY_TYPE.get(type_name)
    if cls is None:
        raise BlockError(type_name, "-", "no block class for this type")
    values = from_msg(msg)
    names = {f.name for f in dataclasses.fields(cls)}
    stamp = msg.header.stamp
    return cls(stamp_utc_ns=stamp.sec * 1_000_000_000 + stamp.nanosec,
               **{k: v for k, v in values.items() if k in names})


def block_from_values(block_cls, msg_cls, values: Mapping[str, Any], stamp_utc_ns: int) -> Any:
    """The block :func:`to_block` makes of ``to_msg(msg_cls, **values)`` (``values`` as
    :func:`validated_fields` returned them, every field given), without the message: numeric
    arrays writable, of their dtype; string sequences as numpy str arrays."""
    sequences, _, _ = _layout(msg_cls)
    names = _block_field_names(block_cls)
    kwargs: dict[str, Any] = {}
    for name, value in values.items():
        if name not in names:
            continue
        if name in sequences and sequences[name] is None:
            value = np.asarray(value, dtype=str) if value else np.empty(0, dtype="<U1")
        elif isinstance(value, np.ndarray) and not value.flags.writeable:
            value = value.copy()   # a view of the CDR bytes: the block owns its data, as via rclpy
        kwargs[name] = value
    return block_cls(stamp_utc_ns=stamp_utc_ns, **kwargs)


@functools.cache
def _block_field_names(block_cls) -> frozenset[str]:
    return frozenset(f.name for f in dataclasses.fields(block_cls))


def from_block(block) -> Any:
    """The message of a typed block, validated as :func:`to_msg` does (the header stamp is
    the block's ``stamp_utc_ns``, exactly)."""
    from . import blocks
    type_name = next((t for t, c in blocks.BY_TYPE.items() if c is type(block)), None)
    if type_name is None:
        raise BlockError(type(block).__name__, "-", "not a block class")
    fields = {f.name: getattr(block, f.name) for f in dataclasses.fields(block)
              if f.name != "stamp_utc_ns"}
    for name in getattr(block, "WIDTHS", {}):   # (n, width) in the block, flat in the message
        fields[name] = np.asarray(fields[name]).reshape(-1)
    msg = to_msg(type_name, **fields)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(block.stamp_utc_ns),
                                                            1_000_000_000)
    return msg
