"""A run across two hosts (issue 24, item 5): `hipcal reprocess --part replay` on one, `--part
nodes` (the calibration nodes and the recorder) on the other, DDS with SUBNET discovery bound
to one interface per host; the bag equals `hipcal solve`'s.

The two hosts are two network namespaces of this machine joined by a veth pair whose
addresses (TEST-NET-1, 192.0.2.0/24) exist only inside them: neither namespace has any other
interface than the pair's end and its own loopback, so no packet of the run can reach another
machine. Each "host" has a temporary directory of its own (the generated Fast DDS profile, the
domain locks), as two machines would. The namespaces are removed after the test however it
ends (and those of an earlier test process that was killed, at the next start).

Without a path between the halves (two domains, nothing bridging them) both halves fail,
saying why, instead of waiting forever or succeeding with an empty bag."""
import json
import os
import shutil
import subprocess
import sys
import time
import warnings

import pytest
from rosbags.highlevel import AnyReader

from helpers.compare import solutions
from helpers.rosproc import SAMPLE, env, finish, hipcal_ok, outputs, popen_session
from hipcal_ros import rosenv

#: orbit + timetag + clock on the sample bag (0.9 days): a few seconds of DDS.
NODES = ("--node", "orbit", "--node", "timetag", "--node", "clock")
#: One address per host, on the pair only (TEST-NET-1: never routed on any network).
ADDRESS = {"replay": "192.0.2.1", "nodes": "192.0.2.2"}
PREFIX = "hipcal-t"


def _loud_skip(reason):
    """Skip, and say so among the run's warnings too (a bare skip is one 's' in -q)."""
    warnings.warn(reason, stacklevel=2)
    pytest.skip(reason)


def _ip(*args, check=True):
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=20,
                          check=check)


def _remove_stale_namespaces():
    """Namespaces left by a test process that died before its clean-up (its pid is gone)."""
    listed = _ip("-j", "netns", "list", check=False)
    for entry in json.loads(listed.stdout or "[]"):
        name = entry.get("name", "")
        pid = name[len(PREFIX):].split("-")[0] if name.startswith(PREFIX) else ""
        if pid.isdigit() and not os.path.exists(f"/proc/{pid}"):
            _ip("netns", "del", name, check=False)


@pytest.fixture
def two_hosts(tmp_path):
    """{"replay": (namespace, veth, address), "nodes": ...}: two namespaces joined by a veth
    pair, each end addressed, up, with a multicast route (SUBNET discovery) through it."""
    if shutil.which("ip") is None:
        _loud_skip("no `ip` (iproute2) on this machine, so no network namespaces "
                    "to stand for two hosts: the run across hosts is NOT tested; install "
                    "iproute2 (apt-get install iproute2)")
    _remove_stale_namespaces()
    tag = f"{PREFIX}{os.getpid()}"
    hosts = {role: (f"{tag}-{role}", f"hc{os.getpid()}{role[0]}", ADDRESS[role])
             for role in ("replay", "nodes")}
    made = []
    try:
        for namespace, _, _ in hosts.values():
            added = _ip("netns", "add", namespace, check=False)
            if added.returncode != 0:
                _loud_skip(f"network namespaces are refused here (`ip netns add`: "
                            f"{added.stderr.strip()}): the run across hosts is NOT tested; it "
                            "needs root or CAP_SYS_ADMIN (CI runs as root)")
            made.append(namespace)
        (ns_r, veth_r, _), (ns_n, veth_n, _) = hosts["replay"], hosts["nodes"]
        # created in the replay namespace, one end moved to the other: at no moment is an
        # end of the pair in this machine's own namespace
        _ip("-n", ns_r, "link", "add", veth_r, "type", "veth", "peer", "name", veth_n,
            "netns", ns_n)
        for namespace, veth, address in hosts.values():
            _ip("-n", namespace, "addr", "add", f"{address}/24", "dev", veth)
            _ip("-n", namespace, "link", "set", "lo", "up")
            _ip("-n", namespace, "link", "set", veth, "up")
            _ip("-n", namespace, "route", "add", "224.0.0.0/4", "dev", veth)
        yield hosts
    finally:
        for namespace in made:
            _ip("netns", "del", namespace, check=False)


def _host_env(tmp_path, role):
    """The environment of a process on the host ``role``: a temporary directory of its own,
    and the product's own Fast DDS profile (the tests' profile left out: HIPCAL_DDS_INTERFACES
    refuses a profile of the user's own)."""
    e = env()
    for var in rosenv.PROFILES_VARS:
        e.pop(var, None)
    e.pop(rosenv.DISCOVERY_VAR, None)
    home = tmp_path / f"host-{role}"
    home.mkdir()
    e["TMPDIR"] = str(home)
    return e


