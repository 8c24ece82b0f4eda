"""What the benchmarks share: the bag to measure (the command line's, or one simulated here)."""
import pathlib
import subprocess
import sys
import time


def bag_from_argv(tmp: pathlib.Path, days: float = 10.0) -> pathlib.Path:
    """The bag named on the command line, else a ``days``-day bag simulated (seed 1) in tmp."""
    if len(sys.argv) > 1:
        return pathlib.Path(sys.argv[1])
    subprocess.run([sys.executable, "-m", "hipcal_ros.cli", "simulate", "--days", f"{days:g}",
                    "--seed", "1", "--out", str(tmp / "sim"), "--quiet"], check=True,
                   stdout=subprocess.DEVNULL)
    return tmp / "sim" / "raw"


def cpu(fn, repeat: int) -> list[float]:
    """The process CPU seconds of each of ``repeat`` calls of ``fn``."""
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return times


def cpu_by_part(parts, run, qualified: bool = False) -> tuple[float, dict[str, float]]:
    """One ``run()`` with each (owner, name) of ``parts`` wrapped to add up its CPU: the total
    and the seconds per part, named ``name`` (``module.name`` when ``qualified``)."""
    spent: dict[str, float] = {}
    saved = []
    for owner, name in parts:
        original = getattr(owner, name)
        saved.append((owner, name, original))
        label = f"{getattr(owner, '__name__', '').split('.')[-1]}.{name}" if qualified else name

        def timed(*args, _f=original, _n=label, **kwargs):
            t0 = time.process_time()
            try:
                return _f(*args, **kwargs)
            finally:
                spent[_n] = spent.get(_n, 0.0) + time.process_time() - t0
        setattr(owner, name, timed)
    try:
        t0 = time.process_time()
        run()
        total = time.process_time() - t0
    finally:
        for owner, name, original in saved:
            setattr(owner, name, original)
    return total, spent


def stage_inputs(stage_cls, bag: pathlib.Path, out: pathlib.Path, nodes: list[str]) -> list:
    """Every (topic, block) that ``stage_cls`` is given in a `hipcal solve` of ``nodes`` on
    ``bag`` (solutions into ``out``), recorded to replay the stage alone."""
    from hipcal_ros.solve import solve
    seen: list = []
    original = stage_cls.on_block

    def on_block(self, topic, block):
        seen.append((topic, block))
        return original(self, topic, block)
    stage_cls.on_block = on_block
    try:
        if solve(bag, out, nodes=nodes, progress=False, log=lambda m: None):
            raise SystemExit("hipcal solve failed")
    finally:
        stage_cls.on_block = original
    return seen
