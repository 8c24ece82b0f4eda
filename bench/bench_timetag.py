"""Time tagging over a long simulated run: lock-ins found / missed / false over the span,
relative delays at hand-overs against the truth, Goldstone delay changes, emission UTC, and
formats per second through the stage (reading the bag excluded).

The default scenario has the mission's lock-in rate (11 in ~1230 days: one or two in 120
days), so the run raises each station's lock-in probability per (re)lock 20-fold to give
the detector a few dozen stretches; everything else is the default scenario. Usage:
bench_timetag.py [DAYS] [SEED] [START]  (default 120 days, seed 1, the scenario's start; the
simulation takes ~4 s a day). Goldstone handing over only to Kourou (issue 23.1):
``bench_timetag.py 10 21 1990-06-01``. Then the orbit and clock stages on its output: the
share of each station's formats by delay source (reference, hand-over, the clock's bridge,
none; issue 26) and the bridged corrections against the truth (``bench_timetag.py 10 5
1990-07-15``: Goldstone with few hand-overs).
"""
import pathlib
import sys
import tempfile
import time

import numpy as np

from hipcal_ros.bag import BagReader
from hipcal_ros.calibrations.timetag.accuracy import bridge_errors
from hipcal_ros.convert import to_block
from hipcal_ros.corrected_times import SOURCES, delay_sources, latest_bridges, latest_formats
from hipcal_ros.estimators.base import config_from
from hipcal_ros.estimators.clock import BRIDGES_TOPIC, OPS_EVENTS_TOPIC, ClockConfig, ClockStage
from hipcal_ros.estimators.orbit_events import OrbitStage
from hipcal_ros.estimators.time_tagging import (
    DELAYS_TOPIC,
    EPHEMERIS_TOPIC,
    FLAG_DELAY_UNCALIBRATED,
    FLAG_REJECTED_OUTLIER,
    TAGGED_TOPIC,
    TIME_TAGS_TOPIC,
    TimeTagConfig,
    TimeTagStage,
)
from hipcal_ros.sim.run import simulate
from hipcal_ros.sim.truth_reader import load_truth

LOCKINS_X20 = {"ground": {"lockin_probability_per_lock":
                          {"ODW": 0.0, "PER": 0.0056, "KRU": 0.038, "GDS": 0.064}}}


def timetag_run(days: float, seed: int, start: str | None, overrides: dict | None):
    """Simulate (printing its time) and run the timetag stage over the whole bag.
    Returns the bag's blocks, the stage's outputs, the truth, the stage, its rejections by
    reason and the stage's wall time."""
    with tempfile.TemporaryDirectory() as tmp:
        run = pathlib.Path(tmp) / "run"
        t0 = time.perf_counter()
        simulate(run, days, seed, start=start, overrides=overrides, progress=False)
        print(f"  simulated {days:g} d in {time.perf_counter() - t0:.0f} s", flush=True)
        blocks = [(raw.topic, to_block(msg)) for raw, msg in BagReader(run / "raw").decoded(
            [TIME_TAGS_TOPIC, EPHEMERIS_TOPIC, OPS_EVENTS_TOPIC])]
        truth = load_truth(run)
    rejected: dict = {}
    stage = TimeTagStage(config_from(TimeTagConfig, {}),
                         report=lambda r, d, n: rejected.__setitem__(r, rejected.get(r, 0) + n))
    out = []
    t0 = time.perf_counter()
    for topic, block in blocks:
        if topic in stage.inputs:
            out += stage.on_block(topic, block)
    out += stage.on_end()
    return blocks, out, truth, stage, rejected, time.perf_counter() - t0