def _tx_bytes(namespace, veth):
    stats = json.loads(_ip("-n", namespace, "-j", "-s", "link", "show", "dev", veth).stdout)
    return stats[0]["stats64"]["tx"]["bytes"]


def _consumed_payload_bytes(bag, nodes):
    """The bytes of every message of ``bag`` on a topic one of ``nodes`` consumes (what DDS
    must carry to them: a topic nobody subscribes to is not sent)."""
    from hipcal_ros.nodes.launcher import node_class
    consumed = set().union(*(node_class(n).flow_inputs for n in nodes))
    with AnyReader([bag]) as reader:
        wanted = [c for c in reader.connections if c.topic in consumed]
        assert wanted
        return sum(len(raw) for _, _, raw in reader.messages(connections=wanted))


def test_replay_on_one_host_nodes_and_recorder_on_another_record_what_solve_does(
        tmp_path, two_hosts):
    ref = tmp_path / "solve"
    hipcal_ok("solve", SAMPLE, "--out", ref, *NODES)
    out = tmp_path / "across"
    (ns_r, veth_r, addr_r), (ns_n, _, addr_n) = two_hosts["replay"], two_hosts["nodes"]
    sent_before = _tx_bytes(ns_r, veth_r)

    def half(role, namespace, address, *args):
        cmd = ["ip", "netns", "exec", namespace, sys.executable, "-m", "hipcal_ros.cli",
               "reprocess", *args, "--part", role, *NODES, "--discovery", "subnet",
               "--interface", address, "--peer-timeout", "60", "--quiet"]
        return popen_session(cmd, environ=_host_env(tmp_path, role), stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)

    started = time.monotonic()
    nodes = half("nodes", ns_n, addr_n, "--out", out)
    replay = half("replay", ns_r, addr_r, SAMPLE)
    try:
        replay_log, replay_code = finish(replay, timeout=120)
        nodes_log, nodes_code = finish(nodes, timeout=60)
    except AssertionError:
        outputs(nodes, replay)
        raise
    took = time.monotonic() - started
    print(f"across hosts: {took:.1f} s\n--- replay host\n{replay_log}\n--- nodes host\n{nodes_log}")
    assert (replay_code, nodes_code) == (0, 0), f"{replay_log}\n{nodes_log}"
    assert f"DDS on {addr_r} only" in replay_log and f"DDS on {addr_n} only" in nodes_log
    # every solution the calibration nodes made from what crossed, as solve's
    expected, got = solutions(ref), solutions(out)
    assert expected and sorted(got) == sorted(expected)
    for topic, messages in expected.items():
        assert got[topic] == messages, topic
    # the raw data crossed the pair (not shared memory, which two namespaces of one machine
    # share): the replay host sent at least every consumed raw message's bytes through its end
    sent = _tx_bytes(ns_r, veth_r) - sent_before
    payload = _consumed_payload_bytes(SAMPLE, NODES[1::2])
    print(f"replay host sent {sent} bytes through {veth_r}; consumed raw payload {payload} "
          "bytes")
    assert sent >= payload


def test_two_halves_in_domains_nothing_bridges_fail_saying_so(tmp_path):
    """On this machine (localhost discovery, no namespaces: runs everywhere), replay in one
    domain and the nodes in another: neither ever sees the other, and both exit 1 naming what
    they waited for, within the peer timeout; the bag holds no solution."""
    from domain_coordinator import domain_id
    out = tmp_path / "nowhere"
    common = [sys.executable, "-m", "hipcal_ros.cli", "reprocess", *NODES,
              "--peer-timeout", "5", "--quiet"]
    with domain_id() as other:   # free, and not the session's (which this process holds)
        replay_env = {**env(), rosenv.DOMAIN_VAR: str(other)}
        nodes = popen_session([*common, "--part", "nodes", "--out", str(out)],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        replay = popen_session([*common, "--part", "replay", str(SAMPLE)], environ=replay_env,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        replay_log, replay_code = finish(replay, timeout=90)
        nodes_log, nodes_code = finish(nodes, timeout=90)
    print(f"--- replay (domain {other})\n{replay_log}\n--- nodes\n{nodes_log}")
    assert replay_code == 1, replay_log
    assert "never announced in 5 s (consumer_timeout)" in replay_log
    assert nodes_code == 1, nodes_log
    assert f"no replay in ROS_DOMAIN_ID={os.environ[rosenv.DOMAIN_VAR]}" in nodes_log
    assert "after 5 s" in nodes_log
    assert not (out / "metadata.yaml").exists() or not solutions(out)
