"""Run domain ids are reserved with ros-domain-coordinator (a bound port per id), not guessed
from /proc/*/environ (issue 8, item 17): two runs started together get different ids, an id
is free again when its run ends, and a user's ROS_DOMAIN_ID is kept. No DDS."""
import os
import subprocess
import sys

from hipcal_ros import rosenv

RESERVE = """
import sys
from hipcal_ros import rosenv
print(rosenv.run_domain_id(seed=0), flush=True)
sys.stdin.readline()
"""


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if k != rosenv.DOMAIN_VAR}
    env.update(extra)
    return env


def _start(env):
    return subprocess.Popen([sys.executable, "-c", RESERVE], env=env, stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)


def test_runs_started_together_get_different_ids_and_free_them_at_exit():
    first, second = _start(_env()), _start(_env())
    try:
        a, b = int(first.stdout.readline()), int(second.stdout.readline())
        assert a != b and 1 <= a <= rosenv.RUN_DOMAIN_IDS and 1 <= b <= rosenv.RUN_DOMAIN_IDS
    finally:
        for proc in (first, second):
            proc.communicate("\n", timeout=20)
    # ids of ended runs are free again: the same seed finds the first one's id
    third = _start(_env())
    try:
        c = int(third.stdout.readline())
    finally:
        third.communicate("\n", timeout=20)
    assert c in (a, b)


def test_a_reserved_id_is_not_given_twice_in_one_process():
    saved = os.environ.pop(rosenv.DOMAIN_VAR, None)
    try:
        x = rosenv.reserve_domain_id(seed=7, avoid=())
        y = rosenv.reserve_domain_id(seed=7, avoid=())
        assert x != y
        held = [v for v, _ in rosenv._reservations]
        assert x in held and y in held
    finally:
        for value, stack in [r for r in rosenv._reservations if r[0] in (x, y)]:
            stack.close()
            rosenv._reservations.remove((value, stack))
        if saved is not None:
            os.environ[rosenv.DOMAIN_VAR] = saved


def test_ids_seen_in_use_are_tried_last():
    saved = os.environ.pop(rosenv.DOMAIN_VAR, None)
    try:
        got = rosenv.reserve_domain_id(seed=0, avoid={1, 2, 3})
        assert got not in (1, 2, 3)
    finally:
        value, stack = rosenv._reservations.pop()
        stack.close()
        if saved is not None:
            os.environ[rosenv.DOMAIN_VAR] = saved


def test_the_users_domain_id_is_kept():
    out = subprocess.run([sys.executable, "-c", "from hipcal_ros import rosenv;"
                          "print(rosenv.run_domain_id(), rosenv._reservations)"],
                         env=_env(ROS_DOMAIN_ID="42"), capture_output=True, text=True,
                         timeout=20)
    assert out.stdout.split() == ["42", "[]"]
    bad = subprocess.run([sys.executable, "-c", "from hipcal_ros import rosenv;"
                          "rosenv.run_domain_id()"], env=_env(ROS_DOMAIN_ID="lots"),
                         capture_output=True, text=True, timeout=20)
    assert bad.returncode != 0 and "is not a domain id" in bad.stderr


def test_a_node_started_alone_keeps_the_users_domain():
    code = ("import os; from hipcal_ros.nodes import base; base.rosenv.localhost_discovery();"
            "print(os.environ.get('ROS_DOMAIN_ID', 'unset'))")
    for env, expect in ((_env(ROS_DOMAIN_ID="5"), "5"), (_env(), "unset")):
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, timeout=60)
        assert out.stdout.strip() == expect, out.stderr
