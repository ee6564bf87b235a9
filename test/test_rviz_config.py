"""config/ergonomics.rviz shows what the nodes publish: their marker topics, QoS and frame."""
import pathlib

from rclpy.qos import DurabilityPolicy
from ruamel.yaml import YAML

from dula_deba_ros.nodes import ergonomics_monitor, teleop_sim
from dula_deba_ros.nodes.runner import LATCHED_QOS
from dula_deba_ros.nodes.skeleton_markers import GHOST_TOPIC, SKELETON_TOPIC, TELEOP_TOPIC

RVIZ = pathlib.Path(__file__).resolve().parents[1] / 'config' / 'ergonomics.rviz'


def _default(specs, name):
    return next(s.default for s in specs if s.name == name)


def test_rviz_view_lists_every_marker_topic_in_the_nodes_frame():
    config = YAML(typ='safe').load(RVIZ.read_text())
    manager = config['Visualization Manager']
    # The markers carry their frame (no TF): RViz's fixed frame must be the nodes' default.
    frame = manager['Global Options']['Fixed Frame']
    assert frame == _default(ergonomics_monitor.parameter_specs(), 'frame_id')
    assert frame == _default(teleop_sim.PARAMETERS, 'frame_id')
    displays = {d['Topic']['Value']: d['Topic'] for d in manager['Displays']
                if d['Class'] == 'rviz_default_plugins/MarkerArray'}
    assert set(displays) == {'/' + t for t in (SKELETON_TOPIC, GHOST_TOPIC, TELEOP_TOPIC,
                                               'ergonomics/markers')}
    # The ghost is latched (transient local): a volatile display would not see the last
    # suggestion made before RViz started.
    assert LATCHED_QOS.durability == DurabilityPolicy.TRANSIENT_LOCAL
    for topic, qos in displays.items():
        latched = topic == '/' + GHOST_TOPIC
        assert qos['Durability Policy'] == ('Transient Local' if latched else 'Volatile')
        assert qos['Reliability Policy'] == 'Reliable'
