"""The OBT of orbit events (OrbitEvent.obt_ticks) against the simulator's truth: the time
tagging and orbit stages chained as `hipcal solve` chains them, each event's OBT compared
with the true OBT at the event's own UTC (so the orbit's UTC error is not counted), by how
it was found (calibrated delays on both sides, uncalibrated, in a gap, extrapolated), with
error / formal error.

Usage: bench_orbit_obt.py [DAYS] [SEED] [stress] [RUN_DIR]  (default 10 days, seed 1, the
default scenario; ``stress``: scenario_stress.yaml with its station table; RUN_DIR: keep the
simulation there and reuse it when it exists). The simulation takes ~4 s a day.
"""
import pathlib
import sys
import tempfile
import time

import numpy as np
import yaml

from hipcal_ros.bag import BagReader
from hipcal_ros.convert import to_block
from hipcal_ros.estimators.base import config_from
from hipcal_ros.estimators.orbit_events import (
    EVENTS_TOPIC,
    OBT_EXTRAPOLATED,
    OBT_IN_GAP,
    OBT_NO_TIME,
    OBT_UNCALIBRATED,
    OrbitStage,
)
from hipcal_ros.estimators.time_tagging import (
    EPHEMERIS_TOPIC,
    TIME_TAGS_TOPIC,
    TimeTagConfig,
    TimeTagStage,
)
from hipcal_ros.mission.constants import OBT_TICK_HZ
from hipcal_ros.sim.run import simulate
from hipcal_ros.sim.truth_reader import load_truth

CONFIG = pathlib.Path(__file__).resolve().parents[1] / "hipcal_ros" / "config"


def events_of(run: pathlib.Path, stress: bool, **orbit_params):
    """The orbit events of a simulated run through the time tagging and orbit stages."""
    params = {}
    if stress:
        doc = yaml.safe_load((CONFIG / "timetag_stress.yaml").read_text())
        params = {"stations": doc["timetag"]["ros__parameters"]["stations"]}
    timetag = TimeTagStage(config_from(TimeTagConfig, params))
    orbit = OrbitStage(config_from(OrbitStage.Config, orbit_params))
    events = []

    def route(topic, block):
        for stage in (timetag, orbit):
            if topic in stage.inputs:
                for t, b in stage.on_block(topic, block):
                    if t == EVENTS_TOPIC:
                        events.append(b)
                    else:
                        route(t, b)
    for raw, msg in BagReader(run / "raw").decoded([TIME_TAGS_TOPIC, EPHEMERIS_TOPIC]):
        route(raw.topic, to_block(msg))
    for stage in (timetag, orbit):
        for t, b in stage.on_end():
            if t == EVENTS_TOPIC:
                events.append(b)
            else:
                route(t, b)
    return events


def errors(events, truth):
    """(event, OBT error s) per event matched to the truth's event of its kind."""
    te = truth.orbit_events
    out = []
    for e in events:
        same = np.array([k == e.kind for k in te.kind])
        if not same.any():
            continue
        j = np.flatnonzero(same)[np.argmin(np.abs(te.utc_s[same] - e.utc_s))]
        if abs(te.utc_s[j] - e.utc_s) > 5.0:
            continue
        # the true OBT at the event's own UTC (an apogee's UTC is good to ~0.05 s only; the
        # truth's event table rounds UTC to the ms): the clock's 10 s truth series
        true_obt_s = np.interp(e.utc_s, truth.clock.utc_s, truth.clock.obt_s)
        out.append((e, int(e.obt_ticks) / OBT_TICK_HZ - true_obt_s))
    return out


def summary(rows, label):
    if not rows:
        print(f"  {label}: none")
        return
    err = np.array([r[1] for r in rows])
    sig = np.array([r[0].obt_sigma_s for r in rows])
    z = err / sig
    print(f"  {label}: {err.size} events, error rms {1e3 * np.sqrt(np.mean(err**2)):.3f} ms, "
          f"max {1e3 * np.abs(err).max():.3f} ms; sigma median {1e3 * np.median(sig):.3f} ms; "
          f"|z| <= 3 in {100 * np.mean(np.abs(z) <= 3):.0f} %, rms z {np.sqrt(np.mean(z**2)):.2f}")


def main(days: float, seed: int, stress: bool, keep: pathlib.Path | None) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        run = keep or pathlib.Path(tmp) / "run"
        if not (run / "raw").exists():
            t0 = time.perf_counter()
            simulate(run, days, seed, scenario_path=CONFIG / "scenario_stress.yaml"
                     if stress else None, progress=False)
            print(f"  simulated {days:g} d in {time.perf_counter() - t0:.0f} s", flush=True)
        truth = load_truth(run)
        events = events_of(run, stress)
    rows = errors(events, truth)
    print(f"  {len(events)} events, {len(rows)} matched to the truth")
    q = np.array([r[0].obt_quality for r in rows])
    summary([r for r, b in zip(rows, q) if b == 0], "calibrated, tags on both sides")
    summary([r for r, b in zip(rows, q) if b == OBT_UNCALIBRATED],
            "uncalibrated delay, tags on both sides")
    summary([r for r, b in zip(rows, q) if b & OBT_IN_GAP and not b & OBT_UNCALIBRATED],
            "in a gap, calibrated")
    summary([r for r, b in zip(rows, q) if b & OBT_IN_GAP and b & OBT_UNCALIBRATED],
            "in a gap, uncalibrated")
    summary([r for r, b in zip(rows, q) if b & OBT_EXTRAPOLATED], "extrapolated")
    print(f"  no time: {int(np.sum((q & OBT_NO_TIME) != 0))}")
    for e, err in rows:
        if e.obt_quality & (OBT_IN_GAP | OBT_EXTRAPOLATED) or abs(err) > 3 * e.obt_sigma_s:
            print(f"    {e.kind:14s} orbit {e.orbit} quality {e.obt_quality:2d} error "
                  f"{1e3 * err:8.3f} ms sigma {1e3 * e.obt_sigma_s:8.3f} ms")


if __name__ == "__main__":
    args = sys.argv[1:]
    stress_run = "stress" in args
    args = [a for a in args if a != "stress"]
    main(float(args[0]) if args else 10.0, int(args[1]) if len(args) > 1 else 1, stress_run,
         pathlib.Path(args[2]) if len(args) > 2 else None)
