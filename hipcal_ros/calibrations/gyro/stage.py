"""The gyro calibration stage (seed 8.3), ROS-free: eq. 8.2 per orbit and gyro on the OBT axis,
the de-storages found in the data, and the calibrated inertial rates a live consumer gets.

Inputs: ``/hipparcos/tm/gyro`` (one ``GyroBlock`` per gyro and block), the reconstructed
attitude ``/hipparcos/att/reconstructed``, the orbit events ``/hipcal/orbit/events`` (their
``obt_ticks``: the apogees cut the OBT axis into orbits) and the operations reports
``/hipparcos/ops/events`` (the day of each idle gyro's test).

How it streams (:mod:`hipcal_ros.framework.windows`): gyro blocks are held until the orbit
events' watermark (OBT) has passed them, so every reading is taken with its orbit known; an
orbit's window reaches ``overlap_s`` beyond each edge (a de-storage of about an hour is then
whole in the window of the orbit it starts in) and closes once both the gyro and the attitude
watermarks have passed the reach's end plus ``margin_s``. At closing: de-storages searched in
the running gyros' readings (:func:`.destorage.find_destorages`; the reports only name the
gyro), their spin intervals (plus ``destorage_margin_s``) excluded, the reconstructed rate
integrated over each reading (:func:`.integrate.integrated_rates`), eq. 8.2 fitted per gyro
(:func:`.fit.fit_window`), the noise trend over the last orbits (:func:`.robust.noise_trend`)
and W_n's gyro share (:func:`.information.gyro_information_share`) taken.

Calibrated rates: frames of orbit N use, per gyro, the latest calibration of an orbit <= N - 2:
orbit N - 1's window closes only after orbit N has begun (its reach overlaps N), so that is the
latest one a live system has published when orbit N starts. Rates go out in blocks of
``rate_block_frames`` frames on a fixed OBT grid (split at orbit boundaries) once every gyro
in use has delivered the block's frames (or lags the others by more than ``rate_lag_s``), not
at the orbit's end. Their covariance (:func:`.calibrated.calibrated_rates`) holds besides the
noise and the calibration's errors the noise bursts found in the bin's readings and the
drifts' wander since the calibration, at the rate the calibrations held then show
(:func:`.calibrated.drift_walk_rate`). Their rms against the reconstructed rates is taken
when the orbit closes.

Everything is decided by data time (watermarks, boundaries, the fixed grid), never by the
order in which topics interleave. Memory: rows older than every open or revisable window
(``revision_horizon_s``) are dropped.
"""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ...blocks import (
    AttitudeBlock,
    GyroBlock,
    GyroCalibration,
    GyroDestorage,
    OperationsEvent,
    OrbitEvent,
    RateBlock,
    stamp_ns,
)
from ...estimators.base import Emitted, Limit, Stage, option, robust_sigma
from ...framework.windows import (
    MAX_ORBIT_S,
    BufferedSamples,
    HoldQueue,
    OrbitWindows,
    Watermarks,
    Window,
)
from ...mission.constants import FRAME_TICKS, OBT_TICK_HZ
from ...topics import (
    ATTITUDE,
    GYRO_CALIBRATION,
    GYRO_DESTORAGE,
    GYRO_RATES,
    GYRO_READINGS,
    OPS_EVENTS,
    ORBIT_EVENTS,
)
from .calibrated import (
    GyroCalibrationTerms,
    burst_noise_scale,
    calibrated_rates,
    drift_walk_rate,
)
from .destorage import DestorageTimes, find_destorages
from .fit import GyroFit, fit_window
from .information import gyro_information_share
from .inputs import clean_readings
from .integrate import integrated_rates
from .robust import noise_trend

#: gyro numbers of the satellite (CONTRACT.md: 1..5)
GYRO_IDS = (1, 2, 3, 4, 5)
#: RateBlock's covariance order (xx, xy, xz, yy, yz, zz) from calibrated_rates' (xx, yy, zz,
#: xy, xz, yz)
RATE_COV_ORDER = (0, 3, 4, 1, 5, 2)
# rate bins computed in one call at most (~19 h of frames at 256 a bin, over an orbit): the
# rates of one calibration held for days (the 6 days after the end of operations, their
# apogees without OBT, released at the end) went in one call of ~630 bytes a frame, 136 MB;
# a frame's rates are its own arithmetic, the same in a call of any size
MAX_RATE_GROUP_BINS = 128
DAY_S = 86400.0


class AppendSamples(BufferedSamples):
    """:class:`~hipcal_ros.framework.windows.BufferedSamples` (appends without copying what
    is held: a day's merges took 0.5 s of the stage's 1.7, copying a window of attitude at
    every block 0.3 s) whose rows are in data-time order, as telemetry keyed by OBT is: a
    trim is a search, no mask over the rows held."""

    def trim_before(self, t: float) -> None:
        """Drop the rows of data time before ``t`` (sorted: a search, no copy)."""
        self._lo += int(np.searchsorted(self[self.time], t, side="left"))


