"""On-board-time drift (seed section 8.2, "On-Board Time Drifts"), numpy/scipy only.

Per orbit (apogee to apogee, from ``/hipcal/orbit/events``) the offset TT_emit - OBT of the
tagged formats (``/hipcal/time/tagged``, the time tagging's corrected times) is fitted
against OBT by least squares with cubic B-splines "over undisturbed intervals": the fit is split at each discontinuity (a knot
of multiplicity degree + 1), found as a step in the residuals (as sharp as one format) or
near a ``heater_anomaly`` of ``/hipparcos/ops/events`` (at the report's time where it fell in
a gap of the data, where no step can be seen). The knot spacing is chosen per orbit
by generalised cross-validation, so it is as fine as the tag noise allows; the rate's step at
each perigee passage between the tags (the spacecraft heats up there within minutes, seed 8.2
Figure 8.7), which the smooth curve spreads, is in its covariance (:func:`kink_cover`). The clock drift is
the derivative. ``model: cubic`` is FAST's alternative: a third-order polynomial per orbit
(a spline with no interior knot); the residual rms of both is kept per orbit.

Streaming rules (DESIGN.md):

* deterministic: corrected blocks are taken in their stream's order, each only once the
  orbit events' watermark has passed it (or that stream ended), so the orbit boundaries known
  when an orbit closes never depend on how the two topics interleave;
* an orbit closes when the corrected stream has passed the end of its fit window by
  ``margin_s``; the window takes ``overlap_s`` of the neighbouring orbits' data, widened (up
  to ``max_overlap_s``) where it would end inside a stretch whose station delay is not
  calibrated, so that such a stretch's level is tied by calibrated formats on both sides
  (one side only: each orbit would bridge it from its own side, and two orbits disagree at
  their boundary by the difference of their bridges), and so that
  neighbouring solutions agree in value and rate at the boundary within their errors;
* rolling revisions: a corrected block that changes formats of an orbit already solved (a
  ``revision`` > 0 of the timetag node, e.g. a station delay revised at the next hand-over)
  re-solves that orbit and publishes it again with ``revision`` + 1 if the solution changed;
  a batch of revised blocks behind the watermark re-solves each orbit it touches once, when
  the batch ends (:meth:`ClockStage._take`), by the data alone;
* bounded memory: formats are kept only for the orbits still open plus
  ``revision_horizon_s``.

Station delay jump vs clock break (DESIGN.md): formats whose delay the timetag node has not
calibrated yet (flag bit 2) are left out until a revision calibrates them, and a step found
inside one station's pass that the next hand-over undoes (the next station continues the
curve from before the step) is a station delay change, not a clock break: those formats are
left out (counted), as the timetag node will re-calibrate them.

The corrected stream (``/hipcal/time/corrected``, the tagged one with the clock's bridged
delays in force applied) is :mod:`hipcal_ros.estimators.clock_corrected`'s; the spline fit
and its error terms are :mod:`hipcal_ros.estimators.clock_spline`'s, the station delay zero
points and bridges :mod:`hipcal_ros.estimators.clock_bridges`'. This module wires them.
"""
from __future__ import annotations

import dataclasses
import hashlib
from typing import Any

import numpy as np
import scipy.linalg
from scipy.interpolate import BSpline

from ..blocks import (
    FLAG_DELAY_UNCALIBRATED,
    FLAG_REJECTED_OUTLIER,
    ClockSolution,
    OrbitEvent,
    StationDelayCalibration,
    TimeCorrectionBlock,
    stamp_ns,
)
from ..clock_model import jump_rows, mean_rate_row, rate_from_slope, slope
from ..framework.windows import BufferedSamples, HoldQueue, OrbitWindows, Window
from ..mission.constants import OBT_TICK_HZ
from .base import Emitted, Limit, Stage, option
from .clock_bridges import anchored_rows, bridge_zero_points, delay_zero_points
from .clock_corrected import CorrectedStream
from .clock_spline import (
    DEGREE,
    Fit,
    fit_spline,
    gap_regions,
    gap_steps,
    gap_wander,
    gap_wander_level,
    kink_cover,
    knot_vector,
    locate_step,
    step_statistic,
    too_many_knots,
    transition_cover,
    transition_window,
)

TAGGED_TOPIC = "/hipcal/time/tagged"
CORRECTED_TOPIC = "/hipcal/time/corrected"
ORBIT_EVENTS_TOPIC = "/hipcal/orbit/events"
OPS_EVENTS_TOPIC = "/hipparcos/ops/events"
SOLUTION_TOPIC = "/hipcal/clock/solution"
BRIDGES_TOPIC = "/hipcal/clock/station_delays"

