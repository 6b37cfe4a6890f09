"""What the running rclpy offers of the APIs that came after Humble, detected once.

Humble's rclpy (3.3) has no post-set parameter callbacks and hands a subscription callback the
message only, without its MessageInfo (publisher sequence number, transport time). The node asks
here and falls back: parameters are still validated as a whole and applied atomically, and the
figures that need the message info say they are not available.
"""

from __future__ import annotations

import os
from typing import Any

from rclpy.node import Node
from rclpy.subscription import Subscription

# Tests set this to run the node as Humble's rclpy would, on a newer one.
SIMULATE_HUMBLE = 'WINDROW_SIMULATE_HUMBLE'


def _simulated() -> bool:
    return os.environ.get(SIMULATE_HUMBLE) == '1'


def has_post_set_parameters_callback() -> bool:
    """Whether parameters can be applied after they are set (Iron and newer)."""
    return hasattr(Node, 'add_post_set_parameters_callback') and not _simulated()


def has_message_info() -> bool:
    """Whether a subscription callback can take the MessageInfo as its second argument (Iron and newer)."""
    return hasattr(Subscription, 'CallbackType') and not _simulated()


def quiet_publisher_events() -> Any:
    """Publisher event callbacks without rclpy's two default handlers (incompatible QoS and type
    warnings): each is a waitable the executor adds to its wait set on every wake-up. Measured
    here: 16 publishers with them cost a bare subscriber about 1 ms more per cloud taken. A
    subscriber with incompatible QoS is still warned of on its own side. None where rclpy has no
    way to leave them out (its defaults then)."""
    try:
        from rclpy.event_handler import PublisherEventCallbacks  # noqa: PLC0415 - its module depends on the distro
    except ImportError:  # Humble
        from rclpy.qos_event import PublisherEventCallbacks  # noqa: PLC0415 - Humble's name of it
    try:
        return PublisherEventCallbacks(use_default_callbacks=False)
    except TypeError:
        return None
