"""Orbit events from the ephemeris (numpy/scipy/pyerfa only): apogee and perigee passages
with the apogee-to-apogee orbit numbers, eclipses by the Earth, and the exposure factor of
eq. 8.1 per orbit (seed section 8.1).

Every edge is the root of a smooth function of time on the cubic Hermite interpolant of the
position through two ephemeris samples (positions and velocities), never the nearest sample:
apsides where r·v changes sign; eclipse entry/exit where half of the solar disc is hidden
(the eclipse of eq. 8.1's T_ecl), with the penumbra's and the umbra's edges beside it. The
Sun comes from pyerfa (``mission.geometry.sun_geocentric_m``), the shadow geometry from
``mission.eclipse`` (conical umbra and penumbra of a spherical Earth).
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import brentq

from ..blocks import EphemerisBlock, OrbitEvent, TimeCorrectionBlock, stamp_ns
from ..mission.constants import MU_EARTH_M3_S2, OBT_TICK_HZ
from ..mission.eclipse import shadow_margins_rad, sunlit_fraction
from ..mission.geometry import sun_geocentric_m
from ..mission.orbit import exposure_factor, mission_orbit_number
from ..mission.timescales import tt_s_from_utc_s
from .base import Emitted, Limit, Stage, option, robust_sigma
from .time_tagging import FLAG_DELAY_UNCALIBRATED, FLAG_REJECTED_OUTLIER, TAGGED_TOPIC

#: Earth's equatorial radius (WGS-84), m: altitudes are given above it.
EARTH_EQUATORIAL_RADIUS_M = 6_378_137.0

APOGEE = "apogee"
PERIGEE = "perigee"
ECLIPSE_ENTRY = "eclipse_entry"
ECLIPSE_EXIT = "eclipse_exit"


def apsis_passages(t_s: np.ndarray, r_m: np.ndarray, v_m_s: np.ndarray
                   ) -> list[tuple[str, float, float]]:
    """Apogee and perigee passages within a series of satellite states (section 8.1).

    Parameters
    ----------
    t_s : (n,) array
        Sample epochs, s (strictly increasing).
    r_m, v_m_s : (n, 3) arrays
        Geocentric positions, m, and velocities, m/s.

    Returns
    -------
    list of (kind, t_s, radius_m)
        One entry per sign change of r·v between consecutive samples: ``apogee`` where it
        goes from positive to negative, ``perigee`` the other way; the epoch is the root of
        r·v on the cubic Hermite interpolant of the position over that interval.
    """
    radial = np.einsum("ij,ij->i", r_m, v_m_s)
    k = np.flatnonzero(np.sign(radial[:-1]) * np.sign(radial[1:]) < 0)
    out = []
    for i in k:
        spline = CubicHermiteSpline(t_s[i:i + 2], r_m[i:i + 2], v_m_s[i:i + 2])
        d_spline = spline.derivative()

        def rdot(t: float, spline=spline, d_spline=d_spline) -> float:
            return float(np.dot(spline(t), d_spline(t)))

        t_root = brentq(rdot, t_s[i], t_s[i + 1], xtol=1e-6)
        kind = APOGEE if radial[i] > 0 else PERIGEE
        out.append((kind, float(t_root), float(np.linalg.norm(spline(t_root)))))
    return out


def eclipse_edges(t_s: np.ndarray, r_m: np.ndarray, v_m_s: np.ndarray
                  ) -> dict[str, list[tuple[float, bool, float]]]:
    """Edges of the Earth's shadow within a series of satellite states (section 8.1, Fig. 8.3).

    Parameters
    ----------
    t_s : (n,) array
        Sample epochs, UTC POSIX s (strictly increasing).
    r_m, v_m_s : (n, 3) arrays
        Geocentric positions, m, and velocities, m/s, J2000 axes.

    Returns
    -------
    dict
        For ``half`` (half of the solar disc hidden: the eclipse), ``penumbra`` and ``umbra``,
        a list of (UTC s, leaving, radius m) triples: leaving = True where the satellite
        comes out.
    """
    sun_m, _ = sun_geocentric_m(t_s)
    penumbra, umbra = shadow_margins_rad(r_m, sun_m)
    half = sunlit_fraction(r_m, sun_m) - 0.5
    out: dict[str, list[tuple[float, bool, float]]] = {"half": [], "penumbra": [], "umbra": []}
    for name, values in (("half", half), ("penumbra", penumbra), ("umbra", umbra)):
        k = np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)
        for i in k:
            spline = CubicHermiteSpline(t_s[i:i + 2], r_m[i:i + 2], v_m_s[i:i + 2])

            def f(t: float, spline=spline, name=name) -> float:
                pos = spline(t)[None, :]
                sun, _ = sun_geocentric_m(np.array([t]))
                if name == "half":
                    return float(sunlit_fraction(pos, sun)[0] - 0.5)
                p, u = shadow_margins_rad(pos, sun)
                return float((p if name == "penumbra" else u)[0])

            root = float(brentq(f, t_s[i], t_s[i + 1], xtol=1e-4))
            out[name].append((root, bool(values[i] < 0), float(np.linalg.norm(spline(root)))))
    return out


# -- the OBT of an event, from the corrected times of the formats around it ---------------

#: OrbitEvent.obt_quality bits (msg_defs/msg/OrbitEvent.msg).
OBT_NO_TIME = 1        # no corrected time within reach of the event: obt_ticks is 0
OBT_UNCALIBRATED = 2   # a format used had a station delay no hand-over had calibrated yet
OBT_IN_GAP = 4         # the event fell in a gap of the tags: interpolated across it
OBT_EXTRAPOLATED = 8   # from the tags on one side only (none on the other, a counter reset
#                        between them, or the other side's delay not calibrated)

#: Fewest formats a side needs for its line (fewer: that side counts as absent).
MIN_SIDE_FORMATS = 4


@dataclasses.dataclass(frozen=True)
class LocalLine:
    """A least-squares line y = value + slope (t - at) through one side's formats."""

    at_s: float          # where ``value`` holds (the side's format nearest the event), TT s
    value_s: float
    t_mean_s: float      # mean of the times fitted, TT s
    sxx_s2: float        # sum of squared time deviations from it, s^2
    sigma_s: float       # scatter of one format about the line, s
    n: int
    slope: float

    def at(self, t_s: float) -> tuple[float, float]:
        """Value and formal error of the line at ``t_s`` (ordinary least squares)."""
        d = t_s - self.t_mean_s
        var = self.sigma_s**2 * (1.0 / self.n + d * d / self.sxx_s2)
        return self.value_s + self.slope * (t_s - self.at_s), float(np.sqrt(var))


