"""Clock solutions fitted as the clock node fits them (least-squares splines with their
information band) to realistic TT - OBT offsets, and bags of them: for tests of everything
that reads ClockSolution (SCLK export, clock model)."""
from __future__ import annotations

import dataclasses

import erfa
import numpy as np
from scipy.interpolate import BSpline, make_lsq_spline
from scipy.special import erf

from hipcal_ros.bag import BagWriter, cdr
from hipcal_ros.blocks import ClockSolution
from hipcal_ros.mission.constants import FORMAT_TICKS, OBT_TICK_HZ
from hipcal_ros.topics import SOLUTION_QOS

DEGREE = 3
TOPIC = "/hipcal/clock/solution"
ORBIT_S = 38_400.0            # 10.67 h
SPIN_S = 7_680.0              # 2.13 h rotation
#: TT at the first tick: 1990-03-01 (TT s past J2000), OBT counter at 1e12 ticks (scenario).
TT0_S = -307_000_000.0
OBT0_TICKS = 1_000_000_000_000


def upper_band(normal: np.ndarray, k: int) -> np.ndarray:
    """LAPACK 'U' banded storage of a symmetric band matrix."""
    n = normal.shape[0]
    band = np.zeros((k + 1, n))
    for i in range(n):
        for j in range(i, min(n, i + k + 1)):
            band[k + i - j, j] = normal[i, j]
    return band


@dataclasses.dataclass
class ClockTruth:
    """A realistic offset TT - OBT (s) as a function of elapsed physical time: drift 1e-6
    (OBT fast), an orbit-period thermal modulation of the rate (3e-7), the spin-period one
    (1e-8), cooling in one eclipse per orbit (+1e-6 for ~1 h) and near-discrete shifts."""
    tt0_s: float = TT0_S
    steps: tuple[tuple[float, float], ...] = ()     # (elapsed s, size s)

    def offset(self, elapsed_s: np.ndarray) -> np.ndarray:
        t = np.asarray(elapsed_s, float)
        value = -1e-6 * t
        value += 3e-7 * ORBIT_S / (2 * np.pi) * np.sin(2 * np.pi * t / ORBIT_S)
        value += 1e-8 * SPIN_S / (2 * np.pi) * np.sin(2 * np.pi * t / SPIN_S + 0.3)
        # eclipse at 0.6 of each orbit: the rate of OBT drops by 1e-6 for ~1 h, so TT - OBT
        # grows by the integral of that bump
        width = 1800.0
        n = np.floor(t / ORBIT_S)
        centre = (n + 0.6) * ORBIT_S
        bump = 1e-6 * width * np.sqrt(np.pi) / 2
        value += bump * (2 * n + 1 + erf((t - centre) / width))
        for at, size in self.steps:
            value += np.where(t >= at, size, 0.0)
        return value


def fit(orbit: int, obt_ticks: np.ndarray, offset: np.ndarray, sigma_s: float,
        knot_spacing_s: float = 1800.0, breaks_obt_s=(), revision: int = 0,
        quality: int = 0, stamp_utc_ns: int = 0) -> ClockSolution:
    """A solution fitted by least squares as the clock node does: knots every
    ``knot_spacing_s``, full multiplicity at each break."""
    obt_s = obt_ticks / OBT_TICK_HZ
    lo, hi = obt_s[0], obt_s[-1]
    n_int = max(1, int(round((hi - lo) / knot_spacing_s)))
    interior = np.linspace(lo, hi, n_int + 1)[1:-1]
    breaks = np.asarray(breaks_obt_s, float)
    # no simple knot closer to a break than a quarter spacing (the fit stays well posed)
    if breaks.size:
        interior = interior[np.min(np.abs(interior[:, None] - breaks[None, :]), axis=1)
                            > knot_spacing_s / 4]
    knots = np.r_[[lo] * (DEGREE + 1), np.sort(np.r_[interior, np.repeat(breaks, DEGREE + 1)]),
                  [hi] * (DEGREE + 1)]
    spline = make_lsq_spline(obt_s, offset, knots, DEGREE)
    design = BSpline.design_matrix(obt_s, knots, DEGREE).toarray()
    normal = design.T @ design / sigma_s ** 2
    residual = offset - spline(obt_s)
    sizes = [float(spline(b) - spline(np.nextafter(b, -np.inf))) for b in breaks]
    return ClockSolution(
        stamp_utc_ns=stamp_utc_ns, orbit=orbit, obt_start_ticks=int(obt_ticks[0]),
        obt_end_ticks=int(obt_ticks[-1]), model="spline", degree=DEGREE,
        knots_obt_s=knots, coefficients=spline.c,
        coefficient_sigma_s=np.sqrt(np.diag(np.linalg.inv(normal))),
        information_band=upper_band(normal, DEGREE).ravel(), mean_rate=-1e-6, min_rate=-2e-6,
        max_rate=0.0, rms_residual_s=float(np.sqrt(np.mean(residual ** 2))),
        n_used=obt_s.size, n_rejected=0, revision=revision, break_obt_s=breaks,
        break_size_s=np.asarray(sizes, float), quality=quality)


