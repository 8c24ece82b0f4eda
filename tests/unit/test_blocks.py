"""Typed blocks: every block type round-trips through its message, field for field, and bad
messages are refused with a BlockError naming the field (no DDS)."""
import dataclasses

import numpy as np
import pytest

from helpers.samples import sample
from hipcal_ros import blocks
from hipcal_ros.convert import BlockError, from_block, message_class, to_block, to_msg


@pytest.mark.parametrize("type_name", sorted(blocks.BY_TYPE))
def test_every_block_type_round_trips_through_its_message(type_name):
    msg = sample(type_name, seed=3)
    block = to_block(msg)
    assert type(block) is blocks.BY_TYPE[type_name]
    assert block.stamp_utc_s == pytest.approx(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
    back = from_block(block)
    for field in message_class(type_name).get_fields_and_field_types():
        if field == "header":
            assert back.header.stamp == msg.header.stamp
            continue
        a, b = getattr(back, field), getattr(msg, field)
        if isinstance(b, str) or np.isscalar(b):
            assert a == b, field
        else:
            assert list(a) == list(b), field
    if block.ARRAYS:
        assert len(block) == 7
        picked = block.select(np.array([0, 2]))
        assert len(picked) == 2
        for name in block.ARRAYS:
            np.testing.assert_array_equal(getattr(picked, name), getattr(block, name)[[0, 2]])


def test_a_block_with_unequal_arrays_or_nan_is_refused_naming_the_field():
    good = dict(format_counter=[1, 2], obt_ticks=[3, 4], gst_utc_s=[1.0, 2.0],
                reported_delay_s=[0.1, 0.1], station=["ODW", "PER"])
    cls = message_class("hipcal_msgs/msg/TimeTagBlock")
    bad = cls(**{**good, "gst_utc_s": [1.0]})
    with pytest.raises(BlockError, match="TimeTagBlock.*differ in length"):
        to_block(bad)
    nan = to_msg(cls, **good)
    nan.gst_utc_s[1] = float("nan")
    with pytest.raises(BlockError, match="gst_utc_s.*NaN"):
        to_block(nan)
    block = to_block(to_msg(cls, **good))
    with pytest.raises(BlockError, match="obt_ticks"):
        from_block(blocks.TimeTagBlock(**{**block.__dict__, "obt_ticks": np.array([-1, 2])}))


def test_blocks_are_frozen():
    block = to_block(sample("hipcal_msgs/msg/GyroBlock"))
    with pytest.raises(dataclasses.FrozenInstanceError):
        block.gyro_id = 2
    assert np.allclose(block.rate_rad_s, block.counts * block.quantum_rad / block.integration_s)


def test_rate_and_firing_blocks_hold_several_values_per_sample_as_rows():
    rates = to_block(sample("hipcal_msgs/msg/RateBlock", seed=5))
    assert rates.covariance.shape == (7, 6) and len(rates.gyro_ids) == 2
    picked = rates.select(np.array([1, 3]))
    np.testing.assert_array_equal(picked.covariance, rates.covariance[[1, 3]])
    np.testing.assert_array_equal(picked.gyro_ids, rates.gyro_ids)   # not per frame: kept
    firings = to_block(sample("hipcal_msgs/msg/FiringBlock", seed=6))
    assert firings.sigma_dw_rad_s.shape == (7, 3)
    assert list(from_block(firings).sigma_dw_rad_s) == list(firings.sigma_dw_rad_s.ravel())


@pytest.mark.parametrize("type_name, field, value, says", [
    ("RateBlock", "covariance", np.zeros(6 * 7 - 1), "not a multiple of its 6"),
    ("RateBlock", "covariance", np.zeros(6 * 6), "differ in length"),
    ("RateBlock", "wy_rad_s", np.zeros(6), "differ in length"),
    ("FiringBlock", "sigma_dw_rad_s", np.zeros(3 * 8), "differ in length"),
    ("FiringBlock", "thruster", np.array([1, 2, 3, 4, 5, 6, 256]), "outside the range of uint8"),
    ("FiringBlock", "on_time_units", np.array([1, 2, 3, 4, 5, 6, -1]), "outside the range"),
    ("FiringBlock", "dwz_rad_s", np.array([0.0] * 6 + [np.nan]), "NaN"),
    ("GyroDestorage", "sigma_s", float("inf"), "non-finite"),
    ("GyroDestorage", "spin_up_end_obt_ticks", -5, "outside the range of uint64"),
    ("GyroDestorage", "gyro_id", 2.0, "expected an integer"),
])
def test_bad_rate_firing_and_destorage_blocks_are_refused_naming_the_field(type_name, field,
                                                                           value, says):
    full = f"hipcal_msgs/msg/{type_name}"
    block = to_block(sample(full, seed=2))
    fields = {k: v for k, v in block.__dict__.items() if k != "stamp_utc_ns"}
    for name in getattr(block, "WIDTHS", {}):
        fields[name] = fields[name].ravel()
    fields[field] = value
    with pytest.raises(BlockError, match=rf"{type_name}\.{field}: .*{says}"):
        to_msg(full, **fields)
    if type_name != "GyroDestorage":   # arrays: a received message is refused as well
        msg = from_block(block)
        setattr(msg, field, getattr(msg, field)[:-1])
        with pytest.raises(BlockError, match=rf"{type_name}\.\w+: "):
            to_block(msg)
