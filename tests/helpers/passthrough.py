"""Test-only stand-in for a calibration node: consumes every raw topic as a flow-controlled
consumer (optionally slowly) and, once every input has ended, publishes a solution-style
count of the blocks it processed."""
import time

from hipcal_msgs.msg import StationDelayCalibration

from hipcal_ros.convert import message_class
from hipcal_ros.nodes import qos
from hipcal_ros.nodes.base import HipcalNode
from hipcal_ros.topics import BY_NAME, RAW_TOPICS

OUT_TOPIC = "/hipcal/test/passthrough"


class PassThrough(HipcalNode):
    default_name = "passthrough"
    flow_inputs = tuple(t.name for t in RAW_TOPICS)
    flow_outputs = (OUT_TOPIC,)

    def __init__(self, **kwargs):
        super().__init__(self.default_name, **kwargs)
        self.delay_s = self.param("delay_s", 0.0, "Sleep this long per message (a slow consumer)")
        self.out = self.flow_output(StationDelayCalibration, OUT_TOPIC)
        self.seen = 0
        names = [t for t in self.param("topics", [""], "Contract topics to consume, each with "
                                       "its contract QoS (default: every raw topic)",
                                       element_type=str) if t] or [t.name for t in RAW_TOPICS]
        for name in names:
            topic = BY_NAME[name]
            self.subscribe_flow(message_class(topic.type), name, self.on_block,
                                qos.profile(topic.qos))

    def on_block(self, msg):
        if self.delay_s:
            time.sleep(self.delay_s)
        self.seen += 1
        self.counters["seen"] += 1

    def on_inputs_ended(self):
        # the last "solution": how many blocks this node processed
        self.publish_flow(self.out, StationDelayCalibration(station="ALL", n_samples=self.seen))
        super().on_inputs_ended()
