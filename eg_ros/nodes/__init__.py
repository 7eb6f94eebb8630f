"""The four ROS 2 nodes: thin adapters over eg_ros.core."""
