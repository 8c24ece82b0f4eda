"""`hipcal solve` is the no-DDS reference: it finds its stages through the calibrations'
registry and reads the bag with rosbags, so that it runs with rclpy unimportable (a
meta-path finder refuses it here) and writes the solutions all the same."""
import subprocess
import sys

from rosbags.highlevel import AnyReader

from helpers.rosproc import SAMPLE

BLOCKER = """
import sys

class NoRclpy:
    def find_spec(self, name, path=None, target=None):
        if name == "rclpy" or name.startswith("rclpy."):
            print(f"IMPORTED {name}", file=sys.stderr, flush=True)
            raise ImportError(f"{name}: refused (hipcal solve must not need rclpy)")
        return None

sys.meta_path.insert(0, NoRclpy())
from hipcal_ros.cli import main
code = main(sys.argv[1:])
assert not [m for m in sys.modules if m.split(".")[0] == "rclpy"], "rclpy was imported"
sys.exit(code)
"""


def test_solve_runs_on_the_sample_bag_with_rclpy_refused(tmp_path):
    out = tmp_path / "solve"
    result = subprocess.run([sys.executable, "-c", BLOCKER, "solve", str(SAMPLE), "--out",
                             str(out), "--quiet"], capture_output=True, text=True, timeout=600)
    assert "IMPORTED" not in result.stderr, result.stderr
    assert result.returncode == 0, result.stderr
    with AnyReader([out]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    for topic in ("/hipcal/orbit/events", "/hipcal/time/tagged", "/hipcal/time/corrected",
                  "/hipcal/clock/solution"):
        assert counts.get(topic, 0) > 0, counts
