"""The QoS profiles of the graph's topics and services."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


#: Every transition must arrive: reliable, and nothing dropped from history while a reader is slow.
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
#: A sample that only its newest copy is worth receiving (a probe for the next decision).
LATEST_QOS = QoSProfile(
    depth=1, history=HistoryPolicy.KEEP_LAST, reliability=ReliabilityPolicy.RELIABLE
)
#: Grids for RViz and late subscribers: the latest one is kept for whoever joins.
LATCHED_QOS = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: explore/status: its last ten values for whoever joins, so that a late reader sees a goal's
#: whole course (started, paused, resumed, complete), not only its end.
STATUS_QOS = QoSProfile(
    depth=10,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
#: Every service and service client of the graph. Fast DDS sends each response of a service to
#: every client of it, and each client discards the others' (ros2/rmw_fastrtps#559). With the
#: services default history (KEEP_LAST 10), a client whose process is not scheduled while another
#: client of the same service gets ten answers finds its own answer pushed out of its reader's
#: history: lost, with no error on either side (bench/service_loss.py shows it in two processes). A
#: sample leaves the history once it is taken (reader) or acknowledged (writer), so the depth costs
#: memory only while a reader lags.
SERVICE_QOS = QoSProfile(
    depth=1000,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
