"""The time tagging's accuracy check of :mod:`hipcal_ros.accuracy` (``hipcal demo``,
reports): solutions against the simulator's truth. Never used by the pipeline itself."""
from __future__ import annotations

import numpy as np

from ...accuracy import check
from ...blocks import FLAG_DELAY_UNCALIBRATED
from ...topics import CORRECTED_TIME, STATION_DELAYS, TAGGED_TIME


@check("time tagging")
def time_tagging(solutions, truth) -> tuple[list[str], dict[str, float]]:
    """The timetag node's accuracy: lock-in stretches found/false, relative delays at
    hand-overs against the truth (error/sigma), emission UTC rms on the formats with
    calibrated delays (latest revision of each format), all of its own stream
    (/hipcal/time/tagged; /hipcal/time/corrected in a bag of before it)."""
    from ...convert import to_block
    tt = truth.time_tagging
    latest: dict[int, tuple] = {}
    for msg in solutions.get(TAGGED_TIME) or solutions.get(CORRECTED_TIME, []):
        block = to_block(msg)
        for i, f in enumerate(block.format_counter.tolist()):
            if f not in latest or latest[f][-1] <= block.revision:
                latest[f] = (block.utc_emit_s[i], int(block.lockin_seconds[i]),
                             int(block.flags[i]), str(block.station[i]), block.revision)
    if not latest:
        return ["no corrected time in the solutions"], {}
    fc = np.array(sorted(latest))
    lockin = np.array([latest[f][1] for f in fc])
    stations = np.array([latest[f][3] for f in fc])
    found = _stretches(fc, stations, lockin)
    expected = {(s.station, s.first_format, s.last_format, s.lockin_seconds) for s in tt.lockins}
    figures = {"lockins_injected": float(len(expected)),
               "lockins_found": float(len(found & expected)),
               "lockins_false": float(len(found - expected))}
    lines = [f"{fc.size} formats; lock-in stretches {len(expected)} injected, "
             f"{len(found & expected)} found exactly, {len(found - expected)} false"]
    cals = solutions.get(STATION_DELAYS, [])
    if cals:
        z = np.array([(c.relative_delay_s - tt.relative_delay_s(c.station, c.reference_station,
                                                                c.utc_s + 1.0)) / c.sigma_s
                      for c in cals])
        sig = np.array([c.sigma_s for c in cals])
        figures["handover_within_3_sigma"] = float(np.mean(np.abs(z) <= 3))
        figures["handover_sigma_median_s"] = float(np.median(sig))
        lines.append(f"{len(cals)} hand-over delay(s): sigma median {np.median(sig) * 1e6:.0f} us, "
                     f"{np.mean(np.abs(z) <= 3) * 100:.0f} % within 3 sigma of the truth")
    calibrated = np.array([latest[f][2] & FLAG_DELAY_UNCALIBRATED == 0 for f in fc])
    if tt.format_counter.size == 0:   # a run that kept no truth series (the sample bag)
        return lines, figures
    k = np.clip(np.searchsorted(tt.format_counter, fc), 0, tt.format_counter.size - 1)
    err = np.array([latest[f][0] for f in fc]) - tt.utc_emit_s[k]
    if calibrated.any():
        figures["utc_emit_rms_s"] = float(np.sqrt(np.mean(err[calibrated] ** 2)))
        lines.append(f"emission UTC rms {figures['utc_emit_rms_s'] * 1e3:.3f} ms on "
                     f"{calibrated.mean() * 100:.0f} % of formats (delays calibrated; tag noise "
                     f"{truth.scenario['ground']['tag_noise_s'] * 1e3:.1f} ms)")
    return lines, figures


def _stretches(fc, stations, lockin) -> set:
    brk = np.flatnonzero((lockin[1:] != lockin[:-1]) | (stations[1:] != stations[:-1])
                         | (np.diff(fc) != 1)) + 1
    out = set()
    for lo, hi in zip(np.concatenate([[0], brk]), np.concatenate([brk, [fc.size]])):
        if lockin[lo]:
            out.add((str(stations[lo]), int(fc[lo]), int(fc[hi - 1]), int(lockin[lo])))
    return out