def local_line(t_s: np.ndarray, y_s: np.ndarray, at_s: float, clip: float = 5.0
               ) -> LocalLine | None:
    """Least-squares line through (t, y), refitted once without the points beyond ``clip``
    robust sigmas (a whole second the time tagging missed, a format it did not flag); its
    scatter from the residuals with n - 2 degrees of freedom. None below
    ``MIN_SIDE_FORMATS`` points.

    Parameters
    ----------
    t_s, y_s : (n,) arrays
        Times (TT s) and values (OBT - TT, s).
    at_s : float
        The time the line's value is referred to.
    """
    keep = np.ones(t_s.size, bool)
    for _ in range(2):
        if keep.sum() < MIN_SIDE_FORMATS:
            return None
        t, y = t_s[keep] - at_s, y_s[keep]
        slope, value = np.polyfit(t, y, 1)
        r = y_s - (value + slope * (t_s - at_s))
        limit = clip * max(robust_sigma(r[keep]), 1e-9)
        if np.all(np.abs(r[keep]) <= limit):
            break
        keep &= np.abs(r) <= limit
    t = t_s[keep]
    n = int(keep.sum())
    if n < MIN_SIDE_FORMATS:
        return None
    resid = y_s[keep] - (value + slope * (t - at_s))
    sxx = float(np.sum((t - t.mean()) ** 2))
    if sxx <= 0.0:
        return None
    return LocalLine(at_s=float(at_s), value_s=float(value), t_mean_s=float(t.mean()),
                     sxx_s2=sxx, sigma_s=float(np.sqrt(np.sum(resid**2) / (n - 2))), n=n,
                     slope=float(slope))


