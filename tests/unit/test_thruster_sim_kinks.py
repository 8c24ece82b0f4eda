"""The simulated reconstruction's firing kinks (the true changes it removes before its spline
fit, issue 21): exact for an attitude error that accelerates, as it does in the spinning
nominal frame, so that the reconstruction's error at a firing is only its documented
firing-rate error (two-point slopes added half the acceleration times the grid step, with a
sign tied to the thruster, and biased the thruster calibration)."""
import numpy as np

from hipcal_ros.mission.constants import MAS_RAD
from hipcal_ros.sim.reconstruction import firing_kinks, one_sided_slopes

QUARTER_FRAME_S = 32.0 / 15.0 / 4


def _accelerating_error_with_kinks(jumps_rad_s, firing_steps, n=400):
    """e(t) on a quarter-frame grid: a smooth part accelerating at tens of mas/s^2 (cubic in
    t) plus a ramp from each firing on."""
    t = 7.0e8 + QUARTER_FRAME_S * np.arange(n)
    x = t - t[0]
    acc = np.array([13.0, -5.0, 9.0]) * MAS_RAD          # rad/s^2, the default run's rms
    jerk = np.array([-2.0, 1.0, 0.5]) * MAS_RAD / 60.0
    e = 1e-3 + 1e-5 * x[:, None] + 0.5 * acc * x[:, None]**2 + jerk * x[:, None]**3 / 6
    for k, dw in zip(firing_steps, jumps_rad_s):
        e += np.where(t >= t[k], t - t[k], 0.0)[:, None] * dw
    return t, e


def test_kinks_are_the_jumps_whatever_the_acceleration():
    steps = [40, 44, 120, 300]                            # a frame apart at the closest
    jumps = np.array([[2.0e-5, 0, 0], [0, -1.8e-5, 0], [0, 0, 1.9e-5], [-2.1e-5, 0, 3e-6]])
    t, e = _accelerating_error_with_kinks(jumps, steps)
    times, kinks = firing_kinks(t, e, t[steps])
    assert np.allclose(times, t[steps])
    # two-point slopes were off by the acceleration times the step, ~0.5e-2 "/s = 2.4e-8 rad/s;
    # the three-point ones by the jerk times the step squared
    assert np.max(np.abs(kinks - jumps)) < 1e-10


def test_end_slope_for_the_next_chunk_second_order():
    t, e = _accelerating_error_with_kinks(np.zeros((0, 3)), [])
    x = t - t[0]
    acc = np.array([13.0, -5.0, 9.0]) * MAS_RAD
    jerk = np.array([-2.0, 1.0, 0.5]) * MAS_RAD / 60.0
    exact = 1e-5 + acc * x[-1] + jerk * x[-1]**2 / 2
    slope = one_sided_slopes(t, e, np.array([len(t) - 1]), -1)[0]
    assert np.max(np.abs(slope - exact)) < 1e-10      # a two-point slope: 1.7e-8 rad/s off
