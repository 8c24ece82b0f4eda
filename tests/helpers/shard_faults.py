"""A shard task that fails once (a real exception in a real dask worker), then runs the real
shard: what `hipcal solve --workers` must retry and report."""
import pathlib

from hipcal_ros.shard import run_shard


def fail_once(bags, shard, params, nodes, bag, *, marker_dir: str, index: int):
    """Shard ``index`` raises on its first try (a marker file in ``marker_dir`` remembers it
    across worker processes); every other call is :func:`run_shard`."""
    if shard is not None and shard.index == index:
        marker = pathlib.Path(marker_dir) / f"shard{index}.failed"
        if not marker.exists():
            marker.touch()
            raise RuntimeError(f"shard {index}: injected failure")
    return run_shard(bags, shard, params, nodes, bag)