def main(days: float, seed: int, start: str | None = None) -> None:
    blocks, out, truth, stage, rejected, wall = timetag_run(days, seed, start, LOCKINS_X20)
    tt = truth.time_tagging
    print(f"  {stage.formats_done} formats through the stage in {wall:.1f} s: "
          f"{stage.formats_done / wall:.0f} formats/s; rejected {rejected or 'none'}")
    expected = {(s.station, s.first_format, s.last_format, s.lockin_seconds) for s in tt.lockins}
    found = {(s.station, s.first_format, s.last_format, s.seconds) for s in stage.lockins}
    print(f"  lock-in stretches: {len(expected)} injected, {len(found & expected)} found exactly, "
          f"{len(expected - found)} missed, {len(found - expected)} false; sizes "
          f"{sorted(s for *_, s in expected)}")
    for miss in sorted(expected - found):
        print(f"    missed {miss}")
    for false in sorted(found - expected):
        print(f"    false  {false}")
    cals = [b for t, b in out if t == DELAYS_TOPIC]
    if cals:
        err = np.array([c.relative_delay_s - tt.relative_delay_s(c.station, c.reference_station,
                                                                 c.utc_s + 1.0) for c in cals])
        sig = np.array([c.sigma_s for c in cals])
        z = err / sig
        print(f"  hand-overs solved: {len(cals)}; |error| median {np.median(np.abs(err)) * 1e6:.0f} us, "
              f"max {np.abs(err).max() * 1e6:.0f} us; sigma median {np.median(sig) * 1e6:.0f} us, "
              f"{(sig <= 50e-6).mean() * 100:.0f} % <= 50 us; within 3 sigma: "
              f"{(np.abs(z) <= 3).mean() * 100:.0f} %; rms of error/sigma {np.sqrt(np.mean(z ** 2)):.2f}")
    latest, latest_station, latest_delay = {}, {}, {}
    for t, b in out:
        if t == TAGGED_TOPIC:
            for i, f in enumerate(b.format_counter.tolist()):
                latest[f] = (b.utc_emit_s[i], int(b.flags[i]))
                latest_station[f] = str(b.station[i])
                latest_delay[f] = (b.delay_correction_s[i], b.delay_sigma_s[i])
    fc = np.array(sorted(latest))
    k = np.searchsorted(tt.format_counter, fc)
    error = np.array([latest[f][0] for f in fc]) - tt.utc_emit_s[k]
    # a tag flagged as an outlier is none of the figures below (its error is the outlier's)
    flagged = np.array([latest[f][1] & FLAG_REJECTED_OUTLIER != 0 for f in fc])
    n_true = sum(int(p.get("n_outliers", 0)) for p in tt.passes)
    print(f"  tag outliers: {n_true} true, {flagged.sum()} flagged; on the rest |emission UTC "
          f"error| max {np.abs(error[~flagged]).max() * 1e3:.2f} ms")
    cal = np.array([latest[f][1] & FLAG_DELAY_UNCALIBRATED == 0 for f in fc]) & ~flagged
    noise = truth.scenario["ground"]["tag_noise_s"]
    print(f"  emission UTC on the {cal.mean() * 100:.0f} % of formats with calibrated delays: rms "
          f"{np.sqrt(np.mean(error[cal] ** 2)) * 1e3:.3f} ms (tag noise {noise * 1e3:.1f} ms), "
          f"|error| 50/90/99/100 %: "
          + "/".join(f"{v * 1e3:.2f}" for v in np.percentile(np.abs(error[cal]), [50, 90, 99, 100]))
          + " ms")
    # per station: the share of formats with calibrated delays (a station tied to the
    # references only through another one, as Goldstone through Kourou, counts once the
    # hand-over network chains it) and their emission UTC error
    station = np.array([latest_station[f] for f in fc])
    for code in sorted(set(station.tolist())):
        m = station == code
        rms = np.sqrt(np.mean(error[m & cal] ** 2)) * 1e3 if (m & cal).any() else float("nan")
        print(f"    {code}: {(m & cal).sum()} of {m.sum()} formats calibrated "
              f"({(m & cal).sum() / m.sum() * 100:.1f} %), emission UTC rms {rms:.3f} ms there"
              + (f", {np.sqrt(np.mean(error[m & ~cal & ~flagged] ** 2)) * 1e3:.2f} ms uncalibrated"
                 if (m & ~cal & ~flagged).any() else ""))
    # the delay error each calibrated format carries (truth - applied) against its formal
    # error: the references' a-priori error included (issue 23.4), and whatever is tied to them
    applied = np.array([latest_delay[f][0] for f in fc])
    d_sigma = np.array([latest_delay[f][1] for f in fc])
    d_err = tt.delay_correction_s[k] - applied
    for name, m in (("reference", cal & np.isin(station, ["ODW", "PER"])),
                    ("tied", cal & ~np.isin(station, ["ODW", "PER"]))):
        if m.any():
            z = d_err[m] / d_sigma[m]
            print(f"  delay error of {name} formats: rms {np.sqrt(np.mean(d_err[m] ** 2)) * 1e6:.1f} "
                  f"us, sigma median {np.median(d_sigma[m]) * 1e6:.1f} us, within 1/2/3 sigma "
                  + " / ".join(f"{np.mean(np.abs(z) <= n) * 100:.1f}" for n in (1, 2, 3))
                  + f" % (formats; {len(np.unique(d_err[m]))} distinct errors)")
    # the delay correction applied to each true Goldstone configuration stretch (latest
    # revision, formats with calibrated delays) against the truth relative to the references
    corr = {}
    for t, b in out:
        if t == TAGGED_TOPIC:
            for i, f in enumerate(b.format_counter.tolist()):
                corr[f] = b.delay_correction_s[i]
    seg_ok = seg_n = 0
    for seg in (s for s in tt.segments if s.station == "GDS"):
        fs = [f for f in range(seg.first_format, seg.last_format + 1)
              if f in latest and latest[f][1] & FLAG_DELAY_UNCALIBRATED == 0]
        if len(fs) < 10:
            continue
        seg_n += 1
        applied = np.median([corr[f] for f in fs])
        seg_ok += abs(applied - seg.delay_correction_s) <= 1e-3
    print(f"  Goldstone stretches with calibrated delays: {seg_ok} of {seg_n} corrected within "
          "1 ms of the truth (the references' true corrections, their per-pass errors of tens of "
          "us, are taken as 0)")
    gds = [s for s in tt.segments if s.station == "GDS"]
    changes = [(b.first_format, b.delay_correction_s - a.delay_correction_s)
               for a, b in zip(gds, gds[1:]) if b.delay_correction_s != a.delay_correction_s]
    inside = [(f, d) for (f, d), (a, b) in zip(changes, [(a, b) for a, b in zip(gds, gds[1:])
                                                         if b.delay_correction_s != a.delay_correction_s])
              if b.first_format == a.last_format + 1]
    found_in = {c.first_format: c.size_s for c in stage.delay_changes if c.kind == "in_pass"}
    ok = sum(1 for f, d in inside if f in found_in and abs(found_in[f] - d) <= 1e-3)
    print(f"  Goldstone delay changes: {len(changes)} in all, {len(inside)} inside a pass, of "
          f"which {ok} located to the format and sized within 1 ms; "
          f"{len(set(found_in) - {f for f, _ in inside})} false in-pass changes; revisions "
          f"published {stage.revisions}")

    sources(blocks, out, tt)


