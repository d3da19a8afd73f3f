"""ROS 2 shell code every package's nodes share (the rest of mm_description imports no rclpy)."""
