"""Solutions against the simulator's truth, for ``hipcal demo`` and reports: plain figures,
read from a solutions bag and ``load_truth``. Never used by the pipeline itself."""
from __future__ import annotations

import pathlib

import numpy as np


def timetag_summary(solutions, truth_dir) -> list[str]:
    """Lines on the timetag node's accuracy: lock-in stretches found/missed/false, relative
    delays at hand-overs against the truth (error/sigma), emission UTC rms on the formats
    with calibrated delays (latest revision of each format)."""
    from .bag import BagReader
    from .convert import to_block
    from .sim.truth_reader import load_truth
    truth = load_truth(pathlib.Path(truth_dir))
    tt = truth.time_tagging
    latest: dict[int, tuple] = {}
    cals = []
    for raw, msg in BagReader(solutions).decoded(["/hipcal/time/corrected",
                                                  "/hipcal/time/station_delays"]):
        block = to_block(msg)
        if raw.topic == "/hipcal/time/station_delays":
            cals.append(block)
            continue
        for i, f in enumerate(block.format_counter.tolist()):
            if f not in latest or latest[f][-1] <= block.revision:
                latest[f] = (block.utc_emit_s[i], int(block.lockin_seconds[i]),
                             int(block.flags[i]), str(block.station[i]), block.revision)
    if not latest:
        return ["timetag: no corrected time in the solutions"]
    fc = np.array(sorted(latest))
    k = np.searchsorted(tt.format_counter, fc)
    lockin = np.array([latest[f][1] for f in fc])
    stations = np.array([latest[f][3] for f in fc])
    found = _stretches(fc, stations, lockin)
    expected = {(s.station, s.first_format, s.last_format, s.lockin_seconds) for s in tt.lockins}
    lines = [f"timetag: {fc.size} formats; lock-in stretches {len(expected)} injected, "
             f"{len(found & expected)} found exactly, {len(found - expected)} false"]
    if cals:
        z = [(c.relative_delay_s - tt.relative_delay_s(c.station, c.reference_station,
                                                       c.utc_s + 1.0)) / c.sigma_s for c in cals]
        sig = np.array([c.sigma_s for c in cals])
        lines.append(f"  {len(cals)} hand-over delay(s): sigma median {np.median(sig) * 1e6:.0f} us, "
                     f"{np.mean(np.abs(z) <= 3) * 100:.0f} % within 3 sigma of the truth")
    calibrated = np.array([latest[f][2] & 4 == 0 for f in fc])
    err = np.array([latest[f][0] for f in fc]) - tt.utc_emit_s[k]
    if calibrated.any():
        lines.append(f"  emission UTC rms {np.sqrt(np.mean(err[calibrated] ** 2)) * 1e3:.3f} ms on "
                     f"{calibrated.mean() * 100:.0f} % of formats (delays calibrated; tag noise "
                     f"{truth.scenario['ground']['tag_noise_s'] * 1e3:.1f} ms)")
    return lines


def _stretches(fc, stations, lockin) -> set:
    brk = np.flatnonzero((lockin[1:] != lockin[:-1]) | (stations[1:] != stations[:-1])
                         | (np.diff(fc) != 1)) + 1
    out = set()
    for lo, hi in zip(np.concatenate([[0], brk]), np.concatenate([brk, [fc.size]])):
        if lockin[lo]:
            out.add((str(stations[lo]), int(fc[lo]), int(fc[hi - 1]), int(lockin[lo])))
    return out
