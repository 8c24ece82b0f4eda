"""Orbit events from the ephemeris (numpy/scipy/pyerfa only): apogee and perigee passages
with the apogee-to-apogee orbit numbers, eclipses by the Earth, and the exposure factor of
eq. 8.1 per orbit (seed section 8.1).

Every edge is the root of a smooth function of time on the cubic Hermite interpolant of the
position through two ephemeris samples (positions and velocities), never the nearest sample:
apsides where r·v changes sign; eclipse entry/exit where half of the solar disc is hidden
(the eclipse of eq. 8.1's T_ecl), with the penumbra's and the umbra's edges beside it. The
Sun comes from pyerfa (``mission.geometry.sun_geocentric_m``), the shadow geometry from
``mission.eclipse`` (conical umbra and penumbra of a spherical Earth).
"""
from __future__ import annotations

import dataclasses

import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import brentq

from ..blocks import EphemerisBlock, OrbitEvent, stamp_ns
from ..mission.eclipse import shadow_margins_rad, sunlit_fraction
from ..mission.geometry import sun_geocentric_m
from ..mission.orbit import exposure_factor
from .base import Emitted, Limit, Stage, option

#: Earth's equatorial radius (WGS-84), m: altitudes are given above it.
EARTH_EQUATORIAL_RADIUS_M = 6_378_137.0

APOGEE = "apogee"
PERIGEE = "perigee"
ECLIPSE_ENTRY = "eclipse_entry"
ECLIPSE_EXIT = "eclipse_exit"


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


def eclipse_edges(t_s: np.ndarray, r_m: np.ndarray, v_m_s: np.ndarray
                  ) -> dict[str, list[tuple[float, bool, float]]]:
    """Edges of the Earth's shadow within a series of satellite states (section 8.1, Fig. 8.3).

    Parameters
    ----------
    t_s : (n,) array
        Sample epochs, UTC POSIX s (strictly increasing).
    r_m, v_m_s : (n, 3) arrays
        Geocentric positions, m, and velocities, m/s, J2000 axes.

    Returns
    -------
    dict
        For ``half`` (half of the solar disc hidden: the eclipse), ``penumbra`` and ``umbra``,
        a list of (UTC s, leaving, radius m) triples: leaving = True where the satellite
        comes out.
    """
    sun_m, _ = sun_geocentric_m(t_s)
    penumbra, umbra = shadow_margins_rad(r_m, sun_m)
    half = sunlit_fraction(r_m, sun_m) - 0.5
    out: dict[str, list[tuple[float, bool, float]]] = {"half": [], "penumbra": [], "umbra": []}
    for name, values in (("half", half), ("penumbra", penumbra), ("umbra", umbra)):
        k = np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) < 0)
        for i in k:
            spline = CubicHermiteSpline(t_s[i:i + 2], r_m[i:i + 2], v_m_s[i:i + 2])

            def f(t: float, spline=spline, name=name) -> float:
                pos = spline(t)[None, :]
                sun, _ = sun_geocentric_m(np.array([t]))
                if name == "half":
                    return float(sunlit_fraction(pos, sun)[0] - 0.5)
                p, u = shadow_margins_rad(pos, sun)
                return float((p if name == "penumbra" else u)[0])

            root = float(brentq(f, t_s[i], t_s[i + 1], xtol=1e-4))
            out[name].append((root, bool(values[i] < 0), float(np.linalg.norm(spline(root)))))
    return out


