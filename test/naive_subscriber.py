"""A plain rclpy subscriber as users write one, for the QoS tests: counts until SIGINT.

``python naive_subscriber.py TOPIC... --ros-args ...``: reliable, keep-last 10, decoded
messages, a plain spin loop; prints ``{topic: count}`` as a JSON line on SIGUSR1 (and goes on)
and on SIGINT (and ends). The type of each topic
is taken from its name (``*_gradient``: JointState, ``assessment``: DiagnosticArray, else
Float64).
"""
import json
import signal
import sys

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64


def main() -> int:
    """Subscribe to the topics named on the command line and count their messages."""
    asked = []
    # Before anything can see this process: a SIGUSR1 before the handler would end it.
    signal.signal(signal.SIGUSR1, lambda *_: asked.append(True))
    args = rclpy.utilities.remove_ros_args(sys.argv)[1:]
    rclpy.init()
    node = rclpy.create_node('naive_subscriber')
    counts = {topic: 0 for topic in args}

    def counter(topic):
        def count(_):
            counts[topic] += 1
        return count

    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    for topic in args:
        kind = (JointState if topic.endswith('_gradient') else
                DiagnosticArray if topic.endswith('assessment') else Float64)
        node.create_subscription(kind, topic, counter(topic), qos)
    try:
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.05)
            if asked:
                asked.clear()
                print(json.dumps(counts), flush=True)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    print(json.dumps(counts), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
