"""The thruster calibration as a stage (seed 8.4; numpy only, no ROS): rolling windows of
``window_orbits`` orbits on the OBT axis, stepped per orbit, never spanning a gas-tank change;
each window solved from the reconstructed rates and the firing records it holds by the core
(:mod:`.window`), the de-storages of the gyro node as artificial firings.

Inputs: ``/hipparcos/tm/thrusters`` (ThrusterBlock), ``/hipparcos/att/reconstructed``
(AttitudeBlock), ``/hipcal/orbit/events`` (apogees: the orbit boundaries, on OBT; all events:
the UTC -> OBT map of the operations reports), ``/hipparcos/ops/events`` (``gas_tank_change``:
a cut point; ``gyro_destorage``: the day of a de-storage the gyro node will time),
``/hipcal/gyro/destorage`` (GyroDestorage; optional: ``input_absent`` when no node of the run
publishes it). Outputs: ``/hipcal/thruster/calibration`` per window (revision + 1 when a
revised de-storage changes it), ``/hipcal/thruster/firings`` per window, the firings of its
newest stretch (from the end of the window before) with their measured change and the one the
latest calibration predicts.

Determinism: a window closes when every input's watermark (OBT; the operations reports' UTC
mapped through the orbit events) has passed its end plus ``margin_s`` and every de-storage the
operations reports announce in it has come (or the de-storage input has ended), so it is
solved from the same data whatever the arrival order; rows are kept sorted by their data.
Memory: rows before the oldest window open or revisable (``revision_horizon_s``) are dropped.
"""
from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ...blocks import FiringBlock, GyroDestorage, OrbitEvent, ThrusterCalibration
from ...estimators.base import Emitted, Limit, Stage, option
from ...framework.windows import Join, RollingWindow, RollingWindows, Watermarks
from ...mission.constants import DAY_S, FRAME_TICKS, OBT_TICK_HZ
from ...topics import (
    ATTITUDE,
    GYRO_DESTORAGE,
    OPS_EVENTS,
    ORBIT_EVENTS,
    THRUSTER_CALIBRATION,
    THRUSTER_FIRINGS,
    THRUSTER_FIRINGS_RAW,
)
from .inputs import (
    FLAG_ARTIFICIAL,
    FLAG_REASONS,
    FLAG_UNUSABLE,
    FLAGS_NOT_FITTED,
    destorage_spins,
)
from .measure import MeasureParams
from .model import (
    QUALITY_COUPLING_UNDETERMINED,
    QUALITY_NOT_CONVERGED,
    QUALITY_UNDETERMINED,
    QUALITY_UNUSABLE_EXCLUDED,
    FitParams,
    ThrusterFit,
    prediction_residuals,
)
from .window import (
    ARTIFICIAL_THRUSTER,
    WindowParams,
    firing_table,
    fit_window,
    prepare_events,
)

OBT_NO_TIME = 1   # OrbitEvent.OBT_NO_TIME: no OBT for the event


