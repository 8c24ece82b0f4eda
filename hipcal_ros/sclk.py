"""Export of clock solutions as a NAIF SPICE SCLK kernel of type 1 (ROS-free core of
``hipcal export-sclk``).

An SCLK type 1 kernel maps encoded spacecraft clock ticks e to a parallel time system by a
table of records (e_i, par_i, rate_i): for e_i <= e < e_(i+1), par = par_i + rate_i / MSF *
(e - e_i), MSF being the ticks per count of the most significant field (NAIF, SCLK Required
Reading, "Type 1 SCLK"; beyond the last record the last one applies). Here:

- parallel time is TDT (SCLK01_TIME_SYSTEM = 2), s past J2000, because a ClockSolution
  models TT - OBT (CONTRACT.md): OBT -> TT is the solution's value, TT -> ET is SPICE's;
- the clock has two fields, seconds and ticks (moduli 2^32 and 230400, delimiter ':'), so
  MSF = 230400 and one encoded tick is one OBT tick; a reading is ``p/SSSSSSSSSS:TTTTTT``;
- every record sits on a whole tick and holds the model's exact value there; records are
  placed adaptively (chords between records, refined until the chord's deviation from the
  model is below the stated maximum at every checked tick);
- a discontinuity (a break of the solution, a hand-over between orbits' solutions, a
  counter reset) is two records one tick apart: the last tick before it and the first tick
  after it, each with its own model value. SPICE (N0067, tested) demands positive rates but
  neither increasing SCLK nor increasing parallel times, so a jump of either sign maps
  OBT -> ET exactly. A negative jump makes TT run backwards: a TT within |jump| after the
  value just after the jump is reached from two readings, one up to |jump| before the jump
  and one up to |jump| after it, and ET -> SCLK (sce2c) answers with either there; the
  kernel comments list every such jump;
- an OBT counter reset (an orbit whose first tick lies below the previous orbit's first
  tick) starts a new partition.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Callable, Iterable, Sequence

import numpy as np

from .blocks import ClockSolution
from .clock_model import ClockModel, ClockModelError, offset_s, spline_of
from .mission.constants import OBT_TICK_HZ

#: Ticks per count of the most significant field (seconds): the rates are TDT s per OBT s.
TICKS_PER_SECOND = int(OBT_TICK_HZ)
#: Modulus of the seconds field: 2^32 s (136 years) keeps every encoded tick exact in a
#: double (2^32 * 230400 < 2^53).
SECONDS_MODULUS = 2 ** 32
MAX_TICKS = SECONDS_MODULUS * TICKS_PER_SECOND
#: SPICE's kernel pool holds at most 400 000 numeric values (CSPICE N0067, MAXVAL; a kernel
#: of 140 000 records fails to load); keep room for a leapseconds kernel and a few others.
POOL_VALUE_LIMIT = 390_000
#: Smallest maximum accepted: a double of TT ~ 3e8 s has a unit in the last place (ulp) of
#: 6e-8 s, and the budget below takes six of them.
MIN_MAX_ERROR_S = 0.5e-6
#: The chords' smooth deviation may use 90 % of the stated maximum and at most all but six
#: ulp of |TT|: rounding at single ticks (the model's value and the kernel's arithmetic, up
#: to two ulp beyond the smooth curve, measured) and SPICE's TDT -> ET (one more) must fit.
CHORD_SHARE = 0.9
CHORD_RESERVE_ULP = 6
#: What the achieved maximum at the checked ticks may grow by at other ticks and through
#: SPICE's TDT -> ET: three ulp of |TT| (stated with it).
ROUNDING_ULP = 3
#: Check points per chord while refining, and for the final verification (a chord's
#: deviation from a cubic piece is a cubic vanishing at both ends: 97 points find its
#: maximum within 0.1 %).
REFINE_POINTS = 15
VERIFY_POINTS = 97


class SclkError(ValueError):
    """Clock solutions that cannot be exported (none with a model, a kernel too large)."""


@dataclasses.dataclass(frozen=True)
class Jump:
    """One discontinuity of the exported mapping: TT after - TT before at ``tick`` (the
    first tick after it); ``kind`` is break | orbit | reset."""
    partition: int
    tick: int
    size_s: float
    kind: str
    orbit: int


@dataclasses.dataclass(frozen=True)
class Gap:
    """Ticks without a model between two orbits' spans (``first``..``last`` inclusive)."""
    partition: int
    first: int
    last: int
    orbit_before: int
    orbit_after: int
    interpolated: bool     # True: a chord to the next record; False: the earlier slope


