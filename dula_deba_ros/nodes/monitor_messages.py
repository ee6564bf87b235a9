"""Messages of the ergonomics monitor, built from the core's plain results.

The monitor's scoring core (:mod:`dula_deba_ros.nodes.assessment`,
:mod:`dula_deba_ros.nodes.gradient_arrows`) returns strings, levels and arrays; this module
copies them into ``diagnostic_msgs``, ``sensor_msgs`` and ``visualization_msgs`` messages.
"""
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from dula_deba_ros.ergonomics.joints import CANONICAL_JOINTS
from dula_deba_ros.nodes.gradient_arrows import GROUP_NAMES

HARDWARE_ID = 'human'
# Arrow colours (RGBA) per surrogate, as in the paper's figures: DULA orange, DEBA violet.
ARROW_COLORS = {'dula': (1.0, 0.5, 0.0, 1.0), 'deba': (0.6, 0.2, 0.9, 1.0)}
_CANONICAL_NAMES = list(CANONICAL_JOINTS)


def diagnostic_array(statuses, stamp) -> DiagnosticArray:
    """Return a DiagnosticArray of :class:`~dula_deba_ros.nodes.assessment.StatusContent`."""
    out = DiagnosticArray(header=Header(stamp=stamp))
    out.status = [
        DiagnosticStatus(level=bytes([status.level]), name=status.name,
                         message=status.message, hardware_id=HARDWARE_ID,
                         values=[KeyValue(key=k, value=v) for k, v in status.values])
        for status in statuses]
    return out


def gradient_state(angles_rad, gradient, stamp) -> JointState:
    """Return a JointState: canonical names, posture (rad) and gradient (score/rad) as effort."""
    return JointState(header=Header(stamp=stamp), name=_CANONICAL_NAMES,
                      position=angles_rad.tolist(), effort=gradient.tolist())


def arrow_markers(arrows_by_method, stamp, frame_id: str) -> MarkerArray:
    """Return arrow markers (namespace ``<method>_gradient``, one id per joint group).

    Args:
        arrows_by_method: Method name (``'dula'``, ``'deba'``) to
            :class:`~dula_deba_ros.nodes.gradient_arrows.Arrows`.
        stamp: Header stamp.
        frame_id: Frame of the arrow coordinates.

    Returns:
        One marker per group and method: an ARROW where the group's gradient moves it, a
        DELETE of the same id where not (so no stale arrow stays).
    """
    header = Header(stamp=stamp, frame_id=frame_id)
    out = MarkerArray()
    for method, arrows in arrows_by_method.items():
        r, g, b, a = ARROW_COLORS.get(method, (1.0, 1.0, 1.0, 1.0))
        for index, name in enumerate(GROUP_NAMES):
            marker = Marker(header=header, ns=f'{method}_gradient', id=index,
                            type=Marker.ARROW)
            if not arrows.visible[index]:
                marker.action = Marker.DELETE
                out.markers.append(marker)
                continue
            marker.action = Marker.ADD
            marker.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))
                             for p in (arrows.start_m[index], arrows.end_m[index])]
            # ARROW with points: x shaft diameter, y head diameter, z head length (m).
            marker.scale.x, marker.scale.y, marker.scale.z = 0.012, 0.025, 0.03
            marker.color = ColorRGBA(r=r, g=g, b=b, a=a)
            marker.pose.orientation.w = 1.0
            marker.text = name
            marker.lifetime.sec = 1
            out.markers.append(marker)
    return out