@dataclasses.dataclass(frozen=True)
class ThrusterConfig:
    window_orbits: int = option(5, "orbits per rolling window (5 x 10.7 h = 2.2 days; seed "
                                "8.4: on average two days), stepped per orbit", min_value=1)
    ops_lag_s: float = option(21600.0, "the operations reports (gas-tank changes, de-storage "
                              "days) of a time are taken as in once the telemetry is this far "
                              "past it, s (a report later than that is counted late_cut)",
                              min_value=0.0)
    margin_s: float = option(600.0, "a window closes once every input has passed its end by "
                             "this much data time, s", min_value=0.0)
    revision_horizon_s: float = option(2 * DAY_S, "how long behind the data a solved window "
                                       "stays open to a revised de-storage, s", min_value=0.0)
    min_firings: int = option(6, "fewest firings (on-time > 0) of a thruster in a window; "
                              "fewer: published undetermined (NaN, QUALITY_FEW_FIRINGS)",
                              min_value=2)
    max_units: int = option(200, "longest on-time accepted, units of 1/75 s (seed: 42, longer "
                            "near perigee)", min_value=1)
    fit_samples: int = option(30, "attitude samples fitted on each side of a firing",
                              min_value=4)
    min_fit_samples: int = option(8, "fewest attitude samples a side needs", min_value=3)
    recovery_max_units: int = option(8, "longest on-time counted as a minimum-length firing "
                                     "of an out-of-margin recovery, units", min_value=1)
    recovery_min_run: int = option(8, "fewest consecutive frames of alternating firings of "
                                   "an out-of-margin recovery", min_value=2)
    inertia_xx_kg_m2: float = option(534.0, "a-priori inertia tensor, xx, kg m^2 (the torques "
                                     "of Fig. 8.9; the torque node calibrates ratios only)")
    inertia_yy_kg_m2: float = option(590.0, "a-priori inertia tensor, yy, kg m^2")
    inertia_zz_kg_m2: float = option(495.0, "a-priori inertia tensor, zz, kg m^2")
    inertia_xy_kg_m2: float = option(-5.3, "a-priori inertia tensor, xy, kg m^2")
    inertia_xz_kg_m2: float = option(4.6, "a-priori inertia tensor, xz, kg m^2")
    inertia_yz_kg_m2: float = option(5.9, "a-priori inertia tensor, yz, kg m^2")
    mass_centre_offset_m: float = option(0.72, "mass centre's offset from the z thrusters' "
                                         "plane the report predicts the cross-coupling from "
                                         "(Fig. 8.10), m")
    diag_max_prediction_rms_rad_s: float = option(
        2.0e-7, "/diagnostics WARN when the last window's rms of measured - predicted "
        "change (worst axis) is above this, rad/s", min_value=0.0)
    diag_max_prediction_z: float = option(
        3.0, "/diagnostics WARN when the last window's rms of (measured - predicted) / sigma "
        "(worst axis) is above this", min_value=0.0)


def inertia_tensor(config: ThrusterConfig) -> np.ndarray:
    """The config's a-priori inertia tensor (3, 3), kg m^2."""
    c = config
    return np.array([[c.inertia_xx_kg_m2, c.inertia_xy_kg_m2, c.inertia_xz_kg_m2],
                     [c.inertia_xy_kg_m2, c.inertia_yy_kg_m2, c.inertia_yz_kg_m2],
                     [c.inertia_xz_kg_m2, c.inertia_yz_kg_m2, c.inertia_zz_kg_m2]])


@dataclasses.dataclass
class _Solved:
    """What a window's solution keeps for the next window's predictions and the report."""

    window: RollingWindow
    fit: ThrusterFit
    quality: int
    revision: int = 0