def offset_at(t_s: float, tt_s: np.ndarray, offset_s: np.ndarray, segment: np.ndarray,
              delay_sigma_s: np.ndarray, window_s: float, max_gap_s: float,
              curvature_per_s: float) -> tuple[float, float, int, np.ndarray]:
    """OBT - TT at one instant from the offsets of the formats around it, with its formal
    error and how it was found (``OBT_IN_GAP``, ``OBT_EXTRAPOLATED``, ``OBT_NO_TIME``).

    The offset varies slowly (its rate is the clock's drift, ~1e-6, changing by up to 1e-6
    within an hour), so a line over a few minutes of formats holds it to the tags' noise
    over the square root of their number. The candidates, of which the one with the
    smallest error is taken:

    * formats on both sides with no gap wider than ``max_gap_s`` around ``t_s``: one line
      through those within ``window_s`` of it, evaluated there;
    * in a gap: a line through each side's ``window_s`` of formats nearest ``t_s``, each
      evaluated at its side's nearest format, and a straight line between the two; the bend
      of the offset across the gap adds ``curvature_per_s * d1 * d2 / 2`` (d1, d2: the
      distances to the two sides) to the error (``OBT_IN_GAP``);
    * one side's line extended to ``t_s``, ``curvature_per_s * d**2 / 2`` added
      (``OBT_EXTRAPOLATED``): the only one where the other side has no formats or lies
      beyond an OBT counter reset (``segment`` differs), and the better one where the other
      side's station delay is uncertain (not calibrated yet) and this side's is not.

    A line's station delay error (``delay_sigma_s`` of its formats, averaged: one error for a
    station's stretch, not reduced by the number of formats) is added to each candidate.

    Parameters
    ----------
    t_s : float
        The instant, TT s.
    tt_s, offset_s, segment, delay_sigma_s : (n,) arrays
        Per format, sorted by time: emission TT (s), OBT - TT (s), the OBT count it belongs to
        (an integer that changes at each counter reset), the error of its station delay (s).
    window_s, max_gap_s, curvature_per_s : float
        Span of each line, s; widest spacing of formats still taken as no gap, s; the stated
        bend of OBT - TT, 1/s.

    Returns
    -------
    (offset_s, sigma_s, bits, used)
        ``used``: the mask of the formats the chosen lines went through. With no side of
        ``MIN_SIDE_FORMATS`` formats: (0, inf, OBT_NO_TIME, none used).
    """
    i = int(np.searchsorted(tt_s, t_s, side="right"))   # tt_s[i - 1] <= t_s < tt_s[i]
    n = tt_s.size
    index = np.arange(n)
    # (sigma, offset, bits, formats used)
    candidates: list[tuple[float, float, int, np.ndarray]] = []
    if 0 < i < n and segment[i - 1] == segment[i] and tt_s[i] - tt_s[i - 1] <= max_gap_s:
        sel = (np.abs(tt_s - t_s) <= window_s) & (segment == segment[i])
        line = local_line(tt_s[sel], offset_s[sel], t_s)
        if line is not None:
            value, sigma = line.at(t_s)
            candidates.append((float(np.hypot(sigma, delay_sigma_s[sel].mean())), value, 0,
                               sel))
    # (distance to t_s, line, its delay error, formats): the side before, then the side after
    sides: list[tuple[float, LocalLine, float, np.ndarray]] = []
    for k, side in ((i - 1, index < i), (i, index >= i)):
        if not 0 <= k < n:
            continue
        nearest = float(tt_s[k])
        sel = side & (np.abs(tt_s - nearest) <= window_s) & (segment == segment[k])
        line = local_line(tt_s[sel], offset_s[sel], nearest)
        if line is not None:
            sides.append((abs(t_s - nearest), line, float(delay_sigma_s[sel].mean()), sel))
    for d, line, delay, sel in sides:
        value, sigma = line.at(t_s)
        bend = 0.5 * curvature_per_s * d * d
        candidates.append((float(np.sqrt(sigma**2 + bend**2 + delay**2)), value,
                           OBT_EXTRAPOLATED, sel))
    if len(sides) == 2 and segment[i - 1] == segment[i] and not (candidates and
                                                                 candidates[0][2] == 0):
        (d1, before, delay1, sel1), (d2, after, delay2, sel2) = sides
        y1, s1 = before.at(before.at_s)
        y2, s2 = after.at(after.at_s)
        w = d1 / (d1 + d2) if d1 + d2 > 0 else 0.5
        bend = 0.5 * curvature_per_s * d1 * d2
        sigma = float(np.sqrt(((1 - w) * s1)**2 + (w * s2)**2 + bend**2
                              + ((1 - w) * delay1)**2 + (w * delay2)**2))
        candidates.append((sigma, (1 - w) * y1 + w * y2, OBT_IN_GAP, sel1 | sel2))
    if not candidates:
        return 0.0, float("inf"), OBT_NO_TIME, np.zeros(n, bool)
    sigma, value, bits, used = min(candidates, key=lambda c: c[0])
    return value, sigma, bits, used