@dataclasses.dataclass
class ClockConfig:
    model: str = option("spline", "offset model per orbit: spline (knots from the data) or "
                        "cubic (FAST: third-order polynomial per orbit)",
                        choices=("spline", "cubic"))
    min_knot_spacing_s: float = option(900.0, "finest knot spacing tried by the cross-validation, "
                                       "s", min_value=60.0)
    max_knot_spacing_s: float = option(14400.0, "coarsest knot spacing tried (beyond it: no "
                                       "interior knot), s", min_value=60.0)
    overlap_s: float = option(3600.0, "data of each neighbouring orbit taken into an orbit's fit "
                              "(continuity at the boundary), s", min_value=0.0)
    max_overlap_s: float = option(28800.0, "widest overlap: a window that would end inside a "
                                  "stretch of uncalibrated delay is widened to take "
                                  "``overlap_s`` of calibrated formats beyond it, up to this, s",
                                  min_value=0.0)
    margin_s: float = option(600.0, "how far past the end of the fit window the corrected "
                             "stream must be before an orbit closes, s", min_value=0.0)
    outlier_sigma: float = option(5.0, "residuals beyond this many robust sigmas are rejected",
                                  min_value=2.0)
    outlier_fraction: float = option(0.05, "fraction of an orbit's tags rejected above which the "
                                     "solution is flagged QUALITY_OUTLIERS", min_value=0.0,
                                     max_value=1.0)
    step_window: int = option(12, "formats on each side of a candidate step (step detection)",
                              min_value=3)
    step_sigma: float = option(8.0, "step detection threshold in sigmas of the step statistic",
                               min_value=3.0)
    heater_step_sigma: float = option(5.0, "threshold near a reported heater anomaly, sigmas",
                                      min_value=3.0)
    heater_window_s: float = option(3600.0, "how far from a reported heater anomaly the lower "
                                    "threshold applies (reports give the minute or the day), s",
                                    min_value=0.0)
    heater_report_s: float = option(60.0, "how close to its reported time a heater anomaly "
                                    "happened (reports give the minute): where no format lies "
                                    "that close, the break is put in that gap of the data, s",
                                    min_value=0.0)
    min_break_s: float = option(0.0005, "smallest step taken as a discontinuity, s", min_value=0.0)
    break_guard_s: float = option(40.0, "formats this close to a break (the shift takes up to a "
                                  "minute) are left out of the fit, s", min_value=0.0)
    transition_max_s: float = option(90.0, "longest half-width of a heater shift's transition "
                                     "estimated from the tags beside a break (the shift takes "
                                     "about a minute): tags inside it are left out of the fit "
                                     "and the model's error there covers the shift, s",
                                     min_value=0.0)
    gap_min_s: float = option(120.0, "gaps of the data longer than this put the unknown "
                              "timing of the rate change inside them into the errors (seed "
                              "8.2: perigee heating), s", min_value=1.0)
    gap_wander_prior_per_s: float = option(3.1e-17, "a-priori level of the clock's wander "
                                           "in gaps of the data, counted as one gap in its "
                                           "estimate from the window's gaps (integrated "
                                           "random walk: rate change d over T of variance "
                                           "q T; seed 8.2: drift changes 'as much as 1e-6 "
                                           "over less than an hour', taken as 3 sigma over "
                                           "3600 s), 1/s", min_value=0.0)
    perigee_kinks: bool = option(True, "the rate's step at each perigee passage "
                                 "(/hipcal/orbit/events) in the formal errors: it changes "
                                 "there within minutes (seed 8.2, Figure 8.7: the spacecraft "
                                 "heats up during a perigee passage), mostly in a gap of the "
                                 "data, where the smooth curve spreads it (kink_cover)")
    perigee_kink_sigma: float = option(3.3e-7, "prior on the rate's step at a perigee, in "
                                       "the fit with a kink there that sizes it (seed 8.2: "
                                       "drift changes 'as much as 1e-6 over less than an "
                                       "hour', taken as 3 sigma): where one side's level is "
                                       "free (a stretch of uncalibrated delay) the data "
                                       "hardly fix it", min_value=1e-12)
    curvature_sigma_per_s: float = option(3e-10, "prior on the offset's second derivative (rate "
                                          "change per s; seed: 1e-6 in under an hour), bridges "
                                          "gaps with honest errors, 1/s", min_value=1e-15)
    uncalibrated_sigma_s: float = option(0.1, "prior on the zero point of a stretch whose station "
                                         "delay is not calibrated yet (flag bit 2), s",
                                         min_value=1e-6)
    diag_max_rms_residual_s: float = option(0.0005, "/diagnostics WARN when the last orbit's "
                                            "spline residual rms is above this, s (a tag noise "
                                            "of 0.2 ms fits to ~0.2 ms)", min_value=0.0)
    min_tags: int = option(100, "fewest usable tags in an orbit before it is flagged "
                           "QUALITY_FEW_TAGS", min_value=1)
    revision_horizon_s: float = option(86400.0, "how long solved orbits stay open to revision by "
                                       "revised corrected times, s", min_value=0.0)
    max_breaks: int = option(10, "most discontinuities looked for in one orbit", min_value=0)
    bridge_max_sigma_s: float = option(0.002, "a stretch of uncalibrated delay whose fitted zero "
                                       "point is known to better than this is published as a "
                                       "bridged station delay (/hipcal/clock/station_delays), s",
                                       min_value=0.0)


# -- the stage ------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _Selection:
    """The rows one window fits (:meth:`ClockStage._select_rows`)."""

    sel: np.ndarray              # indices into the rows held
    own: np.ndarray              # of those, the orbit's own (not the overlap)
    n_own_total: int             # the orbit's own rows before any was left out
    counts: dict[str, int]       # rows left out, by reason
    quality: int                 # ClockSolution quality bits found so far
    reset_before: bool           # an OBT counter reset before the rows kept
    reset_after: bool            # ... after them


@dataclasses.dataclass(frozen=True)
class _FitData:
    """What the fit of one window works on (:meth:`ClockStage._fit_data`)."""

    x: np.ndarray                # OBT s
    y: np.ndarray                # TT_emit - OBT less y0, s
    y0: float                    # the reference taken off (the median, to the ms), s
    utc: np.ndarray              # emission UTC, s
    stations: np.ndarray
    zeros: tuple[np.ndarray, np.ndarray]   # zero point id per row, prior per id
    span_lo: float               # OBT s at the orbit's start (the solution's span)
    span_hi: float               # ... at its end
    lo: float                    # the fit's domain, OBT s
    hi: float
    heaters: np.ndarray          # reported heater anomalies near the rows, UTC s
    quality: int                 # quality bits found (a single station)
    kinks: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    # perigee passages inside the fit's domain, OBT s (knots of multiplicity 3)


@dataclasses.dataclass(frozen=True)
class _Breaks:
    """The spline after breaks, delay steps and outliers were found
    (:meth:`ClockStage._find_breaks`)."""

    fit: Fit
    breaks: list[float]          # OBT s
    used: np.ndarray             # not an outlier
    guard: np.ndarray            # too close to a break
    delay_excluded: np.ndarray   # in a station delay step's stretch
    transitions: tuple = ()      # (break, t0, t1, size) of each break's estimated transition

    @property
    def fitted(self) -> np.ndarray:
        return self.used & ~self.guard & ~self.delay_excluded


#: the columns of the corrected formats the stage keeps (framework.windows.Samples)
_ROWS = {"fc": np.int64, "obt": np.int64, "utc": np.float64, "tt": np.float64,
         "flags": np.uint8, "delay_sigma": np.float64, "station": object,
         "correction": np.float64}


