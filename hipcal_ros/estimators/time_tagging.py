"""Ground-station time tagging (seed section 8.2, "Satellite to Ground-Station Delays" and
"Ground-Station Delay Time Checks"), numpy/pyerfa only.

For every telemetry format of ``/hipparcos/tm/time_tags``:

* the seven steps of "Satellite to Ground-Station Delays" (one function each below):
  sidereal time and equatorial station coordinates (steps 1-2), the satellite's position from
  the ephemeris by Hermite interpolation (step 3), the antenna-to-satellite vector, horizon
  check and light time, iterated with the antenna turning with the Earth during the light
  path (steps 4-6), and emission UTC = tag - reported delay - delay correction - lock-in -
  light time (step 7), in TT with the leap seconds of the period;
* the "Delay Time Checks": whole-second lock-in errors found against a running model of
  emission TT - OBT (TT, so that a leap second is no step), relative station delays from a
  low-order polynomial with one zero point per station around each hand-over, and
  re-calibration of a station's delay where it jumps (Goldstone), applied from the jump on;
  blocks already published with a correction a later hand-over revises are published again
  with ``revision`` + 1.

The blocks go out on ``/hipcal/time/tagged``; the clock stage (``estimators/clock.py``)
re-publishes them on ``/hipcal/time/corrected`` with the delays it bridges where no hand-over
ties a station (flag bit 2 here), so that the clock, which fits the tagged stream, never
consumes its own output.

The stage holds a time-tag block until the ephemeris stream's watermark covers its formats
(or the ephemeris ended), so results depend on the data alone, never on how the two topics
interleave. Memory is bounded: the ephemeris and the corrected blocks of the last
``revision_horizon_s`` are kept, nothing older.
"""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ..blocks import (
    FLAG_BELOW_HORIZON,
    FLAG_DELAY_UNCALIBRATED,
    FLAG_REJECTED_OUTLIER,
    EphemerisBlock,
    StationDelayCalibration,
    TimeCorrectionBlock,
    TimeTagBlock,
    stamp_ns,
)
from ..framework.windows import HoldQueue
from ..mission.constants import C_LIGHT_M_S, FORMAT_TICKS, OBT_TICK_HZ
from ..mission.geometry import celestial_to_terrestrial, elevation_rad, station_itrs_m
from ..mission.light_time import hermite_state
from ..mission.stations import STATIONS
from ..mission.timescales import tt_s_from_utc_s, utc_s_from_iso
from .base import Emitted, Limit, Stage, option, robust_sigma

TIME_TAGS_TOPIC = "/hipparcos/tm/time_tags"
EPHEMERIS_TOPIC = "/hipparcos/orbit/ephemeris"
TAGGED_TOPIC = "/hipcal/time/tagged"
DELAYS_TOPIC = "/hipcal/time/station_delays"


# -- the station table -------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class StationEntry:
    """One row of the params file's station table."""

    code: str
    itrs_m: np.ndarray
    valid_from_utc_s: float
    valid_to_utc_s: float