@dataclasses.dataclass(frozen=True)
class _Corrected:
    """One corrected block as received: its place in the stream and the formats kept."""

    seq: int
    watermark_utc_s: float     # the stream's latest emission UTC once this block was in
    first_utc_s: float
    last_utc_s: float
    format_counter: np.ndarray
    utc_s: np.ndarray
    tt_s: np.ndarray
    obt_ticks: np.ndarray
    uncalibrated: np.ndarray
    delay_sigma_s: np.ndarray


class EventTimer:
    """The OBT of orbit events from the time tagging's corrected times (see
    :func:`offset_at`), independent of how the two inputs interleave.

    An event at UTC t is timed from the corrected stream as it stood at the first block
    after which the stream had passed the formats it needs: ``window_s`` past the first
    format at or after t (t + ``reach_s`` if there is none within reach). For each format
    the latest revision received up to that block is used, so a later revision does not
    move an event already timed, and an event found late (the ephemeris behind the
    corrected stream) is timed exactly as one found early. Outlier formats (flag bit 1) are
    left out; one with an uncalibrated delay (flag bit 2) counts with a delay error of
    ``uncalibrated_delay_sigma_s`` (so a calibrated side is preferred where there is one)
    and, if used, makes the event ``OBT_UNCALIBRATED``. Memory: the blocks within reach of an
    event still to come.
    """

    def __init__(self, window_s: float, reach_s: float, max_gap_s: float,
                 curvature_per_s: float, uncalibrated_delay_sigma_s: float):
        self.window_s = float(window_s)
        self.reach_s = float(reach_s)
        self.max_gap_s = float(max_gap_s)
        self.curvature_per_s = float(curvature_per_s)
        self.uncalibrated_delay_sigma_s = float(uncalibrated_delay_sigma_s)
        self.blocks: list[_Corrected] = []
        self.watermark_utc_s = -np.inf
        self.ended = False
        self.pending: list[OrbitEvent] = []
        self._seq = 0

    def add(self, block: TimeCorrectionBlock) -> None:
        """Take one corrected block (in the order the stream delivers them)."""
        keep = ((block.flags & FLAG_REJECTED_OUTLIER) == 0) & np.isfinite(block.utc_emit_s) \
            & np.isfinite(block.tt_s)
        self._seq += 1
        if not keep.any():
            return
        b = block.select(keep)
        self.watermark_utc_s = max(self.watermark_utc_s, float(b.utc_emit_s.max()))
        self.blocks.append(_Corrected(
            seq=self._seq, watermark_utc_s=self.watermark_utc_s,
            first_utc_s=float(b.utc_emit_s.min()), last_utc_s=float(b.utc_emit_s.max()),
            format_counter=b.format_counter.astype(np.int64), utc_s=b.utc_emit_s,
            tt_s=b.tt_s, obt_ticks=b.obt_ticks.astype(np.int64),
            uncalibrated=(b.flags & FLAG_DELAY_UNCALIBRATED) != 0,
            delay_sigma_s=b.delay_sigma_s))

    def _timed_at(self, utc_s: float) -> int | None:
        """The stream position (seq) at which an event at ``utc_s`` is timed, None while
        the stream has not got there (and has not ended)."""
        if self.watermark_utc_s < utc_s + self.window_s:   # not there yet, wherever it is
            return self._seq if self.ended else None
        first_after = np.inf
        for b in self.blocks:
            if b.last_utc_s >= utc_s:
                after = b.utc_s[b.utc_s >= utc_s]
                first_after = min(first_after, float(after.min()))
            need = utc_s + self.reach_s
            if first_after <= utc_s + self.reach_s:
                need = first_after + self.window_s
            if b.watermark_utc_s >= need:
                return b.seq
        return self._seq if self.ended else None

    def time(self, event: OrbitEvent, seq: int) -> OrbitEvent:
        """``event`` with its OBT from the stream up to position ``seq``."""
        lo = event.utc_s - self.reach_s - self.window_s
        hi = event.utc_s + self.reach_s + self.window_s
        parts = [b for b in self.blocks if b.seq <= seq and b.last_utc_s >= lo
                 and b.first_utc_s <= hi]
        if not parts:
            return dataclasses.replace(event, obt_ticks=0, obt_sigma_s=0.0,
                                       obt_quality=OBT_NO_TIME)
        cat = {name: np.concatenate([getattr(b, name) for b in parts])
               for name in ("format_counter", "utc_s", "tt_s", "obt_ticks", "uncalibrated",
                            "delay_sigma_s")}
        order = np.concatenate([np.full(b.utc_s.size, b.seq) for b in parts])
        # the latest revision of each format: last in (format, seq) order
        k = np.lexsort((order, cat["format_counter"]))
        fc = cat["format_counter"][k]
        last = np.concatenate([fc[1:] != fc[:-1], [True]])
        k = k[last]
        sel = k[(cat["utc_s"][k] >= lo) & (cat["utc_s"][k] <= hi)]
        sel = sel[np.argsort(cat["tt_s"][sel], kind="stable")]
        tt, obt = cat["tt_s"][sel], cat["obt_ticks"][sel]
        segment = np.concatenate([[0], np.cumsum(np.diff(obt) < 0)])   # OBT counter resets
        t_event = float(tt_s_from_utc_s(event.utc_s))
        uncalibrated = cat["uncalibrated"][sel]
        delay_sigma = np.where(uncalibrated, self.uncalibrated_delay_sigma_s,
                               cat["delay_sigma_s"][sel])
        # OBT - TT: continuous across a leap second, which UTC - OBT is not
        offset, sigma, bits, used = offset_at(t_event, tt, obt / OBT_TICK_HZ - tt, segment,
                                              delay_sigma, self.window_s, self.max_gap_s,
                                              self.curvature_per_s)
        if bits & OBT_NO_TIME:
            return dataclasses.replace(event, obt_ticks=0, obt_sigma_s=0.0, obt_quality=bits)
        if uncalibrated[used].any():
            bits |= OBT_UNCALIBRATED
        ticks = int(round((t_event + offset) * OBT_TICK_HZ))
        return dataclasses.replace(event, obt_ticks=max(ticks, 0), obt_sigma_s=sigma,
                                   obt_quality=bits)

    def ready(self, earliest_future_utc_s: float) -> list[OrbitEvent]:
        """The held events that can be timed now, in time order, timed; then the blocks no
        event to come (none before ``earliest_future_utc_s``) can need are dropped."""
        out: list[OrbitEvent] = []
        while self.pending:
            seq = self._timed_at(self.pending[0].utc_s)
            if seq is None:
                break
            out.append(self.time(self.pending.pop(0), seq))
        lower = min([earliest_future_utc_s] + [e.utc_s for e in self.pending])
        horizon = lower - self.reach_s - self.window_s
        self.blocks = [b for b in self.blocks if b.last_utc_s >= horizon]
        return out


