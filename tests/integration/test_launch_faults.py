"""`hipcal launch` with real node processes (issue 8, items 5 and 15): a launch file in the
ros2 launch format runs replay and recorder with each output line prefixed by the node's
name; SIGKILL of the launcher still ends and finalises the recorder (no orphan)."""
import os
import signal
import subprocess
import sys
import time

from helpers.rosproc import TAGS, children, popen, tag_bag, wait_until
from hipcal_ros.bag import BagReader

HIPCAL = [sys.executable, "-m", "hipcal_ros.cli"]


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def test_ros2_format_launch_prefixes_output_and_forwards_sigint(tmp_path):
    out = tmp_path / "rec"
    bag = tag_bag(tmp_path / "tags", 30, spacing_s=1.0)
    launch = tmp_path / "pair.yaml"
    launch.write_text(f"""launch:
  - node:
      pkg: hipcal_ros
      exec: hipcal-recorder
      name: rec
      param:
        - {{name: output, value: {out}}}
        - {{name: topics, value: [{TAGS}]}}
  - node:
      pkg: hipcal_ros
      exec: hipcal-replay
      name: player
      param:
        - {{name: bag, value: {bag}}}
        - {{name: expect_consumers, value: [/rec]}}
        - {{name: consumer_timeout, value: 20.0}}
""")
    proc = popen(HIPCAL + ["launch", str(launch)], stdout=subprocess.PIPE,
                 stderr=subprocess.PIPE, text=True)
    lines = []
    for line in proc.stderr:
        lines.append(line)
        if "node player exited with status 0" in line:
            break
    proc.send_signal(signal.SIGINT)
    rest_out, rest_err = proc.communicate(timeout=60)
    text = "".join(lines) + rest_err + rest_out
    assert proc.returncode == 0, text
    node_lines = [ln for ln in text.splitlines() if not ln.startswith("hipcal launch:")
                  and ln.strip()]
    assert node_lines and all(ln.startswith(("[rec] ", "[player] ")) for ln in node_lines), text
    assert any(ln.startswith("[player] ") for ln in node_lines)
    assert any(ln.startswith("[rec] ") for ln in node_lines)
    assert BagReader(out).message_count == 30


def test_sigkill_of_the_launcher_ends_and_finalises_the_recorder(tmp_path):
    out = tmp_path / "rec"
    launch = tmp_path / "rec.yaml"
    launch.write_text(f"""launch:
  - node:
      pkg: hipcal_ros
      exec: hipcal-recorder
      param:
        - {{name: output, value: {out}}}
        - {{name: topics, value: [{TAGS}]}}
""")
    proc = popen(HIPCAL + ["launch", str(launch)], stdout=subprocess.PIPE,
                 stderr=subprocess.STDOUT, text=True)
    assert wait_until(lambda: (out / "rec_0.mcap").exists(), timeout=60), "recorder not up"
    kids = children(proc.pid)
    assert len(kids) == 1
    recorder = kids[0]
    time.sleep(0.5)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    try:
        assert wait_until(lambda: not _alive(recorder), timeout=20), "the recorder is an orphan"
    finally:
        if _alive(recorder):  # the orphan must not outlive a failed test
            os.kill(recorder, signal.SIGKILL)
    assert (out / "metadata.yaml").is_file(), "the recorder did not finalise its bag"
    reader = BagReader(out)
    assert reader.complete and not reader.warnings
