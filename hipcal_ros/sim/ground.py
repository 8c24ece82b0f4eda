"""Ground segment truth: station visibility, passes and hand-overs, and the time tags
(seed 8.2: light time, receiver delays, 1-s lock-in errors, Goldstone's delay jumps).

A tag is the UTC at which the station tagged the start of a telemetry format:
  gst = utc_emit + light_time + reported_delay + delay_correction + noise + lock-in seconds.
A lock-in error lasts for a whole pass (from lock to the next re-lock).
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
    """(ITRS position m, available-from UTC s) per station code: the mission's station table
    (mission.stations), unless the scenario gives a station its own position (a station not in
    the table, or a deliberately wrong one)."""
    out = {}
    for code, s in scenario_stations.items():
        if "lat_deg" in s:
            out[code] = (station_itrs_m(s["lat_deg"], s["lon_deg"], s["height_m"]),
                         utc_s_from_iso(str(s["available_from"])))
        else:
            out[code] = (STATIONS[code].itrs_m, STATIONS[code].valid_from_utc_s)
    return out


@dataclass
class Pass:
    station: str
    index: int               # n-th pass of this station in the run (0-based)
    start_utc: float
    end_utc: float = np.nan
    lockin_s: int = 0
    delay_correction_s: float = 0.0
    n_tags: int = 0


@dataclass
class GroundSegment:
    scenario: dict
    rng: np.random.Generator
    passes: list[Pass] = field(default_factory=list)

    def __post_init__(self):
        self.cfg = self.scenario["ground"]
        self.stations = self.scenario["stations"]
        self.codes = sorted(self.stations)
        positions = station_positions(self.stations)
        self.itrs = {c: p for c, (p, _) in positions.items()}
        self.available_from = {c: t for c, (_, t) in positions.items()}
        self.correction = {c: float(s["delay_correction_s"]) for c, s in self.stations.items()}
        self.pass_count = {c: 0 for c in self.codes}
        self.current: Pass | None = None
        self.pending: tuple[str, float] | None = None  # hand-over target and acquisition time
        self.forced_lockins = {(e["station"], int(e["pass"])): int(e["seconds"])
                               for e in self.cfg.get("lockin_events") or []}
        self.forced_jumps = {int(e["pass"]): float(e["correction_s"])
                             for e in self.cfg.get("goldstone_jumps") or []}

    def _start_pass(self, code: str, t: float) -> None:
        index = self.pass_count[code]
        self.pass_count[code] += 1
        lockin = self.forced_lockins.get((code, index), 0)
        if not lockin and self.rng.random() < self.cfg["lockin_probability_per_pass"].get(code, 0.0):
            size = 2 if self.rng.random() < self.cfg["lockin_two_second_fraction"] else 1
            lockin = size * (1 if self.rng.random() < 0.5 else -1)
        if code == "GDS":
            if index in self.forced_jumps:
                self.correction[code] = self.forced_jumps[index]
            elif self.rng.random() < self.cfg["goldstone_jump_probability_per_pass"]:
                self.correction[code] += self.rng.normal(0.0, self.cfg["goldstone_jump_sigma_s"])
        self.current = Pass(code, index, t, lockin_s=lockin,
                            delay_correction_s=self.correction[code])
        self.passes.append(self.current)

    def _end_pass(self, t: float) -> None:
        self.current.end_utc = t
        self.current = None

    def track(self, utc_emit_s, sat_m):
        """Which station tags each format: (station index into self.codes or -1, elevations)."""
        c2t = celestial_to_terrestrial(utc_emit_s)
        elevation = np.stack([elevation_rad(sat_m, np.einsum("...ji,j->...i", c2t, self.itrs[c]))
                              for c in self.codes], axis=-1) / DEG_RAD
        for k, code in enumerate(self.codes):
            elevation[utc_emit_s < self.available_from[code], k] = -90.0
        mask, low = self.cfg["elevation_mask_deg"], -self.cfg["below_horizon_deg"]
        handover_el = self.cfg["handover_at_elevation_deg"]
        chosen = np.full(len(utc_emit_s), -1, dtype=np.int64)
        self.tag_passes: list[Pass] = []  # the pass of each tagged format, in order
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
                chosen[i] = index[self.current.station]
                self.current.n_tags += 1
                self.tag_passes.append(self.current)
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
        correction = np.array([p.delay_correction_s for p in self.tag_passes])
        lockin = np.array([p.lockin_s for p in self.tag_passes], dtype=np.int64)
        noise = self.rng.normal(0.0, self.cfg["tag_noise_s"], len(t))
        gst = t + lt + reported + correction + noise + lockin
        return keep, gst, lt, reported, correction, lockin, [self.codes[k] for k in idx]
