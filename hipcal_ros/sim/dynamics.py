"""Attitude simulation over chunks of observational frames: torques along the nominal
attitude, segment-wise propagation, and the deadband controller's firings."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..mission.constants import (
    ARCSEC_RAD,
    DAY_S,
    FRAME_TICKS,
    MAS_RAD,
    MISSION_DAY0_UTC_S,
    OBT_TICK_HZ,
    R_EARTH_EQ_M,
)
from ..mission.geometry import (
    celestial_to_terrestrial,
    quat_conj,
    quat_mul,
    quat_to_rotvec,
    sun_geocentric_m,
)
from ..mission.timescales import mission_day
from .attitude import (
    SUBSTEPS,
    ThrusterModel,
    attitude_error,
    external_torques,
    nominal_attitude,
    plan_firings,
    propagate_segment,
    true_attitude_corrections,
)
from .clock import event_utc_s, perigee_heating_factor
from .shadow import TruthShadow

HORIZON_FRAMES = 96
FRAME_S = FRAME_TICKS / OBT_TICK_HZ


@dataclass
class Firing:
    frame_ticks: int
    utc_s: float
    thruster: int
    units: int
    delta_omega: np.ndarray


@dataclass
class ChunkAttitude:
    """What one chunk of frames produced (arrays over frames unless said)."""
    frame_ticks: np.ndarray        # OBT of each frame start
    mid_utc_s: np.ndarray          # UTC at each frame middle (the attitude sample instant)
    w_mid: np.ndarray              # true rates at frame middles (N, 3), rad/s
    q_mid: np.ndarray              # true attitude at frame middles (N, 4)
    angles: np.ndarray             # integral of w over each frame (N, 3), rad
    torque_parts: dict             # N m at frame middles, by part
    spin_phase: np.ndarray         # rad at frame middles
    sunlit: np.ndarray             # bool at frame middles (at least half the Sun visible)
    sun_distance_au: np.ndarray
    rotor_momentum: np.ndarray     # (N, 3) N m s
    error: np.ndarray              # attitude error at frame starts (N, 3), rad
    firings: list
    grid_utc_s: np.ndarray         # quarter-frame grid (4N + 1,)
    grid_error_rad: np.ndarray     # true attitude relative to nominal on it (4N + 1, 3)
    q_nom_mid: np.ndarray          # nominal attitude at frame middles (N, 4)
    hits: list = field(default_factory=list)   # impulsive hits applied in the chunk (hits.Hit)


class AttitudeSim:
    """Carries the attitude state from chunk to chunk."""

    def __init__(self, scenario, orbit, clock, schedule, t_start, rng, hits=()):
        self.cfg = scenario["attitude"]
        self.torque_cfg = scenario["torques"]
        self.thermal_cfg = scenario["thermal"]
        self.thruster_cfg = scenario["thrusters"]
        self.inertia = np.asarray(self.cfg["inertia_kg_m2"], float)
        self.inertia_inv = np.linalg.inv(self.inertia)
        self.orbit, self.clock, self.schedule = orbit, clock, schedule
        # the truth's shadow (sim/shadow.py): the torques' solar terms and the eclipse
        # magnetic moment follow the world's, not the orbit node's model
        self.shadow = TruthShadow(scenario.get("shadow"))
        # the scanning law's phases count from mission day 0, so that they follow the date
        self.t_ref = MISSION_DAY0_UTC_S
        self.rng = rng
        self.thrusters = ThrusterModel(self.thruster_cfg, np.diag(self.inertia),
                                       float(self.thruster_cfg["drift_reference_day"]))
        self.sun_pointing = [(event_utc_s(s, t_start),
                              event_utc_s(s, t_start) + s["duration_days"] * DAY_S)
                             for s in self.cfg.get("sun_pointing") or []]
        # ground updates of the on-board attitude (seed 8.4): the on-board estimate drifted
        # by ``offset_arcmin`` over ``drift_hours`` unnoticed, and the update reveals it
        self.updates = [(event_utc_s(u, t_start), np.radians(np.asarray(u["offset_arcmin"], float) / 60.0),
                         float(u["drift_hours"]) * 3600.0)
                        for u in self.thruster_cfg.get("attitude_updates") or []]
        # impulsive hits (seed 8.6, sim/hits.py), time-sorted, applied in turn
        self.pending_hits = list(hits)
        self._applied: dict[int, list] = {}
        self.recovery_parity = 0
        self.recoveries: list[list[float]] = []   # [start, end] UTC of out-of-margin stretches
        self.q = None
        self.w = None

    def _estimate_bias(self, t):
        """On-board attitude estimate minus truth (rad, (n, 3)) before each ground update."""
        bias = np.zeros((len(t), 3))
        for t_update, offset, drift in self.updates:
            ramp = np.clip((t - (t_update - drift)) / drift, 0.0, 1.0) * (t < t_update)
            bias += ramp[:, None] * offset
        return bias

    def _after_update(self, t):
        """True within an hour after a ground update of the on-board attitude."""
        out = np.zeros(len(t), dtype=bool)
        for t_update, _, _ in self.updates:
            out |= (t >= t_update) & (t < t_update + 3600.0)
        return out

    def _recovery_plan(self, error, error_rate, day):
        """The control software out of its depth (seed 8.4): with an error beyond the margin,
        minimum-length firings in every frame in alternating directions; the one towards
        nominal is doubled while the return is slower than the return rate, so the stretch
        ends after minutes."""
        cfg = self.thruster_cfg
        unit = self.thrusters.min_units(day)
        plan = []
        for axis in range(3):
            e, de = error[axis], error_rate[axis]
            if abs(e) <= cfg["deadband_rad"]:
                continue
            toward = -np.sign(e)
            direction = toward if self.recovery_parity == 0 else -toward
            units = unit
            if direction == toward and toward * de < cfg["return_rate_rad_s"]:
                units = 2 * unit
            plan.append((2 * axis + (0 if direction > 0 else 1), int(units)))
        self.recovery_parity ^= 1
        return plan

    def _sun_angle(self, t):
        """43 deg, slewing to 0 over 3 h into sun-pointing mode and back (assumption)."""
        xi = np.full(np.shape(t), np.radians(self.cfg["sun_angle_deg"]))
        slew = 3 * 3600.0
        for lo, hi in self.sun_pointing:
            ramp = np.clip(np.minimum(t - lo, hi - t) / slew, 0.0, 1.0)
            xi = xi * (1 - ramp)
        return xi

    def sun_pointing_mask(self, t):
        mask = np.zeros(np.shape(t), dtype=bool)
        for lo, hi in self.sun_pointing:
            mask |= (t >= lo) & (t < hi)
        return mask

    def _perigee_windmill(self, utc):
        """y torque after each perigee passage, N m (seed Fig. 8.16: one side heated at perigee
        by an amount that depends on the atmosphere there, so alternate orbits, 40 deg apart in
        perigee longitude, are alike; the heat loss over the following orbit makes the windmill
        torque). Scaled by the perigee heating of the thermal model, decaying after perigee."""
        cfg = self.torque_cfg.get("perigee_windmill")
        out = np.zeros((len(utc), 3))
        if not cfg:
            return out
        period = float(self.orbit.period_s(utc[0]))
        perigees = self.orbit.perigees(utc[0] - 2 * period, utc[-1] + 1.0)
        if perigees.size == 0:
            return out
        pos, _ = self.orbit.state(perigees, velocity=False)
        itrs = np.einsum("...ij,...j->...i", celestial_to_terrestrial(perigees), pos)
        altitude = np.linalg.norm(pos, axis=-1) - R_EARTH_EQ_M
        heating = perigee_heating_factor(altitude, np.arctan2(itrs[:, 1], itrs[:, 0]),
                                         self.thermal_cfg)
        k = np.searchsorted(perigees, utc, side="right") - 1
        valid = k >= 0
        since = utc - perigees[np.maximum(k, 0)]
        level = np.where(valid, heating[np.maximum(k, 0)] * np.exp(-since / cfg["decay_s"]), 0.0)
        out[:, 1] = cfg["amplitude_mas_s2"] * level * MAS_RAD * self.inertia[1, 1]
        return out

    def _hit_indices(self, utc, ticks, n):
        """Grid index (a frame start) of each pending hit up to the chunk's last frame start:
        the first frame start at or after the hit's instant (one left from the previous
        chunk's last frame goes on this chunk's first). Marks them applied: state, so :meth:`run`
        calls it, never the pure :meth:`prepare`."""
        starts = np.arange(0, n - 1, SUBSTEPS)
        out: dict[int, list] = {}
        while self.pending_hits and self.pending_hits[0].utc_s <= utc[starts[-1]]:
            hit = self.pending_hits.pop(0)
            k = int(starts[np.searchsorted(utc[starts], hit.utc_s, side="left")])
            hit.applied_utc_s, hit.frame_obt_ticks = float(utc[k]), int(ticks[k])
            out.setdefault(k, []).append(hit)
        self._applied = {k: list(v) for k, v in out.items()}
        return out

    #: what :meth:`prepare` hands to :meth:`run`
    PREPARED = ("n", "ticks", "utc", "dt", "pos", "d_au", "sunlit", "q_nom", "day", "torque",
                "parts", "spin_phase", "lin", "on_true", "corrections", "d_phase", "w_nom",
                "rotor")

    #: the stages of :meth:`geometry`, in order; each needs the ones before it
    GEOMETRY = ("grid", "orbit", "sun", "sunlit", "nominal", "schedule")

    def geometry(self, first_frame_ticks: int, n_frames: int, upto: str = "schedule",
                 given: dict | None = None) -> dict:
        """The chunk's grid (ticks, UTC, physical steps: the clock must already cover the
        chunk), orbit, Sun, shadow, nominal attitude and the torques that follow the
        perigees and the gyro schedule (windmill, rotors' momentum, spin-up/down), the
        stages of :attr:`GEOMETRY` up to
        ``upto``; those in ``given`` (this method's own output for an earlier stage, made
        anywhere: sim.pipeline makes them in the main process) are taken as they are. Pure."""
        g = dict(given or {})
        stages = self.GEOMETRY[:self.GEOMETRY.index(upto) + 1]
        if "grid" in stages and "utc" not in g:
            n = n_frames * SUBSTEPS + 1
            ticks = first_frame_ticks + np.arange(n) * (FRAME_TICKS // SUBSTEPS)
            utc = self.clock.utc_s(ticks / OBT_TICK_HZ)
            g.update(n=n, ticks=ticks, utc=utc,
                     dt=np.diff(self.clock.physical_s(ticks / OBT_TICK_HZ, utc)))
        if "orbit" in stages and "pos" not in g:
            g["pos"] = self.orbit.state(g["utc"], velocity=False)[0]
        if "sun" in stages and "sun" not in g:
            g["sun"], g["d_au"] = sun_geocentric_m(g["utc"])
        if "sunlit" in stages and "sunlit" not in g:
            g["sunlit"] = self.shadow.sunlit_fraction(g["utc"], g["pos"])  # penumbra: partial
        if "nominal" in stages and "q_nom" not in g:
            g["q_nom"] = nominal_attitude(g["utc"], g["sun"], self.cfg, self.t_ref,
                                          self._sun_angle(g["utc"]))
        if "schedule" in stages and "rotor" not in g:
            utc = g["utc"]
            g["windmill"] = self._perigee_windmill(utc)
            g["rotor"] = (self.schedule.rotor_momentum(utc) if self.torque_cfg["gyro_induced"]
                          else np.zeros((g["n"], 3)))
            g["spin_torque"] = self.schedule.spin_torque(utc)
        return g

    def prepare(self, first_frame_ticks: int, n_frames: int, given: dict | None = None) -> dict:
        """The part of a chunk that does not depend on the attitude state: the grid, orbit,
        Sun, nominal attitude, windmill and gyro torques (:meth:`geometry`; ``given``: its
        stages made already) and the external torques along it. Pure (no random draw, no state), so the attitude worker
        (sim.pipeline) computes the next chunk's in a thread while this one integrates
        (numpy leaves the lock on these long arrays)."""
        g = self.geometry(first_frame_ticks, n_frames, given=given)
        n, ticks, utc, dt, pos, sun, d_au, sunlit, q_nom, windmill, rotor, spin_torque = (
            g[k] for k in ("n", "ticks", "utc", "dt", "pos", "sun", "d_au", "sunlit", "q_nom",
                           "windmill", "rotor", "spin_torque"))
        day = mission_day(utc)
        torque, parts, spin_phase, lin = external_torques(
            q_nom, pos, sun, d_au, sunlit, self.sun_pointing_mask(utc), day, self.inertia,
            self.torque_cfg, utc)
        # torques act on the true attitude, up to 10' off the nominal one: each segment moves
        # them there with the error predicted from its start (the error changes by < 1e-5 rad
        # over a segment beyond that prediction)
        on_true = self.torque_cfg.get("on_true_attitude", False)
        corrections = {k: np.zeros((n, 3)) for k in ("solar", "other_harmonics",
                                                     "gravity_gradient", "magnetic")}
        d_phase = np.zeros(n)
        w_nom = quat_to_rotvec(quat_mul(quat_conj(q_nom[:-1]), q_nom[1:])) / dt[:, None]
        parts["constant"] = parts["constant"] + windmill
        torque = torque + windmill
        parts["gyro_spin_up_down"] = spin_torque
        torque = torque + spin_torque
        return dict(n=n, ticks=ticks, utc=utc, dt=dt, pos=pos, d_au=d_au, sunlit=sunlit,
                    q_nom=q_nom, day=day, torque=torque, parts=parts, spin_phase=spin_phase,
                    lin=lin, on_true=on_true, corrections=corrections, d_phase=d_phase,
                    w_nom=w_nom, rotor=rotor)

    def run(self, first_frame_ticks: int, n_frames: int, prepared: dict | None = None) -> ChunkAttitude:
        """The chunk's attitude from the state the previous chunk left (``prepared``: this
        chunk's :meth:`prepare`, if already made)."""
        p = self.prepare(first_frame_ticks, n_frames) if prepared is None else prepared
        (n, ticks, utc, dt, pos, d_au, sunlit, q_nom, day, torque, parts, spin_phase, lin,
         on_true, corrections, d_phase, w_nom, rotor) = (p[k] for k in self.PREPARED)
        if self.q is None:  # start on the nominal attitude at the nominal rate
            self.q = q_nom[0]
            self.w = np.array([0.0, 0.0, self.cfg["spin_rate_arcsec_s"] * ARCSEC_RAD])
        w_all = np.empty((n, 3))
        q_all = np.empty((n, 4))
        firings = []
        pre_firing: dict[int, np.ndarray] = {}  # grid index of a firing -> rate just before it (end of previous frame)
        control = self.thruster_cfg["enabled"]
        j = 0
        w_all[0], q_all[0] = self.w, self.q
        hit_at = self._hit_indices(utc, ticks, n)
        while j < n - 1:
            for impact in hit_at.pop(j, ()):
                # a step of the true rates at this frame start; the frame before ends with the
                # rate from before it (as at a firing: pre_firing)
                w_now = np.asarray(self.w, float)
                if j > 0:
                    pre_firing.setdefault(j, w_now.copy())
                self.w = w_now + impact.jump_rad_s
                w_all[j] = self.w
            j_end = min([j + SUBSTEPS * HORIZON_FRAMES, n - 1] + [k for k in hit_at if k > j])
            sl = slice(j, j_end + 1)
            seg_torque = torque[sl]
            if on_true:
                e0 = attitude_error(self.q[None, :], q_nom[j:j + 1])[0]
                de0 = self.w - w_nom[j]
                tau = np.concatenate([[0.0], np.cumsum(dt[j:j_end])])
                corr, dph = true_attitude_corrections(lin, sl, e0 + tau[:, None] * de0,
                                                      self.inertia)
                for key, value in corr.items():
                    corrections[key][sl] = value
                d_phase[sl] = dph
                seg_torque = seg_torque + sum(corr.values())
            w, q = propagate_segment(self.q, self.w, dt[j:j_end], seg_torque, rotor[sl],
                                     self.inertia, self.inertia_inv)
            w_all[sl], q_all[sl] = w, q
            fired_at = None
            if control:
                frames = np.arange(0, j_end - j + 1, SUBSTEPS)
                err = attitude_error(q[frames], q_nom[j + frames])
                if self.updates:   # the controller sees its own estimate
                    err = err - self._estimate_bias(utc[j + frames])
                derr = np.diff(err, axis=0) / FRAME_S
                limit = self.thruster_cfg["trigger_fraction"] * self.thruster_cfg["deadband_rad"]
                hit = np.any((np.abs(err[1:]) >= limit) & (err[1:] * derr > 0), axis=1)
                # out of margin after a ground update: the case the software was not made for
                # (elsewhere, e.g. in sun-pointing slews, the normal law goes on)
                over = (np.any(np.abs(err[1:]) > self.thruster_cfg["deadband_rad"], axis=1)
                        & self._after_update(utc[j + frames[1:]]))
                if hit.any() or over.any():
                    m = int(np.argmax(hit | over)) + 1
                    jf = j + frames[m]
                    if over[m - 1]:
                        plan = self._recovery_plan(err[m], derr[m - 1], float(day[jf]))
                        if self.recoveries and utc[jf] - self.recoveries[-1][1] < 2 * FRAME_S + 1:
                            self.recoveries[-1][1] = float(utc[jf])
                        else:
                            self.recoveries.append([float(utc[jf]), float(utc[jf])])
                    else:
                        plan = plan_firings(err[m], derr[m - 1], self.thrusters, float(day[jf]),
                                            self.thruster_cfg,
                                            float(np.linalg.norm(pos[jf])) - R_EARTH_EQ_M)
                    dw = np.zeros(3)
                    for thruster, units in plan:
                        delta = self.thrusters.delta_omega(thruster, units, float(day[jf]),
                                                           self.rng)
                        dw += delta
                        firings.append(Firing(int(ticks[jf]), float(utc[jf]), thruster, units,
                                              delta))
                    pre_firing[jf] = w[frames[m]].copy()
                    self.q, self.w = q[frames[m]], w[frames[m]] + dw
                    w_all[jf] = self.w
                    fired_at = jf
            if fired_at is None:
                self.q, self.w = q[-1], w[-1]
                j = j_end
            else:
                j = fired_at
        applied_hits = [h for k in sorted(self._applied) for h in self._applied[k]]
        if on_true:   # the truth holds the torques and spin phase as they acted
            for key, value in corrections.items():
                parts[key] = parts[key] + value
            spin_phase = spin_phase + d_phase
        mid = np.arange(SUBSTEPS // 2, n - 1, SUBSTEPS)
        starts = np.arange(0, n - 1, SUBSTEPS)
        # Simpson over the four quarter-frame intervals of each frame; a frame that ends at a
        # firing ends with the rate from before it
        w_end = w_all[starts + SUBSTEPS].copy()
        for jf, w_pre in pre_firing.items():
            w_end[jf // SUBSTEPS - 1] = w_pre
        quarter = dt.reshape(n_frames, SUBSTEPS).mean(axis=1)[:, None]
        angles = quarter / 3 * (w_all[starts] + 4 * w_all[starts + 1] + 2 * w_all[starts + 2]
                                + 4 * w_all[starts + 3] + w_end)
        return ChunkAttitude(
            frame_ticks=ticks[starts], mid_utc_s=utc[mid], w_mid=w_all[mid], q_mid=q_all[mid],
            angles=angles, torque_parts={k: v[mid] for k, v in parts.items()},
            spin_phase=spin_phase[mid], sunlit=sunlit[mid] > 0.5, sun_distance_au=d_au[mid],
            rotor_momentum=rotor[mid], error=attitude_error(q_all[starts], q_nom[starts]),
            firings=firings, grid_utc_s=utc, grid_error_rad=attitude_error(q_all, q_nom),
            q_nom_mid=q_nom[mid], hits=applied_hits)
