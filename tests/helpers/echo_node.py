"""Test-only node: republishes each /rt/<Type> it is told about on /rt_echo/<Type>.

Built on the project scaffolding (HipcalNode + run) so that a real, separate process
exercises parameters, QoS, diagnostics and signal handling.
"""
import sys

from hipcal_ros.convert import message_class
from hipcal_ros.nodes import qos
from hipcal_ros.nodes.base import HipcalNode, run


class EchoNode(HipcalNode):
    def __init__(self):
        super().__init__("echo")
        self.types = self.param("types", [""], "Types pkg/msg/Type to echo")
        self.prefix = self.param("prefix", "/rt", "Topic prefix to listen on")
        self.subs = []
        self.pubs = {}
        for type_name in self.types:
            cls = message_class(type_name)
            name = type_name.split("/")[-1]
            pub = self.create_publisher(cls, f"{self.prefix}_echo/{name}", qos.SOLUTION)
            self.subs.append(self.create_subscription(
                cls, f"{self.prefix}/{name}", lambda msg, pub=pub: self.echo(pub, msg),
                qos.SOLUTION))
        self.get_logger().info(f"echoing {len(self.types)} type(s)")

    def echo(self, pub, msg):
        pub.publish(msg)
        self.counters["echoed"] += 1

    def diagnostic_values(self):
        return {"types": len(self.types)}


if __name__ == "__main__":
    sys.exit(run(EchoNode))
