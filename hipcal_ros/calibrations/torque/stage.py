"""The torque calibration stage (seed 8.5-8.6), ROS-free: eq. 8.7/8.8 per orbit on the OBT
axis from the reconstructed rates, with the times, positions and exclusions taken from the
data (:func:`.fit.calibrate_orbit` does the numbers).

Inputs: the reconstructed attitude ``/hipparcos/att/reconstructed`` (rates and quaternions per
frame), the ephemeris ``/hipparcos/orbit/ephemeris`` (positions, interpolated to the frames by
a cubic spline), the orbit events ``/hipcal/orbit/events`` (the apogees' ``obt_ticks`` cut the
OBT axis into orbits; their ``utc_s``/``obt_ticks`` pairs are the coarse OBT -> UTC), the clock
solutions ``/hipcal/clock/solution`` (OBT -> UTC of the frames through
:class:`~hipcal_ros.clock_model.ClockModel`; where none covers a frame the coarse map is used
and the orbit flagged QUALITY_MISSING_INPUT), the raw firings ``/hipparcos/tm/thrusters``
(each firing frame starts a new stretch of the derivative; the thruster node's per-firing
velocity changes, ``/hipcal/thruster/firings``, can later replace this and join the
stretches), the gyro node's de-storages ``/hipcal/gyro/destorage`` (spin-up and spin-down
excluded, the run between them an additional-gyro interval of section 8.6) and the operations
reports ``/hipparcos/ops/events`` (sun-pointing intervals).

How it streams (:mod:`hipcal_ros.framework.windows`): an orbit's window closes once every
input's watermark (OBT) has passed its end plus ``margin_s``: attitude, firings (or the
attitude by ``thruster_silence_s`` where no firing comes), ephemeris (its UTC mapped to OBT
by the orbit events), clock solutions (the end of the latest one) and the gyro node's
progress (a GyroCalibration of orbit N: every de-storage starting before orbit N + 1 is out).
Clock solutions and de-storages are kept in a :class:`~hipcal_ros.framework.windows.Join`: a
revision (or one arriving after the orbit closed) re-solves the orbits it overlaps,
published as revision + 1 only when the numbers changed. Everything is decided by data time,
never by arrival order. Memory: rows older than every open or revisable window are dropped.
"""
from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from ...blocks import (
    AttitudeBlock,
    ClockSolution,
    EphemerisBlock,
    GyroCalibration,
    GyroDestorage,
    OperationsEvent,
    OrbitEvent,
    ThrusterBlock,
    TorqueCalibration,
    stamp_ns,
)
from ...clock_model import ClockModel, ClockModelError
from ...estimators.base import Emitted, Limit, Stage, option
from ...framework.windows import Join, OrbitWindows, Samples, Watermarks, Window
from ...mission.constants import FRAME_TICKS, OBT_TICK_HZ
from ...mission.eclipse import sunlit_fraction
from ...mission.geometry import sun_geocentric_m
from ...topics import (
    ATTITUDE,
    CLOCK_SOLUTION,
    EPHEMERIS,
    GYRO_CALIBRATION,
    GYRO_DESTORAGE,
    OPS_EVENTS,
    ORBIT_EVENTS,
    THRUSTER_FIRINGS_RAW,
    TORQUE_CALIBRATION,
)
from ..gyro.stage import AppendSamples
from . import fit as core
from .fit import TorqueConfig, TorqueSolution, calibrate_orbit

FRAME_S = FRAME_TICKS / OBT_TICK_HZ
Q = TorqueCalibration


