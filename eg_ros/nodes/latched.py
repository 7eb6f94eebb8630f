"""Latched samples the executor never delivered: taken from a subscription's reader directly."""

from __future__ import annotations

from rclpy.node import Node
from rclpy.subscription import Subscription


def take_undelivered(node: Node, subscription: Subscription, what: str):
    """The message waiting in ``subscription``'s reader, or None; a warning naming ``what`` when
    there is one.

    rclpy's EventsExecutor takes a sample only on the middleware's new-message event: a waiting
    node that sees none for seconds looks into the reader itself, so that a missed event costs
    seconds instead of the run."""
    with subscription.handle:
        taken = subscription.handle.take_message(subscription.msg_type, subscription.raw)
    if taken is None:
        return None
    node.get_logger().warning(
        f"{what} sat in the reader of {subscription.topic_name}, never delivered by the"
        " executor: taken directly"
    )
    return taken[0]