@dataclasses.dataclass(frozen=True)
class GyroConfig:
    overlap_s: float = option(7200.0, "readings and attitude of each neighbouring orbit taken "
                              "into an orbit's window (the de-storage search sees a whole test "
                              "that starts in the orbit), s", min_value=0.0)
    margin_s: float = option(600.0, "how far past the window's reach the gyro and attitude "
                             "data must be before the orbit is solved, s", min_value=0.0)
    revision_horizon_s: float = option(86400.0, "how long a solved orbit stays open to "
                                       "revision by late data, s", min_value=0.0)
    drift_knot_s: float = option(3600.0, "spacing of the drift's knots within an orbit "
                                 "(temperature changes in eclipses), s; 0: one constant drift "
                                 "per orbit as the seed", min_value=0.0)
    destorage_margin_s: float = option(120.0, "readings this close to a spin interval are "
                                       "excluded too (the reconstructed attitude cannot follow "
                                       "the ramp), s", min_value=0.0)
    min_readings: int = option(500, "fewer usable readings in an orbit: QUALITY_FEW_READINGS "
                               "(fewer than 50: no fit, QUALITY_NO_DATA)", min_value=50)
    max_excluded_fraction: float = option(0.2, "share of an orbit's readings excluded (bursts, "
                                          "spin intervals) above which QUALITY_EXCLUDED is "
                                          "set", min_value=0.0, max_value=1.0)
    trend_orbits: int = option(12, "orbits of noise levels the failing-gyro trend is fitted "
                               "over", min_value=4)
    trend_min_rise_per_orbit: float = option(0.02, "relative rise of the noise per orbit above "
                                             "which a significant trend flags the gyro "
                                             "failing", min_value=0.0)
    rate_block_frames: int = option(256, "frames per /hipcal/gyro/rates block (a fixed OBT "
                                    "grid)", min_value=1)
    rate_lag_s: float = option(1800.0, "a gyro whose readings lag the others' by more than "
                               "this is left out of the calibrated rates, s", min_value=0.0)
    calibration_max_age_orbits: int = option(3, "a gyro's latest calibration is used for the "
                                             "rates of at most this many orbits after the "
                                             "usual two", min_value=0)
    max_orbit_s: float = option(MAX_ORBIT_S, "an orbit whose readings span longer than this "
                                "(apogees missing: orbit events without OBT) is not fitted: "
                                "its calibrations go out empty, the readings counted as "
                                "rejected (orbit_too_long), s", min_value=1.0)
    diag_max_rate_rms_rad_s: float = option(5.0e-7, "/diagnostics WARN when the last orbit's "
                                            "rms of calibrated minus reconstructed rates "
                                            "(worst axis) is above this, rad/s (~100 mas/s: "
                                            "the sample bag gives 42 mas/s on x, mostly the "
                                            "reconstruction's own smooth errors)",
                                            min_value=0.0)
    diag_max_failing_gyros: int = option(0, "/diagnostics WARN when more gyros than this are "
                                         "flagged failing", min_value=0)


@dataclasses.dataclass(frozen=True)
class OrbitResult:
    """What one orbit window gave: per gyro its calibration (and fit, None when none)."""
    orbit: int
    calibrations: tuple
    revision: int = 0


def _same_calibration(a: GyroCalibration, b: GyroCalibration) -> bool:
    return (a.quality == b.quality and a.n_used == b.n_used and a.n_rejected == b.n_rejected
            and np.array_equal(a.response, b.response) and a.drift_rad_s == b.drift_rad_s
            and np.array_equal(a.covariance, b.covariance) and a.noise_rad_s == b.noise_rad_s
            and a.lag1_correlation == b.lag1_correlation
            and np.array_equal(a.excluded_start_obt_s, b.excluded_start_obt_s)
            and np.array_equal(a.excluded_end_obt_s, b.excluded_end_obt_s))


def _same_result(a: OrbitResult, b: OrbitResult) -> bool:
    return len(a.calibrations) == len(b.calibrations) and all(
        x.gyro_id == y.gyro_id and _same_calibration(x, y)
        for x, y in zip(a.calibrations, b.calibrations))


def _destorage_times(d: GyroDestorage) -> tuple:
    return (d.gyro_id, d.spin_up_start_obt_ticks, d.spin_up_end_obt_ticks,
            d.spin_down_start_obt_ticks, d.spin_down_end_obt_ticks, d.sigma_s)