def message_quality(core_quality: int, coarse_time: bool, cut_short: bool, n_used: int) -> int:
    """TorqueCalibration.quality from the core's Q_* bits and the stage's own findings (the
    message's named bits; impulsive hits are counted in status, not a quality problem)."""
    q = 0
    if cut_short or core_quality & core.Q_CUT_SHORT:
        q |= Q.QUALITY_CUT_SHORT
    if core_quality & core.Q_TOO_LITTLE_DATA:
        q |= Q.QUALITY_FEW_SAMPLES | (Q.QUALITY_NO_DATA if n_used == 0 else 0)
    if coarse_time or core_quality & core.Q_COARSE_TIME:
        q |= Q.QUALITY_MISSING_INPUT
    if core_quality & (core.Q_UNDETERMINED | core.Q_ECLIPSE_MOMENT_FIXED):
        q |= Q.QUALITY_UNDETERMINED
    if core_quality & core.Q_SUN_POINTING:
        q |= Q.QUALITY_SUN_POINTING
    if core_quality & core.Q_ILL_CONDITIONED:
        q |= Q.QUALITY_ILL_CONDITIONED
    if core_quality & core.Q_NAN_RATES:
        q |= Q.QUALITY_NAN_RATES
    return q


def published_terms(sol: TorqueSolution, runs, orbit_s: float):
    """TorqueCalibration's ``term``/``value_rad_s2``/``sigma_rad_s2`` from a solution.

    The x and y constants are the orbit's mean torques (as the simulator's truth and Table 8.4
    take them): the core's constants (no additional rotor) plus each additional gyro's offset
    times its share of the orbit, the error from the fit's covariance. The offsets
    themselves (section 8.6: the constants' change while gyro N runs beside the others, rad/s^2)
    follow as ``x:gyroN`` and ``y:gyroN``. ``runs``: (gyro id, seconds it ran in the orbit)
    in the order of ``sol.gyro_offsets``; ``orbit_s``: the orbit's span of frames, s."""
    terms = list(sol.term)
    values = np.asarray(sol.value_rad_s2, float).copy()
    sigmas = np.asarray(sol.sigma_rad_s2, float).copy()
    if not sol.gyro_offsets or not orbit_s > 0 or len(runs) != len(sol.gyro_offsets):
        return terms, values, sigmas
    names = list(sol.parameters)
    cov = np.asarray(sol.covariance, float)
    full = cov.shape == (len(names), len(names))
    extra_t, extra_v, extra_s = [], [], []
    for k, axis in enumerate("xy"):
        c = terms.index(f"{axis}:const")
        grad = np.zeros(len(names))
        if full:
            grad[names.index(f"{axis}:const")] = 1.0
        total = values[c]
        var_plain = sigmas[c] ** 2
        for i, ((gid, on_s), off) in enumerate(zip(runs, sol.gyro_offsets)):
            share = on_s / orbit_s
            value, sigma = off["offset_rad_s2"][k], off["sigma_rad_s2"][k]
            total = total + share * value
            var_plain += (share * sigma) ** 2
            if full:
                # offset x = (wz / Ixx) hy, offset y = -(wz / Iyy) hx (fit.solve_orbit)
                h = f"gyro{i}:{'hy' if axis == 'x' else 'hx'}"
                momentum = off["rotor_momentum_nms"][1 - k]
                factor = value / momentum if momentum else 0.0
                grad[names.index(h)] += share * factor
            extra_t.append(f"{axis}:gyro{gid}")
            extra_v.append(value)
            extra_s.append(sigma)
        values[c] = total
        used = np.flatnonzero(grad)     # undetermined parameters' rows may be NaN
        sigmas[c] = (float(np.sqrt(grad[used] @ cov[np.ix_(used, used)] @ grad[used]))
                     if full and np.isfinite(total) else float(np.sqrt(var_plain)))
    return (terms + extra_t, np.concatenate([values, extra_v]),
            np.concatenate([sigmas, extra_s]))


