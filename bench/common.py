"""What the benchmarks share: the bag to measure (the command line's, or one simulated here)."""
import pathlib
import subprocess
import sys


def bag_from_argv(tmp: pathlib.Path, days: float = 10.0) -> pathlib.Path:
    """The bag named on the command line, else a ``days``-day bag simulated (seed 1) in tmp."""
    if len(sys.argv) > 1:
        return pathlib.Path(sys.argv[1])
    subprocess.run([sys.executable, "-m", "hipcal_ros.cli", "simulate", "--days", f"{days:g}",
                    "--seed", "1", "--out", str(tmp / "sim"), "--quiet"], check=True,
                   stdout=subprocess.DEVNULL)
    return tmp / "sim" / "raw"
