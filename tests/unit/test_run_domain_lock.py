"""Issue 19: a paused node keeps its DDS matches (the participant lease of every hipcal
process, a Fast DDS profile), and two reprocess runs in one domain know of each other (a
lock per domain, held while a run lives). No DDS."""
import os
import subprocess
import sys

import pytest

from hipcal_ros import rosenv

HOLD = """
import sys
from hipcal_ros import rosenv
print(rosenv.claim_run_domain(int(sys.argv[1])), flush=True)
sys.stdin.readline()
"""


def _hold(domain):
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(domain)], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    return proc, proc.stdout.readline().strip()


def test_a_second_run_in_a_domain_learns_who_holds_it_and_the_lock_goes_with_its_holder():
    domain = 200 + os.getpid() % 30
    first, said = _hold(domain)
    try:
        assert said == "None"                      # taken
        second, holder = _hold(domain)
        second.communicate("\n", timeout=30)
        assert holder == str(first.pid)            # held, by whom
    finally:
        first.communicate("\n", timeout=30)
    third, said = _hold(domain)                    # free again once its holder ended
    third.communicate("\n", timeout=30)
    assert said == "None"


def test_the_lease_profile_names_the_lease_and_a_profile_of_ones_own_wins(monkeypatch):
    monkeypatch.setenv(rosenv.LEASE_VAR, "42.5")
    path = rosenv.lease_profile()
    text = open(path).read()
    assert "<leaseDuration><sec>42</sec><nanosec>500000000</nanosec></leaseDuration>" in text
    assert "<leaseAnnouncement><sec>3</sec><nanosec>0</nanosec></leaseAnnouncement>" in text
    env = {}
    rosenv.use_lease_profile(env)
    assert env == {v: path for v in rosenv.PROFILES_VARS}
    own = {"FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml"}
    rosenv.use_lease_profile(own)
    assert own == {"FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml"}


def test_a_bad_lease_is_one_line_and_the_default_of_fast_dds(monkeypatch, capsys):
    monkeypatch.setenv(rosenv.LEASE_VAR, "soon")
    env = {}
    rosenv.use_lease_profile(env)
    assert env == {}
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "HIPCAL_DDS_LEASE_S='soon' is not a number" in err


def test_a_lease_can_be_given_to_one_node(monkeypatch):
    # HIPCAL_DDS_LEASE_S=recorder=3: the recorder's participant alone is dropped 3 s after it
    # falls silent; every other process keeps the run's lease (the fault tests pause one node)
    monkeypatch.setenv(rosenv.LEASE_VAR, "recorder=3")
    assert rosenv.lease_s("recorder") == 3.0
    assert rosenv.lease_s("clock") == rosenv.lease_s() == rosenv.DEFAULT_LEASE_S
    monkeypatch.setenv(rosenv.LEASE_VAR, "20, replay=2.5")
    assert (rosenv.lease_s(), rosenv.lease_s("replay"), rosenv.lease_s("gyro")) == (20, 2.5, 20)
    for var in rosenv.PROFILES_VARS:
        monkeypatch.setenv(var, rosenv.lease_profile())    # what the run set for every child
    rosenv.node_lease("replay")
    assert "2.5s" in os.environ[rosenv.PROFILES_VARS[0]]
    assert "<sec>2</sec><nanosec>500000000</nanosec>" in open(
        os.environ[rosenv.PROFILES_VARS[0]]).read()
    monkeypatch.setenv(rosenv.LEASE_VAR, "recorder=x")
    with pytest.raises(ValueError, match="not a number"):
        rosenv.lease_s("recorder")


def test_a_runs_nodes_get_one_blas_thread_unless_the_user_set_it(monkeypatch):
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    assert rosenv.child_env(7)["OPENBLAS_NUM_THREADS"] == "1"
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    assert rosenv.child_env(7)["OPENBLAS_NUM_THREADS"] == "2"
