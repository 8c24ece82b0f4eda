"""The one conversion module: arrays in and out, and bad blocks refused by field name."""
import numpy as np
import pytest

from hipcal_ros.convert import BlockError, from_msg, to_msg

N = 1000


def attitude_arrays(n=N):
    rng = np.random.default_rng(1)
    q = rng.normal(size=(4, n))
    q /= np.linalg.norm(q, axis=0)
    return dict(obt_ticks=np.arange(n, dtype=np.uint64) * 491_520, qx=q[0], qy=q[1], qz=q[2],
                qw=q[3], wx_rad_s=rng.normal(size=n) * 1e-5, wy_rad_s=rng.normal(size=n) * 1e-5,
                wz_rad_s=np.full(n, 8.18e-4))


def test_attitude_round_trip_keeps_every_value():
    arrays = attitude_arrays()
    msg = to_msg("hipcal_msgs/msg/AttitudeBlock", stamp_utc_s=631152000.25, **arrays)
    back = from_msg(msg)
    assert back["stamp_utc_s"] == pytest.approx(631152000.25, abs=1e-9)
    for name, values in arrays.items():
        assert back[name].dtype == values.dtype
        np.testing.assert_array_equal(back[name], values)


def test_strings_and_small_integers():
    msg = to_msg("hipcal_msgs/msg/TimeTagBlock", format_counter=[1, 2], obt_ticks=[0, 2457600],
                 gst_utc_s=[1.0, 11.6], reported_delay_s=[0.01, 0.01], station=["ODW", "PER"])
    back = from_msg(msg)
    assert back["station"].tolist() == ["ODW", "PER"]
    assert back["format_counter"].dtype == np.uint64


def test_unequal_lengths_name_the_field():
    arrays = attitude_arrays()
    arrays["qy"] = arrays["qy"][:-1]
    with pytest.raises(BlockError, match=r"AttitudeBlock\.qy: parallel arrays differ"):
        to_msg("hipcal_msgs/msg/AttitudeBlock", **arrays)


def test_unequal_lengths_in_a_received_message_are_refused():
    msg = to_msg("hipcal_msgs/msg/GyroBlock", gyro_id=1, quantum_rad=1.57e-7,
                 integration_s=32 / 15, obt_ticks=[1, 2, 3], counts=[4, 5, 6])
    msg.counts = msg.counts[:2]  # as a foreign publisher could send it
    with pytest.raises(BlockError, match=r"GyroBlock\.\w+: parallel arrays differ"):
        from_msg(msg)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_values_name_the_field_and_index(bad):
    arrays = attitude_arrays()
    arrays["wz_rad_s"] = arrays["wz_rad_s"].copy()
    arrays["wz_rad_s"][17] = bad
    with pytest.raises(BlockError, match=r"wz_rad_s: 1 NaN/inf value\(s\), first at index 17"):
        to_msg("hipcal_msgs/msg/AttitudeBlock", **arrays)
    msg = to_msg("hipcal_msgs/msg/AttitudeBlock", **attitude_arrays())
    msg.wz_rad_s[17] = bad
    with pytest.raises(BlockError, match=r"AttitudeBlock\.wz_rad_s"):
        from_msg(msg)


def test_wrong_types_name_the_field():
    arrays = attitude_arrays()
    arrays["obt_ticks"] = arrays["obt_ticks"].astype(float) + 0.5
    with pytest.raises(BlockError, match=r"obt_ticks: expected integers"):
        to_msg("hipcal_msgs/msg/AttitudeBlock", **arrays)
    with pytest.raises(BlockError, match=r"on_time_units: values -1\.\.4 outside"):
        to_msg("hipcal_msgs/msg/ThrusterBlock", obt_ticks=[1, 2], thruster=[0, 1],
               on_time_units=[-1, 4])
    with pytest.raises(BlockError, match=r"station: expected a sequence of str"):
        to_msg("hipcal_msgs/msg/TimeTagBlock", format_counter=[1], obt_ticks=[0],
               gst_utc_s=[1.0], reported_delay_s=[0.0], station=[7])
    with pytest.raises(BlockError, match=r"qx: expected numbers"):
        to_msg("hipcal_msgs/msg/AttitudeBlock", **{**attitude_arrays(2), "qx": ["a", "b"]})


def test_missing_and_unknown_fields_are_refused():
    arrays = attitude_arrays()
    del arrays["qw"]
    with pytest.raises(BlockError, match=r"qw: array not given"):
        to_msg("hipcal_msgs/msg/AttitudeBlock", **arrays)
    with pytest.raises(BlockError, match=r"speed: no such field"):
        to_msg("hipcal_msgs/msg/AttitudeBlock", speed=[1.0], **attitude_arrays())


