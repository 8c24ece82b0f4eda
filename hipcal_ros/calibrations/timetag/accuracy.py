"""The time tagging's accuracy check of :mod:`hipcal_ros.accuracy` (``hipcal demo``,
reports): solutions against the simulator's truth. Never used by the pipeline itself."""
from __future__ import annotations

import numpy as np

from ...accuracy import check
from ...blocks import FLAG_DELAY_UNCALIBRATED
from ...topics import CORRECTED_TIME, STATION_DELAYS


@check("time tagging")
def time_tagging(solutions, truth) -> tuple[list[str], dict[str, float]]:
    """The timetag node's accuracy: lock-in stretches found/false, relative delays at
    hand-overs against the truth (error/sigma), emission UTC rms on the formats with
    calibrated delays (latest revision of each format)."""
    from ...convert import to_block
    tt = truth.time_tagging
    latest: dict[int, tuple] = {}
    for msg in solutions.get(CORRECTED_TIME, []):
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