@dataclasses.dataclass(frozen=True)
class OrbitSummary:
    orbit: int
    revision: int
    partition: int
    first_tick: int
    last_tick: int
    records: int
    max_error_s: float
    quality: int


@dataclasses.dataclass(frozen=True)
class SclkTable:
    """The coefficient records and partitions of a kernel, with what was measured."""
    encoded_ticks: np.ndarray        # float64, whole ticks since the first partition's start
    parallel_tdt_s: np.ndarray       # TDT s past J2000 at each record
    rate: np.ndarray                 # TDT s per OBT s (per most significant count)
    partition_start: np.ndarray      # int64 counter readings, ticks
    partition_end: np.ndarray
    max_error_s: float               # stated maximum
    achieved_error_s: float          # max |kernel - model| over every checked tick
    rounding_s: float                # what rounding elsewhere may add: ROUNDING_ULP of |TT|
    checked_ticks: int
    orbits: tuple[OrbitSummary, ...]
    jumps: tuple[Jump, ...]
    gaps: tuple[Gap, ...]


def kernel_tdt_s(table: SclkTable, encoded) -> np.ndarray:
    """TDT of encoded ticks by the kernel's records, in SPICE's arithmetic (SCLK Required
    Reading: par_i + (rate_i / MSF) * (e - e_i), record i the last with e_i <= e)."""
    e = np.asarray(encoded, float)
    i = np.clip(np.searchsorted(table.encoded_ticks, e, side="right") - 1, 0, None)
    step = (table.rate[i] / TICKS_PER_SECOND) * (e - table.encoded_ticks[i])
    return table.parallel_tdt_s[i] + step


# -- the model ---------------------------------------------------------------------------

def _tt_s(solution: ClockSolution, ticks: np.ndarray) -> np.ndarray:
    """TT of whole ticks by one solution, as ClockModel.tt_s evaluates it."""
    obt_s = np.asarray(ticks, np.uint64) / OBT_TICK_HZ
    return obt_s + offset_s(solution, obt_s)[0]


def _value_only(solution: ClockSolution) -> ClockSolution:
    """The solution without its information band: offset_s then skips the formal error,
    which the kernel does not carry (90 % of the sampling time otherwise)."""
    return dataclasses.replace(solution, information_band=np.zeros(0), covariance_s2=np.zeros(0))


def _ulp_of_tt(solutions: Sequence[ClockSolution]) -> float:
    """Unit in the last place of the largest |TT| the solutions reach (at their ends)."""
    ends = [_tt_s(_value_only(s), np.array([s.obt_start_ticks, s.obt_end_ticks], np.int64))
            for s in solutions]
    return float(np.spacing(np.max(np.abs(np.concatenate(ends)))))


def _mean_slope(solution: ClockSolution) -> float:
    """dTT/dOBT over the whole span (for a piece of one tick, which has no chord)."""
    ends = np.array([solution.obt_start_ticks, solution.obt_end_ticks], np.int64)
    if ends[1] <= ends[0]:
        return 1.0
    tt = _tt_s(solution, ends)
    return float((tt[1] - tt[0]) / (ends[1] - ends[0]) * TICKS_PER_SECOND)


def first_tick_at_or_after(obt_s: float) -> int:
    """The first whole tick whose obt_s = tick / 230400 is >= obt_s (where a right-continuous
    break takes effect)."""
    tick = math.ceil(obt_s * OBT_TICK_HZ)
    if tick / OBT_TICK_HZ < obt_s:
        tick += 1
    while (tick - 1) / OBT_TICK_HZ >= obt_s:
        tick -= 1
    return tick


def discontinuities(solution: ClockSolution) -> list[float]:
    """OBT s of the solution's value discontinuities: interior knots of full multiplicity
    (degree + 1) and the reported ``break_obt_s``."""
    knots = np.asarray(solution.knots_obt_s, float)
    values, counts = np.unique(knots, return_counts=True)
    interior = values[1:-1][counts[1:-1] >= int(solution.degree) + 1]
    return sorted({float(v) for v in interior} | {float(b) for b in solution.break_obt_s})


