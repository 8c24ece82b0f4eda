"""Soak (issue 24 item 6): `hipcal reprocess BAG --loop-for S --rate 1000 --record-raw`
through every node for S of wall time, then per loop: the raw messages replay published and
the recorder recorded, the solutions recorded per topic, each loop's solutions against the
first loop's (and the first against `hipcal solve` of the bag), and the RSS of every process
over the run.

    nice -n 5 .venv/bin/python bench/bench_soak.py [--minutes 60] [--rate 1000]
        [--bag RAW] [--single-process] [--keep DIR] [--json FILE]
    (default: bags/sample/raw, 0.9 days: ~78 s a loop at 1000x, ~45 loops in the hour)

A loop is a new run (`reprocess --loop`): new nodes, data time from the bag's start again,
so each loop's solutions must be the first loop's, message for message and byte for byte
per topic (the recorder writes canonical CDR). Without --single-process every node is a
process of its own, started anew each loop, and the reprocess process (domain, supervisor,
progress participant) lives through the run; with --single-process one process holds every
node through every loop (new nodes in the same process each loop), so a leak in any node's
code, rclpy or DDS accumulates there.

RSS: every process of the run's tree (psutil, every --sample-s, default 1 s), and each
process's own peak (VmHWM, /proc) as last sampled; at each loop's end (a new line in
loops.jsonl) every process's VmHWM is reset (/proc/PID/clear_refs 5), so that a process
living through the run has each loop's own peak, not only what a sample happened to catch.
Warm-up is the first loop or the first 10 % of the wall time, whichever is longer. "Flat" is
per process label over the loops after warm-up: the spread of its per-loop peak RSS,
(max - min) / min, within 5 %; for a process that lives through the run also the spread of
every RSS sample after warm-up and its drift (a straight line fitted to those samples: its
rise over that span, relative to their mean). The composed process (--single-process) does
every loop's work, so its RSS rises and falls within each loop: for it the per-loop peaks,
its RSS after each loop's nodes were freed (loops.jsonl rss_after_mb) and the drift must be
flat within 5 %, not every sample (LOOPING).
Also sampled: open file descriptors of the reprocess process and Fast DDS's shared-memory
files (/dev/shm/fastdds_*), which a leak across runs would grow.
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import threading
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

FLAT = 0.05
#: The composed process (--single-process) does every loop's work itself: its RSS rises and
#: falls within each loop (nodes made, the bag's data through them, nodes freed), so the
#: spread of all its samples is one loop's working set, not a trend; it is flat when its
#: per-loop peaks, its per-loop floors and its drift are.
LOOPING = {"pipeline"}
NOT_SOLUTIONS = ("/diagnostics", "/rosout", "/parameter_events")


def label_of(proc) -> str:
    """A process of the run by its role: ``reprocess`` or the node name it runs."""
    try:
        cmd = proc.cmdline()
    except Exception:   # gone between listing and reading
        return ""
    for arg in cmd:
        if arg.startswith("__node:="):
            return arg.split("=", 1)[1]
    if "hipcal_ros.cli" in cmd:
        return "reprocess"
    return os.path.basename(cmd[0]) if cmd else ""


def peak_rss(pid: int) -> int | None:
    """VmHWM of ``pid``, bytes (None: gone)."""
    try:
        for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


class Sampler:
    """RSS of every process under ``root`` every ``period`` s, until stopped."""

    def __init__(self, root: int, period: float, loops_file: pathlib.Path | None = None):
        import psutil
        self.root = psutil.Process(root)
        self.period = period
        #: loops.jsonl of the run: at each new line (a loop done) every process's peak
        #: (VmHWM) is reset, so that the next samples' VmHWM is that loop's own peak
        self.loops_file = loops_file
        self.resets: list[float] = []   # when the k-th loop's end was seen and peaks reset
        self.samples: list[tuple[float, int, str, int, int | None]] = []  # t, pid, label, rss, hwm
        self.fds: list[tuple[float, int]] = []
        self.shm: list[tuple[float, int]] = []
        self.labels: dict[int, str] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self):
        self._thread.start()

    def stop(self):
        self._stop.set()
        self._thread.join()

    def _run(self):
        while not self._stop.is_set():
            now = time.time()
            try:
                procs = [self.root, *self.root.children(recursive=True)]
                self.fds.append((now, self.root.num_fds()))
            except Exception:
                procs = []
            if self.loops_file is not None:
                self._reset_peaks_at_loop_end(procs, now)
            for p in procs:
                try:
                    rss = p.memory_info().rss
                except Exception:
                    continue
                if p.pid not in self.labels:
                    self.labels[p.pid] = label_of(p)
                self.samples.append((now, p.pid, self.labels[p.pid], rss, peak_rss(p.pid)))
            try:
                self.shm.append((now, sum(1 for f in os.listdir("/dev/shm")
                                          if f.startswith("fastdds"))))
            except OSError:
                pass
            self._stop.wait(self.period)


    def _reset_peaks_at_loop_end(self, procs, now: float) -> None:
        try:
            done = len(self.loops_file.read_text().splitlines())
        except OSError:
            return
        if done <= len(self.resets):
            return
        self.resets += [now] * (done - len(self.resets))
        for p in procs:
            try:   # "5": reset the peak RSS (proc(5), clear_refs)
                pathlib.Path(f"/proc/{p.pid}/clear_refs").write_text("5")
            except OSError:
                pass


def topic_messages(bag: pathlib.Path) -> dict[str, list[bytes]]:
    """topic -> the CDR bytes of its messages in the order the bag holds them."""
    from hipcal_ros.bag import BagReader
    out: dict[str, list[bytes]] = collections.defaultdict(list)
    reader = BagReader(bag)
    for m in reader.messages([t for t in reader.topics if t not in NOT_SOLUTIONS]):
        out[m.topic].append(bytes(m.data))
    return dict(out)


def topic_types(bag: pathlib.Path) -> dict[str, str]:
    from hipcal_ros.bag import BagReader
    return {t: info.type for t, info in BagReader(bag).topics.items()}


def differences(a: dict[str, list[bytes]], b: dict[str, list[bytes]], types: dict[str, str],
                topics) -> list[str]:
    """Per topic of ``topics``: how ``b`` differs from ``a`` (count, then the first message
    that differs and the fields that do)."""
    from hipcal_ros.shard import differing_fields
    found = []
    for topic in sorted(topics):
        xa, xb = a.get(topic, []), b.get(topic, [])
        if len(xa) != len(xb):
            found.append(f"{topic}: {len(xa)} message(s) against {len(xb)}")
            continue
        bad = [k for k, (da, db) in enumerate(zip(xa, xb)) if da != db]
        if bad:
            fields = differing_fields(types[topic], xa[bad[0]], xb[bad[0]])
            found.append(f"{topic}: {len(bad)} of {len(xa)} message(s) differ, the first "
                         f"(#{bad[0] + 1}) in {', '.join(fields) or 'its bytes'}")
    return found


def spread(values) -> float:
    values = [v for v in values if v]
    return (max(values) - min(values)) / min(values) if values else float("nan")


def drift(points: list[tuple[float, int]]) -> float:
    """Rise of a least-squares line through (t, rss) over the span, relative to the mean."""
    import numpy as np
    if len(points) < 3:
        return float("nan")
    t = np.array([p[0] for p in points])
    y = np.array([p[1] for p in points], dtype=float)
    slope = np.polyfit(t - t[0], y, 1)[0]
    return float(slope * (t[-1] - t[0]) / y.mean())


def analyse(bag: pathlib.Path, out: pathlib.Path, sampler: Sampler, reference: pathlib.Path,
            run_start: float, run_end: float) -> dict:
    from hipcal_ros.reprocess import loop_dir, read_loops
    loops = read_loops(out)
    raw_in = topic_messages(bag)
    raw_topics = set(raw_in)
    types = topic_types(loop_dir(out, 1)) if loops else {}
    first = topic_messages(loop_dir(out, 1)) if loops else {}
    solution_topics = sorted(t for t in first if t not in raw_topics)
    report: dict = {"bag": str(bag), "bag_messages": sum(len(v) for v in raw_in.values()),
                    "loops": [], "wall_s": run_end - run_start}
    ref = topic_messages(reference)
    ref_types = topic_types(reference)
    report["loop1_vs_solve"] = differences(ref, first, {**ref_types, **types},
                                           set(ref) | set(solution_topics))
    for entry in loops:
        k = entry["loop"]
        got = first if k == 1 else topic_messages(loop_dir(out, k))
        row = {**entry,
               "raw_recorded": {t: len(got.get(t, [])) for t in sorted(raw_topics)},
               "raw_lost": {t: len(raw_in[t]) - len(got.get(t, [])) for t in sorted(raw_topics)
                            if len(got.get(t, [])) != len(raw_in[t])},
               "raw_equal": all(got.get(t) == raw_in[t] for t in raw_topics),
               "solutions": {t: len(got.get(t, [])) for t in solution_topics},
               "vs_loop1": [] if k == 1 else differences(
                   first, got, types, set(first) | set(got))}
        report["loops"].append(row)
    # RSS: warm-up = the first loop or the first 10 % of the wall time, the longer
    warm_end = run_start + 0.1 * (run_end - run_start)
    if loops:
        warm_end = max(warm_end, loops[0]["started"] + loops[0]["wall_s"])
    after = [e for e in loops if e["started"] >= warm_end - 1e-6]
    by_label: dict[str, dict] = collections.defaultdict(lambda: {"pids": set(), "loop_peaks": {}})
    samples_by_pid: dict[int, list] = collections.defaultdict(list)
    for t, pid, label, rss, hwm in sampler.samples:
        samples_by_pid[pid].append((t, rss, hwm))
        by_label[label]["pids"].add(pid)
    resets = sampler.resets

    def reset_loop(t: float) -> int | None:
        """The loop whose own peak the VmHWM sampled at ``t`` is (peaks reset at each end)."""
        k = 1 + sum(1 for r in resets if r <= t)
        return k if k <= len(loops) else None

    rss_rows = {}
    for label, info in sorted(by_label.items()):
        per_loop: dict[int, int] = {}
        # the composed process's RSS after each loop's nodes were freed (loops.jsonl)
        floors: dict[int, int] = {e["loop"]: int(e["rss_after_mb"] * 2**20) for e in loops
                                  if label in LOOPING and e.get("rss_after_mb")}
        sampled: dict[int, int] = {}
        if len(info["pids"]) == 1 and resets:
            # a process of the whole run, its peak reset at each loop's end: each loop's own
            # peak (VmHWM), not only the largest RSS a sample happened to catch
            for t, rss, hwm in samples_by_pid[next(iter(info["pids"]))]:
                k = reset_loop(t)
                if k is None:
                    continue
                per_loop[k] = max(per_loop.get(k, 0), hwm or 0)
                sampled[k] = max(sampled.get(k, 0), rss)
        for pid in ([] if per_loop else info["pids"]):
            for t, rss, hwm in samples_by_pid[pid]:
                k = next((e["loop"] for e in loops
                          if e["started"] <= t < e["started"] + e["wall_s"] + 1.0), None)
                if k is None:
                    continue
                # a process of one loop: its own peak; a process of the whole run: the
                # largest RSS sampled in that loop
                value = rss if len(info["pids"]) == 1 else max(rss, hwm or 0)
                per_loop[k] = max(per_loop.get(k, 0), value)
        peaks_after = [per_loop[e["loop"]] for e in after if e["loop"] in per_loop]
        row = {"processes": len(info["pids"]), "loop_peak_mb": {
                   k: round(v / 2**20, 1) for k, v in sorted(per_loop.items())},
               "peak_spread_after_warmup": spread(peaks_after)}
        if floors:
            row["loop_floor_mb"] = {k: round(v / 2**20, 1) for k, v in sorted(floors.items())}
            row["floor_spread_after_warmup"] = spread(
                [floors[e["loop"]] for e in after if e["loop"] in floors])
        if sampled:
            row["loop_sampled_peak_mb"] = {k: round(v / 2**20, 1)
                                           for k, v in sorted(sampled.items())}
            row["sampled_peak_spread_after_warmup"] = spread(
                [sampled[e["loop"]] for e in after if e["loop"] in sampled])
        if len(info["pids"]) == 1:
            pid = next(iter(info["pids"]))
            pts = [(t, rss) for t, rss, _ in samples_by_pid[pid] if t >= warm_end]
            row["rss_spread_after_warmup"] = spread([r for _, r in pts])
            row["rss_drift_after_warmup"] = drift(pts)
            row["rss_first_last_mb"] = ([round(pts[0][1] / 2**20, 1), round(pts[-1][1] / 2**20, 1)]
                                        if pts else [])
            row["hwm_mb"] = round(max((h or 0) for _, _, h in samples_by_pid[pid]) / 2**20, 1)
        rss_rows[label] = row
    report["rss"] = rss_rows
    report["warmup_s"] = warm_end - run_start
    report["fds"] = [sampler.fds[0][1], max(f for _, f in sampler.fds),
                     sampler.fds[-1][1]] if sampler.fds else []
    report["shm_files"] = [sampler.shm[0][1], max(f for _, f in sampler.shm),
                           sampler.shm[-1][1]] if sampler.shm else []
    return report


def verdict(report: dict) -> list[str]:
    """What fails the soak (empty: it passed)."""
    bad = []
    loops = report["loops"]
    if not loops:
        return ["no loop ran"]
    for row in loops:
        if row["status"] != 0:
            bad.append(f"loop {row['loop']}: status {row['status']}")
        if row["replayed"] != report["bag_messages"]:
            bad.append(f"loop {row['loop']}: replayed {row['replayed']} of "
                       f"{report['bag_messages']}")
        if row["raw_lost"] or not row["raw_equal"]:
            bad.append(f"loop {row['loop']}: raw recorded {row['raw_recorded']}, lost "
                       f"{row['raw_lost']}")
        if row["solutions"] != loops[0]["solutions"]:
            bad.append(f"loop {row['loop']}: solution counts {row['solutions']}")
        bad += [f"loop {row['loop']}: {d}" for d in row["vs_loop1"]]
    bad += [f"loop 1 against solve: {d}" for d in report["loop1_vs_solve"]]
    for label, row in report["rss"].items():
        keys = ("peak_spread_after_warmup",) + (
            ("floor_spread_after_warmup", "rss_drift_after_warmup") if label in LOOPING
            else ("rss_spread_after_warmup",))
        for key in keys:
            value = row.get(key)
            if value is not None and value == value and abs(value) > FLAT:
                bad.append(f"{label}: {key} {value:.1%} > {FLAT:.0%}")
    return bad


def print_report(report: dict, args) -> None:
    loops = report["loops"]
    print(f"soak: {len(loops)} loop(s) of {args.bag} ({report['bag_messages']} messages) at "
          f"{args.rate}x in {report['wall_s'] / 60:.1f} min"
          f"{' (single process)' if args.single_process else ''}; warm-up "
          f"{report['warmup_s']:.0f} s")
    if loops:
        walls = [e["wall_s"] for e in loops]
        print(f"  loop wall: {min(walls):.1f}-{max(walls):.1f} s, replayed per loop: "
              f"{sorted({e['replayed'] for e in loops}, key=str)}, raw lost: "
              f"{sum(sum(e['raw_lost'].values()) for e in loops)}, solutions per loop "
              f"{sum(loops[0]['solutions'].values())} ({len(loops[0]['solutions'])} topics), "
              f"loops with a count unequal to loop 1: "
              f"{sum(e['solutions'] != loops[0]['solutions'] for e in loops)}, loops whose "
              f"solutions differ from loop 1: {sum(bool(e['vs_loop1']) for e in loops)}, loop 1 "
              f"against solve: {len(report['loop1_vs_solve'])} topic(s) differ")
    print(f"  {'process':<12} {'n':>3} {'peak MB per loop (first, min, max, last)':>44} "
          f"{'peak spread':>11} {'RSS spread':>10} {'drift':>7} {'floor spread':>12}")
    for label, row in report["rss"].items():
        peaks = list(row["loop_peak_mb"].values())
        text = (f"{peaks[0]:.1f}, {min(peaks):.1f}, {max(peaks):.1f}, {peaks[-1]:.1f}"
                if peaks else "-")
        rs = row.get("rss_spread_after_warmup")
        dr = row.get("rss_drift_after_warmup")
        fs = row.get("floor_spread_after_warmup")
        print(f"  {label:<12} {row['processes']:>3} {text:>44} "
              f"{row['peak_spread_after_warmup']:>11.1%} "
              f"{'' if rs is None else f'{rs:.1%}':>10} {'' if dr is None else f'{dr:+.1%}':>7}"
              f" {'' if fs is None else f'{fs:.1%}':>12}")
    for label, row in report["rss"].items():
        if label in LOOPING and row.get("loop_floor_mb"):
            floors = list(row["loop_floor_mb"].values())
            print(f"  {label}: RSS after each loop's nodes were freed, MB (first, min, max, "
                  f"last) {floors[0]:.1f}, {min(floors):.1f}, {max(floors):.1f}, "
                  f"{floors[-1]:.1f}")
        if label in LOOPING and row.get("loop_sampled_peak_mb"):
            caught = list(row["loop_sampled_peak_mb"].values())
            print(f"  {label}: largest RSS sampled per loop {min(caught):.1f}-{max(caught):.1f} "
                  f"MB (spread {row['sampled_peak_spread_after_warmup']:.1%}: a sample every "
                  f"{args.sample_s:g} s misses short peaks; the peak column is VmHWM, reset at "
                  "each loop's end)")
    print(f"  reprocess open fds (first, max, last): {report['fds']}; /dev/shm/fastdds* files: "
          f"{report['shm_files']}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bag", default=str(REPO / "bags" / "sample" / "raw"))
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--rate", default="1000")
    ap.add_argument("--single-process", action="store_true")
    ap.add_argument("--sample-s", type=float, default=1.0)
    ap.add_argument("--keep", help="write the loops' bags here (default: a temporary directory)")
    ap.add_argument("--json", help="write the report here")
    args = ap.parse_args()
    bag = pathlib.Path(args.bag)
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="hipcal-soak-"))
    out = pathlib.Path(args.keep) if args.keep else tmp / "loops"
    env = {**os.environ, "PYTHONPATH": str(REPO), "OPENBLAS_NUM_THREADS": "1"}
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    passed = False
    load_before = os.getloadavg()
    try:
        reference = tmp / "solve"
        subprocess.run([sys.executable, "-m", "hipcal_ros.cli", "solve", str(bag), "--out",
                        str(reference), "--quiet"], env=env, check=True)
        cmd = [sys.executable, "-m", "hipcal_ros.cli", "reprocess", str(bag), "--out", str(out),
               "--loop-for", str(args.minutes * 60), "--rate", args.rate, "--record-raw",
               "--quiet"] + (["--single-process"] if args.single_process else [])
        log = open(tmp / "reprocess.log", "w")
        run_start = time.time()
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
        sampler = Sampler(proc.pid, args.sample_s, out / "loops.jsonl")
        sampler.start()
        code = proc.wait()
        run_end = time.time()
        sampler.stop()
        log.close()
        report = analyse(bag, out, sampler, reference, run_start, run_end)
        report["status"] = code
        report["args"] = vars(args)
        report["load_before_after"] = [load_before, os.getloadavg()]
        print_report(report, args)
        bad = verdict(report) + ([f"reprocess exited {code}"] if code else [])
        report["failures"] = bad
        if args.json:
            pathlib.Path(args.json).write_text(json.dumps(report, indent=1, default=str))
        if bad:
            print("SOAK FAILED:\n  " + "\n  ".join(bad[:30]))
            print(f"  (kept: {tmp}, log {tmp / 'reprocess.log'})")
            return 1
        passed = True
        print("soak passed: every loop complete, nothing lost, every loop's solutions equal "
              f"to loop 1's, RSS flat within {FLAT:.0%} after warm-up")
        return 0
    finally:
        if passed and not os.environ.get("HIPCAL_SOAK_KEEP_TMP"):
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    code = main()
    if code:   # (run_all.py runs the next script after a pass)
        sys.exit(code)
