"""Contract services with a request queue sized for bursts.

A ROS 2 service keeps its not-yet-taken requests in a keep-last history (rclpy's default depth:
10); while its callback is busy (a sim reset, a recorder stop draining its queue), requests
beyond that depth are overwritten in DDS and their callers never hear back: 20 simultaneous
``/sim/reset`` calls got 11 answers. Every contract service is therefore created here with a
reliable keep-last queue of parameter ``services.queue_depth`` requests (default
:data:`SERVICE_QUEUE_DEPTH`), so a burst up to that size is answered in full, one request after
the other; what a service cannot do it refuses in its answer (``success: false`` and why).
"""
from __future__ import annotations

from collections.abc import Callable

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

SERVICE_QUEUE_DEPTH = 100
"""Requests a service holds while it answers an earlier one (rclpy's parameter services: 1000)."""

QUEUE_DEPTH_PARAMETER = "services.queue_depth"


def service_qos(depth: int = SERVICE_QUEUE_DEPTH) -> QoSProfile:
    """Reliable, volatile, keep-last ``depth``: the request queue of a contract service."""
    if depth < 1:
        raise ValueError(f"{QUEUE_DEPTH_PARAMETER} must be >= 1, got {depth}")
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(depth),
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)


def queue_depth(node) -> int:
    """The node's ``services.queue_depth`` parameter (declared on first use)."""
    if not node.has_parameter(QUEUE_DEPTH_PARAMETER):
        node.declare_parameter(QUEUE_DEPTH_PARAMETER, SERVICE_QUEUE_DEPTH)
    return int(node.get_parameter(QUEUE_DEPTH_PARAMETER).value)


def contract_service(node, key: str, handler: Callable, **kwargs):
    """Serve contract service ``key`` on ``node`` under the name of parameter ``services.<key>``
    (see :func:`star_msgs_py.runtime.service_parameter`), with a queue of
    ``services.queue_depth`` requests; ``kwargs`` go to ``create_service`` (callback_group)."""
    from .contract import SERVICES, service_class
    from .runtime import service_parameter

    spec = SERVICES[key]
    return node.create_service(service_class(spec.srv_type), service_parameter(node, key), handler,
                               qos_profile=service_qos(queue_depth(node)), **kwargs)