# -- adaptive chords ---------------------------------------------------------------------

def _chord_deviation(solution, ticks: np.ndarray, values: np.ndarray, points: int):
    """Max |model - kernel| over ``points`` ticks inside each chord (ticks[i], ticks[i+1]),
    in the kernel's arithmetic (a record itself holds the model's value). Returns (per
    chord, ticks checked)."""
    left, right = ticks[:-1], ticks[1:]
    span = right - left
    # the kernel stores the chord as a rate per second, so evaluate as SPICE will
    rate = (values[1:] - values[:-1]) / span * TICKS_PER_SECOND
    frac = np.arange(1, points + 1) / (points + 1)
    inner = left[:, None] + np.rint(span[:, None] * frac[None, :]).astype(np.int64)
    inner = np.clip(inner, left[:, None], right[:, None])
    model = _tt_s(solution, inner.ravel()).reshape(inner.shape)
    kernel = values[:-1, None] + (rate[:, None] / TICKS_PER_SECOND) * (inner - left[:, None])
    deviation = np.max(np.abs(model - kernel), axis=1)
    return deviation, int(inner.size)


def sample_piece(solution: ClockSolution, first: int, last: int, target_s: float,
                 points: int = REFINE_POINTS) -> tuple[np.ndarray, np.ndarray, float, int]:
    """Record ticks for the continuous piece [first, last] of a solution: chords refined
    until each deviates from the model by at most ``target_s`` at ``points`` ticks inside it,
    then verified at VERIFY_POINTS. The first records sit at the spline's knots, so each
    chord spans one polynomial piece and its deviation is a cubic vanishing at both ends,
    whose maximum the check points find. Returns (ticks, TT at them, max deviation, ticks
    checked by the final verification)."""
    solution = _value_only(solution)
    if last <= first:
        ticks = np.array([first], np.int64)
        return ticks, _tt_s(solution, ticks), 0.0, 1
    lo, hi = first / OBT_TICK_HZ, last / OBT_TICK_HZ
    knots = np.unique(np.asarray(solution.knots_obt_s, float))
    inside = knots[(knots > lo) & (knots < hi)]
    ticks = np.unique(np.r_[first, np.ceil(inside * OBT_TICK_HZ).astype(np.int64), last])
    ticks = ticks[(ticks >= first) & (ticks <= last)]
    for n_points in (points, VERIFY_POINTS):
        for _ in range(60):
            values = _tt_s(solution, ticks)
            deviation, checked = _chord_deviation(solution, ticks, values, n_points)
            bad = (deviation > target_s) & (np.diff(ticks) > 1)
            if not bad.any():
                break
            # the chord error of a smooth piece goes as h^2: split into enough equal parts
            parts = np.ceil(np.sqrt(deviation[bad] / target_s) * 1.05).astype(np.int64)
            parts = np.maximum(parts, 2)
            left = ticks[:-1][bad]
            span = np.diff(ticks)[bad]
            owner = np.repeat(np.arange(parts.size), parts - 1)
            k = np.arange(parts.sum() - parts.size) - np.repeat(np.cumsum(parts - 1) - (parts - 1),
                                                                  parts - 1) + 1
            new = left[owner] + (span[owner] * k) // parts[owner]
            ticks = np.unique(np.r_[ticks, new])
        else:   # pragma: no cover - 60 rounds of h^2 splitting always converge
            raise SclkError(f"orbit {solution.orbit}: chords did not converge")
    return ticks, values, float(deviation.max(initial=0.0)), checked


# -- partitions and pieces ---------------------------------------------------------------

def partitions(solutions: Iterable[ClockSolution]) -> list[list[ClockSolution]]:
    """Solutions in orbit order, split where the counter was reset: an orbit whose first
    tick is not above the previous orbit's first tick, or lies inside the previous span
    when either is flagged QUALITY_COUNTER_RESET (otherwise overlapping spans are one
    counter's, as in ClockModel: the later-starting solution takes over)."""
    out: list[list[ClockSolution]] = []
    reset_flag = ClockSolution.QUALITY_COUNTER_RESET
    for s in sorted(solutions, key=lambda s: s.orbit):
        if out:
            before = out[-1][-1]
            flagged = (s.quality | before.quality) & reset_flag
            reset = (s.obt_start_ticks <= before.obt_start_ticks
                     or (flagged and s.obt_start_ticks < before.obt_end_ticks))
        if not out or reset:
            out.append([])
        out[-1].append(s)
    return out


