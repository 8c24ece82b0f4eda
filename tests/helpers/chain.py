"""Two chained test nodes built on the calibration node base: A re-publishes every time-tag
block on /test/a; B, slow by a parameter and with a shallow input queue, re-publishes what
it gets on /test/b. Without credits on every edge B would lose messages."""
import dataclasses
import signal
import time

from hipcal_msgs.msg import TimeTagBlock
from rclpy.qos import QoSProfile, ReliabilityPolicy

from hipcal_ros.nodes.calibration import CalibrationNode
from hipcal_ros.nodes.qos import profile
from hipcal_ros.topics import SOLUTION_QOS

TAGS = "/hipparcos/tm/time_tags"
#: What B logs once it has passed MID_RUN_BLOCKS blocks on (of the sample bag's 232): the
#: chain is past its start-up and well before its end, the event the fault tests wait for.
MID_RUN_BLOCKS = 20
MID_RUN = f"{MID_RUN_BLOCKS} blocks passed on"


class ChainA(CalibrationNode):
    default_name = "chain_a"
    flow_inputs = (TAGS,)
    flow_outputs = ("/test/a",)

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.declare_params()
        # keep_all: a writer that never drops, so that only output_window bounds what is
        # outstanding (a keep_last output is held to its depth, Credits.limit)
        keep_all = profile(dataclasses.replace(SOLUTION_QOS, history="keep_all"))
        self.out = self.add_output(TimeTagBlock, "/test/a",
                                   keep_all if self.output_keep_all else None)
        self.add_input(TimeTagBlock, TAGS, lambda block: self.emit(self.out, block))

    def declare_params(self):
        self.output_keep_all = self.param("output_keep_all", False,
                                          "Publish /test/a keep_all instead of keep_last 100")
        self.declare_flow_params()


class ChainB(CalibrationNode):
    default_name = "chain_b"
    flow_inputs = ("/test/a",)
    flow_outputs = ("/test/b",)

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.declare_params()
        self.out = self.add_output(TimeTagBlock, "/test/b")
        shallow = QoSProfile(depth=self.input_depth, reliability=ReliabilityPolicy.RELIABLE)
        self.add_input(TimeTagBlock, "/test/a", self.on_block, shallow)

    def declare_params(self):
        self.delay_s = self.param("delay_s", 0.0, "Sleep this long per message, s")
        self.input_depth = self.param("input_depth", 10, "Depth of the input queue")
        self.declare_flow_params()

    def on_block(self, block):
        time.sleep(self.delay_s)
        self.emit(self.out, block)
        if self.counters["published/test/b"] == MID_RUN_BLOCKS:
            self.get_logger().info(MID_RUN)


class ChainLinger(ChainA):
    """A's work, but it stays up once its streams have ended (as a node stuck at shutdown
    would): the run must still end."""
    default_name = "chain_linger"
    exit_when_inputs_end = False


class ChainDeaf(ChainA):
    """A's work, then, its streams ended and taken, stuck on the way out and deaf to
    SIGINT/SIGTERM (as a timetag process once stayed, in DDS teardown): only a kill ends it."""
    default_name = "chain_deaf"

    def finish(self):
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        while True:
            time.sleep(3600)   # stuck here: the stack dump before the kill must say so