def orbit_solutions(truth: ClockTruth, orbits, first_orbit: int = 1, obt0_ticks: int = OBT0_TICKS,
                    elapsed0_s: float = 0.0, sigma_s: float = 10e-6, seed: int = 0,
                    gap_after=None, knot_spacing_s: float = 1800.0):
    """One fitted solution per orbit on the format grid (tags with white noise), spans
    touching (an orbit ends at the tick where the next starts). ``orbits`` = number of
    orbits; ``gap_after`` = {orbit: seconds of missing data after it}."""
    rng = np.random.default_rng(seed)
    gap_after = gap_after or {}
    out = []
    start_s = 0.0
    for k in range(orbits):
        orbit = first_orbit + k
        start_ticks = obt0_ticks + int(round(start_s * OBT_TICK_HZ / FORMAT_TICKS)) * FORMAT_TICKS
        n = int(ORBIT_S * OBT_TICK_HZ // FORMAT_TICKS) + 1
        ticks = start_ticks + FORMAT_TICKS * np.arange(n, dtype=np.int64)
        elapsed = elapsed0_s + (ticks - obt0_ticks) / OBT_TICK_HZ   # OBT ~ physical time
        offset = truth.tt0_s + elapsed - ticks / OBT_TICK_HZ + truth.offset(elapsed)
        offset = offset + rng.normal(0.0, sigma_s, n)
        # a break at the first format at or after the step
        breaks = [ticks[np.searchsorted(elapsed, at)] / OBT_TICK_HZ for at, _ in truth.steps
                  if elapsed[0] < at <= elapsed[-1]]
        stamp = int((946_728_000 + truth.tt0_s + elapsed[-1]) * 1e9)
        out.append(fit(orbit, ticks, offset, sigma_s, knot_spacing_s, breaks_obt_s=breaks,
                       stamp_utc_ns=stamp))
        start_s += ORBIT_S + gap_after.get(orbit, 0.0)
    return out


def write_bag(path, solutions, topic: str = TOPIC, **writer_args):
    """A solutions bag (rosbag2 directory, or bare .mcap by suffix) holding ``solutions``
    as ClockSolution messages, log time = their stamp."""
    with BagWriter(path, **writer_args) as writer:
        writer.add_topic(topic, "hipcal_msgs/msg/ClockSolution", [SOLUTION_QOS])
        for s in solutions:
            fields = {f.name: getattr(s, f.name) for f in dataclasses.fields(s)
                      if f.name != "stamp_utc_ns"}
            writer.write(topic, cdr.encode("hipcal_msgs/msg/ClockSolution",
                                           stamp_ns=s.stamp_utc_ns, **fields),
                         int(s.stamp_utc_ns))
    return path


MONTHS = "JAN FEB MAR APR MAY JUN JUL AUG SEP OCT NOV DEC".split()


def write_lsk(path):
    """A SPICE leapseconds kernel from ERFA's leap second table, with NAIF's DELTET
    constants (TDT <-> ET)."""
    entries = [f"  {int(r['tai_utc'])}, @{r['year']}-{MONTHS[r['month'] - 1]}-1"
               for r in erfa.leap_seconds.get() if r["year"] >= 1972]
    path.write_text("KPL/LSK\n\\begindata\n"
                    "DELTET/DELTA_T_A = 32.184\nDELTET/K = 1.657D-3\nDELTET/EB = 1.671D-2\n"
                    "DELTET/M = ( 6.239996D0 1.99096871D-7 )\n"
                    "DELTET/DELTA_AT = (\n" + "\n".join(entries) + " )\n\\begintext\n")
    return path