def next_apogee_utc_s(t_s: float, r_m: np.ndarray, v_m_s: np.ndarray) -> float:
    """UTC of the first apogee after ``t_s`` on the osculating Kepler orbit of the state
    (r, v) there (two-body, the Earth's GM): t + ((pi - M) mod 2 pi) / n. Good to a few
    seconds on the ephemeris; used only to number orbits when a stream holds no apogee. NaN
    for a state that is not on an ellipse (bad input)."""
    r = np.asarray(r_m, float)
    v = np.asarray(v_m_s, float)
    rn = float(np.linalg.norm(r))
    a = 1.0 / (2.0 / rn - float(v @ v) / MU_EARTH_M3_S2)
    if not np.isfinite(a) or a <= 0:
        return float("nan")
    e_vec = np.cross(v, np.cross(r, v)) / MU_EARTH_M3_S2 - r / rn
    e = float(np.linalg.norm(e_vec))
    if not 0 < e < 1:
        return float("nan")
    cos_nu = float(np.clip(e_vec @ r / (e * rn), -1.0, 1.0))
    nu = np.arccos(cos_nu) if float(r @ v) >= 0 else 2 * np.pi - np.arccos(cos_nu)
    ecc = 2 * np.arctan(np.sqrt((1 - e) / (1 + e)) * np.tan(nu / 2))
    mean = ecc - e * np.sin(ecc)
    n = np.sqrt(MU_EARTH_M3_S2 / a**3)
    return float(t_s + np.mod(np.pi - mean, 2 * np.pi) / n)


