"""ROS 2 bags (rosbags, no rclpy): files, and JointState messages as posture chunks."""
import struct

# The encapsulation header of ROS 2 serialized messages (CDR, little endian, no options), and
# the header stamp (int32 sec, uint32 nanosec) right after it in every message that starts
# with a std_msgs/Header: here, below the bag reader and the nodes, so that both use one
# definition and the nodes do not import rosbags.
CDR_LE = b'\x00\x01\x00\x00'
STAMP = struct.Struct('<iI')
