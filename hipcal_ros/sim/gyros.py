"""Gyro truth: which gyros run when, their rotors' momentum (torques on the satellite), and
their readings (seed 8.3, eq. 8.2).

A reading covers one observational frame (two 16/15 s readouts summed). The measured angle is
response . (integral of w) + drift x T + noise, where the noise comes from the reset
mechanism the seed describes: each reading carries its own readout error a_n plus the error of
the previous reset, b_n - b_{n-1} (lag-1 correlation -sigma_b^2/(sigma_a^2 + 2 sigma_b^2) =
-0.2 for sigma_b = sigma_a/sqrt(3)). Quantisation keeps the remainder for the next reading
(counts = floor of the running angle difference), adding q^2/6 to the variance and pulling the
lag-1 correlation towards -0.5.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..mission.constants import ARCSEC_RAD, DAY_S
from ..mission.timescales import mission_day

RESET_TO_READOUT = 1.0 / np.sqrt(3.0)


def in_intervals(days, intervals):
    days = np.asarray(days, dtype=float)
    inside = np.zeros(days.shape, dtype=bool)
    for lo, hi in intervals or []:
        inside |= (days >= lo) & (days < hi)
    return inside


@dataclass
class Destorage:
    gyro_id: int
    spin_up_start: float     # UTC s
    spin_s: float
    run_s: float
    momentum: np.ndarray

    @property
    def spin_down_end(self) -> float:
        return self.spin_up_start + 2 * self.spin_s + self.run_s

    def level(self, t):
        """Rotor speed relative to nominal (0..1) at UTC t: ramp up, run, ramp down."""
        t = np.asarray(t, dtype=float)
        up = (t - self.spin_up_start) / self.spin_s
        down = (self.spin_down_end - t) / self.spin_s
        return np.clip(np.minimum(up, down), 0.0, 1.0)

    def level_rate(self, t):
        t = np.asarray(t, dtype=float)
        rising = (t >= self.spin_up_start) & (t < self.spin_up_start + self.spin_s)
        falling = (t >= self.spin_down_end - self.spin_s) & (t < self.spin_down_end)
        return (rising.astype(float) - falling.astype(float)) / self.spin_s


@dataclass
class GyroSchedule:
    cfg: dict
    t_start: float
    t_end: float
    destorages: list[Destorage] = field(default_factory=list)

    def __post_init__(self):
        self.units = {int(k): v for k, v in self.cfg["units"].items()}
        if not self.cfg["destorage"]:
            return
        interval = self.cfg["destorage_interval_days"] * DAY_S
        t = self.t_start + self.cfg["destorage_first_day_offset"] * DAY_S
        while t < self.t_end:
            for n, gyro_id in enumerate(sorted(self.units)):
                start = t + n * 2 * 3600.0  # idle gyros tested one after the other (assumption)
                if not self.active(gyro_id, start) and start < self.t_end:
                    self.destorages.append(Destorage(
                        gyro_id, start, self.cfg["destorage_spin_s"], self.cfg["destorage_run_s"],
                        np.asarray(self.units[gyro_id]["angular_momentum_nms"], float)))
            t += interval

    def active(self, gyro_id: int, utc_s):
        """True where the gyro is in operational use (its readings are in the telemetry),
        failing stretches included: the seed's gyro 1 "breaking up" was seen in its data."""
        unit = self.units[gyro_id]
        days = mission_day(utc_s)
        return in_intervals(days, unit["active"]) | in_intervals(days, unit.get("failing"))

    def momentum_factor(self, gyro_id: int, utc_s):
        """Rotor momentum relative to nominal and its rate (1/s): 1 and 0 except in a
        breakdown stretch, where the momentum wobbles (seed 8.3: gyro 4's breakdown showed
        as torque changes, most likely of its angular momentum)."""
        utc_s = np.asarray(utc_s, dtype=float)
        var = self.units[gyro_id].get("momentum_variation")
        if not var:
            return np.ones(utc_s.shape), np.zeros(utc_s.shape)
        inside = in_intervals(mission_day(utc_s), var["days"])
        omega = 2 * np.pi / (var["period_h"] * 3600.0)
        factor = 1 + inside * var["amplitude"] * np.sin(omega * utc_s)
        rate = inside * var["amplitude"] * omega * np.cos(omega * utc_s)
        return factor, rate

    def failing(self, gyro_id: int, utc_s):
        return in_intervals(mission_day(utc_s), self.units[gyro_id].get("failing"))

    def rotor_momentum(self, utc_s):
        """Total angular momentum of running rotors (operational and de-stored), N m s."""
        utc_s = np.asarray(utc_s, dtype=float)
        total = np.zeros(utc_s.shape + (3,))
        for gyro_id, unit in self.units.items():
            h = np.asarray(unit["angular_momentum_nms"], float)
            factor, _ = self.momentum_factor(gyro_id, utc_s)
            total += (self.active(gyro_id, utc_s) * factor)[..., None] * h
        for d in self.destorages:
            total += d.level(utc_s)[..., None] * d.momentum
        return total

    def spin_torque(self, utc_s):
        """Reaction torque of rotors spinning up or down (-dh/dt), N m."""
        utc_s = np.asarray(utc_s, dtype=float)
        total = np.zeros(utc_s.shape + (3,))
        for d in self.destorages:
            total -= d.level_rate(utc_s)[..., None] * d.momentum
        for gyro_id, unit in self.units.items():
            if unit.get("momentum_variation"):
                _, rate = self.momentum_factor(gyro_id, utc_s)
                h = np.asarray(unit["angular_momentum_nms"], float)
                total -= (self.active(gyro_id, utc_s) * rate)[..., None] * h
        return total


