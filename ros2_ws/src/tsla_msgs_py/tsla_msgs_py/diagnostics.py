"""``diagnostics`` messages of the TS-LA nodes: stamped, and every status named twice.

Every node publishes its status through :func:`diagnostic_array`: the array's
``header.stamp`` is the node's clock (sim time in lockstep, the system time in realtime),
and a status without a ``hardware_id`` gets its name (``tsla/plant``, ``tsla/mux``,
``tsla/controller/<name>``, ``tsla/disturbance``, ``tsla/recorder``, ...), so that
diagnostic aggregators and Foxglove group the statuses by what emits them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

if TYPE_CHECKING:
    from rclpy.node import Node

__all__ = ["diagnostic_array"]


def diagnostic_array(node: Node, *statuses: DiagnosticStatus) -> DiagnosticArray:
    """A ``DiagnosticArray`` of ``statuses`` stamped with ``node``'s clock now; a status
    with an empty ``hardware_id`` gets its ``name`` as one."""
    for status in statuses:
        if not status.hardware_id:
            status.hardware_id = status.name
    arr = DiagnosticArray(status=list(statuses))
    arr.header.stamp = node.get_clock().now().to_msg()
    return arr