class OrbitAccumulator:
    """Streams ephemeris blocks into orbit events (apsides, eclipses, eq. 8.1 per orbit).

    The first apogee seen gets ``first_orbit``; events before it belong to
    ``first_orbit - 1``. One sample of state is kept between blocks and events wait only
    until their last field is known (an eclipse entry for its umbra entry, an exit for its
    penumbra exit), so memory is constant. Samples not after the last one taken are refused
    (returned count), so the result does not depend on arrival order.
    """

    def __init__(self, first_orbit: int = 1):
        self.orbit = int(first_orbit) - 1
        self._last: tuple[float, np.ndarray, np.ndarray] | None = None
        self._orbit_start: float | None = None   # UTC s of the current orbit's apogee
        self.last_period_s: float | None = None   # length of the last orbit closed, s
        self._eclipse_in_orbit = 0.0              # s of eclipse so far in the current orbit
        self._shadow_since: float | None = None   # half-disc entry of the eclipse under way
        self._penumbra_entry = 0.0
        self._umbra_exit = 0.0
        self._held: list[OrbitEvent] = []         # events waiting for a later edge
        self._waiting: dict[int, str] = {}        # index in _held -> edge it waits for

    def add(self, block: EphemerisBlock) -> tuple[list[OrbitEvent], int]:
        """Events completed with this block (in time order), and how many of its samples
        were refused (not later than the last sample taken)."""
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
        self._last = (float(t[-1]), r[-1].copy(), v[-1].copy())
        if t.size < 2:
            return [], refused
        edges = eclipse_edges(t, r, v)
        # (time, edge, leaving, radius): an apsis is the edge "apogee"/"perigee"
        timeline = ([(te, kind, False, radius) for kind, te, radius in apsis_passages(t, r, v)]
                    + [(te, name, leaving, radius) for name, items in edges.items()
                       for te, leaving, radius in items])
        for te, what, leaving, radius in sorted(timeline, key=lambda e: e[0]):
            if what in (APOGEE, PERIGEE):
                self._apsis(what, te, radius)
            else:
                self._edge(what, leaving, te, radius - EARTH_EQUATORIAL_RADIUS_M)
        return self._release(), refused

    def flush(self) -> list[OrbitEvent]:
        """End of stream: every event held, with what is known of it."""
        self._waiting.clear()
        return self._release()

    def _event(self, kind: str, te: float, **fields) -> OrbitEvent:
        return OrbitEvent(stamp_utc_ns=stamp_ns(te), orbit=self.orbit, kind=kind, utc_s=te,
                          obt_ticks=0, altitude_m=fields.pop("altitude_m", 0.0), **fields)

    def _apsis(self, kind: str, te: float, radius_m: float) -> None:
        altitude = radius_m - EARTH_EQUATORIAL_RADIUS_M
        if kind == PERIGEE:
            self._held.append(self._event(PERIGEE, te, altitude_m=altitude))
            return
        fields: dict = {"altitude_m": altitude}
        if self._shadow_since is not None:   # an eclipse under way counts up to here
            self._eclipse_in_orbit += te - max(self._shadow_since, self._orbit_start or -np.inf)
        if self._orbit_start is not None:
            period = te - self._orbit_start
            self.last_period_s = period
            _, d_au = sun_geocentric_m(np.array([self._orbit_start + period / 2]))
            fields.update(period_s=period, eclipse_s=self._eclipse_in_orbit,
                          sun_distance_au=float(d_au[0]),
                          exposure_factor=float(exposure_factor(period, self._eclipse_in_orbit,
                                                                float(d_au[0]))))
        self.orbit += 1
        self._orbit_start = te
        self._eclipse_in_orbit = 0.0
        self._held.append(self._event(APOGEE, te, **fields))

    def _edge(self, name: str, leaving: bool, te: float, altitude_m: float) -> None:
        if name == "penumbra" and not leaving:
            self._penumbra_entry = te
        elif name == "umbra" and leaving:
            self._umbra_exit = te
        elif name == "half" and not leaving:
            self._shadow_since = te
            self._waiting[len(self._held)] = "umbra_entry"
            self._held.append(self._event(ECLIPSE_ENTRY, te, altitude_m=altitude_m,
                                          penumbra_utc_s=self._penumbra_entry))
            self._penumbra_entry = 0.0
        elif name == "half" and leaving:
            start = self._shadow_since
            duration = te - start if start is not None else 0.0
            if start is not None:
                self._eclipse_in_orbit += te - max(start, self._orbit_start or -np.inf)
            self._shadow_since = None
            self._waiting = {k: w for k, w in self._waiting.items() if w != "umbra_entry"}
            self._waiting[len(self._held)] = "penumbra_exit"
            self._held.append(self._event(ECLIPSE_EXIT, te, altitude_m=altitude_m,
                                          eclipse_duration_s=duration,
                                          umbra_utc_s=self._umbra_exit))
            self._umbra_exit = 0.0
        elif name == "umbra" and not leaving:
            for k, w in list(self._waiting.items()):
                if w == "umbra_entry":
                    self._held[k] = dataclasses.replace(self._held[k], umbra_utc_s=te)
                    del self._waiting[k]
        elif name == "penumbra" and leaving:
            for k, w in list(self._waiting.items()):
                if w == "penumbra_exit":
                    self._held[k] = dataclasses.replace(self._held[k], penumbra_utc_s=te)
                    del self._waiting[k]

    def _release(self) -> list[OrbitEvent]:
        """Events before the first one still waiting, in time order."""
        first_waiting = min(self._waiting) if self._waiting else len(self._held)
        out, self._held = self._held[:first_waiting], self._held[first_waiting:]
        self._waiting = {k - first_waiting: w for k, w in self._waiting.items()}
        return out


EPHEMERIS_TOPIC = "/hipparcos/orbit/ephemeris"
EVENTS_TOPIC = "/hipcal/orbit/events"


@dataclasses.dataclass(frozen=True)
class OrbitConfig:
    first_orbit: int = option(1, "Orbit number of the first apogee seen (events before it "
                              "get this number minus one)", min_value=1, max_value=2**32 - 1)
    diag_min_period_s: float = option(36000.0, "/diagnostics WARN when an orbit (apogee to "
                                      "apogee) is shorter than this, s", min_value=0.0)
    diag_max_period_s: float = option(40000.0, "/diagnostics WARN when an orbit (apogee to "
                                      "apogee) is longer than this, s (a missed apogee "
                                      "doubles it)", min_value=0.0)


class OrbitStage(Stage):
    """Orbit events from the ephemeris (see the module docstring)."""

    name = "orbit"
    inputs = (EPHEMERIS_TOPIC,)
    outputs = (EVENTS_TOPIC,)
    Config = OrbitConfig
    limits = (Limit("period_s", "orbital period", below="diag_min_period_s",
                    above="diag_max_period_s", unit="s"),)

    def __init__(self, config: OrbitConfig, report=None):
        super().__init__(config, report)
        self.events = OrbitAccumulator(first_orbit=config.first_orbit)

    def on_block(self, topic: str, block: EphemerisBlock) -> list[Emitted]:
        events, refused = self.events.add(block)
        if refused:
            self.reject("ephemeris_not_increasing", f"{refused} sample(s) not after the last "
                        "one taken (out of order or repeated)", refused)
        return [(EVENTS_TOPIC, e) for e in events]

    def on_end(self) -> list[Emitted]:
        return [(EVENTS_TOPIC, e) for e in self.events.flush()]

    def status(self) -> dict:
        out: dict = {"orbit": self.events.orbit}
        if self.events.last_period_s is not None:
            out["period_s"] = self.events.last_period_s
        return out
