"""The torque node's accuracy check of :mod:`hipcal_ros.accuracy` (``hipcal demo``, reports):
TorqueCalibration per orbit against the simulator's truth (``TorqueTruth``: the terms at 1 AU,
the ratios, the magnetic moment). Never used by the pipeline. Orbits without numbers are
counted, not compared; a term is compared where both it and the truth are finite. Impulsive hits
(seed 8.6) against the truth's (``HitsTruth``): found, missed and false."""
from __future__ import annotations

import numpy as np

from ...accuracy import check
from ...mission.constants import FRAME_TICKS, OBT_TICK_HZ
from ...topics import ORBIT_EVENTS, TORQUE_CALIBRATION
from ..gyro.accuracy import latest, truth_orbits


def compare(calibrations, truth, events=()) -> list[dict]:
    """Per orbit with numbers and a truth: error/sigma of each term, of the ratios, and the
    y and z moment errors (A m^2)."""
    tr = truth.torques
    if tr is None:
        return []
    numbers = truth_orbits(events, truth)
    rows = []
    for orbit, c in sorted(latest(calibrations, lambda m: m.orbit).items()):
        values = np.asarray(c.value_rad_s2, float)
        if not np.isfinite(values).any() or numbers.get(int(orbit)) not in list(tr.orbit):
            continue
        o = numbers[int(orbit)]
        z = [(v - tr.value(o, t)) / s for t, v, s in zip(list(c.term), values, c.sigma_rad_s2)
             if t in tr.term and np.isfinite(v) and np.isfinite(tr.value(o, t))]
        miss = np.asarray(c.inertia_ratio, float) - tr.inertia_ratio
        rows.append({"orbit": int(orbit), "z": np.array(z),
                     "ratio_z": miss / np.asarray(c.sigma_inertia_ratio, float),
                     "ratio_rel": np.abs(miss) / np.abs(tr.inertia_ratio),
                     "d_moment": np.asarray(c.magnetic_moment_am2, float)[1:]
                     - tr.magnetic_moment_am2[1:]})
    return rows


#: a published hit is the truth's when its time is within this of the true step (two frames:
#: the detector gives the boundary between two frames, the truth the frame start it fell on)
HIT_MATCH_S = 2 * FRAME_TICKS / OBT_TICK_HZ


def compare_hits(calibrations, truth, events=(), match_s=HIT_MATCH_S) -> dict:
    """The published hits against the truth's, over the orbits with numbers (a true hit in an
    orbit without numbers, or outside every published orbit, is not counted: nothing could
    find it). Returns ``found`` [(true index, time error s, jump error / sigma (3,))],
    ``missed`` [true index], ``false`` [(orbit, utc_s)], ``n_true``."""
    hits = truth.hits
    numbers = truth_orbits(events, truth)
    ev = truth.orbit_events
    apo = np.asarray(ev.kind) == "apogee"
    apo_utc, apo_orbit = np.asarray(ev.utc_s)[apo], np.asarray(ev.orbit)[apo]
    spans = []
    published = []
    for orbit, c in sorted(latest(calibrations, lambda m: m.orbit).items()):
        t = np.asarray(c.hit_utc_s, float)
        jumps = np.asarray(c.hit_jump_rad_s, float).reshape(-1, 3)
        sigmas = np.asarray(c.sigma_hit_jump_rad_s, float).reshape(-1, 3)
        published += [(int(orbit), float(t[k]), jumps[k], sigmas[k]) for k in range(t.size)]
        o = numbers.get(int(orbit))
        if not np.isfinite(np.asarray(c.value_rad_s2, float)).any() or o not in list(apo_orbit):
            continue
        k = list(apo_orbit).index(o)
        if k + 1 < len(apo_utc):
            spans.append((apo_utc[k], apo_utc[k + 1]))
    inside = [i for i, t in enumerate(hits.utc_s) if any(lo <= t < hi for lo, hi in spans)]
    found, used = [], set()
    for i in inside:
        near = [(abs(p[1] - hits.utc_s[i]), j) for j, p in enumerate(published)
                if j not in used and abs(p[1] - hits.utc_s[i]) <= match_s]
        if near:
            _, j = min(near)
            used.add(j)
            _, t_found, jump, sigma = published[j]
            found.append((i, t_found - float(hits.utc_s[i]), (jump - hits.jump_rad_s[i]) / sigma))
    missed = [i for i in inside if i not in {f[0] for f in found}]
    false = [(p[0], p[1]) for j, p in enumerate(published) if j not in used]
    return {"found": found, "missed": missed, "false": false, "n_true": len(inside)}


def hit_figures(h: dict) -> dict:
    figures = {"hits_true": float(h["n_true"]), "hits_found": float(len(h["found"])),
               "hits_missed": float(len(h["missed"])), "hits_false": float(len(h["false"]))}
    if h["found"]:
        figures["hits_max_time_error_s"] = float(max(abs(f[1]) for f in h["found"]))
        figures["hits_max_abs_jump_z"] = float(max(np.max(np.abs(f[2])) for f in h["found"]))
    return figures


@check("torque")
def torque_accuracy(solutions, truth):
    cals = solutions.get(TORQUE_CALIBRATION, [])
    rows = compare(cals, truth, solutions.get(ORBIT_EVENTS, []))
    figures: dict[str, float] = {}
    n_empty = sum(1 for c in latest(cals, lambda m: m.orbit).values()
                  if not np.isfinite(np.asarray(c.value_rad_s2, float)).any())
    figures["orbits_without_numbers"] = float(n_empty)
    figures.update(hit_figures(compare_hits(cals, truth, solutions.get(ORBIT_EVENTS, []))))
    hit_line = (f"impulsive hits: {figures['hits_found']:.0f} of {figures['hits_true']:.0f} found "
                f"({figures['hits_missed']:.0f} missed), {figures['hits_false']:.0f} false"
                + (f"; time within {figures['hits_max_time_error_s']:.1f} s, jumps max "
                   f"|z| {figures['hits_max_abs_jump_z']:.2f}" if "hits_max_abs_jump_z" in figures
                   else ""))
    if not rows:
        return [f"no torque calibration with numbers to compare ({n_empty} without)",
                hit_line], figures
    z = np.concatenate([r["z"] for r in rows])
    ratio_ok = np.concatenate([(r["ratio_rel"] < 0.01) | (np.abs(r["ratio_z"]) < 3)
                               for r in rows])
    moment = np.concatenate([r["d_moment"] for r in rows])
    figures.update({
        "orbits_compared": float(len(rows)),
        "terms_within_3_sigma": float(np.mean(np.abs(z) < 3)),
        "rms_z": float(np.sqrt(np.mean(z ** 2))),
        "max_abs_z": float(np.max(np.abs(z))),
        "ratios_within_1pc_or_3_sigma": float(np.mean(ratio_ok)),
        "max_moment_yz_error_am2": float(np.nanmax(np.abs(moment))),
    })
    return [f"{len(rows)} orbit(s) compared ({n_empty} without numbers): "
            f"{100 * figures['terms_within_3_sigma']:.0f} % of {z.size} terms within 3 sigma "
            f"(rms z {figures['rms_z']:.2f}, max {figures['max_abs_z']:.2f}); ratios within "
            f"1 % or 3 sigma {100 * figures['ratios_within_1pc_or_3_sigma']:.0f} %; m_y, m_z "
            f"error max {figures['max_moment_yz_error_am2']:.3f} A m^2", hit_line], figures
