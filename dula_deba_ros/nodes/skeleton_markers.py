"""Risk-coloured skeletons, the suggested posture's ghost and the KUKA arms as markers.

Every marker is in one frame, the ``frame_id`` parameter (default ``world``: the human model's
world, x forward, y left, z up, floor at z = 0; :mod:`dula_deba_ros.kinematics.skeleton`), so
RViz and Foxglove show them without TF. The geometry and the colours come from the ROS-free
:mod:`dula_deba_ros.kinematics.skeleton`; this module copies them into messages and gives the
monitor, the optimizer and the cell each a small publisher to hook in:

* :class:`SkeletonPublisher` (``ergonomics_monitor``): ``ergonomics/skeleton``, namespace
  ``skeleton``: id 0 a LINE_LIST of the segments (two points and two colours per segment, in
  :data:`~dula_deba_ros.kinematics.skeleton.SEGMENTS` order), id 1 a SPHERE for the head, id
  2 a TEXT_VIEW_FACING above the head (``RULA 5 (right): investigate and change soon``);
  ``human/robot_description`` (std_msgs/String, transient local), the human model's URDF.
* :class:`GhostPublisher` (``posture_optimizer``): ``ergonomics/suggested_skeleton``
  (transient local), the latest ``optimal_posture`` as the same LINE_LIST in translucent blue.
* :class:`TeleopMarkers` (``teleop_sim``): ``teleop/markers``, namespaces ``leader`` and
  ``follower`` (LINE_STRIP base -> joints -> flange) and ``target`` (SPHERE);
  ``leader/robot_description`` and ``follower/robot_description``, the KUKA URDF.

Each publishes at most ``markers_max_rate_hz`` arrays per second (0: every update) and only
while someone subscribes.
"""
import pathlib
import time

from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA, String
from visualization_msgs.msg import Marker, MarkerArray

from dula_deba_ros.kinematics.skeleton import (
    RISK_COLORS, SEGMENT_NAMES, segment_parts, SEGMENTS, SkeletonModel)
from dula_deba_ros.nodes.runner import LATCHED_QOS, ParameterSpec

SKELETON_TOPIC = 'ergonomics/skeleton'
GHOST_TOPIC = 'ergonomics/suggested_skeleton'
TELEOP_TOPIC = 'teleop/markers'
SKELETON_METHODS = ('rula', 'reba')
GHOST_COLOR = (0.3, 0.6, 1.0, 0.35)
UNSCORED_COLOR = (0.6, 0.6, 0.6, 1.0)
LEADER_COLOR = (0.25, 0.45, 0.85, 1.0)
FOLLOWER_COLOR = (0.55, 0.55, 0.6, 1.0)
TARGET_COLOR = (0.1, 0.8, 0.3, 0.8)
LINE_WIDTH_M = 0.035


def skeleton_parameter_specs() -> list:
    """The monitor's parameters of the skeleton (beside its frame_id and markers_max_rate_hz)."""
    return [
        ParameterSpec('skeleton', True, f'publish the risk-coloured stick figure on '
                      f'{SKELETON_TOPIC}'),
        ParameterSpec('skeleton_method', 'rula', f'part scores that colour the skeleton, one '
                      f'of {SKELETON_METHODS}', read_only=True, choices=SKELETON_METHODS),
    ]


def teleop_marker_parameter_specs() -> list:
    """The cell's parameters of its markers."""
    return [ParameterSpec('markers_max_rate_hz', 30.0, f'most arrays per second on '
                          f'{TELEOP_TOPIC}; 0: every tick', read_only=True, at_least=0)]


def _color(rgba) -> ColorRGBA:
    r, g, b, a = (float(v) for v in rgba)
    return ColorRGBA(r=r, g=g, b=b, a=a)


def _point(xyz) -> Point:
    x, y, z = (float(v) for v in xyz)
    return Point(x=x, y=y, z=z)


