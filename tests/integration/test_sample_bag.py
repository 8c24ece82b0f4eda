"""The 2-orbit sample bag in bags/: readable by rosbags, and what `make bags` makes."""
import pathlib
import re

import yaml
from rosbags.highlevel import AnyReader

from hipcal_ros.sim.scenario import load

REPO = pathlib.Path(__file__).resolve().parents[2]
SAMPLE = REPO / "bags" / "sample"


def sample_args():
    text = (REPO / "Makefile").read_text()
    match = re.search(r"^SAMPLE_ARGS := --days (\S+) --seed (\d+)$", text, re.M)
    return float(match.group(1)), int(match.group(2))


def test_sample_bag_reads_back_with_rosbags():
    with AnyReader([SAMPLE / "raw"]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        n = sum(1 for _ in reader.messages())
    assert n == sum(counts.values()) > 500
    assert set(counts) >= {"/hipparcos/tm/time_tags", "/hipparcos/att/reconstructed",
                           "/hipparcos/tm/gyro", "/hipparcos/tm/thrusters",
                           "/hipparcos/orbit/ephemeris"}
    size = sum(f.stat().st_size for f in (SAMPLE / "raw").iterdir())
    assert size < 5e6
    orbits = (SAMPLE / "truth" / "orbits.csv").read_text().strip().splitlines()
    assert len(orbits) - 1 >= 2


def test_sample_bag_is_made_from_the_current_scenario_and_make_args():
    """`make bags` made it from today's default scenario (bytes depend on the CPU's libm,
    so staleness is checked on the inputs; same-machine byte equality is tested elsewhere)."""
    days, seed = sample_args()
    made = yaml.safe_load((SAMPLE / "truth" / "scenario.yaml").read_text())
    assert (made["days"], made["seed"]) == (days, seed)
    assert made["scenario"] == load(), "bags/sample is stale: run make bags"