def bridge_errors(bridges, tt) -> dict[str, np.ndarray]:
    """Each bridged station delay (``corrected_times.latest_bridges``) against the truth: the
    true correction of its station over its validity (the truth's stretches of that station
    overlapping it, weighted by overlap) less the mean of its references' at its middle.
    Returns arrays ``error_s``, ``sigma_s``, ``z``, ``mixed`` (the truth changes inside the
    validity: the bridge cannot be right over all of it) and ``duration_s``."""
    rows = []
    for b in bridges:
        lo, hi = b.valid_from_utc_s, b.valid_to_utc_s
        segs = [s for s in tt.segments if s.station == b.station
                and s.start_utc_emit_s <= hi and s.end_utc_emit_s >= lo]
        if not segs:
            continue
        w = np.array([max(min(s.end_utc_emit_s, hi) - max(s.start_utc_emit_s, lo), 1e-3)
                      for s in segs])
        values = np.array([s.delay_correction_s for s in segs])
        refs = [r for r in b.reference_station.split("+") if r]
        ref = _reference_level(tt, refs, lo, hi)
        true_rel = float(np.sum(w * values) / np.sum(w)) - ref
        rows.append((b.relative_delay_s - true_rel, b.sigma_s,
                     float(np.ptp(values)) > 1e-9, hi - lo))
    a = np.array(rows, float).reshape(-1, 4)
    return {"error_s": a[:, 0], "sigma_s": a[:, 1], "z": a[:, 0] / a[:, 1],
            "mixed": a[:, 2] > 0, "duration_s": a[:, 3]}


def _reference_level(tt, refs: list[str], lo: float, hi: float) -> float:
    """The level a bridge over [lo, hi] is tied to, in the truth: the mean true correction
    of the reference-station stretches just before and just after it (the clock's
    continuity ties the bridged level to both sides; PER's true correction is not ODW's)."""
    segs = [s for s in tt.segments if s.station in refs]
    before = [s for s in segs if s.end_utc_emit_s <= lo + 1.0]
    after = [s for s in segs if s.start_utc_emit_s >= hi - 1.0]
    sides = ([max(before, key=lambda s: s.end_utc_emit_s)] if before else []) + \
        ([min(after, key=lambda s: s.start_utc_emit_s)] if after else [])
    return float(np.mean([s.delay_correction_s for s in sides])) if sides else 0.0


@check("station delay sources")
def station_delay_sources(solutions, truth) -> tuple[list[str], dict[str, float]]:
    """Issue 26: the share of each station's formats by the source of its delay (reference,
    hand-over, clock bridge, none), and the bridged corrections of /hipcal/clock/station_delays
    against the truth (within 1/2/3 sigma; within 1 ms)."""
    from ...convert import to_block
    from ...corrected_times import SOURCES, delay_sources, latest_bridges, latest_formats
    from ...topics import CLOCK_STATION_DELAYS
    blocks = [to_block(m) for m in solutions.get(CORRECTED_TIME, [])]
    if not blocks:
        return ["no corrected time in the solutions"], {}
    bridges = latest_bridges(to_block(m) for m in solutions.get(CLOCK_STATION_DELAYS, []))
    times = delay_sources(latest_formats(blocks), bridges)
    lines, figures = [], {}
    for code in sorted(set(times["station"].tolist())):
        src = times["delay_source"][times["station"] == code]
        share = {s: float(np.mean(src == s)) for s in SOURCES}
        for s, v in share.items():
            figures[f"share.{code}.{s}"] = v
        lines.append(f"{code}: {src.size} formats, delay from "
                     + ", ".join(f"{s} {v * 100:.1f} %" for s, v in share.items() if v > 0))
    if bridges:
        e = bridge_errors(bridges, truth.time_tagging)
        az = np.abs(e["z"])
        if az.size:
            for k in (1, 2, 3):
                figures[f"bridge_within_{k}_sigma"] = float(np.mean(az <= k))
            figures["bridges"] = float(az.size)
            figures["bridge_within_1_ms"] = float(np.mean(np.abs(e["error_s"]) <= 1e-3))
            figures["bridge_sigma_median_s"] = float(np.median(e["sigma_s"]))
            lines.append(
                f"{az.size} bridged delay(s): sigma median {np.median(e['sigma_s']) * 1e6:.0f} us, "
                f"{np.mean(az <= 1) * 100:.0f}/{np.mean(az <= 2) * 100:.0f}/"
                f"{np.mean(az <= 3) * 100:.0f} % within 1/2/3 sigma of the truth, "
                f"{np.mean(np.abs(e['error_s']) <= 1e-3) * 100:.0f} % within 1 ms"
                + (f" ({int(e['mixed'].sum())} span a true delay change)"
                   if e["mixed"].any() else ""))
    return lines, figures
