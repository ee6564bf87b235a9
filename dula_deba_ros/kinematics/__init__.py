"""kinematics subpackage."""
