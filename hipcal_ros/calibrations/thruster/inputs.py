"""Firing records as the calibration takes them: checked per firing (flag bits, never an
exception), grouped per frame into events (the rates show one change per frame, the sum of
that frame's firings), and the de-storage spins as artificial events (seed 8.3/8.4)."""
from __future__ import annotations

import dataclasses

import numpy as np

from ...mission.constants import FRAME_TICKS, THRUSTER_UNIT_TICKS

N_THRUSTERS = 6
#: Axis (0 x, 1 y, 2 z) and sign of the velocity change of thrusters 0 +x, 1 -x, 2 +y, 3 -y,
#: 4 +z, 5 -z (CONTRACT.md ThrusterBlock).
THRUSTER_AXIS = np.array([0, 0, 1, 1, 2, 2])
THRUSTER_SIGN = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
THRUSTER_NAMES = ("+x", "-x", "+y", "-y", "+z", "-z")

# per-firing flag bits (uint16); the FiringBlock's own bits are made from them by the stage
FLAG_UNKNOWN_THRUSTER = 1 << 0    # thruster index beyond 5
FLAG_ON_TIME_RANGE = 1 << 1       # on-time beyond max_units
FLAG_NOT_FRAME_START = 1 << 2     # not at a frame start (seed: firings start at a frame start)
FLAG_AXIS_TWICE = 1 << 3          # two firings on one axis in one frame: their shares unknown
FLAG_IN_DESTORAGE = 1 << 4        # inside a de-storage spin (rates too fast to model, seed 8.3)
FLAG_NO_ATTITUDE = 1 << 5         # too few rates on a side (attitude gap, firings in adjacent frames)
FLAG_UNUSABLE = 1 << 6            # inside an out-of-margin stretch (seed 8.4)
FLAG_ARTIFICIAL = 1 << 7          # an artificial firing at a de-storage (not a thruster)

#: flags that keep a firing out of the fit (FLAG_ARTIFICIAL: a free change, fitted by itself)
FLAGS_NOT_FITTED = (FLAG_UNKNOWN_THRUSTER | FLAG_ON_TIME_RANGE | FLAG_NOT_FRAME_START
                    | FLAG_AXIS_TWICE | FLAG_IN_DESTORAGE | FLAG_NO_ATTITUDE | FLAG_UNUSABLE
                    | FLAG_ARTIFICIAL)

FLAG_REASONS = {FLAG_UNKNOWN_THRUSTER: "unknown_thruster", FLAG_ON_TIME_RANGE: "on_time_out_of_range",
                FLAG_NOT_FRAME_START: "not_at_frame_start", FLAG_AXIS_TWICE: "two_firings_one_axis_one_frame",
                FLAG_IN_DESTORAGE: "firing_in_destorage_spin", FLAG_NO_ATTITUDE: "no_rates_around_firing",
                FLAG_UNUSABLE: "in_unusable_stretch"}


def in_intervals(ticks, intervals) -> np.ndarray:
    """True where ``ticks`` lies in any half-open interval [start, end) of ``intervals``
    ((K, 2), overlapping allowed): the starts at or before minus the ends at or before."""
    t = np.asarray(ticks, dtype=np.int64)
    iv = np.asarray(intervals, dtype=np.int64).reshape(-1, 2)
    starts, ends = np.sort(iv[:, 0]), np.sort(iv[:, 1])
    return (np.searchsorted(starts, t, side="right") - np.searchsorted(ends, t, side="right")) > 0


def check_firings(obt_ticks, thruster, on_time_units, *, frame_phase_ticks: int = 0,
                  max_units: int = 200, destorage_spins=np.zeros((0, 2))) -> np.ndarray:
    """Flag bits (uint16, one per firing record) of the checks that need no rates.

    Parameters
    ----------
    obt_ticks, thruster, on_time_units : (M,) arrays
        The ThrusterBlock fields.
    frame_phase_ticks : int
        OBT of any frame start modulo FRAME_TICKS (the rates' frame middles less half a frame).
    max_units : int
        Longest on-time accepted, units of 1/75 s (seed: 42, longer near perigee).
    destorage_spins : (K, 2) int
        [start, end) OBT ticks of the de-storage spin-ups and spin-downs.
    """
    ticks = np.asarray(obt_ticks, dtype=np.int64)
    thr = np.asarray(thruster, dtype=np.int64)
    units = np.asarray(on_time_units, dtype=np.int64)
    flags = np.zeros(ticks.shape, dtype=np.uint16)
    flags[(thr < 0) | (thr >= N_THRUSTERS)] |= FLAG_UNKNOWN_THRUSTER
    flags[(units < 0) | (units > max_units)] |= FLAG_ON_TIME_RANGE
    flags[(ticks - frame_phase_ticks) % FRAME_TICKS != 0] |= FLAG_NOT_FRAME_START
    flags[in_intervals(ticks, destorage_spins)] |= FLAG_IN_DESTORAGE
    known = flags & FLAG_UNKNOWN_THRUSTER == 0
    if known.any():   # two records of one axis in one frame (same or opposite thrusters)
        k = np.flatnonzero(known)
        key = ticks[k] * 3 + THRUSTER_AXIS[thr[k]]
        _, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
        flags[k[counts[inverse] > 1]] |= FLAG_AXIS_TWICE
    return flags


