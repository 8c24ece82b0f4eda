"""The torque core's inputs from a simulated bag, as the stage will assemble them: rates and
attitude of /hipparcos/att/reconstructed, firings of /hipparcos/tm/thrusters, the ephemeris
interpolated to the frames, OBT -> UTC. Here OBT -> UTC and the de-storage times come from the
truth (stand-ins for the clock solution and the gyro node's GyroDestorage): test use only."""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from hipcal_ros.bag import BagReader
from hipcal_ros.bag.cdr import _rosbags_class, _store
from hipcal_ros.mission.constants import FRAME_TICKS, OBT_TICK_HZ
from hipcal_ros.mission.eclipse import sunlit_fraction
from hipcal_ros.mission.geometry import sun_geocentric_m

FRAME_S = FRAME_TICKS / OBT_TICK_HZ


def read_raw(bag_dir):
    """Arrays of the raw topics the torque stage reads."""
    store = _store()
    att, eph, fire = [], [], []
    with BagReader(bag_dir) as reader:
        for raw in reader.messages(["/hipparcos/att/reconstructed", "/hipparcos/orbit/ephemeris",
                                    "/hipparcos/tm/thrusters"]):
            _rosbags_class(raw.type)
            m = store.deserialize_cdr(raw.data, raw.type)
            if raw.topic.endswith("reconstructed"):
                att.append(np.column_stack([m.obt_ticks.astype(float), m.qx, m.qy, m.qz, m.qw,
                                            m.wx_rad_s, m.wy_rad_s, m.wz_rad_s]))
            elif raw.topic.endswith("ephemeris"):
                eph.append(np.column_stack([m.utc_s, m.x_m, m.y_m, m.z_m]))
            else:
                fire.append(m.obt_ticks.astype(float))
    a = np.concatenate(att)
    a = a[np.argsort(a[:, 0], kind="stable")]
    e = np.concatenate(eph)
    e = e[np.unique(e[:, 0], return_index=True)[1]]
    return {"obt_ticks": a[:, 0], "q": a[:, 1:5], "w": a[:, 5:8], "eph_utc_s": e[:, 0],
            "eph_pos_m": e[:, 1:4], "firing_obt_ticks": np.unique(np.concatenate(fire))}


def orbit_inputs(raw, truth, orbit):
    """One orbit's frames (apogee to apogee by the truth's orbit events) with UTC from the
    true clock, positions by a cubic spline through the 60 s ephemeris, the sunlit fraction,
    firing instants in UTC."""
    ev = truth.orbit_events
    kinds = np.asarray(ev.kind)
    apo = np.asarray(ev.utc_s)[kinds == "apogee"]
    orbits = np.asarray(ev.orbit)[kinds == "apogee"]
    i = list(orbits).index(orbit)
    lo, hi = apo[i], apo[i + 1]
    obt_s = raw["obt_ticks"] / OBT_TICK_HZ
    c = truth.clock
    utc_of_obt = c.utc_s[np.argsort(c.obt_s)]
    obt_sorted = np.sort(c.obt_s)
    utc = np.interp(obt_s, obt_sorted, utc_of_obt)
    sel = (utc >= lo) & (utc < hi)
    spline = CubicSpline(raw["eph_utc_s"], raw["eph_pos_m"], axis=0)
    pos = spline(utc[sel])
    sun, _ = sun_geocentric_m(utc[sel])
    fire_utc = np.interp(raw["firing_obt_ticks"] / OBT_TICK_HZ, obt_sorted, utc_of_obt)
    return {"utc_s": utc[sel], "w": raw["w"][sel], "q": raw["q"][sel], "pos_m": pos,
            "sunlit": sunlit_fraction(pos, sun), "firing_utc_s": fire_utc,
            "start_utc_s": lo, "end_utc_s": hi}


def assert_orbit_within_truth(m: dict, truth, orbit: int) -> None:
    """A TorqueCalibration's fields (``m``) against the truth of its orbit: every term within
    3 sigma, every inertia ratio within 1 % or 3 sigma (the issue's per-orbit criteria)."""
    z = np.array([(v - truth.torques.value(orbit, t)) / s
                  for t, v, s in zip(m["term"], m["value_rad_s2"], m["sigma_rad_s2"])])
    assert np.all(np.abs(z) < 3), dict(zip(m["term"], np.round(z, 2)))
    miss = np.abs(np.array(m["inertia_ratio"]) - truth.torques.inertia_ratio)
    assert np.all((miss < 0.01 * np.abs(truth.torques.inertia_ratio))
                  | (miss < 3 * np.array(m["sigma_inertia_ratio"])))