def _mission_orbit_before(apogee_utc_s: float) -> int:
    """The mission's number of the orbit that ends at this apogee (0 where that is not a
    mission orbit: before launch, or an apogee time that is not finite)."""
    if not np.isfinite(apogee_utc_s):
        return 0
    return max(int(mission_orbit_number(apogee_utc_s)) - 1, 0)


class OrbitAccumulator:
    """Streams ephemeris blocks into orbit events (apsides, eclipses, eq. 8.1 per orbit).

    The first apogee seen gets ``first_orbit``, or with ``first_orbit=None`` (the node's
    default) the mission's number of that apogee (apogees since launch,
    :func:`~hipcal_ros.mission.orbit.mission_orbit_number` of its UTC), so that a user's
    orbit N is the mission's orbit N; events before it belong to the number minus one (with
    None they wait for that apogee, or at the end of the stream for the number of the next
    apogee as the last state's Kepler orbit predicts it). One sample of state is kept between
    blocks and events wait only until their last field is known (an eclipse entry for its
    umbra entry, an exit for its penumbra exit), so memory is constant. Samples not after the
    last one taken are refused (returned count), so the result does not depend on arrival
    order.
    """

    def __init__(self, first_orbit: int | None = None):
        # None until the first apogee numbers it (first_orbit=None: the mission's numbering)
        self.orbit: int | None = None if first_orbit is None else int(first_orbit) - 1
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None
        self._orbit_start: float | None = None   # UTC s of the current orbit's apogee
        self.last_period_s: float | None = None   # length of the last orbit closed, s
        self._eclipse_in_orbit = 0.0              # s of eclipse so far in the current orbit
        self._shadow_since: float | None = None   # half-disc entry of the eclipse under way
        self._penumbra_entry = 0.0
        self._umbra_exit = 0.0
        self._held: list[OrbitEvent] = []         # events waiting for a later edge
        self._waiting: dict[int, str] = {}        # index in _held -> edge it waits for

    def add(self, block: EphemerisBlock) -> tuple[list[OrbitEvent], int]:
        """Events completed with this block (in time order), and how many of its samples
        were refused (not later than the last sample taken)."""
        t = block.utc_s
        r, v = block.position_m, block.velocity_m_s
        after = self._last[0] if self._last is not None else -np.inf
        # keep only samples later than every sample before them (and than what was taken)
        keep = t > np.maximum.accumulate(np.concatenate([[after], t]))[:-1]
        refused = int((~keep).sum())
        t, r, v = t[keep], r[keep], v[keep]
        if t.size == 0:
            return [], refused
        if self._last is not None:
            t = np.concatenate([[self._last[0]], t])
            r = np.vstack([self._last[1], r])
            v = np.vstack([self._last[2], v])
        self._last = (float(t[-1]), r[-1].copy(), v[-1].copy())
        if t.size < 2:
            return [], refused
        edges = eclipse_edges(t, r, v)
        # (time, edge, leaving, radius): an apsis is the edge "apogee"/"perigee"
        timeline = ([(te, kind, False, radius) for kind, te, radius in apsis_passages(t, r, v)]
                    + [(te, name, leaving, radius) for name, items in edges.items()
                       for te, leaving, radius in items])
        for te, what, leaving, radius in sorted(timeline, key=lambda e: e[0]):
            if what in (APOGEE, PERIGEE):
                self._apsis(what, te, radius)
            else:
                self._edge(what, leaving, te, radius - EARTH_EQUATORIAL_RADIUS_M)
        return self._release(), refused

    def earliest_pending_utc_s(self) -> float:
        """No event still to come from this accumulator is earlier than this, UTC s (-inf
        before the first sample): those held for a later edge, and those in samples to come
        (after the last one taken)."""
        if self._last is None:
            return -np.inf
        return min([self._last[0]] + [e.utc_s for e in self._held])

    def flush(self) -> list[OrbitEvent]:
        """End of stream: every event held, with what is known of it."""
        self._waiting.clear()
        if self.orbit is None and self._last is not None:
            # no apogee in the whole stream: the orbit in progress is the one before the
            # next apogee, which the last state's Kepler orbit places
            t, r, v = self._last
            self._number_held(_mission_orbit_before(next_apogee_utc_s(t, r, v)))
        return self._release()

    def _event(self, kind: str, te: float, **fields) -> OrbitEvent:
        # before the first apogee under the mission's numbering: 0 until _number_held
        return OrbitEvent(stamp_utc_ns=stamp_ns(te), orbit=0 if self.orbit is None else
                          self.orbit, kind=kind, utc_s=te, obt_ticks=0,
                          altitude_m=fields.pop("altitude_m", 0.0), **fields)

    def _number_held(self, orbit: int) -> None:
        """Give the events held before the first apogee their orbit (mission numbering)."""
        self._held = [dataclasses.replace(e, orbit=orbit) for e in self._held]
        self.orbit = orbit

    def _apsis(self, kind: str, te: float, radius_m: float) -> None:
        altitude = radius_m - EARTH_EQUATORIAL_RADIUS_M
        if kind == PERIGEE:
            self._held.append(self._event(PERIGEE, te, altitude_m=altitude))
            return
        fields: dict = {"altitude_m": altitude}
        if self._shadow_since is not None:   # an eclipse under way counts up to here
            self._eclipse_in_orbit += te - max(self._shadow_since, self._orbit_start or -np.inf)
        if self._orbit_start is not None:
            period = te - self._orbit_start
            self.last_period_s = period
            _, d_au = sun_geocentric_m(np.array([self._orbit_start + period / 2]))
            fields.update(period_s=period, eclipse_s=self._eclipse_in_orbit,
                          sun_distance_au=float(d_au[0]),
                          exposure_factor=float(exposure_factor(period, self._eclipse_in_orbit,
                                                                float(d_au[0]))))
        orbit = self.orbit
        if orbit is None:   # the first apogee under the mission's numbering: from its UTC
            orbit = _mission_orbit_before(te)
            self._number_held(orbit)
        self.orbit = orbit + 1
        self._orbit_start = te
        self._eclipse_in_orbit = 0.0
        self._held.append(self._event(APOGEE, te, **fields))

    def _edge(self, name: str, leaving: bool, te: float, altitude_m: float) -> None:
        if name == "penumbra" and not leaving:
            self._penumbra_entry = te
        elif name == "umbra" and leaving:
            self._umbra_exit = te
        elif name == "half" and not leaving:
            self._shadow_since = te
            self._waiting[len(self._held)] = "umbra_entry"
            self._held.append(self._event(ECLIPSE_ENTRY, te, altitude_m=altitude_m,
                                          penumbra_utc_s=self._penumbra_entry))
            self._penumbra_entry = 0.0
        elif name == "half" and leaving:
            start = self._shadow_since
            duration = te - start if start is not None else 0.0
            if start is not None:
                self._eclipse_in_orbit += te - max(start, self._orbit_start or -np.inf)
            self._shadow_since = None
            self._waiting = {k: w for k, w in self._waiting.items() if w != "umbra_entry"}
            self._waiting[len(self._held)] = "penumbra_exit"
            self._held.append(self._event(ECLIPSE_EXIT, te, altitude_m=altitude_m,
                                          eclipse_duration_s=duration,
                                          umbra_utc_s=self._umbra_exit))
            self._umbra_exit = 0.0
        elif name == "umbra" and not leaving:
            for k, w in list(self._waiting.items()):
                if w == "umbra_entry":
                    self._held[k] = dataclasses.replace(self._held[k], umbra_utc_s=te)
                    del self._waiting[k]
        elif name == "penumbra" and leaving:
            for k, w in list(self._waiting.items()):
                if w == "penumbra_exit":
                    self._held[k] = dataclasses.replace(self._held[k], penumbra_utc_s=te)
                    del self._waiting[k]

    def _release(self) -> list[OrbitEvent]:
        """Events before the first one still waiting, in time order (none while their orbit
        number waits for the first apogee)."""
        if self.orbit is None:
            return []
        first_waiting = min(self._waiting) if self._waiting else len(self._held)
        out, self._held = self._held[:first_waiting], self._held[first_waiting:]
        self._waiting = {k - first_waiting: w for k, w in self._waiting.items()}
        return out


