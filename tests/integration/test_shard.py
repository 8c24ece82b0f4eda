"""`hipcal solve ARCHIVE --workers N`: a 6-day archive (one bag per day) cut into 3 shards of
2 days, solved on a dask LocalCluster of 2 worker processes and merged, equals the sequential
`hipcal solve` of the single bag field for field, though a shard reads only part of the
archive; a failed shard is retried and reported; the merged bag carries the shard plan."""
import functools
import json
import pathlib

import cloudpickle
import pytest
import yaml
from rosbags.highlevel import AnyReader

import helpers.shard_faults
from hipcal_ros.archive import split_bag
from hipcal_ros.bag import BagReader
from hipcal_ros.shard import compare_messages, solve_sharded, stage_reach_s
from hipcal_ros.solve import solve

DAYS, SEED = 6.0, 3
# the stages solved: all six read the whole 6 days in every shard (their look-back is over 5
# days), which bench/bench_shard.py runs; these three read part of it
NODES = ["orbit", "timetag", "clock"]


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    """A 6-day simulation (once for the module), as one bag and as an archive of day bags,
    with the sequential solve of the single bag."""
    from hipcal_ros.sim.run import simulate
    root = tmp_path_factory.mktemp("archive")
    simulate(root / "sim", DAYS, SEED, progress=False)
    parts = split_bag(root / "sim" / "raw", root / "days", 1.0)
    assert len(parts) >= 6
    assert solve(root / "sim" / "raw", root / "sequential", nodes=NODES, progress=False,
                 log=lambda m: None) == 0
    return root


def messages(bag):
    return [(m.topic, m.type, m.log_time_ns, bytes(m.data)) for m in BagReader(bag).messages()]


def plan_of(bag):
    meta = yaml.safe_load((pathlib.Path(bag) / "metadata.yaml").read_text())
    return json.loads(meta["rosbag2_bagfile_information"]["custom_data"]["hipcal_shard_plan"])


def test_sharded_solve_equals_the_sequential_solve_and_retries_a_failed_shard(archive,
                                                                              tmp_path):
    """Orbit and clock in shards (the time tagging over the whole archive first): with their
    own look-back (41.3 h) and 12 h of look-ahead, plus 6 h each side to cross-check, the
    middle shard reads 4.7 of the 6 days, and the merged bag is the sequential one; shard 1
    fails once in its worker and is retried."""
    cloudpickle.register_pickle_by_value(helpers.shard_faults)   # workers lack tests/ on path
    task = functools.partial(helpers.shard_faults.fail_once, marker_dir=str(tmp_path), index=1)
    lines = []
    out = tmp_path / "sharded"
    assert solve_sharded([str(archive / "days")], out, workers=2, shard_days=2.0,
                         look_ahead_h=12.0, cross_check_h=6.0, nodes=NODES, progress=False,
                         task=task, log=lines.append) == 0, "\n".join(lines)
    log = "\n".join(lines)
    assert "shard 1 failed (RuntimeError: shard 1: injected failure); retry 1 of 2" in log
    assert "cross-check: every solution within 6 h of each cut the same in both neighbours" \
        in log
    sequential, merged = messages(archive / "sequential"), messages(out)
    assert compare_messages(sequential, merged, "sequential", "sharded") == []
    assert len(merged) == len(sequential) > 2000
    with AnyReader([out]) as reader:    # an independent reader sees the same bag
        assert sum(c.msgcount for c in reader.connections) == len(sequential)
    plan = plan_of(out)
    assert len(plan["shards"]) == 3 and plan["shard_s"] == 2 * 86400.0
    assert plan["whole_archive_stages"] == ["timetag"]
    assert plan["sharded_stages"] == ["orbit", "clock"]
    assert plan["look_back_s"] == (38_400 + 43_200) + (38_400 + 28_800)
    middle = plan["shards"][1]
    read_days = (middle["read_end_ns"] - middle["read_start_ns"]) / 86400e9
    assert read_days == pytest.approx(2.0 + (plan["look_back_s"] / 3600 + 12 + 2 * 6) / 24)
    assert read_days < 5.0


def test_a_reach_too_short_is_named_by_the_cross_check(archive, tmp_path):
    """With 2 h of look-back and look-ahead the neighbours disagree near the cuts: the merge
    names each solution (topic, data time, orbit, fields) and exits 1; the bag is written,
    its plan counting the differences."""
    lines = []
    out = tmp_path / "sharded"
    assert solve_sharded([str(archive / "days")], out, workers=2, shard_days=2.0,
                         look_back_h=2.0, look_ahead_h=2.0, cross_check_h=6.0, nodes=NODES,
                         progress=False, log=lines.append) == 1
    named = [line for line in lines if line.startswith("cross-check: /hipcal/")
             and "(orbit " in line and " differ in " in line]
    assert named, "\n".join(lines)
    assert any("solution(s) differ between neighbouring shards" in line for line in lines)
    assert plan_of(out)["cross_check_differences"] > 0


def test_the_default_reach_covers_each_stage_and_its_inputs():
    """The look-back adds along the chain, per topic: the thruster's takes the orbit events'
    and the gyro's de-storages' (their orbit's window, not the gyro calibrations' history);
    the torque's the thruster's, not the gyro calibrations' it reads as progress only
    (numbers from the stages' default parameters)."""
    from hipcal_ros.estimators.base import config_from
    from hipcal_ros.solve import stage_classes
    stages = {cls.name: cls(config_from(cls.Config, {})) for cls in stage_classes()}
    back_orbit, ahead_orbit = stage_reach_s([stages["orbit"]])
    back_clock, ahead_clock = stage_reach_s([stages["orbit"], stages["clock"]])
    assert back_orbit == 38_400 + 43_200 and ahead_orbit == 43_200
    assert back_clock == back_orbit + 38_400 + 28_800
    assert ahead_clock == ahead_orbit + 28_800 + 600 + 86_400
    orbit, day = 38_400, 86_400
    destorage = back_orbit + orbit + 7_200
    thruster = 6 * orbit + 21_600 + destorage
    assert stage_reach_s([stages[n] for n in ("orbit", "gyro", "thruster")])[0] \
        == back_orbit + 13 * orbit + 7_200          # the gyro's trend leads
    no_gyro_history = [stages[n] for n in ("orbit", "clock", "gyro", "thruster", "torque")]
    for s in no_gyro_history:   # the torque's own reach: the gyro's outputs but de-storages
        s.outputs = tuple(t for t in s.outputs if s.name != "gyro" or "destorage" in t)
    back, ahead = stage_reach_s(no_gyro_history)
    assert back == orbit + thruster
    assert ahead == (600 + day) + (21_600 + 600 + 2 * day) + (7_200 + 600 + day) + 43_200
