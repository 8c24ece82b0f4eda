"""HIPCAL_DDS_INTERFACES (issue 24, item 5): the generated Fast DDS profile binds DDS to the
named addresses (a UDPv4 whitelist, the built-in transports, shared memory among them, off),
discovery defaults to SUBNET with it, and what cannot be honoured is refused, saying why,
before any participant starts. `hipcal reprocess --part` refuses a half that could not meet
the other. No DDS."""
import pathlib
import subprocess
import sys

import pytest

from hipcal_ros import rosenv
from hipcal_ros.reprocess import check_part


def _clean(monkeypatch, **values):
    for var in (*rosenv.PROFILES_VARS, rosenv.DISCOVERY_VAR, rosenv.INTERFACES_VAR,
                rosenv.LEASE_VAR):
        monkeypatch.delenv(var, raising=False)
    for var, value in values.items():
        monkeypatch.setenv(var, value)


def test_the_profile_binds_dds_to_the_named_addresses_and_nothing_else(monkeypatch):
    _clean(monkeypatch, HIPCAL_DDS_INTERFACES="127.0.0.1, 127.0.0.2")
    env = rosenv.child_env(7)
    assert env[rosenv.DISCOVERY_VAR] == "SUBNET"
    text = open(env[rosenv.PROFILES_VARS[0]]).read()
    assert ("<interfaceWhiteList><address>127.0.0.1</address><address>127.0.0.2</address>"
            "</interfaceWhiteList>") in text
    assert "<useBuiltinTransports>false</useBuiltinTransports>" in text
    assert "<userTransports><transport_id>hipcal_udpv4</transport_id></userTransports>" in text
    assert "<leaseDuration><sec>300</sec>" in text            # the lease stays
    # without interfaces: Fast DDS's transports, this machine only, as before
    _clean(monkeypatch)
    env = rosenv.child_env(7)
    assert env[rosenv.DISCOVERY_VAR] == "LOCALHOST"
    assert "Transports" not in open(env[rosenv.PROFILES_VARS[0]]).read()


def test_a_nodes_own_lease_keeps_the_interfaces(monkeypatch):
    _clean(monkeypatch, HIPCAL_DDS_INTERFACES="127.0.0.2", HIPCAL_DDS_LEASE_S="recorder=3")
    for var, value in rosenv.child_env(7).items():
        monkeypatch.setenv(var, value)
    rosenv.node_lease("recorder")
    text = open(rosenv.os.environ[rosenv.PROFILES_VARS[0]]).read()
    assert "<leaseDuration><sec>3</sec>" in text and "<address>127.0.0.2</address>" in text


@pytest.mark.parametrize("values, says", [
    ({"HIPCAL_DDS_INTERFACES": "eth0"}, "'eth0' is not an IPv4 address"),
    # TEST-NET-1: on no interface of a test machine (the namespaces of test_hosts.py aside)
    ({"HIPCAL_DDS_INTERFACES": "192.0.2.77"}, "192.0.2.77 is not an address of this host"),
    ({"HIPCAL_DDS_INTERFACES": "127.0.0.1", "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},
     "set it to SUBNET"),
    ({"HIPCAL_DDS_INTERFACES": "127.0.0.1", "FASTRTPS_DEFAULT_PROFILES_FILE": "/mine.xml"},
     "a Fast DDS profile of your own (/mine.xml)"),
])
def test_interfaces_that_cannot_be_honoured_are_refused(monkeypatch, values, says):
    _clean(monkeypatch, **values)
    with pytest.raises(ValueError) as refused:
        rosenv.child_env(7)
    assert says in str(refused.value)


def test_a_node_started_alone_refuses_them_in_one_line_before_dds_starts():
    env = {k: v for k, v in rosenv.os.environ.items() if k not in rosenv.PROFILES_VARS}
    env[rosenv.INTERFACES_VAR] = "not-an-address"
    out = subprocess.run([sys.executable, "-m", "hipcal_ros.nodes.launcher", "replay"],
                         env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().count("\n") == 0, out.stderr
    assert "'not-an-address' is not an IPv4 address" in out.stderr


def test_a_half_of_a_run_across_hosts_needs_its_input_and_a_shared_domain(monkeypatch,
                                                                          tmp_path):
    monkeypatch.delenv(rosenv.DOMAIN_VAR, raising=False)
    assert "export ROS_DOMAIN_ID=N" in check_part("replay", "bag", None, None, False)
    monkeypatch.setenv(rosenv.DOMAIN_VAR, "7")
    assert "needs the input bag" in check_part("replay", None, None, None, False)
    assert "needs --out" in check_part("nodes", None, None, None, False)
    assert "--single-process" in check_part("nodes", None, tmp_path / "o", None, True)
    assert check_part("nodes", None, tmp_path / "o", None, False) is None


def test_a_peer_timeout_without_a_part_is_refused(tmp_path):
    sample = pathlib.Path(__file__).resolve().parents[2] / "bags" / "sample" / "raw"
    out = subprocess.run([sys.executable, "-m", "hipcal_ros.cli", "reprocess", str(sample),
                          "--out", str(tmp_path / "o"), "--peer-timeout", "5"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--peer-timeout is for a half" in out.stderr, out.stderr


def test_launch_takes_the_interfaces_too_and_refuses_one_that_is_not_here():
    repo = pathlib.Path(__file__).resolve().parents[2]
    env = {k: v for k, v in rosenv.os.environ.items() if k not in rosenv.PROFILES_VARS}
    env.pop(rosenv.DISCOVERY_VAR, None)
    out = subprocess.run([sys.executable, "-m", "hipcal_ros.cli", "launch",
                          str(repo / "hipcal_ros" / "config" / "launch" / "single_node.yaml"),
                          "--interface", "192.0.2.77"],
                         env=env, capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stderr
    assert "hipcal launch: HIPCAL_DDS_INTERFACES: 192.0.2.77 is not an address of this host" \
        in out.stderr