class _Rates:
    """The attitude samples held: blocks appended as they come (the usual case: each after
    the last), sorted and made unique by OBT only when read (a repeated sample: the later
    arrival), so that taking a block costs nothing per sample held."""

    def __init__(self) -> None:
        self.obt: np.ndarray = np.zeros(0, np.int64)
        self.w: np.ndarray = np.zeros((0, 3))
        self.pending: list[tuple[np.ndarray, np.ndarray]] = []

    def add(self, obt: np.ndarray, w: np.ndarray) -> None:
        self.pending.append((obt, w))

    def _settle(self) -> None:
        if not self.pending:
            return
        obt = np.concatenate([self.obt] + [o for o, _ in self.pending])
        w = np.concatenate([self.w] + [x for _, x in self.pending])
        self.pending = []
        if np.all(np.diff(obt) > 0):
            self.obt, self.w = obt, w
            return
        order = np.lexsort((np.arange(obt.size), obt))
        obt, w = obt[order], w[order]
        last = np.r_[obt[1:] != obt[:-1], True]
        self.obt, self.w = obt[last], w[last]

    def between(self, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
        self._settle()
        a, b = np.searchsorted(self.obt, [lo, hi])
        return self.obt[a:b], self.w[a:b]

    def trim_before(self, t: float) -> None:
        self._settle()
        k = int(np.searchsorted(self.obt, t))
        self.obt, self.w = self.obt[k:], self.w[k:]

    @property
    def size(self) -> int:
        return int(self.obt.size + sum(o.size for o, _ in self.pending))


def _pairs_to_obt(pairs: np.ndarray, utc_s: float, final: bool) -> float | None:
    """OBT ticks of ``utc_s`` interpolated between the orbit events around it (None when no
    event after it is known yet, unless ``final``: then extrapolated from the nearest at the
    nominal rate)."""
    if not len(pairs):
        return None
    utc, obt = pairs[:, 0], pairs[:, 1]
    k = int(np.searchsorted(utc, utc_s, side="right"))
    if 0 < k < len(utc):
        f = (utc_s - utc[k - 1]) / (utc[k] - utc[k - 1])
        return float(obt[k - 1] + f * (obt[k] - obt[k - 1]))
    if not final and k >= len(utc):
        return None
    j = 0 if k == 0 else len(utc) - 1
    return float(obt[j] + (utc_s - utc[j]) * OBT_TICK_HZ)


class ThrusterStage(Stage):
    """Thruster calibration per rolling window (see the module docstring)."""

    name = "thruster"
    inputs = (THRUSTER_FIRINGS_RAW, ATTITUDE, ORBIT_EVENTS, OPS_EVENTS, GYRO_DESTORAGE)
    optional_inputs = (GYRO_DESTORAGE,)
    outputs = (THRUSTER_CALIBRATION, THRUSTER_FIRINGS)
    Config = ThrusterConfig
    limits = (Limit("prediction_rms_rad_s", "rms of measured - predicted velocity change",
                    above="diag_max_prediction_rms_rad_s", unit="mas/s", scale=1 / 4.84813681e-9),
              Limit("prediction_z", "normalised rms of measured - predicted velocity change",
                    above="diag_max_prediction_z"))

    def __init__(self, config: ThrusterConfig, report=None):
        super().__init__(config, report)
        c = config
        inertia = inertia_tensor(c)
        self.params = WindowParams(
            measure=MeasureParams(max_samples=c.fit_samples, min_samples=c.min_fit_samples),
            fit=FitParams(min_firings=c.min_firings),
            inertia_kg_m2=tuple(map(tuple, inertia)), max_units=c.max_units,
            recovery_max_units=c.recovery_max_units, recovery_min_run=c.recovery_min_run)
        # rates and firings around a window's edges: the fits of firings near them
        self.pad_ticks = 2 * (c.fit_samples + 2) * FRAME_TICKS
        self.wm = Watermarks(["att", "thr", "orbit", "ops", "destorage"])
        self.windows: RollingWindows[_Solved] = RollingWindows(
            c.window_orbits, c.margin_s * OBT_TICK_HZ, c.revision_horizon_s * OBT_TICK_HZ,
            self.wm)
        self.rates = _Rates()
        self.fire: dict[str, np.ndarray] = {"obt": np.zeros(0, np.int64), "thr": np.zeros(0, np.int64),
                     "units": np.zeros(0, np.int64)}
        self.destorages: Join[GyroDestorage] = Join(["destorage"])
        #: (utc_s, obt_ticks) of the orbit events
        self.pairs: np.ndarray = np.zeros((0, 2))
        self.ops_utc_s = -np.inf
        self.ops_ended = False
        self.pending_cuts: list[float] = []      # gas-tank changes (UTC) not on OBT yet
        self.cut_ticks: list[float] = []
        self.announced: dict[tuple[int, float], bool] = {}   # (gyro, day UTC) -> timed
        self.destorage_absent = False
        self.published_to = -np.inf              # firings published up to this OBT
        self.end_ticks = np.inf                  # the data's end, once every input ended
        self.last: _Solved | None = None
        self.windows_published = 0
        self.firings_published = 0
        self.unusable_found: list[tuple[int, int]] = []
        self.late = 0
        self.figures: dict[str, Any] = {}

    # -- input ----------------------------------------------------------------------------
    def input_absent(self, topic: str) -> None:
        """No node of the run publishes ``topic`` (one of ``optional_inputs``): it has
        ended before it began."""
        if topic == GYRO_DESTORAGE:
            self.destorage_absent = True
            self.wm.end("destorage")
            self.wm.at["destorage"] = np.inf

    def on_block(self, topic: str, block) -> list[Emitted]:
        if topic == ATTITUDE:
            self._take_rates(block)
        elif topic == THRUSTER_FIRINGS_RAW:
            self._take_firings(block)
        elif topic == ORBIT_EVENTS:
            self._take_event(block)
        elif topic == OPS_EVENTS:
            self._take_ops(block)
        elif topic == GYRO_DESTORAGE:
            return self._take_destorage(block) + self._close(final=False)
        self._update_watermarks(final=False)
        return self._close(final=False)

    def on_end(self) -> list[Emitted]:
        self.ops_ended = True
        self.wm.end()
        # the data after the last apogee: one more window, ending at the data's end
        last = max(self.wm["att"], self.wm["thr"])
        b = self.windows.boundaries
        if b and np.isfinite(last) and last >= b[-1][1]:
            self.end_ticks = last + 1
            self.windows.add_boundary(b[-1][0] + 1, self.end_ticks)
        self._update_watermarks(final=True)
        return self._close(final=True)

    def _late(self, lo: float, hi: float, what: str, count: int) -> None:
        if self.windows.affected(lo, hi):
            self.late += count
            self.reject("late_data", f"{count} {what} in a window already solved", count)

    def _take_rates(self, block) -> None:
        if len(block) == 0:
            return
        obt = block.obt_ticks.astype(np.int64)
        w = np.column_stack([block.wx_rad_s, block.wy_rad_s, block.wz_rad_s]).astype(float)
        ok = np.all(np.isfinite(w), axis=1)
        if (~ok).any():
            self.reject("nan_rates", f"{int((~ok).sum())} attitude sample(s) with NaN/inf "
                        "rates", int((~ok).sum()))
            obt, w = obt[ok], w[ok]
            if not len(obt):
                return
        self._late(float(obt.min()), float(obt.max()) + 1, "attitude sample(s)", len(obt))
        self.rates.add(obt, w)
        self.wm.advance("att", float(obt.max()))

    def _take_firings(self, block) -> None:
        if len(block) == 0:
            return
        obt = block.obt_ticks.astype(np.int64)
        self._late(float(obt.min()), float(obt.max()) + 1, "firing record(s)", len(obt))
        f = {"obt": np.concatenate([self.fire["obt"], obt]),
             "thr": np.concatenate([self.fire["thr"], block.thruster.astype(np.int64)]),
             "units": np.concatenate([self.fire["units"], block.on_time_units.astype(np.int64)])}
        order = np.lexsort((f["units"], f["thr"], f["obt"]))   # by data, not by arrival
        self.fire = {k: v[order] for k, v in f.items()}
        self.wm.advance("thr", float(obt.max()))

    def _take_event(self, event: OrbitEvent) -> None:
        if event.obt_quality & OBT_NO_TIME or event.obt_ticks <= 0:
            self.reject("event_without_obt", f"{event.kind} of orbit {event.orbit} has no OBT")
            return
        k = int(np.searchsorted(self.pairs[:, 0], event.utc_s)) if len(self.pairs) else 0
        if not (k < len(self.pairs) and self.pairs[k, 0] == event.utc_s):
            self.pairs = np.insert(self.pairs, k, [event.utc_s, float(event.obt_ticks)], axis=0)
        self.wm.advance("orbit", float(event.obt_ticks))
        if event.kind == "apogee" and not self.windows.add_boundary(int(event.orbit),
                                                                    float(event.obt_ticks)):
            self.reject("event_not_increasing", f"apogee of orbit {event.orbit} after orbit "
                        f"{self.windows.boundaries[-1][0]}")

    def _take_ops(self, event) -> None:
        if not np.isfinite(event.utc_s):
            self.reject("ops_event_bad_time", f"{event.kind} with utc_s {event.utc_s}")
            return
        self.ops_utc_s = max(self.ops_utc_s, float(event.utc_s))
        if event.kind == "gas_tank_change":
            self.pending_cuts.append(float(event.utc_s))
        elif event.kind == "gyro_destorage" and not self.destorage_absent:
            day = float(np.floor(event.utc_s / DAY_S) * DAY_S)
            key = (int(event.gyro_id), day)
            if key not in self.announced:
                self.announced[key] = any(self._destorage_day(d) == key
                                          for d in self._all_destorages())

    def _all_destorages(self) -> list[GyroDestorage]:
        return self.destorages.within("destorage", -np.inf, np.inf)

    def _destorage_day(self, d: GyroDestorage) -> tuple[int, float] | None:
        """The (gyro, UTC day) a de-storage falls on, through the orbit events' map."""
        if len(self.pairs) < 2:
            return None
        utc = float(np.interp(d.spin_up_start_obt_ticks, self.pairs[:, 1], self.pairs[:, 0]))
        return (int(d.gyro_id), float(np.floor(utc / DAY_S) * DAY_S))

    def _take_destorage(self, d: GyroDestorage) -> list[Emitted]:
        t = (d.spin_up_start_obt_ticks, d.spin_up_end_obt_ticks, d.spin_down_start_obt_ticks,
             d.spin_down_end_obt_ticks)
        if not (t[0] <= t[1] <= t[2] <= t[3]) or t[3] - t[0] > DAY_S * OBT_TICK_HZ:
            self.reject("destorage_bad_times", f"gyro {d.gyro_id}: times {t} not in order "
                        "or longer than a day")
            return []
        key = (int(d.gyro_id), int(t[0] // int(6 * 3600 * OBT_TICK_HZ)))
        changed = self.destorages.add("destorage", key, float(t[0]), float(t[3]), d,
                                      int(d.revision))
        self._update_watermarks(final=False)
        out: list[Emitted] = []
        spans = [changed] if changed is not None else []
        if changed is None and int(d.revision) == 0:
            spans = [(float(t[0]), float(t[3]))]      # first seen after its windows closed
        keep_from = self.windows.keep_from()
        for lo, hi in spans:
            for w in self.windows.affected(lo - self.pad_ticks, hi + self.pad_ticks):
                if w.start >= keep_from:
                    out += self._publish(w, revision=True)
        return out

    # -- watermarks -----------------------------------------------------------------------
    def _update_watermarks(self, final: bool) -> None:
        final = final or self.ops_ended
        for utc in list(self.pending_cuts):
            obt = _pairs_to_obt(self.pairs, utc, final)
            if obt is not None:
                self.pending_cuts.remove(utc)
                self.cut_ticks.append(obt)
                spanned = self.windows.add_cut(obt)
                if spanned:
                    self.reject("late_cut", f"gas-tank change at UTC {utc:.0f} after "
                                f"{len(spanned)} window(s) spanning it had closed", len(spanned))
        if self.ops_ended:
            self.wm.at = {n: np.inf for n in self.wm.at} if final else self.wm.at
        else:
            ops = _pairs_to_obt(self.pairs, self.ops_utc_s, final=True) \
                if np.isfinite(self.ops_utc_s) else None
            # the reports lag the telemetry by at most ops_lag_s (sparse: months apart)
            lagged = min(self.wm["att"], self.wm["thr"]) - self.config.ops_lag_s * OBT_TICK_HZ
            self.wm.at["ops"] = max(self.wm["ops"], lagged, -np.inf if ops is None else ops)
        # a de-storage the operations reports announce holds its day's windows until timed
        for d in self._all_destorages():
            key = self._destorage_day(d)
            if key in self.announced:
                self.announced[key] = True
        # one the gyro node never times holds them no longer than the revision horizon
        # behind the telemetry (a late one then revises them while they are revisable)
        horizon_end = self._utc_of(min(self.wm["att"], self.wm["thr"])) \
            - self.config.revision_horizon_s
        for key, timed in list(self.announced.items()):
            if not timed and key[1] + DAY_S < horizon_end:
                self.announced[key] = True
                self.reject("destorage_not_timed", f"gyro {key[0]}: the de-storage the "
                            f"operations report on UTC day {key[1]:.0f} did not come")
        waiting = [day for (_, day), timed in self.announced.items() if not timed]
        if "destorage" not in self.wm.ended:
            if waiting:
                at = _pairs_to_obt(self.pairs, min(waiting), final=True)
                self.wm.at["destorage"] = -np.inf if at is None else at
            else:
                self.wm.at["destorage"] = np.inf

    # -- windows --------------------------------------------------------------------------
    def _close(self, final: bool) -> list[Emitted]:
        out: list[Emitted] = []
        for w in self.windows.closing(final=final):
            out += self._publish(w, revision=False)
        if out:    # what the windows need moves on only when one closes
            self._trim()
        return out

    def _trim(self) -> None:
        keep = self.windows.keep_from()
        self.windows.trim()
        if not np.isfinite(keep):
            return
        lo = keep - self.pad_ticks
        self.rates.trim_before(lo)
        k = int(np.searchsorted(self.fire["obt"], lo))
        if k:
            self.fire = {n: v[k:] for n, v in self.fire.items()}
        self.destorages.trim_before(lo)
        for key in [k for k, timed in self.announced.items() if timed]:
            at = _pairs_to_obt(self.pairs, key[1] + DAY_S, final=True)
            if at is not None and at < lo:
                del self.announced[key]
        if len(self.pairs) > 4:
            first = max(int(np.searchsorted(self.pairs[:, 1], lo)) - 2, 0)
            self.pairs = self.pairs[first:]

    def _solve(self, w: RollingWindow):
        lo, hi = w.start - self.pad_ticks, w.end + self.pad_ticks
        r_obt, r_w = self.rates.between(lo, hi)
        f = self.fire
        fsel = (f["obt"] >= lo) & (f["obt"] < hi)
        ds = self.destorages.within("destorage", lo, hi)
        spins = destorage_spins(*(np.array([getattr(d, n) for d in ds], np.int64) for n in (
            "spin_up_start_obt_ticks", "spin_up_end_obt_ticks", "spin_down_start_obt_ticks",
            "spin_down_end_obt_ticks"))) if ds else np.zeros((0, 2), np.int64)
        # the stretches beyond a cut belong to another tank: its firings are not fitted here,
        # but block the rate fits as any firing does
        f_obt, f_thr, f_units = f["obt"][fsel], f["thr"][fsel], f["units"][fsel]
        events, changes, flags, unusable, _ = prepare_events(
            r_obt, r_w, f_obt, f_thr, f_units, spins, params=self.params)
        fit = fit_window(events, changes, unusable, int(np.ceil(w.start)), int(np.ceil(w.end)),
                         self.params)
        return fit, (f_obt, f_thr, f_units, flags, events, changes), unusable

    def _quality(self, w: RollingWindow, fit: ThrusterFit) -> int:
        """The ThrusterCalibration.msg bits (the core's own QUALITY_* bits that the message
        does not name, unusable stretch excluded and not converged, go to status())."""
        q = 0
        at_cut = any(abs(w.start - c) < 1 or abs(w.end - c) < 1 for c in self.cut_ticks)
        if at_cut:
            q |= ThrusterCalibration.QUALITY_CUT_POINT
        elif w.n_orbits < self.config.window_orbits or w.end == self.end_ticks:
            q |= ThrusterCalibration.QUALITY_CUT_SHORT
        if fit.quality & (QUALITY_UNDETERMINED | QUALITY_COUPLING_UNDETERMINED):
            q |= ThrusterCalibration.QUALITY_FEW_FIRINGS
        if fit.n_events_used == 0:
            q |= ThrusterCalibration.QUALITY_NO_DATA
        return q

    def _publish(self, w: RollingWindow, revision: bool) -> list[Emitted]:
        """Solve window ``w``; what to publish (nothing for a revision that changed nothing).
        The firings are published once, when the window first closes."""
        fit, table_in, unusable = self._solve(w)
        quality = self._quality(w, fit)
        solved = self.windows.record(w.key, w, _Solved(w, fit, quality),
                                     same=lambda a, b: _same_fit(a.fit, b.fit))
        if solved is None:
            return []
        f_obt = table_in[0]
        for a, b in unusable.tolist():
            if w.start <= a < w.end and (a, b) not in self.unusable_found:
                self.unusable_found.append((a, b))
                del self.unusable_found[:-100]
                # counted once, by the window the stretch starts in (the firings are
                # published flagged unusable)
                n = int(np.count_nonzero((f_obt >= a) & (f_obt < b)))
                self.reject("in_unusable_stretch", f"out-of-margin recovery: {n} firings over "
                            f"{(b - a) / OBT_TICK_HZ:.0f} s from OBT {a / OBT_TICK_HZ:.1f} s "
                            "excluded", n)
        if fit.quality & QUALITY_NOT_CONVERGED:
            self.reject("fit_not_converged", f"orbits {w.first_orbit}-{w.last_orbit}")
        out: list[Emitted] = [(THRUSTER_CALIBRATION, self._calibration(w, fit, quality,
                                                                       solved.revision))]
        if not revision:
            self.windows_published += 1
            out += self._firings(w, fit, table_in)
            self.last = solved
        return out

    def _calibration(self, w: RollingWindow, fit: ThrusterFit, quality: int, revision: int
                     ) -> ThrusterCalibration:
        return ThrusterCalibration(
            stamp_utc_ns=self._stamp_ns(w.end), first_orbit=max(int(w.first_orbit), 0),
            last_orbit=max(int(w.last_orbit), 0),
            n_firings=np.asarray(fit.n_firings, np.uint32),
            gain_rad_s_per_unit=np.asarray(fit.gain_rad_s_per_unit, float),
            sigma_gain_rad_s_per_unit=np.asarray(fit.sigma_gain_rad_s_per_unit, float),
            zero_point_units=np.asarray(fit.zero_point_units, float),
            sigma_zero_point_units=np.asarray(fit.sigma_zero_point_units, float),
            residual_rad_s=np.asarray(fit.residual_rad_s, float),
            torque_nm=np.asarray(fit.torque_nm, float),
            cross_coupling_plus_z=np.asarray(fit.cross_coupling_plus_z, float),
            cross_coupling_minus_z=np.asarray(fit.cross_coupling_minus_z, float),
            cov_gain_zero_point=gain_zero_point_covariance(fit),
            sigma_cross_coupling_plus_z=np.asarray(fit.sigma_cross_coupling_plus_z, float),
            sigma_cross_coupling_minus_z=np.asarray(fit.sigma_cross_coupling_minus_z, float),
            revision=int(revision), quality=int(quality))

    def _utc_of(self, obt_ticks: float) -> float:
        """UTC of an OBT through the orbit events (-inf before two are known)."""
        if len(self.pairs) < 2 or not np.isfinite(obt_ticks):
            return -np.inf
        return float(np.interp(obt_ticks, self.pairs[:, 1], self.pairs[:, 0]))

    def _stamp_ns(self, obt_ticks: float) -> int:
        if len(self.pairs) < 2:
            return 0
        utc = float(np.interp(obt_ticks, self.pairs[:, 1], self.pairs[:, 0]))
        return int(round(utc * 1e9))

    def _predictor(self, w: RollingWindow, fit: ThrusterFit) -> ThrusterFit:
        """The latest calibration before this window, unless a cut (another tank) lies
        between: then this window's own."""
        last = self.last
        if last is None or any(last.window.start < c <= w.end for c in self.cut_ticks):
            return fit
        return last.fit

    def _firings(self, w: RollingWindow, fit: ThrusterFit, table_in) -> list[Emitted]:
        f_obt, f_thr, f_units, flags, events, changes = table_in
        table = firing_table(f_obt, f_thr, f_units, flags, events, changes,
                             self._predictor(w, fit))
        lo = max(self.published_to, w.start)
        mine = (table.obt_ticks >= lo) & (table.obt_ticks < w.end)
        self.published_to = max(self.published_to, w.end)
        detail = table.detail_flags[mine]
        real = (detail & FLAG_ARTIFICIAL) == 0
        counted = np.where(detail & FLAG_UNUSABLE, FLAG_UNUSABLE, detail)[real]
        for bit, reason in FLAG_REASONS.items():
            n = int(np.count_nonzero(counted & bit))
            if n and bit != FLAG_UNUSABLE:
                self.reject(reason, f"{n} firing record(s) in orbits {w.first_orbit}-"
                            f"{w.last_orbit}", n)
            elif n:
                self.counted_unusable = getattr(self, "counted_unusable", 0) + n
        # records kept out of the fit are not usable for the exchange either
        not_usable = ((detail & (FLAGS_NOT_FITTED & ~FLAG_ARTIFICIAL)) != 0)
        contract = table.flags[mine] | np.where(not_usable, FiringBlock.FLAG_UNUSABLE, 0)
        dw, sdw = table.dw_rad_s[mine], table.sigma_dw_rad_s[mine]
        pred, spred = table.predicted_dw_rad_s[mine], table.sigma_predicted_dw_rad_s[mine]
        usable = (contract == 0) & (table.on_time_units[mine] > 0)
        rms, z, n = prediction_residuals(dw, sdw, pred, spred, mask=usable)
        # the message has no NaN: a change not measured (or, for a real firing, not predicted:
        # a thruster undetermined) is published as 0 and the firing flagged unusable
        real = table.thruster[mine] != ARTIFICIAL_THRUSTER
        missing = ~np.all(np.isfinite(dw) & np.isfinite(sdw), axis=1) \
            | (real & ~np.all(np.isfinite(pred), axis=1))
        contract = contract | np.where(missing, FiringBlock.FLAG_UNUSABLE, 0)
        dw, sdw, pred, spred = (np.nan_to_num(a, nan=0.0) for a in (dw, sdw, pred, spred))
        if np.any(n > 0):
            self.figures = {"prediction_rms_rad_s": float(np.nanmax(rms)),
                            "prediction_z": float(np.nanmax(z)),
                            "prediction_rms_x_rad_s": float(rms[0]),
                            "prediction_rms_y_rad_s": float(rms[1]),
                            "prediction_rms_z_rad_s": float(rms[2]),
                            "prediction_n": int(n.max())}
        # a window without new firings still says how far the firings are out (the
        # consumers' watermark: the torque node closes an orbit on it)
        self.firings_published += int(mine.sum())
        block = FiringBlock(
            stamp_utc_ns=self._stamp_ns(w.end),
            obt_ticks=table.obt_ticks[mine].astype(np.uint64),
            thruster=np.clip(table.thruster[mine], 0, 255).astype(np.uint8),
            on_time_units=np.clip(table.on_time_units[mine], 0, 65535).astype(np.uint16),
            dwx_rad_s=dw[:, 0], dwy_rad_s=dw[:, 1], dwz_rad_s=dw[:, 2], sigma_dw_rad_s=sdw,
            predicted_dwx_rad_s=pred[:, 0], predicted_dwy_rad_s=pred[:, 1],
            predicted_dwz_rad_s=pred[:, 2], sigma_predicted_dw_rad_s=spred,
            flags=contract.astype(np.uint8), obt_end_ticks=int(np.ceil(w.end)))
        return [(THRUSTER_FIRINGS, block)]

    # -- diagnostics ----------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        s: dict[str, Any] = {"windows_published": self.windows_published,
                             "revisions": self.windows.revisions,
                             "firings_published": self.firings_published,
                             "unusable_stretches": len(self.unusable_found),
                             "firings_in_unusable": getattr(self, "counted_unusable", 0),
                             "late_data": self.late, "cut_points": len(self.cut_ticks),
                             "destorages_held": len(self.destorages)}
        if self.last is not None:
            fit = self.last.fit
            s["last_last_orbit"] = int(self.last.window.last_orbit)
            s["last_undetermined"] = int(np.count_nonzero(~np.asarray(fit.determined)))
            s["last_quality"] = int(self.last.quality)
            s["last_unusable_excluded"] = int(bool(fit.quality & QUALITY_UNUSABLE_EXCLUDED))
            s["last_not_converged"] = int(bool(fit.quality & QUALITY_NOT_CONVERGED))
            if np.isfinite(fit.residual_rad_s).any():
                # the noise left after the fit (the seed's figure) and the thrusters' own
                # part of it, worst thruster
                s["last_residual_max_rad_s"] = float(np.nanmax(fit.residual_rad_s))
                s["last_own_noise_max_rad_s"] = float(np.nanmax(fit.own_noise_rad_s))
        s.update(self.figures)
        return s


def gain_zero_point_covariance(fit: ThrusterFit) -> np.ndarray:
    """cov(gain, zero point) per thruster (6,), rad/s: zero point = beta / alpha to first
    order from the (alpha, beta) covariance, as ``model.fit_calibration`` propagates its sigma
    (a prediction gain (u - zero point) needs it: the zero point lies ~16 units beyond the
    on-times, so gain and zero point are strongly correlated)."""
    cov = np.asarray(fit.covariance, float)
    alpha = np.asarray(fit.gain_rad_s_per_unit, float)
    zp = np.asarray(fit.zero_point_units, float)
    k = np.arange(6)
    return (cov[k, 6 + k] - zp * cov[k, k]) / alpha


def _same_fit(a: ThrusterFit, b: ThrusterFit) -> bool:
    return bool(np.array_equal(a.parameters, b.parameters, equal_nan=True)
                and np.array_equal(a.n_firings, b.n_firings))
