"""The gyro node over real DDS: ``hipcal reprocess --node orbit --node timetag --node gyro`` on
the sample bag rewritten by rosbags (only the contract's fields) records the gyro calibrations, de-storages and calibrated rates that ``hipcal
solve`` gives (every field equal, same order), and its /diagnostics carry the per-orbit rms of
calibrated minus reconstructed rates, the failing flag and the W_n information share."""

from helpers.compare import fields_of
from helpers.rosbags_copy import write_rosbags_copy
from helpers.rosproc import SAMPLE
from helpers.rosproc import hipcal_ok as run
from hipcal_ros.mission.constants import MAS_RAD

TOPICS = ("/hipcal/gyro/calibration", "/hipcal/gyro/destorage", "/hipcal/gyro/rates")
NODES = ("--node", "orbit", "--node", "timetag", "--node", "gyro")


read = fields_of


def test_dds_matches_solve_and_diagnostics_carry_the_gyro_figures(tmp_path):
    # over DDS on a bag another tool wrote from the contract's fields alone (rosbags)
    copy = tmp_path / "rosbags_copy"
    write_rosbags_copy(SAMPLE, copy, gyro=True)
    run("solve", SAMPLE, "--out", tmp_path / "solve", *NODES)
    run("reprocess", copy, "--out", tmp_path / "dds", *NODES)
    solve = read(tmp_path / "solve", TOPICS)
    dds = read(tmp_path / "dds", TOPICS + ("/diagnostics",))
    for topic in TOPICS:
        assert solve.get(topic), topic
        assert dds.get(topic) == solve[topic], topic
    assert len(solve["/hipcal/gyro/destorage"]) == 2        # the sample's two tests
    values = {}
    for d in dds["/diagnostics"]:
        for s in d.status:
            if s.name.endswith("gyro"):
                values = {kv.key: kv.value for kv in s.values}
    assert values, "no /diagnostics of the gyro node"
    # sample: 42 / 27 / 19 mas/s (x / y / z) from orbit 0's short calibration and the
    # reconstruction's own errors; no WARN at the default limit (100 mas/s)
    assert 10 * MAS_RAD < float(values["last_rate_rms_rad_s"]) < 100 * MAS_RAD
    for g in (1, 2, 5):
        assert values[f"gyro{g}.failing"] == "ok"
        assert 0 < float(values[f"gyro{g}.information_share_deg1"]) < 1
    assert int(values["rate_frames_published"]) > 0
