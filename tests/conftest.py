"""Test session set-up: DDS stays on this machine, in a domain of this run's own."""
import os
import pathlib
import sys

import pytest

from hipcal_ros import rosenv

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))

os.environ.setdefault(rosenv.DISCOVERY_VAR, "LOCALHOST")
# a dead participant leaves the graph after 3 s, not 20 s (tests of crashed consumers)
_PROFILE = str(REPO / "tests" / "helpers" / "fastdds_test_profile.xml")
os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", _PROFILE)
os.environ.setdefault("FASTDDS_DEFAULT_PROFILES_FILE", _PROFILE)
os.environ.pop(rosenv.DOMAIN_VAR, None)  # a domain no other process here uses
os.environ[rosenv.DOMAIN_VAR] = str(rosenv.run_domain_id())


@pytest.fixture(autouse=True)
def _end_leftover_processes():
    yield
    from helpers.rosproc import end_started
    end_started()
