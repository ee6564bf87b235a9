"""``bag_record``: record topics into a ROS 2 bag (mcap or sqlite3) with rosbags.

Each topic is subscribed to as soon as it has a publisher in the ROS graph, with its
publishers' type and a QoS they are all compatible with (reliable when every publisher is,
else best effort); messages arrive as CDR bytes and are stamped with the receive time, as
``ros2 bag record`` does. A writer thread writes them as they come
(:class:`dula_deba_ros.inputs.bags.recording.BagWriter`).

Flush policy: every ``flush_period_s`` (0.5 s by default) what was written is made durable
(MCAP: the chunk is closed and the file flushed; sqlite3: committed; ``metadata.yaml``
rewritten), so a SIGKILL loses at most the messages of the last period: every message received
more than 1 s before the kill is in the bag. An sqlite3 bag is then readable as it is; an MCAP
bag lacks its footer, which ``dula-deba recover BAG`` adds (``dula-deba report`` and
``bag_replay`` read it without). Ctrl-C (SIGINT), SIGTERM, shutdown or ``max_messages`` close
the bag properly (``metadata.yaml`` and the MCAP footer written); the node logs the messages
received per topic and the number written.
"""
import json
import pathlib
import queue
import threading

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.inputs.bags.files import STORAGES
from dula_deba_ros.inputs.bags.recording import BagWriter
from dula_deba_ros.nodes.bag_playback import message_class
from dula_deba_ros.nodes.runner import declare, ParameterSpec, run_nodes

NODE_NAME = 'bag_record'
_END = object()

PARAMETERS = (
    ParameterSpec('bag', '', 'the bag directory to create (must not exist)', read_only=True,
                  required=True),
    ParameterSpec('topics', [], 'the topics to record', read_only=True, list_of_str=True,
                  required=True),
    ParameterSpec('storage', 'mcap', f'storage format, one of {sorted(STORAGES)}',
                  read_only=True, choices=tuple(sorted(STORAGES))),
    ParameterSpec('max_messages', 0, 'stop after this many messages; 0: until stopped',
                  read_only=True, at_least=0),
    ParameterSpec('qos_depth', 1000, 'subscription queue depth', read_only=True, above=0),
    ParameterSpec('discovery_period_s', 0.2, 'how often to look for the topics, s',
                  read_only=True, above=0),
    ParameterSpec('flush_period_s', 0.5, 'make the bag durable this often, s (a kill loses '
                  'at most this much)', read_only=True, above=0),
    ParameterSpec('exit_when_done', True, 'stop the process after max_messages',
                  read_only=True),
)


class BagRecord(Node):
    """The recorder node; see the module docstring. Keyword arguments go to ``Node``."""

    def __init__(self, **kwargs):
        """Check the parameters, start the writer thread and look for the topics."""
        super().__init__(NODE_NAME, **kwargs)
        self._values = values = declare(self, PARAMETERS)
        if pathlib.Path(values['bag']).exists():
            raise ConfigError(f'parameter bag: {values["bag"]} exists already; not '
                              'overwriting a bag')
        self._wanted = [self.resolve_topic_name(t) for t in values['topics']]
        self.recorded = 0
        self.received = {topic: 0 for topic in self._wanted}
        self.written = 0
        self.exit_status = 0
        self.finished = False
        self._queue = queue.Queue()
        self._topic_subscriptions = {}
        self._closed = False
        self._writer = threading.Thread(target=self._write, name='bag_record', daemon=True)
        self._writer.start()
        self._timer = self.create_timer(values['discovery_period_s'], self._discover)
        self._discover()

    def _discover(self) -> None:
        """Subscribe to every wanted topic that has appeared, with its publishers' QoS."""
        types = dict(self.get_topic_names_and_types())
        for topic in self._wanted:
            if topic in self._topic_subscriptions or not types.get(topic):
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                # Only a subscriber so far: the publishers' QoS is not known yet (subscribing
                # best effort now would lose every sample a lossy link drops).
                continue
            msgtype = types[topic][0]
            reliable = all(
                i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
            qos = QoSProfile(depth=self._values['qos_depth'], reliability=(
                ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT))
            self._topic_subscriptions[topic] = self.create_subscription(
                message_class(msgtype), topic,
                lambda data, t=topic, m=msgtype: self._receive(t, m, data), qos, raw=True)
            self.get_logger().info(f'recording {topic} ({msgtype})')
        if len(self._topic_subscriptions) == len(self._wanted):
            self._timer.cancel()

    def _receive(self, topic: str, msgtype: str, data: bytes) -> None:
        limit = self._values['max_messages']
        if self._closed or (limit and self.recorded >= limit):
            return
        self._queue.put((topic, self.get_clock().now().nanoseconds, msgtype, data))
        self.recorded += 1
        self.received[topic] += 1
        if limit and self.recorded >= limit:
            self._finish()

    def _write(self) -> None:
        """The writer thread: write what comes, flush on the period, close at the end mark."""
        period = self._values['flush_period_s']
        try:
            writer = BagWriter(self._values['bag'], storage=self._values['storage'],
                               flush_period_s=period)
        except Exception as error:  # noqa: B902 - report, never die silently in a thread
            self._fail(error)
            return
        try:
            while True:
                try:
                    item = self._queue.get(timeout=period / 4)
                except queue.Empty:
                    writer.flush_if_due()
                    continue
                if item is _END:
                    break
                writer.write(*item)
                self.written += 1
        except Exception as error:  # noqa: B902
            self._fail(error)
        finally:
            try:
                writer.close()
            except Exception as error:  # noqa: B902
                self._fail(error)

    def _fail(self, error: Exception) -> None:
        self.exit_status = 1
        self.get_logger().error(f'cannot write {self._values["bag"]}: {error}')
        self.finished = True

    def _finish(self) -> None:
        """Stop taking messages and close the bag; mark the node finished if asked."""
        if not self._closed:
            self._closed = True
            self._queue.put(_END)
            self._writer.join(timeout=30.0)
            self.get_logger().info(f'received {json.dumps(self.received)}; wrote '
                                   f'{self.written} messages to {self._values["bag"]}')
        self.finished = self.finished or bool(self._values['exit_when_done'])

    def close(self) -> None:
        """Close the bag (on shutdown)."""
        self._finish()


def main(args=None) -> int:
    """Record until Ctrl-C, shutdown or ``max_messages``; return the exit status."""
    return run_nodes([BagRecord], args)


if __name__ == '__main__':
    raise SystemExit(main())