def default_station_table() -> list[str]:
    """The mission's station table (mission.stations) in the params file's row form
    ``CODE lat_deg lon_deg height_m valid_from valid_to`` (UTC dates)."""
    import datetime as dt

    def day(t: float) -> str:
        return dt.datetime.fromtimestamp(t, dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%S")
    return [f"{s.code} {s.lat_deg} {s.lon_deg} {s.height_m} {day(s.valid_from_utc_s)} "
            f"{day(s.valid_to_utc_s)}" for s in STATIONS.values()]


def parse_station_table(rows: list[str]) -> dict[str, StationEntry]:
    """Rows ``CODE lat_deg lon_deg height_m valid_from valid_to`` -> entries by code (WGS84
    geodetic, east longitude positive; validity as ISO UTC). Raises ValueError naming the row."""
    out = {}
    for row in rows:
        parts = row.split()
        if not parts:
            continue
        if len(parts) != 6:
            raise ValueError(f"station row {row!r}: expected 'CODE lat_deg lon_deg height_m "
                             "valid_from valid_to'")
        code, lat, lon, height, t0, t1 = parts
        out[code] = StationEntry(code, station_itrs_m(float(lat), float(lon), float(height)),
                                 utc_s_from_iso(t0), utc_s_from_iso(t1))
    return out


# -- section 8.2, "Satellite to Ground-Station Delays", steps 1-7 --------------------------

def station_equatorial_m(station_itrs: np.ndarray, utc_s: np.ndarray) -> np.ndarray:
    """Steps 1-2: sidereal time at the instants and, with it, the antenna's equatorial
    (J2000 axes) coordinates **a**.

    Parameters
    ----------
    station_itrs : (n, 3) array
        Earth-fixed antenna position of each instant's station, m.
    utc_s : (n,) array
        Instants, UTC POSIX s (UT1 taken as UTC: < 2 us of light time).

    Returns
    -------
    (n, 3) array
        Antenna positions, geocentric J2000 axes, m. The Earth's rotation angle is GMST
        (ERFA gmst06) plus the equation of the equinoxes, with precession-nutation, so that
        **a** is in the ephemeris' axes (the seed used the mean equinox of date for both).
    """
    c2t = celestial_to_terrestrial(np.asarray(utc_s, dtype=float))
    return np.einsum("nji,nj->ni", c2t, np.asarray(station_itrs, dtype=float))


def satellite_position_m(utc_s: np.ndarray, eph_utc_s: np.ndarray, eph_pos_m: np.ndarray,
                         eph_vel_m_s: np.ndarray, cells: dict | None = None) -> np.ndarray:
    """Step 3: geocentric equatorial satellite coordinates **g0** at the instants, by cubic
    Hermite interpolation of the ephemeris (positions and velocities; ~0.1 us of light time
    at perigee with 60 s samples, DESIGN.md).

    Parameters
    ----------
    utc_s : (n,) array
        Instants inside the ephemeris, UTC POSIX s.
    eph_utc_s, eph_pos_m, eph_vel_m_s : (m,), (m, 3), (m, 3) arrays
        Ephemeris samples (UTC s, m, m/s).
    cells : dict, optional
        Kept across calls on the same ephemeris (:func:`hermite_state`'s; the same bits).

    Returns
    -------
    (n, 3) array, m
    """
    return hermite_state(utc_s, eph_utc_s, eph_pos_m, eph_vel_m_s, velocity=False,
                         cells=cells)[0]


def light_time_s(utc_recv_s: np.ndarray, station_itrs: np.ndarray, eph_utc_s: np.ndarray,
                 eph_pos_m: np.ndarray, eph_vel_m_s: np.ndarray, iterations: int = 2
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Steps 4 and 6: the vector **e** = **g0** - **a** from the antenna to the satellite and
    the light time |**e**| / c, iterated: the satellite is taken at emission (reception minus
    light time; at perigee it moves ~10 km/s) and the antenna at reception, so the antenna's
    motion with the Earth during the light path (up to 0.13 s, ~60 m) is in. Each step gains a
    factor v_sat / c ~ 3e-5.

    Parameters
    ----------
    utc_recv_s : (n,) array
        Reception instants at the antenna (tag minus receiver delays and lock-in), UTC s.
    station_itrs : (n, 3) array
        Earth-fixed antenna of each format, m.
    eph_utc_s, eph_pos_m, eph_vel_m_s
        Ephemeris samples as for :func:`satellite_position_m`.
    iterations : int
        Fixed-point steps after the first: from 0.13 s the first leaves ~4 us, the next two
        1e-10 s and 4e-15 s (each step gains v_sat / c), so two are exact to double precision.

    Returns
    -------
    light_time_s : (n,) array, s
    sat_m : (n, 3) array
        Satellite at emission, J2000 axes, m.
    antenna_m : (n, 3) array
        Antenna at reception, J2000 axes, m.
    """
    t = np.asarray(utc_recv_s, dtype=float)
    antenna = station_equatorial_m(station_itrs, t)
    lt = np.zeros_like(t)
    cells: dict = {}    # each step moves the instants by microseconds: mostly the same cells
    for _ in range(iterations + 1):
        sat = satellite_position_m(t - lt, eph_utc_s, eph_pos_m, eph_vel_m_s, cells)
        lt = np.linalg.norm(sat - antenna, axis=-1) / C_LIGHT_M_S
    return lt, sat, antenna


def below_horizon(sat_m: np.ndarray, antenna_m: np.ndarray) -> np.ndarray:
    """Step 5: True where the satellite is below the antenna's (geocentric) horizon. A flag
    only: observations continued with the satellite just below the horizon (seed)."""
    return elevation_rad(sat_m, antenna_m) < 0.0


def emission_utc_s(gst_utc_s, reported_delay_s, delay_correction_s, lockin_seconds,
                   light_time) -> np.ndarray:
    """Step 7: UTC at which the format left the satellite: the ground-station tag minus the
    reported receiver delay, the delay correction found by the checks, the lock-in error and
    the light time (all s; arrays of one shape)."""
    return (np.asarray(gst_utc_s, float) - reported_delay_s - delay_correction_s
            - lockin_seconds - light_time)


def emission_tt_s(utc_emit: np.ndarray) -> np.ndarray:
    """Emission instants in TT, s since J2000.0, with the leap seconds of the period (the
    ERFA table; TT - OBT has no step at a leap second, UTC - OBT has)."""
    return tt_s_from_utc_s(utc_emit)


# -- section 8.2, "Ground-Station Delay Time Checks" ----------------------------------------

def lockin_seconds_from_model(offset_s: np.ndarray, predicted_s: np.ndarray,
                              tolerance_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Lock-in errors: the whole seconds by which emission TT - OBT departs from the running
    model of it ("Delay Time Checks": "detected from the examination of the evolution of the
    differences between ground-station and on-board time"). The clock drifts by milliseconds
    an hour, so a second stands out; station delay jumps (tens of ms) round to zero.

    Parameters
    ----------
    offset_s : (n,) array
        Emission TT - OBT of the formats computed without lock-in, s.
    predicted_s : (n,) array
        The model's value at the formats, s.
    tolerance_s : float
        Largest distance from a whole second still taken as a lock-in of that size, s.

    Returns
    -------
    lockin : (n,) int array
        Whole seconds found (0: none).
    outlier : (n,) bool array
        Formats further than ``tolerance_s`` from any whole second (flagged, not used).
    """
    residual = offset_s - predicted_s
    lockin = np.rint(residual).astype(np.int64)
    outlier = np.abs(residual - lockin) > tolerance_s
    return np.where(outlier, 0, lockin), outlier


def delay_steps(offset_s: np.ndarray, threshold_s: float, window: int = 6) -> np.ndarray:
    """Sudden changes of a station's delay inside a pass (Goldstone: "sudden changes of
    several tens of milliseconds"): format-to-format jumps of emission TT - OBT beyond
    ``threshold_s`` once the clock's drift (the median jump) is removed, each sized by the
    difference of the means of up to ``window`` formats on either side (drift removed).

    Parameters
    ----------
    offset_s : (n,) array
        Emission TT - OBT of consecutive formats of one pass (lock-ins removed), s.
    threshold_s : float
        Smallest jump taken as a delay change, s (tag noise is 0.2 ms; a heater anomaly
        spreads its shift over a minute, i.e. ~1 ms a format, and is the clock node's case).
    window : int
        Formats averaged on each side to size a jump.

    Returns
    -------
    (n,) array
        Jump in front of each format (0 where none; the first is 0), s.
    """
    out = np.zeros(offset_s.size)
    if offset_s.size < 2:
        return out
    jumps = np.diff(offset_s)
    drift = np.median(jumps)
    at = np.flatnonzero(np.abs(jumps - drift) > threshold_s) + 1
    bounds = np.concatenate([[0], at, [offset_s.size]])
    idx = np.arange(offset_s.size)
    for j, k in enumerate(at):   # a handful per pass at most
        lo, hi = max(bounds[j], k - window), min(bounds[j + 2], k + window)
        before = offset_s[lo:k] - drift * (idx[lo:k] - k)
        after = offset_s[k:hi] - drift * (idx[k:hi] - k)
        out[k] = after.mean() - before.mean()
    return out


def isolated_spikes(offset_s: np.ndarray, n_sigma: float, floor_s: float) -> np.ndarray:
    """Single-format outliers of a station's tags (issue 23.4: a tag now and then far off):
    a format whose emission TT - OBT departs from the mean of its two neighbours by more than
    ``n_sigma`` times the noise of that difference (or ``floor_s``) while the neighbours agree
    better with each other than with it. A delay step or a heater shift's ramp moves the
    neighbours apart and is no spike; the ends (one neighbour) are never one.

    Parameters
    ----------
    offset_s : (n,) array
        Emission TT - OBT of consecutive formats of one pass, s.
    n_sigma : float
        Threshold in robust sigmas of the tag noise (from the format-to-format jumps) times
        sqrt(3/2), the noise of a tag less its neighbours' mean.
    floor_s : float
        Smallest departure taken as a spike, s.

    Returns
    -------
    (n,) bool array
        The spikes.
    """
    out = np.zeros(offset_s.size, bool)
    if offset_s.size < 3:
        return out
    y = np.asarray(offset_s, float)
    departure = y[1:-1] - 0.5 * (y[:-2] + y[2:])
    across = y[2:] - y[:-2]
    noise = robust_sigma(np.diff(y)) / np.sqrt(2.0)
    threshold = max(n_sigma * noise * np.sqrt(1.5), floor_s)
    out[1:-1] = (np.abs(departure) > threshold) & (np.abs(across) < np.abs(departure))
    return out


def delay_step_sigma(offset_s: np.ndarray, window: int = 6) -> float:
    """Formal error of a step sized by :func:`delay_steps`: the tag noise (from the scatter of
    the format-to-format jumps, robustly: a jump is the difference of two tags) times
    sqrt(2 / window), the error of a difference of two means of ``window`` formats, s."""
    jumps = np.diff(offset_s)
    if jumps.size < 2:
        return 0.0
    noise = robust_sigma(jumps) / np.sqrt(2.0)
    return noise * float(np.sqrt(2.0 / window))


def quiet_stretch(obt_s: np.ndarray, offset_s: np.ndarray, window: int, threshold_s: float,
                  keep_end: bool) -> np.ndarray:
    """The part of a hand-over stretch free of clock shifts (a heater anomaly shifts OBT by
    milliseconds within a minute: a step that a zero point would absorb). A step is where the
    means of ``window`` formats before and after a format differ by more than
    ``threshold_s`` once a straight line is removed; the stretch is cut behind it.

    Parameters
    ----------
    obt_s, offset_s : (n,) arrays
        OBT and emission TT - OBT of one station's side of a hand-over, in time order.
    window : int
        Formats averaged on each side.
    threshold_s : float
        Smallest step cut out, s.
    keep_end : bool
        True for the side before the hand-over (keep the formats after the last step), False
        for the side after it (keep those before the first step).

    Returns
    -------
    (n,) bool array
        Formats kept.
    """
    n = offset_s.size
    keep = np.ones(n, bool)
    if n < 2 * window + 1:
        return keep
    x = obt_s - obt_s.mean()
    resid = offset_s - np.polyval(np.polyfit(x, offset_s, 1), x)
    c = np.concatenate([[0.0], np.cumsum(resid)])
    k = np.arange(window, n - window + 1)
    step = (c[k + window] - c[k]) / window - (c[k] - c[k - window]) / window
    bad = k[np.abs(step) > threshold_s]
    if bad.size:
        if keep_end:
            keep[:bad.max() + window] = False
        else:
            keep[bad.min() - window:] = False
    return keep


def handover_delay(obt_s: np.ndarray, offset_s: np.ndarray, is_second: np.ndarray,
                   obt_handover_s: float, degree: int) -> tuple[float, float, float]:
    """Relative station delay at a hand-over ("Delay Time Checks": "represented with a simple
    second-order polynomial over a short stretch covering data before and after the station
    switch. Two zero points were used in the solution, one for each station. The difference
    of these zero points was a measure of the relative ground-station delay correction").

    Parameters
    ----------
    obt_s : (n,) array
        OBT of the formats of both stations, s.
    offset_s : (n,) array
        Emission TT - OBT computed with the reported delays only (no correction), s.
    is_second : (n,) bool array
        True for the formats of the station after the switch.
    obt_handover_s : float
        OBT of the switch, s (the polynomial's origin).
    degree : int
        Degree of the shared polynomial in OBT (without its constant: the zero points).

    Returns
    -------
    relative_delay_s : float
        Zero point of the second station minus that of the first: the delay correction of the
        second relative to the first, s.
    sigma_s : float
        Its formal error from the fit's residuals, s.
    rms_s : float
        Residual rms, s.
    """
    x = (obt_s - obt_handover_s) / 1000.0           # ks: a well-conditioned design
    columns = [np.where(is_second, 0.0, 1.0), np.where(is_second, 1.0, 0.0)]
    columns += [x ** p for p in range(1, degree + 1)]
    design = np.column_stack(columns)
    coef, *_ = np.linalg.lstsq(design, offset_s, rcond=None)
    resid = offset_s - design @ coef
    dof = max(len(offset_s) - design.shape[1], 1)
    s2 = float(resid @ resid) / dof
    cov = np.linalg.inv(design.T @ design) * s2
    sigma = float(np.sqrt(cov[0, 0] + cov[1, 1] - 2 * cov[0, 1]))
    return float(coef[1] - coef[0]), sigma, float(np.sqrt(s2))


def handover_delay_selected(obt_s: np.ndarray, offset_s: np.ndarray, is_second: np.ndarray,
                            obt_handover_s: float, min_degree: int, max_degree: int
                            ) -> tuple[float, float, float]:
    """:func:`handover_delay` with the degree, from ``min_degree`` (the seed's second order)
    to ``max_degree``, of least Bayesian information score n ln(RSS / n) + k ln n (k: the
    polynomial's coefficients and the two zero points): a higher degree only where the data
    clearly ask for it. Where the clock bends more than a parabola follows over the stretch
    (eclipse cooling, perigee heating), the second order leaves a bias in the zero points that
    its formal error does not hold. On the true clock of 30 days from 1990-03-10 with 20 us of
    tag noise, 715 hand-overs an hour apart: 75 % within 3 sigma at second order (rms z 4.5),
    92 % with the degree chosen up to 6 (1.8); the run's own 28 hand-overs through the stage:
    rms z 2.06 -> 1.10. At the default 0.2 ms the second order is (nearly always) kept."""
    best = None
    n = offset_s.size
    for degree in range(min_degree, max(min_degree, max_degree) + 1):
        k = degree + 2
        if n <= k:
            break
        rel, sigma, rms = handover_delay(obt_s, offset_s, is_second, obt_handover_s, degree)
        score = n * np.log(max(rms ** 2 * (n - k) / n, 1e-30)) + k * np.log(n)   # BIC
        if best is None or score < best[0]:
            best = (score, (rel, sigma, rms))
    if best is None:
        return handover_delay(obt_s, offset_s, is_second, obt_handover_s, min_degree)
    return best[1]


def network_delays(n_nodes: int, first: np.ndarray, second: np.ndarray, relative_s: np.ndarray,
                   sigma_s: np.ndarray, fixed: np.ndarray, fixed_sigma_s: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Station delay corrections from a network of hand-overs ("Delay Time Checks": Goldstone
    "re-calibrated ... relative to the much more reliable Odenwald and Perth timings" through
    the station change-overs), where a station's only tie to a reference may run through other
    stations: a weighted least-squares solution of all hand-overs of a coverage stretch, each
    hand-over's relative delay an observation of delay(second) - delay(first) with its formal
    error, the reference nodes fixed at 0. A chain gives the sum of its relative delays with
    their errors in quadrature; a loop, the weighted mean of its paths.

    Parameters
    ----------
    n_nodes : int
        Nodes of the network (station passes).
    first, second : (m,) int arrays
        The two nodes of each hand-over.
    relative_s : (m,) array
        Delay of ``second`` minus delay of ``first`` at each hand-over, s.
    sigma_s : (m,) array
        Their formal errors, s (> 0).
    fixed : (n_nodes,) bool array
        The reference nodes (delay correction 0 by definition).
    fixed_sigma_s : (n_nodes,) array, optional
        The a-priori error of each reference node's delay, s (0 elsewhere): a reference is
        taken as exact, but its true delay is off by that much (one pass each), which every
        relative delay through it carries. Propagated into the free nodes' errors (the
        solution G e of it, G = C A^T W F with F the hand-overs' coefficients of the fixed
        nodes), not into their values: the node cannot see it.

    Returns
    -------
    delay_s : (n_nodes,) array
        Each node's delay correction relative to the references, s (0 at a reference, NaN
        where no path of hand-overs reaches one).
    delay_sigma_s : (n_nodes,) array
        Its formal error from the network's covariance and the references' own errors, s
        (``fixed_sigma_s`` at a reference, NaN untied).
    tied : (n_nodes,) bool array
        A path of hand-overs joins the node to a reference (references included).
    """
    first, second = np.asarray(first, np.int64), np.asarray(second, np.int64)
    fixed = np.asarray(fixed, bool)
    tied = fixed.copy()
    for _ in range(n_nodes):   # reach the references along the hand-overs, both ways
        grown = tied.copy()
        np.logical_or.at(grown, second, tied[first])   # .at: a node may recur in the edges
        np.logical_or.at(grown, first, tied[second])
        if (grown == tied).all():
            break
        tied = grown
    fixed_sigma = (np.zeros(n_nodes) if fixed_sigma_s is None
                   else np.where(fixed, np.asarray(fixed_sigma_s, float), 0.0))
    delay = np.where(fixed, 0.0, np.nan)
    delay_sigma = np.where(fixed, fixed_sigma, np.nan)
    free = np.flatnonzero(tied & ~fixed)
    if free.size == 0:
        return delay, delay_sigma, tied
    column = np.full(n_nodes, -1)
    column[free] = np.arange(free.size)
    use = tied[first] & tied[second] & (first != second)
    i, j = first[use], second[use]
    w = 1.0 / np.asarray(sigma_s, float)[use] ** 2
    design = np.zeros((i.size, free.size))
    rows = np.arange(i.size)
    design[rows[column[j] >= 0], column[j][column[j] >= 0]] = 1.0
    design[rows[column[i] >= 0], column[i][column[i] >= 0]] -= 1.0
    normal = design.T @ (design * w[:, None])
    cov = np.linalg.inv(normal)
    delay[free] = cov @ (design.T @ (w * np.asarray(relative_s, float)[use]))
    if fixed_sigma.any():
        # each hand-over with a reference measures against that reference's true delay
        on_fixed = np.zeros((i.size, n_nodes))
        np.add.at(on_fixed, (rows, j), fixed[j].astype(float))
        np.add.at(on_fixed, (rows, i), -fixed[i].astype(float))
        gain = cov @ (design.T @ (w[:, None] * on_fixed))
        cov = cov + (gain * fixed_sigma ** 2) @ gain.T
    delay_sigma[free] = np.sqrt(np.diag(cov))
    return delay, delay_sigma, tied


# -- the stage ----------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class TimeTagConfig:
    stations: list = option(default_station_table(),
                            "Station table, one row per station: 'CODE lat_deg lon_deg height_m "
                            "valid_from valid_to' (WGS84 geodetic, east positive; ISO UTC). A tag "
                            "from a station not in it, or outside its validity, is rejected")
    reference_stations: list = option(["ODW", "PER"],
                                      "Stations whose reported delays are taken as correct; the "
                                      "others are re-calibrated against them at hand-overs")
    reference_delay_sigma_s: list = option(
        [2.0e-5, 3.0e-5], "A-priori error of each reference station's delay (one per "
        "reference_stations entry, in order), s: their delays are taken as correct, yet their "
        "timings are only 'much more reliable' (seed 8.2), not exact; the node cannot see the "
        "error (no hand-over between two references shows which is off), only its size is "
        "assumed (tens of us, the simulator's ground.reference_delay_error_s, issue 23.4). It "
        "is published as those formats' delay_sigma_s, one error per pass, and carried into "
        "every delay tied through them")
    reconfigured_stations: list = option(["GDS"],
                                         "Stations whose delay may change between any two "
                                         "passes (seed: Goldstone's configuration changes): "
                                         "each pass is a delay epoch of its own in the "
                                         "hand-over network; the others keep their delay "
                                         "across gaps until a change of it is found")
    ephemeris_lead_s: float = option(180.0, "Hold a time tag until the ephemeris reaches this "
                                     "far past it (or ends), s", min_value=0.0)
    ephemeris_max_gap_s: float = option(180.0, "Ephemeris samples further apart than this are "
                                        "a gap: tags in it are rejected, s", min_value=1.0)
    lockin_model_span_s: float = option(7200.0, "Span of corrected emission TT - OBT in the "
                                        "running model the lock-ins are found against, s",
                                        min_value=60.0)
    lockin_tolerance_s: float = option(0.2, "Largest distance from a whole second taken as a "
                                       "lock-in; further is an outlier (flagged), s",
                                       min_value=0.01, max_value=0.49)
    handover_max_gap_s: float = option(120.0, "Largest gap between two stations' formats taken "
                                       "as a hand-over, s", min_value=0.0)
    handover_span_s: float = option(1800.0, "Stretch of each station's formats fitted at a "
                                    "hand-over, s", min_value=60.0)
    handover_degree: int = option(2, "Degree of the polynomial in OBT shared by both stations "
                                  "at a hand-over (seed: second order), the lowest tried",
                                  min_value=0, max_value=4)
    handover_max_degree: int = option(6, "Highest degree tried at a hand-over: the one of least "
                                      "Bayesian information score is used, as the clock's "
                                      "bending over the stretch needs", min_value=0,
                                      max_value=6)
    handover_min_formats: int = option(12, "Fewest formats of each station for a hand-over "
                                       "solution", min_value=3)
    delay_jump_threshold_s: float = option(0.005, "Smallest sudden change of a station's delay "
                                           "(format to format, or between hand-overs), s",
                                           min_value=0.0005)
    clock_step_threshold_s: float = option(0.002, "Smallest clock shift cut out of a "
                                           "hand-over stretch, s", min_value=0.0002)
    clock_step_window: int = option(6, "Formats averaged on each side when looking for clock "
                                    "shifts in a hand-over stretch", min_value=2)
    spike_sigma: float = option(6.0, "A format further than this many noise sigmas from its "
                                "two neighbours' mean, which agree, is an outlier (flagged, "
                                "counted, not used)", min_value=3.0)
    spike_floor_s: float = option(0.0005, "Smallest departure from its neighbours taken as an "
                                  "outlier, s", min_value=0.0)
    revision_horizon_s: float = option(86400.0, "How long corrected blocks are kept for "
                                       "revision by a later hand-over, s", min_value=3600.0)
    diag_max_handover_sigma_s: float = option(0.0005, "/diagnostics WARN when the formal "
                                              "error of the last relative delay solved at a "
                                              "hand-over is above this, s", min_value=0.0)
    diag_max_unsolved_fraction: float = option(0.5, "/diagnostics WARN when more than this "
                                               "share of hand-overs had too few formats to "
                                               "solve", min_value=0.0, max_value=1.0)


@dataclasses.dataclass
class _Record:
    """A published TimeCorrectionBlock and what re-computing it needs."""

    stamp_ns: int
    revision: int
    format_counter: np.ndarray
    obt_ticks: np.ndarray
    gst_utc_s: np.ndarray
    reported_delay_s: np.ndarray
    station: np.ndarray
    lockin: np.ndarray
    correction: np.ndarray
    correction_sigma: np.ndarray  # formal error of the correction, s (0: a reference)
    calibrated: np.ndarray
    outlier: np.ndarray
    offset_raw_s: np.ndarray      # emission TT - OBT with reported delays only, s
    block: TimeCorrectionBlock | None = None


@dataclasses.dataclass
class _Lockins:
    """What the lock-in step hands over (per format of a segment)."""

    utc0: np.ndarray          # emission UTC with the stations' corrections, no lock-in, s
    lockin: np.ndarray        # lock-in seconds found (float)
    outlier: np.ndarray       # no whole number of seconds fits: left out
    offset_raw: np.ndarray    # emission TT - OBT with reported delays only, lock-ins removed, s


@dataclasses.dataclass
class _Corrections:
    """The delay corrections of a segment's formats (filled pass by pass)."""

    correction: np.ndarray    # s
    sigma: np.ndarray         # formal error, s
    calibrated: np.ndarray    # tied to a reference station


@dataclasses.dataclass
class DelayChange:
    """A change of a station's delay correction found by the checks."""

    station: str
    first_format: int
    utc_s: float
    size_s: float
    kind: str            # in_pass | pass_start | pass_end
    sigma_s: float = 0.0  # formal error of the size (in_pass: from the pass' scatter), s


@dataclasses.dataclass
class PassState:
    """The pass of one station being processed (formats in order)."""

    station: str | None = None
    last: tuple[int, float] | None = None   # (format, OBT s) of the pass' last format
    first_format: int = 0
    tail: np.ndarray = dataclasses.field(default_factory=lambda: np.empty(0))  # last offsets
    steps: list[tuple[int, float]] = dataclasses.field(default_factory=list)  # (format, size)
    calibrated_start: bool = False          # the station's delay calibrated at the pass start


@dataclasses.dataclass
class Handover:
    """A switch from one station's pass to the next, waiting for the stretch after it."""

    from_station: str
    to_station: str
    last_from: int                  # last format of the first station
    first_to: int                   # first format of the second
    obt_s: float                    # OBT s of the switch (mid-gap)
    from_start: int                 # first format of the first station's pass
    from_steps: list[tuple[int, float]]   # (format, size) of that pass' in-pass delay steps
    from_calibrated_start: bool     # was the first station calibrated at its pass start
    to_end: int | None = None       # last format of the second station's pass, once known


@dataclasses.dataclass
class PassNode:
    """A station's pass, as the hand-over network sees it."""

    station: str
    first_format: int
    last_format: int | None = None   # once the pass has ended
    direct: bool = False             # a hand-over ties it to a reference station directly


@dataclasses.dataclass
class HandoverTie:
    """A solved hand-over: the observation delay(second station) - delay(first station)."""

    first_station: str
    last_from: int        # last format of the first station before the switch
    second_station: str
    first_to: int         # first format of the second station after it
    relative_s: float
    sigma_s: float


@dataclasses.dataclass
class LockinStretch:
    station: str
    first_format: int
    last_format: int
    seconds: int


class TimeTagStage(Stage):
    """Time tagging of section 8.2 (see the module docstring)."""

    name = "timetag"
    MAX_OPEN_TIES = 64   # hand-overs beyond the revision horizon kept in the network
    inputs = (TIME_TAGS_TOPIC, EPHEMERIS_TOPIC)
    outputs = (TAGGED_TOPIC, DELAYS_TOPIC)
    Config = TimeTagConfig
    limits = (Limit("handover_sigma_s", "formal error of the last relative delay",
                    above="diag_max_handover_sigma_s", unit="ms", scale=1e3),
              Limit("handovers_unsolved_fraction", "share of hand-overs left unsolved",
                    above="diag_max_unsolved_fraction"))

    def __init__(self, config: TimeTagConfig, report=None):
        super().__init__(config, report)
        self.table = parse_station_table(list(config.stations))
        self.references = set(config.reference_stations)
        if len(config.reference_delay_sigma_s) != len(config.reference_stations) or \
                any(not float(v) >= 0 for v in config.reference_delay_sigma_s):
            raise ValueError("reference_delay_sigma_s: one error >= 0 s per reference station "
                             f"{list(config.reference_stations)}, got "
                             f"{list(config.reference_delay_sigma_s)}")
        #: each reference's a-priori delay error, s (one draw per pass in the world)
        self.reference_sigma: dict[str, float] = {
            c: float(v) for c, v in zip(config.reference_stations, config.reference_delay_sigma_s)}
        self.eph_t: np.ndarray = np.empty(0)
        self.eph_r: np.ndarray = np.empty((0, 3))
        self.eph_v: np.ndarray = np.empty((0, 3))
        self.eph_ended = False
        self._eph_added = 0          # ephemeris blocks taken (see _geometry)
        self._geometry_memo: tuple | None = None
        # time-tag blocks held until the ephemeris covers them (ephemeris_lead_s beyond)
        self.held: HoldQueue[TimeTagBlock] = HoldQueue()
        self.last_format: int | None = None
        self.last_obt: int | None = None
        self.model_obt: np.ndarray = np.empty(0)      # running model of emission TT - OBT
        self.model_y: np.ndarray = np.empty(0)
        self.records: list[_Record] = []
        self.correction: dict[str, float] = {c: 0.0 for c in self.table}
        self.correction_sigma: dict[str, float] = {c: self.reference_sigma.get(c, 0.0)
                                                   for c in self.table}
        self.calibrated: dict[str, bool] = {c: c in self.references for c in self.table}
        self.pass_state = PassState()
        self.handovers: list[Handover] = []   # waiting for the stretch after the switch
        self.lockins: list[LockinStretch] = []   # a few a month at most: kept for the record
        self.delay_changes: list[DelayChange] = []
        self.handovers_solved = 0
        self.last_handover_sigma_s: float | None = None
        self.formats_done = 0
        self.revisions = 0
        self.last_stamp_ns = -1     # stamp of the last corrected block published
        self.handovers_unsolved = 0
        self.station_last_format: dict[str, int] = {}
        # the hand-over network: passes by their first format, the solved hand-overs, and
        # the (correction, sigma) the network last gave each stretch of a pass
        self.reconfigured = set(config.reconfigured_stations)
        self.passes: dict[int, PassNode] = {}
        self.ties: list[HandoverTie] = []
        self.network_applied: dict[tuple[int, int], tuple[float, float]] = {}
        self.current_pass: int | None = None

    # -- input ------------------------------------------------------------------------
    def on_block(self, topic: str, block) -> list[Emitted]:
        if topic == EPHEMERIS_TOPIC:
            self._add_ephemeris(block)
        else:
            tags = self._screen(block)
            if tags is not None:
                self.held.hold(tags, float(tags.gst_utc_s.max()) + self.config.ephemeris_lead_s)
        return self._process_ready()

    def on_end(self) -> list[Emitted]:
        self.eph_ended = True
        out = self._process_ready()
        for h in list(self.handovers):
            out += self._solve_handover(h)
        self.handovers = []
        return out

    def _add_ephemeris(self, block: EphemerisBlock) -> None:
        t = block.utc_s
        after = self.eph_t[-1] if self.eph_t.size else -np.inf
        finite = np.isfinite(t) & np.isfinite(block.position_m).all(1) & \
            np.isfinite(block.velocity_m_s).all(1)
        if (~finite).any():
            self.reject("nan_values", f"{int((~finite).sum())} ephemeris sample(s) with NaN/inf",
                        int((~finite).sum()))
        t_ok = np.where(finite, t, -np.inf)     # a NaN must not block the samples after it
        keep = finite & (t_ok > np.maximum.accumulate(np.concatenate([[after], t_ok]))[:-1])
        if (finite & ~keep).any():
            n = int((finite & ~keep).sum())
            self.reject("ephemeris_not_increasing", f"{n} ephemeris sample(s) not after the "
                        "last one taken (out of order or repeated)", n)
        self.eph_t = np.concatenate([self.eph_t, t[keep]])
        self.eph_r = np.vstack([self.eph_r, block.position_m[keep]])
        self.eph_v = np.vstack([self.eph_v, block.velocity_m_s[keep]])
        if keep.any():
            self._eph_added += 1      # a geometry kept may now fall in another cell

    def _screen(self, block: TimeTagBlock) -> TimeTagBlock | None:
        """Refuse the formats no correction can be made for, each case counted."""
        n = len(block)
        if n == 0:
            return None
        ok = np.isfinite(block.gst_utc_s) & np.isfinite(block.reported_delay_s)
        if (~ok).any():
            self.reject("nan_values", f"{int((~ok).sum())} format(s) with NaN/inf time tag or "
                        "delay", int((~ok).sum()))
        known = np.array([s in self.table for s in block.station.tolist()], bool)
        if (ok & ~known).any():
            codes = sorted(set(block.station[ok & ~known].tolist()))
            self.reject("unknown_station", f"station(s) {codes} not in the station table",
                        int((ok & ~known).sum()))
        ok &= known
        valid = np.zeros(n, bool)
        for code in set(block.station[ok].tolist()):
            s = self.table[code]
            sel = ok & (block.station == code)
            valid[sel] = (block.gst_utc_s[sel] >= s.valid_from_utc_s) & \
                (block.gst_utc_s[sel] < s.valid_to_utc_s)
        if (ok & ~valid).any():
            self.reject("station_not_valid", "tag(s) outside the station's validity period",
                        int((ok & ~valid).sum()))
        ok &= valid
        fc = block.format_counter.astype(np.int64)
        prev = -1 if self.last_format is None else self.last_format
        increasing = fc > np.maximum.accumulate(np.concatenate([[prev], np.where(ok, fc, -1)]))[:-1]
        if (ok & ~increasing).any():
            self.reject("format_repeated_or_out_of_order", f"{int((ok & ~increasing).sum())} "
                        f"format(s) not after format {prev}", int((ok & ~increasing).sum()))
        ok &= increasing
        if not ok.any():
            return None
        tags = block.select(ok)
        self.last_format = int(tags.format_counter[-1])
        return tags

    # -- processing -------------------------------------------------------------------
    def _process_ready(self) -> list[Emitted]:
        out: list[Emitted] = []
        watermark = float(self.eph_t[-1]) if self.eph_t.size else -np.inf
        for block in self.held.release(watermark, self.eph_ended):
            out += self._process(block)
        return out

    def _ephemeris_ok(self, utc_s: np.ndarray) -> np.ndarray:
        """Instants inside the ephemeris and not in a gap of it (counted rejections)."""
        t = self.eph_t
        if t.size < 2:
            self.reject("before_ephemeris", "no ephemeris for these tags", utc_s.size)
            return np.zeros(utc_s.size, bool)
        before, after = utc_s < t[0], utc_s > t[-1]
        k = np.clip(np.searchsorted(t, utc_s, side="right") - 1, 0, t.size - 2)
        gap = ~before & ~after & ((t[k + 1] - t[k]) > self.config.ephemeris_max_gap_s)
        for reason, mask in (("before_ephemeris", before), ("after_ephemeris", after),
                             ("ephemeris_gap", gap)):
            if mask.any():
                self.reject(reason, f"{int(mask.sum())} tag(s) {reason.replace('_', ' ')}",
                            int(mask.sum()))
        return ~(before | after | gap)

    def _geometry(self, gst, reported, correction, lockin, stations):
        """(emission UTC, light time, below the horizon) of formats received at ``gst``
        less the delays, by :func:`light_time_s`. A block's geometry is asked for up to three
        times with the same reception instants (the lock-in search, the final geometry,
        the publication; each differs only where a lock-in or a delay step was found), so
        the last one is kept and given again when it is the same computation: the same
        reception instants and stations, no ephemeris added since, and every instant at
        least a second (more than any light time) past the second ephemeris sample, so
        that a trim of older samples since left each instant in the same Hermite cell
        (:func:`~hipcal_ros.mission.light_time.hermite_state`): the same bits."""
        recv = gst - reported - correction - lockin
        memo = self._geometry_memo
        if (memo is not None and memo[0] == self._eph_added and memo[1].shape == recv.shape
                and self.eph_t.size >= 2 and float(recv.min()) - 1.0 >= self.eph_t[1]
                and np.array_equal(memo[1], recv)
                and (memo[2] is stations or np.array_equal(memo[2], stations))):
            return tuple(a.copy() for a in memo[3])
        itrs = np.array([self.table[s].itrs_m for s in stations.tolist()])
        lt, sat, antenna = light_time_s(recv, itrs, self.eph_t, self.eph_r, self.eph_v)
        utc = emission_utc_s(gst, reported, correction, lockin, lt)
        out = (utc, lt, below_horizon(sat, antenna))
        self._geometry_memo = (self._eph_added, recv, stations, out)
        return tuple(a.copy() for a in out)

    def _process(self, block: TimeTagBlock) -> list[Emitted]:
        out: list[Emitted] = []
        ok = self._ephemeris_ok(block.gst_utc_s - block.reported_delay_s - 0.1)
        if not ok.any():
            return out
        b = block.select(ok)
        fc = b.format_counter.astype(np.int64)
        obt = b.obt_ticks.astype(np.int64)
        # an OBT counter reset: OBT goes back while formats go on; the model restarts there
        prev_obt = -1 if self.last_obt is None else self.last_obt
        back = obt < np.concatenate([[prev_obt], obt[:-1]])
        if back.any():
            self.reject("obt_counter_reset", f"OBT went back at format {int(fc[back][0])}: "
                        "the running model restarts there", int(back.sum()))
        segments = np.split(np.arange(fc.size), np.flatnonzero(back))
        records = []
        for idx in segments:
            if idx.size == 0:
                continue
            if back[idx[0]]:
                self.model_obt, self.model_y = np.empty(0), np.empty(0)
                self._close_pass()
            records.append(self._process_segment(b.select(idx)))
        self.last_obt = int(obt[-1])
        rec = records[0] if len(records) == 1 else self._merge(records)
        self.records.append(rec)
        self._trim()
        out.append((TAGGED_TOPIC, self._publish(rec)))
        out += self._handovers_ready()
        return out

    @staticmethod
    def _merge(records: list[_Record]) -> _Record:
        fields = {f.name: np.concatenate([getattr(r, f.name) for r in records])
                  for f in dataclasses.fields(_Record)
                  if f.name not in ("stamp_ns", "revision", "block")}
        return _Record(stamp_ns=0, revision=0, **fields)

    def _process_segment(self, b: TimeTagBlock) -> _Record:
        """One stretch of formats without an OBT counter reset: lock-ins, then the delay
        corrections pass by pass, then the final geometry (each a step below)."""
        fc = b.format_counter.astype(np.int64)
        obt_s = b.obt_ticks.astype(np.float64) / OBT_TICK_HZ
        found = self._find_lockins(b, obt_s)
        corr = self._correct_passes(fc, obt_s, b.station, found)
        # the final geometry with the lock-ins and corrections found
        utc, _, _ = self._geometry(b.gst_utc_s, b.reported_delay_s, corr.correction,
                                   found.lockin, b.station)
        ok = ~found.outlier
        self._update_model(obt_s[ok], (emission_tt_s(utc) - obt_s)[ok])
        self._note_lockins(fc, b.station, found.lockin)
        self.formats_done += fc.size
        return _Record(stamp_ns=0, revision=0, format_counter=b.format_counter,
                       obt_ticks=b.obt_ticks, gst_utc_s=b.gst_utc_s,
                       reported_delay_s=b.reported_delay_s, station=b.station,
                       lockin=found.lockin.astype(np.int8), correction=corr.correction,
                       correction_sigma=corr.sigma, calibrated=corr.calibrated,
                       outlier=found.outlier, offset_raw_s=found.offset_raw)

    def _find_lockins(self, b: TimeTagBlock, obt_s: np.ndarray) -> _Lockins:
        """The lock-in seconds of each format against the running model (from the data
        before this block), on the offsets with the stations' current corrections."""
        corr0 = np.array([self.correction[s] for s in b.station.tolist()])
        utc0, _, _ = self._geometry(b.gst_utc_s, b.reported_delay_s, corr0,
                                    np.zeros(obt_s.size), b.station)
        y0 = emission_tt_s(utc0) - obt_s + corr0      # reported delays only
        pred = self._predict(obt_s, y0 - corr0)
        lockin, outlier = lockin_seconds_from_model(y0 - corr0, pred,
                                                    self.config.lockin_tolerance_s)
        return _Lockins(utc0, lockin, outlier, y0 - lockin)

    def _correct_passes(self, fc: np.ndarray, obt_s: np.ndarray, stations: np.ndarray,
                        found: _Lockins) -> _Corrections:
        """Passes, in-pass delay steps and hand-overs, in format order (a few per block):
        each run of one station continues (or starts) its pass."""
        out = _Corrections(np.empty(fc.size), np.empty(fc.size), np.empty(fc.size, bool))
        change = np.flatnonzero(stations[1:] != stations[:-1]) + 1
        for lo, hi in zip(np.concatenate([[0], change]), np.concatenate([change, [fc.size]])):
            code = str(stations[lo])
            if code != self.pass_state.station:
                self._start_pass(code, int(fc[lo]), float(obt_s[lo]))
            self._correct_run(code, slice(lo, hi), fc, found, out)
            self.pass_state.last = (int(fc[hi - 1]), float(obt_s[hi - 1]))
            self.station_last_format[code] = int(fc[hi - 1])
        return out

    def _correct_run(self, code: str, seg: slice, fc: np.ndarray, found: _Lockins,
                     out: _Corrections) -> None:
        """The corrections of one run of station ``code`` (formats ``seg``) into ``out``:
        the station's running correction plus the in-pass delay steps found in the run."""
        cfg = self.config
        series = found.offset_raw[seg]
        self._flag_spikes(seg, series, found)
        self._flag_trailing_jump(code, seg, series, found)
        use = ~found.outlier[seg]
        steps = self._in_pass_steps(code, series, use, fc[seg], found.utc0[seg])
        out.correction[seg] = self.correction[code] + np.cumsum(steps)
        self.correction[code] = float(out.correction[seg][-1])
        # each step found adds the error of its size to the correction's
        step_sigma = (delay_step_sigma(np.concatenate([self.pass_state.tail, series[use]]),
                                       cfg.clock_step_window) if steps.any() else 0.0)
        out.sigma[seg] = np.sqrt(self.correction_sigma[code] ** 2
                                 + np.cumsum(steps != 0) * step_sigma ** 2)
        self.correction_sigma[code] = float(out.sigma[seg][-1])
        out.calibrated[seg] = self.calibrated[code]
        if use.any():
            # the pass' last formats, on the current delay (for sizing the next jump)
            tail = series[use] - np.cumsum(steps)[use] + np.cumsum(steps)[use][-1]
            self.pass_state.tail = np.concatenate([self.pass_state.tail,
                                                   tail])[-cfg.clock_step_window:]

    def _flag_spikes(self, seg: slice, series: np.ndarray, found: _Lockins) -> None:
        """Single-format outliers of the run (its pass' last format before it as the first
        one's left neighbour): flagged as outliers and counted, so that neither an in-pass
        step (a spike beyond the jump threshold is two opposite jumps), a hand-over nor the
        clock takes them."""
        use = np.flatnonzero(~found.outlier[seg])
        head = self.pass_state.tail[-1:]
        spikes = isolated_spikes(np.concatenate([head, series[use]]), self.config.spike_sigma,
                                 self.config.spike_floor_s)[head.size:]
        if spikes.any():
            found.outlier[seg.start + use[spikes]] = True
            self.reject("tag_outlier", f"{int(spikes.sum())} time tag(s) far off both "
                        "neighbours (flagged)", int(spikes.sum()))

    def _flag_trailing_jump(self, code: str, seg: slice, series: np.ndarray,
                            found: _Lockins) -> None:
        """A jump beyond ``delay_jump_threshold_s`` onto the run's last format: no format after
        it (the next block's) can tell a delay change from a spike there, and a 2-20 ms tag
        outlier taken as a change put an 11.6-ms error into that format's correction (issue
        23.4, default 2.5-day run, seed 3). It is flagged as an outlier (counted, not used):
        a real change shows again at the next run's first format against the pass' tail,
        which leaves it out, and is found there, one format late."""
        if code in self.references:
            return     # a reference has no delay steps: a spike there moves one format only
        use = np.flatnonzero(~found.outlier[seg])
        y = np.concatenate([self.pass_state.tail, series[use]])
        if use.size == 0 or y.size < 3:
            return
        drift = float(np.median(np.diff(y)))
        if abs(y[-1] - y[-2] - drift) > self.config.delay_jump_threshold_s:
            found.outlier[seg.start + use[-1]] = True
            self.reject("tag_outlier", "a time tag jumps at the end of its block (flagged)", 1)

    def _in_pass_steps(self, code: str, series: np.ndarray, use: np.ndarray, fc: np.ndarray,
                       utc0: np.ndarray) -> np.ndarray:
        """The delay steps (s, one per format, 0 but where a step starts) of a run of
        non-reference station ``code`` continuing its pass' tail; each is noted in the pass
        and as a DelayChange. A reference station has none."""
        steps = np.zeros(series.size)
        if code in self.references:
            return steps
        head = self.pass_state.tail
        s = delay_steps(np.concatenate([head, series[use]]), self.config.delay_jump_threshold_s,
                        self.config.clock_step_window)
        steps[np.flatnonzero(use)] = s[len(head):]
        # the same error of each step's size as the corrections carry (see _correct_run)
        step_sigma = (delay_step_sigma(np.concatenate([head, series[use]]),
                                       self.config.clock_step_window) if steps.any() else 0.0)
        for k in np.flatnonzero(steps):
            f = int(fc[k])
            self.pass_state.steps.append((f, float(steps[k])))
            self.delay_changes.append(DelayChange(code, f, float(utc0[k]), float(steps[k]),
                                                  "in_pass", step_sigma))
        return steps

    def _predict(self, obt_s: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The running model (a straight line through the corrected offsets of the last
        ``lockin_model_span_s``) at ``obt_s``; with no history, the block's first format."""
        if self.model_obt.size < 3:
            ref = self.model_y[-1] if self.model_y.size else y[0]
            return np.full(obt_s.size, ref)
        x0 = self.model_obt[-1]
        coef = np.polyfit(self.model_obt - x0, self.model_y, 1)
        return np.polyval(coef, obt_s - x0)

    def _update_model(self, obt_s: np.ndarray, y: np.ndarray) -> None:
        self.model_obt = np.concatenate([self.model_obt, obt_s])
        self.model_y = np.concatenate([self.model_y, y])
        keep = self.model_obt >= self.model_obt[-1] - self.config.lockin_model_span_s \
            if self.model_obt.size else slice(None)
        self.model_obt, self.model_y = self.model_obt[keep], self.model_y[keep]

    # -- lock-in stretches ------------------------------------------------------------
    def _note_lockins(self, fc, stations, lockin) -> None:
        """Stretches of consecutive formats of one station with one non-zero lock-in (a
        stretch may go on across blocks: it continues where the next format follows)."""
        # formats missing for less than a hand-over gap (refused, lost) do not end a stretch
        max_skip = 1 + int(self.config.handover_max_gap_s * OBT_TICK_HZ / FORMAT_TICKS)
        brk = np.flatnonzero((lockin[1:] != lockin[:-1]) | (stations[1:] != stations[:-1])
                             | (np.diff(fc) > max_skip)) + 1
        for lo, hi in zip(np.concatenate([[0], brk]), np.concatenate([brk, [fc.size]])):
            n, code = int(lockin[lo]), str(stations[lo])
            if n == 0:
                continue
            last = self.lockins[-1] if self.lockins else None
            if last is not None and last.station == code and last.seconds == n \
                    and 0 < int(fc[lo]) - last.last_format <= max_skip:
                last.last_format = int(fc[hi - 1])
            else:
                self.lockins.append(LockinStretch(code, int(fc[lo]), int(fc[hi - 1]), n))

    def lockins_per_station(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for s in self.lockins:
            out[s.station] = out.get(s.station, 0) + 1
        return out

    # -- passes and hand-overs ----------------------------------------------------------
    def _close_pass(self) -> None:
        self._end_pass_node()
        self.pass_state.station = None
        self.pass_state.tail = np.empty(0)
        self.pass_state.steps = []

    def _start_pass(self, code: str, first_format: int, obt_s: float) -> None:
        previous = self.pass_state.station
        last = self.pass_state.last if previous else None
        handover = last is not None and obt_s - last[1] <= self.config.handover_max_gap_s
        if not handover and code not in self.references:
            # a pass after a gap: its delay is the last one known until a hand-over ties it
            # (Goldstone changes configuration at pass starts too)
            self.calibrated[code] = False
        self._end_pass_node()
        if handover and last is not None and previous is not None:
            self.handovers.append(Handover(
                from_station=previous, to_station=code, last_from=last[0],
                first_to=first_format, obt_s=0.5 * (obt_s + last[1]),
                from_start=self.pass_state.first_format,
                from_steps=list(self.pass_state.steps),
                from_calibrated_start=self.pass_state.calibrated_start))
        for h in self.handovers:   # the previous pass of a pending hand-over's second station ends
            if h.to_station == previous and h.to_end is None:
                h.to_end = last[0] if last else first_format - 1
        self.pass_state.station = code
        self.pass_state.first_format = first_format
        self.passes[first_format] = PassNode(code, first_format)
        self.current_pass = first_format
        self.pass_state.tail = np.empty(0)
        self.pass_state.steps = []
        self.pass_state.calibrated_start = self.calibrated[code]

    def _end_pass_node(self) -> None:
        node = self.passes.get(self.current_pass) if self.current_pass is not None else None
        if node is not None and self.pass_state.last is not None:
            node.last_format = self.pass_state.last[0]
        self.current_pass = None

    def _handovers_ready(self) -> list[Emitted]:
        out: list[Emitted] = []
        if not self.records:
            return out
        last_obt = float(self.records[-1].obt_ticks[-1]) / OBT_TICK_HZ
        for h in list(self.handovers):
            if h.to_end is not None or last_obt >= h.obt_s + self.config.handover_span_s:
                self.handovers.remove(h)
                out += self._solve_handover(h)
        return out

    def _gather(self, code: str, f0: int, f1: int):
        """(format, obt_s, offset_raw, lockin-free) of station ``code`` in formats [f0, f1]."""
        parts = []
        for rec in self.records:
            if rec.format_counter[-1] < f0 or rec.format_counter[0] > f1:
                continue
            sel = (rec.station == code) & (rec.format_counter >= f0) & \
                (rec.format_counter <= f1) & ~rec.outlier
            if sel.any():
                parts.append((rec.format_counter[sel].astype(np.int64),
                              rec.obt_ticks[sel].astype(np.float64) / OBT_TICK_HZ,
                              rec.offset_raw_s[sel]))
        if not parts:
            return np.empty(0, np.int64), np.empty(0), np.empty(0)
        return tuple(np.concatenate(p) for p in zip(*parts))

    def _solve_handover(self, h: Handover) -> list[Emitted]:
        cfg = self.config
        a, b = h.from_station, h.to_station
        span_formats = int(cfg.handover_span_s * OBT_TICK_HZ / FORMAT_TICKS) + 1
        # side A: after its last in-pass step; side B: up to its first one
        a_from = max([h.from_start] + [f for f, _ in h.from_steps]
                     + [h.last_from - span_formats])
        fa, ta, ya = self._gather(a, a_from, h.last_from)
        to_end = h.to_end if h.to_end is not None else h.first_to + span_formats
        b_steps = [c.first_format for c in self.delay_changes
                   if c.station == b and c.kind == "in_pass" and h.first_to < c.first_format <= to_end]
        b_to = min([to_end, h.first_to + span_formats] + [f - 1 for f in b_steps])
        fb, tb, yb = self._gather(b, h.first_to, b_to)
        ta_s, tb_s = h.obt_s - cfg.handover_span_s, h.obt_s + cfg.handover_span_s
        ka, kb = ta >= ta_s, tb <= tb_s
        fa, ta, ya, fb, tb, yb = fa[ka], ta[ka], ya[ka], fb[kb], tb[kb], yb[kb]
        # cut clock shifts (heater anomalies) out of each side
        qa = quiet_stretch(ta, ya, cfg.clock_step_window, cfg.clock_step_threshold_s, True)
        qb = quiet_stretch(tb, yb, cfg.clock_step_window, cfg.clock_step_threshold_s, False)
        ta, ya, tb, yb = ta[qa], ya[qa], tb[qb], yb[qb]
        if ta.size < cfg.handover_min_formats or tb.size < cfg.handover_min_formats:
            # not bad input: too little data around this switch (counted in the status)
            self.handovers_unsolved += 1
            return []
        rel, sigma, _ = handover_delay_selected(
            np.concatenate([ta, tb]), np.concatenate([ya, yb]),
            np.concatenate([np.zeros(ta.size, bool), np.ones(tb.size, bool)]), h.obt_s,
            cfg.handover_degree, cfg.handover_max_degree)
        # the station calibrated: the non-reference one (B, unless only A is)
        utc_h = self._utc_of_format(h.first_to)
        end_utc = self._utc_of_format(int(fb[-1]))
        if b in self.references and a not in self.references:
            ref, station, value = b, a, -rel
            # A's pass up to the switch (from its last in-pass step, as _recalibrate anchors)
            first_f = max([h.from_start] + [f for f, _ in h.from_steps])
            last_utc = self._utc_of_format(h.last_from)
            # (a first format beyond the records kept reads as the newest: not after the end)
            valid = (min(self._utc_of_format(first_f), last_utc), last_utc)
        else:
            ref, station, value = a, b, rel
            # B's pass from the switch to its end (to its last format seen while it goes on)
            valid = (utc_h, self._utc_of_format(h.to_end if h.to_end is not None
                                                else int(fb[-1])))
        cal = StationDelayCalibration(stamp_utc_ns=stamp_ns(end_utc), reference_station=ref,
                                      station=station, utc_s=utc_h, relative_delay_s=value,
                                      sigma_s=sigma, n_samples=int(ta.size + tb.size),
                                      method=StationDelayCalibration.METHOD_HANDOVER,
                                      valid_from_utc_s=valid[0], valid_to_utc_s=valid[1])
        self.handovers_solved += 1
        self.last_handover_sigma_s = float(sigma)
        out: list[Emitted] = [(DELAYS_TOPIC, cal)]
        out += self._recalibrate(h, a, b, rel, sigma)
        out += self._chain(h, rel, sigma)
        return out

    def _chain(self, h: Handover, rel: float, sigma: float) -> list[Emitted]:
        """The hand-over joins the network; the passes no hand-over ties to a reference
        directly take the network's solution (:func:`network_delays`), chained through the
        other stations. A pass next to a reference keeps its own tie (each end of it from its
        own hand-over, so that a delay change at a pass end shows, as above)."""
        for key, partner in ((h.from_start, h.to_station), (h.first_to, h.from_station)):
            node = self.passes.get(key)
            if node is not None and partner in self.references:
                node.direct = True
        self.ties.append(HandoverTie(h.from_station, h.last_from, h.to_station, h.first_to,
                                     float(rel), float(sigma)))
        return self._solve_network()

    def _epochs(self, code: str) -> np.ndarray:
        """The first formats of station ``code``'s delay epochs (a node each): where a change
        of its delay was found, and, for a station that may be re-configured between passes
        (``reconfigured_stations``: Goldstone), every pass start. A reference has one."""
        if code in self.references:
            return np.empty(0, np.int64)
        starts = {c.first_format for c in self.delay_changes if c.station == code}
        if code in self.reconfigured:
            starts |= {k for k, p in self.passes.items() if p.station == code}
        return np.array(sorted(starts), np.int64)

    def _solve_network(self) -> list[Emitted]:
        """Solve the network of the hand-overs and in-pass delay steps kept (the revision
        horizon's): one node per station delay epoch, references fixed at 0; then re-publish
        the passes without a direct tie that it ties for the first time or whose solution
        moved by more than its formal error (each re-published block is a re-solve of its
        orbit downstream)."""
        epochs = {code: self._epochs(code) for code in self.table}

        # a reference is one delay epoch (taken as exact), but its true error is drawn anew
        # each pass: one fixed node per pass, so that the errors of what ties through two of
        # its passes are independent (the values are the same: every fixed node is 0)
        ref_passes = {code: np.array(sorted(k for k, p in self.passes.items()
                                            if p.station == code), np.int64)
                      for code in self.references}

        def node(code: str, f: int) -> tuple[str, int]:
            starts = ref_passes.get(code, epochs[code])
            k = int(np.searchsorted(starts, f, side="right")) - 1
            return code, int(starts[k]) if k >= 0 else -1

        edges = [(node(t.first_station, t.last_from), node(t.second_station, t.first_to),
                  t.relative_s, t.sigma_s) for t in self.ties]
        oldest = int(self.records[0].format_counter[0]) if self.records else 0
        edges += [(node(c.station, c.first_format - 1), node(c.station, c.first_format),
                   c.size_s, c.sigma_s) for c in self.delay_changes
                  if c.kind == "in_pass" and c.first_format >= oldest and c.sigma_s > 0]
        names = sorted({e[0] for e in edges} | {e[1] for e in edges})
        index = {n: i for i, n in enumerate(names)}
        delay, delay_sigma, tied = network_delays(
            len(names), np.array([index[e[0]] for e in edges], np.int64),
            np.array([index[e[1]] for e in edges], np.int64), np.array([e[2] for e in edges]),
            np.array([e[3] for e in edges]), np.array([n[0] in self.references for n in names]),
            np.array([self.reference_sigma.get(n[0], 0.0) for n in names]))
        out: list[Emitted] = []
        for p in sorted(self.passes.values(), key=lambda p: p.first_format):
            if p.direct or p.station in self.references:
                continue
            ends = epochs[p.station]
            last = p.last_format if p.last_format is not None else np.iinfo(np.int64).max
            cuts = [p.first_format] + [int(e) for e in ends if p.first_format < e <= last]
            for lo, hi in zip(cuts, cuts[1:] + [None]):
                i = index.get(node(p.station, lo))
                if i is None or not tied[i]:
                    continue    # no path to a reference: left as it is (uncalibrated)
                value, value_sigma = float(delay[i]), float(delay_sigma[i])
                before = self.network_applied.get((p.first_format, lo))
                if before is not None and abs(value - before[0]) <= value_sigma:
                    continue    # within its error of what was published: no revision for it
                self.network_applied[(p.first_format, lo)] = (value, value_sigma)
                f1 = p.last_format if hi is None else hi - 1
                # the epoch's correction is one value (its in-pass steps are epochs of their
                # own); set, not added: the pass' first formats may be beyond the horizon
                out += self._revise(p.station, lo, f1, value, True, value_sigma, absolute=True)
        return out

    def _utc_of_format(self, f: int) -> float:
        for rec in reversed(self.records):
            k = np.searchsorted(rec.format_counter, f)
            if k < len(rec.format_counter) and rec.format_counter[k] == f and rec.block is not None:
                return float(rec.block.utc_emit_s[k])
        block = self.records[-1].block
        assert block is not None   # every record is published when it is made
        return float(block.utc_emit_s[-1])

    def _applied(self, code: str, f: int) -> tuple[float, bool, float]:
        """Station ``code``'s correction at format ``f``: (value, calibrated, formal error)."""
        for rec in reversed(self.records):
            sel = np.flatnonzero((rec.station == code) & (rec.format_counter <= f))
            if sel.size:
                k = sel[-1]
                return (float(rec.correction[k]), bool(rec.calibrated[k]),
                        float(rec.correction_sigma[k]))
        return self.correction[code], self.calibrated[code], self.correction_sigma[code]

    def _recalibrate(self, h, a, b, rel, sigma) -> list[Emitted]:
        """Station re-calibration ("Delay Time Checks": Goldstone "re-calibrated ... relative to
        the much more reliable Odenwald and Perth timings"): the non-reference station's
        correction is set from the hand-over; where that differs from what was applied, the
        formats it concerns are corrected and their blocks published again. The correction's
        formal error is the hand-over's and the other station's in quadrature."""
        tol = max(3.0 * sigma, 1e-6)
        if b not in self.references:
            # start of B's pass: B's correction = A's (at the switch) + relative delay
            corr_a, cal_a, sigma_a = self._applied(a, h.last_from)
            corr_b, was_calibrated, _ = self._applied(b, h.first_to)
            delta = corr_a + rel - corr_b
            f1 = h.to_end if h.to_end is not None else None
            if not cal_a:
                return []   # A's own delay is not known: B keeps its own (published all the same)
            if abs(delta) > tol or not was_calibrated:
                if abs(delta) > self.config.delay_jump_threshold_s and was_calibrated:
                    self.delay_changes.append(DelayChange(b, h.first_to,
                                                          self._utc_of_format(h.first_to),
                                                          float(delta), "pass_start"))
                return self._revise(b, h.first_to, f1, delta, True,
                                    float(np.hypot(sigma, sigma_a)))
            return []
        if a not in self.references:
            # end of A's pass: A's correction = B's - relative delay
            corr_b, cal_b, sigma_b = self._applied(b, h.first_to)
            corr_a = self._applied(a, h.last_from)[0]
            delta = corr_b - rel - corr_a
            if abs(delta) <= tol and h.from_calibrated_start:
                return []
            anchor = h.from_start if not h.from_calibrated_start else \
                max([h.from_start] + [f for f, _ in h.from_steps])
            if abs(delta) > self.config.delay_jump_threshold_s:
                # an in-pass step the hand-over contradicts was a clock shift, not a delay
                match = [(f, s) for f, s in h.from_steps
                         if abs(s + delta) < self.config.delay_jump_threshold_s]
                if match and h.from_calibrated_start:
                    anchor = match[-1][0]
                    self.delay_changes = [c for c in self.delay_changes
                                          if not (c.station == a and c.first_format == anchor
                                                  and c.kind == "in_pass")]
                elif h.from_calibrated_start:
                    self.delay_changes.append(DelayChange(a, anchor, self._utc_of_format(anchor),
                                                          float(delta), "pass_end"))
            return self._revise(a, anchor, h.last_from, delta, cal_b,
                                float(np.hypot(sigma, sigma_b)))
        return []

    def _revise(self, code: str, f0: int, f1: int | None, delta: float,
                calibrated: bool, sigma_s: float, absolute: bool = False) -> list[Emitted]:
        """Add ``delta`` to the correction of station ``code`` in formats [f0, f1] (f1 None:
        from f0 on, and the station's running correction), or with ``absolute`` set it to
        ``delta``, its formal error now ``sigma_s``, re-publishing the blocks touched."""
        out: list[Emitted] = []
        if f1 is None or f1 >= self.station_last_format.get(code, -1):
            # the station's latest formats are revised: its running correction goes with them
            self.correction[code] = delta if absolute else self.correction[code] + delta
            if calibrated or not self.calibrated[code]:
                self.correction_sigma[code] = sigma_s
            self.calibrated[code] = calibrated or self.calibrated[code]
        for rec in self.records:
            hi = np.inf if f1 is None else f1
            sel = (rec.station == code) & (rec.format_counter >= f0) & (rec.format_counter <= hi)
            if not sel.any():
                continue
            rec.correction = np.where(sel, delta if absolute else rec.correction + delta,
                                      rec.correction)
            rec.correction_sigma = np.where(sel, sigma_s, rec.correction_sigma)
            rec.calibrated = np.where(sel, calibrated, rec.calibrated)
            rec.revision += 1
            self.revisions += 1
            out.append((TAGGED_TOPIC, self._publish(rec)))
        return out

    # -- output -----------------------------------------------------------------------
    def _publish(self, rec: _Record) -> TimeCorrectionBlock:
        utc, lt, low = self._geometry(rec.gst_utc_s, rec.reported_delay_s, rec.correction,
                                      rec.lockin.astype(float), rec.station)
        flags = (np.where(low, FLAG_BELOW_HORIZON, 0) | np.where(rec.outlier,
                                                                 FLAG_REJECTED_OUTLIER, 0)
                 | np.where(rec.calibrated, 0, FLAG_DELAY_UNCALIBRATED)).astype(np.uint8)
        # the stamp is where the solution's data ends: a first publication's own last format;
        # a revision's, the data that revised it (the newest block processed), one ns further
        # per block so that stamps increase in publication order (a bag in log-time order
        # then reads as it was published)
        own = stamp_ns(float(utc[-1]))
        rec.stamp_ns = own if rec.revision == 0 else self.last_stamp_ns + 1
        rec.stamp_ns = max(rec.stamp_ns, self.last_stamp_ns + 1)
        self.last_stamp_ns = rec.stamp_ns
        rec.block = TimeCorrectionBlock(
            stamp_utc_ns=rec.stamp_ns, format_counter=rec.format_counter,
            obt_ticks=rec.obt_ticks, utc_emit_s=utc, tt_s=emission_tt_s(utc), light_time_s=lt,
            delay_correction_s=rec.correction.copy(),
            delay_sigma_s=np.where(rec.calibrated, rec.correction_sigma, 0.0),
            lockin_seconds=rec.lockin,
            station=rec.station, flags=flags, revision=rec.revision)
        return rec.block

    def _trim(self) -> None:
        """Bounded memory: corrected blocks and ephemeris older than the revision horizon."""
        if not self.records:
            return
        newest = float(self.records[-1].gst_utc_s[-1])
        horizon = newest - self.config.revision_horizon_s
        while len(self.records) > 1 and float(self.records[0].gst_utc_s[-1]) < horizon:
            self.records.pop(0)
        self._trim_network(int(self.records[0].format_counter[0]))
        oldest = float(self.records[0].gst_utc_s[0]) - 2 * self.config.ephemeris_max_gap_s
        waiting = self.held.first()
        if waiting is not None:
            oldest = min(oldest, float(waiting.gst_utc_s[0]) - 600.0)
        k = max(int(np.searchsorted(self.eph_t, oldest)) - 2, 0)
        if k > 0:
            self.eph_t, self.eph_r, self.eph_v = self.eph_t[k:], self.eph_r[k:], self.eph_v[k:]

    def _trim_network(self, oldest_format: int) -> None:
        """The passes beyond the revision horizon, and the hand-overs that can no longer
        revise anything: beyond it, unless both stations are still in the delay epoch of the
        hand-over (a station whose delay has not changed since stays tied through it; the
        newest ``MAX_OPEN_TIES`` of those are kept)."""
        for k in [k for k, p in self.passes.items()
                  if p.last_format is not None and p.last_format < oldest_format]:
            del self.passes[k]
        self.network_applied = {k: v for k, v in self.network_applied.items()
                                if k[0] in self.passes}
        if not self.ties or self.ties[0].first_to >= oldest_format:
            return
        epochs = {code: self._epochs(code) for code in self.table}

        def is_open(code: str, f: int) -> bool:
            e = epochs[code]
            return not (e.size and int(np.searchsorted(e, f, side="right")) < e.size)

        old = [t for t in self.ties if t.first_to < oldest_format
               and is_open(t.first_station, t.last_from) and is_open(t.second_station, t.first_to)]
        self.ties = old[-self.MAX_OPEN_TIES:] + [t for t in self.ties
                                                  if t.first_to >= oldest_format]

    def status(self) -> dict[str, Any]:
        out: dict[str, Any] = {"formats": self.formats_done, "revisions": self.revisions,
                               "held_blocks": len(self.held),
                               "handovers_solved": self.handovers_solved,
                               "handovers_unsolved": self.handovers_unsolved,
                               "delay_changes": len(self.delay_changes)}
        handovers = self.handovers_solved + self.handovers_unsolved
        if handovers:
            out["handovers_unsolved_fraction"] = self.handovers_unsolved / handovers
        if self.last_handover_sigma_s is not None:
            out["handover_sigma_s"] = self.last_handover_sigma_s
        for code, n in sorted(self.lockins_per_station().items()):
            out[f"lockins.{code}"] = n
        return out
