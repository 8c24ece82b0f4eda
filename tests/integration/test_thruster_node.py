"""The thruster node over real DDS (issue 21): replay plays the sample bag's attitude, firings
and ops reports with the orbit node's events and the gyro node's de-storages (written here
from the simulator's de-storage times, a revision among them: the gyro node is not in this
run) to ``hipcal-thruster``; what it publishes is what ``hipcal solve`` gives on the same bag
(latest revision of each window), read back by rosbags."""
import csv

import numpy as np
import pytest
import yaml
from hipcal_msgs.msg import FiringBlock as FiringBlockMsg
from rosbags.highlevel import AnyReader

from helpers.rosbags_copy import write_rosbags_copy
from helpers.rosproc import REPO, finish, start_node
from helpers.rosproc import hipcal_ok as run
from hipcal_ros.bag import BagReader, BagWriter, cdr
from hipcal_ros.topics import (
    ATTITUDE,
    BY_NAME,
    GYRO_DESTORAGE,
    OPS_EVENTS,
    ORBIT_EVENTS,
    THRUSTER_CALIBRATION,
    THRUSTER_FIRINGS,
    THRUSTER_FIRINGS_RAW,
)

SAMPLE = REPO / "bags" / "sample"
INPUTS = [ATTITUDE, THRUSTER_FIRINGS_RAW, OPS_EVENTS, ORBIT_EVENTS, GYRO_DESTORAGE]




def destorages(sample):
    """GyroDestorage fields of the simulator's de-storages (its four times on OBT), and a
    revision of the last one a second later."""
    gy = yaml.safe_load((sample / "truth" / "scenario.yaml").read_text())["scenario"]["gyros"]
    fired = list(csv.DictReader(open(sample / "truth" / "firings.csv")))
    utc_f = np.array([float(r["utc_s"]) for r in fired])
    obt_f = np.array([float(r["frame_obt_ticks"]) for r in fired])
    spin, run_s = gy["destorage_spin_s"], gy["destorage_run_s"]
    out = []
    for row in csv.DictReader(open(sample / "truth" / "events.csv")):
        if row["kind"] != "gyro_destorage":
            continue
        u = float(row["utc_s"])
        t = [int(np.interp(u + dt, utc_f, obt_f))
             for dt in (0.0, spin, spin + run_s, 2 * spin + run_s)]
        out.append((u, dict(gyro_id=int(row["gyro_id"]), spin_up_start_obt_ticks=t[0],
                            spin_up_end_obt_ticks=t[1], spin_down_start_obt_ticks=t[2],
                            spin_down_end_obt_ticks=t[3], sigma_s=0.5, revision=0)))
    u, last = out[-1]
    out.append((u + 1.0, dict(last, spin_down_end_obt_ticks=last["spin_down_end_obt_ticks"]
                              + 230400, revision=1)))
    return out


def messages(bag, topic):
    with AnyReader([bag]) as reader:
        wanted = [c for c in reader.connections if c.topic == topic]
        return [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(wanted)]


def latest(cals):
    best = {}
    for c in cals:
        key = (c.first_orbit, c.last_orbit, c.header.stamp.sec, c.header.stamp.nanosec)
        if key not in best or c.revision >= best[key].revision:
            best[key] = c
    return [best[k] for k in sorted(best)]


def fields(msg):
    return {k: np.asarray(getattr(msg, k)).tolist() for k in (
        "first_orbit", "last_orbit", "n_firings", "gain_rad_s_per_unit", "zero_point_units",
        "sigma_zero_point_units", "torque_nm", "cross_coupling_plus_z", "quality")}


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp("thruster_dds")
    run("solve", SAMPLE / "raw", "--out", root / "orbit", "--node", "timetag", "--node", "orbit")
    inputs = root / "inputs"
    writer = BagWriter(inputs)
    for topic in INPUTS:
        writer.add_topic(topic, BY_NAME[topic].type, [BY_NAME[topic].qos])
    records = [(m.log_time_ns, m.topic, m.data) for m in BagReader(SAMPLE / "raw").messages(
        INPUTS[:3])]
    records += [(m.log_time_ns, m.topic, m.data) for m in BagReader(root / "orbit").messages(
        [ORBIT_EVENTS])]
    for k, (utc, f) in enumerate(destorages(SAMPLE)):
        # the gyro node publishes a de-storage once its gyro's readings are past it
        ns = int((utc + 4000.0) * 1e9) + k
        records.append((ns, GYRO_DESTORAGE, cdr.encode(BY_NAME[GYRO_DESTORAGE].type,
                                                       stamp_ns=ns, **f)))
    for ns, topic, data in sorted(records, key=lambda r: r[0]):
        writer.write(topic, data, ns)
    writer.close()
    run("solve", inputs, "--out", root / "solve", "--node", "thruster")
    return root


