"""The torque node's accuracy check of :mod:`hipcal_ros.accuracy` (``hipcal demo``, reports):
TorqueCalibration per orbit against the simulator's truth (``TorqueTruth``: the terms at 1 AU,
the ratios, the magnetic moment). Never used by the pipeline. Orbits without numbers are
counted, not compared; a term is compared where both it and the truth are finite."""
from __future__ import annotations

import numpy as np

from ...accuracy import check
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


@check("torque")
def torque_accuracy(solutions, truth):
    cals = solutions.get(TORQUE_CALIBRATION, [])
    rows = compare(cals, truth, solutions.get(ORBIT_EVENTS, []))
    figures: dict[str, float] = {}
    n_empty = sum(1 for c in latest(cals, lambda m: m.orbit).values()
                  if not np.isfinite(np.asarray(c.value_rad_s2, float)).any())
    figures["orbits_without_numbers"] = float(n_empty)
    if not rows:
        return [f"no torque calibration with numbers to compare ({n_empty} without)"], figures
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
            f"error max {figures['max_moment_yz_error_am2']:.3f} A m^2"], figures