@dataclasses.dataclass
class TorqueStageConfig(TorqueConfig):
    """The core's parameters (:class:`.fit.TorqueConfig`) and the stage's."""
    margin_s: float = option(600.0, "how far past an orbit's end every input must be before "
                             "the orbit is solved, s", min_value=0.0)
    revision_horizon_s: float = option(86400.0, "how long a solved orbit stays open to "
                                       "revision by a revised clock solution or de-storage, s",
                                       min_value=0.0)
    thruster_silence_s: float = option(3600.0, "no firing this long behind the attitude: the "
                                       "firings count as passed (the controller fires every "
                                       "few minutes), s", min_value=0.0)
    spin_margin_s: float = option(120.0, "frames this close to a de-storage spin-up or "
                                  "spin-down are excluded too, s", min_value=0.0)
    diag_max_rms_residual_rad_s2: float = option(
        2.0e-9, "/diagnostics WARN when the last orbit's rms residual of the accelerations is "
        "above this, rad/s^2 (~0.4 mas/s^2)", min_value=0.0)
    diag_max_condition: float = option(1.0e6, "/diagnostics WARN when the last orbit's "
                                       "condition number is above this", min_value=1.0)


@dataclasses.dataclass(frozen=True)
class OrbitResult:
    orbit: int
    calibration: TorqueCalibration
    revision: int = 0


def _same(a: OrbitResult, b: OrbitResult) -> bool:
    x, y = a.calibration, b.calibration
    return (x.quality == y.quality and x.n_used == y.n_used
            and all(np.array_equal(np.asarray(getattr(x, f), float),
                                   np.asarray(getattr(y, f), float), equal_nan=True)
                    for f in ("value_rad_s2", "sigma_rad_s2", "inertia_ratio",
                              "sigma_inertia_ratio", "magnetic_moment_am2",
                              "eclipse_magnetic_moment_z_am2", "rms_residual_rad_s2")))