def _ranges(part: Sequence[ClockSolution]) -> list[tuple[ClockSolution, int, int]]:
    """(solution, first tick, last tick) it models, as ClockModel picks them: where spans
    touch or overlap the later-starting solution holds the ticks from its start."""
    out = []
    for i, s in enumerate(part):
        last = int(s.obt_end_ticks)
        if i + 1 < len(part):
            last = min(last, int(part[i + 1].obt_start_ticks) - 1)
        if last >= int(s.obt_start_ticks):
            out.append((s, int(s.obt_start_ticks), last))
    return out


def _pieces(chosen: Sequence[ClockSolution]):
    """(partition, solution, first, last, cause) of every continuous piece in kernel order;
    cause says what separates it from the piece before: break (within a solution), orbit
    (the next solution, adjacent), gap (the next solution after unmodelled ticks), reset (a
    new partition) or '' for the first."""
    out = []
    bounds = []
    for p, part in enumerate(partitions(chosen), start=1):
        ranges = _ranges(part)
        start, end = ranges[0][1], ranges[-1][2] + 1
        if end > MAX_TICKS:
            raise SclkError(f"orbit {ranges[-1][0].orbit}: OBT tick {end} lies beyond the "
                            "kernel's seconds field (2^32 s)")
        bounds.append((start, end))
        previous_last = None
        for solution, first, last in ranges:
            cuts = sorted({c for c in map(first_tick_at_or_after, discontinuities(solution))
                           if first < c <= last})
            edges = [first] + cuts + [last + 1]
            for k, (a, z) in enumerate(zip(edges[:-1], edges[1:])):
                if k > 0:
                    cause = "break"
                elif previous_last is None:
                    cause = "reset" if p > 1 else ""
                else:
                    cause = "orbit" if previous_last + 1 == a else "gap"
                out.append((p, solution, a, z - 1, cause))
            previous_last = last
    return out, bounds


def build_table(solutions: Iterable[ClockSolution], max_error_s: float = 1e-6,
                on_solution: Callable[[ClockSolution], None] | None = None,
                pool_limit: int = POOL_VALUE_LIMIT) -> SclkTable:
    """The kernel's records for a set of clock solutions (every revision may be given: the
    latest of each orbit counts, as in ClockModel). ``on_solution`` is called once per
    solution sampled (progress)."""
    if not (math.isfinite(max_error_s) and max_error_s >= MIN_MAX_ERROR_S):
        raise SclkError(f"the maximum error must be at least {MIN_MAX_ERROR_S * 1e6:g} us "
                        f"(a double of TT ~ 3e8 s rounds by 0.03 us, SPICE's TDT -> ET "
                        f"again), not {max_error_s * 1e6:g} us")
    chosen = ClockModel(solutions).solutions
    if not chosen:
        raise SclkError("no clock solution carries a model")
    pieces, bounds = _pieces(chosen)
    offsets = np.r_[0, np.cumsum([end - start for start, end in bounds])]
    ulp = _ulp_of_tt(chosen)
    target = min(CHORD_SHARE * max_error_s, max_error_s - CHORD_RESERVE_ULP * ulp)
    encoded_all, values_all, rates_all = [], [], []
    per_orbit: dict[int, list] = {}
    jumps: list[Jump] = []
    gaps: list[Gap] = []
    checked = 0
    seen: set[int] = set()
    previous = None
    for p, solution, first, last, cause in pieces:
        if on_solution is not None and solution.orbit not in seen:
            on_solution(solution)
        seen.add(solution.orbit)
        ticks, values, deviation, n = sample_piece(solution, first, last, target)
        checked += n
        encoded = (offsets[p - 1] + ticks - bounds[p - 1][0]).astype(float)
        rates = np.empty(ticks.size)
        rates[:-1] = np.diff(values) / np.diff(encoded) * TICKS_PER_SECOND
        # until the next record: the last chord's slope (the spline's derivative is not
        # defined at a break's knots)
        rates[-1] = rates[-2] if ticks.size > 1 else _mean_slope(solution)
        if previous is not None:
            # the last record before a discontinuity or gap: the chord to the next record
            # where TT runs forward (continuous and invertible), else its own slope
            last_rates, last_encoded, last_value, last_solution, last_tick = previous
            chord = (values[0] - last_value) / (encoded[0] - last_encoded) * TICKS_PER_SECOND
            slope = last_rates[-1]
            if chord > 0:
                last_rates[-1] = chord
            size = float(values[0] - last_value
                         - slope * (encoded[0] - last_encoded) / TICKS_PER_SECOND)
            if cause == "gap":
                gaps.append(Gap(p, last_tick + 1, first - 1, last_solution.orbit,
                                solution.orbit, bool(chord > 0)))
            elif cause in ("break", "reset") or abs(size) > max_error_s:
                jumps.append(Jump(p, first, size, cause, solution.orbit))
        encoded_all.append(encoded)
        values_all.append(values)
        rates_all.append(rates)
        previous = (rates, float(encoded[-1]), float(values[-1]), solution, last)
        entry = per_orbit.setdefault(solution.orbit, [solution, p, first, last, 0, 0.0])
        entry[3] = last
        entry[4] += ticks.size
        entry[5] = max(entry[5], deviation)
    orbits = tuple(OrbitSummary(s.orbit, s.revision, p, first, last, n, dev, s.quality)
                   for s, p, first, last, n, dev in per_orbit.values())
    table = SclkTable(np.concatenate(encoded_all), np.concatenate(values_all),
                      np.concatenate(rates_all),
                      np.array([b[0] for b in bounds], np.int64),
                      np.array([b[1] for b in bounds], np.int64), max_error_s,
                      max(o.max_error_s for o in orbits), ROUNDING_ULP * ulp, checked,
                      orbits, tuple(jumps), tuple(gaps))
    n_values = 3 * table.encoded_ticks.size + 2 * len(bounds) + 8
    if n_values > pool_limit:
        raise SclkError(f"the kernel would hold {table.encoded_ticks.size} records "
                        f"({n_values} values) but SPICE's kernel pool takes at most "
                        f"{pool_limit}: raise --max-error-us or export fewer orbits (--orbits)")
    return table


