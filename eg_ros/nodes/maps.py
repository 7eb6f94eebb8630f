"""How a node gets its world's geometry: the gridworld's latched ``map``, or a live map
(map_server's or SLAM's OccupancyGrid) thresholded into cells."""

from __future__ import annotations

import time
from typing import Callable

import numpy as np
from nav_msgs.msg import OccupancyGrid
from rclpy.node import Node

from eg_ros.core.gridmap import GridMap
from eg_ros.core.ros_map import grid_of_occupancy, occupancy_of_grid_message
from eg_ros.core.shape import WorldShape
from eg_ros.nodes.latched import take_undelivered
from eg_ros.nodes.messages import pose_of, shape_of_msg
from eg_ros.nodes.qos import LATCHED_QOS
from eg_ros_interfaces.msg import WorldInfo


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
    occupancy = occupancy_of_grid_message(
        np.asarray(msg.data, dtype=np.int8),
        values["occupied_thresh"],
        values["free_thresh"],
        int(msg.info.width),
        int(msg.info.height),
    )
    return grid_of_occupancy(
        occupancy,
        float(msg.info.resolution),
        pose_of(msg),
        values["cell_size"],
        f"map topic {topic}",
        values["max_free_cells"],
    )


#: Seconds between the log lines of a node that waits for its map.
REMIND_EVERY = 5.0


def when_map_arrives(
    node: Node, topic: str, whose: str, start: Callable, kind: type = OccupancyGrid
) -> None:
    """Call ``start`` with the first message (an OccupancyGrid, or ``kind``) on the latched
    ``topic``, from the node's own executor, saying every REMIND_EVERY s what the node waits for
    and looking into the reader itself then (take_undelivered). The node serves its parameters
    meanwhile (``ros2 param get`` and ``ros2 node list`` see it); what ``start`` raises ends the
    node's spin, as a constructor's error would."""
    started = time.monotonic()
    arrived: list[bool] = []

    def on_map(msg) -> None:
        # Latched, so one message comes; a later one (a republished map) changes nothing. The
        # subscription stays: destroying it inside its own callback is not safe with every
        # executor.
        if arrived:
            return
        arrived.append(True)
        reminder.cancel()
        start(msg)

    subscription = node.create_subscription(kind, topic, on_map, LATCHED_QOS)

    def remind() -> None:
        taken = take_undelivered(node, subscription, whose)
        if taken is not None:
            on_map(taken)
            return
        node.get_logger().info(
            f"waiting for {whose} on {node.resolve_topic_name(topic)}"
            f" ({time.monotonic() - started:.0f} s)"
        )

    reminder = node.create_timer(REMIND_EVERY, remind)


def learn_world(node: Node, start: Callable[[WorldShape], None]) -> None:
    """Call ``start`` with the world's shape, for a node other than the gridworld: from the
    gridworld's latched ``world``, so that only the gridworld is told the world."""
    def from_message(msg: WorldInfo) -> None:
        start(shape_of_msg(msg))

    when_map_arrives(node, "world", "the gridworld's world", from_message, WorldInfo)