class TorqueStage(Stage):
    """Torque calibration per orbit (module docstring)."""

    name = "torque"
    inputs = (ATTITUDE, EPHEMERIS, ORBIT_EVENTS, CLOCK_SOLUTION, THRUSTER_FIRINGS_RAW,
              GYRO_DESTORAGE, GYRO_CALIBRATION, OPS_EVENTS)
    outputs = (TORQUE_CALIBRATION,)
    Config = TorqueStageConfig
    limits = (Limit("last_rms_residual_rad_s2", "rms residual of the accelerations",
                    above="diag_max_rms_residual_rad_s2", unit="mas/s^2",
                    scale=1.0 / 4.84813681109536e-09),
              Limit("last_condition_number", "condition number of the fit",
                    above="diag_max_condition"))

    def __init__(self, config: TorqueStageConfig, report=None):
        super().__init__(config, report)
        hz = OBT_TICK_HZ
        self.watermarks = Watermarks(["attitude", "thrusters", "ephemeris", "clock", "gyro"])
        self.windows: OrbitWindows[OrbitResult] = OrbitWindows(
            overlap=0.0, margin=config.margin_s * hz, horizon=config.revision_horizon_s * hz,
            watermarks=self.watermarks)
        self.att = AppendSamples({"obt": np.int64, "qx": float, "qy": float, "qz": float,
                            "qw": float, "wx": float, "wy": float, "wz": float},
                           key="obt", time="obt")
        self.eph = Samples({"utc_ns": np.int64, "x": float, "y": float, "z": float},
                           key="utc_ns", time="utc_ns")
        self.firings = Samples({"obt": np.int64}, key="obt", time="obt")
        self.join: Join = Join(["clock", "destorage"])
        self.events_obt: list[float] = []
        self.events_utc: list[float] = []
        self.apogees: dict[int, int] = {}                  # orbit -> apogee obt_ticks
        self.sun_pointing: list[list[float]] = []          # [start, end] UTC
        self.eph_utc_watermark = -np.inf
        self.firing_watermark = -np.inf
        self.last: dict[str, Any] = {}
        self.seconds: list[float] = []
        self.counts = {"calibrations": 0, "no_numbers": 0, "coarse_time": 0, "hits": 0}

    # -- input -----------------------------------------------------------------------------
    def on_block(self, topic: str, block) -> list[Emitted]:
        out: list[Emitted] = []
        if topic == ORBIT_EVENTS:
            self._add_event(block)
        elif topic == ATTITUDE:
            self._add_attitude(block)
        elif topic == EPHEMERIS:
            self._add_ephemeris(block)
        elif topic == THRUSTER_FIRINGS_RAW:
            self._add_firings(block)
        elif topic == CLOCK_SOLUTION:
            out += self._add_clock(block)
        elif topic == GYRO_DESTORAGE:
            out += self._add_destorage(block)
        elif topic == GYRO_CALIBRATION:
            self._add_gyro_progress(block)
        elif topic == OPS_EVENTS:
            self._add_ops(block)
        return out + self._process()

    def on_end(self) -> list[Emitted]:
        self.watermarks.end()
        out = self._process()
        for w in self.windows.closing(True, self._has_data):
            out += self._publish(w, self._solve(w))
        return out

    def _add_event(self, event: OrbitEvent) -> None:
        ticks = int(event.obt_ticks)
        if ticks <= 0:
            self.reject("event_without_obt", f"{event.kind} of orbit {event.orbit}: no OBT")
            return
        if np.isfinite(event.utc_s) and (not self.events_obt or ticks > self.events_obt[-1]):
            self.events_obt.append(float(ticks))
            self.events_utc.append(float(event.utc_s))
            del self.events_obt[:-64], self.events_utc[:-64]
        if event.kind != "apogee":
            return
        if not self.windows.add_boundary(int(event.orbit), float(ticks)):
            self.reject("event_not_increasing", f"apogee of orbit {event.orbit}")
            return
        self.apogees[int(event.orbit)] = ticks

    def _add_attitude(self, block: AttitudeBlock) -> None:
        ticks = np.asarray(block.obt_ticks, np.int64)
        if not ticks.size:
            return
        dirty = self.windows.affected(ticks.astype(float), revised=False)
        if dirty:
            self.reject("late_attitude", "attitude of a solved orbit", len(ticks))
        self.att.merge({"obt": ticks, "qx": block.qx, "qy": block.qy, "qz": block.qz,
                        "qw": block.qw, "wx": block.wx_rad_s, "wy": block.wy_rad_s,
                        "wz": block.wz_rad_s}, 0)
        top = float(ticks.max())
        self.windows.advance(top)
        self.watermarks.advance("attitude", top)
        # the firings count as passed where none came for thruster_silence_s
        silent = top - self.config.thruster_silence_s * OBT_TICK_HZ
        self.watermarks.advance("thrusters", max(self.firing_watermark, silent))

    def _add_ephemeris(self, block: EphemerisBlock) -> None:
        utc = np.asarray(block.utc_s, float)
        ok = np.isfinite(utc) & np.isfinite(block.x_m) & np.isfinite(block.y_m) & np.isfinite(block.z_m)
        if (~ok).any():
            self.reject("ephemeris_nan", "ephemeris rows with NaN", int((~ok).sum()))
        if not ok.any():
            return
        self.eph.merge({"utc_ns": np.round(utc[ok] * 1e9).astype(np.int64),
                        "x": np.asarray(block.x_m)[ok], "y": np.asarray(block.y_m)[ok],
                        "z": np.asarray(block.z_m)[ok]}, int(getattr(block, "revision", 0)))
        self.eph_utc_watermark = max(self.eph_utc_watermark, float(utc[ok].max()))

    def _add_firings(self, block: ThrusterBlock) -> None:
        ticks = np.unique(np.asarray(block.obt_ticks, np.int64))
        if not ticks.size:
            return
        if self.windows.affected(ticks.astype(float), revised=False):
            self.reject("late_firings", "firings of a solved orbit", len(ticks))
        self.firings.merge({"obt": ticks}, 0)
        self.firing_watermark = max(self.firing_watermark, float(ticks.max()))
        self.watermarks.advance("thrusters", self.firing_watermark)

    def _add_clock(self, s: ClockSolution) -> list[Emitted]:
        lo, hi = float(s.obt_start_ticks), float(s.obt_end_ticks)
        span = self.join.add("clock", int(s.orbit), lo, hi, s, int(s.revision))
        self.watermarks.advance("clock", hi)
        return self._resolve(span, lo, hi)

    def _add_destorage(self, d: GyroDestorage) -> list[Emitted]:
        lo, hi = float(d.spin_up_start_obt_ticks), float(d.spin_down_end_obt_ticks)
        if not hi > lo:
            self.reject("destorage_times", f"gyro {d.gyro_id}: spin-down before spin-up")
            return []
        span = self.join.add("destorage", (int(d.gyro_id), int(d.spin_up_start_obt_ticks) //
                                           int(OBT_TICK_HZ * 43200)), lo, hi, d,
                             int(d.revision))
        return self._resolve(span, lo, hi)

    def _resolve(self, span, lo: float, hi: float) -> list[Emitted]:
        """Re-solve the solved orbits a revised (or late) joined item overlaps."""
        if span is None:
            span = (lo, hi)
        keep = self.windows.keep_from()
        out: list[Emitted] = []
        for w in self.windows.overlapping(*span):
            if self.windows.revisable(w, keep):
                out += self._publish(w, self._solve(w))
        return out

    def _add_gyro_progress(self, c: GyroCalibration) -> None:
        nxt = [t for o, t in self.apogees.items() if o > int(c.orbit)]
        if nxt:
            self.watermarks.advance("gyro", float(min(nxt)))

    def _add_ops(self, e: OperationsEvent) -> None:
        if e.kind == "sun_pointing_start":
            self.sun_pointing.append([float(e.utc_s), np.inf])
        elif e.kind == "sun_pointing_end":
            open_ = [iv for iv in self.sun_pointing if iv[1] == np.inf and iv[0] <= e.utc_s]
            if open_:
                open_[-1][1] = float(e.utc_s)
            else:
                self.sun_pointing.append([-np.inf, float(e.utc_s)])
        self.sun_pointing.sort()

    # -- orbits -----------------------------------------------------------------------------
    def _process(self) -> list[Emitted]:
        if np.isfinite(self.eph_utc_watermark) and self.events_obt:
            self.watermarks.advance("ephemeris", self._obt_of(self.eph_utc_watermark))
        out: list[Emitted] = []
        for w in self.windows.closing(False, self._has_data):
            out += self._publish(w, self._solve(w))
        self._trim()
        return out

    def _has_data(self, w: Window) -> bool:
        return bool(w.own(self.att["obt"].astype(float)).any())

    def _publish(self, w: Window, result: OrbitResult) -> list[Emitted]:
        published = self.windows.record(w.orbit, w, result, _same)
        if published is None:
            return []
        c = dataclasses.replace(published.calibration, revision=published.revision)
        self.counts["calibrations"] += 1
        return [(TORQUE_CALIBRATION, c)]

    def _utc(self, ticks: np.ndarray, lo: float, hi: float) -> tuple[np.ndarray, bool]:
        """UTC of the ticks from the clock solutions (coarse events map where none covers)."""
        utc = np.full(ticks.shape, np.nan)
        sols = self.join.within("clock", lo, hi + 1)
        if sols:
            try:
                utc, _ = ClockModel(sols).utc_s(ticks.astype(np.uint64))
            except (ClockModelError, ValueError) as exc:
                self.reject("clock_solution_unusable", str(exc))
        bad = ~np.isfinite(utc)
        if bad.any():
            utc[bad] = self._utc_of(ticks[bad].astype(float))
        return utc, bool(bad.any())

    def _solve(self, w: Window) -> OrbitResult:
        """One orbit: frames, times, positions, exclusions -> :func:`.fit.calibrate_orbit`."""
        t0 = time.process_time()
        first = w.orbit not in self.windows.solved
        cut = w.start is None or w.end is None
        t = self.att["obt"]
        own = w.own(t.astype(float))
        ticks = t[own]
        q = np.column_stack([self.att[k][own] for k in ("qx", "qy", "qz", "qw")])
        om = np.column_stack([self.att[k][own] for k in ("wx", "wy", "wz")])
        finite = np.all(np.isfinite(q), axis=1) & np.all(np.isfinite(om), axis=1)
        nan_rates = bool((~finite).any())
        if nan_rates and first:
            self.reject("nan_rates", f"orbit {w.orbit}: frames with NaN rates or attitude",
                        int((~finite).sum()))
        ticks, q, om = ticks[finite], q[finite], om[finite]
        lo = float(ticks[0]) if ticks.size else 0.0
        hi = float(ticks[-1]) if ticks.size else 0.0
        utc, coarse = self._utc(ticks, lo, hi) if ticks.size else (np.zeros(0), False)
        if coarse and first:
            self.counts["coarse_time"] += 1
            self.reject("no_clock_solution", f"orbit {w.orbit}: OBT -> UTC from the orbit "
                        "events", 1)
        reason = ""
        self._runs: list[tuple[int, float]] = []
        sol: TorqueSolution
        pos = self._positions(utc)
        if pos is None:
            reason = "no ephemeris over the orbit"
            sol = core.empty_solution(w.orbit, reason, n_used=0)
            n_frames = 0
        else:
            n_frames = ticks.size
            order_ok = ticks.size < 2 or bool(np.all(np.diff(utc) > 0))
            if not order_ok:
                reason = "OBT -> UTC not increasing"
                sol = core.empty_solution(w.orbit, reason)
            else:
                sol = self._calibrate(w, ticks, utc, q, om, pos, lo, hi)
                reason = sol.reason
        if sol.quality & core.Q_TOO_LITTLE_DATA:
            if first:
                self.reject("too_little_data", f"orbit {w.orbit}: {reason or 'no frames'}")
                self.counts["no_numbers"] += 1
            n_used = 0
        else:
            n_used = int(sol.n_used)
            self.counts["hits"] += len(sol.hits) if first else 0
        quality = message_quality(int(sol.quality) | (core.Q_NAN_RATES if nan_rates else 0),
                                  coarse, cut, n_used if n_frames else 0)
        terms, values, sigmas = published_terms(sol, self._runs, float(utc[-1] - utc[0])
                                                if utc.size > 1 else 0.0)
        stamp = stamp_ns(float(utc[-1]) if utc.size else self._utc_of(
            float(w.end) if w.end is not None else 0.0))
        cal = TorqueCalibration(
            stamp_utc_ns=stamp, orbit=max(int(w.orbit), 0), term=np.array(terms),
            value_rad_s2=values, sigma_rad_s2=sigmas,
            inertia_ratio=np.asarray(sol.inertia_ratio, float),
            sigma_inertia_ratio=np.asarray(sol.inertia_ratio_sigma, float),
            magnetic_moment_am2=np.asarray(sol.magnetic_moment_am2, float),
            eclipse_magnetic_moment_z_am2=float(sol.eclipse_magnetic_moment_z_am2),
            rms_residual_rad_s2=float(sol.rms_residual_rad_s2), n_used=n_used, quality=quality)
        if n_used:
            self.last = {"orbit": int(w.orbit), "rms": float(sol.rms_residual_rad_s2),
                         "condition": float(sol.condition_number),
                         "undetermined": len(sol.undetermined), "hits": len(sol.hits)}
        self.seconds.append(time.process_time() - t0)
        del self.seconds[:-16]
        return OrbitResult(w.orbit, cal)

    def _positions(self, utc: np.ndarray) -> np.ndarray | None:
        e_t = self.eph["utc_ns"] / 1e9
        if utc.size == 0 or e_t.size < 4:
            return None
        if utc[0] < e_t[0] or utc[-1] > e_t[-1]:
            return None
        k = (e_t >= utc[0] - 600) & (e_t <= utc[-1] + 600)
        if k.sum() < 4:
            return None
        spline = CubicSpline(e_t[k], np.column_stack([self.eph[c][k] for c in "xyz"]), axis=0)
        return spline(utc)

    def _calibrate(self, w, ticks, utc, q, om, pos, lo, hi) -> TorqueSolution:
        cfg = self.config
        sun, _ = sun_geocentric_m(utc)
        sunlit = sunlit_fraction(pos, sun)
        f = self.firings["obt"]
        f = f[(f >= lo - FRAME_TICKS) & (f <= hi + FRAME_TICKS)]
        fire_utc, _ = self._utc(f, lo, hi) if f.size else (np.zeros(0), False)
        spins, runs = [], []
        self._runs = []
        margin = cfg.spin_margin_s
        for d in self.join.within("destorage", lo, hi + 1):
            times, _ = self._utc(np.array([d.spin_up_start_obt_ticks, d.spin_up_end_obt_ticks,
                                           d.spin_down_start_obt_ticks,
                                           d.spin_down_end_obt_ticks], np.int64), lo, hi)
            spins += [(times[0] - margin, times[1] + margin), (times[2] - margin,
                                                                times[3] + margin)]
            if times[2] > utc[0] and times[1] < utc[-1]:
                runs.append((max(times[1], utc[0]), min(times[2], utc[-1])))
                # the rotor's time share of the orbit: mid spin-up to mid spin-down
                on = (min(0.5 * (times[2] + times[3]), utc[-1])
                      - max(0.5 * (times[0] + times[1]), utc[0]))
                self._runs.append((int(d.gyro_id), max(on, 0.0)))
        sp = np.zeros(utc.size, bool)
        for a, b in self.sun_pointing:
            sp |= (utc >= a) & (utc < b)
        try:
            return calibrate_orbit(w.orbit, utc, om, q, pos, sunlit, frame_s=FRAME_S,
                                   firing_utc_s=fire_utc, spin_intervals=spins,
                                   gyro_intervals=runs, sun_pointing=sp if sp.any() else None,
                                   config=cfg)
        except (ValueError, np.linalg.LinAlgError) as exc:
            return core.empty_solution(w.orbit, str(exc))

    # -- time, memory ---------------------------------------------------------------------------
    def _utc_of(self, ticks):
        """UTC of OBT ticks from the orbit events (linear between them, 1 s per s beyond)."""
        ticks = np.asarray(ticks, float)
        if not self.events_obt:
            return ticks / OBT_TICK_HZ
        x, y = np.array(self.events_obt), np.array(self.events_utc)
        if x.size == 1:
            return y[0] + (ticks - x[0]) / OBT_TICK_HZ
        out = np.interp(ticks, x, y)
        out = np.where(ticks < x[0], y[0] + (ticks - x[0]) / OBT_TICK_HZ, out)
        return np.where(ticks > x[-1], y[-1] + (ticks - x[-1]) / OBT_TICK_HZ, out)

    def _obt_of(self, utc_s: float) -> float:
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
        if not np.isfinite(keep):
            return
        self.att.trim_before(keep)
        self.firings.trim_before(keep - FRAME_TICKS)
        self.join.trim_before(keep)
        self.eph.trim_before((float(self._utc_of(keep)) - 3600.0) * 1e9)
        for o in [o for o, t in self.apogees.items() if t < keep][:-2]:
            del self.apogees[o]
        self.sun_pointing = [iv for iv in self.sun_pointing
                             if iv[1] > float(self._utc_of(keep)) - 86400.0]

    # -- diagnostics ----------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "orbits_solved": self.windows.closed_through
            if self.windows.closed_through is not None else -1,
            "calibrations_published": self.counts["calibrations"],
            "orbits_without_numbers": self.counts["no_numbers"],
            "orbits_coarse_time": self.counts["coarse_time"],
            "hits_found": self.counts["hits"],
            "revisions": self.windows.revisions, "late_attitude": self.windows.late,
        }
        if self.last:
            out["last_orbit"] = self.last["orbit"]
            out["last_rms_residual_rad_s2"] = self.last["rms"]
            out["last_condition_number"] = self.last["condition"]
            out["last_undetermined"] = self.last["undetermined"]
        if self.seconds:
            out["solve_cpu_s_per_orbit"] = float(np.mean(self.seconds))
        return out