def check_table(table: SclkTable, solutions: Iterable[ClockSolution],
                points: int = 7) -> tuple[float, int]:
    """Independent check of an assembled table: max |kernel - ClockModel| at the records and
    ``points`` ticks inside each chord that lies in a modelled span (ClockModel per
    partition, so a reset's recurring ticks are told apart). Returns (max, ticks checked)."""
    chosen = ClockModel(solutions).solutions
    worst, count = 0.0, 0
    lengths = table.partition_end - table.partition_start
    offsets = np.r_[0, np.cumsum(lengths)]
    for p, part in enumerate(partitions(chosen)):
        model = ClockModel(part)
        lo, hi = offsets[p], offsets[p + 1]
        mask = (table.encoded_ticks >= lo) & (table.encoded_ticks < hi)
        left = table.encoded_ticks[mask]
        right = np.r_[left[1:], hi]
        frac = np.arange(points + 1) / (points + 1)
        encoded = np.unique(np.floor(left[:, None] + (right - left)[:, None] * frac).ravel())
        ticks = (encoded - lo + table.partition_start[p]).astype(np.uint64)
        tt, _ = model.tt_s(ticks)
        ok = np.isfinite(tt)       # gaps carry no model
        if ok.any():
            worst = max(worst, float(np.max(np.abs(kernel_tdt_s(table, encoded[ok]) - tt[ok]))))
        count += int(ok.sum())
    return worst, count


# -- the kernel text ---------------------------------------------------------------------

def _us(seconds: float) -> str:
    return f"{seconds * 1e6:.3f} us"


def kernel_id(stamp_utc_s: float) -> str:
    """SCLK_KERNEL_ID: '@' and a UTC date; here the end of the latest solution's data, so
    the id depends on the data alone and differs between kernels of different data."""
    import datetime as dt
    when = dt.datetime.fromtimestamp(int(stamp_utc_s), dt.timezone.utc)
    return "@" + when.strftime("%Y-%m-%d/%H:%M:%S")


