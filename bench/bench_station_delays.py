"""Issue 26's acceptance runs: Goldstone's (and Kourou's) delays over seeded runs of several
weeks in and out of the eclipse seasons, each station's share of formats by delay source
(hand-over, the clock's bridge, none), and every bridged correction against the truth,
pooled over the runs: the fractions within 1/2/3 sigma, and within 1 ms where the bridge's
nearest tie (a format with a reference or hand-over delay of the same clock) is <= 1 h away.

Each case is `hipcal simulate` (default scenario) + the timetag, orbit and clock stages as
`hipcal solve` chains them (bench_timetag.py's functions). Usage:
bench_station_delays.py [DAYS]  (default 21 days a case; ~2-3 min a case on 2 cores).
"""
import sys

import numpy as np
from bench_timetag import sources, timetag_run

# (start, seed): July (no eclipses, Goldstone with few hand-overs: issue 26's own case),
# March (the spring eclipse season), November (autumn; a third geometry of the passes)
CASES = (("1990-07-15", 5), ("1990-03-10", 24), ("1990-11-05", 7))
TIE_GAP_S = 3600.0


def nearest_tie_s(bridges, times) -> np.ndarray:
    """Per bridge, the time from its validity to the nearest format whose delay a reference
    or a hand-over gives (the clock's continuity bridges that gap)."""
    tied = np.sort(times["utc_emit_s"][np.isin(times["delay_source"], ["reference", "handover"])])
    out = []
    for b in bridges:
        i = np.searchsorted(tied, b.valid_from_utc_s)
        before = b.valid_from_utc_s - tied[i - 1] if i > 0 else np.inf
        j = np.searchsorted(tied, b.valid_to_utc_s, side="right")
        after = tied[j] - b.valid_to_utc_s if j < tied.size else np.inf
        out.append(min(before, after))
    return np.asarray(out, float)


def main(days: float) -> None:
    z, err, gap, counts = [], [], [], {}
    for start, seed in CASES:
        print(f"{days:g} days from {start}, seed {seed}:", flush=True)
        blocks, out, truth, *_ = timetag_run(days, seed, start, None)
        got = sources(blocks, out, truth.time_tagging)
        times, e = got["times"], got["errors"]
        for code in ("GDS", "KRU"):
            src = times["delay_source"][times["station"] == code]
            n = counts.setdefault(code, np.zeros(2))
            n += (src.size, np.isin(src, ["handover", "clock_bridge"]).sum())
        if e is not None:
            # bridge_errors skips bridges without a truth stretch: the gaps of those it kept
            kept = [b for b in got["bridges"] if any(
                s.station == b.station and s.start_utc_emit_s <= b.valid_to_utc_s
                and s.end_utc_emit_s >= b.valid_from_utc_s for s in truth.time_tagging.segments)]
            z.append(e["z"])
            err.append(e["error_s"])
            gap.append(nearest_tie_s(kept, times))
    print(f"pooled over {len(CASES)} cases of {days:g} days:")
    for code, (n, with_delay) in counts.items():
        print(f"  {code}: {int(n)} formats, {with_delay / n * 100:.1f} % with a hand-over or "
              "bridged delay")
    if z:
        az, ae, g = np.abs(np.concatenate(z)), np.abs(np.concatenate(err)), np.concatenate(gap)
        near = g <= TIE_GAP_S
        print(f"  bridged corrections: {az.size}; within 1/2/3 sigma "
              + " / ".join(f"{np.mean(az <= k) * 100:.1f}" for k in (1, 2, 3))
              + f" % (Gaussian 68.3 / 95.4 / 99.7); rms z {np.sqrt(np.mean(az ** 2)):.2f}, "
              f"max {az.max():.2f}")
        print(f"  tied within 1 h: {near.sum()}, of which within 1 ms "
              f"{np.mean(ae[near] <= 1e-3) * 100:.0f} % (|error| max "
              f"{ae[near].max() * 1e6 if near.any() else float('nan'):.0f} us)")


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 21.0)
