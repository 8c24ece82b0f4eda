"""`hipcal simulate` sequential against `--workers 2` (the attitude in a process of its own):
wall, each process's CPU per simulated day, and the least the full mission (1 230 days) could
take on two otherwise idle cores: the main process's CPU or half of all the CPU, whichever is
more (the worker's two threads, integration and the next chunk's preparation, share out).

Each run is its own process, the two in turn (sequential first), on the same span and seed;
the outputs are compared message by message (the bytes must be equal). On a shared machine the
wall times follow the load (printed): the per-process CPU is the figure to compare.

A short run adds its own start-up and its last chunk's tail to a few days' CPU (the worker's
spawn and imports alone are ~1 s); the mission's pace is the CPU of a day more. With SHORT
(days) each configuration also runs SHORT days, and the CPU per day of the difference is
printed per process (``marginal``; from any tree: it needs only the processes' rusage), and
the mission figure is made from it. Where the simulator reports its own CPU (summary["cpu"]),
the worker's threads (``prepare``: what of each chunk's state-independent part the main
process does not send, i.e. the nominal attitude and the torques; ``integrate``) and the main
process's chunk loop are printed per day as well.
Usage: bench_simulate_workers.py [DAYS] [SEED] [SHORT]
"""
import json
import os
import pathlib
import subprocess
import sys
import tempfile

MISSION_DAYS = 1230

#: runs `hipcal simulate` in this process and prints its own and its children's CPU
RUNNER = """
import json, resource, sys, time
from hipcal_ros.sim.run import simulate
if __name__ == "__main__":
    days, seed, workers, out = float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
    t0 = time.perf_counter()
    summary = simulate(out, days, seed, progress=False, workers=workers, chunk_days=1.0)
    me, kids = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    print(json.dumps({"wall": time.perf_counter() - t0, "main": me.ru_utime + me.ru_stime,
                      "cpu": summary.get("cpu", {}),
                      "worker": kids.ru_utime + kids.ru_stime,
                      "rss_main_mb": me.ru_maxrss / 1024, "rss_worker_mb": kids.ru_maxrss / 1024}))
"""


def run(days, seed, workers, out, runner):
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, str(runner), str(days), str(seed), str(workers), str(out)],
                          check=True, capture_output=True, text=True, env=env)
    return json.loads(done.stdout.strip().splitlines()[-1])


def messages(bag):
    from mcap.reader import make_reader
    out = []
    for f in sorted(pathlib.Path(bag).glob("*.mcap"), key=lambda f: int(f.stem.rsplit("_", 1)[1])):
        with open(f, "rb") as handle:
            out += [(c.topic, m.log_time, bytes(m.data))
                    for _, c, m in make_reader(handle).iter_messages(log_time_order=False)]
    return out


def mission_minutes(main_s_day, worker_s_day):
    """The least the mission could take on 2 idle cores: the main process's CPU or half of
    all the CPU, whichever is more, at these CPU s per day (the worker's per day too, since
    its integration thread alone could set the pace)."""
    pace = max(main_s_day, worker_s_day if worker_s_day else 0.0,
               (main_s_day + worker_s_day) / (2 if worker_s_day else 1))
    return MISSION_DAYS * pace / 60


def main(days=10.0, seed=1, short=0.0):
    print(f"load average before: {os.getloadavg()[0]:.1f}")
    spans = (days, short) if short else (days,)
    with tempfile.TemporaryDirectory() as tmp:
        runner = pathlib.Path(tmp) / "runner.py"
        runner.write_text(RUNNER)
        rows = {(w, d): run(d, seed, w, pathlib.Path(tmp) / f"w{w}_{d:g}", runner)
                for d in spans for w in (1, 2)}
        same = (messages(pathlib.Path(tmp) / f"w1_{days:g}" / "raw")
                == messages(pathlib.Path(tmp) / f"w2_{days:g}" / "raw"))
    for w in (1, 2):
        r = rows[(w, days)]
        print(f"  workers {w}: {r['wall']:6.1f} s wall ({r['wall'] / days:.2f} s/day), main "
              f"{r['main'] / days:.3f} s CPU/day, attitude worker {r['worker'] / days:.3f} s CPU/day, "
              f"peak RSS main {r['rss_main_mb']:.0f} MB, worker {r['rss_worker_mb']:.0f} MB; "
              f"mission on 2 idle cores >= {mission_minutes(r['main'] / days, r['worker'] / days):.0f} min")
        cpu = r.get("cpu") or {}
        if cpu.get("main"):
            line = (f"    in the chunks: main {cpu['main']['loop'] / days:.3f} s CPU/day "
                    f"(start-up {cpu['main']['start']:.2f} s)")
            if cpu.get("worker"):
                c = cpu["worker"]
                line += (f", worker {c['loop'] / days:.3f} s CPU/day (start-up {c['start']:.2f} s; "
                         f"threads: prepare {c['prepare'] / days:.3f}, integration "
                         f"{c['integrate'] / days:.3f} s/day)")
            print(line)
        if short:
            s = rows[(w, short)]
            main_d = (r["main"] - s["main"]) / (days - short)
            worker_d = (r["worker"] - s["worker"]) / (days - short)
            print(f"    marginal ({short:g} -> {days:g} days): main {main_d:.3f} s CPU/day, "
                  f"attitude worker {worker_d:.3f} s CPU/day; mission on 2 idle cores "
                  f">= {mission_minutes(main_d, worker_d):.0f} min")
    print(f"  same messages: {same}; load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main(*(float(a) for a in sys.argv[1:2]), *(int(a) for a in sys.argv[2:3]),
         *(float(a) for a in sys.argv[3:4]))
