"""Monitor panels of the thruster calibration (zero points in units of 1/75 s, gains and
residuals in "/s) and of the firings exchanged (rms of measured - predicted)."""
from __future__ import annotations

import numpy as np

from ...mission.constants import ARCSEC_RAD
from ...monitor.registry import Row, panel
from ...topics import THRUSTER_CALIBRATION, THRUSTER_FIRINGS
from .inputs import THRUSTER_AXIS, THRUSTER_NAMES
from .report import quality_text


@panel(THRUSTER_CALIBRATION, title="thruster calibration", node="thruster")
def thruster_rows(msg) -> list[Row]:
    rows = [Row("orbits", f"{msg.first_orbit}-{msg.last_orbit}", series=False)]
    for k, name in enumerate(THRUSTER_NAMES):
        zp, szp = float(msg.zero_point_units[k]), float(msg.sigma_zero_point_units[k])
        rows.append(Row(f"{name} zero point", zp, "units",
                        sigma=szp if np.isfinite(szp) else None, fmt=".3f"))
    for k, name in enumerate(THRUSTER_NAMES):
        rows.append(Row(f"{name} gain", float(msg.gain_rad_s_per_unit[k]) / ARCSEC_RAD,
                        '"/s/unit', fmt=".5f"))
    rows += [Row("residual (worst)", float(np.nanmax(np.asarray(msg.residual_rad_s, float)))
                 / ARCSEC_RAD if np.isfinite(msg.residual_rad_s).any() else float("nan"),
                 '"/s', fmt=".4f"),
             Row("firings used", int(np.sum(msg.n_firings)), series=False),
             Row("+z coupling x, y", "{:+.3f}, {:+.3f}".format(*msg.cross_coupling_plus_z),
                 series=False),
             Row("-z coupling x, y", "{:+.3f}, {:+.3f}".format(*msg.cross_coupling_minus_z),
                 series=False),
             Row("quality", quality_text(int(msg.quality)), series=False),
             Row("revision", int(msg.revision), series=False)]
    return rows


@panel(THRUSTER_FIRINGS, title="thruster firings", node="thruster")
def firing_rows(msg) -> list[Row]:
    thr = np.asarray(msg.thruster, int)
    flags = np.asarray(msg.flags, int)
    ok = (flags == 0) & (np.asarray(msg.on_time_units) > 0) & (thr < 6)
    rows = [Row("firings", int(thr.size), series=False),
            Row("usable", int(ok.sum()), series=False),
            Row("artificial (de-storage)", int(np.count_nonzero(flags & 1)), series=False)]
    if ok.any():
        meas = np.column_stack([msg.dwx_rad_s, msg.dwy_rad_s, msg.dwz_rad_s])[ok]
        pred = np.column_stack([msg.predicted_dwx_rad_s, msg.predicted_dwy_rad_s,
                                msg.predicted_dwz_rad_s])[ok]
        axis = THRUSTER_AXIS[thr[ok]]
        d = (meas[np.arange(ok.sum()), axis] - pred[np.arange(ok.sum()), axis]) / ARCSEC_RAD
        d = d[np.isfinite(d)]
        if d.size:
            rows.append(Row("measured − predicted rms", float(np.sqrt(np.mean(d**2))), '"/s',
                            fmt=".4f"))
    return rows
