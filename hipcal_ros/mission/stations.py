"""The ground-station table: codes, geodetic positions and validity periods.

Known to the ground (and so to the estimators): where each antenna is and when it served the
mission. The stations' *true* receiver-delay errors are not here: they are what the time
tagging calibrates, and live only in the simulator's scenario (seed 8.2, "Ground-Station
Delay Time Checks").
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import station_itrs_m
from .timescales import utc_s_from_iso


@dataclass(frozen=True)
class Station:
    """One receiving antenna.

    Attributes
    ----------
    code : str
        Station code as in ``TimeTagBlock.station`` (ODW, PER, KRU, GDS).
    name : str
        Station name.
    lat_deg, lon_deg : float
        WGS84 geodetic latitude and longitude, degrees (east positive).
    height_m : float
        Height above the WGS84 ellipsoid, m.
    valid_from_utc_s, valid_to_utc_s : float
        UTC POSIX s between which the station tracked Hipparcos.
    source : str
        Where the numbers come from.
    """
    code: str
    name: str
    lat_deg: float
    lon_deg: float
    height_m: float
    valid_from_utc_s: float
    valid_to_utc_s: float
    source: str

    @property
    def itrs_m(self) -> np.ndarray:
        """Earth-fixed (ITRS) position, m, shape (3,)."""
        return station_itrs_m(self.lat_deg, self.lon_deg, self.height_m)

    def valid(self, utc_s):
        """True where ``utc_s`` (UTC POSIX s, any shape) lies in the validity period."""
        utc_s = np.asarray(utc_s, dtype=float)
        return (utc_s >= self.valid_from_utc_s) & (utc_s < self.valid_to_utc_s)


_LAUNCH = utc_s_from_iso("1989-08-08")
_END = utc_s_from_iso("1993-08-15")   # end of the mission (operations ended 15 August 1993)

#: The mission's stations (DESIGN.md "Mission model"; heights: assumption, a few hundred m at
#: most, i.e. < 1 us of light time). Goldstone joined mid-March 1990 (DESIGN.md).
STATIONS: dict[str, Station] = {s.code: s for s in (
    Station("ODW", "Odenwald", 49.712, 8.972, 400.0, _LAUNCH, _END,
            "design; height: assumption"),
    Station("PER", "Perth", -31.806, 115.888, 20.0, _LAUNCH, _END,
            "design; height: assumption"),
    Station("KRU", "Kourou", 5.251, -52.805, 15.0, _LAUNCH, _END,
            "design; height: assumption"),
    Station("GDS", "Goldstone", 35.342, -116.874, 944.0, utc_s_from_iso("1990-03-15"), _END,
            "design (DSS-16, A)"),
)}


def station(code: str) -> Station:
    """The table entry of ``code``; KeyError names the known codes."""
    try:
        return STATIONS[code]
    except KeyError:
        raise KeyError(f"unknown station '{code}' (known: {', '.join(sorted(STATIONS))})") from None


def stations_valid_at(utc_s: float) -> list[str]:
    """Codes of the stations serving the mission at ``utc_s`` (UTC POSIX s), sorted."""
    return sorted(c for c, s in STATIONS.items() if bool(s.valid(utc_s)))
