"""Process faults of ProcessGroup with plain (non-ROS) processes (issue 8, items 5 and 15):
children end when their parent dies (PR_SET_PDEATHSIG), and a shutdown escalates from the
forwarded signal to SIGTERM and SIGKILL after timeouts, as ros2 launch does."""
import os
import signal
import subprocess
import sys
import time

import pytest

from hipcal_ros.launch import Escalation, ProcessGroup
from hipcal_ros.lifeline import PARENT_VAR

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl is Linux")

IGNORING = """
import signal, sys, time
# the kernel's own action for the signals not ignored (no Python unwinding: under load that
# can outlast a short escalation timeout)
for sig in (signal.SIGINT, signal.SIGTERM):
    signal.signal(sig, signal.SIG_IGN if sig.name in sys.argv[1:] else signal.SIG_DFL)
print("ready", flush=True)
time.sleep(60)
"""


def _start_ignoring(*signals):
    proc = subprocess.Popen([sys.executable, "-c", IGNORING, *signals], stdout=subprocess.PIPE,
                            text=True, start_new_session=True)
    assert proc.stdout.readline().strip() == "ready"
    return proc


def test_shutdown_escalates_to_sigterm_then_sigkill():
    logs = []
    group = ProcessGroup(env=dict(os.environ), log=logs.append)
    try:
        group.procs["polite"] = _start_ignoring()                      # ends on SIGINT
        group.procs["deaf_to_int"] = _start_ignoring("SIGINT")         # needs SIGTERM
        group.procs["stubborn"] = _start_ignoring("SIGINT", "SIGTERM")  # needs SIGKILL
        escalation = Escalation(group, sigterm_timeout=1.0, sigkill_timeout=1.0)
        start = time.monotonic()
        ended = {}
        escalation.begin(signal.SIGINT)
        while len(ended) < 3 and time.monotonic() - start < 10:
            escalation.poll()
            for label, proc in group.procs.items():
                if label not in ended and proc.poll() is not None:
                    ended[label] = (proc.returncode, time.monotonic() - start)
            time.sleep(0.02)
    finally:
        for proc in group.procs.values():
            if proc.poll() is None:
                proc.kill()
        group.close()
    # what each got decides how it ended; the times only say the escalation's order
    assert ended["polite"][0] == -signal.SIGINT and ended["polite"][1] < 1.0
    assert ended["deaf_to_int"][0] == -signal.SIGTERM and ended["deaf_to_int"][1] >= 1.0
    assert ended["stubborn"][0] == -signal.SIGKILL and ended["stubborn"][1] >= 2.0
    text = "\n".join(logs)
    assert "sending SIGTERM" in text and "sending SIGKILL" in text


CHILD = """
import pathlib, signal, sys, time
done = pathlib.Path(sys.argv[1])
def finalise(signum, frame):
    done.write_text(f"finalised on {signum}")
    sys.exit(143)
signal.signal(signal.SIGTERM, finalise)
from hipcal_ros.lifeline import die_with_parent
assert die_with_parent()
print("ready", flush=True)
time.sleep(60)
"""

PARENT = """
import os, subprocess, sys, time
child = subprocess.Popen([sys.executable, "-c", sys.argv[1], sys.argv[2]],
                         env={**os.environ, "%s": str(os.getpid())}, stdout=subprocess.PIPE,
                         text=True)
assert child.stdout.readline().strip() == "ready"
print(child.pid, flush=True)
time.sleep(60)
""" % PARENT_VAR


def test_a_child_ends_and_finalises_when_its_parent_is_killed(tmp_path):
    done = tmp_path / "done"
    parent = subprocess.Popen([sys.executable, "-c", PARENT, CHILD, str(done)],
                              stdout=subprocess.PIPE, text=True, start_new_session=True)
    child_pid = int(parent.stdout.readline())
    try:
        parent.kill()  # SIGKILL: no chance to forward anything
        parent.wait()
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not done.exists():
            time.sleep(0.02)
        assert done.exists(), "the child did not get SIGTERM when its parent died"
        assert done.read_text() == f"finalised on {int(signal.SIGTERM)}"
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and os.path.exists(f"/proc/{child_pid}"):
            status = open(f"/proc/{child_pid}/stat").read().split(")")[-1].split()[0]
            if status == "Z":
                break
            time.sleep(0.02)
        alive = os.path.exists(f"/proc/{child_pid}") and open(
            f"/proc/{child_pid}/stat").read().split(")")[-1].split()[0] != "Z"
        assert not alive, "the orphan is still running"
    finally:
        try:
            os.kill(child_pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def test_a_child_whose_parent_already_died_ends_at_once():
    code = ("from hipcal_ros.lifeline import die_with_parent\n"
            "die_with_parent(parent_pid=1)\n"  # not our parent: it is as if it had died
            "import time; time.sleep(30)\n")
    proc = subprocess.run([sys.executable, "-c", code], timeout=20)
    assert proc.returncode == -signal.SIGTERM


def test_without_a_parent_pid_nothing_is_armed():
    env = {k: v for k, v in os.environ.items() if k != PARENT_VAR}
    out = subprocess.run([sys.executable, "-c", "from hipcal_ros.lifeline import die_with_parent;"
                          "print(die_with_parent())"], env=env, capture_output=True, text=True,
                         timeout=20)
    assert out.stdout.strip() == "False"