class ClockStage(Stage):
    """OBT drift per orbit (see the module docstring). The orbit windows, their overlap and
    widening, late formats, revisions and trimming are :mod:`hipcal_ros.framework.windows`'s
    (on the UTC axis of the corrected formats); the fit of one window is :meth:`_solve`."""

    name = "clock"
    inputs = (TAGGED_TOPIC, ORBIT_EVENTS_TOPIC, OPS_EVENTS_TOPIC)
    outputs = (SOLUTION_TOPIC, BRIDGES_TOPIC, CORRECTED_TOPIC)
    Config = ClockConfig
    FIT_MEMO = 32      # fits kept for a re-solve of the same rows (_fit)
    limits = (Limit("last_rms_spline_s", "residual rms of the last orbit's spline",
                    above="diag_max_rms_residual_s", unit="us", scale=1e6),)

    def __init__(self, config: ClockConfig, report=None):
        super().__init__(config, report)
        # tagged blocks (as fitted, as received) held until the orbit events' watermark
        # passes them
        self.held: HoldQueue[tuple[TimeCorrectionBlock, TimeCorrectionBlock]] = HoldQueue()
        self.events_watermark = -np.inf
        self.events_ended = False
        # FAST's cubic is an orbit's polynomial: its window is never widened
        self.windows: OrbitWindows[ClockSolution] = OrbitWindows(
            overlap=config.overlap_s, margin=config.margin_s,
            horizon=config.revision_horizon_s, max_overlap=config.max_overlap_s,
            widen=None if config.model == "cubic" else self._overlap)
        self.rows = BufferedSamples(_ROWS, key="fc", time="utc")   # formats kept, by counter
        # solved orbits a batch of revised blocks touched, re-solved when it ends (_take)
        self.pending: dict[int, Window] = {}
        self.resolves_deferred_batches = 0
        self.heater_utc_s: list[float] = []
        self.perigee_utc_s: list[float] = []    # perigee passages (orbit events), UTC s
        self.solutions_published = 0
        self.breaks_found = 0
        self.delay_steps = 0
        self.rms_by_orbit: dict[int, tuple[float, float, float]] = {}   # spline, cubic, T_ecl
        self.last: dict[str, Any] = {}
        # the bridged station delays of the window _solve fitted last, published with it
        self._bridges: list[StationDelayCalibration] = []
        self.bridges_published = 0
        self._fits: dict[bytes, Fit] = {}    # the last FIT_MEMO fits by their inputs (_fit)
        # the corrected stream: the tagged blocks and the bridges in force
        self.corrected = CorrectedStream(self.windows, self.reject, CORRECTED_TOPIC)

    @property
    def revisions(self) -> int:
        return self.windows.revisions

    @property
    def late_formats(self) -> int:
        return self.windows.late

    # -- input ------------------------------------------------------------------------------
    def on_block(self, topic: str, block) -> list[Emitted]:
        if topic == ORBIT_EVENTS_TOPIC:
            self._add_event(block)
        elif topic == OPS_EVENTS_TOPIC:
            if block.kind == "heater_anomaly" and np.isfinite(block.utc_s):
                # the orbits awaiting a re-solve are solved with the reports known so far,
                # as they were when each was re-solved per revised block
                out = self._resolve_pending()
                self.heater_utc_s.append(float(block.utc_s))
                self.heater_utc_s.sort()
                return out
            return []
        else:
            self._screen_and_hold(block)
        return self._process_ready()

    def on_end(self) -> list[Emitted]:
        self.events_ended = True
        out = self._process_ready()
        out += self._resolve_pending()
        out += self._close(final=True)
        out += self.corrected.release(final=True)
        return out

    def _add_event(self, event: OrbitEvent) -> None:
        self.events_watermark = max(self.events_watermark, float(event.utc_s))
        if event.kind == "perigee" and np.isfinite(event.utc_s):
            self.perigee_utc_s.append(float(event.utc_s))
            self.perigee_utc_s.sort()
            return
        if event.kind != "apogee":
            return
        # the boundary's payload: T_ecl of the orbit the apogee ends
        if not self.windows.add_boundary(int(event.orbit), float(event.utc_s),
                                         float(event.eclipse_s)):
            self.reject("event_not_increasing", f"apogee of orbit {event.orbit} after orbit "
                        f"{self.windows.boundaries[-1][0]}")

    def _screen_and_hold(self, block: TimeCorrectionBlock) -> None:
        if len(block) == 0:
            return
        tagged = block
        ok = np.isfinite(block.tt_s) & np.isfinite(block.utc_emit_s)
        if (~ok).any():
            self.reject("nan_values", f"{int((~ok).sum())} corrected format(s) with NaN/inf",
                        int((~ok).sum()))
            if not ok.any():
                return
            block = block.select(ok)
        self.held.hold((block, tagged), until=float(block.utc_emit_s.max()))

    def _process_ready(self) -> list[Emitted]:
        out: list[Emitted] = []
        for block, tagged in self.held.release(self.events_watermark, self.events_ended):
            out += self._take(block)
            out += self.corrected.take(tagged, block, in_batch=bool(self.pending))
        return out

    def _take(self, block: TimeCorrectionBlock) -> list[Emitted]:
        utc = block.utc_emit_s.astype(float)
        # a revised block behind the watermark continues a batch of revisions (the timetag
        # node publishes a hand-over's re-calibrated blocks one after the other): the orbits
        # it touches are re-solved once, when the batch ends (the next block that is new data
        # or moves the watermark, a heater report, or the end), not once per block. Nothing
        # else changes their rows or reach in between, so the solution is the one the last
        # per-block re-solve would have given; only intermediate revisions of an orbit that
        # several blocks of one batch touch are not published.
        batch = block.revision > 0 and float(utc.max()) <= self.windows.watermark
        out: list[Emitted] = [] if batch else self._resolve_pending()
        # an orbit already solved whose fit these formats fall in: re-solve it (a revision)
        # (a revision may calibrate a stretch and so move a window's ends: within the widest)
        dirty = self.windows.affected(utc, revised=block.revision > 0)
        keep_from = self.windows.keep_from()
        old = utc < keep_from
        if old.any():
            self.reject("revision_too_late", f"{int(old.sum())} format(s) revised after their "
                        "orbit left the revision horizon", int(old.sum()))
        self.rows.merge({"fc": block.format_counter, "obt": block.obt_ticks, "utc": utc,
                         "tt": block.tt_s, "flags": block.flags,
                         "delay_sigma": block.delay_sigma_s, "station": block.station,
                         "correction": block.delay_correction_s},
                        block.revision)
        self.windows.advance(float(utc.max()))
        if batch:
            for o in dirty:     # kept in the order of their last touch, as published before
                self.pending.pop(o.orbit, None)
                self.pending[o.orbit] = o
            if self.windows.due():
                # a revision that narrows an open window's reach closes it: the batch's
                # re-solves come first, as they did block by block
                out += self._resolve_pending()
                out += self._close(final=False)
                out += self.corrected.release(final=False)
            self._trim()
            return out
        for o in dirty:
            if self.windows.revisable(o, keep_from):
                out += self._publish(o, self._solve(o))
        out += self._close(final=False)
        out += self.corrected.release(final=False)
        self._trim()
        return out

    def _resolve_pending(self) -> list[Emitted]:
        """Re-solve the orbits a batch of revised blocks touched, each once, in the order
        of the last block that touched each."""
        if not self.pending:
            return []
        keep_from = self.windows.keep_from()
        out: list[Emitted] = []
        for o in self.pending.values():
            if self.windows.revisable(o, keep_from):
                out += self._publish(o, self._solve(o))
        self.pending.clear()
        out += self.corrected.flush()    # those the new bridges did not re-publish
        self.resolves_deferred_batches += 1
        return out

    def _trim(self) -> None:
        if self.windows.closed_through is None:
            return
        self.corrected.trim()
        self.windows.trim()
        self.rows.trim_before(self.windows.keep_from())
        if self.rows.size:   # perigees before every row kept are in no window again
            first = float(self.rows["utc"][0]) - self.config.max_overlap_s
            self.perigee_utc_s = [p for p in self.perigee_utc_s if p >= first]

    def _overlap(self, edge_utc_s: float, direction: int) -> float:
        """The widening rule of the windows (``OrbitWindows.widen``): how far beyond an
        orbit's edge (``direction`` +1: after its end, -1: before its start) the fit window
        reaches: ``overlap_s``, or, when the formats there belong to a stretch of uncalibrated
        delay, to ``overlap_s`` past the first calibrated format beyond that stretch
        (``max_overlap_s`` at most; that much while none has come)."""
        cfg = self.config
        reach = max(cfg.overlap_s, cfg.max_overlap_s)
        flags, t = self.rows["flags"], self.rows["utc"]
        # the overlap_s next to the edge, as the fit window's [lo, hi) cuts it, and beyond;
        # utc is sorted, so both are index ranges (the masks of every row held were 10 % of
        # the clock's time)
        base = edge_utc_s + direction * cfg.overlap_s
        lo, hi = (edge_utc_s, base) if direction > 0 else (base, edge_utc_s)
        i_lo, i_hi = np.searchsorted(t, [lo, hi], side="left").tolist()
        near = flags[i_lo:i_hi]
        usable = np.flatnonzero((near & FLAG_REJECTED_OUTLIER) == 0)
        if not usable.size:
            return cfg.overlap_s
        # the usable format of the stretch farthest out from the edge
        last = int(near[usable[-1] if direction > 0 else usable[0]])
        if (last & FLAG_DELAY_UNCALIBRATED) == 0:
            return cfg.overlap_s
        far = slice(i_hi, None) if direction > 0 else slice(None, i_lo)
        bad = FLAG_REJECTED_OUTLIER | FLAG_DELAY_UNCALIBRATED
        beyond = np.flatnonzero((flags[far] & bad) == 0)
        if not beyond.size:
            return reach
        first = (i_hi + int(beyond[0])) if direction > 0 else int(beyond[-1])
        return float(min(reach, abs(t[first] - edge_utc_s) + cfg.overlap_s))

    # -- orbits -------------------------------------------------------------------------------
    def _has_data(self, w: Window) -> bool:
        """Is there an orbit to report: formats before the first apogee (the window before
        it), formats after the last (the last window, at the end)?"""
        t = self.rows["utc"]
        if w.start is None:
            return bool((t < (w.end if w.end is not None else np.inf)).any())
        if w.end is None:
            return bool((t >= w.start).any())
        return True

    def _close(self, final: bool) -> list[Emitted]:
        if final and not self.windows.boundaries and self.rows.size:
            # no apogee at all: the data are one orbit of unknown number
            w = Window(0, None, None)
            self.windows.closed_through = 0
            return self._publish(w, self._solve(w))
        out: list[Emitted] = []
        for w in self.windows.closing(final, self._has_data):
            out += self._publish(w, self._solve(w))
        return out

    def _publish(self, o: Window, solution: ClockSolution) -> list[Emitted]:
        bridges, self._bridges = self._bridges, []
        published = self.windows.record(o.orbit, o, solution, _same)
        if published is None:
            return []   # a re-solve that changed nothing
        self.solutions_published += 1
        out: list[Emitted] = [(SOLUTION_TOPIC, published)]
        # the orbit's bridges go out with each revision of its solution, carrying its orbit
        # and revision: a later revision's set supersedes the earlier ones whole
        for b in bridges:
            out.append((BRIDGES_TOPIC, dataclasses.replace(
                b, stamp_utc_ns=published.stamp_utc_ns, orbit=int(published.orbit),
                revision=int(published.revision))))
        self.bridges_published += len(bridges)
        # the corrected blocks these bridges (or those they replace) reach
        out += self.corrected.bridges_changed(int(o.orbit),
                                              [b for t, b in out if t == BRIDGES_TOPIC])
        return out

    # -- one orbit's fit ------------------------------------------------------------------------
    def _solve(self, o: Window) -> ClockSolution:
        """One window's solution: the rows it takes (:meth:`_select_rows`), their offsets
        and span (:meth:`_fit_data`), breaks and outliers with the spline
        (:meth:`_find_breaks`), both models' rms and the published model's covariance
        (:meth:`_covariance`), and the message (:meth:`_solution`). Counts and the
        diagnostics are taken from an orbit's first solution only (a revision re-counts
        nothing)."""
        first = o.orbit not in self.windows.solved
        self._bridges = []
        pick = self._select_rows(o)
        watermark = self.windows.watermark
        stamp = stamp_ns(watermark if np.isfinite(watermark) else 0.0)
        if pick.own.sum() < DEGREE + 1:
            quality = pick.quality | ClockSolution.QUALITY_NO_DATA
            if pick.own.any():
                quality |= ClockSolution.QUALITY_FEW_TAGS
            if first:
                self._count(pick.counts)
            return self._empty(o, stamp, pick.n_own_total, quality)
        data = self._fit_data(o, pick)
        found = self._find_breaks(data, first)
        own = pick.own
        counts = dict(pick.counts)
        counts["break_transition"] = int((found.guard & own).sum())
        counts["station_delay_step"] = int((found.delay_excluded & own).sum())
        fitted = found.fitted
        counts["outlier"] = int((~found.used & ~found.guard & ~found.delay_excluded
                                 & own).sum())
        fit, rms, covariance = self._covariance(o, data, found, own)
        # the bridges' zero points are read in the fitted basis: the published spline's has
        # knots inserted in the gaps (gap_wander), the same curve in more coefficients
        self._bridges = self._bridge_delays(o, pick, data, found,
                                            fit if self.config.model == "cubic" else found.fit)
        n_used = int((fitted & own).sum())
        n_rejected = sum(counts.values())
        quality = pick.quality | data.quality
        if n_used < self.config.min_tags:
            quality |= ClockSolution.QUALITY_FEW_TAGS
        if n_rejected > self.config.outlier_fraction * max(pick.n_own_total, 1):
            quality |= ClockSolution.QUALITY_OUTLIERS
        if first:
            self._count(counts)
            self.breaks_found += sum(1 for b in found.breaks
                                     if data.span_lo <= b < data.span_hi)
        solution = self._solution(o, data, fit, found.breaks, covariance, stamp,
                                  rms[self.config.model], n_used, n_rejected, quality)
        self.rms_by_orbit[o.orbit] = (rms["spline"], rms["cubic"], o.payload or 0.0)
        while len(self.rms_by_orbit) > 1000:
            del self.rms_by_orbit[min(self.rms_by_orbit)]
        self.last = {"orbit": o.orbit, "rms_spline_s": rms["spline"], "rms_cubic_s": rms["cubic"],
                     "knot_spacing_s": fit.spacing_s or 0.0, "n_used": n_used,
                     "n_rejected": n_rejected, "quality": quality,
                     "breaks": int(solution.break_obt_s.size)}
        return solution

    def _select_rows(self, o: Window) -> _Selection:
        """The rows window ``o`` fits: those in its reach, less the timetag's outliers and,
        across an OBT counter reset, the side with fewer of the orbit's own formats (never
        fitted across)."""
        rows = self.rows
        counts: dict[str, int] = {}
        quality = 0
        own_all = o.own(rows["utc"])
        idx = np.flatnonzero(self.windows.in_reach(o, rows["utc"]))
        hit = (rows["flags"][idx] & FLAG_REJECTED_OUTLIER) != 0
        counts["timetag_outlier"] = int((hit & own_all[idx]).sum())
        usable = ~hit
        # an OBT counter reset: OBT goes back while formats go on; never fit across it
        obt = rows["obt"][idx]
        back = np.flatnonzero(obt[1:] < obt[:-1]) + 1
        reset_before = reset_after = False
        if back.size:
            quality |= ClockSolution.QUALITY_COUNTER_RESET
            seg_id = np.searchsorted(back, np.arange(idx.size), side="right")
            own_counts = np.bincount(seg_id[usable & own_all[idx]], minlength=back.size + 1)
            keep_seg = int(np.argmax(own_counts))
            reset_before, reset_after = keep_seg > 0, keep_seg < back.size
            other = seg_id != keep_seg
            counts["counter_reset"] = int((other & usable & own_all[idx]).sum())
            usable &= ~other
        sel = idx[usable]
        return _Selection(sel, own_all[sel], int(own_all.sum()), counts, quality,
                          reset_before, reset_after)

    def _fit_data(self, o: Window, pick: _Selection) -> _FitData:
        """The offsets TT_emit - OBT of the rows picked, their zero points, the span (OBT at
        the orbit's boundaries) and the heater anomalies near them."""
        cfg = self.config
        rows, sel, own = self.rows, pick.sel, pick.own
        x = rows["obt"][sel] / OBT_TICK_HZ
        y_full = rows["tt"][sel] - x
        y0 = float(np.round(np.median(y_full), 3))
        utc = rows["utc"][sel]
        stations = rows["station"][sel]
        zeros = delay_zero_points(
            rows["fc"][sel], stations, (rows["flags"][sel] & FLAG_DELAY_UNCALIBRATED) != 0,
            rows["delay_sigma"][sel], cfg.uncalibrated_sigma_s)
        quality = 0
        if len(set(stations[own].tolist())) < 2:
            quality |= ClockSolution.QUALITY_SINGLE_STATION
        # the span: OBT at the orbit's boundaries (from the formats' own UTC/OBT pairs)
        span_lo = x[own][0] if o.start is None else self._obt_at(o.start, utc, x)
        span_hi = x[own][-1] if o.end is None else self._obt_at(o.end, utc, x)
        # the counter's values on the other side of a reset never existed on this side
        if pick.reset_before:
            span_lo = max(span_lo, x[0])
        if pick.reset_after:
            span_hi = min(span_hi, x[-1])
        heaters = np.array([h for h in self.heater_utc_s if utc[0] - cfg.heater_window_s <= h
                            <= utc[-1] + cfg.heater_window_s])
        lo, hi = min(span_lo, x[0]), max(span_hi, x[-1])
        kinks: np.ndarray = np.zeros(0)
        if cfg.perigee_kinks and cfg.model == "spline":
            kinks = np.array([self._obt_at(p, utc, x) for p in self.perigee_utc_s
                              if utc[0] - cfg.max_overlap_s <= p <= utc[-1] + cfg.max_overlap_s])
            # only between tags: beyond the data a kink's slope were free (the wander of
            # the ends, gap_regions, covers the rate's change there)
            kinks = kinks[(kinks > x[0]) & (kinks < x[-1])]
        return _FitData(x, y_full - y0, y0, utc, stations, zeros, span_lo, span_hi,
                        lo, hi, heaters, quality, kinks)

    def _find_breaks(self, d: _FitData, first: bool) -> _Breaks:
        """Seed 8.2's undisturbed intervals: breaks (reported heater anomalies in gaps, then
        steps in the spline's residuals, most significant first), station delay steps (left
        out) and outliers, the spline refitted after each, its knot spacing chosen again
        after a new break and once converged."""
        cfg = self.config
        x = d.x
        used = np.ones(x.size, bool)
        breaks = self._breaks_in_gaps(x, d.utc, d.heaters)
        delay_excluded = np.zeros(x.size, bool)
        guard = np.zeros(x.size, bool)
        for b in breaks:
            guard |= np.abs(x - b) < cfg.break_guard_s
        fit = None
        transitions: list = []
        transitions_for: list = []
        spacing: Any = "select"     # chosen again after a new break and once converged
        for _ in range(4 * cfg.max_breaks + 12):
            # breaks and outliers are found with the spline, whichever model is published
            fit = self._select_fit(x, d.y, used & ~guard & ~delay_excluded, d.lo, d.hi, breaks,
                                   "spline", d.zeros, spacing)
            selected = spacing == "select"
            spacing = fit.spacing_s
            r = fit.residuals
            candidate = self._find_step(x, d.utc, r, used & ~guard & ~delay_excluded,
                                        d.heaters, d.stations)
            if candidate is not None and len(breaks) < cfg.max_breaks:
                split, size, kind_is_delay, stretch = candidate
                if kind_is_delay:
                    delay_excluded |= stretch
                    if first:
                        self.delay_steps += 1
                else:
                    b = 0.5 * (x[split - 1] + x[split])
                    breaks = sorted(breaks + [b])
                    guard |= np.abs(x - b) < cfg.break_guard_s
                used[:] = True
                spacing = "select"
                continue
            sigma = 1.4826 * np.median(np.abs(r[used & ~guard & ~delay_excluded]))
            new_used = np.abs(r) <= cfg.outlier_sigma * max(sigma, 1e-9)
            if np.array_equal(new_used, used):
                if selected:
                    if not breaks or transitions_for == breaks:
                        break
                    # each break's transition from the tags beside it: those inside it
                    # are left out (a guard of fixed width had kept some of a slow shift)
                    transitions_for = list(breaks)
                    transitions = self._transitions(x, fit, breaks)
                    grown = guard.copy()
                    for _, t0, t1, _ in transitions:
                        grown |= (x > t0) & (x < t1)
                    if np.array_equal(grown, guard):
                        break
                    guard = grown
                spacing = "select"     # converged: is the spacing still the best one?
                continue
            used = new_used
        assert fit is not None
        if breaks and transitions_for != breaks:
            transitions = self._transitions(x, fit, breaks)
        return _Breaks(fit, breaks, used, guard, delay_excluded,
                       tuple(t for t in transitions if t[0] in breaks))

    def _transitions(self, x, fit: Fit, breaks) -> list[tuple[float, float, float, float]]:
        """(break, t0, t1, size) of each break's transition (:func:`transition_window`)."""
        sizes = jump_rows(fit.knots, DEGREE, np.asarray(breaks, float)) @ fit.coefficients
        return [(float(b),) + transition_window(x, fit.residuals, b, float(v),
                                                self.config.transition_max_s) + (float(v),)
                for b, v in zip(breaks, sizes)]

    def _covariance(self, o: Window, d: _FitData, found: _Breaks, own: np.ndarray
                    ) -> tuple[Fit, dict[str, float], np.ndarray]:
        """(the published model's fit, both models' rms, its covariance). The rms of both
        is kept for the diagnostics (seed: FAST's cubic vs NDAC's splines), the cubic over
        the orbit and overlap_s only, as FAST fitted it. The covariance is the exact one (with
        the zero points eliminated the information is dense, and a band of it would claim a
        level the uncalibrated stretches do not give), plus the smoothing bias as one
        systematic term (the cross-validation's spacing leaves a bias that the noise alone
        does not hold) and the gaps' rate changes."""
        cfg = self.config
        x, y, fitted = d.x, d.y, found.fitted
        standard = self.windows.in_reach(o, d.utc, "standard")
        c_lo = min(d.span_lo, x[standard][0]) if standard.any() else d.lo
        c_hi = max(d.span_hi, x[standard][-1]) if standard.any() else d.hi
        cubic = self._select_fit(x[standard], y[standard], fitted[standard], c_lo, c_hi,
                                 [b for b in found.breaks if c_lo < b < c_hi], "cubic",
                                 (d.zeros[0][standard], d.zeros[1]))
        fit = found.fit
        rms = {"spline": _rms(fit.residuals[fitted & own]),
               "cubic": _rms(cubic.residuals[(fitted & own)[standard]])}
        gap_cov: Any = 0.0
        if cfg.model == "cubic":
            fit = cubic
            bias = np.zeros(fit.coefficients.size)
        else:
            bias = self._smoothing_bias(fit, x, y, fitted, d.lo, d.hi, found.breaks, d.zeros)
            steps, step_sigma = gap_steps(x, fitted, fit, found.breaks, cfg.gap_min_s)
            if step_sigma.size:
                # the curve's error were the truth to step by one in a gap: what the fit makes
                # of that step less the step, at the tags used, in the curve's basis
                basis = BSpline.design_matrix(x[fitted], fit.knots, DEGREE).toarray()
                proj, *_ = np.linalg.lstsq(basis, steps[:, fitted].T, rcond=None)
                dd = fit.respond(steps) - proj.T
                gap_cov = (dd * step_sigma[:, None] ** 2).T @ dd
        covariance = scipy.linalg.inv(fit.information) + np.outer(bias, bias) + gap_cov
        if cfg.model != "cubic":
            # the clock's wander where no tag is (between passes, beyond the data): knots
            # inserted there (the same curve) carry it, so that the formal error at an
            # untagged OBT grows with its distance from the data
            knots, coefficients, covariance = gap_wander(
                fit, covariance, x, fitted, anchored_rows(d.zeros), found.breaks, cfg.gap_min_s,
                cfg.gap_wander_prior_per_s)
            if d.kinks.size:
                # a perigee's rate step the smooth curve spreads: the data's own size of it
                # from the curve fitted with a kink there (same spacing), the smooth fit's
                # error for such a step carried in the covariance
                kinked = self._fit(x, y, fitted, knot_vector(
                    d.lo, d.hi, np.asarray(found.breaks, float), fit.spacing_s,
                    kinks_s=d.kinks), fit.spacing_s, d.zeros[0], d.zeros[1])
                knots, coefficients, covariance = kink_cover(fit, knots, coefficients,
                                                             covariance, x, kinked)
            # a heater shift's transition: the step's error there covers the shift; the
            # break's size keeps the error of the step itself
            knots, coefficients, covariance, cover = transition_cover(
                knots, coefficients, covariance, found.transitions)
            fit = dataclasses.replace(fit, knots=knots, coefficients=coefficients,
                                      break_covariance=covariance)
            covariance = covariance + cover
        return fit, rms, covariance

    def _solution(self, o: Window, d: _FitData, fit: Fit, breaks: list[float],
                  covariance: np.ndarray, stamp: int, rms_s: float, n_used: int,
                  n_rejected: int, quality: int) -> ClockSolution:
        """The ClockSolution of a fit: the curve (its reference added back), each break in
        the orbit's span with its size and error (value just after less just before), the
        rates over the span (away from the breaks) and the mean rate's error."""
        span_lo, span_hi = d.span_lo, d.span_hi
        coefficients = fit.coefficients + d.y0
        brk = np.array([b for b in breaks if span_lo <= b < span_hi])
        jumps = jump_rows(fit.knots, DEGREE, brk)
        size = jumps @ coefficients
        grid = np.linspace(span_lo, span_hi, max(2, int((span_hi - span_lo) / 60.0)))
        if brk.size:
            grid = grid[np.min(np.abs(grid[:, None] - brk[None, :]), axis=1) > 1.0]
        rates = rate_from_slope(slope(fit.knots, coefficients, DEGREE,
                                       np.clip(grid, fit.knots[0], fit.knots[-1])))
        rates = rates[np.isfinite(rates)]
        covariance_diag = np.diag(covariance)
        c_size = covariance if fit.break_covariance is None else fit.break_covariance
        size_sigma = np.sqrt(np.maximum(np.einsum("bn,nk,bk->b", jumps, c_size, jumps), 0))
        g = mean_rate_row(fit.knots, DEGREE, span_lo, span_hi, brk)
        mean_rate_sigma = float(np.sqrt(max(g @ covariance @ g, 0.0)))
        return ClockSolution(
            stamp_utc_ns=stamp, orbit=int(o.orbit),
            obt_start_ticks=int(np.ceil(span_lo * OBT_TICK_HZ)),
            obt_end_ticks=int(np.floor(span_hi * OBT_TICK_HZ)), model=self.config.model,
            degree=DEGREE, knots_obt_s=fit.knots, coefficients=coefficients,
            coefficient_sigma_s=np.sqrt(np.maximum(covariance_diag, 0.0)),
            information_band=np.zeros(0),
            covariance_s2=covariance[np.triu_indices(covariance.shape[0])],
            mean_rate=float(np.mean(rates)) if rates.size else 0.0,
            mean_rate_sigma=mean_rate_sigma,
            min_rate=float(np.min(rates)) if rates.size else 0.0,
            max_rate=float(np.max(rates)) if rates.size else 0.0,
            rms_residual_s=rms_s, n_used=n_used, n_rejected=int(n_rejected), revision=0,
            break_obt_s=brk, break_size_s=np.asarray(size, float),
            break_size_sigma_s=size_sigma, quality=int(quality))

    @staticmethod
    def _obt_at(utc_s: float, utc: np.ndarray, obt_s: np.ndarray) -> float:
        """OBT s at a UTC instant from the formats' pairs (the difference varies slowly, so
        holding it constant beyond the data's ends is good to the rate times the gap)."""
        return float(utc_s + np.interp(utc_s, utc, obt_s - utc))

    def _select_fit(self, x, y, used, lo, hi, breaks, model: str, zeros,
                    spacing: Any = "select") -> Fit:
        """The fit of ``model``; for a spline the knot spacing with the least generalised
        cross-validation score among spacings a factor sqrt(2) apart (or ``spacing``).
        ``zeros``: (zero point id per tag, prior per id), :func:`delay_zero_points`."""
        cfg = self.config
        b = np.asarray(breaks, float)
        zero_id, zero_sigma = zeros
        if model == "cubic":
            return self._fit(x, y, used, knot_vector(lo, hi, b, None), None, zero_id,
                             zero_sigma)
        spacings: list[float | None] = [None]
        h = cfg.max_knot_spacing_s
        while h >= cfg.min_knot_spacing_s * 0.999:
            spacings.append(h)
            h /= np.sqrt(2.0)
        if spacing != "select":
            spacings = [spacing]
        best = None
        for h in spacings:
            knots = knot_vector(lo, hi, b, h)
            if too_many_knots(knots, used):
                continue
            f = self._fit(x, y, used, knots, h, zero_id, zero_sigma)
            if best is None or f.gcv < best.gcv:
                best = f
        assert best is not None
        return best

    def _fit(self, x, y, used, knots, spacing_s, zero_id, zero_sigma) -> Fit:
        """:func:`fit_spline` of these inputs, or the fit made of the very same inputs
        (bytes) among the last ``FIT_MEMO`` ones: an orbit re-solved for a revision that
        left its rows as they were (a revised block of a neighbour's overlap, a heater
        report far from it) repeats every fit of its search (30 % of the fits of a 2-day
        run). The fit is a function of its inputs alone, so it is the same to the bit; each
        caller gets its own arrays."""
        key = hashlib.blake2b(digest_size=20)
        for a in (x, y, used, knots, zero_id, zero_sigma, self.config.curvature_sigma_per_s,
                  np.nan if spacing_s is None else spacing_s, self.config.perigee_kink_sigma):
            a = np.ascontiguousarray(a)
            key.update(f"{a.dtype.str}{a.shape}".encode())
            key.update(a.tobytes())
        k = key.digest()
        f = self._fits.get(k)
        if f is None:
            f = fit_spline(x, y, used, knots, self.config.curvature_sigma_per_s, spacing_s,
                           zero_id, zero_sigma, self.config.perigee_kink_sigma)
            self._fits[k] = f
            while len(self._fits) > self.FIT_MEMO:
                self._fits.pop(next(iter(self._fits)))
        return dataclasses.replace(f, knots=f.knots.copy(), coefficients=f.coefficients.copy(),
                                   information=f.information.copy(),
                                   residuals=f.residuals.copy())

    def _smoothing_bias(self, fit: Fit, x, y, used, lo, hi, breaks, zeros) -> np.ndarray:
        """The smoothing bias of ``fit`` as coefficients in its own basis: the spline one
        factor sqrt(2) finer (less smoothed, less biased) less this one at the tags used,
        projected by least squares. Over 20 seeds the errors without it were 1.4-1.8x too
        small against the truth. Zero when no finer spacing is allowed."""
        cfg = self.config
        none = np.zeros(fit.coefficients.size)
        finer = cfg.max_knot_spacing_s if fit.spacing_s is None else fit.spacing_s / np.sqrt(2)
        knots = knot_vector(lo, hi, np.asarray(breaks, float), finer)
        if finer < cfg.min_knot_spacing_s * 0.999 or too_many_knots(knots, used):
            return none
        zero_id, zero_sigma = zeros
        # the search has mostly fitted this spacing already: the memo gives it back
        fine = self._fit(x, y, used, knots, finer, zero_id, zero_sigma)
        at = x[used]
        basis = BSpline.design_matrix(at, fit.knots, DEGREE)
        diff = (BSpline.design_matrix(at, fine.knots, DEGREE) @ fine.coefficients
                - basis @ fit.coefficients)
        d, *_ = np.linalg.lstsq(basis.toarray(), diff, rcond=None)
        return d

    def _breaks_in_gaps(self, x, utc, heaters) -> list[float]:
        """A break (OBT s) at each reported heater anomaly with no format within
        ``heater_report_s`` of its time: the shift happened in a gap of the data, where no step
        can be seen (a zero point of an uncalibrated pass on the far side takes it up) and the
        curve must not be bridged (seed 8.2: "no solutions could be made across such data").
        Put at the report's time, inside the gap."""
        out: list[float] = []
        for h in heaters:
            i = int(np.searchsorted(utc, h))
            if 0 < i < utc.size and min(h - utc[i - 1], utc[i] - h) > self.config.heater_report_s:
                out.append(float(np.clip(self._obt_at(h, utc, x), x[i - 1] + 1e-3,
                                         x[i] - 1e-3)))
        return sorted(out)

    def _find_step(self, x, utc, r, used, heaters, stations):
        """The most significant step in the residuals of the tags ``used``, if any beats the
        threshold: (split index into x, size, is a station delay change, stretch of that
        station's formats to leave out)."""
        cfg = self.config
        w = cfg.step_window
        k = np.flatnonzero(used)
        if k.size < 2 * w + 1:
            return None
        step, z = step_statistic(r[k], w)
        threshold = np.full(k.size, cfg.step_sigma)
        if len(heaters):
            near = np.min(np.abs(utc[k][:, None] - np.asarray(heaters)[None, :]), axis=1)
            threshold[near <= cfg.heater_window_s] = cfg.heater_step_sigma
        ok = np.isfinite(z) & (np.abs(z) > threshold) & (np.abs(step) >= cfg.min_break_s)
        if not ok.any():
            return None
        # a step inside a pass first: a delay change shows there and again at the hand-over
        # that undoes it, and must be read from the former (DESIGN.md)
        st = stations[k]
        change = np.zeros(k.size, int)
        change[1:] = st[1:] != st[:-1]
        changes = np.cumsum(change)      # in_pass: no station change within the windows
        lo_i = np.clip(np.arange(k.size) - w + 1, 0, k.size - 1)
        hi_i = np.clip(np.arange(k.size) + w - 1, 0, k.size - 1)
        in_pass = changes[hi_i] == changes[lo_i]
        pick = ok & in_pass if (ok & in_pass).any() else ok
        i = int(np.flatnonzero(pick)[np.argmax(np.abs(z[pick]))])
        if not in_pass[i]:
            # at a hand-over: is it undoing a step inside the pass before it?
            before = np.flatnonzero(st[:i] != st[i - 1])
            a = int(before[-1]) + 1 if before.size else 0
            inner = np.zeros(k.size, bool)
            inner[a + 1:i] = True
            undone = (inner & np.isfinite(z) & (step * step[i] < 0)
                      & (np.abs(step) > 0.5 * abs(step[i])) & (np.abs(z) > cfg.heater_step_sigma))
            if undone.any():
                i = int(np.flatnonzero(undone)[np.argmax(np.abs(z[undone]))])
        split_k, size = locate_step(x[k], r[k], i, w)
        if abs(size) < cfg.min_break_s:
            return None
        split = int(k[split_k])
        is_delay, stretch = self._delay_change(x, r, used, split, size, stations)
        return split, size, is_delay, stretch

    def _delay_change(self, x, r, used, split, size, stations):
        """DESIGN.md, "station delay jump vs clock break": a step inside one station's pass
        that the next hand-over undoes (the next station's formats continue the curve from
        before the step) is that station's delay change. Returns (is a delay change, the
        station's formats from the step to the end of its pass)."""
        s = stations[split]
        stretch = np.zeros(x.size, bool)
        if split == 0 or stations[split - 1] != s:
            return False, stretch     # at a hand-over: a clock break (timetag tied the delays)
        after = np.flatnonzero(stations[split:] != s)
        if after.size == 0:
            return False, stretch     # no hand-over yet: cannot tell; taken as a break
        end = split + int(after[0])  # first format of the next station
        w = self.config.step_window
        a = used.copy()
        a[:split] = False
        nxt = np.flatnonzero(a[end:])[:w] + end
        mine = np.flatnonzero(a[split:end])[-w:] + split
        if nxt.size < 3 or mine.size < 3:
            return False, stretch
        back = float(np.median(r[nxt]) - np.median(r[mine]))
        if back * size < 0 and abs(back) > 0.5 * abs(size):
            stretch[split:end] = True
            return True, stretch
        return False, stretch

    def _bridge_delays(self, o: Window, pick: _Selection, d: _FitData, found: _Breaks,
                       fit: Fit) -> list[StationDelayCalibration]:
        """Issue 26: the station delay correction of each stretch of uncalibrated delay
        (flag bit 2) the published fit gave a free zero point, over the orbit's own formats
        of it: the correction applied upstream plus the zero point, its error from the fit's
        covariance (:func:`bridge_zero_points`: curve marginalised, gap steps and smoothing
        bias included). Only where calibrated formats tie the fit (a reference station or a
        hand-over) and the error is below ``bridge_max_sigma_s``; the stretch's formats left
        out as a station delay step get none (their delay is another)."""
        cfg = self.config
        zid, _ = d.zeros
        flags = self.rows["flags"][pick.sel]
        free = (flags & FLAG_DELAY_UNCALIBRATED) != 0
        if not (free & pick.own).any():
            return []
        sub = (self.windows.in_reach(o, d.utc, "standard") if cfg.model == "cubic"
               else np.ones(d.x.size, bool))
        fitted = found.fitted & sub
        tied = fitted & ~free
        if not tied.any():
            return []     # nothing calibrated in the fit: its zero points have no reference
        # the references: a delay taken as correct (applied correction 0, issue 23.4: yet with
        # an a-priori error, so not told by a zero delay_sigma any more)
        exact = tied & (self.rows["correction"][pick.sel] == 0)
        reference = "+".join(sorted(set(d.stations[exact if exact.any() else tied].tolist())))
        fine = None
        if cfg.model != "cubic":
            fine = self._finer_fit(fit, d, found)
        # the clock's wander between the stretch and the tags of tied level, at the level the
        # published curve's covariance takes in its gaps (gap_wander_level)
        anchored = anchored_rows(d.zeros)
        q = 0.0
        if cfg.model != "cubic":
            regions = gap_regions(d.x, fitted, anchored, float(fit.knots[0]),
                                  float(fit.knots[-1]), found.breaks, cfg.gap_min_s)
            q = gap_wander_level(fit, scipy.linalg.inv(fit.information), regions,
                                 cfg.gap_wander_prior_per_s)
        ids, value, cov = bridge_zero_points(
            fit, d.x[sub], d.y[sub], fitted[sub], zid[sub], found.breaks, cfg.gap_min_s, fine,
            tied=anchored[sub], wander_per_s=q)
        sigma = np.sqrt(np.maximum(np.diag(cov), 0.0))
        correction = self.rows["correction"][pick.sel]
        out: list[StationDelayCalibration] = []
        for k, z, s in zip(ids.tolist(), value.tolist(), sigma.tolist()):
            mine = (zid == k) & free
            n_fit = int((mine & fitted).sum())
            keep = np.flatnonzero(mine & pick.own & ~found.delay_excluded)
            if n_fit == 0 or keep.size == 0 or not s <= cfg.bridge_max_sigma_s:
                continue
            # one message per run of one applied correction (an in-pass step upstream)
            c = correction[keep]
            cuts = np.r_[0, np.flatnonzero(c[1:] != c[:-1]) + 1, keep.size]
            for a, b in zip(cuts[:-1], cuts[1:]):
                first, last = keep[a], keep[b - 1]
                out.append(StationDelayCalibration(
                    stamp_utc_ns=0, reference_station=reference, station=str(d.stations[first]),
                    utc_s=float(d.utc[first]), relative_delay_s=float(c[a] + z), sigma_s=float(s),
                    n_samples=n_fit, method=StationDelayCalibration.METHOD_CLOCK_BRIDGE,
                    valid_from_utc_s=float(d.utc[first]), valid_to_utc_s=float(d.utc[last])))
        return out

    def _finer_fit(self, fit: Fit, d: _FitData, found: _Breaks) -> Fit | None:
        """The spline one factor sqrt(2) finer than ``fit`` (as :meth:`_smoothing_bias` takes
        it), or None where no finer spacing is allowed."""
        cfg = self.config
        finer = cfg.max_knot_spacing_s if fit.spacing_s is None else fit.spacing_s / np.sqrt(2)
        knots = knot_vector(d.lo, d.hi, np.asarray(found.breaks, float), finer)
        if finer < cfg.min_knot_spacing_s * 0.999 or too_many_knots(knots, found.fitted):
            return None
        return self._fit(d.x, d.y, found.fitted, knots, finer, d.zeros[0], d.zeros[1])

    def _count(self, counts: dict[str, int]) -> None:
        for reason, n in counts.items():
            if n:
                self.reject(reason, f"{n} tag(s) left out of the clock fit ({reason})", n)

    def _empty(self, o: Window, stamp: int, n_rejected: int, quality: int) -> ClockSolution:
        self.last = {"orbit": o.orbit, "quality": quality, "n_used": 0, "n_rejected": n_rejected}
        e = np.zeros(0)
        return ClockSolution(
            stamp_utc_ns=stamp, orbit=max(int(o.orbit), 0), obt_start_ticks=0, obt_end_ticks=0,
            model=self.config.model, degree=DEGREE, knots_obt_s=e, coefficients=e,
            coefficient_sigma_s=e, information_band=e, mean_rate=0.0, min_rate=0.0,
            max_rate=0.0, rms_residual_s=0.0, n_used=0, n_rejected=int(n_rejected), revision=0,
            break_obt_s=e, break_size_s=e, quality=int(quality))

    def status(self) -> dict[str, Any]:
        out: dict[str, Any] = {"solutions_published": self.solutions_published,
                               "revisions": self.revisions, "breaks_found": self.breaks_found,
                               "station_delay_steps": self.delay_steps,
                               "late_formats": self.late_formats,
                               "bridges_published": self.bridges_published,
                               "corrected_published": self.corrected.published,
                               "corrected_revisions": self.corrected.revisions,
                               "corrected_blocks_held": len(self.corrected.blocks),
                               "formats_held": self.rows.size,
                               "blocks_waiting_for_events": len(self.held)}
        out.update({f"last_{k}": v for k, v in self.last.items()})
        return out


def _rms(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r * r))) if r.size else 0.0


def _same(a: ClockSolution, b: ClockSolution) -> bool:
    """Same solution content (revision and stamp aside)."""
    for f in dataclasses.fields(a):
        if f.name in ("revision", "stamp_utc_ns"):
            continue
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray):
            if va.shape != vb.shape or not np.array_equal(va, vb):
                return False
        elif va != vb:
            return False
    return True
