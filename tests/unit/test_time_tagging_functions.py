"""The time tagging's seed functions on synthetic arrays with known answers (no stage, no
simulator): Goldstone's sudden delay changes located to the format and sized, with an honest
formal error, and nothing found where there is none."""
import numpy as np
import pytest

from hipcal_ros.estimators.time_tagging import delay_step_sigma, delay_steps

NOISE_S = 2e-4                  # the tags' noise
DRIFT_S = 1e-6 * 10.67          # the clock's drift per format, s
THRESHOLD_S = 0.005             # the stage's smallest delay change


def pass_offsets(rng, n=600, steps=()):
    """Emission TT - OBT of one pass: drift, noise, and (format, size) delay changes."""
    i = np.arange(n)
    y = 0.3 + DRIFT_S * i + rng.normal(0, NOISE_S, n)
    for k, size in steps:
        y[k:] += size
    return y


def test_each_delay_change_is_located_to_the_format_and_sized_within_its_error():
    rng = np.random.default_rng(21)
    z = []
    for _ in range(300):
        y = pass_offsets(rng, steps=((211, 0.037), (420, -0.027)))
        out = delay_steps(y, THRESHOLD_S)
        assert np.flatnonzero(out).tolist() == [211, 420]
        sigma = delay_step_sigma(y)
        z += [(out[211] - 0.037) / sigma, (out[420] + 0.027) / sigma]
    z = np.array(z)
    # the difference of two means of 6 formats: noise x sqrt(2 / 6) = 0.115 ms
    assert delay_step_sigma(pass_offsets(rng)) == pytest.approx(NOISE_S * np.sqrt(2 / 6),
                                                                rel=0.15)
    assert np.mean(np.abs(z) <= 3) >= 0.98
    assert 0.8 < np.sqrt(np.mean(z**2)) < 1.2
    assert abs(np.mean(z)) < 3 / np.sqrt(z.size)     # the drift is taken out: no bias


def test_a_change_near_another_or_the_pass_edge_is_sized_from_the_formats_between():
    rng = np.random.default_rng(22)
    y = pass_offsets(rng, n=100, steps=((3, 0.02), (50, 0.03), (53, -0.03)))
    out = delay_steps(y, THRESHOLD_S, window=6)
    assert np.flatnonzero(out).tolist() == [3, 50, 53]
    sigma = NOISE_S * np.sqrt(1 / 3 + 1 / 3)        # three formats on each side at most
    assert out[3] == pytest.approx(0.02, abs=4 * NOISE_S * np.sqrt(1 / 3 + 1 / 6))
    assert out[50] == pytest.approx(0.03, abs=4 * sigma)
    assert out[53] == pytest.approx(-0.03, abs=4 * NOISE_S * np.sqrt(1 / 3 + 1 / 6))


def test_no_change_is_found_in_noise_a_slow_shift_or_a_short_pass():
    rng = np.random.default_rng(23)
    for _ in range(200):
        assert not delay_steps(pass_offsets(rng), THRESHOLD_S).any()
    # a heater anomaly spreads 8 ms over a minute: ~1.4 ms a format, not a delay change
    y = pass_offsets(rng)
    y[300:306] += np.linspace(0, 0.008, 8)[1:7]
    y[306:] += 0.008
    assert not delay_steps(y, THRESHOLD_S).any()
    assert delay_steps(np.array([0.1]), THRESHOLD_S).tolist() == [0.0]
    assert delay_step_sigma(np.array([0.1, 0.2])) == 0.0