def _marker(ns: str, marker_id: int, kind: int, rgba, scale_m, stamp, frame_id: str,
            at_m=None, **fields) -> Marker:
    """A marker to add in ``frame_id``, unrotated, at ``at_m`` (m; None: the origin).

    ``scale_m`` is its scale (x, y, z), m; ``fields`` are other Marker fields (``text``).
    """
    marker = Marker(ns=ns, id=marker_id, type=kind, action=Marker.ADD, color=_color(rgba),
                    **fields)
    marker.scale.x, marker.scale.y, marker.scale.z = scale_m
    marker.header.stamp, marker.header.frame_id = stamp, frame_id
    if at_m is not None:
        marker.pose.position = _point(at_m)
    marker.pose.orientation.w = 1.0
    return marker


class _RateGate:
    """At most ``rate_hz`` passes per second (0: every call), while ``publisher`` is heard."""

    def __init__(self, publisher, rate_hz: float):
        self._publisher, self._period_s, self._last_s = publisher, 0.0, -float('inf')
        if rate_hz > 0:
            self._period_s = 1.0 / rate_hz

    def passes(self) -> bool:
        now = time.monotonic()
        if now - self._last_s < self._period_s or self._publisher.get_subscription_count() == 0:
            return False
        self._last_s = now
        return True


def figure_markers(figure, colors, stamp, frame_id: str, ns: str = 'skeleton',
                   text: str = '') -> MarkerArray:
    """The stick figure as markers.

    Args:
        figure: A :class:`~dula_deba_ros.kinematics.skeleton.Figure` (world frame, m).
        colors: One RGBA (0..1) per segment of :data:`SEGMENTS`.
        stamp: Header stamp.
        frame_id: Header frame.
        ns: Marker namespace.
        text: Text above the head; empty: no text marker.

    Returns:
        id 0 the LINE_LIST (``points[2 i]``, ``points[2 i + 1]`` the start and end of segment
        ``i``, ``colors`` alike), id 1 the head SPHERE, id 2 the TEXT_VIEW_FACING.
    """
    lines = _marker(ns, 0, Marker.LINE_LIST, colors[0], (LINE_WIDTH_M, 0.0, 0.0), stamp,
                    frame_id)
    for start, end, rgba in zip(figure.start_m, figure.end_m, colors):
        lines.points += [_point(start), _point(end)]
        lines.colors += [_color(rgba), _color(rgba)]
    head_index = SEGMENT_NAMES.index('head')
    markers = [lines, _marker(ns, 1, Marker.SPHERE, colors[head_index], (0.2, 0.2, 0.2), stamp,
                              frame_id, figure.end_m[head_index])]
    if text:
        markers.append(_marker(ns, 2, Marker.TEXT_VIEW_FACING, (1.0, 1.0, 1.0, 1.0),
                               (0.0, 0.0, 0.08), stamp, frame_id, figure.head_top_m, text=text))
    return MarkerArray(markers=markers)


class SkeletonPublisher:
    """The monitor's skeleton on ``ergonomics/skeleton`` and the human's description.

    Args:
        node: The monitor node.
        values: Its parameter values, validated (``skeleton``, ``skeleton_method``,
            ``frame_id``, ``markers_max_rate_hz``).
        methods: The methods the monitor scores.
        human: Its human model.
    """

    def __init__(self, node, values: dict, methods, human):
        """Create the publishers; publish the description once (transient local)."""
        method = values['skeleton_method']
        self._values, self._method = values, method
        self._enabled = bool(values['skeleton']) and method in methods
        if values['skeleton'] and not self._enabled:
            node.get_logger().warning(f'no skeleton: skeleton_method {method} is not among '
                                      f'the methods scored ({", ".join(methods)})')
        self._model = SkeletonModel(human)
        self._publisher = node.create_publisher(MarkerArray, SKELETON_TOPIC, 10)
        self._gate = _RateGate(self._publisher, values['markers_max_rate_hz'])
        self._description = node.create_publisher(String, 'human/robot_description',
                                                  LATCHED_QOS)
        # The human model's URDF (example-robot-data's, at its nominal size).
        from example_robot_data.robots_loader import HumanLoader
        self._description.publish(String(data=pathlib.Path(HumanLoader().df_path).read_text()))

    def publish(self, assessment, stamp) -> None:
        """Publish the skeleton of the batch's last posture, if due."""
        if not self._enabled or not self._gate.passes():
            return
        # The method's status of the last posture: its part scores ('right.upper_arm': '3'),
        # score, side and level, as the assessment publishes them.
        method = self._method
        values = dict(assessment.statuses(-1)[list(assessment.results).index(method)].values)
        words = values['action' if method == 'rula' else 'risk']
        text = f'{method.upper()} {values["score"]} ({values["side"]}): {words}'
        # RGBA per segment from the part scores ('<side>.<part>' keys); grey if missing.
        risk, _ = segment_parts(values, method)
        colors = [RISK_COLORS[r] if r >= 0 else UNSCORED_COLOR for r in risk]
        figure = self._model.figure(assessment.angles_rad[-1])
        self._publisher.publish(figure_markers(figure, colors, stamp, self._values['frame_id'],
                                               text=text))


