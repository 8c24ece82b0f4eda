"""Synthetic rates and firings for the thruster core's unit tests: a smooth rate history with
the steps of firings whose changes follow the seed 8.4 model with known parameters."""
from __future__ import annotations

import numpy as np

from hipcal_ros.mission.constants import FRAME_TICKS, THRUSTER_UNIT_S

GAIN = np.array([0.028, 0.028, 0.030, 0.030, 0.024, 0.024]) * THRUSTER_UNIT_S / np.repeat(
    [534.0, 590.0, 495.0], 2)
ZERO_POINT = np.array([0.65, 0.90, 0.70, 0.90, 0.60, 0.70])
PLUS_Z = np.array([-0.028, 0.086])
MINUS_Z = np.array([-0.089, -0.019])
AXIS = np.array([0, 0, 1, 1, 2, 2])
SIGN = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
T0_TICKS = 1_000_000_000_000 // FRAME_TICKS * FRAME_TICKS


def true_change(thruster, units, noise, rng):
    """(M, 3) changes of firings (thruster, units) by the model, with ``noise`` per axis."""
    thruster, units = np.asarray(thruster), np.asarray(units, float)
    mag = GAIN[thruster] * np.maximum(units - ZERO_POINT[thruster], 0.0) * (units > 0)
    dw = np.zeros((len(thruster), 3))
    dw[np.arange(len(thruster)), AXIS[thruster]] = SIGN[thruster] * mag
    for k, c in ((4, PLUS_Z), (5, MINUS_Z)):
        sel = thruster == k
        dw[sel, :2] += c * mag[sel, None]
    return dw + np.where((units > 0)[:, None], rng.normal(0.0, noise, dw.shape), 0.0)


def scenario(days=1.0, seed=0, firing_noise=4.85e-8, rate_noise=3e-9, mean_gap_frames=160,
             z_zero_fraction=0.0):
    """Frame-middle ticks, rates (N, 3) and firing records of ``days``; returns a dict with
    the arrays and the true changes per firing."""
    rng = np.random.default_rng(seed)
    n = int(days * 86400 / (FRAME_TICKS / 230400.0))
    frame_start = T0_TICKS + np.arange(n) * FRAME_TICKS
    mid = frame_start + FRAME_TICKS // 2
    t = (mid - mid[0]) / 230400.0
    # firing frames: gaps of at least 20 frames
    gaps = 20 + rng.geometric(1.0 / (mean_gap_frames - 20), size=int(2 * n / mean_gap_frames))
    frames = np.cumsum(gaps)
    frames = frames[frames < n - 40]
    thr = rng.integers(0, 6, len(frames))
    units = np.clip(np.round(rng.gamma(2.0, 6.0, len(frames))), 4, 42).astype(int)
    if z_zero_fraction:
        zero = (thr >= 4) & (rng.uniform(size=len(frames)) < z_zero_fraction)
        units[zero] = 0
    dw = true_change(thr, units, firing_noise, rng)
    rates = np.zeros((n, 3))
    rates[:, 2] = 8.18e-4
    # smooth torques: a constant acceleration and a harmonic of 640 s
    rates += 2e-9 * t[:, None] * np.array([1.0, -0.7, 0.3])
    rates += 4e-8 * np.sin(2 * np.pi * t[:, None] / 640.0 + np.array([0.0, 1.0, 2.0]))
    # steps: each firing (impulsive at its frame start) moves every later sample
    steps = np.zeros((n, 3))
    np.add.at(steps, frames, dw)
    rates += np.cumsum(steps, axis=0)
    rates += rng.normal(0.0, rate_noise, rates.shape)
    return {"ticks": mid.astype(np.int64), "rates": rates, "firing_ticks": frame_start[frames],
            "thruster": thr, "units": units, "dw": dw, "frames": frames}