class GyroStage(Stage):
    """Gyro calibration per orbit and gyro, de-storages, calibrated rates (module docstring)."""

    name = "gyro"
    inputs = (GYRO_READINGS, ATTITUDE, ORBIT_EVENTS, OPS_EVENTS)
    outputs = (GYRO_CALIBRATION, GYRO_DESTORAGE, GYRO_RATES)
    Config = GyroConfig
    limits = (Limit("last_rate_rms_rad_s", "rms of calibrated minus reconstructed rates",
                    above="diag_max_rate_rms_rad_s", unit="mas/s", scale=1.0 / 4.84813681109536e-09),
              Limit("failing_gyros", "gyros flagged failing", above="diag_max_failing_gyros"))

    def __init__(self, config: GyroConfig, report=None):
        super().__init__(config, report)
        hz = OBT_TICK_HZ
        self.watermarks = Watermarks(["gyro", "attitude"])
        self.windows: OrbitWindows[OrbitResult] = OrbitWindows(
            overlap=config.overlap_s * hz, margin=config.margin_s * hz,
            horizon=config.revision_horizon_s * hz, watermarks=self.watermarks)
        self.held: HoldQueue[GyroBlock] = HoldQueue()
        self.events_watermark = -np.inf
        self.events_ended = False
        self.final = False
        self.rows: dict[int, AppendSamples] = {}
        self.meta: dict[int, tuple[float, float]] = {}       # gyro -> (quantum, integration)
        self.gyro_watermark: dict[int, int] = {}             # gyro -> end of its last reading
        self.att = AppendSamples({"obt": np.int64, "wx": float, "wy": float, "wz": float},
                           key="obt", time="obt")
        self.att_ended_at = -np.inf
        self.events_obt: list[float] = []                    # OBT -> UTC map from the events
        self.events_utc: list[float] = []
        self.boundaries: list[tuple[int, int]] = []          # every apogee: (orbit, obt_ticks)
        self.tests: list[tuple[float, int]] = []             # reported tests: (day utc, gyro)
        self.latest: dict[int, dict[int, GyroCalibration]] = {}   # gyro -> orbit -> calibration
        # _terms_for's answers, by orbit, valid while nothing they read changed (latest, fits)
        self._terms_memo: dict[tuple, tuple[int, Any]] = {}
        self._terms_version = 0
        self.fits: dict[tuple[int, int], dict[str, Any]] = {}     # (orbit, gyro) -> figures
        self.noise_history: dict[int, dict[int, tuple[float, float]]] = {}
        self.failing: dict[int, bool] = {}
        self.destorages: dict[tuple[int, int], GyroDestorage] = {}
        self._pending_destorages: dict[tuple[int, int], GyroDestorage] = {}
        self._ramp_memo: dict = {}          # ramps fitted, by their inputs (windows overlap)
        self.rates_done = None                                # frames before this: emitted
        self.rate_rms: dict[int, np.ndarray] = {}
        self._bin_memo: dict[tuple[int, int], dict[str, Any]] = {}   # (lo, hi) -> _rates_for
        self._trimmed_to = -np.inf
        self.counts = {"calibrations": 0, "destorages": 0, "rate_frames": 0,
                       "rate_frames_no_calibration": 0, "rate_frames_few_gyros": 0}

    # -- input -----------------------------------------------------------------------------
    def on_block(self, topic: str, block) -> list[Emitted]:
        if topic == ORBIT_EVENTS:
            self._add_event(block)
        elif topic == OPS_EVENTS:
            return self._add_ops(block)
        elif topic == ATTITUDE:
            self._add_attitude(block)
        else:
            self._screen_and_hold(block)
        return self._process()

    def on_end(self) -> list[Emitted]:
        self.events_ended = True
        self.watermarks.end()
        out = self._process()
        out += self._close(final=True)
        # only now, every window closed, may the rest of the rates go out (earlier, "final"
        # would let a frame take an older calibration than the one of its orbit - 2)
        self.final = True
        out += self._emit_rates()
        return out

    def _add_event(self, event: OrbitEvent) -> None:
        ticks = int(event.obt_ticks)
        if ticks <= 0:
            self.reject("event_without_obt", f"{event.kind} of orbit {event.orbit}: no OBT")
            return
        self.events_watermark = max(self.events_watermark, float(ticks))
        if np.isfinite(event.utc_s) and (not self.events_obt or ticks > self.events_obt[-1]):
            self.events_obt.append(float(ticks))
            self.events_utc.append(float(event.utc_s))
            del self.events_obt[:-64], self.events_utc[:-64]
        if event.kind != "apogee":
            return
        if not self.windows.add_boundary(int(event.orbit), float(ticks)):
            self.reject("event_not_increasing", f"apogee of orbit {event.orbit} after orbit "
                        f"{self.windows.boundaries[-1][0]}")
            return
        self.boundaries.append((int(event.orbit), ticks))

    def _add_ops(self, event: OperationsEvent) -> list[Emitted]:
        if event.kind != "gyro_destorage":
            return self._process()
        if int(event.gyro_id) not in GYRO_IDS or not np.isfinite(event.utc_s):
            self.reject("unknown_gyro", f"de-storage report for gyro {event.gyro_id}")
            return self._process()
        day = float(np.floor(event.utc_s / DAY_S) * DAY_S)
        self.tests.append((day, int(event.gyro_id)))
        self.tests.sort()
        # a report coming after the orbits of its day were solved: they are solved again
        lo = self._obt_of(day)
        out: list[Emitted] = []
        if np.isfinite(lo):
            keep_from = self.windows.keep_from()
            for w in self.windows.overlapping(lo, self._obt_of(day + DAY_S)):
                if self.windows.revisable(w, keep_from):
                    out += self._publish(w, self._solve(w))
        return out + self._process()

    def _add_attitude(self, block: AttitudeBlock) -> None:
        if len(block) == 0:
            return
        w = np.column_stack([block.wx_rad_s, block.wy_rad_s, block.wz_rad_s])
        ok = np.all(np.isfinite(w), axis=1)
        if (~ok).any():
            self.reject("attitude_nan", f"{int((~ok).sum())} attitude sample(s) with NaN/inf",
                        int((~ok).sum()))
            if not ok.any():
                return
        ticks = block.obt_ticks.astype(np.int64)
        self.att.merge({"obt": ticks[ok], "wx": w[ok, 0], "wy": w[ok, 1], "wz": w[ok, 2]}, 0)
        self.watermarks.advance("attitude", float(ticks.max()))

    def _screen_and_hold(self, block: GyroBlock) -> None:
        gid = int(block.gyro_id)
        n = len(block)
        if gid not in GYRO_IDS:
            self.reject("unknown_gyro", f"gyro id {gid}", max(n, 1))
            return
        if n == 0:
            return
        clean = clean_readings(block.obt_ticks, block.counts, float(block.quantum_rad),
                               float(block.integration_s))
        for reason, count in clean.rejected.items():
            if reason != "obt_backwards":       # sorted and kept; counted below across blocks
                self.reject(reason, f"gyro {gid}", count)
        if not len(clean.obt_ticks):
            return
        if clean.rejected:          # else the readings are the block's own, in order
            block = dataclasses.replace(block, obt_ticks=clean.obt_ticks.astype(np.uint64),
                                        counts=np.round(clean.rate_rad_s * block.integration_s
                                                        / block.quantum_rad).astype(np.int64))
        self.held.hold(block, until=float(clean.obt_ticks[-1]))

    def _process(self) -> list[Emitted]:
        out: list[Emitted] = []
        for block in self.held.release(self.events_watermark, self.events_ended):
            out += self._take(block)
        out += self._close(final=False)
        out += self._emit_rates()
        self._trim()
        return out

    def _take(self, block: GyroBlock) -> list[Emitted]:
        gid = int(block.gyro_id)
        ticks = block.obt_ticks.astype(np.int64)
        rows = self.rows.get(gid)
        if rows is None:
            rows = self.rows[gid] = AppendSamples({"obt": np.int64, "rate": float},
                                                  key="obt", time="obt")
        backwards = int(np.count_nonzero(ticks[1:] < ticks[:-1])) + int(
            gid in self.gyro_watermark and ticks.min() < self.gyro_watermark[gid] - FRAME_TICKS)
        if backwards:
            self.reject("obt_backwards", f"gyro {gid}: readings before earlier ones", backwards)
        held = rows["obt"]           # sorted: a search, not a set operation over all rows
        if len(held) and ticks.min() <= held[-1]:
            k = np.clip(np.searchsorted(held, ticks), 0, len(held) - 1)
            repeated = held[k] == ticks
        else:                        # all after the rows held (most blocks): none repeated
            repeated = np.zeros(len(ticks), bool)
        if repeated.any():
            self.reject("obt_repeated", f"gyro {gid}: OBT already read", int(repeated.sum()))
            ticks = ticks[~repeated]
            block = block.select(~repeated)
            if not len(ticks):
                return []
        self.meta[gid] = (float(block.quantum_rad), float(block.integration_s))
        dirty = self.windows.affected(ticks.astype(float), revised=False)
        if dirty:
            self.reject("late_readings", f"gyro {gid}: readings of a solved orbit",
                        int(sum(w.own(ticks.astype(float)).sum() for w in dirty)))
        keep_from = self.windows.keep_from()
        rows.merge({"obt": ticks, "rate": block.rate_rad_s}, 0)
        end = int(ticks.max()) + int(round(block.integration_s * OBT_TICK_HZ))
        self.gyro_watermark[gid] = max(self.gyro_watermark.get(gid, end), end)
        self.windows.advance(float(ticks.max()))
        self.watermarks.advance("gyro", float(ticks.max()))
        out: list[Emitted] = []
        for w in dirty:
            if self.windows.revisable(w, keep_from):
                out += self._publish(w, self._solve(w))
        return out

    # -- orbits -----------------------------------------------------------------------------
    def _has_data(self, w: Window) -> bool:
        return any(bool(w.own(r["obt"].astype(float)).any()) for r in self.rows.values())

    def _close(self, final: bool) -> list[Emitted]:
        out: list[Emitted] = []
        if final and not self.windows.boundaries and any(r.size for r in self.rows.values()):
            w = Window(0, None, None)          # no apogee at all: one orbit of unknown number
            self.windows.closed_through = 0
            return self._publish(w, self._solve(w))
        for w in self.windows.closing(final, self._has_data):
            out += self._publish(w, self._solve(w))
        return out

    def _publish(self, w: Window, result: OrbitResult) -> list[Emitted]:
        old = self.windows.solved.get(w.orbit)
        before = {c.gyro_id: c for c in old.solution.calibrations} if old else {}
        published = self.windows.record(w.orbit, w, result, _same_result)
        out: list[Emitted] = []
        if published is not None:
            for c in published.calibrations:
                if c.gyro_id in before and _same_calibration(before[c.gyro_id], c):
                    continue
                c = dataclasses.replace(c, revision=published.revision)
                self.latest.setdefault(c.gyro_id, {})[w.orbit] = c
                self._terms_version += 1
                self.counts["calibrations"] += 1
                out.append((GYRO_CALIBRATION, c))
        return self._destorage_out(w) + out

    def _destorage_out(self, w: Window) -> list[Emitted]:
        out: list[Emitted] = []
        for key in sorted(self._pending_destorages):
            d = self._pending_destorages[key]
            old = self.destorages.get(key)
            if old is not None:
                if _destorage_times(old) == _destorage_times(d):
                    continue
                d = dataclasses.replace(d, revision=old.revision + 1)
            else:
                self.counts["destorages"] += 1
            self.destorages[key] = d
            out.append((GYRO_DESTORAGE, d))
        self._pending_destorages = {}
        return out

    # -- one orbit ----------------------------------------------------------------------------
    def _solve(self, w: Window) -> OrbitResult:
        """One orbit window: de-storages, the integrated rates, eq. 8.2 per gyro."""
        cfg = self.config
        first = w.orbit not in self.windows.solved
        lo, hi = self.windows.reach(w)
        gids = sorted(g for g, r in self.rows.items() if r.size)
        span = max((w.own_span(self.rows[g]["obt"]) for g in gids), default=0.0)
        if span > cfg.max_orbit_s * OBT_TICK_HZ:
            return self._too_long(w, gids, span, first)
        reach = {}
        for g in gids:
            t = self.rows[g]["obt"]
            i, j = np.searchsorted(t, [lo, hi])       # sorted rows: [lo, hi) by a search
            reach[g] = (t[i:j], self.rows[g]["rate"][i:j])
        exclude_spans = self._find_destorages(w, gids, reach)
        att_t = self.att["obt"]
        a = (att_t >= lo - FRAME_TICKS * 4) & (att_t < hi + FRAME_TICKS * 4)
        att_w = np.column_stack([self.att["wx"][a], self.att["wy"][a], self.att["wz"][a]])
        stamp = stamp_ns(self._utc_of(w.end if w.end is not None else
                                      max((float(r[0][-1]) for r in reach.values() if len(r[0])),
                                          default=0.0)))
        cals = []
        omegas = {}
        owns = {g: w.own(reach[g][0].astype(float)) for g in gids}
        # the rates integrated once over the readings of every gyro of one integration time
        # (the gyros read the same frames; the result per reading is the same arithmetic)
        integrated: dict[float, tuple] = {}
        for integration in {self.meta[g][1] for g in gids}:
            frames = np.unique(np.concatenate(
                [reach[g][0][owns[g]] for g in gids if self.meta[g][1] == integration]))
            integrated[integration] = (frames, *integrated_rates(att_t[a], att_w, frames,
                                                                 integration))
        for g in gids:
            t_all, y_all = reach[g]
            t, y = t_all[owns[g]], y_all[owns[g]]
            quantum, integration = self.meta[g]
            cut = w.start is None or w.end is None
            if not len(t):
                if first:
                    self.reject("no_readings", f"gyro {g}: no reading in orbit {w.orbit}")
                cals.append(self._empty(w, g, stamp, 0, GyroCalibration.QUALITY_NO_DATA))
                continue
            frames, omega_all, valid_all = integrated[integration]
            k = np.searchsorted(frames, t)
            omega, valid = omega_all[k], valid_all[k]
            omegas[g] = (t, y, omega, valid)
            if first and (~valid).any():
                self.reject("attitude_missing", f"gyro {g} orbit {w.orbit}: readings without "
                            "reconstructed attitude", int((~valid).sum()))
            excl = np.zeros(len(t), bool)
            margin = cfg.destorage_margin_s * OBT_TICK_HZ
            for s, e in exclude_spans:
                excl |= (t >= s - margin) & (t < e + margin)
            try:
                fit = fit_window(t, y, omega, integration_s=integration, quantum_rad=quantum,
                                 exclude=excl | ~valid, drift_knot_s=cfg.drift_knot_s or None)
            except (ValueError, np.linalg.LinAlgError) as exc:
                if first:
                    self.reject("too_few_readings", f"gyro {g} orbit {w.orbit}: {exc}")
                q = GyroCalibration.QUALITY_NO_DATA | GyroCalibration.QUALITY_FEW_READINGS
                cals.append(self._empty(w, g, stamp, len(t), q | (
                    GyroCalibration.QUALITY_CUT_SHORT if cut else 0)))
                continue
            cals.append(self._calibration(w, g, stamp, fit, excl, exclude_spans, cut))
            self.fits[(w.orbit, g)]["span_obt_ticks"] = (int(t[0]), int(t[-1]))
            self._terms_version += 1
        self._rate_residuals(w, omegas)
        return OrbitResult(w.orbit, tuple(cals))

    def _too_long(self, w: Window, gids, span_ticks: float, first: bool) -> OrbitResult:
        """An orbit window far longer than an orbit has lost its apogees (the orbit events
        came without OBT: the time tags stalled); one dense fit over it would need memory
        without bound (the 1 230-day solve asked for 667 GiB), so it goes out empty."""
        counts = {g: int(w.own(self.rows[g]["obt"].astype(float)).sum()) for g in gids}
        if first:
            self.reject("orbit_too_long", f"orbit {w.orbit}: readings over "
                        f"{span_ticks / OBT_TICK_HZ / 86400.0:.3g} days, longer than max_orbit_s "
                        f"({self.config.max_orbit_s:g} s): apogees missing (orbit events "
                        "without OBT?); not fitted", sum(counts.values()))
        last = max(float(self.rows[g]["obt"][-1]) for g in gids)
        stamp = stamp_ns(self._utc_of(w.end if w.end is not None else last))
        q = GyroCalibration.QUALITY_NO_DATA | (
            GyroCalibration.QUALITY_CUT_SHORT if w.start is None or w.end is None else 0)
        return OrbitResult(w.orbit, tuple(self._empty(w, g, stamp, counts[g], q) for g in gids))

    def _empty(self, w: Window, g: int, stamp: int, n: int, quality: int) -> GyroCalibration:
        return GyroCalibration(stamp_utc_ns=stamp, orbit=max(int(w.orbit), 0), gyro_id=g,
                               response=np.zeros(3), drift_rad_s=0.0, covariance=np.zeros(16),
                               noise_rad_s=0.0, lag1_correlation=0.0, n_used=0, n_rejected=n,
                               excluded_start_obt_s=np.zeros(0), excluded_end_obt_s=np.zeros(0),
                               quality=quality)

    def _calibration(self, w: Window, g: int, stamp: int, fit: GyroFit, excl, spans,
                     cut: bool) -> GyroCalibration:
        cfg = self.config
        stretches = sorted([(b.start_obt_ticks, b.end_obt_ticks) for b in fit.bursts]
                           + [(s, e) for s, e in spans])
        quality = 0
        if cut:
            quality |= GyroCalibration.QUALITY_CUT_SHORT
        if fit.n_used < cfg.min_readings:
            quality |= GyroCalibration.QUALITY_FEW_READINGS
        if 1.0 - fit.n_used / max(fit.n_readings, 1) > cfg.max_excluded_fraction:
            quality |= GyroCalibration.QUALITY_EXCLUDED
        hist = self.noise_history.setdefault(g, {})
        hist[w.orbit] = (fit.noise.sigma_rad_s, fit.noise.sigma_err_rad_s)
        for o in sorted(hist)[:-cfg.trend_orbits]:
            del hist[o]
        orbits = sorted(o for o in hist if o <= w.orbit)[-cfg.trend_orbits:]
        trend = noise_trend(orbits, [hist[o][0] for o in orbits], [hist[o][1] for o in orbits],
                            min_rise_per_orbit=cfg.trend_min_rise_per_orbit)
        self.failing[g] = trend.failing
        if trend.failing:
            quality |= GyroCalibration.QUALITY_FAILING
        share = gyro_information_share(fit.noise.sigma_rad_s)
        self.fits[(w.orbit, g)] = {
            "predicted_rate_rad_s": fit.predicted_rate_rad_s,
            "predicted_rate_err_rad_s": fit.predicted_rate_err_rad_s,
            "drift_z_correlation": fit.drift_z_correlation,
            "drift_z_correlation_centred": fit.drift_z_correlation_centred,
            "wave_hz": fit.wave.frequency_hz if fit.wave else None,
            "wave_rad_s": fit.wave.amplitude_rad_s if fit.wave else None,
            "chi2_dof": fit.chi2_dof, "bursts": len(fit.bursts),
            "information_share": share, "noise_trend": trend,
            "mean_scan_rate_rad_s": fit.mean_scan_rate_rad_s,
            "drift_knots": (fit.drift_knot_obt_ticks, fit.drift_curve_rad_s)}
        for k in [k for k in self.fits if k[0] < w.orbit - cfg.trend_orbits]:
            del self.fits[k]
        self._terms_version += 1
        return GyroCalibration(
            stamp_utc_ns=stamp, orbit=max(int(w.orbit), 0), gyro_id=g,
            response=np.asarray(fit.response, float), drift_rad_s=float(fit.drift_rad_s),
            covariance=np.asarray(fit.covariance, float).reshape(16),
            noise_rad_s=float(fit.noise.sigma_rad_s), lag1_correlation=float(fit.noise.lag1),
            n_used=int(fit.n_used), n_rejected=int(fit.n_readings - fit.n_used),
            excluded_start_obt_s=np.array([s for s, _ in stretches], float) / OBT_TICK_HZ,
            excluded_end_obt_s=np.array([e for _, e in stretches], float) / OBT_TICK_HZ,
            quality=quality)

    def _find_destorages(self, w: Window, gids, reach) -> list[tuple[int, int]]:
        """The de-storages in the window's reach (a whole test when it starts in the orbit):
        their spin intervals; those starting in the orbit itself go out on the topic."""
        self._pending_destorages = {}
        if len(gids) < 3:
            return []
        common = reach[gids[0]][0]
        for g in gids[1:]:
            common = np.intersect1d(common, reach[g][0], assume_unique=True)
        if len(common) < 64:
            return []
        series = [reach[g][1][np.searchsorted(reach[g][0], common)] for g in gids]
        sigmas = [max(robust_sigma(np.diff(s)) / np.sqrt(2.0), 1e-12) for s in series]
        utc_lo, utc_hi = self._utc_of(float(common[0])), self._utc_of(float(common[-1]))
        tested = sorted({g for day, g in self.tests if day <= utc_hi and day + DAY_S > utc_lo})
        integration = self.meta[gids[0]][1]
        try:
            found: list[DestorageTimes] = find_destorages(tested, common, series, sigmas,
                                                          integration, running_ids=gids,
                                                          memo=self._ramp_memo)
        except (ValueError, np.linalg.LinAlgError) as exc:
            self.reject("destorage_fit_failed", f"orbit {w.orbit}: {exc}")
            return []
        spans = []
        for d in found:
            spans += list(d.intervals_obt_ticks())
            start = float(d.spin_up.start_obt_ticks)
            if not w.own(np.array([start]))[0]:
                continue
            sigma = float(max(d.spin_up.start_err_s, d.spin_up.end_err_s,
                              d.spin_down.start_err_s, d.spin_down.end_err_s))
            day = int(np.floor(self._utc_of(start) / DAY_S))
            self._pending_destorages[(int(d.gyro_id), day)] = GyroDestorage(
                stamp_utc_ns=stamp_ns(self._utc_of(float(d.spin_down.end_obt_ticks))),
                gyro_id=int(d.gyro_id),
                spin_up_start_obt_ticks=int(round(d.spin_up.start_obt_ticks)),
                spin_up_end_obt_ticks=int(round(d.spin_up.end_obt_ticks)),
                spin_down_start_obt_ticks=int(round(d.spin_down.start_obt_ticks)),
                spin_down_end_obt_ticks=int(round(d.spin_down.end_obt_ticks)),
                sigma_s=sigma if np.isfinite(sigma) else 0.0)
        return spans

    # -- calibrated rates ---------------------------------------------------------------------
    def _orbit_of(self, ticks: np.ndarray) -> np.ndarray:
        """Orbit number of each OBT (-1: before every apogee known)."""
        if not self.boundaries:
            return np.full(len(ticks), -1)
        starts = np.array([b[1] for b in self.boundaries], np.int64)
        numbers = np.array([b[0] for b in self.boundaries], np.int64)
        k = np.searchsorted(starts, ticks, side="right") - 1
        return np.where(k >= 0, numbers[np.maximum(k, 0)], numbers[0] - 1)

    def _calibration_terms(self, orbit: int, g: int) -> GyroCalibrationTerms:
        """One published calibration with what this stage kept of its fit (span of the
        readings, drift curve, periodic residual)."""
        c = self.latest[g][orbit]
        f = self.fits.get((orbit, g), {})
        first, last = f.get("span_obt_ticks", (0, 0))
        knots, curve = f.get("drift_knots", (np.zeros(0, np.int64), np.zeros(0)))
        return GyroCalibrationTerms(
            g, c.response, c.drift_rad_s, c.covariance.reshape(4, 4), c.noise_rad_s,
            lag1=c.lag1_correlation, orbit=orbit, first_obt_ticks=first, last_obt_ticks=last,
            knot_obt_ticks=knots, knot_drift_rad_s=curve, wave_rad_s=f.get("wave_rad_s") or 0.0,
            wave_hz=f.get("wave_hz") or 0.0)

    def _terms_for(self, orbit: int) -> list[tuple[int, GyroCalibrationTerms]] | None:
        """Per gyro the latest usable calibration of an orbit <= orbit - 2 (module docstring);
        None while orbit - 2 is still open (not decided yet). Each with the drifts' wander
        rate from every calibration held of an orbit <= orbit - 2 (:func:`drift_walk_rate`:
        only what was published before the orbit began)."""
        if not self.final and (self.windows.closed_through is None
                               or self.windows.closed_through < orbit - 2):
            return None
        key = (orbit, self.final)
        memo = self._terms_memo.get(key)
        if memo is not None and memo[0] == self._terms_version:
            return memo[1]
        terms = self._terms_now(orbit)
        self._terms_memo[key] = (self._terms_version, terms)
        return terms

    def _terms_now(self, orbit: int) -> list[tuple[int, GyroCalibrationTerms]]:
        """:meth:`_terms_for` from what is held now."""
        oldest = orbit - 2 - self.config.calibration_max_age_orbits
        terms, histories, scan = [], [], []
        for g in sorted(self.latest):
            held = sorted(o for o, c in self.latest[g].items() if o <= orbit - 2
                          and not c.quality & GyroCalibration.QUALITY_NO_DATA)
            histories.append([self._calibration_terms(o, g) for o in held])
            cals = [o for o in held if o >= oldest]
            if cals:
                terms.append((max(cals), histories[-1][held.index(max(cals))]))
                scan.append(self.fits.get((max(cals), g), {}).get("mean_scan_rate_rad_s", np.nan))
        if terms:
            ref = np.array([0.0, 0.0, np.nanmean(scan) if np.isfinite(scan).any() else 0.0])
            q = drift_walk_rate(histories, ref)
            terms = [(o, dataclasses.replace(t, drift_walk_rad2_s3=q)) for o, t in terms]
        return terms

    def _rates_ready_until(self) -> float:
        if self.final:
            return np.inf
        if not self.gyro_watermark:
            return -np.inf
        marks = self.gyro_watermark.values()
        lag = self.config.rate_lag_s * OBT_TICK_HZ
        return max(float(min(marks)), float(max(marks)) - lag)

    def _frames(self, lo: int, hi: int, gids) -> tuple[np.ndarray, np.ndarray]:
        """Frame starts in [lo, hi) read by any of ``gids`` and the (n, k) readings."""
        # the rows are sorted: [lo, hi) by a search, not a pass over everything held
        held = {}
        for g in gids:
            if g in self.rows:
                t = self.rows[g]["obt"]
                i, j = np.searchsorted(t, [lo, hi])
                held[g] = (t[i:j], self.rows[g]["rate"][i:j])
        parts = [held[g][0] for g in gids if g in held]
        ticks = np.unique(np.concatenate(parts)) if parts else np.zeros(0, np.int64)
        y = np.full((len(ticks), len(gids)), np.nan)
        for j, g in enumerate(gids):
            if g not in held:
                continue
            t, r = held[g]
            k = np.clip(np.searchsorted(t, ticks), 0, max(len(t) - 1, 0))
            hit = (t[k] == ticks) if len(t) else np.zeros(len(ticks), bool)
            y[hit, j] = r[k[hit]]
        return ticks, y

    def _emit_rates(self) -> list[Emitted]:
        """Rate blocks of the fixed grid whose frames every gyro has delivered and whose
        calibration is decided (module docstring)."""
        if not self.rows:
            return []
        ready = self._rates_ready_until()
        step = FRAME_TICKS * self.config.rate_block_frames
        if self.rates_done is not None and self.rates_done + step > ready:
            return []                         # the next bin is not ready (most blocks)
        first = min(int(r["obt"][0]) for r in self.rows.values() if r.size) if any(
            r.size for r in self.rows.values()) else None
        if first is None:
            return []
        start = self.rates_done if self.rates_done is not None else (first // step) * step
        out: list[Emitted] = []
        ready_blocks: list[tuple] = []
        last_tick = max(int(r["obt"][-1]) for r in self.rows.values() if r.size)
        while start <= last_tick and start + step <= ready:
            lo, hi = start, start + step
            # split the bin at orbit boundaries
            cuts = [lo] + [b for _, b in self.boundaries if lo < b < hi] + [hi]
            pending = False
            blocks = []
            for a, b in zip(cuts[:-1], cuts[1:]):
                orbit = int(self._orbit_of(np.array([a], np.int64))[0])
                terms = self._terms_for(orbit)
                if terms is None:
                    pending = True
                    break
                blocks.append((a, b, orbit, terms))
            if pending:
                break
            ready_blocks += blocks
            start = hi
            self.rates_done = start
        # the rates of consecutive blocks of one orbit (one calibration) computed at once: the
        # gyro blocks come in bunches (held until the orbit events pass them), and the
        # per-frame arithmetic is the same in one call as in many
        while ready_blocks:
            orbit = ready_blocks[0][2]
            n = next((i for i, blk in enumerate(ready_blocks) if blk[2] != orbit),
                     len(ready_blocks))
            n = min(n, MAX_RATE_GROUP_BINS)
            group, ready_blocks = ready_blocks[:n], ready_blocks[n:]
            out += self._rate_group([(a, b) for a, b, _, _ in group], group[0][3])
        return out

    def _rate_group(self, bins, terms) -> list[Emitted]:
        """The RateBlocks of consecutive bins [a, b) sharing ``terms`` (:meth:`_rate_block`
        each), the rates of all computed in one call."""
        lo, hi = bins[0][0], bins[-1][1]
        if not terms:
            ticks, _ = self._frames(lo, hi, sorted(self.rows))
            self.counts["rate_frames_no_calibration"] += len(ticks)
            return []
        ticks, rates = self._rates_for(lo, hi, terms)
        if rates is None:
            return []
        out: list[Emitted] = []
        for a, b in bins:
            i, j = (int(x) for x in np.searchsorted(ticks, [a, b]))
            if j > i:
                part = type(rates)(**{f.name: getattr(rates, f.name)[i:j]
                                      for f in dataclasses.fields(rates)})
                out += self._rate_block(terms, ticks[i:j], part)
        return out

    def _rates_for(self, lo: int, hi: int, terms, *, omega_only: bool = False) -> tuple:
        """The calibrated rates of the frames in [lo, hi), bin by bin of the fixed grid: each
        bin's noise bursts found in its readings and those of the bin before
        (:func:`.calibrated.burst_noise_scale`; what a live system has when it publishes the
        bin), the same whether the bin goes out or an orbit's diagnostics take it.

        Each bin's burst factors and rates are kept (:attr:`_bin_memo`) with the readings and
        the calibration figures they came from: the orbit's diagnostics (``omega_only``: the
        rates without their covariance) take the same bins again, and get them from there
        when neither changed."""
        tl = [t for _, t in terms]
        gids = [t.gyro_id for t in tl]
        key = tuple((t.gyro_id, t.noise_rad_s, t.lag1, t.wave_hz, t.wave_rad_s, t.drift_rad_s,
                     tuple(np.asarray(t.response, float))) for t in tl)
        step = FRAME_TICKS * self.config.rate_block_frames
        bins = range((lo // step) * step, hi, step)
        if not bins:
            return np.zeros(0, np.int64), None
        # every bin's two-bin read sliced from one read: the same frames and readings
        all_t, all_y = self._frames(bins[0] - step, bins[-1] + step, gids)
        edges = np.searchsorted(all_t, [b + d for b in bins for d in (-step, step)])
        parts, entries = [], []
        for n, b in enumerate(bins):
            i0, i2 = (int(x) for x in edges[2 * n:2 * n + 2])
            ticks, y = all_t[i0:i2], all_y[i0:i2]
            a, c = max(lo, b), min(hi, b + step)
            own = slice(*(int(x) for x in np.searchsorted(ticks, [a, c])))
            memo = self._bin_memo.get((a, c))
            if memo is None or memo["key"] != key or not (
                    np.array_equal(memo["ticks"], ticks)
                    and np.array_equal(memo["y"], y, equal_nan=True)):
                scale = burst_noise_scale(ticks, y, np.isfinite(y), tl)
                memo = self._bin_memo[(a, c)] = {"key": key, "ticks": ticks, "y": y,
                                                 "scale": scale[own], "omega": None}
            entries.append(memo)
            parts.append((ticks[own], y[own], memo["scale"]))
        ticks = np.concatenate([p[0] for p in parts])
        if not len(ticks):
            return ticks, None
        # the rates of a frame are its own arithmetic, whichever frames share the call: only
        # the bins without them are computed for the diagnostics
        todo = [n for n, m in enumerate(entries) if not omega_only or m["omega"] is None]
        rates = None
        if todo:
            t_do = np.concatenate([parts[n][0] for n in todo])
            y = np.concatenate([parts[n][1] for n in todo])
            scale = np.concatenate([parts[n][2] for n in todo])
            rates = calibrated_rates(t_do, y, np.isfinite(y), tl, noise_scale=scale,
                                     with_calibration_error=not omega_only)
            at = 0
            for n in todo:
                entries[n]["omega"] = rates.omega_rad_s[at:at + len(parts[n][0])]
                at += len(parts[n][0])
        if omega_only:
            return ticks, np.concatenate([m["omega"] for m in entries])
        return ticks, rates

    def _rate_block(self, terms, ticks, rates) -> list[Emitted]:
        """The RateBlock of one bin's frames ``ticks`` and their calibrated ``rates``."""
        good = np.all(np.isfinite(rates.omega_rad_s), axis=1)
        self.counts["rate_frames_few_gyros"] += int((~good).sum())
        if not good.any():
            return []
        cov = rates.cov_rad2_s2[good][:, list(RATE_COV_ORDER)]
        self.counts["rate_frames"] += int(good.sum())
        return [(GYRO_RATES, RateBlock(
            stamp_utc_ns=stamp_ns(self._utc_of(float(ticks[good][0]))),
            obt_ticks=ticks[good].astype(np.uint64),
            wx_rad_s=rates.omega_rad_s[good, 0], wy_rad_s=rates.omega_rad_s[good, 1],
            wz_rad_s=rates.omega_rad_s[good, 2], covariance=cov,
            calibration_orbit=int(max(o for o, _ in terms)),
            gyro_ids=np.array([t.gyro_id for _, t in terms], np.uint8)))]

    def _rate_residuals(self, w: Window, omegas: dict) -> None:
        """Per-orbit rms of the calibrated rates (the calibration the orbit's rates used)
        minus the reconstructed rates integrated over the same readings, per axis."""
        if w.start is None or not omegas:
            return
        saved = self.final
        self.final = True                       # the calibration used, decided or not yet
        terms = self._terms_for(w.orbit)
        self.final = saved
        if not terms:
            return
        lo = int(w.start)
        hi = int(w.end) if w.end is not None else int(max(t[-1] for t, *_ in omegas.values())) + 1
        ticks, omega_c = self._rates_for(lo, hi, terms, omega_only=True)
        if omega_c is None:
            return
        g0 = max(omegas, key=lambda g: len(omegas[g][0]))
        t, _, omega, valid = omegas[g0]
        k = np.searchsorted(t, ticks)
        k = np.clip(k, 0, len(t) - 1)
        hit = (t[k] == ticks) & valid[k] & np.all(np.isfinite(omega_c), axis=1)
        if hit.sum() < 10:
            return
        diff = omega_c[hit] - omega[k[hit]]
        self.rate_rms[w.orbit] = np.sqrt(np.mean(diff ** 2, axis=0))
        for o in [o for o in self.rate_rms if o < w.orbit - self.config.trend_orbits]:
            del self.rate_rms[o]

    # -- time, memory ---------------------------------------------------------------------------
    def _utc_of(self, ticks: float) -> float:
        """UTC of an OBT from the orbit events (linear between them, 1 s per s beyond)."""
        if not self.events_obt:
            return float(ticks) / OBT_TICK_HZ
        x, y = self.events_obt, self.events_utc
        if len(x) == 1 or ticks <= x[0]:
            return y[0] + (ticks - x[0]) / OBT_TICK_HZ
        if ticks >= x[-1]:
            return y[-1] + (ticks - x[-1]) / OBT_TICK_HZ
        return float(np.interp(ticks, x, y))

    def _obt_of(self, utc_s: float) -> float:
        if not self.events_obt:
            return np.nan
        x, y = self.events_utc, self.events_obt
        if len(x) == 1 or utc_s <= x[0]:
            return y[0] + (utc_s - x[0]) * OBT_TICK_HZ
        if utc_s >= x[-1]:
            return y[-1] + (utc_s - x[-1]) * OBT_TICK_HZ
        return float(np.interp(utc_s, x, y))

    def _trim(self) -> None:
        if self.windows.closed_through is None:
            return
        self.windows.trim()
        keep = self.windows.keep_from()
        if self.rates_done is not None:
            # the bin before the next rates' bin: its readings tell bursts (_rates_for)
            keep = min(keep, float(self.rates_done - FRAME_TICKS * self.config.rate_block_frames))
        if keep == self._trimmed_to:
            return                    # nothing more to drop (trimming costs a pass per gyro)
        self._trimmed_to = keep
        for r in self.rows.values():
            r.trim_before(keep)
        for k in [k for k in self._bin_memo if k[1] <= keep]:
            del self._bin_memo[k]
        self.att.trim_before(keep - 4 * FRAME_TICKS)
        old = [b for b in self.boundaries if b[1] < keep]
        if len(old) > 1:
            del self.boundaries[:len(old) - 1]
        for g in self.latest:
            for o in sorted(self.latest[g])[:-8]:
                del self.latest[g][o]
                self._terms_version += 1
        for k in [k for k in self._terms_memo if k[0] < self.windows.closed_through - 2]:
            del self._terms_memo[k]
        for k in [k for k, d in self.destorages.items()
                  if d.spin_down_end_obt_ticks < keep - 2 * self.windows.max_overlap]:
            del self.destorages[k]

    # -- diagnostics ----------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "orbits_solved": self.windows.closed_through if self.windows.closed_through
            is not None else -1,
            "calibrations_published": self.counts["calibrations"],
            "destorages_found": self.counts["destorages"],
            "rate_frames_published": self.counts["rate_frames"],
            "rate_frames_no_calibration": self.counts["rate_frames_no_calibration"],
            "rate_frames_few_gyros": self.counts["rate_frames_few_gyros"],
            "revisions": self.windows.revisions, "late_readings": self.windows.late,
            "failing_gyros": int(sum(self.failing.values())),
        }
        if self.rate_rms:
            last = max(self.rate_rms)
            rms = self.rate_rms[last]
            out["last_rate_rms_orbit"] = last
            out["last_rate_rms_rad_s"] = float(np.max(rms))
            for axis, v in zip("xyz", rms):
                out[f"last_rate_rms_{axis}_rad_s"] = float(v)
        for g in sorted(self.latest):
            if not self.latest[g]:
                continue
            o = max(self.latest[g])
            c = self.latest[g][o]
            out[f"gyro{g}.orbit"] = o
            out[f"gyro{g}.noise_rad_s"] = c.noise_rad_s
            out[f"gyro{g}.lag1"] = c.lag1_correlation
            out[f"gyro{g}.failing"] = "failing" if self.failing.get(g) else "ok"
            f = self.fits.get((o, g))
            if f is not None:
                for n, v in f["information_share"].items():
                    out[f"gyro{g}.information_share_deg{n}"] = float(v)
                if f["wave_hz"] is not None:
                    out[f"gyro{g}.wave_hz"] = f["wave_hz"]
                    out[f"gyro{g}.wave_rad_s"] = f["wave_rad_s"]
                out[f"gyro{g}.drift_z_correlation"] = f["drift_z_correlation"]
                out[f"gyro{g}.drift_z_correlation_centred"] = f["drift_z_correlation_centred"]
                out[f"gyro{g}.noise_trend_per_orbit"] = f["noise_trend"].slope_per_orbit
        return out
