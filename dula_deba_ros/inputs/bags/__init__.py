"""ROS 2 bags (rosbags, no rclpy): files, and JointState messages as posture chunks."""

# The encapsulation header of ROS 2 serialized messages (CDR, little endian, no options):
# here, below the bag reader and the nodes, so that both use one definition and the nodes
# do not import rosbags.
CDR_LE = b'\x00\x01\x00\x00'
