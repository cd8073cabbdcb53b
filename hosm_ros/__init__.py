"""hosm_ros: higher-order sliding-mode control on simulated plants, as ROS 2 nodes.

The science (``plant_sim`` and ``hosm_ros.control``) imports no ROS; ``hosm_ros.nodes`` are
thin rclpy shells around it, ``hosm_ros.bag`` reads and writes rosbag2 bags, and
``hosm_ros.cli`` is the ``hosm`` command.
"""

__version__ = '0.1.0'