EPHEMERIS_TOPIC = "/hipparcos/orbit/ephemeris"
EVENTS_TOPIC = "/hipcal/orbit/events"


@dataclasses.dataclass(frozen=True)
class OrbitConfig:
    first_orbit: int = option(0, "Orbit number of the first apogee seen (events before it "
                              "get this number minus one); 0: the mission's number of that "
                              "apogee, apogees since launch 1989-08-08 from its UTC "
                              "(mission.orbit.mission_orbit_number), so that orbit N is the "
                              "mission's orbit N", min_value=0, max_value=2**32 - 1)
    obt_window_s: float = option(300.0, "OBT of an event: span of the line through the "
                                 "corrected times on each side of it, s", min_value=30.0,
                                 max_value=7200.0)
    obt_max_gap_s: float = option(60.0, "OBT of an event: the widest spacing of formats "
                                  "around it still taken as no gap (a hand-over's), s",
                                  min_value=11.0)
    obt_reach_s: float = option(43200.0, "OBT of an event: how far from it formats are "
                                "looked for (an event waits at most this long in data time "
                                "for the corrected times after it), s", min_value=600.0)
    obt_curvature_per_s: float = option(3e-10, "OBT of an event in a gap or beyond the "
                                        "tags: the stated bend of OBT - TT (its rate changes "
                                        "by up to ~1e-6 in an hour), 1/s", min_value=0.0)
    uncalibrated_delay_sigma_s: float = option(0.03, "OBT of an event: the error assumed for "
                                               "a station delay no hand-over has calibrated "
                                               "yet (Goldstone's configurations differ by "
                                               "tens of ms), s", min_value=0.0)
    diag_min_period_s: float = option(36000.0, "/diagnostics WARN when an orbit (apogee to "
                                      "apogee) is shorter than this, s", min_value=0.0)
    diag_max_period_s: float = option(40000.0, "/diagnostics WARN when an orbit (apogee to "
                                      "apogee) is longer than this, s (a missed apogee "
                                      "doubles it)", min_value=0.0)