def test_node_over_dds_publishes_what_solve_gives(bags):
    out = bags / "dds"
    recorder = start_node(
        "recorder", "-p", f"output:={out}",
        "-p", f"topics:=[{THRUSTER_CALIBRATION},{THRUSTER_FIRINGS}]",
        "-p", f"flow_topics:=[{THRUSTER_CALIBRATION},{THRUSTER_FIRINGS}]",
        "-p", "expect_producers:=[/thruster]", "-p", "exit_when_inputs_end:=true")
    node = start_node("thruster", "-p", "expect_consumers:=[/recorder]")
    replay = start_node("replay", "-p", f"bag:={bags / 'inputs'}",
                        "-p", f"topics:=[{','.join(INPUTS)}]", "-p", "expect_consumers:=[/thruster]")
    try:
        log, code = finish(node, 120)
        assert code == 0, log
        assert "every input has ended" in log
        rlog, rcode = finish(recorder, 60)
        assert rcode == 0, rlog
        cals, fires = messages(out, THRUSTER_CALIBRATION), messages(out, THRUSTER_FIRINGS)
        solve_cals = messages(bags / "solve", THRUSTER_CALIBRATION)
        solve_fires = messages(bags / "solve", THRUSTER_FIRINGS)
        assert solve_cals and [fields(c) for c in latest(cals)] == \
            [fields(c) for c in latest(solve_cals)]
        got = np.concatenate([np.asarray(f.obt_ticks) for f in fires])
        want = np.concatenate([np.asarray(f.obt_ticks) for f in solve_fires])
        np.testing.assert_array_equal(got, want)
        # the de-storages' spin-ups and spin-downs came in as artificial firings
        thr = np.concatenate([np.asarray(f.thruster) for f in fires])
        flags = np.concatenate([np.asarray(f.flags) for f in fires])
        assert np.count_nonzero(thr == 255) == 4
        assert np.all(flags[thr == 255] & FiringBlockMsg.FLAG_ARTIFICIAL)
    finally:
        for proc in (replay, node, recorder):
            if proc.poll() is None:
                proc.send_signal(2)
        for proc in (replay, node, recorder):
            finish(proc, 30)


def test_a_bag_rosbags_wrote_from_the_contract_gives_the_same_calibration(tmp_path):
    # issue 21: the same on a bag another tool wrote with only the contract's fields (the
    # thruster node's inputs come from the raw attitude, firings, ops events and the orbit
    # and gyro nodes, all in the chain)
    copy = tmp_path / "rosbags_copy"
    write_rosbags_copy(SAMPLE / "raw", copy, gyro=True, thrusters=True)
    nodes = ("--node", "orbit", "--node", "timetag", "--node", "gyro", "--node", "thruster")
    run("solve", SAMPLE / "raw", "--out", tmp_path / "ours", *nodes)
    run("solve", copy, "--out", tmp_path / "theirs", *nodes)
    ours = messages(tmp_path / "ours", THRUSTER_CALIBRATION)
    theirs = messages(tmp_path / "theirs", THRUSTER_CALIBRATION)
    assert any(np.isfinite(c.zero_point_units).all() for c in ours)   # numbers, not only NaN
    assert [fields(c) for c in latest(theirs)] == [fields(c) for c in latest(ours)]
    for name in ("obt_ticks", "dwx_rad_s", "dwy_rad_s", "dwz_rad_s", "flags"):
        got = np.concatenate([np.asarray(getattr(f, name))
                              for f in messages(tmp_path / "theirs", THRUSTER_FIRINGS)])
        want = np.concatenate([np.asarray(getattr(f, name))
                               for f in messages(tmp_path / "ours", THRUSTER_FIRINGS)])
        np.testing.assert_array_equal(got, want, err_msg=name)