def test_solution_groups_checked_but_independent_arrays_free():
    ok = to_msg("hipcal_msgs/msg/ClockSolution", knots_obt_s=[0, 0, 0, 0, 1, 1, 1, 1],
                coefficients=[0.1, 0.2, 0.3, 0.4], coefficient_sigma_s=[1e-3] * 4,
                break_obt_s=[], break_size_s=[])
    assert from_msg(ok)["knots_obt_s"].size == 8
    with pytest.raises(BlockError, match=r"TorqueCalibration\.value_rad_s2"):
        to_msg("hipcal_msgs/msg/TorqueCalibration", term=["x:sin1", "y:cos1"],
               value_rad_s2=[1e-8], sigma_rad_s2=[1e-10, 1e-10])


def test_an_optional_block_array_left_empty_is_filled_in_and_a_wrong_length_refused():
    from hipcal_ros.convert import to_block
    n = 3
    arrays = dict(format_counter=np.arange(n, dtype=np.uint64), obt_ticks=np.arange(n, dtype=np.uint64),
                  utc_emit_s=np.ones(n), tt_s=np.ones(n), light_time_s=np.full(n, 0.1),
                  delay_correction_s=np.zeros(n), lockin_seconds=np.zeros(n, np.int8),
                  station=["ODW"] * n, flags=np.zeros(n, np.uint8))
    # a bag written before delay_sigma_s existed (or by a tool that lacks it): taken as exact
    block = to_block(to_msg("hipcal_msgs/msg/TimeCorrectionBlock", **arrays))
    assert block.delay_sigma_s.tolist() == [0.0] * n
    assert len(block.select(block.flags == 0)) == n
    given = to_block(to_msg("hipcal_msgs/msg/TimeCorrectionBlock", delay_sigma_s=[1e-5] * n,
                            **arrays))
    assert given.delay_sigma_s.tolist() == [1e-5] * n
    with pytest.raises(BlockError, match=r"TimeCorrectionBlock\.delay_sigma_s: parallel"):
        to_msg("hipcal_msgs/msg/TimeCorrectionBlock", delay_sigma_s=[1e-5], **arrays)


@pytest.mark.parametrize("type_name, field", [("ThrusterCalibration", "zero_point_units"),
                                              ("TorqueCalibration", "value_rad_s2")])
def test_nan_is_a_published_value_where_it_means_undetermined_and_inf_never(type_name, field):
    """A thruster with too few firings and a torque term the orbit cannot determine are
    published as NaN (with a quality bit), never as numbers; inf stays bad input there too."""
    from helpers.samples import sample
    from hipcal_ros.convert import to_block
    msg = sample(f"hipcal_msgs/msg/{type_name}", seed=3)
    values = getattr(msg, field)
    values[0] = np.nan
    setattr(msg, field, values)
    block = to_block(msg)
    assert np.isnan(np.asarray(getattr(block, field)).ravel()[0])
    values[0] = np.inf
    setattr(msg, field, values)
    with pytest.raises(BlockError, match=field):
        to_block(msg)


def test_torque_hits_round_trip_three_values_per_hit_and_a_short_array_is_refused():
    """TorqueCalibration's impulsive hits (seed 8.6) as events: a time per hit, the jump and
    its error 3 values per hit; none is an empty set, and a count that disagrees is refused."""
    from hipcal_ros.blocks import TorqueCalibration
    from hipcal_ros.convert import from_block, to_block
    kw = dict(stamp_utc_ns=1, orbit=3, term=np.array(["x:const"]), value_rad_s2=np.array([1.0]),
              sigma_rad_s2=np.array([0.1]), inertia_ratio=np.zeros(6),
              sigma_inertia_ratio=np.zeros(6), magnetic_moment_am2=np.zeros(3),
              eclipse_magnetic_moment_z_am2=0.0, rms_residual_rad_s2=0.0, n_used=5)
    jump, sigma = np.array([1e-5, -5e-6, 0.0, 2e-7, 1e-7, 0.0]), np.full(6, 1e-8)
    back = to_block(from_block(TorqueCalibration(**kw, hit_utc_s=np.array([10.0, 20.0]),
                                                 hit_jump_rad_s=jump, sigma_hit_jump_rad_s=sigma)))
    assert np.array_equal(back.hit_utc_s, [10.0, 20.0]) and np.array_equal(back.hit_jump_rad_s, jump)
    assert np.array_equal(back.sigma_hit_jump_rad_s, sigma)
    assert to_block(from_block(TorqueCalibration(**kw))).hit_utc_s.size == 0
    with pytest.raises(BlockError, match="hit_jump_rad_s"):
        from_block(TorqueCalibration(**kw, hit_utc_s=np.array([10.0]), hit_jump_rad_s=jump,
                                     sigma_hit_jump_rad_s=sigma))
