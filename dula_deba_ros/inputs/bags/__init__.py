"""ROS 2 bags (rosbags, no rclpy): files, and JointState messages as posture chunks."""