def kernel_text(table: SclkTable, clock_id: int, spacecraft_id: int, source: str = "",
                rejected: Sequence[str] = (), id_text: str = "@1989-08-08") -> str:
    """The SCLK kernel (KPL/SCLK text: comments, then the \\begindata section). Its text
    depends on the table and the arguments only (no wall time), so one bag gives one kernel.
    SPICE names the variables after -ID (NAIF clock IDs are negative)."""
    if clock_id >= 0:
        raise SclkError(f"an SCLK ID is a negative NAIF code, not {clock_id}")
    n = -clock_id
    orbits = [o.orbit for o in table.orbits]
    width = max(len(str(o)) for o in orbits)
    lines = [
        "KPL/SCLK", "",
        "Hipparcos on-board time (OBT) as a SPICE SCLK kernel, type 1",
        "=" * 72, "",
        "Written by hipcal export-sclk from the ClockSolution messages of",
        f"  {source or '(unnamed bag)'}",
        f"orbits {orbits[0]}..{orbits[-1]} ({len(orbits)} solutions, latest revision of each);",
        f"spacecraft ID {spacecraft_id} (no NAIF code is known for Hipparcos: a placeholder",
        f"unless chosen with --spacecraft-id), SCLK ID {clock_id} (variables _{n}).", "",
        "Clock format",
        "  Two fields, seconds and ticks: moduli 4294967296 and 230400, offsets 0,",
        "  output delimiter ':' (code 2). One tick is one count of the OBT counter",
        "  (230400 Hz nominal, CONTRACT.md); a reading is p/SSSSSSSSSS:TTTTTT with",
        "  SSSSSSSSSS = obt_ticks // 230400 and TTTTTT = obt_ticks % 230400.",
        "  Encoded SCLK counts ticks from the first partition's start; the rates are",
        "  TDT seconds per OBT second (per count of the most significant field).", "",
        "Parallel time",
        "  TDT (SCLK01_TIME_SYSTEM = 2), s past J2000: the clock solutions model",
        "  TT - OBT at emission, so a leap second is no discontinuity here. A",
        "  leapseconds kernel is needed for SPICE's TDT <-> ET.", "",
        "Accuracy",
        f"  Stated maximum deviation from the clock model: {_us(table.max_error_s)}.",
        f"  Achieved maximum over {table.checked_ticks} checked ticks: "
        f"{_us(table.achieved_error_s)}",
        "  in the kernel's own arithmetic. Rounding at ticks not checked and in",
        f"  SPICE's TDT -> ET adds up to {_us(table.rounding_s)} (three units in the last",
        "  place of |TT|); the sum stays within the stated maximum.",
        "  Records sit on whole ticks with the model's value there; between records",
        "  the chords were refined until they deviated less than 90 % of the maximum",
        "  less six units in the last place at 97 ticks in each (a chord lies in one",
        "  cubic piece of the spline, so its deviation is a cubic whose maximum these",
        "  ticks find), and the assembled table was checked again. The model's own",
        "  accuracy is the solutions' formal error, not repeated here. The claim",
        "  holds at whole ticks inside the orbits' spans, not in gaps.", "",
        "Discontinuities",
        "  A break (a knot of full multiplicity in a solution), a hand-over between",
        "  orbits whose models differ by more than the maximum, and a counter reset",
        "  are two records one tick apart, each with its model value: OBT -> ET is",
        "  exact on both sides for a jump of either sign (SPICE requires positive",
        "  rates only). Where TT runs forward across a jump the record before it",
        "  carries the chord to the next record, so ET -> SCLK stays invertible.",
        "  A NEGATIVE jump makes TT run backwards: each TT within |jump| after the",
        "  value just after it is reached twice, from a reading up to |jump| before",
        "  the jump and from one up to |jump| after it; there ET -> SCLK (sce2c,",
        "  sce2s) returns one of the two. OBT -> ET (sct2e, scs2e) is unaffected.", "",
    ]
    if table.jumps:
        lines.append("  partition  first tick after         jump          kind    orbit")
        for j in table.jumps:
            sec, tick = divmod(j.tick, TICKS_PER_SECOND)
            sign = "  NEGATIVE" if j.size_s < 0 and j.kind != "reset" else ""
            lines.append(f"  {j.partition:9d}  {sec:10d}:{tick:06d}  {j.size_s * 1e3:+12.6f} ms  "
                         f"{j.kind:6s}  {j.orbit:{width}d}{sign}")
    else:
        lines.append("  (none)")
    lines += ["", "Gaps",
              "  Ticks between two orbits' spans carry no model. The kernel spans them",
              "  with the chord from the last modelled tick before to the first after",
              "  (linear interpolation) where TT runs forward, else with the earlier",
              "  orbit's slope up to the jump at the next span. Before the first record",
              "  and after the last, SPICE extrapolates the nearest record linearly.",
              "  No accuracy is claimed in a gap.", ""]
    if table.gaps:
        lines.append("  partition  first tick          last tick           s          "
                     "orbits")
        for g in table.gaps:
            a, b = divmod(g.first, TICKS_PER_SECOND), divmod(g.last, TICKS_PER_SECOND)
            how = "chord" if g.interpolated else "slope"
            lines.append(f"  {g.partition:9d}  {a[0]:10d}:{a[1]:06d}  {b[0]:10d}:{b[1]:06d}  "
                         f"{(g.last + 1 - g.first) / OBT_TICK_HZ:10.1f}  "
                         f"{g.orbit_before}-{g.orbit_after} {how}")
    else:
        lines.append("  (none)")
    lines += ["", "Partitions",
              "  A new partition starts where the OBT counter was reset: an orbit's first",
              "  tick not above the previous orbit's, or inside the previous span when",
              "  either is flagged QUALITY_COUNTER_RESET. Each ends one tick after its last",
              "  modelled tick (SPICE counts that reading and the next partition's start",
              "  as one encoded tick).", ""]
    for p, (a, b) in enumerate(zip(table.partition_start, table.partition_end), start=1):
        lines.append(f"  {p}: ticks {int(a)} .. {int(b)}")
    lines += ["", "Orbits (quality: ClockSolution QUALITY_* bits, 0 nominal)", "",
              f"  {'orbit':>{max(width, 5)}}  rev  part  first tick      last tick       "
              "records  max dev us  quality"]
    for o in table.orbits:
        lines.append(f"  {o.orbit:>{max(width, 5)}}  {o.revision:3d}  {o.partition:4d}  "
                     f"{o.first_tick:14d}  {o.last_tick:14d}  {o.records:7d}  "
                     f"{o.max_error_s * 1e6:10.4f}  {o.quality}")
    if rejected:
        lines += ["", "Rejected input (not in this kernel)"] + [f"  {r}" for r in rejected]
    lines += ["", "\\begindata", "",
              f"SCLK_KERNEL_ID = ( {id_text} )",
              "",
              f"SCLK_DATA_TYPE_{n} = ( 1 )",
              f"SCLK01_TIME_SYSTEM_{n} = ( 2 )",
              f"SCLK01_N_FIELDS_{n} = ( 2 )",
              f"SCLK01_MODULI_{n} = ( {SECONDS_MODULUS} {TICKS_PER_SECOND} )",
              f"SCLK01_OFFSETS_{n} = ( 0 0 )",
              f"SCLK01_OUTPUT_DELIM_{n} = ( 2 )", ""]
    lines.append(f"SCLK_PARTITION_START_{n} = (")
    lines += [f"  {int(a)}" for a in table.partition_start]
    lines[-1] += " )"
    lines.append(f"SCLK_PARTITION_END_{n} = (")
    lines += [f"  {int(b)}" for b in table.partition_end]
    lines[-1] += " )"
    lines += ["", f"SCLK01_COEFFICIENTS_{n} = ("]
    body = [f"  {int(e):16d}  {v:.16E}  {r:.16E}"
            for e, v, r in zip(table.encoded_ticks, table.parallel_tdt_s, table.rate)]
    body[-1] += " )"
    lines += body
    lines += ["", "\\begintext", ""]
    return "\n".join(lines)


