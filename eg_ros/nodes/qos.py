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
#: explore/status is a state: a late reader (``ros2 topic echo --once``) gets the current one
#: first, as from /map and /state. Its course is in the action's feedback and result, and a reader
#: that wants every value from its start subscribes with STATUS_COURSE_QOS.
STATUS_QOS = LATCHED_QOS
#: A reader of explore/status that keeps every value it gets until it takes them.
STATUS_COURSE_QOS = QoSProfile(
    depth=100,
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
