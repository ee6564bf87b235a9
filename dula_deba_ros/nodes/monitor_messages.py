"""Messages of the ergonomics monitor, built from the core's plain results.

The monitor's scoring core (:mod:`dula_deba_ros.nodes.assessment`,
:mod:`dula_deba_ros.nodes.gradient_arrows`) returns strings, levels and arrays; this module
copies them into ``diagnostic_msgs``, ``sensor_msgs`` and ``visualization_msgs`` messages.
:class:`GradientBuilder` keeps its message and only overwrites the values (publishing
serializes a message at once, so reusing it is safe), and writes it as CDR bytes; the
assessment's are :mod:`dula_deba_ros.nodes.diagnostic_cdr`'s.
"""
import array

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
import numpy as np
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.inputs.bags import STAMP
from dula_deba_ros.nodes.diagnostic_cdr import reads_back
from dula_deba_ros.nodes.gradient_arrows import GROUP_NAMES
from dula_deba_ros.nodes.skeleton_markers import _marker

HARDWARE_ID = 'human'
# Arrow colours (RGBA) per surrogate, as in the paper's figures: DULA orange, DEBA violet.
ARROW_COLORS = {'dula': (1.0, 0.5, 0.0, 1.0), 'deba': (0.6, 0.2, 0.9, 1.0)}
_CANONICAL_NAMES = list(CANONICAL_JOINTS)


class GradientBuilder:
    """Builds the gradient JointStates (canonical names), reusing one message.

    :meth:`cdr` gives the same message as CDR bytes, for publishing raw: only the stamp and
    the two arrays change from one message to the next, so the bytes are a template that
    ``serialize_message`` wrote once (the 22 names), with those three overwritten; rclpy's
    conversion of the names took a fifth of each publish. ``cdr`` is None where the template's
    bytes do not read back as the message on this middleware (checked at construction), or
    where ``as_cdr`` is false.
    """

    def __init__(self, as_cdr: bool = True):
        """Create the message with the canonical names, and the CDR template."""
        self._msg = JointState(name=_CANONICAL_NAMES)
        self.cdr = self._cdr if as_cdr and self._make_template() else None

    def build(self, angles_rad, gradient, stamp) -> JointState:
        """Return the JointState: posture (rad) as position, gradient (score/rad) as effort."""
        msg = self._msg
        msg.header.stamp = stamp
        msg.position = array.array('d', angles_rad.astype(float).tobytes())
        msg.effort = array.array('d', gradient.astype(float).tobytes())
        return msg

    def _make_template(self) -> bool:
        """Locate the stamp and the arrays in serialized bytes; whether they read back."""
        n = len(_CANONICAL_NAMES)
        position, effort = np.arange(1.0, n + 1.0) / 7.0, -np.arange(1.0, n + 1.0) / 9.0
        stamp = Time(sec=1234567, nanosec=7654321)
        data = serialize_message(self.build(position, effort, stamp))
        marks = [data.find(STAMP.pack(stamp.sec, stamp.nanosec)),
                 data.find(position.astype('<f8').tobytes()),
                 data.find(effort.astype('<f8').tobytes())]
        if min(marks) < 0:
            return False
        self._template, self._marks = bytearray(data), marks
        sample = position[::-1], effort[::-1], Time(sec=5, nanosec=6)
        return reads_back(self._cdr(*sample), self.build(*sample))

    def _cdr(self, angles_rad, gradient, stamp) -> bytes:
        """The JointState of :meth:`build` as CDR bytes."""
        data = self._template
        at_stamp, at_position, at_effort = self._marks
        STAMP.pack_into(data, at_stamp, stamp.sec, stamp.nanosec)
        size = 8 * len(_CANONICAL_NAMES)
        data[at_position:at_position + size] = np.asarray(angles_rad, dtype='<f8').tobytes()
        data[at_effort:at_effort + size] = np.asarray(gradient, dtype='<f8').tobytes()
        return bytes(data)


class MarkerBuilder:
    """Builds the gradient arrows (namespace ``<method>_gradient``, one id per joint group).

    Args:
        methods: The surrogates whose gradients are drawn (``'dula'``, ``'deba'``).
    """

    def __init__(self, methods):
        """Create one reusable marker per method and joint group."""
        self._array = MarkerArray()
        self._markers = {}
        for method in methods:
            for index, name in enumerate(GROUP_NAMES):
                # ARROW with points: x shaft diameter, y head diameter, z head length (m).
                marker = _marker(f'{method}_gradient', index, Marker.ARROW, ARROW_COLORS[method],
                                 (0.012, 0.025, 0.03), Time(), '', text=name,
                                 points=[Point(), Point()])
                marker.lifetime.sec = 1
                self._markers[method, index] = marker
        self._array.markers = list(self._markers.values())

    def build(self, arrows_by_method, stamp, frame_id: str) -> MarkerArray:
        """Return the arrows of each method's :class:`~.gradient_arrows.Arrows`.

        A group whose gradient does not move its point gets a DELETE of its id (no stale
        arrow stays); the others an ARROW from the moving point along its motion.
        """
        for method, arrows in arrows_by_method.items():
            for index in range(len(GROUP_NAMES)):
                marker = self._markers[method, index]
                marker.header.stamp, marker.header.frame_id = stamp, frame_id
                if not arrows.visible[index]:
                    marker.action = Marker.DELETE
                    continue
                marker.action = Marker.ADD
                for point, xyz in zip(marker.points, (arrows.start_m[index],
                                                      arrows.end_m[index])):
                    point.x, point.y, point.z = (float(v) for v in xyz)
        return self._array
