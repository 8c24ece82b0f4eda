"""The orbit node over real DDS: events on the sample bag against the simulator's truth and
against the accumulator run on the bag without ROS; a malformed block is a counted
rejection, not a dead node."""
import csv

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from hipcal_msgs.msg import EphemerisBlock, OrbitEvent
from rosbags.highlevel import AnyReader

from helpers.rosbags_copy import write_rosbags_copy
from helpers.rosproc import SAMPLE, Spinner, finish, hipcal, start_node, wait_until
from hipcal_ros.bag import BagReader
from hipcal_ros.convert import to_block
from hipcal_ros.estimators.orbit_events import OrbitAccumulator
from hipcal_ros.mission.constants import OBT_TICK_HZ
from hipcal_ros.nodes import qos

TRUTH = SAMPLE.parent / "truth"


def test_orbit_events_of_the_sample_bag_match_the_truth_and_the_bag_alone(tmp_path):
    out = tmp_path / "solutions"
    # the orbit node times its events by the time tagging's corrected times
    log, code = hipcal("reprocess", SAMPLE, "--out", out, "--node", "timetag", "--node",
                       "orbit", "--quiet")
    assert code == 0, log
    with AnyReader([out]) as reader:
        events = [reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                  if c.topic == "/hipcal/orbit/events"]
    # the same accumulator on the bag, no DDS, numbering as the node does by default (the
    # mission's orbit numbers)
    acc = OrbitAccumulator()
    direct = []
    for _, msg in BagReader(SAMPLE).decoded(["/hipparcos/orbit/ephemeris"]):
        direct += acc.add(to_block(msg))[0]
    direct += acc.flush()
    assert [(e.orbit, e.kind, e.utc_s, e.altitude_m, e.exposure_factor) for e in events] == \
        [(d.orbit, d.kind, d.utc_s, d.altitude_m, d.exposure_factor) for d in direct]
    with open(TRUTH / "orbits.csv") as f:
        truth = list(csv.DictReader(f))
    apogees = [e for e in events if e.kind == "apogee"]
    perigees = [e for e in events if e.kind == "perigee"]
    # the mission's numbers, apogees since launch: the truth's (orbits.csv), one per apogee
    true_number = {round(float(t["apogee_utc_s"])): int(t["orbit"]) for t in truth}
    assert len(apogees) >= 2
    assert [a.orbit for a in apogees] == [true_number[min(true_number, key=lambda s: abs(
        s - a.utc_s))] for a in apogees]
    assert [a.orbit for a in apogees] == list(range(apogees[0].orbit,
                                                    apogees[0].orbit + len(apogees)))
    true_apogees = np.array([float(t["apogee_utc_s"]) for t in truth])
    true_perigees = np.array([float(t["perigee_utc_s"]) for t in truth])
    for e in apogees:
        assert np.min(np.abs(true_apogees - e.utc_s)) < 0.1
    for e in perigees:
        assert np.min(np.abs(true_perigees - e.utc_s)) < 0.1
    # OBT: within 3 sigma of the truth's (whose table gives UTC to the ms: 0.5 ms more)
    with open(TRUTH / "orbit_events.csv") as f:
        true_events = list(csv.DictReader(f))
    for e in events:
        row = min((r for r in true_events if r["kind"] == e.kind),
                  key=lambda r: abs(float(r["utc_s"]) - e.utc_s))
        true_ticks = int(row["obt_ticks"]) + (e.utc_s - float(row["utc_s"])) * OBT_TICK_HZ
        assert e.obt_quality & OrbitEvent.OBT_NO_TIME == 0
        assert abs(e.obt_ticks - true_ticks) / OBT_TICK_HZ <= 3 * e.obt_sigma_s + 5e-4, e
    heights = {round(float(t["perigee_utc_s"])): float(t["perigee_height_m"]) for t in truth}
    for e in perigees:
        nearest = min(heights, key=lambda t: abs(t - e.utc_s))
        # the truth table gives each orbit's perigee height at the orbit's apogee epoch; the
        # height swings with the perigee's local time by ~0.4 km/orbit, so half an orbit
        # apart they differ by a few hundred metres (the node's own accuracy is the unit test's)
        assert abs(heights[nearest] - e.altitude_m) < 400.0


def test_a_malformed_block_is_counted_and_the_node_goes_on(tmp_path):
    spinner = Spinner()
    try:
        status = []
        spinner.node.create_subscription(
            DiagnosticArray, "/diagnostics",
            lambda m: status.extend(s for s in m.status if s.name == "/orbit"), 10)
        pub = spinner.node.create_publisher(EphemerisBlock, "/hipparcos/orbit/ephemeris",
                                            qos.RAW)
        node = start_node("orbit")
        assert wait_until(lambda: pub.get_subscription_count() >= 1, 60)
        bad = EphemerisBlock(utc_s=[1.0, 2.0], x_m=[1.0], y_m=[1.0, 2.0], z_m=[1.0, 2.0],
                             vx_m_s=[1.0, 2.0], vy_m_s=[1.0, 2.0], vz_m_s=[1.0, 2.0])
        good = next(iter(BagReader(SAMPLE).decoded(["/hipparcos/orbit/ephemeris"])))[1]
        pub.publish(bad)
        pub.publish(good)

        def values():
            return {kv.key: kv.value for kv in status[-1].values} if status else {}

        assert wait_until(lambda: values().get("count.received/hipparcos/orbit/ephemeris")
                          == "1", 30), status[-1:] if status else "no diagnostics"
        assert values()["rejected.bad_block.EphemerisBlock"] == "1"
        # one of the two blocks refused: above diag_max_rejected_fraction (0.1), an ERROR
        assert status[-1].level == status[-1].ERROR, status[-1]
        assert "1 input(s) rejected" in status[-1].message
        assert "1 of 2 input messages rejected (50.0 % > 10.0 %" in status[-1].message
        assert node.poll() is None
        node.send_signal(2)
        log, code = finish(node, 30)
        assert code == 0, log
        assert "EphemerisBlock.x_m: parallel arrays differ in length" in log
    finally:
        spinner.close()


def test_the_same_events_from_a_bag_written_by_rosbags_with_only_the_contract_fields(tmp_path):
    bag = tmp_path / "foreign"
    write_rosbags_copy(SAMPLE, bag)
    for source, out in ((SAMPLE, tmp_path / "ours"), (bag, tmp_path / "theirs")):
        log, code = hipcal("solve", source, "--out", out, "--quiet", "--node", "orbit")
        assert code == 0, log
    def events(out):
        with AnyReader([out]) as reader:
            return [(m.orbit, m.kind, m.utc_s, m.exposure_factor) for m in
                    (reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages())]
    assert events(tmp_path / "theirs") == events(tmp_path / "ours") != []
