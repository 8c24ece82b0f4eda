"""`hipcal solve` when a stage's flush fails (the s32 mission: the gyro stage's last fit could
not allocate 667 GiB): counted and logged as the nodes do (estimator_error.flush), the other
stages flushed and the bag closed, never a traceback and a torn file."""
import pathlib

from rosbags.highlevel import AnyReader

from hipcal_ros.calibrations.gyro.stage import GyroStage
from hipcal_ros.solve import solve

SAMPLE = pathlib.Path(__file__).resolve().parents[2] / "bags" / "sample" / "raw"


def test_a_failing_flush_is_counted_and_the_bag_closed(tmp_path, monkeypatch):
    def fail(self):
        raise MemoryError("Unable to allocate 667. GiB for an array")
    monkeypatch.setattr(GyroStage, "on_end", fail)
    lines: list[str] = []
    code = solve(SAMPLE, tmp_path / "out", nodes=["orbit", "gyro"], progress=False,
                 log=lines.append)
    assert code == 0, lines
    assert any("gyro: rejected (estimator_error.flush): MemoryError: Unable to allocate" in line
               for line in lines), lines
    with AnyReader([tmp_path / "out"]) as reader:       # closed: an independent reader reads it
        topics = {c.topic: c.msgcount for c in reader.connections}
    assert topics["/hipcal/orbit/events"] > 0           # the stage before it flushed and wrote