# -- from a bag --------------------------------------------------------------------------

CLOCK_TYPE = "hipcal_msgs/msg/ClockSolution"


@dataclasses.dataclass
class ReadResult:
    solutions: list[ClockSolution]
    rejected: list[str]            # one line per message refused, with the reason
    warnings: list[str]            # the reader's notes (damaged chunks)
    damaged: bool
    damage: str | None = None      # the reader's summary of what was skipped


def read_clock_solutions(bag, on_warning: Callable[[str], None] | None = None,
                         progress: bool = False) -> ReadResult:
    """Every ClockSolution of a bag (directory or bare .mcap; any topic of that type) as
    blocks. A message that is not a valid solution is refused and listed, never guessed.
    Raises BagReadError for a path that is not a readable bag, SclkError when it holds no
    ClockSolution."""
    from .bag import BagReader
    from .convert import BlockError, to_block
    reader = BagReader(bag, on_warning=on_warning)
    topics = sorted(t for t, info in reader.topics.items() if info.type == CLOCK_TYPE)
    if not topics:
        raise SclkError(f"no {CLOCK_TYPE} message in {reader.path}")
    total = sum(reader.topics[t].message_count for t in topics)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=total, desc="read", unit="msg", disable=None)
    solutions: list[ClockSolution] = []
    rejected: list[str] = []
    try:
        for raw, msg in reader.decoded(topics):
            try:
                block = to_block(msg)
                if not block.quality & ClockSolution.QUALITY_NO_DATA:
                    spline_of(block)       # refuse inconsistent knots here, by orbit
            except (BlockError, ClockModelError) as exc:
                rejected.append(f"{raw.topic} at log time {raw.log_time_ns} ns: {exc}")
            else:
                solutions.append(block)
            if bar is not None:
                bar.update()
    finally:
        if bar is not None:
            bar.close()
    if not solutions:
        raise SclkError(f"no valid ClockSolution in {reader.path} ({len(rejected)} refused"
                        + (f": {rejected[0]}" if rejected else "") + ")")
    return ReadResult(solutions, rejected, list(reader.warnings), reader.damaged,
                      reader.damage_summary())


