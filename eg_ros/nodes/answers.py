"""How every service callback answers: a typed status (OK, RETRY_LATER, REFUSED) beside success and
a message, and one way to turn an error into an answer while the node goes on serving."""

from __future__ import annotations

import functools
import inspect
import traceback
from typing import Callable

from rclpy.node import Node

from eg_ros_interfaces.srv import Execute

#: The status values every response of eg_ros_interfaces carries (the same constants in each .srv).
OK, RETRY_LATER, REFUSED = (
    Execute.Response.OK,
    Execute.Response.RETRY_LATER,
    Execute.Response.REFUSED,
)


class RetryLater(ValueError):
    """This node cannot answer yet (it is waiting for transitions or a snapshot): the caller should
    send the request again."""


def refuse(node: Node, response, error: Exception, what: str):
    """Answer a failed request with its status and reason; unexpected errors (not a ValueError or
    MemoryError) are logged with their traceback."""
    response.success = False
    response.status = RETRY_LATER if isinstance(error, RetryLater) else REFUSED
    if isinstance(error, (ValueError, MemoryError)):
        response.message = str(error)
        node.get_logger().warning(f"{what} refused: {error}")
    else:
        response.message = f"internal error: {error!r}"
        node.get_logger().error(f"{what} failed: {traceback.format_exc()}")
    return response


def _accept(response):
    response.success, response.status = True, OK
    return response


def answers(what: str) -> Callable:
    """Decorate a service callback (plain or async): what it returns is answered OK, what it raises
    is answered by refuse(), so that every request gets an answer and the node keeps serving."""

    def decorate(callback: Callable) -> Callable:
        if inspect.iscoroutinefunction(callback):

            @functools.wraps(callback)
            async def answer_async(node, request, response):
                try:
                    return _accept(await callback(node, request, response))
                # Every request is answered, and the node keeps serving.
                except Exception as error:  # noqa: BLE001
                    return refuse(node, response, error, what)

            return answer_async

        @functools.wraps(callback)
        def answer(node, request, response):
            try:
                return _accept(callback(node, request, response))
            # Every request is answered, and the node keeps serving.
            except Exception as error:  # noqa: BLE001
                return refuse(node, response, error, what)

        return answer

    return decorate
