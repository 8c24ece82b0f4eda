"""`hipcal solve --workers` against the sequential `hipcal solve`, every stage chained: a
simulated archive (default 6 days, seed 3, one bag per day) solved sequentially from its
single bag, then in shards (default 2 days) on a dask LocalCluster (default 2 workers) with
the stages' own reach; every solution compared field for field, the wall times and their
ratio printed.

    .venv/bin/python bench/bench_shard.py [DAYS] [SEED] [SHARD_DAYS] [WORKERS]
"""
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from hipcal_ros.archive import split_bag  # noqa: E402
from hipcal_ros.bag import BagReader  # noqa: E402
from hipcal_ros.shard import compare_messages, solve_sharded, summary  # noqa: E402
from hipcal_ros.sim.run import simulate  # noqa: E402
from hipcal_ros.solve import solve  # noqa: E402


def messages(bag):
    return [(m.topic, m.type, m.log_time_ns, bytes(m.data)) for m in BagReader(bag).messages()]


def main() -> int:
    days = float(sys.argv[1]) if len(sys.argv) > 1 else 6.0
    seed = int(sys.argv[2]) if len(sys.argv) > 2 else 3
    shard_days = float(sys.argv[3]) if len(sys.argv) > 3 else 2.0
    workers = int(sys.argv[4]) if len(sys.argv) > 4 else 2
    with tempfile.TemporaryDirectory(prefix="bench-shard-") as tmp:
        root = Path(tmp)
        t0 = time.monotonic()
        simulate(root / "sim", days, seed, progress=False)
        parts = split_bag(root / "sim" / "raw", root / "days", 1.0)
        print(f"  simulated {days:g} d (seed {seed}) in {time.monotonic() - t0:.1f} s, "
              f"{len(parts)} day bags")
        t0 = time.monotonic()
        assert solve(root / "sim" / "raw", root / "sequential", progress=False,
                     log=lambda m: None) == 0
        seq_s = time.monotonic() - t0
        lines: list[str] = []
        t0 = time.monotonic()
        status = solve_sharded([str(root / "days")], root / "sharded", workers=workers,
                               shard_days=shard_days, progress=False, log=lines.append)
        shard_s = time.monotonic() - t0
        for line in lines:
            print(f"  | {line[:200]}")
        if status:
            print(f"  sharded run exited {status}")
            return 1
        seq, merged = messages(root / "sequential"), messages(root / "sharded")
        found = compare_messages(seq, merged, "sequential", "sharded")
        print(f"  sequential solve {seq_s:.1f} s; sharded ({workers} workers, {shard_days:g}-day "
              f"shards) {shard_s:.1f} s: speed-up {seq_s / shard_s:.2f}x")
        print(f"  {len(seq)} sequential solutions, {len(merged)} merged; differing: {len(found)}")
        for line in summary(found):
            print(f"    {line}")
        return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