def export_sclk(bag, out, max_error_s: float = 1e-6, clock_id: int = -999,
                spacecraft_id: int = -999, on_warning: Callable[[str], None] | None = None,
                progress: bool = False,
                orbits: tuple[int, int] | None = None) -> tuple[SclkTable, ReadResult]:
    """Read every ClockSolution of ``bag``, build the kernel (of the orbits FIRST..LAST
    only, when given) and write it to ``out`` (atomically: a failed export leaves no partial
    file). Raises SclkError / BagReadError / OSError with a one-line message."""
    import os
    import pathlib
    if str(out).endswith(os.sep) or pathlib.Path(out).is_dir():
        # the kernel is one file: a directory is refused (naming a file in it is one word
        # more), never written beside it as DIR.partial in the working directory
        raise SclkError(f"--out {out} is a directory; name the kernel file to write, e.g. "
                        f"{pathlib.Path(out) / 'hipparcos.tsc'}")
    out = pathlib.Path(out)
    if not out.parent.is_dir():
        raise SclkError(f"--out {out}: no directory {out.parent}")
    read = read_clock_solutions(bag, on_warning=on_warning, progress=progress)
    if orbits is not None:
        kept = [s for s in read.solutions if orbits[0] <= s.orbit <= orbits[1]]
        if not kept:
            raise SclkError(f"no ClockSolution of orbits {orbits[0]}..{orbits[1]} in {bag}")
        read = dataclasses.replace(read, solutions=kept)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len({s.orbit for s in read.solutions}), desc="sample", unit="orbit",
                   disable=None)
    try:
        table = build_table(read.solutions, max_error_s,
                            on_solution=None if bar is None else (lambda s: bar.update()))
    finally:
        if bar is not None:
            bar.close()
    # the sampling's own check, repeated independently on the assembled records
    worst, count = check_table(table, read.solutions)
    if worst > table.achieved_error_s:
        table = dataclasses.replace(table, achieved_error_s=worst)
    table = dataclasses.replace(table, checked_ticks=table.checked_ticks + count)
    if table.achieved_error_s + table.rounding_s > max_error_s:   # pragma: no cover
        raise SclkError(f"achieved {table.achieved_error_s * 1e6:.3f} us exceeds the maximum")
    stamp = max(s.stamp_utc_ns for s in read.solutions) / 1e9
    text = kernel_text(table, clock_id, spacecraft_id, source=str(bag),
                       rejected=read.rejected + [f"damaged input: {w}" for w in read.warnings],
                       id_text=kernel_id(stamp))
    partial = out.with_name(out.name + ".partial")
    try:
        partial.write_text(text)
        os.replace(partial, out)
    except OSError:
        partial.unlink(missing_ok=True)   # a failed export leaves nothing behind
        raise
    return table, read
