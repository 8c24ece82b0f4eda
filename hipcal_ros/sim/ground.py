"""Ground segment truth: station visibility, passes and hand-overs, and the time tags
(seed 8.2: light time, receiver delays, 1-s lock-in errors, Goldstone's delay jumps).

A tag is the UTC at which the station tagged the start of a telemetry format:
  gst = utc_emit + light_time + reported_delay + delay_correction + noise + lock-in seconds.
The receiver locks on the satellite's 1-s block signal at acquisition and re-locks now and
then during a pass; a lock may be off by whole seconds, and the error lasts until the next
re-lock: minutes to hours, not always a whole pass (seed 8.2). Goldstone's delay changes with
its equipment: a few configurations whose delays differ by tens of ms, switched at pass
starts and inside passes, and which may come back (seed Fig. 8.4).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..mission.constants import DEG_RAD
from ..mission.geometry import celestial_to_terrestrial, elevation_rad, station_itrs_m
from ..mission.light_time import light_time_from_emission
from ..mission.stations import STATIONS
from ..mission.timescales import utc_s_from_iso


def station_positions(scenario_stations: dict):
    """(ITRS position m, available-from UTC s, available-to UTC s) per station code: the
    mission's station table (mission.stations), unless the scenario gives a station its own
    position (a station not in the table, or a deliberately wrong one; ``available_to``
    optional, default: never closed)."""
    out = {}
    for code, s in scenario_stations.items():
        if "lat_deg" in s:
            to = s.get("available_to")
            out[code] = (station_itrs_m(s["lat_deg"], s["lon_deg"], s["height_m"]),
                         utc_s_from_iso(str(s["available_from"])),
                         np.inf if to is None else utc_s_from_iso(str(to)))
        else:
            out[code] = (STATIONS[code].itrs_m, STATIONS[code].valid_from_utc_s,
                         STATIONS[code].valid_to_utc_s)
    return out


def operations_end_utc_s(scenario_stations: dict) -> float:
    """UTC s after which none of the scenario's stations receives (the end of operations): a
    simulated span reaching beyond it is refused."""
    return max(to for _, _, to in station_positions(scenario_stations).values())


@dataclass
class Pass:
    station: str
    index: int               # n-th pass of this station in the run (0-based)
    start_utc: float
    end_utc: float = np.nan
    lockin_s: int = 0             # lock-in error of the acquisition lock
    delay_correction_s: float = 0.0   # true correction at acquisition
    n_tags: int = 0
    n_relocks: int = 0
    tag_noise_s: float = 0.0      # this pass's white noise level of a tag
    n_outliers: int = 0


@dataclass
class GroundSegment:
    scenario: dict
    rng: np.random.Generator
    passes: list[Pass] = field(default_factory=list)
    #: draws of the world's extra imperfections (issue 23.4), apart from ``rng`` so that a
    #: seed's passes, lock-ins and Goldstone changes stay what they were
    rng_extra: np.random.Generator | None = None

    def __post_init__(self):
        self.cfg = self.scenario["ground"]
        self.stations = self.scenario["stations"]
        self.codes = sorted(self.stations)
        positions = station_positions(self.stations)
        self.itrs = {c: p for c, (p, _, _) in positions.items()}
        self.available_from = {c: t for c, (_, t, _) in positions.items()}
        self.available_to = {c: t for c, (_, _, t) in positions.items()}
        self.correction = {c: float(s["delay_correction_s"]) for c, s in self.stations.items()}
        self.pass_count = {c: 0 for c in self.codes}
        self.current: Pass | None = None
        self.pending: tuple[str, float] | None = None  # hand-over target and acquisition time
        # forced cases (scenarios, tests): per (station, pass), lock-ins at a time into the pass
        # (hours; 0 = the acquisition lock) lasting until a forced re-lock after duration_h
        # (absent: until the next random re-lock); Goldstone changes likewise
        self.forced_lockins: dict = {}
        for e in self.cfg.get("lockin_events") or []:
            self.forced_lockins.setdefault((e["station"], int(e["pass"])), []).append(
                (float(e.get("start_h", 0.0)) * 3600.0, int(e["seconds"]),
                 float(e["duration_h"]) * 3600.0 if e.get("duration_h") is not None else None))
        self.forced_jumps: dict = {}
        for e in self.cfg.get("goldstone_jumps") or []:
            self.forced_jumps.setdefault(int(e["pass"]), []).append(
                (float(e.get("at_h", 0.0)) * 3600.0, float(e["correction_s"])))
        # each reference station's delay is off by a small amount per pass that no hand-over
        # can show (both references are taken as exact): issue 23.4
        self.reference_error_s = {c: float(v) for c, v in
                                  (self.cfg.get("reference_delay_error_s") or {}).items()}
        self.pass_error_s = 0.0
        self.extra = self.rng_extra if self.rng_extra is not None else np.random.default_rng(0)
        self.lockin_now = 0
        self.next_relock = np.inf
        self.next_gds_change = np.inf
        self.pass_events: list = []   # forced (time, kind, value) of the current pass, sorted

    def _draw_lockin(self, code: str) -> int:
        """Lock-in error of one (re)lock: whole seconds, mostly 0 (seed 8.2: 11 in the mission)."""
        if self.rng.random() < self.cfg["lockin_probability_per_lock"].get(code, 0.0):
            size = 2 if self.rng.random() < self.cfg["lockin_two_second_fraction"] else 1
            return size * (1 if self.rng.random() < 0.5 else -1)
        return 0

    def _next_after(self, t: float, rate_per_hour: float) -> float:
        return t + self.rng.exponential(3600.0 / rate_per_hour) if rate_per_hour > 0 else np.inf

    def _gds_switch(self) -> None:
        """Goldstone changes to another of its equipment configurations."""
        states = self.cfg["goldstone_delay_states_s"]
        others = [c for c in states if c != self.correction["GDS"]]
        if others:
            self.correction["GDS"] = float(others[int(self.rng.integers(len(others)))])

    def _start_pass(self, code: str, t: float) -> None:
        index = self.pass_count[code]
        self.pass_count[code] += 1
        forced = self.forced_lockins.get((code, index), [])
        self.pass_events = []
        for start, seconds, duration in forced:
            end = t + start + duration if duration is not None else None
            self.pass_events.append((t + start, "lock", (seconds, end)))
            if end is not None:
                self.pass_events.append((end, "lock", (0, None)))
        self.pass_events += [(t + at, "gds", value) for at, value in self.forced_jumps.get(index, [])
                             if code == "GDS"]
        self.pass_events.sort(key=lambda e: e[0])
        self.lockin_now = self._draw_lockin(code)
        self.next_relock = self._next_after(t, self.cfg["relock_rate_per_hour"])
        if code == "GDS":
            if self.rng.random() < self.cfg["goldstone_change_probability_per_pass"]:
                self._gds_switch()
            self.next_gds_change = self._next_after(t, self.cfg["goldstone_change_rate_per_hour"])
        sigma = self.reference_error_s.get(code, 0.0)
        self.pass_error_s = float(self.extra.normal(0.0, sigma)) if sigma > 0 else 0.0
        # each pass has its own noise level (receiver, link margin): issue 23.4
        spread = float(self.cfg.get("tag_noise_pass_spread", 0.0))
        level = self.cfg["tag_noise_s"] * (float(np.exp(self.extra.normal(0.0, spread)))
                                           if spread > 0 else 1.0)
        self.current = Pass(code, index, t, lockin_s=self.lockin_now,
                            delay_correction_s=self.correction[code] + self.pass_error_s,
                            tag_noise_s=level)
        self.passes.append(self.current)
        self._apply_forced(t)
        self.current.lockin_s = self.lockin_now
        self.current.delay_correction_s = self.correction[code] + self.pass_error_s

    def _in_pass(self) -> Pass:
        """The pass under way (these steps run only inside one)."""
        if self.current is None:
            raise RuntimeError("no pass under way")
        return self.current

    def _apply_forced(self, t: float) -> None:
        while self.pass_events and self.pass_events[0][0] <= t:
            _, kind, value = self.pass_events.pop(0)
            if kind == "lock":
                self.lockin_now, end = value
                self._in_pass().n_relocks += 1
                if end is not None:   # a forced stretch ends with its own re-lock
                    self.next_relock = max(self.next_relock, end + 1.0)
            else:
                self.correction["GDS"] = value

    def _during_pass(self, t: float) -> None:
        """Re-locks and equipment changes inside the current pass, up to ``t``."""
        code = self._in_pass().station
        if t >= self.next_relock:
            self.lockin_now = self._draw_lockin(code)
            self._in_pass().n_relocks += 1
            self.next_relock = self._next_after(t, self.cfg["relock_rate_per_hour"])
        if code == "GDS" and t >= self.next_gds_change:
            self._gds_switch()
            self.next_gds_change = self._next_after(t, self.cfg["goldstone_change_rate_per_hour"])
        self._apply_forced(t)

    def _end_pass(self, t: float) -> None:
        self._in_pass().end_utc = t
        self.current = None

    def track(self, utc_emit_s, sat_m):
        """Which station tags each format: (station index into self.codes or -1, elevations)."""
        c2t = celestial_to_terrestrial(utc_emit_s)
        elevation = np.stack([elevation_rad(sat_m, np.einsum("...ji,j->...i", c2t, self.itrs[c]))
                              for c in self.codes], axis=-1) / DEG_RAD
        for k, code in enumerate(self.codes):
            # a station receives only while it serves the mission (its validity period)
            closed = (utc_emit_s < self.available_from[code]) | (utc_emit_s >= self.available_to[code])
            elevation[closed, k] = -90.0
        mask, low = self.cfg["elevation_mask_deg"], -self.cfg["below_horizon_deg"]
        handover_el = self.cfg["handover_at_elevation_deg"]
        chosen = np.full(len(utc_emit_s), -1, dtype=np.int64)
        self.tag_passes: list[Pass] = []  # the pass of each tagged format, in order
        self.tag_lockin: list[int] = []   # lock-in error and true correction of each
        self.tag_correction: list[float] = []
        index = {c: k for k, c in enumerate(self.codes)}
        for i, t in enumerate(utc_emit_s):
            el = elevation[i]
            if self.current is not None:
                k = index[self.current.station]
                # hand over only to a station clearly higher, so that a new pass does not
                # hand straight back
                others = [j for j in range(len(self.codes))
                          if j != k and el[j] >= handover_el + 2.0 and el[j] > el[k]]
                if el[k] < low:
                    self._end_pass(t)
                elif el[k] < handover_el and others and self.pending is None:
                    best = max(others, key=lambda j: el[j])
                    self._end_pass(t)
                    self.pending = (self.codes[best], t + self.rng.uniform(*self.cfg["handover_gap_s"]))
            if self.current is None:
                if self.pending is not None:
                    code, t_acq = self.pending
                    if el[index[code]] < low:
                        self.pending = None
                    elif t >= t_acq:
                        self.pending = None
                        self._start_pass(code, t)
                if self.current is None and self.pending is None:
                    # acquisition (lock-in) takes as long as at a hand-over
                    up = [j for j in range(len(self.codes)) if el[j] >= mask]
                    if up:
                        self.pending = (self.codes[max(up, key=lambda j: el[j])],
                                        t + self.rng.uniform(*self.cfg["handover_gap_s"]))
            if self.current is not None:
                if self.current.n_tags:
                    self._during_pass(t)
                chosen[i] = index[self.current.station]
                self.current.n_tags += 1
                self.tag_passes.append(self.current)
                self.tag_lockin.append(self.lockin_now)
                self.tag_correction.append(self.correction[self.current.station] + self.pass_error_s)
        return chosen, elevation

    def tags(self, utc_emit_s, sat_m, chosen):
        """Time tags of the formats :meth:`track` just assigned (chosen >= 0): (keep mask, gst,
        light time, reported delay, true correction, lock-in seconds, station codes)."""
        keep = chosen >= 0
        t, sat, idx = utc_emit_s[keep], sat_m[keep], chosen[keep]
        lt = np.zeros(len(t))
        for k, code in enumerate(self.codes):
            sel = idx == k
            if sel.any():
                lt[sel] = light_time_from_emission(t[sel], sat[sel], self.itrs[code])
        reported = np.array([self.stations[self.codes[k]]["reported_delay_s"] for k in idx])
        correction = np.array(self.tag_correction, dtype=float)
        lockin = np.array(self.tag_lockin, dtype=np.int64)
        # the unit draw as before (a seed's other tags unchanged), at each pass's own level,
        # plus now and then an outlier (issue 23.4)
        level = np.array([p.tag_noise_s for p in self.tag_passes]) / self.cfg["tag_noise_s"]
        noise = self.rng.normal(0.0, self.cfg["tag_noise_s"], len(t)) * level
        self.tag_outlier_s = self.outliers(self.tag_passes)   # the truth's record of them
        noise += self.tag_outlier_s
        gst = t + lt + reported + correction + noise + lockin
        return keep, gst, lt, reported, correction, lockin, [self.codes[k] for k in idx]

    def outliers(self, tag_passes: list[Pass]) -> np.ndarray:
        """Outlier errors of the tags (0 for most), s: with probability
        ``tag_outlier_probability`` a tag is off by a size uniform in ``tag_outlier_size_s``,
        either sign; counted in each pass."""
        n = len(tag_passes)
        p = float(self.cfg.get("tag_outlier_probability", 0.0))
        out = np.zeros(n)
        if p <= 0 or n == 0:
            return out
        hit = np.flatnonzero(self.extra.random(n) < p)
        lo, hi = self.cfg["tag_outlier_size_s"]
        out[hit] = self.extra.uniform(lo, hi, hit.size) * self.extra.choice([-1.0, 1.0], hit.size)
        for k in hit:
            tag_passes[k].n_outliers += 1
        return out