def sources(blocks, out, tt) -> dict:
    """Issue 26: the orbit and clock stages on the corrected times (as `hipcal solve` chains
    them), the share of each station's formats by delay source, and the bridges' errors.
    Returns ``times`` (:func:`delay_sources`), ``bridges`` and ``errors`` (:func:`bridge_errors`,
    None without bridges)."""
    orbit = OrbitStage(config_from(OrbitStage.Config, {}))
    clock = ClockStage(config_from(ClockConfig, {}))
    t0 = time.perf_counter()
    # the orbit stage takes the ephemeris and the corrected times (its results do not depend
    # on how the two interleave)
    feed = [(t, b) for t, b in blocks if t in orbit.inputs] + \
        [(t, b) for t, b in out if t == TAGGED_TOPIC]
    events = [e for t, b in feed for e in orbit.on_block(t, b)] + orbit.on_end()
    got = []
    for t, b in events + [(t, b) for t, b in blocks if t == OPS_EVENTS_TOPIC] + \
            [(t, b) for t, b in out if t == TAGGED_TOPIC]:
        if t in clock.inputs:
            got += clock.on_block(t, b)
    got += clock.on_end()
    bridges = latest_bridges(b for t, b in got if t == BRIDGES_TOPIC)
    times = delay_sources(latest_formats([b for t, b in out if t == TAGGED_TOPIC]), bridges)
    print(f"  clock stage: {sum(t != BRIDGES_TOPIC for t, _ in got)} solutions, "
          f"{sum(t == BRIDGES_TOPIC for t, _ in got)} bridged delays published "
          f"({len(bridges)} in force) in {time.perf_counter() - t0:.1f} s (orbit + clock)")
    for code in sorted(set(times["station"].tolist())):
        src = times["delay_source"][times["station"] == code]
        print(f"    {code}: {src.size} formats, delay from "
              + ", ".join(f"{s} {np.mean(src == s) * 100:.1f} %" for s in SOURCES)
              + f"; hand-over or bridge {np.isin(src, ['handover', 'clock_bridge']).mean() * 100:.1f} %")
    e = bridge_errors(bridges, tt) if bridges else None
    if e is not None:
        az = np.abs(e["z"])
        print(f"  bridged corrections against the truth: {az.size}; within 1/2/3 sigma "
              + "/".join(f"{np.mean(az <= k) * 100:.0f}" for k in (1, 2, 3)) + " %; |error| "
              f"median {np.median(np.abs(e['error_s'])) * 1e6:.0f} us, max "
              f"{np.abs(e['error_s']).max() * 1e6:.0f} us; sigma median "
              f"{np.median(e['sigma_s']) * 1e6:.0f} us; within 1 ms "
              f"{np.mean(np.abs(e['error_s']) <= 1e-3) * 100:.0f} %; "
              f"{int(e['mixed'].sum())} span a true delay change")
    return {"times": times, "bridges": bridges, "errors": e}


if __name__ == "__main__":
    args = sys.argv[1:]
    main(float(args[0]) if args else 120.0, int(args[1]) if len(args) > 1 else 1,
         args[2] if len(args) > 2 else None)
