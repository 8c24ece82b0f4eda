"""Every hipcal_msgs type crosses real DDS between two processes; the node scaffolding
(params file, -p override, diagnostics, SIGTERM) works in a separate process."""
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor

from helpers.samples import MSG_TYPES, sample
from hipcal_ros.convert import message_class
from hipcal_ros.nodes import qos

HERE = pathlib.Path(__file__).resolve().parents[1]  # tests/


@pytest.fixture
def ros_context():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


def start_echo(tmp_path, types, *extra):
    params = tmp_path / "echo.yaml"
    params.write_text("echo:\n  ros__parameters:\n    types: [" + ", ".join(
        f'"{t}"' for t in types) + "]\n    prefix: /wrong\n    diagnostics_period_s: 0.2\n")
    cmd = [sys.executable, str(HERE / "helpers" / "echo_node.py"), "--ros-args",
           "--params-file", str(params), "-p", "prefix:=/rt", *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=dict(os.environ))


def spin_until(executor, condition, timeout_s):
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    return condition()


def test_every_type_round_trips_between_processes(tmp_path, ros_context):
    echo = start_echo(tmp_path, MSG_TYPES)
    try:
        node = rclpy.create_node("rt_tester", context=ros_context)
        executor = SingleThreadedExecutor(context=ros_context)
        executor.add_node(node)
        sent, got, diags = {}, {}, []
        subs = []
        for i, type_name in enumerate(MSG_TYPES):
            cls = message_class(type_name)
            name = type_name.split("/")[-1]
            subs.append(node.create_subscription(
                cls, f"/rt_echo/{name}", lambda m, n=name: got.setdefault(n, m), qos.SOLUTION))
            pub = node.create_publisher(cls, f"/rt/{name}", qos.SOLUTION)
            sent[name] = sample(type_name, seed=i, n=50)
            pub.publish(sent[name])  # transient_local: delivered once the echo discovers us
        node.create_subscription(DiagnosticArray, "/diagnostics",
                                 lambda m: diags.extend(m.status), qos.DIAGNOSTICS)
        assert spin_until(executor, lambda: len(got) == len(sent), 60), (
            f"missing echoes: {sorted(set(sent) - set(got))}")
        for name, msg in sent.items():
            assert got[name] == msg, f"{name} changed on its way through DDS"
        assert spin_until(executor, lambda: any(
            s.name == "/echo" and any(kv.key == "count.echoed" and int(kv.value) == len(sent)
                                      for kv in s.values) for s in diags), 20)
    finally:
        echo.send_signal(signal.SIGTERM)
        output = echo.communicate(timeout=30)[0]
    assert echo.returncode == 0, output
    assert f"echoing {len(MSG_TYPES)} type(s)" in output


def test_unknown_parameter_in_params_file_is_reported(tmp_path):
    echo = start_echo(tmp_path, MSG_TYPES[:1], "-p", "prefx:=/typo")
    watchdog = threading.Timer(60, echo.kill)
    watchdog.start()
    lines = []
    for line in echo.stdout:
        lines.append(line)
        if "no such parameter" in line:
            break
    echo.send_signal(signal.SIGINT)
    output = "".join(lines) + echo.communicate(timeout=30)[0]
    watchdog.cancel()
    assert echo.returncode == 0, output
    assert "parameter 'prefx' was given but this node has no such parameter" in output
