"""A simulated run's raw arrays for the thruster core (from the bag, as the node will get them)
and the truth to judge them by (tests and bench only)."""
from __future__ import annotations

import csv
import glob
import pathlib

import numpy as np
import yaml

from hipcal_ros.bag import BagReader
from hipcal_ros.calibrations.thruster.inputs import destorage_spins
from hipcal_ros.convert import to_block
from hipcal_ros.mission.constants import FRAME_TICKS

ATT, THR = "/hipparcos/att/reconstructed", "/hipparcos/tm/thrusters"


def load_run(run: pathlib.Path):
    """Raw arrays from the bag and the truth's firings, de-storages and daily thruster table."""
    att, thr = [], []
    for raw, msg in BagReader(run / "raw").decoded([ATT, THR]):
        (att if raw.topic == ATT else thr).append(to_block(msg))
    ticks = np.concatenate([b.obt_ticks for b in att]).astype(np.int64)
    rates = np.column_stack([np.concatenate([getattr(b, n) for b in att])
                             for n in ("wx_rad_s", "wy_rad_s", "wz_rad_s")])
    order = np.argsort(ticks, kind="stable")
    ticks, rates = ticks[order], rates[order]
    f_ticks = np.concatenate([b.obt_ticks for b in thr]).astype(np.int64)
    f_thr = np.concatenate([b.thruster for b in thr]).astype(np.int64)
    f_units = np.concatenate([b.on_time_units for b in thr]).astype(np.int64)
    order = np.argsort(f_ticks, kind="stable")
    truth = run / "truth"
    series = [np.load(f) for f in sorted(glob.glob(str(truth / "series" / "*.npz")))]
    frame_ticks = np.concatenate([s["frame_obt_ticks"] for s in series]).astype(np.int64)
    mid_utc = np.concatenate([s["mid_utc_s"] for s in series])
    w_true = np.concatenate([s["w_true_rad_s"] for s in series])

    def obt(utc):
        return np.round(np.interp(utc, mid_utc, frame_ticks + FRAME_TICKS // 2)).astype(np.int64)
    scen = (truth / "scenario.yaml").read_text()
    scenario = yaml.safe_load(scen)["scenario"]
    gy = scenario["gyros"]
    starts = [float(r["utc_s"]) for r in csv.DictReader(open(truth / "events.csv"))
              if r["kind"] == "gyro_destorage"]
    spin, run_s = gy["destorage_spin_s"], gy["destorage_run_s"]
    spins = destorage_spins(*(obt(np.array(starts) + dt) for dt in
                              (0.0, spin, spin + run_s, 2 * spin + run_s)))
    firings = list(csv.DictReader(open(truth / "firings.csv")))
    true_fire = {"ticks": np.array([int(r["frame_obt_ticks"]) for r in firings]),
                 "thruster": np.array([int(r["thruster"]) for r in firings]),
                 "dw": np.array([[float(r[k]) for k in ("dwx_rad_s", "dwy_rad_s", "dwz_rad_s")]
                                 for r in firings])}
    daily = list(csv.DictReader(open(truth / "thrusters_daily.csv")))
    events = list(csv.DictReader(open(truth / "events.csv")))
    return dict(ticks=ticks, rates=rates, f_ticks=f_ticks[order], f_thr=f_thr[order],
                f_units=f_units[order], spins=spins, true_fire=true_fire, daily=daily,
                frame_ticks=frame_ticks, w_true=w_true, scenario=scenario,
                events=events, obt_of_utc=obt)


def true_event_changes(events, true_fire):
    """True change per event: the sum of its frame's firings' true changes."""
    dw = np.zeros((len(events), 3))
    k = np.searchsorted(events.start_ticks, true_fire["ticks"])
    ok = (k < len(events)) & (events.start_ticks[np.minimum(k, len(events) - 1)] == true_fire["ticks"])
    np.add.at(dw, k[ok], true_fire["dw"][ok])
    return dw
