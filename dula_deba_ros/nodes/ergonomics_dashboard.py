"""``ergonomics_dashboard``: the monitor, the optimizer and the cell, live in a browser.

Serves a read-only page on ``http://<host>:<port>/`` (default ``127.0.0.1:8765``; any other
address needs a token, see :mod:`dula_deba_ros.dashboard.server`) and pushes frames over a
WebSocket, at most ``max_rate_hz`` (<= 30) a second per client, the newest only. It subscribes
and never scores:

* ``ergonomics/assessment`` (diagnostic_msgs/DiagnosticArray): the four scores and their
  action/risk levels, the stamp of the scored joint state;
* ``ergonomics/skeleton`` (visualization_msgs/MarkerArray): the body, segment by segment in
  its part's risk colour, drawn from the front and the side;
* ``ergonomics/<gradient_method>_gradient`` (sensor_msgs/JointState): the three joints to
  change first and which way;
* ``optimal_posture`` (sensor_msgs/JointState) and ``ergonomics/suggested_skeleton``
  (MarkerArray), both transient local: the suggested posture;
* ``teleop/state`` (std_msgs/String, JSON): the cell's phase, progress and task error.

Intake is decimated too: every subscription keeps only the newest message (depth 1, ``raw``:
the serialized bytes), and the executor wakes once per frame period (``spin_period_s``, see
:func:`dula_deba_ros.nodes.runner.run_nodes`), not once per message: each wake-up takes at
most the newest message of each topic. A message tells the server that there is news
(:meth:`~dula_deba_ros.dashboard.server.DashboardServer.notify`: once a frame, a flag check
after that), so any executor loop serves the page. A frame
deserializes what changed when it is built, so 100 Hz of input costs at most 30 copies a
second per topic.
A message that cannot be read is counted and logged (throttled), never fatal. Publishes
``ergonomics/dashboard_status`` (DiagnosticArray, every ``status_period_s``): clients, frames
sent and dropped, connections refused or closed and why.
"""
import json

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import Marker, MarkerArray

from dula_deba_ros.dashboard import frames
from dula_deba_ros.dashboard.server import DashboardServer, make_config, MAX_RATE_HZ
from dula_deba_ros.exceptions import ConfigError
from dula_deba_ros.nodes.diagnostic_cdr import diagnostic_array, OK, StatusContent
from dula_deba_ros.nodes.runner import (
    declare, LATCHED_QOS, ParameterSpec, run_nodes, stamp_ns)

NODE_NAME = 'ergonomics_dashboard'

PARAMETERS = (
    ParameterSpec('host', '127.0.0.1', 'address to serve on; not loopback: a token is '
                  'required', read_only=True),
    ParameterSpec('port', 8765, 'TCP port; 0: any free one', read_only=True),
    ParameterSpec('token', '', 'token for the page and the WebSocket (?token=); empty: none '
                  'on loopback, a random one printed at start elsewhere', read_only=True),
    ParameterSpec('max_rate_hz', MAX_RATE_HZ, 'most frames per second to each client, <= 30',
                  read_only=True),
    ParameterSpec('max_clients', 32, 'most WebSockets open at once', read_only=True),
    ParameterSpec('max_clients_per_address', 8, 'most WebSockets open at once from one '
                  'address', read_only=True),
    ParameterSpec('heartbeat_s', 5.0, 'ping interval; no pong within half of it closes the '
                  'client, s', read_only=True),
    ParameterSpec('send_timeout_s', 2.0, 'a send stuck this long closes the client, s',
                  read_only=True),
    ParameterSpec('gradient_method', 'dula', 'surrogate whose gradient ranks the joints to '
                  'change: dula or deba', read_only=True, choices=('dula', 'deba')),
    ParameterSpec('status_period_s', 1.0, 'period of ergonomics/dashboard_status, s',
                  read_only=True, above=0),
    ParameterSpec('error_throttle_s', 5.0, 'at most one error log per this many seconds',
                  read_only=True),
)

# Topic, message type, QoS (depth 1: the newest wins), and the frame field it feeds.
_TOPICS = (
    ('ergonomics/assessment', DiagnosticArray, 1, 'assessment'),
    ('ergonomics/skeleton', MarkerArray, 1, 'skeleton'),
    ('ergonomics/suggested_skeleton', MarkerArray, LATCHED_QOS, 'ghost'),
    ('optimal_posture', JointState, LATCHED_QOS, 'suggested'),
    ('teleop/state', String, 1, 'teleop'),
)


