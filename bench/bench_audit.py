"""Issue 23's independent audit, rerun: four simulated cases through `hipcal simulate` and
`hipcal solve` (the timetag, orbit and clock nodes), each figure the issue names measured
against the truth with the project's accuracy module (hipcal_ros.accuracy: every format
counted, no window around the true breaks left out) and a few lines of its own here.

The cases (issue 23): ``june`` default 10 days from 1990-06-01 (seed 21: Goldstone hands over
only to Kourou); ``stress`` scenario_stress.yaml, 3 days (seed 22, over the 1990-01-01 leap
second; solved with timetag_stress.yaml's station table); ``leap`` default 3 days from
1990-12-30 (seed 23, over the 1991-01-01 leap second); ``march`` 6 days from 1990-03-10 in the
eclipse season with 30x the lock-in rate and random heater anomalies at 120 a year (seed 24).

Per case: Goldstone's share of formats calibrated by hand-overs (the tagged stream), bridged
by the clock and left stale (the corrected stream), and by export-times' delay source; the
share of formats whose emission UTC is off by more than the seed's 0.01 s (in both streams); the clock offset at the tagged
formats and at every untagged OBT of the spans within 1/2/3 sigma, rms z, max |z|; each true
heater break with the size found, its sigma and z; lock-in stretches found exactly / false;
the light time's largest error; hand-over delays within 1/2/3 sigma; apogee and eclipse
edge times against the truth (the eclipse truth is sim/shadow.py's, richer than the orbit
node's model: the edges' error is that model error); UTC(OBT) monotonic across each leap
second in the span. Then the figures pooled over the cases.

Usage: bench_audit.py [--keep DIR] [CASE ...]   (default: all four; DIR keeps each case's
simulation and solutions as DIR/CASE/{sim,sol} and reuses any already there; the
simulations take ~5 s a simulated day, the solves ~3 s a day)
"""
from __future__ import annotations

import argparse
import os
import pathlib
import subprocess
import sys
import tempfile
import time

import numpy as np
import yaml

REPO = pathlib.Path(__file__).resolve().parents[1]
CONFIG = REPO / "hipcal_ros" / "config"
NODES = ("timetag", "orbit", "clock")
#: the march case's scenario: lock-ins 30x the default's per (re)lock, random heater
#: anomalies at 120 a year (issue 23)
MARCH = {"ground": {"lockin_probability_per_lock":
                    {"ODW": 0.0, "PER": 0.0084, "KRU": 0.057, "GDS": 0.096}},
         "clock": {"heater_anomaly_rate_per_year": 120.0}}
CASES = {
    "june": dict(days=10, seed=21, start="1990-06-01"),
    "stress": dict(days=3, seed=22, scenario=CONFIG / "scenario_stress.yaml",
                   params=CONFIG / "timetag_stress.yaml"),
    "leap": dict(days=3, seed=23, start="1990-12-30"),
    "march": dict(days=6, seed=24, start="1990-03-10", overrides=MARCH),
}


def hipcal(log: pathlib.Path, *args) -> None:
    """One hipcal command of this tree; its output to ``log`` (an error raises)."""
    env = dict(os.environ, PYTHONPATH=str(REPO))
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as f:
        subprocess.run([sys.executable, "-m", "hipcal_ros.cli", *map(str, args)], check=True,
                       env=env, stdout=f, stderr=subprocess.STDOUT)


