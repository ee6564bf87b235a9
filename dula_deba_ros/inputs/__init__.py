"""Every source of human posture, read into chunks of the 22 canonical joints (no rclpy)."""
