"""The torque node over real DDS: ``hipcal reprocess`` of the orbit, timetag, clock, gyro,
thruster and torque nodes on the sample bag rewritten by rosbags (only the contract's fields) records the
torque calibrations ``hipcal solve`` gives (every field equal, NaN where undetermined, same
order); orbit 1294, the sample's one whole orbit, has every coefficient determined within 3 sigma
of the simulator's truth, and the node's /diagnostics carry the rms residual and condition
number."""
import numpy as np

from helpers.compare import fields_of
from helpers.rosbags_copy import write_rosbags_copy
from helpers.rosproc import SAMPLE
from helpers.rosproc import hipcal_ok as run
from helpers.torque_sim import assert_orbit_within_truth
from hipcal_ros.sim.truth_reader import load_truth

TOPIC = "/hipcal/torque/calibration"
NODES = ("--node", "orbit", "--node", "timetag", "--node", "clock", "--node", "gyro",
         "--node", "thruster", "--node", "torque")


read = fields_of


def same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], list) and a[k] and isinstance(a[k][0], float):
            assert np.array_equal(a[k], b[k], equal_nan=True), k
        elif isinstance(a[k], float) and np.isnan(a[k]):
            assert np.isnan(b[k]), k
        else:
            assert a[k] == b[k], k


def test_dds_matches_solve_and_the_whole_orbit_is_within_3_sigma(tmp_path):
    copy = tmp_path / "rosbags_copy"
    write_rosbags_copy(SAMPLE, copy, gyro=True, thrusters=True)
    run("solve", SAMPLE, "--out", tmp_path / "solve", *NODES)
    run("reprocess", copy, "--out", tmp_path / "dds", *NODES)
    solve = read(tmp_path / "solve", (TOPIC, "/hipcal/orbit/events"))
    dds = read(tmp_path / "dds", (TOPIC, "/diagnostics"))
    assert len(solve[TOPIC]) == 3 and len(dds[TOPIC]) == 3
    for a, b in zip(solve[TOPIC], dds[TOPIC]):
        same(a, b)
    by_orbit = {m["orbit"]: m for m in solve[TOPIC]}
    # the mission's orbit numbers (1293 to 1295): 1293 and 1295 are cut short by the bag's
    # ends (no numbers, flagged); 1294 is whole, and its number is the truth's own
    assert sorted(by_orbit) == [1293, 1294, 1295]
    for o in (1293, 1295):
        assert by_orbit[o]["quality"] & 8 and np.all(np.isnan(by_orbit[o]["value_rad_s2"]))
    m = by_orbit[1294]
    assert m["quality"] == 0 and m["n_used"] > 10000
    truth = load_truth(SAMPLE.parent / "truth")
    ev = truth.orbit_events
    apo = np.asarray(ev.kind) == "apogee"
    start = next(e["utc_s"] for e in solve["/hipcal/orbit/events"]
                 if e["orbit"] == 1294 and e["kind"] == "apogee")
    assert int(np.asarray(ev.orbit)[apo][np.argmin(np.abs(np.asarray(ev.utc_s)[apo]
                                                          - start))]) == 1294
    assert_orbit_within_truth(m, truth, 1294)
    err = np.array(m["magnetic_moment_am2"][1:]) - truth.torques.magnetic_moment_am2[1:]
    assert np.abs(err).max() < 0.1
    values = {}
    for d in dds["/diagnostics"]:
        for s in d.status:
            if s.name.endswith("torque"):
                values = {kv.key: kv.value for kv in s.values}
    assert values, "no /diagnostics of the torque node"
    assert 0 < float(values["last_rms_residual_rad_s2"]) < 2e-9
    assert 1 <= float(values["last_condition_number"]) < 1e6
    assert int(values["orbits_without_numbers"]) == 2
    # the accuracy check of `hipcal report --truth` / `hipcal demo` says the same
    from hipcal_ros.accuracy import read_solutions
    from hipcal_ros.calibrations.torque.accuracy import torque_accuracy
    lines, fig = torque_accuracy(read_solutions(tmp_path / "solve"), truth)
    assert fig["orbits_compared"] == 1 and fig["orbits_without_numbers"] == 2, lines
    assert fig["terms_within_3_sigma"] == 1.0 and fig["max_moment_yz_error_am2"] < 0.1, lines