class OrbitStage(Stage):
    """Orbit events from the ephemeris (see the module docstring), each held until the
    corrected times have passed it (:class:`EventTimer`) and published with its OBT."""

    name = "orbit"
    inputs = (EPHEMERIS_TOPIC, TAGGED_TOPIC)
    outputs = (EVENTS_TOPIC,)
    Config = OrbitConfig
    limits = (Limit("period_s", "orbital period", below="diag_min_period_s",
                    above="diag_max_period_s", unit="s"),)

    def __init__(self, config: OrbitConfig, report=None):
        super().__init__(config, report)
        self.events = OrbitAccumulator(first_orbit=config.first_orbit or None)
        self.timer = EventTimer(config.obt_window_s, config.obt_reach_s, config.obt_max_gap_s,
                                config.obt_curvature_per_s, config.uncalibrated_delay_sigma_s)

    def on_block(self, topic: str, block) -> list[Emitted]:
        if topic == TAGGED_TOPIC:
            self.timer.add(block)
        else:
            events, refused = self.events.add(block)
            if refused:
                self.reject("ephemeris_not_increasing", f"{refused} sample(s) not after the "
                            "last one taken (out of order or repeated)", refused)
            self.timer.pending += events
        return [(EVENTS_TOPIC, e) for e in self.timer.ready(self.events.earliest_pending_utc_s())]

    def on_end(self) -> list[Emitted]:
        self.timer.pending += self.events.flush()
        self.timer.ended = True
        return [(EVENTS_TOPIC, e) for e in self.timer.ready(np.inf)]

    def status(self) -> dict:
        out: dict = {"events_held": len(self.timer.pending)}
        if self.events.orbit is not None:
            out["orbit"] = self.events.orbit
        if self.events.last_period_s is not None:
            out["period_s"] = self.events.last_period_s
        return out
