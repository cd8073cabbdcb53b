"""Writing and reading the suite's rosbag2 bags (rosbags library; no rclpy)."""
