"""How a node gets its world's geometry: the gridworld's latched ``map``, or a live map
(map_server's or SLAM's OccupancyGrid) thresholded into cells."""

from __future__ import annotations

import time

import numpy as np
from nav_msgs.msg import OccupancyGrid
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from eg_ros.core.gridmap import GridMap
from eg_ros.core.ros_map import grid_of_occupancy, occupancy_of_grid_message
from eg_ros.nodes.messages import grid_of_message, pose_of
from eg_ros.nodes.qos import LATCHED_QOS


def check_live_thresholds(values: dict) -> None:
    """ValueError unless a live map's free_thresh lies below its occupied_thresh."""
    if not values["free_thresh"] < values["occupied_thresh"]:
        raise ValueError(
            f"free_thresh {values['free_thresh']} must be below occupied_thresh"
            f" {values['occupied_thresh']}; lower free_thresh or raise occupied_thresh"
        )


def grid_of_live_map(msg: OccupancyGrid, values: dict, topic: str) -> GridMap:
    """A world's GridMap from a live map (map_server's or SLAM's OccupancyGrid), thresholded and
    grouped into cells like a map file, with the node's parameter ``values``."""
    check_live_thresholds(values)
    data = np.asarray(msg.data, dtype=np.int8).reshape(int(msg.info.height), int(msg.info.width))
    occupancy = occupancy_of_grid_message(data, values["occupied_thresh"], values["free_thresh"])
    return grid_of_occupancy(
        occupancy,
        float(msg.info.resolution),
        pose_of(msg),
        values["cell_size"],
        f"map topic {topic}",
        values["max_free_cells"],
    )


def wait_for_map(node: Node, topic: str, whose: str) -> OccupancyGrid:
    """The first OccupancyGrid on a latched ``topic``, spinning ``node`` alone until it comes and
    saying every 5 s what it waits for."""
    received: list[OccupancyGrid] = []
    subscription = node.create_subscription(OccupancyGrid, topic, received.append, LATCHED_QOS)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    started = said = time.monotonic()
    try:
        while not received:
            executor.spin_once(timeout_sec=0.2)
            if time.monotonic() - said > 5.0:
                said = time.monotonic()
                node.get_logger().info(
                    f"waiting for {whose} on {node.resolve_topic_name(topic)}"
                    f" ({said - started:.0f} s)"
                )
    finally:
        executor.remove_node(node)
        executor.shutdown()
        node.destroy_subscription(subscription)
    return received[0]


def learn_grid(node: Node) -> GridMap:
    """The world's geometry for a node other than the gridworld: from the gridworld's latched
    ``map``, so that only the gridworld is told the world."""
    return grid_of_message(wait_for_map(node, "map", "the gridworld's map"), "gridworld map")
