"""Impulsive hits of the satellite by external objects (seed 8.6: "two fairly major ones,
causing rotation rate changes of the order of 2 arcsec/s, and 10 to 15 smaller ones"): the
scenario's forced hits and a random draw at the seed's rate, each a step of the true rates at
a frame start, like a firing nobody recorded. Drawn from a stream of their own, so that every
other draw of a seed stays as it was; nothing of them reaches the raw bag."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mission.constants import ARCSEC_RAD, DAY_S
from .clock import event_utc_s


@dataclass
class Hit:
    """One hit as planned (``utc_s`` the instant drawn or forced; the dynamics apply it at the
    first frame start at or after it) and, once applied, where."""
    utc_s: float
    jump_rad_s: np.ndarray      # (3,) change of the body rates, satellite axes
    kind: str                   # forced | major | minor
    applied_utc_s: float = float("nan")
    frame_obt_ticks: int = -1


def isotropic_directions(n: int, rng) -> np.ndarray:
    """Unit vectors (n, 3) uniform on the sphere (a hit's direction: assumption, no preferred
    side of the satellite)."""
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def draw_hits(cfg: dict | None, t_start: float, t_end: float, rng) -> list[Hit]:
    """The hits in [t_start, t_end), time-sorted: forced ones, then Poisson draws of the major
    and minor kinds at ``<kind>_per_mission / mission_days`` a day with sizes uniform in the
    kind's ``jump_arcsec_s`` range, isotropic directions. The draw's order is fixed (counts,
    times, sizes, directions; major then minor) so a seed and span give the same hits."""
    if not cfg or not cfg.get("enabled", False):
        return []
    hits = []
    for f in cfg.get("forced") or []:
        t = event_utc_s(f, t_start)
        if t_start <= t < t_end:
            hits.append(Hit(t, np.asarray(f["jump_arcsec_s"], float) * ARCSEC_RAD, "forced"))
    span_days = (t_end - t_start) / DAY_S
    for kind in ("major", "minor"):
        rate_per_day = float(cfg[f"{kind}_per_mission"]) / float(cfg["mission_days"])
        n = int(rng.poisson(rate_per_day * span_days))
        times = rng.uniform(t_start, t_end, n)
        lo, hi = (float(x) for x in cfg[f"{kind}_jump_arcsec_s"])
        sizes = rng.uniform(lo, hi, n) * ARCSEC_RAD
        dirs = isotropic_directions(n, rng)
        hits += [Hit(float(t), s * d, kind) for t, s, d in zip(times, sizes, dirs)]
    return sorted(hits, key=lambda h: h.utc_s)


#: the child of ``SeedSequence(seed).spawn(8)`` the hits draw from: 0-3 ground, thrusters,
#: reconstruction, gyros; 4 the clock; 5 the world's imperfections (ephemeris, reference
#: delays, tags, heater); 6 no one else's, so the hits leave every other draw of a seed as it was
HITS_STREAM = 6


def scenario_hits(scenario: dict, streams, t_start: float, t_end: float) -> list[Hit]:
    """The run's hits from the seed's own stream (``streams``: the seed's 8 children), as both
    the sequential run (sim.run) and the attitude worker (sim.pipeline) draw them."""
    return draw_hits(scenario.get("impulsive_hits"), t_start, t_end,
                     np.random.default_rng(streams[HITS_STREAM]))
