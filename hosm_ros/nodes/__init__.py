"""ROS 2 nodes: thin rclpy shells around plant_sim and hosm_ros.control."""