def run_case(name: str, case: dict, root: pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
    """Simulate and solve one case into root/name (reused where there)."""
    sim, sol = root / name / "sim", root / name / "sol"
    if not (sim / "raw").exists():
        args = ["simulate", "--days", case["days"], "--seed", case["seed"], "--out", sim,
                "--quiet"]
        if case.get("start"):
            args += ["--start", case["start"]]
        scenario = case.get("scenario")
        if case.get("overrides"):
            scenario = root / name / "scenario.yaml"
            scenario.parent.mkdir(parents=True, exist_ok=True)
            scenario.write_text(yaml.safe_dump(case["overrides"]))
        if scenario:
            args += ["--scenario", scenario]
        t0 = time.perf_counter()
        hipcal(root / name / "simulate.log", *args)
        print(f"  simulated {case['days']} d in {time.perf_counter() - t0:.0f} s", flush=True)
    if not sol.exists():
        args = ["solve", sim / "raw", "--out", sol, "--quiet"]
        for node in NODES:
            args += ["--node", node]
        if case.get("params"):
            args += ["--params", case["params"]]
        t0 = time.perf_counter()
        hipcal(root / name / "solve.log", *args)
        print(f"  solved ({', '.join(NODES)}) in {time.perf_counter() - t0:.0f} s", flush=True)
    return sim, sol


def fractions(z) -> str:
    z = np.abs(np.asarray(z, float))
    if not z.size:
        return "none"
    return ("/".join(f"{np.mean(z <= k) * 100:.1f}" for k in (1, 2, 3))
            + f" % within 1/2/3 sigma, rms z {np.sqrt(np.mean(z * z)):.2f}, max |z| "
            f"{z.max():.1f} (n {z.size})")


def measure(sim: pathlib.Path, sol: pathlib.Path) -> dict:
    """Every figure of one case (printed; returned for pooling)."""
    from hipcal_ros.accuracy import evaluate, read_solutions
    from hipcal_ros.blocks import FLAG_DELAY_BRIDGED, FLAG_DELAY_UNCALIBRATED
    from hipcal_ros.calibrations.clock.accuracy import BREAK_MATCH_S, latest_solutions
    from hipcal_ros.clock_model import ClockModel
    from hipcal_ros.convert import to_block
    from hipcal_ros.estimators.time_tagging import FLAG_REJECTED_OUTLIER
    from hipcal_ros.mission.constants import OBT_TICK_HZ
    from hipcal_ros.sim.truth_reader import load_truth
    from hipcal_ros.topics import (
        CLOCK_SOLUTION,
        CORRECTED_TIME,
        ORBIT_EVENTS,
        STATION_DELAYS,
        TAGGED_TIME,
    )

    truth = load_truth(sim / "truth")
    solutions = read_solutions(sol)
    _, figures = evaluate(sol, sim / "truth")
    tt = truth.time_tagging
    out: dict = {}

    def latest_of(topic):
        """The latest revision of each format of ``topic``: (fc, utc, light, flags, station)."""
        latest: dict[int, tuple] = {}
        for msg in solutions.get(topic, []):
            b = to_block(msg)
            for i, f in enumerate(b.format_counter.tolist()):
                if f not in latest or latest[f][-1] <= b.revision:
                    latest[f] = (float(b.utc_emit_s[i]), float(b.light_time_s[i]),
                                 int(b.flags[i]), str(b.station[i]), b.revision)
        fc = np.array(sorted(latest), dtype=np.int64)
        return (fc, np.array([latest[f][0] for f in fc]), np.array([latest[f][1] for f in fc]),
                np.array([latest[f][2] for f in fc], dtype=np.uint8),
                np.array([latest[f][3] for f in fc]))

    def above_10ms(fc, utc, flags):
        k = np.searchsorted(tt.format_counter, fc)
        known = (k < tt.format_counter.size) & (
            tt.format_counter[np.minimum(k, tt.format_counter.size - 1)] == fc)
        err = utc[known] - tt.utc_emit_s[k[known]]
        outlier = (flags[known] & FLAG_REJECTED_OUTLIER) != 0
        return known, err, int(np.sum(np.abs(err) > 0.01)), \
            int(np.sum((np.abs(err) > 0.01) & ~outlier))

    # the tagged stream (the time tagging's) and the corrected one (the clock's bridges in it;
    # a bag of before it: the corrected stream was the tagged one)
    tagged_topic = TAGGED_TIME if solutions.get(TAGGED_TIME) else CORRECTED_TIME
    tfc, tutc, _, tflags, tstation = latest_of(tagged_topic)
    fc, utc, light, flags, station = latest_of(CORRECTED_TIME)
    gds_t = tstation == "GDS"
    gds = station == "GDS"
    out["gds_formats"] = int(gds.sum())
    out["gds_calibrated"] = int((gds_t & ((tflags & FLAG_DELAY_UNCALIBRATED) == 0)).sum())
    out["gds_bridged"] = int((gds & ((flags & FLAG_DELAY_BRIDGED) != 0)).sum())
    out["gds_stale"] = int((gds & ((flags & FLAG_DELAY_UNCALIBRATED) != 0)).sum())
    src = figures.get("station delay sources", {})
    shares = ", ".join(f"{k.split('.')[-1]} {v * 100:.1f} %" for k, v in src.items()
                       if k.startswith("share.GDS.") and v > 0)
    n_gds = max(out["gds_formats"], 1)
    print(f"  Goldstone: {out['gds_formats']} formats; tagged: {out['gds_calibrated']} calibrated "
          f"by hand-overs ({out['gds_calibrated'] / n_gds * 100:.1f} %); corrected: "
          f"{out['gds_bridged']} bridged (bit 3, {out['gds_bridged'] / n_gds * 100:.1f} %), "
          f"{out['gds_stale']} stale (bit 2, {out['gds_stale'] / n_gds * 100:.1f} %); export-times' "
          f"delay sources {shares or '-'}")
    for name, (f_, u_, fl_) in (("tagged", (tfc, tutc, tflags)),
                                ("corrected", (fc, utc, flags))):
        known_, _, n10, n10_ok = above_10ms(f_, u_, fl_)
        if name == "corrected":
            known = known_
            k = np.searchsorted(tt.format_counter, fc)
            out["formats"] = int(known.sum())
            out["utc_above_10ms"], out["utc_above_10ms_not_outlier"] = n10, n10_ok
        print(f"  emission UTC error > 0.01 s in /hipcal/time/{name}: {n10} of {int(known_.sum())} "
              f"formats ({n10 / max(int(known_.sum()), 1) * 100:.2f} %; {n10_ok} not flagged as "
              "tag outliers)")
    lt_err = light[known] - tt.light_time_s[k[known]]
    out["light_time_max_error_s"] = float(np.max(np.abs(lt_err))) if lt_err.size else np.nan
    print(f"  light time: |error| max {out['light_time_max_error_s'] * 1e6:.2f} us")
    # clock: every tagged format and every untagged OBT (the accuracy module's yardsticks)
    c = figures.get("clock", {})
    for key, what in (("offset", "tagged formats"), ("untagged", "untagged OBT")):
        if f"{key}_n" in c:
            print(f"  clock offset at {what}: "
                  + "/".join(f"{c[f'{key}_within_{j}_sigma'] * 100:.1f}" for j in (1, 2, 3))
                  + f" % within 1/2/3 sigma, rms z {c[f'{key}_rms_z']:.2f}, max |z| "
                  f"{c[f'{key}_max_abs_z']:.1f} (n {int(c[f'{key}_n'])})")
            out[key] = {j: c[f"{key}_within_{j}_sigma"] for j in (1, 2, 3)}
            out[key].update(rms=c[f"{key}_rms_z"], max=c[f"{key}_max_abs_z"], n=c[f"{key}_n"])
    # heater breaks: each true one against the nearest found
    sols = [to_block(m) for m in solutions.get(CLOCK_SOLUTION, [])]
    best = latest_solutions(sols)
    found = [(b, s, e) for s_ in best.values() for b, s, e in
             zip(s_.break_obt_s, s_.break_size_s,
                 np.asarray(s_.break_size_sigma_s, float) if len(s_.break_size_sigma_s)
                 == len(s_.break_obt_s) else np.full(len(s_.break_obt_s), np.nan))]
    out["breaks"] = []
    for b, size in zip(truth.clock.break_obt_s, truth.clock.break_size_s):
        near = [f for f in found if abs(f[0] - b) < BREAK_MATCH_S]
        if near:
            fb, fs, fe = min(near, key=lambda f: abs(f[0] - b))
            z = (fs - size) / fe if fe > 0 else np.inf
            out["breaks"].append(z)
            print(f"  heater break at OBT {b:.0f} s: true {size * 1e3:+.3f} ms, found "
                  f"{fs * 1e3:+.3f} +- {fe * 1e3:.3f} ms, z {z:+.2f}")
        else:
            print(f"  heater break at OBT {b:.0f} s: true {size * 1e3:+.3f} ms, not found")
    print(f"  breaks: {int(c.get('breaks_true', 0))} true, {int(c.get('breaks_found', 0))} found, "
          f"{int(c.get('breaks_false', 0))} false")
    t = figures.get("time tagging", {})
    out["lockins"] = (int(t.get("lockins_injected", 0)), int(t.get("lockins_found", 0)),
                      int(t.get("lockins_false", 0)))
    print(f"  lock-ins: {out['lockins'][0]} injected, {out['lockins'][1]} found exactly, "
          f"{out['lockins'][2]} false")
    cals = [to_block(m) for m in solutions.get(STATION_DELAYS, [])]
    z = np.array([(c_.relative_delay_s - tt.relative_delay_s(c_.station, c_.reference_station,
                                                             c_.utc_s + 1.0)) / c_.sigma_s
                  for c_ in cals if c_.sigma_s > 0])
    out["handover_z"] = z
    print(f"  hand-over delays: {fractions(z)}")
    # orbit events: apogee and eclipse edges against the truth (signed: estimate - truth)
    events = [to_block(m) for m in solutions.get(ORBIT_EVENTS, [])]
    te = truth.orbit_events
    out["orbit"] = {}
    for kind in ("apogee", "perigee", "eclipse_entry", "eclipse_exit"):
        true = np.array([u for kk, u in zip(te.kind, te.utc_s) if kk == kind])
        est = np.array([e.utc_s for e in events if e.kind == kind])
        if not est.size or not true.size:
            continue
        d = np.array([e - true[np.argmin(np.abs(true - e))] for e in est])
        d = d[np.abs(d) < 600.0]                     # the same event (edges are minutes apart)
        out["orbit"][kind] = d
        print(f"  {kind}: {d.size} matched, estimate - truth mean {np.mean(d):+.3f} s, "
              f"min {d.min():+.3f}, max {d.max():+.3f} s")
    ex = figures.get("orbit events", {}).get("exposure_factor_max_rel_error")
    if ex is not None:
        print(f"  E_x (eq. 8.1) relative error max {ex:.2e}")
    # UTC(OBT) across each leap second of the span
    model = ClockModel(best.values())
    clock = truth.clock
    for leap in np.asarray(clock.leap_second_utc_s, float):
        j = np.searchsorted(clock.utc_s, leap)
        if not 0 < j < clock.utc_s.size:
            continue
        obt = float(np.interp(leap - 1.0, clock.utc_s, clock.obt_s))   # before the step
        ticks = np.round((obt + np.arange(-3000, 5000) * 1e-3) * OBT_TICK_HZ).astype(np.uint64)
        u, s, inside = model.utc_leap_s(ticks)
        ok = np.isfinite(u)
        mono = bool(np.all(np.diff(u[ok]) >= 0)) if ok.sum() > 1 else None
        out.setdefault("leap", []).append(mono)
        print(f"  leap second {leap:.0f}: UTC(OBT) on {ok.sum()} ticks at 1 ms "
              f"{'monotonic' if mono else 'NOT monotonic' if mono is False else 'not covered'}"
              f", {int(inside[ok].sum())} ticks flagged inside 23:59:60")
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--keep", type=pathlib.Path, help="keep (and reuse) the runs here")
    ap.add_argument("cases", nargs="*", help=f"cases to run (default all: {list(CASES)})")
    args = ap.parse_args(argv)
    names = args.cases or list(CASES)
    unknown = set(names) - set(CASES)
    if unknown:
        ap.error(f"unknown case(s) {sorted(unknown)}; choose from {list(CASES)}")
    print(f"bench_audit: load {os.getloadavg()[0]:.1f} {os.getloadavg()[1]:.1f} "
          f"{os.getloadavg()[2]:.1f}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or pathlib.Path(tmp)
        results = {}
        for name in names:
            case = CASES[name]
            print(f"{name}: {case['days']} d, seed {case['seed']}, start "
                  f"{case.get('start', 'the scenario')}"
                  + (f", {case['scenario'].name}" if case.get("scenario") else "")
                  + (f", overrides {case['overrides']}" if case.get("overrides") else ""),
                  flush=True)
            sim, sol = run_case(name, case, root)
            results[name] = measure(sim, sol)
    print("pooled over " + ", ".join(results) + ":")
    for key, what in (("offset", "clock offset at tagged formats"),
                      ("untagged", "clock offset at untagged OBT")):
        got = [r[key] for r in results.values() if key in r]
        if got:
            n = np.array([g["n"] for g in got])
            print(f"  {what}: " + "/".join(
                f"{np.sum([g[j] * g['n'] for g in got]) / n.sum() * 100:.1f}" for j in (1, 2, 3))
                + f" % within 1/2/3 sigma (n {int(n.sum())}), rms z per case "
                + " ".join(f"{g['rms']:.2f}" for g in got) + ", max |z| "
                + f"{max(g['max'] for g in got):.1f}")
    print(f"  hand-over delays: {fractions(np.concatenate([r['handover_z'] for r in results.values()]))}")
    breaks = [z for r in results.values() for z in r["breaks"]]
    if breaks:
        print(f"  heater breaks: {fractions(breaks)}")
    lock = np.sum([r["lockins"] for r in results.values()], axis=0)
    print(f"  lock-ins: {lock[0]} injected, {lock[1]} found exactly, {lock[2]} false")
    print(f"  light time |error| max {max(r['light_time_max_error_s'] for r in results.values()) * 1e6:.2f} us")
    for kind in ("apogee", "eclipse_entry", "eclipse_exit"):
        d = np.concatenate([r["orbit"].get(kind, np.zeros(0)) for r in results.values()])
        if d.size:
            print(f"  {kind}: {d.size}, estimate - truth mean {np.mean(d):+.3f} s, rms "
                  f"{np.sqrt(np.mean(d * d)):.3f} s, max |.| {np.abs(d).max():.3f} s")
    leaps = [m for r in results.values() for m in r.get("leap", [])]
    print(f"  UTC(OBT) monotonic at {sum(m is True for m in leaps)} of {len(leaps)} leap seconds")


if __name__ == "__main__":
    main()
