"""Orbit events from the ephemeris (numpy/scipy only): apogee and perigee passages and the
apogee-to-apogee orbit numbers of the seed's section 8.1.

The apsides are found where the radial velocity r·v changes sign between two ephemeris
samples, refined on the cubic Hermite interpolant of the position through the two samples
(positions and velocities), not taken at the nearest sample. Eclipses and the exposure factor
(eq. 8.1) arrive with the orbit node's own issue.
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import brentq

from ..blocks import EphemerisBlock, OrbitEvent, stamp_ns
from .base import Emitted, Stage, option

#: Earth's equatorial radius (WGS-84), m: altitudes are given above it.
EARTH_EQUATORIAL_RADIUS_M = 6_378_137.0

APOGEE = "apogee"
PERIGEE = "perigee"


@dataclasses.dataclass(frozen=True)
class ApsisEvent:
    """An apsis passage: orbit number (apogee to apogee), kind, UTC POSIX s, altitude m."""

    orbit: int
    kind: str
    utc_s: float
    altitude_m: float


def apsis_passages(t_s: np.ndarray, r_m: np.ndarray, v_m_s: np.ndarray
                   ) -> list[tuple[str, float, float]]:
    """Apogee and perigee passages within a series of satellite states (section 8.1).

    Parameters
    ----------
    t_s : (n,) array
        Sample epochs, s (strictly increasing).
    r_m, v_m_s : (n, 3) arrays
        Geocentric positions, m, and velocities, m/s.

    Returns
    -------
    list of (kind, t_s, radius_m)
        One entry per sign change of r·v between consecutive samples: ``apogee`` where it
        goes from positive to negative, ``perigee`` the other way; the epoch is the root of
        r·v on the cubic Hermite interpolant of the position over that interval.
    """
    radial = np.einsum("ij,ij->i", r_m, v_m_s)
    k = np.flatnonzero(np.sign(radial[:-1]) * np.sign(radial[1:]) < 0)
    out = []
    for i in k:
        spline = CubicHermiteSpline(t_s[i:i + 2], r_m[i:i + 2], v_m_s[i:i + 2])
        d_spline = spline.derivative()

        def rdot(t: float) -> float:
            return float(np.dot(spline(t), d_spline(t)))

        t_root = brentq(rdot, t_s[i], t_s[i + 1], xtol=1e-6)
        kind = APOGEE if radial[i] > 0 else PERIGEE
        out.append((kind, float(t_root), float(np.linalg.norm(spline(t_root)))))
    return out


class ApsisAccumulator:
    """Streams ephemeris blocks into apsis events with orbit numbers (the first apogee seen
    gets ``first_orbit``; events before it belong to ``first_orbit - 1``). Keeps one sample
    of state between blocks, so memory is constant; samples not after the last one taken are
    refused (returned count) so that the result does not depend on arrival order."""

    def __init__(self, first_orbit: int = 0):
        self.orbit = int(first_orbit) - 1
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None

    def add(self, block: EphemerisBlock) -> tuple[list[ApsisEvent], int]:
        """Events found with this block, and how many of its samples were refused (not
        later than the last sample taken)."""
        t = block.utc_s
        r, v = block.position_m, block.velocity_m_s
        after = self._last[0] if self._last is not None else -np.inf
        # keep only samples later than every sample before them (and than what was taken)
        keep = t > np.maximum.accumulate(np.concatenate([[after], t]))[:-1]
        refused = int((~keep).sum())
        t, r, v = t[keep], r[keep], v[keep]
        if t.size == 0:
            return [], refused
        if self._last is not None:
            t = np.concatenate([[self._last[0]], t])
            r = np.vstack([self._last[1], r])
            v = np.vstack([self._last[2], v])
        events = []
        for kind, t_event, radius in apsis_passages(t, r, v):
            if kind == APOGEE:
                self.orbit += 1
            events.append(ApsisEvent(self.orbit, kind, t_event,
                                     radius - EARTH_EQUATORIAL_RADIUS_M))
        self._last = (float(t[-1]), r[-1].copy(), v[-1].copy())
        return events, refused


EPHEMERIS_TOPIC = "/hipparcos/orbit/ephemeris"
EVENTS_TOPIC = "/hipcal/orbit/events"


@dataclasses.dataclass(frozen=True)
class OrbitConfig:
    first_orbit: int = option(1, "Orbit number of the first apogee seen (events before it "
                              "get this number minus one)", min_value=1, max_value=2**32 - 1)


class OrbitStage(Stage):
    """Orbit events from the ephemeris (see the module docstring)."""

    name = "orbit"
    inputs = (EPHEMERIS_TOPIC,)
    outputs = (EVENTS_TOPIC,)
    Config = OrbitConfig

    def __init__(self, config: OrbitConfig, report=None):
        super().__init__(config, report)
        self.apsides = ApsisAccumulator(first_orbit=config.first_orbit)

    def on_block(self, topic: str, block: EphemerisBlock) -> list[Emitted]:
        events, refused = self.apsides.add(block)
        if refused:
            self.reject("ephemeris_not_increasing", f"{refused} sample(s) not after the last "
                        "one taken (out of order or repeated)", refused)
        return [(EVENTS_TOPIC, OrbitEvent(
            stamp_utc_ns=stamp_ns(e.utc_s), orbit=e.orbit, kind=e.kind, utc_s=e.utc_s,
            obt_ticks=0, altitude_m=e.altitude_m, eclipse_duration_s=0.0)) for e in events]

    def status(self) -> dict:
        return {"orbit": self.apsides.orbit}
