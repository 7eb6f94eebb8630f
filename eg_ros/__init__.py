"""eg_ros: intrinsically motivated explorers (empowerment gain, information gain, prediction error,
novelty) as ROS 2 nodes over a grid world. The science lives in :mod:`eg_ros.core` (no ROS import).
"""

__version__ = "0.1.0"
