"""The torque calibration stage (seed 8.5-8.6), ROS-free: eq. 8.7/8.8 per orbit on the OBT
axis from the reconstructed rates, with the times, positions and exclusions taken from the
data (:func:`.fit.calibrate_orbit` does the numbers).

Inputs: the reconstructed attitude ``/hipparcos/att/reconstructed`` (rates and quaternions per
frame), the ephemeris ``/hipparcos/orbit/ephemeris`` (positions, interpolated to the frames by
a cubic spline), the orbit events ``/hipcal/orbit/events`` (the apogees' ``obt_ticks`` cut the
OBT axis into orbits; their ``utc_s``/``obt_ticks`` pairs are the coarse OBT -> UTC), the clock
solutions ``/hipcal/clock/solution`` (OBT -> UTC of the frames through
:class:`~hipcal_ros.clock_model.ClockModel`; where none covers a frame the coarse map is used
and the orbit flagged QUALITY_MISSING_INPUT), the thruster node's firings
``/hipcal/thruster/firings`` (per firing frame its measured velocity change and sigma) and
calibrations ``/hipcal/thruster/calibration`` (the window ending with the orbit predicts each
frame's change from its on-times, :func:`predict_frame_changes`): the change of a frame is the
weighted mean of the measured and the predicted one (:func:`firing_steps`); where it is known
to better than ``join_sigma_rad_s`` on every axis the derivative's stretch goes on across the
firing with that step taken out of the later rates (seed 8.4: "attitude modelling across
thruster firings"), elsewhere the firing frame is excluded and starts a new stretch; frames
the thruster node flags unusable (out-of-margin recoveries, spins, gaps) are always cut.
The gyro node's de-storages ``/hipcal/gyro/destorage`` (spin-up and spin-down
excluded, the run between them an additional-gyro interval of section 8.6) and the operations
reports ``/hipparcos/ops/events`` (sun-pointing intervals). The impulsive-hit search's
settings are the ``hit_*`` options (:func:`hit_scan_of` makes the :class:`.hits.HitScan`).

How it streams (:mod:`hipcal_ros.framework.windows`): an orbit's window closes once every
input's watermark (OBT) has passed its end plus ``margin_s``: attitude, firings (each
FiringBlock's ``obt_end_ticks``), thruster calibrations (the end of the latest window's last
orbit), ephemeris (its UTC mapped to OBT
by the orbit events), clock solutions (the end of the latest one) and the gyro node's
progress (a GyroCalibration of orbit N: every de-storage starting before orbit N + 1 is out).
Clock solutions, de-storages and thruster calibrations (on the orbit-number axis: the orbits of
their window) are kept in a :class:`~hipcal_ros.framework.windows.Join`: a revision (or one
arriving after the orbit closed) re-solves the orbits it overlaps,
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
    FiringBlock,
    GyroCalibration,
    GyroDestorage,
    OperationsEvent,
    OrbitEvent,
    ThrusterCalibration,
    TorqueCalibration,
    stamp_ns,
)
from ...clock_model import ClockModel, ClockModelError
from ...estimators.base import Emitted, Limit, Stage, option
from ...framework.windows import MAX_ORBIT_S, Join, OrbitWindows, Samples, Watermarks, Window
from ...mission.constants import ARCSEC_RAD, FRAME_TICKS, OBT_TICK_HZ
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
    THRUSTER_CALIBRATION,
    THRUSTER_FIRINGS,
    TORQUE_CALIBRATION,
)
from ..gyro.stage import AppendSamples
from . import fit as core
from .fit import TorqueConfig, TorqueSolution, calibrate_orbit
from .hits import HitScan

FRAME_S = FRAME_TICKS / OBT_TICK_HZ
Q = TorqueCalibration
ARTIFICIAL_THRUSTER = 255           # FiringBlock: a de-storage time (the spins are cut apart)
THRUSTER_AXIS = np.array([0, 0, 1, 1, 2, 2])
THRUSTER_SIGN = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


def predict_frame_changes(cal: ThrusterCalibration, units):
    """Velocity change of each firing frame predicted by a thruster calibration (seed 8.4:
    per thruster the change on its axis is gain (on-time - zero point), the z thrusters' x
    and y changes their cross-couplings times it; a zero-length firing opens no valve), and
    its formal error: the calibration's covariance propagated (gain and zero point with their
    covariance ``cov_gain_zero_point``, the couplings' sigma) plus the firing scatter of the
    thrusters of that axis (``residual_rad_s``) on every axis of a frame with a firing.

    Parameters
    ----------
    cal : ThrusterCalibration
    units : (m, 6)
        On-time of each thruster in each frame, units of 1/75 s (0: not fired).

    Returns
    -------
    (predicted (m, 3), sigma (m, 3)), rad/s; NaN where a thruster fired is undetermined.
    """
    u = np.asarray(units, float).reshape(-1, 6)
    g = np.asarray(cal.gain_rad_s_per_unit, float)
    zp = np.asarray(cal.zero_point_units, float)
    sg, szp = np.asarray(cal.sigma_gain_rad_s_per_unit, float), np.asarray(
        cal.sigma_zero_point_units, float)
    cgz = np.asarray(cal.cov_gain_zero_point, float)
    on = u > 0
    d = np.where(on, u - zp, 0.0)
    mag = np.where(on, g * d, 0.0)                                   # (m, 6)
    var_mag = np.where(on, d**2 * sg**2 + g**2 * szp**2 - 2 * d * g * cgz, 0.0)
    pred = np.zeros((u.shape[0], 3))
    var = np.zeros((u.shape[0], 3))
    for k in range(6):
        pred[:, THRUSTER_AXIS[k]] += THRUSTER_SIGN[k] * mag[:, k]
        var[:, THRUSTER_AXIS[k]] += var_mag[:, k]
    for k, (c, sc) in zip((4, 5), ((cal.cross_coupling_plus_z, cal.sigma_cross_coupling_plus_z),
                                   (cal.cross_coupling_minus_z,
                                    cal.sigma_cross_coupling_minus_z))):
        c, sc = np.asarray(c, float), np.asarray(sc, float)
        for a in (0, 1):
            pred[:, a] += c[a] * mag[:, k]
            var[:, a] += np.where(on[:, k], mag[:, k]**2 * sc[a]**2 + c[a]**2 * var_mag[:, k],
                                  0.0)
    res = np.asarray(cal.residual_rad_s, float)
    noise = np.array([np.nanmax(res[2 * a:2 * a + 2]) if np.isfinite(res[2 * a:2 * a + 2]).any()
                      else np.nan for a in range(3)])
    fired = np.any(on, axis=1)
    total = var + np.where(fired[:, None], noise**2, 0.0)
    return pred, np.sqrt(total)


def firing_steps(measured, sigma_measured, predicted, sigma_predicted):
    """The best velocity change of each firing frame: the inverse-variance mean of the
    thruster node's measured change (from the rates on either side) and the one a calibration
    predicts, with its sigma; either alone where the other is missing (NaN or sigma 0: not
    measured / not predicted). (m, 3) each; NaN where neither is known."""
    m, sm = np.asarray(measured, float), np.asarray(sigma_measured, float)
    p, sp = np.asarray(predicted, float), np.asarray(sigma_predicted, float)
    ok_m = np.isfinite(m) & np.isfinite(sm) & (sm > 0)
    ok_p = np.isfinite(p) & np.isfinite(sp) & (sp > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        wm = np.where(ok_m, 1.0 / np.where(ok_m, sm, 1.0)**2, 0.0)
        wp = np.where(ok_p, 1.0 / np.where(ok_p, sp, 1.0)**2, 0.0)
        total = wm + wp
        step = (wm * np.where(ok_m, m, 0.0) + wp * np.where(ok_p, p, 0.0)) / total
        sigma = 1.0 / np.sqrt(total)
    none = total == 0
    return np.where(none, np.nan, step), np.where(none, np.nan, sigma)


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
    join_sigma_rad_s: float = option(
        0.0, "a firing frame whose velocity change (measured and predicted, combined) is known "
        "to better than this on every axis is modelled (the derivative goes on across it, the "
        "step taken out); otherwise, and always at 0, it is excluded and cuts the stretch, rad/s",
        min_value=0.0)
    max_orbit_s: float = option(MAX_ORBIT_S, "an orbit whose frames span longer than this "
                                "(apogees missing: orbit events without OBT) is not fitted: "
                                "it goes out empty, its frames counted as rejected "
                                "(orbit_too_long), s", min_value=1.0)
    spin_margin_s: float = option(120.0, "frames this close to a de-storage spin-up or "
                                  "spin-down are excluded too, s", min_value=0.0)
    # the impulsive-hit search (seed 8.6; :class:`.hits.HitScan`, the module docstring of
    # calibrations/torque/hits.py says what each does): the settings a calibration engineer
    # sets; the scan's windows stay in frames as tuned for 60 s knots
    hit_search: bool = option(True, "look for impulsive hits in the reconstructed rates, "
                              "report them and cut their zones from the fit (seed 8.6); "
                              "false: no search, no hits")
    hit_knot_s: float = option(60.0, "knot spacing of the attitude reconstruction's spline, s: "
                               "the shape a hit takes in the reconstructed rates",
                               min_value=1.0)
    hit_min_sigma: float = option(12.0, "a hit's significance (root of the chi-square over "
                                  "the axes) at least this, whatever the false-alarm rate "
                                  "gives (the errors' tails are not Gaussian)", min_value=0.0)
    hit_min_jump_rad_s: float = option(0.1 * ARCSEC_RAD, "a hit's rate change |J| at least "
                                       "this, rad/s (0.1 arcsec/s: the reconstruction's own "
                                       "error steps next to firings reach 0.09)",
                                       min_value=0.0)
    hit_false_alarms: float = option(0.01, "false hits per orbit the chi-square threshold "
                                     "allows (over the independent windows scanned)",
                                     min_value=1e-12)
    hit_quiet_margin_s: float = option(480.0, "no hit is looked for this near a de-storage "
                                       "spin, a sun-pointing interval or a firing whose "
                                       "change is unknown, s (the reconstruction rings there)",
                                       min_value=0.0)
    hit_zone_frames: int = option(112, "frames either side of a hit left out of the fit "
                                  "(its ringing: 4 knots of 60 s)", min_value=0)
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


def hit_scan_of(config: TorqueStageConfig) -> HitScan:
    """The hit search's settings from the stage's options (the rest HitScan's defaults)."""
    return dataclasses.replace(HitScan(), knot_s=float(config.hit_knot_s),
                               min_sigma=float(config.hit_min_sigma),
                               min_jump_rad_s=float(config.hit_min_jump_rad_s),
                               false_alarms=float(config.hit_false_alarms),
                               quiet_margin_s=float(config.hit_quiet_margin_s),
                               zone_frames=int(config.hit_zone_frames))


def _same(a: OrbitResult, b: OrbitResult) -> bool:
    x, y = a.calibration, b.calibration
    return (x.quality == y.quality and x.n_used == y.n_used
            and all(np.array_equal(np.asarray(getattr(x, f), float),
                                   np.asarray(getattr(y, f), float), equal_nan=True)
                    for f in ("value_rad_s2", "sigma_rad_s2", "inertia_ratio",
                              "sigma_inertia_ratio", "magnetic_moment_am2",
                              "eclipse_magnetic_moment_z_am2", "rms_residual_rad_s2",
                              "sigma_magnetic_moment_am2",
                              "sigma_eclipse_magnetic_moment_z_am2")))


class TorqueStage(Stage):
    """Torque calibration per orbit (module docstring)."""

    name = "torque"
    inputs = (ATTITUDE, EPHEMERIS, ORBIT_EVENTS, CLOCK_SOLUTION, THRUSTER_FIRINGS,
              THRUSTER_CALIBRATION, GYRO_DESTORAGE, GYRO_CALIBRATION, OPS_EVENTS)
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
        self.hit_scan = hit_scan_of(config)
        self.watermarks = Watermarks(["attitude", "thrusters", "thruster_cal", "ephemeris",
                                      "clock", "gyro"])
        self.windows: OrbitWindows[OrbitResult] = OrbitWindows(
            overlap=0.0, margin=config.margin_s * hz, horizon=config.revision_horizon_s * hz,
            watermarks=self.watermarks)
        self.att = AppendSamples({"obt": np.int64, "qx": float, "qy": float, "qz": float,
                            "qw": float, "wx": float, "wy": float, "wz": float},
                           key="obt", time="obt")
        self.eph = Samples({"utc_ns": np.int64, "x": float, "y": float, "z": float},
                           key="utc_ns", time="utc_ns")
        # one row per firing record (key: frame and thruster), the frame's change on it
        self.firings = Samples({"key": np.int64, "obt": np.int64, "thruster": np.int64,
                                "units": np.int64, "flags": np.int64,
                                "dw0": float, "dw1": float, "dw2": float,
                                "s0": float, "s1": float, "s2": float,
                                "p0": float, "p1": float, "p2": float,
                                "sp0": float, "sp1": float, "sp2": float},
                               key="key", time="obt")
        self.join: Join = Join(["clock", "destorage", "thruster"])
        self.cal_last_orbit: int | None = None       # the latest thruster window's last orbit
        self.events_obt: list[float] = []
        self.events_utc: list[float] = []
        self.apogees: dict[int, int] = {}                  # orbit -> apogee obt_ticks
        self.sun_pointing: list[list[float]] = []          # [start, end] UTC
        self.gyro_switches: list[tuple[float, int, bool]] = []   # (UTC, gyro, on) reported
        self.eph_utc_watermark = -np.inf
        self.last: dict[str, Any] = {}
        self.seconds: list[float] = []
        self.hit_log: list[tuple[int, float, np.ndarray, np.ndarray]] = []  # the latest 16
        self.counts = {"calibrations": 0, "no_numbers": 0, "coarse_time": 0, "hits": 0,
                       "undetermined": 0, "sun_pointing": 0}

    # -- input -----------------------------------------------------------------------------
    def on_block(self, topic: str, block) -> list[Emitted]:
        out: list[Emitted] = []
        if topic == ORBIT_EVENTS:
            self._add_event(block)
        elif topic == ATTITUDE:
            self._add_attitude(block)
        elif topic == EPHEMERIS:
            self._add_ephemeris(block)
        elif topic == THRUSTER_FIRINGS:
            self._add_firings(block)
        elif topic == THRUSTER_CALIBRATION:
            out += self._add_thruster_calibration(block)
        elif topic == CLOCK_SOLUTION:
            out += self._add_clock(block)
        elif topic == GYRO_DESTORAGE:
            out += self._add_destorage(block)
        elif topic == GYRO_CALIBRATION:
            self._add_gyro_progress(block)
        elif topic == OPS_EVENTS:
            out += self._add_ops(block)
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

    def _add_firings(self, block: FiringBlock) -> None:
        ticks = np.asarray(block.obt_ticks, np.int64)
        if ticks.size:
            if self.windows.affected(ticks.astype(float), revised=False):
                self.reject("late_firings", "firings of a solved orbit", len(ticks))
            thr = np.asarray(block.thruster, np.int64)
            dw = np.column_stack([block.dwx_rad_s, block.dwy_rad_s, block.dwz_rad_s])
            pred = np.column_stack([block.predicted_dwx_rad_s, block.predicted_dwy_rad_s,
                                    block.predicted_dwz_rad_s])
            sdw = np.asarray(block.sigma_dw_rad_s, float).reshape(-1, 3)
            spred = np.asarray(block.sigma_predicted_dw_rad_s, float).reshape(-1, 3)
            rows = {"key": ticks * 256 + thr, "obt": ticks, "thruster": thr,
                    "units": np.asarray(block.on_time_units, np.int64),
                    "flags": np.asarray(block.flags, np.int64)}
            for a in range(3):
                rows[f"dw{a}"], rows[f"s{a}"] = dw[:, a], sdw[:, a]
                rows[f"p{a}"], rows[f"sp{a}"] = pred[:, a], spred[:, a]
            self.firings.merge(rows, 0)
            end = max(float(block.obt_end_ticks), float(ticks.max()) + 1)
        else:
            end = float(block.obt_end_ticks)
        # every firing before the block's end has been published (the thruster node
        # publishes its windows' firings in order, once): complete there, so no margin is
        # waited for on this input
        self.watermarks.advance("thrusters", end + self.config.margin_s * OBT_TICK_HZ)

    def _add_thruster_calibration(self, c: ThrusterCalibration) -> list[Emitted]:
        first, last = int(c.first_orbit), int(c.last_orbit)
        if last < first:
            self.reject("thruster_calibration_orbits", f"orbits {first}-{last}")
            return []
        span = self.join.add("thruster", (first, last), float(first), float(last + 1), c,
                             int(c.revision))
        self.cal_last_orbit = last if self.cal_last_orbit is None else max(
            self.cal_last_orbit, last)
        if span is None:
            return []
        # a revision re-solves the solved orbits that took their firings' prediction from it
        keep = self.windows.keep_from()
        out: list[Emitted] = []
        for o in sorted(self.windows.solved):
            w = self.windows.solved[o].window
            if span[0] <= o < span[1] and self._calibration_for(o) is c \
                    and self.windows.revisable(w, keep):
                out += self._publish(w, self._solve(w))
        return out

    def _calibration_for(self, orbit: int) -> ThrusterCalibration | None:
        """The thruster calibration that predicts an orbit's firings: the window that ends
        with it (the firings came with it), the later-published one where a gas-tank change
        cut the orbit; else the newest window covering it."""
        cover = self.join.within("thruster", float(orbit), float(orbit + 1))
        if not cover:
            return None
        own = [c for c in cover if int(c.last_orbit) == orbit]
        pool = own or cover
        return max(pool, key=lambda c: (int(c.last_orbit), int(c.stamp_utc_ns)))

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

    def _add_ops(self, e: OperationsEvent) -> list[Emitted]:
        if e.kind in ("gyro_on", "gyro_off"):
            if not np.isfinite(e.utc_s):
                self.reject("gyro_switch_time", f"{e.kind} of gyro {e.gyro_id} without a time")
                return []
            switch = (float(e.utc_s), int(e.gyro_id), e.kind == "gyro_on")
            if switch in self.gyro_switches:
                return []
            self.gyro_switches.append(switch)
            self.gyro_switches.sort()
            if not self.events_obt:
                return []
            # a report after the orbit it falls in was solved: that orbit again
            at = self._obt_of(float(e.utc_s))
            return self._resolve(None, at, at)
        if e.kind == "sun_pointing_start":
            self.sun_pointing.append([float(e.utc_s), np.inf])
        elif e.kind == "sun_pointing_end":
            open_ = [iv for iv in self.sun_pointing if iv[1] == np.inf and iv[0] <= e.utc_s]
            if open_:
                open_[-1][1] = float(e.utc_s)
            else:
                self.sun_pointing.append([-np.inf, float(e.utc_s)])
        self.sun_pointing.sort()
        return []

    def switched_runs(self, u0: float, u1: float) -> list[tuple[int, float, float]]:
        """The runs of gyros switched on or off (operations reports ``gyro_on``/``gyro_off``)
        inside the orbit [u0, u1] UTC, as (gyro, start, end) clipped to it: a gyro on through
        the whole orbit is in its constants (nothing to separate), one switched inside it
        changes the constants there (section 8.6, as a de-storage run). A gyro switched off
        where another is switched on (within ``spin_margin_s``: a replacement, seed day 545)
        leaves one run, the new gyro's, its offset the change of momentum (the two runs would
        sum to the constant)."""
        runs = []
        for gid in sorted({g for _, g, _ in self.gyro_switches}):
            start = -np.inf
            state = None
            for t, g, on in self.gyro_switches:
                if g != gid:
                    continue
                if on and state is not True:
                    start, state = t, True
                elif not on and state is not False:
                    if start < u1 and t > u0:
                        runs.append((gid, max(start, u0), min(t, u1)))
                    state = False
            if state is True and start < u1:
                runs.append((gid, max(start, u0), u1))
        runs = [r for r in runs if not (r[1] <= u0 and r[2] >= u1)]
        margin = self.config.spin_margin_s
        starts = [r[1] for r in runs if r[1] > u0]
        return [r for r in runs if not (r[1] <= u0 and r[2] < u1
                                        and any(abs(s - r[2]) <= margin for s in starts))]

    # -- orbits -----------------------------------------------------------------------------
    def _process(self) -> list[Emitted]:
        if np.isfinite(self.eph_utc_watermark) and self.events_obt:
            self.watermarks.advance("ephemeris", self._obt_of(self.eph_utc_watermark))
        if self.cal_last_orbit is not None and self.cal_last_orbit in self.apogees:
            # a window ending with orbit L is out: every window of the orbits before L is
            # (the thruster node publishes them in order; a gas-tank change may end two
            # windows in one orbit, so L itself is not known complete), i.e. the calibrations
            # have passed the end of orbit L - 1 by any margin short of an orbit
            self.watermarks.advance("thruster_cal", float(self.apogees[self.cal_last_orbit])
                                    + self.config.margin_s * OBT_TICK_HZ)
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
                # the times only: their errors (basis rows x covariance) were never used
                utc, _ = ClockModel(sols).utc_s(ticks.astype(np.uint64), with_sigma=False)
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
        span = w.own_span(t)
        too_long = span > self.config.max_orbit_s * OBT_TICK_HZ
        if too_long:
            # apogees lost (orbit events without OBT): not timed nor fitted, which over all
            # that followed would take memory without bound (gyro stage, _too_long)
            if first:
                self.reject("orbit_too_long", f"orbit {w.orbit}: frames over "
                            f"{span / OBT_TICK_HZ / 86400.0:.3g} days, longer than max_orbit_s "
                            f"({self.config.max_orbit_s:g} s): apogees missing (orbit events "
                            "without OBT?); not fitted", int(own.sum()))
            own[:] = False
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
        if too_long:
            reason = "orbit longer than max_orbit_s: apogees missing"
            sol = core.empty_solution(w.orbit, reason, n_used=0)
            n_frames = 0
        elif w.start is None:
            # before the first apogee the thruster node has no window: the firings there
            # are not known, and a derivative across one would be wrong
            reason = "before the first apogee: no thruster firings known"
            sol = core.empty_solution(w.orbit, reason, n_used=0)
            n_frames = 0
        elif pos is None:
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
                if not too_long:           # that one was counted above, frame by frame
                    self.reject("too_little_data", f"orbit {w.orbit}: {reason or 'no frames'}")
                self.counts["no_numbers"] += 1
            n_used = 0
        else:
            n_used = int(sol.n_used)
            if first:
                self.counts["hits"] += len(sol.hits)
                # impulsive hits (seed 8.6), cut from the fit: each with its time and jump
                # on /diagnostics (TorqueCalibration has no field for them)
                self.hit_log += [(int(w.orbit), float(h.utc_s), np.asarray(h.jump_rad_s, float),
                                  np.asarray(h.sigma_rad_s, float)) for h in sol.hits]
                del self.hit_log[:-16]
                # published with some coefficients NaN (a long eclipse: the solar terms; the
                # x moment), or in sun-pointing mode: flagged in quality, counted here
                self.counts["undetermined"] += bool(sol.quality & (core.Q_UNDETERMINED
                                                                   | core.Q_ECLIPSE_MOMENT_FIXED))
                self.counts["sun_pointing"] += bool(sol.quality & core.Q_SUN_POINTING)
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
            sigma_magnetic_moment_am2=np.asarray(sol.magnetic_moment_sigma_am2, float),
            sigma_eclipse_magnetic_moment_z_am2=float(sol.eclipse_magnetic_moment_z_sigma_am2),
            rms_residual_rad_s2=float(sol.rms_residual_rad_s2), n_used=n_used,
            hit_utc_s=np.array([h.utc_s for h in sol.hits], float),
            hit_jump_rad_s=np.array([h.jump_rad_s for h in sol.hits], float).reshape(-1),
            sigma_hit_jump_rad_s=np.array([h.sigma_rad_s for h in sol.hits], float).reshape(-1),
            quality=quality)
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
        sun = sun_geocentric_m(utc)      # (m, AU): the sunlit fraction's and the core's
        sunlit = sunlit_fraction(pos, sun[0])
        f_ticks, f_step, f_sigma = self._firing_frames(w.orbit, lo, hi)
        fire_utc, _ = self._utc(f_ticks, lo, hi) if f_ticks.size else (np.zeros(0), False)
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
        for gid, a, b in self.switched_runs(float(utc[0]), float(utc[-1])):
            # the rotor's spin-up or run-down at the switch (not in the reconstructed
            # rates' model) is left out as a de-storage spin is
            spins += [(t - margin, t + margin) for t in (a, b) if utc[0] < t < utc[-1]]
            runs.append((a, b))
            self._runs.append((gid, b - a))
        sp = np.zeros(utc.size, bool)
        for a, b in self.sun_pointing:
            sp |= (utc >= a) & (utc < b)
        try:
            return calibrate_orbit(w.orbit, utc, om, q, pos, sunlit, frame_s=FRAME_S,
                                   firing_utc_s=fire_utc, firing_dw_rad_s=f_step,
                                   firing_sigma_dw_rad_s=f_sigma,
                                   join_sigma_rad_s=cfg.join_sigma_rad_s,
                                   jump_inertia_kg_m2=core.apriori_tensor(cfg),
                                   spin_intervals=spins,
                                   gyro_intervals=runs, sun_pointing=sp if sp.any() else None,
                                   config=cfg, sun=sun, find_hits=bool(cfg.hit_search),
                                   hit_scan=self.hit_scan)
        except (ValueError, np.linalg.LinAlgError) as exc:
            return core.empty_solution(w.orbit, str(exc))

    def _firing_frames(self, orbit: int, lo: float, hi: float):
        """The firing frames around [lo, hi] (OBT ticks), each with its velocity change and
        sigma (:func:`firing_steps`); a frame with a record flagged unusable gets sigma inf
        (always cut). De-storage times (artificial records) are left to the spins."""
        f = self.firings
        sel = (f["obt"] >= lo - FRAME_TICKS) & (f["obt"] <= hi + FRAME_TICKS) \
            & (f["thruster"] != ARTIFICIAL_THRUSTER)
        obt = f["obt"][sel]
        if not obt.size:
            return np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3))
        frames, first, inverse = np.unique(obt, return_index=True, return_inverse=True)
        col = lambda name: np.column_stack([f[f"{name}{a}"][sel] for a in range(3)])  # noqa: E731
        measured, s_measured = col("dw")[first], col("s")[first]
        thr, units = f["thruster"][sel], f["units"][sel]
        u = np.zeros((frames.size, 6))
        known = thr < 6
        np.add.at(u, (inverse[known], thr[known]), units[known])
        unusable = np.zeros(frames.size, bool)
        np.logical_or.at(unusable, inverse, (f["flags"][sel] & FiringBlock.FLAG_UNUSABLE) != 0)
        cal = self._calibration_for(orbit)
        if cal is not None:
            pred, s_pred = predict_frame_changes(cal, u)
        else:   # no window of the orbit: the thruster node's own (previous window's) prediction
            pred, s_pred = col("p")[first], col("sp")[first]
        step, sigma = firing_steps(measured, s_measured, pred, s_pred)
        sigma = np.where(unusable[:, None] | ~np.isfinite(sigma), np.inf, sigma)
        return frames, np.nan_to_num(step), sigma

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
        for name in ("clock", "destorage"):
            self.join.items[name] = {k: v for k, v in self.join.items[name].items()
                                     if not v.hi < keep}
        held = [o for o, t in self.apogees.items() if t >= keep]
        if held:     # the thruster windows of orbits no longer held
            oldest = min(held)
            self.join.items["thruster"] = {k: v for k, v in self.join.items["thruster"].items()
                                           if not v.hi < oldest - 1}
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
            "orbits_undetermined": self.counts["undetermined"],
            "orbits_sun_pointing": self.counts["sun_pointing"],
            "hits_found": self.counts["hits"],
            "revisions": self.windows.revisions, "late_attitude": self.windows.late,
        }
        if self.last:
            out["last_orbit"] = self.last["orbit"]
            out["last_rms_residual_rad_s2"] = self.last["rms"]
            out["last_condition_number"] = self.last["condition"]
            out["last_undetermined"] = self.last["undetermined"]
        if self.hit_log:
            orbit, utc, jump, sigma = self.hit_log[-1]
            out["last_hit_orbit"] = orbit
            out["last_hit_utc_s"] = utc
            out["last_hit_rad_s"] = float(np.linalg.norm(jump))
            out["last_hit_sigma_rad_s"] = float(np.linalg.norm(sigma))
        if self.seconds:
            out["solve_cpu_s_per_orbit"] = float(np.mean(self.seconds))
        return out