class GyroReadout:
    """Counts of one gyro, frame after frame; carries the quantisation remainder and the last
    reset error across calls so that chunks join seamlessly."""

    def __init__(self, gyro_id: int, unit: dict, cfg: dict, rng):
        self.gyro_id = gyro_id
        self.unit = unit
        self.quantum = cfg["quantum_rad"]
        self.integration_s = cfg["integration_s"]
        self.cfg = cfg
        self.rng = rng
        axis = np.asarray(unit["axis"], float)
        self.response = unit["scale"] * axis / np.linalg.norm(axis)
        self.remainder = 0.0         # running angle mod one count, counts
        self.last_reset = 0.0        # b_{n-1}, rad/s
        self.drift_walk = 0.0        # random-walk part of the drift, rad/s
        self.bursts: list[tuple[float, float]] = []

    def drift_rad_s(self, temperature, utc_s):
        u = self.unit
        drift = (u["drift_arcsec_s"] + u["drift_per_temperature_arcsec_s"] * (temperature - 1.0))
        if not u.get("heater", True) and u.get("wave_arcsec_s"):
            drift = drift + u["wave_arcsec_s"] * np.sin(2 * np.pi * u["wave_hz"] * utc_s)
        return drift * ARCSEC_RAD

    def _noise_scale(self, utc_s, failing):
        scale = np.where(failing, self.cfg["failing_noise_factor"], 1.0)
        rate = self.cfg["burst_rate_per_day"]
        if rate > 0 and len(utc_s):
            span = (utc_s[-1] - utc_s[0]) / DAY_S
            for _ in range(self.rng.poisson(rate * span)):
                start = self.rng.uniform(utc_s[0], utc_s[-1])
                self.bursts.append((start, start + self.rng.uniform(*self.cfg["burst_duration_s"])))
        for lo, hi in self.bursts:
            scale = np.where((utc_s >= lo) & (utc_s < hi), scale * self.cfg["burst_noise_factor"],
                             scale)
        return scale

    def read(self, frame_angles, utc_mid_s, temperature, failing):
        """Counts for consecutive frames from the true angle vectors (N, 3) turned in each.

        Returns (counts int32, true rate rad/s = response . w_mean + drift, drift rad/s,
        noise scale)."""
        n = len(frame_angles)
        # the drift's own random walk (seed 8.3: "the background of the drift variations is
        # unknown"), carried from chunk to chunk
        sigma_walk = self.cfg["drift_random_walk_arcsec_s_per_sqrt_day"] * ARCSEC_RAD * np.sqrt(
            self.integration_s / DAY_S)
        walk = self.drift_walk + np.cumsum(self.rng.normal(0.0, sigma_walk, n))
        self.drift_walk = walk[-1] if n else self.drift_walk
        drift = self.drift_rad_s(temperature, utc_mid_s) + walk
        true_rate = frame_angles @ self.response / self.integration_s + drift
        sigma_a = self.unit["noise_arcsec_s"] * ARCSEC_RAD
        scale = self._noise_scale(utc_mid_s, failing)
        readout = self.rng.normal(0.0, 1.0, n) * sigma_a * scale
        reset = self.rng.normal(0.0, 1.0, n) * sigma_a * RESET_TO_READOUT * scale
        previous = np.concatenate([[self.last_reset], reset[:-1]])
        measured = true_rate + readout + reset - previous
        running = self.remainder + np.cumsum(measured * self.integration_s / self.quantum)
        edges = np.floor(np.concatenate([[self.remainder], running]))
        counts = np.diff(edges).astype(np.int64)
        self.remainder = running[-1] - edges[-1] if n else self.remainder
        self.last_reset = reset[-1] if n else self.last_reset
        return counts.astype(np.int32), true_rate, drift, scale
