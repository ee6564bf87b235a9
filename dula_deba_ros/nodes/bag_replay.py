"""``bag_replay``: play a ROS 2 bag (mcap or sqlite3, read with rosbags) onto its topics.

Messages go out at the recorded spacing divided by ``rate``, on the bag's (fully qualified)
topic names, as CDR bytes, so any message type plays. A playback thread does the timing; the
executor thread stays free. A truncated or damaged bag plays up to the damage, then the node
logs an error saying how many messages it played and exits with status 1 (with
``exit_when_done``); a missing or unreadable bag is an error at start-up (status 2).
"""
import threading
import time

from rclpy.node import Node
from rclpy.qos import QoSProfile

from dula_deba_ros.exceptions import InputFileError
from dula_deba_ros.inputs.bags.files import bag_connections, qualified_topic, read_messages
from dula_deba_ros.nodes.bag_playback import check_rate, message_class, schedule
from dula_deba_ros.nodes.runner import declare, ParameterSpec, run_nodes

NODE_NAME = 'bag_replay'
EXIT_DAMAGED_BAG = 1

PARAMETERS = (
    ParameterSpec('bag', '', 'the bag directory or storage file (.mcap, .db3) to play',
                  read_only=True, required=True),
    ParameterSpec('rate', 1.0, 'multiple of the recorded rate (2.0: twice as fast)',
                  read_only=True, check=check_rate),
    ParameterSpec('topics', [], 'topics to play; empty: all', read_only=True,
                  list_of_str=True),
    ParameterSpec('loop', False, 'start again at the end', read_only=True),
    ParameterSpec('wait_for_subscribers', 0, 'wait until every topic has this many '
                  'subscribers before playing (at most wait_timeout_s)', read_only=True),
    ParameterSpec('wait_timeout_s', 10.0, 'longest wait for subscribers, s', read_only=True,
                  at_least=0),
    ParameterSpec('start_delay_s', 0.0, 'pause before the first message, s', read_only=True,
                  at_least=0),
    ParameterSpec('qos_depth', 100, 'publisher queue depth (reliable, volatile)',
                  read_only=True, at_least=1),
    ParameterSpec('exit_when_done', True, 'stop the process when the bag has played',
                  read_only=True),
)


class BagReplay(Node):
    """The replay node; see the module docstring. Keyword arguments go to ``Node``."""

    def __init__(self, **kwargs):
        """Check the bag and the parameters, create the publishers, start the playback."""
        super().__init__(NODE_NAME, **kwargs)
        self._values = values = declare(self, PARAMETERS)
        topics = values['topics'] or None
        # Fail at start-up on a missing bag or topic: read the first message.
        next(iter(read_messages(values['bag'], topics)), None)
        self._qos = QoSProfile(depth=values['qos_depth'])
        self._lock = threading.Lock()
        self._topic_publishers = {}
        for connection in bag_connections(values['bag']) or ():
            if topics is None or connection.topic in map(qualified_topic, topics):
                self._publisher(connection.topic, connection.msgtype)
        self.played = 0
        self.exit_status = 0
        self.finished = False
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play, name='bag_replay', daemon=True)
        self._thread.start()

    def _publisher(self, topic: str, msgtype: str):
        with self._lock:
            if topic not in self._topic_publishers:
                self._topic_publishers[topic] = self.create_publisher(
                    message_class(msgtype), topic, self._qos)
            return self._topic_publishers[topic]

    def _wait_for_subscribers(self) -> None:
        wanted = self._values['wait_for_subscribers']
        deadline = time.monotonic() + self._values['wait_timeout_s']
        while wanted > 0 and not self._stop.is_set():
            with self._lock:
                counts = {t: p.get_subscription_count() for t, p in self._topic_publishers.items()}
            if counts and min(counts.values()) >= wanted:
                return
            if time.monotonic() > deadline:
                self.get_logger().warning(f'playing without {wanted} subscribers: {counts}')
                return
            self._stop.wait(0.05)

    def _play(self) -> None:
        """Play the bag (again with ``loop``), then mark the node finished."""
        values = self._values
        try:
            self._wait_for_subscribers()
            self._stop.wait(values['start_delay_s'])
            while not self._stop.is_set():
                self._play_once()
                if not values['loop']:
                    break
            self.get_logger().info(f'played {self.played} messages from {values["bag"]}')
        except InputFileError as error:
            self.get_logger().error(f'{error}; played {self.played} messages')
            self.exit_status = EXIT_DAMAGED_BAG
        except Exception as error:  # noqa: B902 - report, never die silently in a thread
            self.get_logger().error(f'replay failed after {self.played} messages: {error!r}')
            self.exit_status = EXIT_DAMAGED_BAG
        finally:
            self.finished = bool(values['exit_when_done'])

    def _play_once(self) -> None:
        start = time.monotonic()
        for item in schedule(self._values['bag'], self._values['topics'] or None,
                             self._values['rate']):
            delay = start + item.offset_s - time.monotonic()
            if delay > 0 and self._stop.wait(delay):
                return
            if self._stop.is_set():
                return
            self._publisher(item.topic, item.msgtype).publish(item.data)
            self.played += 1

    def close(self) -> None:
        """Stop the playback thread and wait for it."""
        self._stop.set()
        self._thread.join(timeout=5.0)


def main(args=None) -> int:
    """Run the node until the bag has played, Ctrl-C or shutdown; return the exit status."""
    return run_nodes([BagReplay], args)


if __name__ == '__main__':
    raise SystemExit(main())