class GhostPublisher:
    """The optimizer's suggested posture as a translucent skeleton in ``world`` (transient local).

    Args:
        node: The optimizer node.
        human: Its human model.
    """

    def __init__(self, node, human):
        """Create the publisher."""
        self._model = SkeletonModel(human)
        self._publisher = node.create_publisher(MarkerArray, GHOST_TOPIC, LATCHED_QOS)

    def publish(self, angles_rad, stamp) -> None:
        """Publish the ghost of a canonical posture (22,), radians."""
        figure = self._model.figure(angles_rad)
        self._publisher.publish(figure_markers(figure, [GHOST_COLOR] * len(SEGMENTS), stamp,
                                               'world', ns='suggested'))


def arm_markers(points_m, ns: str, rgba, stamp, frame_id: str) -> list:
    """A KUKA arm as a LINE_STRIP (id 0) and a SPHERE_LIST of its joints (id 1)."""
    strip = _marker(ns, 0, Marker.LINE_STRIP, rgba, (0.06, 0.0, 0.0), stamp, frame_id)
    joints = _marker(ns, 1, Marker.SPHERE_LIST, rgba, (0.09, 0.09, 0.09), stamp, frame_id)
    for marker in (strip, joints):
        marker.points = [_point(p) for p in points_m]
    return [strip, joints]


class TeleopMarkers:
    """The cell's leader and follower arms and the follower's target on ``teleop/markers``.

    Args:
        node: The ``teleop_sim`` node.
        cell: Its :class:`~dula_deba_ros.simulation.teleop_cell.TeleopCell` (``leader`` and
            ``follower`` KukaModels, placed in the world).
        values: Its parameter values (``frame_id``, ``markers_max_rate_hz``).
    """

    def __init__(self, node, cell, values: dict):
        """Create the publishers; publish the KUKA descriptions once (transient local)."""
        self._cell, self._frame_id = cell, values['frame_id']
        self._publisher = node.create_publisher(MarkerArray, TELEOP_TOPIC, 10)
        self._gate = _RateGate(self._publisher, values['markers_max_rate_hz'])
        urdf = pathlib.Path(cell.leader.path).read_text()
        self._descriptions = [node.create_publisher(String, f'{arm}/robot_description',
                                                    LATCHED_QOS) for arm in ('leader', 'follower')]
        for publisher in self._descriptions:
            publisher.publish(String(data=urdf))

    def publish(self, state, stamp) -> None:
        """Publish the arms of a cell state (``leader_q``, ``follower_q``, target), if due."""
        if not self._gate.passes():
            return
        markers = (arm_markers(self._cell.leader.chain_m(state.leader_q), 'leader',
                               LEADER_COLOR, stamp, self._frame_id)
                   + arm_markers(self._cell.follower.chain_m(state.follower_q),
                                 'follower', FOLLOWER_COLOR, stamp, self._frame_id))
        target = _marker('target', 0, Marker.SPHERE, TARGET_COLOR, (0.06, 0.06, 0.06), stamp,
                         self._frame_id, state.follower_target_m)
        self._publisher.publish(MarkerArray(markers=markers + [target]))
