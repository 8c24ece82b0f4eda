"""Synthetic gyro readings for the gyro core's unit tests: the simulator's noise model (readout,
reset carried to the next reading, quantisation with carried remainder; sim/gyros.py) on
limit-cycle-like rates, without a simulation run."""
import numpy as np

from hipcal_ros.mission.constants import ARCSEC_RAD, FRAME_TICKS, OBT_TICK_HZ

T = FRAME_TICKS / OBT_TICK_HZ
QUANTUM = 1.5707963267948966e-07
SPIN = 168.75 * ARCSEC_RAD
TICK0 = 7_000_000_000


def rates(n, rng, level_arcsec_s=2.0):
    """Mean rates over n frames (rad/s): x/y/z piecewise constant (firings every ~300 frames)
    with a slow torque term, z about the scan rate."""
    t = np.arange(n) * T
    w = np.zeros((n, 3))
    for a in range(3):
        seg = np.cumsum(rng.random(n) < 1 / 300)
        lvl = rng.normal(0, level_arcsec_s, seg.max() + 1)
        w[:, a] = lvl[seg] + 0.001 * np.sin(2 * np.pi * t / 640 + a)
    return w * ARCSEC_RAD + np.array([0.0, 0.0, SPIN])


def readings(w_mean, response, drift, sigma_a, rng, quantum=QUANTUM, scale=None, extra=None):
    """Rates as the gyro reads them (counts x quantum / T) and the true rates."""
    n = len(w_mean)
    sc = np.ones(n) if scale is None else scale
    true = w_mean @ response + drift + (0.0 if extra is None else extra)
    a = rng.normal(0, sigma_a, n) * sc
    b = rng.normal(0, sigma_a / np.sqrt(3), n) * sc
    meas = true + a + b - np.r_[0.0, b[:-1]]
    start = rng.random()
    run = start + np.cumsum(meas * T / quantum)
    counts = np.diff(np.floor(np.r_[start, run]))
    return counts * quantum / T, true


def ticks(n):
    return TICK0 + np.arange(n, dtype=np.int64) * FRAME_TICKS


def effective_noise(sigma_a, quantum=QUANTUM):
    """Standard deviation and lag-1 of the readings' errors (as sim/truth.py)."""
    q2 = (quantum / T) ** 2
    var = sigma_a ** 2 * 5 / 3 + q2 / 6
    return np.sqrt(var), (-sigma_a ** 2 / 3 - q2 / 12) / var


def random_walk(t_s, rate, rng):
    """A random walk of ``rate`` (variance per second) at the sorted times t_s, from 0 at the
    first."""
    dt = np.diff(np.asarray(t_s, float), prepend=t_s[0])
    return np.cumsum(rng.normal(0.0, 1.0, len(dt)) * np.sqrt(rate * dt))