@dataclasses.dataclass(frozen=True)
class FiringEvents:
    """The changes to be measured: one per frame with firings, plus the artificial ones.

    Attributes
    ----------
    start_ticks, end_ticks : (E,) int64
        [start, end) of the stretch the rates are not fitted over: the firing's frame, or a
        de-storage spin.
    eval_ticks : (E,) int64
        Where the fits before and after are differenced: the middle of the longest on-time of
        the frame (of the spin for an artificial event).
    units : (E, 6) int64
        On-time of each thruster in the event (0: not fired or fired with zero length).
    fired : (E, 6) bool
        A record of that thruster in the event (zero-length ones included).
    flags : (E,) uint16
        OR of the firing flags of the event (FLAG_ARTIFICIAL for de-storage steps).
    firing_event : (M,) int64
        Event of each firing record (-1: a record that cannot be placed, unknown thruster).
    """

    start_ticks: np.ndarray
    end_ticks: np.ndarray
    eval_ticks: np.ndarray
    units: np.ndarray
    fired: np.ndarray
    flags: np.ndarray
    firing_event: np.ndarray

    def __len__(self) -> int:
        return len(self.start_ticks)

    @property
    def artificial(self) -> np.ndarray:
        return (self.flags & FLAG_ARTIFICIAL) != 0


def group_events(obt_ticks, thruster, on_time_units, flags, destorage_spins=np.zeros((0, 2))
                 ) -> FiringEvents:
    """Group firing records per frame into events and append one artificial event per
    de-storage spin (seed 8.3: "at each of these points an artificial thruster firing was
    inserted"; the minute between the start and end of a spin is discarded, so the free
    changes at its two ends are measured as one, across the spin)."""
    ticks = np.asarray(obt_ticks, dtype=np.int64)
    thr = np.asarray(thruster, dtype=np.int64)
    units = np.asarray(on_time_units, dtype=np.int64)
    flags = np.asarray(flags, dtype=np.uint16)
    known = (thr >= 0) & (thr < N_THRUSTERS)
    frames, inverse = np.unique(ticks, return_inverse=True)
    e = len(frames)
    u = np.zeros((e, N_THRUSTERS), dtype=np.int64)
    fired = np.zeros((e, N_THRUSTERS), dtype=bool)
    ev_flags = np.zeros(e, dtype=np.uint16)
    np.bitwise_or.at(ev_flags, inverse, flags)
    ok = known & (flags & (FLAG_ON_TIME_RANGE | FLAG_AXIS_TWICE) == 0)
    u[inverse[ok], thr[ok]] = units[ok]
    fired[inverse[known], thr[known]] = True
    valid_units = np.where(known & (flags & FLAG_ON_TIME_RANGE == 0), units, 0)
    longest = _longest(inverse, valid_units, e)
    spins = np.asarray(destorage_spins, dtype=np.int64).reshape(-1, 2)
    n_art = len(spins)
    start = np.concatenate([frames, spins[:, 0]])
    end = np.concatenate([frames + FRAME_TICKS, spins[:, 1]])
    ev = np.concatenate([frames + longest * THRUSTER_UNIT_TICKS // 2,
                         (spins[:, 0] + spins[:, 1]) // 2])
    order = np.argsort(start, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    firing_event = rank[inverse]
    return FiringEvents(
        start_ticks=start[order], end_ticks=end[order], eval_ticks=ev[order],
        units=np.vstack([u, np.zeros((n_art, N_THRUSTERS), np.int64)])[order],
        fired=np.vstack([fired, np.zeros((n_art, N_THRUSTERS), bool)])[order],
        flags=np.concatenate([ev_flags, np.full(n_art, FLAG_ARTIFICIAL, np.uint16)])[order],
        firing_event=firing_event.astype(np.int64))


def _longest(inverse, units, e):
    out = np.zeros(e, dtype=np.int64)
    np.maximum.at(out, inverse, units)
    return out


def destorage_spins(spin_up_start, spin_up_end, spin_down_start, spin_down_end) -> np.ndarray:
    """(2K, 2) [start, end) OBT ticks of the spin-ups and spin-downs of K de-storages
    (GyroDestorage's four times): the stretches the rates are not fitted over."""
    ups = np.column_stack([spin_up_start, spin_up_end]).astype(np.int64)
    downs = np.column_stack([spin_down_start, spin_down_end]).astype(np.int64)
    spins = np.vstack([ups, downs])
    return spins[np.argsort(spins[:, 0], kind="stable")]
