"""Unusable stretches (seed 8.4): after a ground update revealed the attitude well beyond the
10' margin, the control software fired minimum-length firings "in every observational frame
(in alternating directions) until the satellite had returned to within the 10 arcmin margin";
"such data stretches, which could last for several minutes, could not be used"."""
from __future__ import annotations

import numpy as np

from ...mission.constants import FRAME_TICKS
from .inputs import N_THRUSTERS, THRUSTER_AXIS, THRUSTER_SIGN


def out_of_margin_stretches(obt_ticks, thruster, on_time_units, *, max_units: int = 8,
                            min_run: int = 8, pad_ticks: int = FRAME_TICKS) -> np.ndarray:
    """[start, end) OBT ticks (K, 2) of the stretches where one axis fired short firings in
    consecutive frames in alternating directions for at least ``min_run`` frames (seed 8.4's
    out-of-margin recovery); overlapping stretches of several axes merged.

    Parameters
    ----------
    obt_ticks, thruster, on_time_units : (M,)
        Firing records (unknown thrusters ignored).
    max_units : int
        Longest on-time counted as a minimum-length firing (the recovery doubles the one
        towards nominal while the return is slow: twice the minimum of 4 units).
    min_run : int
        Fewest consecutive frames of a stretch (the normal law never fires one axis both
        ways in successive frames; 8 frames = 17 s, the seed's stretches last minutes).
    pad_ticks : int
        Added after the last frame of a stretch (the rates settle from the last firing on).
    """
    ticks = np.asarray(obt_ticks, dtype=np.int64)
    thr = np.asarray(thruster, dtype=np.int64)
    units = np.asarray(on_time_units, dtype=np.int64)
    found = []
    ok = (thr >= 0) & (thr < N_THRUSTERS) & (units > 0) & (units <= max_units)
    for axis in range(3):
        sel = np.flatnonzero(ok & (THRUSTER_AXIS[np.clip(thr, 0, N_THRUSTERS - 1)] == axis))
        if len(sel) < min_run:
            continue
        sel = sel[np.argsort(ticks[sel], kind="stable")]
        t, s = ticks[sel], THRUSTER_SIGN[thr[sel]]
        link = (np.diff(t) == FRAME_TICKS) & (s[1:] != s[:-1])
        # runs of links: starts where a link follows a non-link
        edges = np.diff(np.concatenate([[0], link.astype(np.int8), [0]]))
        run_start, run_end = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        long = (run_end - run_start + 1) >= min_run      # firings in a run = links + 1
        for a, b in zip(run_start[long], run_end[long]):
            found.append((t[a], t[b] + FRAME_TICKS + pad_ticks))
    if not found:
        return np.zeros((0, 2), dtype=np.int64)
    iv = np.array(sorted(found), dtype=np.int64)
    merged = [list(iv[0])]
    for lo, hi in iv[1:]:
        if lo <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    return np.array(merged, dtype=np.int64)