class ErgonomicsDashboard(Node):
    """The dashboard node; see the module docstring. Keyword arguments go to ``Node``."""

    def __init__(self, **kwargs):
        """Check the parameters, subscribe, start the web server and print its address."""
        super().__init__(NODE_NAME, **kwargs)
        self._values = values = declare(self, PARAMETERS)
        config = make_config(**{k: values[k] for k in (
            'host', 'port', 'token', 'max_rate_hz', 'max_clients', 'max_clients_per_address',
            'heartbeat_s', 'send_timeout_s')})
        self._raw = {}
        self._parsed = {}
        self.bad_messages = 0
        topics = _TOPICS + ((f'ergonomics/{values["gradient_method"]}_gradient', JointState,
                             1, 'gradient'),)
        self._types = {field: kind for _, kind, _, field in topics}
        for topic, kind, qos, field in topics:
            self.create_subscription(kind, topic, lambda raw, f=field: self._keep(f, raw),
                                     qos, raw=True)
        self._status_pub = self.create_publisher(DiagnosticArray,
                                                 'ergonomics/dashboard_status', 10)
        self.server = DashboardServer(config, self._snapshot)
        self.url = self.server.start()
        self.create_timer(values['status_period_s'], self._publish_status)
        # A process of dashboards only is woken once per frame period (run_nodes).
        self.spin_period_s = 1.0 / config.max_rate_hz
        # The address goes to stdout as well as the log: `make demo` and a shell show it.
        print(f'ergonomics_dashboard: open {self.url}', flush=True)
        self.get_logger().info(f'serving the dashboard on {self.url}')

    def _keep(self, field: str, raw: bytes) -> None:
        self._raw[field] = raw
        self.server.notify()

    def _parse(self, field: str):
        """The newest message of ``field`` as frame content (cached until a new one comes)."""
        raw = self._raw.get(field)
        parsed_raw, content = self._parsed.get(field, (None, None))
        if raw is parsed_raw:  # nothing came yet, or parsed already
            return content
        try:
            content = getattr(self, f'_content_{field}')(
                deserialize_message(raw, self._types[field]))
        except Exception as error:  # noqa: B902 - a bad message is counted, never fatal
            self.bad_messages += 1  # only the server's thread writes it
            self.get_logger().error(f'{field}: message not shown: {error}',
                                    throttle_duration_sec=self._values['error_throttle_s'])
            content = None
        self._parsed[field] = (raw, content)
        return content

    def _snapshot(self):
        """The newest frame (runs in the server's thread)."""
        assessment = self._parse('assessment')
        if assessment is None and self._parse('teleop') is None:
            return None
        gradient = self._parse('gradient')
        suggested = self._parse('suggested')
        return dict(
            assessment or {'stamp_ns': None, 'scores': {}, 'error': None},
            skeleton=self._parse('skeleton'), ghost=self._parse('ghost'),
            top_joints=None if gradient is None else {
                'method': self._values['gradient_method'], 'joints': gradient['top']},
            suggested=None if suggested is None else frames.suggestion_of(
                current=(gradient or {}).get('posture'), **suggested),
            teleop=self._parse('teleop'))

    # -- message contents (each from one message; no scoring) ------------------------------

    def _content_assessment(self, msg: DiagnosticArray) -> dict:
        statuses = [(s.name, s.level[0] if isinstance(s.level, bytes) else int(s.level),
                     s.message, {kv.key: kv.value for kv in s.values}) for s in msg.status]
        scores, error = frames.scores_of(statuses)
        return {'stamp_ns': stamp_ns(msg.header.stamp), 'scores': scores, 'error': error}

    def _content_skeleton(self, msg: MarkerArray):
        lines = next((m for m in msg.markers if m.type == Marker.LINE_LIST), None)
        if lines is None:
            return None
        text = next((m.text for m in msg.markers if m.type == Marker.TEXT_VIEW_FACING), '')
        return {'stamp_ns': stamp_ns(lines.header.stamp), 'text': text,
                'segments': frames.segments_of([(p.x, p.y, p.z) for p in lines.points],
                                               [(c.r, c.g, c.b, c.a) for c in lines.colors])}

    _content_ghost = _content_skeleton

    def _content_gradient(self, msg: JointState) -> dict:
        if len(msg.effort) != len(msg.name) or len(msg.position) != len(msg.name):
            raise ConfigError(f'gradient has {len(msg.name)} names, {len(msg.position)} '
                              f'positions and {len(msg.effort)} efforts')
        return {'posture': dict(zip(msg.name, msg.position)),
                'top': frames.top_joints(msg.name, msg.position, msg.effort)}

    def _content_suggested(self, msg: JointState) -> dict:
        if len(msg.position) != len(msg.name):
            raise ConfigError(f'optimal_posture has {len(msg.name)} names and '
                              f'{len(msg.position)} positions')
        return {'names': list(msg.name), 'suggested_rad': list(msg.position),
                'stamp_ns': stamp_ns(msg.header.stamp)}

    def _content_teleop(self, msg: String) -> dict:
        state = json.loads(msg.data)
        if not isinstance(state, dict):
            raise ValueError('teleop/state is not a JSON object')
        keep = ('task', 'time_s', 'phase', 'progress', 'task_error_m', 'clutches',
                'suggestions')
        return {k: state[k] for k in keep if k in state}

    # -- status ------------------------------------------------------------------------------

    def _publish_status(self) -> None:
        stats = self.server.stats()
        stats['bad_messages'] = self.bad_messages
        closed = stats['closed_garbage'] + stats['closed_slow']
        status = StatusContent(
            'ergonomics: dashboard', OK, f'{stats["clients"]} clients on '
            f'{self.server.url.split("?")[0]}; {closed} closed, {stats["refused"]} refused',
            tuple((k, str(v)) for k, v in sorted(stats.items())))
        self._status_pub.publish(diagnostic_array(
            [status], self.get_clock().now().to_msg(), 'dashboard'))

    def close(self) -> None:
        """Stop the web server (close every connection, join its thread)."""
        self.server.stop()


def main(args=None) -> int:
    """Run the node until Ctrl-C or shutdown; return the exit status."""
    return run_nodes([ErgonomicsDashboard], args)


if __name__ == '__main__':
    raise SystemExit(main())
