"""The reconstructed inertial rate integrated over each gyro reading's own interval (seed 8.3).

A reading is the angle turned over its interval [obt, obt + integration] (two 16/15 s readouts
summed) divided by the integration time, so the rate it is compared with in eq. 8.2 is the
*mean* of w over that interval, not w sampled at one instant. Here w is the reconstructed rate
at the attitude samples; over each reading a local quadratic through three samples of one
smooth piece is integrated exactly. Smooth pieces end at gaps in the attitude and at rate jumps
(thruster firings act at the start of a frame: a jump lies between two samples and at a reading
boundary, so a reading never straddles one and the stencil must not either).
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import median_filter

from ...mission.constants import OBT_TICK_HZ

#: A jump of the rate between two samples beyond this (rad/s) ends a smooth piece: a firing's
#: velocity change is >= 1e-6 rad/s; the smooth part changes by < 1e-9 rad/s per frame.
JUMP_RAD_S = 1.0e-8
#: frames of the running median the jumps are told from
JUMP_WINDOW = 11


def smooth_pieces(t_s, w_rad_s, jump_rad_s=JUMP_RAD_S, break_s=None):
    """Index of the smooth piece of each attitude sample.

    A new piece starts after a gap (spacing > 1.5 x the median spacing), after an explicit
    break (``break_s``: e.g. firing times, a new piece starts at the first sample at or after
    each) and where the rate's first difference departs from the mean of its two neighbours by
    more than ``jump_rad_s`` on any axis from the running median of its neighbours (a step:
    a firing).

    Returns
    -------
    piece : (n,) int
    """
    t = np.asarray(t_s, float)
    w = np.asarray(w_rad_s, float)
    n = len(t)
    new = np.zeros(n, dtype=bool)
    if n < 2:
        return np.zeros(n, dtype=np.int64)
    dt = np.diff(t)
    step = np.median(dt)
    new[1:] |= dt > 1.5 * step
    d = np.diff(w, axis=0)                              # d[j] = w[j+1] - w[j]
    if len(d) >= 3:
        # the smooth slope by a running median (blind to a few firings in a row)
        # (axis by axis: scipy's 1-d filter, the same medians 5x faster than the n-d one)
        ref = np.column_stack([median_filter(d[:, j], size=JUMP_WINDOW, mode="nearest")
                               for j in range(d.shape[1])])
        jump = np.any(np.abs(d - ref) > jump_rad_s, axis=1)
        new[1:] |= jump
    if break_s is not None and len(break_s):
        k = np.searchsorted(t, np.asarray(break_s, float), side="left")
        k = k[(k > 0) & (k < n)]
        new[k] = True
    return np.cumsum(new)


def integrated_rates(att_obt_ticks, w_rad_s, read_obt_ticks, integration_s, *,
                     break_obt_ticks=None, jump_rad_s=JUMP_RAD_S, tick_hz=OBT_TICK_HZ):
    """Mean reconstructed rate over each reading's interval [obt, obt + integration].

    Per reading, the three attitude samples of one smooth piece nearest to the interval's
    middle define a quadratic in time, integrated exactly over the interval (pieces of two
    samples: a straight line; of one: that sample). A reading whose middle is more than 0.75
    sample spacings from every sample of its piece has no attitude: not valid.

    Parameters
    ----------
    att_obt_ticks : (m,) int
        OBT of the attitude samples (sorted, unique).
    w_rad_s : (m, 3)
        Reconstructed inertial rates there, rad/s.
    read_obt_ticks : (n,) int
        OBT of the start of each reading.
    integration_s : float
        Length of a reading, s (``GyroBlock.integration_s``).
    break_obt_ticks : (k,) int, optional
        Known rate jumps (firing frame starts), in addition to those found in the rates.

    Returns
    -------
    omega : (n, 3)
        Mean rate over each reading, rad/s (NaN where not valid).
    valid : (n,) bool
    """
    att = np.asarray(att_obt_ticks, np.int64)
    reads = np.asarray(read_obt_ticks, np.int64)
    w = np.asarray(w_rad_s, float)
    n = len(reads)
    omega = np.full((n, 3), np.nan)
    valid = np.zeros(n, dtype=bool)
    if len(att) == 0 or n == 0:
        return omega, valid
    ref = att[0]
    t = (att - ref) / tick_hz
    a = (reads - ref) / tick_hz
    b = a + integration_s
    c = 0.5 * (a + b)
    breaks = None if break_obt_ticks is None else (np.asarray(break_obt_ticks, np.int64) - ref) / tick_hz
    piece = smooth_pieces(t, w, jump_rad_s, breaks)
    starts = np.flatnonzero(np.r_[True, piece[1:] != piece[:-1]])
    ends = np.r_[starts[1:], len(t)] - 1                # last index of each piece
    # nearest sample to each reading's middle
    k = np.clip(np.searchsorted(t, c), 1, len(t) - 1) if len(t) > 1 else np.zeros(n, np.int64)
    if len(t) > 1:
        k = np.where(np.abs(t[k - 1] - c) <= np.abs(t[k] - c), k - 1, k)
    spacing = np.median(np.diff(t)) if len(t) > 1 else integration_s
    p = piece[k]
    lo, hi = starts[p], ends[p]
    length = hi - lo + 1
    valid = np.abs(t[k] - c) <= 0.75 * spacing
    # the middle must lie within the piece's own span (half a spacing beyond its end samples)
    first = np.clip(k - 1, lo, np.maximum(hi - 2, lo))
    idx = np.stack([first, np.minimum(first + 1, hi), np.minimum(first + 2, hi)], axis=1)
    x = t[idx] - t[idx[:, 1:2]]                         # local times, centred on the middle one
    aa, bb = a - t[idx[:, 1]], b - t[idx[:, 1]]
    m1 = 0.5 * (aa + bb)                                # mean of x over the interval
    m2 = (aa * aa + aa * bb + bb * bb) / 3.0            # mean of x^2
    weights = np.zeros((n, 3))
    three = length >= 3
    if three.any():
        x0, x1, x2 = x[three, 0], x[three, 1], x[three, 2]
        mm1, mm2 = m1[three], m2[three]
        weights[three, 0] = (mm2 - (x1 + x2) * mm1 + x1 * x2) / ((x0 - x1) * (x0 - x2))
        weights[three, 1] = (mm2 - (x0 + x2) * mm1 + x0 * x2) / ((x1 - x0) * (x1 - x2))
        weights[three, 2] = (mm2 - (x0 + x1) * mm1 + x0 * x1) / ((x2 - x0) * (x2 - x1))
    two = length == 2
    if two.any():   # line through the piece's two samples (idx 0 and 1 are them)
        x0, x1 = x[two, 0], x[two, 1]
        weights[two, 0] = (m1[two] - x1) / (x0 - x1)
        weights[two, 1] = 1.0 - weights[two, 0]
    one = length == 1
    weights[one, 0] = 1.0
    omega = np.einsum("nk,nkj->nj", weights, w[idx])
    omega[~valid] = np.nan
    return omega, valid
